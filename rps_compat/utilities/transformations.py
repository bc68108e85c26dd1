"""Maps between single-integrator (SI) and unicycle models, both API generations.

Public names (as in the official ``rps.utilities.transformations``):

=============================================  ==========  ==========
name                                           v1          v2
=============================================  ==========  ==========
``create_si_to_uni_dynamics``                  yes         yes (atan2 differs)
``create_si_to_uni_dynamics_with_backwards_motion``  yes (= forward)  yes (real)
``create_si_to_uni_mapping``                   ω clipped   no clip, no ω argument
``create_uni_to_si_dynamics``                  yes         --
``create_uni_to_si_mapping``                   --          yes
=============================================  ==========  ==========

Names that exist in both generations dispatch on :func:`rps_compat.api.generation`
*when the factory is called* (so they follow the calling script's generation,
even when called before its ``Robotarium(...)``). Code that needs one generation regardless of the
switch (the barrier certificates, the controllers, the simulator's initialization
drive) calls the explicit variants: ``create_si_to_uni_dynamics_v1`` /
``create_si_to_uni_dynamics_v2``, ``create_si_to_uni_dynamics_with_backwards_motion_v1``
/ ``_v2``, ``create_si_to_uni_mapping_v1`` / ``_v2``. They are importable, but a
star import gives only the official module's names (its functions and ``np``,
per generation: :mod:`rps_compat._star`).

Conventions: poses/states are 3xN (x, y, θ) in m and rad; SI velocities 2xN in
m/s; unicycle commands 2xN (v in m/s, ω in rad/s).

Differences from the originals (none observable by a working script):

- v1 ``create_uni_to_si_dynamics`` raised ``NameError`` (undefined name in its
  message) for a non-ndarray ``dxu``; here it raises the intended AssertionError.
- v1 ``create_si_to_uni_mapping`` asserted ``projection_distance >= 0`` where it
  meant the angular limit, so a negative limit passed; here the limit is checked
  (``angular_velocity_limit >= 0``). A negative limit made ``np.clip`` return
  nonsense, so no working script relies on it.
- No returned function mutates its arguments (the originals do not either).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rps_compat import _star
from rps_compat.api import generation

Array = np.ndarray
Dynamics = Callable[[Array, Array], Array]

_NUMBER = (int, float)  # the originals check exactly these (np.float64 is a float)


# ---------------------------------------------------------------------------
# shared checks (messages name the function and the argument, as the originals)
# ---------------------------------------------------------------------------


def _check_number(fn: str, name: str, value: object, *, positive: bool) -> None:
    assert isinstance(value, _NUMBER) and not isinstance(value, bool), (
        f"In the function {fn}, the argument {name} must be an integer or float. "
        f"Received type {type(value).__name__}."
    )
    if positive:
        assert value > 0, f"In the function {fn}, {name} must be positive. Received {value!r}."
    else:
        assert value >= 0, (
            f"In the function {fn}, {name} must be greater than or equal to zero. "
            f"Received {value!r}."
        )


def _check_pair(
    fn: str, a_name: str, a: object, a_rows: int, b_name: str, b: object, b_rows: int
) -> None:
    """Assert ``a`` is a_rows x N and ``b`` is b_rows x N ndarrays with the same N."""
    assert isinstance(a, np.ndarray), (
        f"In the function {fn}, {a_name} must be a numpy ndarray. Received type {type(a).__name__}."
    )
    assert isinstance(b, np.ndarray), (
        f"In the function {fn}, {b_name} must be a numpy ndarray. Received type {type(b).__name__}."
    )
    assert a.ndim == 2 and a.shape[0] == a_rows, (
        f"In the function {fn}, {a_name} must be {a_rows}xN. Got shape {a.shape}."
    )
    assert b.ndim == 2 and b.shape[0] == b_rows, (
        f"In the function {fn}, {b_name} must be {b_rows}xN. Got shape {b.shape}."
    )
    assert a.shape[1] == b.shape[1], (
        f"In the function {fn}, the number of columns of {a_name} ({a.shape[1]}) must equal "
        f"the number of columns of {b_name} ({b.shape[1]})."
    )


# ---------------------------------------------------------------------------
# v1
# ---------------------------------------------------------------------------


def create_si_to_uni_dynamics_v1(
    linear_velocity_gain: float = 1, angular_velocity_limit: float = np.pi
) -> Dynamics:
    """v1 SI -> unicycle map (``atan2`` second argument includes the gain).

    Parameters
    ----------
    linear_velocity_gain : float
        k > 0 (1/1): v = k (cos θ ẋ + sin θ ẏ), m/s.
    angular_velocity_limit : float
        ω̄ >= 0, rad/s; ω = ω̄ atan2(-sin θ ẋ + cos θ ẏ, v) / (π/2), so |ω| <= 2ω̄.

    Returns
    -------
    callable
        ``si_to_uni_dyn(dxi, poses) -> dxu`` with dxi 2xN, poses 3xN, dxu 2xN.
    """
    fn = "create_si_to_uni_dynamics"
    _check_number(fn, "linear_velocity_gain", linear_velocity_gain, positive=True)
    _check_number(fn, "angular_velocity_limit", angular_velocity_limit, positive=False)
    k, w_lim = float(linear_velocity_gain), float(angular_velocity_limit)

    def si_to_uni_dyn(dxi: Array, poses: Array) -> Array:
        _check_pair("si_to_uni_dyn", "dxi", dxi, 2, "poses", poses, 3)
        c, s = np.cos(poses[2]), np.sin(poses[2])
        dxu = np.empty((2, dxi.shape[1]))
        np.add(c * dxi[0], s * dxi[1], out=dxu[0])
        if k != 1.0:  # (k·a is a exactly for k = 1: the default gain skips the product)
            dxu[0] *= k
        w = np.arctan2(-s * dxi[0] + c * dxi[1], dxu[0])
        w *= w_lim
        np.divide(w, np.pi / 2, out=dxu[1])
        return dxu

    return si_to_uni_dyn


def create_si_to_uni_dynamics_with_backwards_motion_v1(
    linear_velocity_gain: float = 1, angular_velocity_limit: float = np.pi
) -> Dynamics:
    """v1 "backwards motion" map: identical to :func:`create_si_to_uni_dynamics_v1`.

    The original v1 never implemented backwards motion (a TODO says so); a v1
    script gets the forward map, so this does too.
    """
    return create_si_to_uni_dynamics_v1(linear_velocity_gain, angular_velocity_limit)


def create_si_to_uni_mapping_v1(
    projection_distance: float = 0.05, angular_velocity_limit: float = np.pi
) -> tuple[Dynamics, Callable[[Array], Array]]:
    """v1 near-identity projection map, ω clipped to ±``angular_velocity_limit``.

    Parameters
    ----------
    projection_distance : float
        ℓ > 0, m: the controlled point sits ℓ ahead of the axle centre.
    angular_velocity_limit : float
        ω̄ >= 0, rad/s.

    Returns
    -------
    (si_to_uni_dyn, uni_to_si_states)
        ``si_to_uni_dyn(dxi, poses)``: v = cos θ ẋ + sin θ ẏ,
        ω = clip((-sin θ ẋ + cos θ ẏ)/ℓ, -ω̄, ω̄); ``uni_to_si_states(poses)``:
        the 2xN points (x + ℓ cos θ, y + ℓ sin θ).
    """
    fn = "create_si_to_uni_mapping"
    _check_number(fn, "projection_distance", projection_distance, positive=True)
    _check_number(fn, "angular_velocity_limit", angular_velocity_limit, positive=False)
    ell, w_lim = float(projection_distance), float(angular_velocity_limit)

    def si_to_uni_dyn(dxi: Array, poses: Array) -> Array:
        _check_pair("si_to_uni_dyn", "dxi", dxi, 2, "poses", poses, 3)
        c, s = np.cos(poses[2]), np.sin(poses[2])
        dxu = np.empty((2, dxi.shape[1]))
        dxu[0] = c * dxi[0] + s * dxi[1]
        dxu[1] = np.clip((-s * dxi[0] + c * dxi[1]) / ell, -w_lim, w_lim)
        return dxu

    def uni_to_si_states(poses: Array) -> Array:
        return np.array(
            [poses[0] + ell * np.cos(poses[2]), poses[1] + ell * np.sin(poses[2])], dtype=float
        )

    return si_to_uni_dyn, uni_to_si_states


def create_uni_to_si_dynamics(projection_distance: float = 0.05) -> Dynamics:
    """v1 unicycle -> SI velocity of the point ℓ ahead (v1 only).

    Returns ``uni_to_si_dyn(dxu, poses) -> dxi`` with
    ẋ = cos θ v - ℓ sin θ ω and ẏ = sin θ v + ℓ cos θ ω (m/s).
    """
    fn = "create_uni_to_si_dynamics"
    _check_number(fn, "projection_distance", projection_distance, positive=True)
    ell = float(projection_distance)

    def uni_to_si_dyn(dxu: Array, poses: Array) -> Array:
        _check_pair("uni_to_si_dyn", "dxu", dxu, 2, "poses", poses, 3)
        c, s = np.cos(poses[2]), np.sin(poses[2])
        return np.array([c * dxu[0] - ell * s * dxu[1], s * dxu[0] + ell * c * dxu[1]], dtype=float)

    return uni_to_si_dyn


# ---------------------------------------------------------------------------
# v2
# ---------------------------------------------------------------------------


def _check_v2_shapes(dxi: object, states: object) -> None:
    # v2 messages are short: "dxi must be 2xN. Got MxN."
    assert isinstance(dxi, np.ndarray) and dxi.ndim == 2 and dxi.shape[0] == 2, (
        f"dxi must be 2xN. Got {_shape_str(dxi)}."
    )
    assert isinstance(states, np.ndarray) and states.ndim == 2 and states.shape[0] == 3, (
        f"states must be 3xN. Got {_shape_str(states)}."
    )
    assert dxi.shape[1] == states.shape[1], (
        f"dxi and states must have the same number of columns. Got {dxi.shape[1]} and "
        f"{states.shape[1]}."
    )


def _shape_str(a: object) -> str:
    if isinstance(a, np.ndarray):
        return "x".join(str(d) for d in a.shape) if a.ndim else "a scalar array"
    return type(a).__name__


def create_si_to_uni_dynamics_v2(
    linear_velocity_gain: float = 1, angular_velocity_limit: float = np.pi
) -> Dynamics:
    """v2 SI -> unicycle map (``atan2`` second argument excludes the gain).

    v = k e_f·dxi, ω = ω̄ atan2(e_p·dxi, e_f·dxi) / (π/2), with
    e_f = (cos θ, sin θ) and e_p = (-sin θ, cos θ). |ω| <= 2ω̄; v may be negative.

    Returns ``si_to_uni(dxi, states) -> dxu`` (2xN, 3xN -> 2xN).
    """
    fn = "create_si_to_uni_dynamics"
    _check_number(fn, "linear_velocity_gain", linear_velocity_gain, positive=True)
    _check_number(fn, "angular_velocity_limit", angular_velocity_limit, positive=False)
    k, w_lim = float(linear_velocity_gain), float(angular_velocity_limit)

    def si_to_uni(dxi: Array, states: Array) -> Array:
        _check_v2_shapes(dxi, states)
        c, s = np.cos(states[2]), np.sin(states[2])
        forward = c * dxi[0] + s * dxi[1]
        dxu = np.empty((2, dxi.shape[1]))
        dxu[0] = k * forward
        dxu[1] = w_lim * np.arctan2(-s * dxi[0] + c * dxi[1], forward) / (np.pi / 2)
        return dxu

    return si_to_uni


def create_si_to_uni_dynamics_with_backwards_motion_v2(
    linear_velocity_gain: float = 1, angular_velocity_limit: float = np.pi
) -> Dynamics:
    """v2 SI -> unicycle map that drives backwards when the goal is behind.

    β = wrap(atan2(ẏ, ẋ) - θ). If -π/2 < β < π/2 the effective heading is
    h = θ and the sign s = +1, else h = wrap(θ + π) and s = -1; then
    v' = k e_f(h)·dxi, ω = ω̄ atan2(e_p(h)·dxi, v')/(π/2) (gain inside atan2),
    and the output is (s v', ω).
    """
    fn = "create_si_to_uni_dynamics_with_backwards_motion"
    _check_number(fn, "linear_velocity_gain", linear_velocity_gain, positive=True)
    _check_number(fn, "angular_velocity_limit", angular_velocity_limit, positive=False)
    k, w_lim = float(linear_velocity_gain), float(angular_velocity_limit)

    def si_to_uni(dxi: Array, states: Array) -> Array:
        _check_v2_shapes(dxi, states)
        theta = states[2]
        beta = _wrap(np.arctan2(dxi[1], dxi[0]) - theta)
        forward = (beta > -np.pi / 2) & (beta < np.pi / 2)
        h = np.where(forward, theta, _wrap(theta + np.pi))
        sign = np.where(forward, 1.0, -1.0)
        c, s = np.cos(h), np.sin(h)
        v = k * (c * dxi[0] + s * dxi[1])
        dxu = np.empty((2, dxi.shape[1]))
        dxu[0] = sign * v
        dxu[1] = w_lim * np.arctan2(-s * dxi[0] + c * dxi[1], v) / (np.pi / 2)
        return dxu

    return si_to_uni


def create_si_to_uni_mapping_v2(
    projection_distance: float = 0.05,
) -> tuple[Dynamics, Callable[[Array], Array]]:
    """v2 near-identity projection map, no ω clipping.

    Returns ``(si_to_uni, uni_to_si)``: ``si_to_uni(dxi, states)`` gives
    (v, ω) = diag(1, 1/ℓ) R(θ)ᵀ dxi; ``uni_to_si(states)`` gives the 2xN
    points (x + ℓ cos θ, y + ℓ sin θ).
    """
    _check_number(
        "create_si_to_uni_mapping", "projection_distance", projection_distance, positive=True
    )
    ell = float(projection_distance)

    def si_to_uni(dxi: Array, states: Array) -> Array:
        _check_v2_shapes(dxi, states)
        c, s = np.cos(states[2]), np.sin(states[2])
        return np.array([c * dxi[0] + s * dxi[1], (-s * dxi[0] + c * dxi[1]) / ell])

    def uni_to_si(states: Array) -> Array:
        assert isinstance(states, np.ndarray) and states.ndim == 2 and states.shape[0] == 3, (
            f"states must be 3xN. Got {_shape_str(states)}."
        )
        return np.array([states[0] + ell * np.cos(states[2]), states[1] + ell * np.sin(states[2])])

    return si_to_uni, uni_to_si


def create_uni_to_si_mapping(
    projection_distance: float = 0.05,
) -> tuple[Dynamics, Dynamics]:
    """v2 unicycle -> SI map of the point ℓ ahead (v2 only).

    Returns ``(uni_to_si_dyn, si_to_uni_states)``:
    ``uni_to_si_dyn(dxu, states)`` gives dxi = R(θ) diag(1, ℓ) (v, ω) (m/s);
    ``si_to_uni_states(uni_states, si_states)`` gives the axle centres
    p - ℓ (cos θ, sin θ) of the 2xN points ``si_states``, θ from the 3xN ``uni_states``.
    """
    _check_number(
        "create_uni_to_si_mapping", "projection_distance", projection_distance, positive=True
    )
    ell = float(projection_distance)

    def uni_to_si_dyn(dxu: Array, states: Array) -> Array:
        assert isinstance(dxu, np.ndarray) and dxu.ndim == 2 and dxu.shape[0] == 2, (
            f"dxu must be 2xN. Got {_shape_str(dxu)}."
        )
        assert isinstance(states, np.ndarray) and states.ndim == 2 and states.shape[0] == 3, (
            f"states must be 3xN. Got {_shape_str(states)}."
        )
        assert dxu.shape[1] == states.shape[1], (
            f"dxu and states must have the same number of columns. Got {dxu.shape[1]} and "
            f"{states.shape[1]}."
        )
        c, s = np.cos(states[2]), np.sin(states[2])
        return np.array([c * dxu[0] - ell * s * dxu[1], s * dxu[0] + ell * c * dxu[1]])

    def si_to_uni_states(uni_states: Array, si_states: Array) -> Array:
        assert (
            isinstance(uni_states, np.ndarray) and uni_states.ndim == 2 and uni_states.shape[0] == 3
        ), f"uni_states must be 3xN. Got {_shape_str(uni_states)}."
        assert (
            isinstance(si_states, np.ndarray) and si_states.ndim == 2 and si_states.shape[0] == 2
        ), f"si_states must be 2xN. Got {_shape_str(si_states)}."
        assert uni_states.shape[1] == si_states.shape[1], (
            "uni_states and si_states must have the same number of columns."
        )
        th = uni_states[2]
        return np.array([si_states[0] - ell * np.cos(th), si_states[1] - ell * np.sin(th)])

    return uni_to_si_dyn, si_to_uni_states


# ---------------------------------------------------------------------------
# generation-dispatching public names
# ---------------------------------------------------------------------------


def create_si_to_uni_dynamics(
    linear_velocity_gain: float = 1, angular_velocity_limit: float = np.pi
) -> Dynamics:
    """SI -> unicycle map of the generation in force (see :mod:`rps_compat.api`).

    See :func:`create_si_to_uni_dynamics_v1` and :func:`create_si_to_uni_dynamics_v2`.
    """
    if generation() == "v1":
        return create_si_to_uni_dynamics_v1(linear_velocity_gain, angular_velocity_limit)
    return create_si_to_uni_dynamics_v2(linear_velocity_gain, angular_velocity_limit)


def create_si_to_uni_dynamics_with_backwards_motion(
    linear_velocity_gain: float = 1, angular_velocity_limit: float = np.pi
) -> Dynamics:
    """Backwards-capable SI -> unicycle map of the generation in force.

    v1: the forward map (v1 never implemented backwards motion); v2: see
    :func:`create_si_to_uni_dynamics_with_backwards_motion_v2`.
    """
    if generation() == "v1":
        return create_si_to_uni_dynamics_with_backwards_motion_v1(
            linear_velocity_gain, angular_velocity_limit
        )
    return create_si_to_uni_dynamics_with_backwards_motion_v2(
        linear_velocity_gain, angular_velocity_limit
    )


def create_si_to_uni_mapping(projection_distance: float = 0.05, *args, **kwargs):
    """Projection map of the generation in force.

    v1 signature ``(projection_distance=0.05, angular_velocity_limit=np.pi)``, see
    :func:`create_si_to_uni_mapping_v1`; v2 signature ``(projection_distance=0.05)``,
    see :func:`create_si_to_uni_mapping_v2`. Under v2 an extra argument is a
    TypeError, as on the v2 server.
    """
    if generation() == "v1":
        return create_si_to_uni_mapping_v1(projection_distance, *args, **kwargs)
    if args or kwargs:
        raise TypeError(
            "create_si_to_uni_mapping() takes only projection_distance in the v2 API "
            "(angular_velocity_limit is v1 only; select v1 with RPS_COMPAT_API=v1 or "
            "rps_compat.set_generation('v1'))"
        )
    return create_si_to_uni_mapping_v2(projection_distance)


def _wrap(a: Array) -> Array:
    """Angle(s) in (-π, π] via atan2(sin a, cos a)."""
    return np.arctan2(np.sin(a), np.cos(a))


def __getattr__(name: str):
    # ``__all__`` (what a star import gives) depends on the importing script's
    # generation, and the official module's own imports resolve lazily: see _star.
    return _star.module_getattr(__name__, name)
