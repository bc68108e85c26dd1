"""Position and pose controllers of both API generations.

v1 names: ``create_si_position_controller`` (gains 1, 1),
``create_clf_unicycle_position_controller``, ``create_clf_unicycle_pose_controller``,
``create_hybrid_unicycle_pose_controller``.
v2 names: ``create_si_position_controller`` (gains 0.8, 0.8),
``create_uni_position_controller``, ``create_pose_controller_clf``,
``create_pose_controller_hybrid``, ``create_pose_parking_controller_clf``,
``create_pose_parking_controller_hybrid``. As in v2, the module also re-exports
the transformations, so ``from ...controllers import *`` brings them too.

``create_si_position_controller`` takes its default gains from
:func:`rps_compat.api.generation` when they are not given.

Differences from the originals:

- v1 ``create_clf_unicycle_pose_controller`` divided by α without a guard
  (NaN when a robot sits exactly on its goal heading line); here, as in v2,
  sin α / α is taken as 1 for |α| < 1e-6.
- v1 ``create_hybrid_unicycle_pose_controller``: the faulty assignment that
  replaced the flag vector by a scalar (unreachable with the defaults) is not
  reproduced.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rps_compat import _star
from rps_compat.api import generation
from rps_compat.utilities.transformations import (
    create_si_to_uni_dynamics_v1,
    create_si_to_uni_dynamics_v2,
    create_si_to_uni_mapping_v2,
)

Array = np.ndarray
_NUMBER = (int, float)
_NO_STATE = np.empty([0, 0])  # v1's default approach_state; never written to


def _wrap(a):
    return np.arctan2(np.sin(a), np.cos(a))


def _num(fn: str, name: str, value: object, *, positive: bool) -> None:
    assert isinstance(value, _NUMBER) and not isinstance(value, bool), (
        f"In the function {fn}, {name} must be an integer or float. Received type "
        f"{type(value).__name__}."
    )
    if positive:
        assert value > 0, f"In the function {fn}, {name} must be positive. Received {value!r}."
    else:
        assert value >= 0, (
            f"In the function {fn}, {name} must be greater than or equal to zero. Received "
            f"{value!r}."
        )


def _arrays(fn: str, specs) -> None:
    """specs: (name, value, rows or None for >= 2) triples; all must share N."""
    cols = None
    for name, value, rows in specs:
        assert isinstance(value, np.ndarray), (
            f"In the function {fn}, {name} must be a numpy ndarray. Received type "
            f"{type(value).__name__}."
        )
        assert value.ndim == 2 and value.shape[0] == rows, (
            f"In the function {fn}, {name} must be {rows}xN. Received shape {value.shape}."
        )
        if cols is None:
            cols = value.shape[1]
        assert value.shape[1] == cols, (
            f"In the function {fn}, all inputs must have the same number of columns (robots). "
            f"{name} has {value.shape[1]}, expected {cols}."
        )


def _clamp_columns(u: Array, limit: float) -> Array:
    """Scale every column longer than ``limit`` back to that length."""
    # sqrt(x² + y²): what np.linalg.norm(u, axis=0) computes for two rows, minus its wrapper
    norms = np.sqrt(u[0] * u[0] + u[1] * u[1]) if u.shape[0] == 2 else np.linalg.norm(u, axis=0)
    big = norms > limit
    if not np.count_nonzero(big):
        return u * 1.0  # every scale is 1 (the same values as below, in a new array)
    scale = np.where(big, limit / np.where(norms > 0, norms, 1.0), 1.0)
    return u * scale


# ---------------------------------------------------------------------------
# single-integrator position controller (both generations)
# ---------------------------------------------------------------------------


def create_si_position_controller(
    x_velocity_gain: float | None = None,
    y_velocity_gain: float | None = None,
    velocity_magnitude_limit: float = 0.15,
) -> Callable[[Array, Array], Array]:
    """Proportional SI position controller u = diag(kx, ky)(goal - x), columns <= limit.

    Parameters
    ----------
    x_velocity_gain, y_velocity_gain : float
        Gains > 0 (1/s); default 1 in v1, 0.8 in v2.
    velocity_magnitude_limit : float
        Column-norm limit >= 0 (m/s), default 0.15.

    Returns
    -------
    callable
        ``controller(xi, positions) -> dxi``, all 2xN (m, m, m/s).
    """
    default = 1.0 if generation() == "v1" else 0.8
    kx = default if x_velocity_gain is None else x_velocity_gain
    ky = default if y_velocity_gain is None else y_velocity_gain
    fn = "create_si_position_controller"
    _num(fn, "x_velocity_gain", kx, positive=True)
    _num(fn, "y_velocity_gain", ky, positive=True)
    _num(fn, "velocity_magnitude_limit", velocity_magnitude_limit, positive=False)
    gains = np.array([[float(kx)], [float(ky)]])
    limit = float(velocity_magnitude_limit)

    def si_position_controller(xi: Array, positions: Array) -> Array:
        _arrays("si_position_controller", (("xi", xi, 2), ("positions", positions, 2)))
        return _clamp_columns(gains * (positions - xi), limit)

    return si_position_controller


# ---------------------------------------------------------------------------
# v1
# ---------------------------------------------------------------------------


def create_clf_unicycle_position_controller(
    linear_velocity_gain: float = 0.8, angular_velocity_gain: float = 3
) -> Callable[[Array, Array], Array]:
    """v1 CLF position controller: v = k_v d cos(φ - θ), ω = k_ω d sin(φ - θ).

    d and φ are the distance (m) and bearing (rad) of the goal. Returns
    ``controller(states 3xN, positions 2xN) -> dxu 2xN``.
    """
    fn = "create_clf_unicycle_position_controller"
    _num(fn, "linear_velocity_gain", linear_velocity_gain, positive=False)
    _num(fn, "angular_velocity_gain", angular_velocity_gain, positive=False)
    kv, kw = float(linear_velocity_gain), float(angular_velocity_gain)

    def position_uni_clf_controller(states: Array, positions: Array) -> Array:
        _arrays("position_uni_clf_controller", (("states", states, 3), ("positions", positions, 2)))
        e = positions - states[:2]
        d = np.linalg.norm(e, axis=0)
        bearing = np.arctan2(e[1], e[0]) - states[2]
        return np.vstack((kv * d * np.cos(bearing), kw * d * np.sin(bearing)))

    return position_uni_clf_controller


def _clf_pose_law(states: Array, poses: Array, gamma: float, k: float, h: float) -> Array:
    """The CLF pose law shared by v1 and v2 (with the |α| < 1e-6 guard)."""
    dp = poses[:2] - states[:2]
    cg, sg = np.cos(poses[2]), np.sin(poses[2])
    tx = cg * dp[0] + sg * dp[1]  # goal offset in the goal frame, R(-θg) dp
    ty = -sg * dp[0] + cg * dp[1]
    e = np.hypot(tx, ty)
    vartheta = np.arctan2(ty, tx)
    alpha = _wrap(vartheta - (states[2] - poses[2]))
    small = np.abs(alpha) < 1e-6
    sinc = np.where(small, 1.0, np.sin(alpha) / np.where(small, 1.0, alpha))
    v = gamma * e * np.cos(alpha)
    w = k * alpha + gamma * np.cos(alpha) * sinc * (alpha + h * vartheta)
    return np.vstack((v, w))


def create_clf_unicycle_pose_controller(
    approach_angle_gain: float = 1, desired_angle_gain: float = 2.7, rotation_error_gain: float = 1
) -> Callable[[Array, Array], Array]:
    """v1 CLF pose controller (γ approach, k desired angle, h rotation error).

    v = γ e cos α, ω = k α + γ (cos α sin α / α)(α + h ϑ), with t = R(-θ_g)(p_g - p),
    e = ‖t‖, ϑ = atan2(t_y, t_x), α = wrap(ϑ - (θ - θ_g)).
    Returns ``controller(states 3xN, poses 3xN) -> dxu 2xN``.
    """
    gamma, k, h = float(approach_angle_gain), float(desired_angle_gain), float(rotation_error_gain)

    def pose_uni_clf_controller(states: Array, poses: Array) -> Array:
        return _clf_pose_law(states, poses, gamma, k, h)

    return pose_uni_clf_controller


def create_hybrid_unicycle_pose_controller(
    linear_velocity_gain: float = 1,
    angular_velocity_gain: float = 2,
    velocity_magnitude_limit: float = 0.15,
    angular_velocity_limit: float = np.pi,
    position_error: float = 0.05,
    position_epsilon: float = 0.03,
    rotation_error: float = 0.05,
) -> Callable[..., Array]:
    """v1 hybrid pose controller: approach the point, then rotate on the spot.

    Returns ``controller(states 3xN, poses 3xN, approach_state=np.empty([0, 0]))``.
    With the default ``approach_state`` the flags start at 1 on every call (no
    state is kept between calls, as in v1). Per robot, with d = ‖p_g - p‖ (m) and
    ε = wrap(θ_g - θ) (rad): approach (v1 SI->uni map of the clamped offset) while
    d > position_error - position_epsilon; else rotate with ω = gain·ε while
    |ε| > rotation_error; else stop.
    """
    si_to_uni = create_si_to_uni_dynamics_v1(linear_velocity_gain, angular_velocity_limit)
    kw, limit = float(angular_velocity_gain), float(velocity_magnitude_limit)
    approach_radius = position_error - position_epsilon

    def pose_uni_hybrid_controller(
        states: Array, poses: Array, approach_state: Array = _NO_STATE
    ) -> Array:
        n = states.shape[1]
        flags = approach_state
        if flags.ndim < 2 or flags.shape[1] != n:
            flags = np.ones((1, n))
        flags = flags.reshape(-1)[:n].astype(bool)
        dp = poses[:2] - states[:2]
        d = np.linalg.norm(dp, axis=0)
        eps = _wrap(poses[2] - states[2])
        dxu = np.zeros((2, n))
        approach = flags & (d > approach_radius)
        rotate = ~approach & (np.abs(eps) > rotation_error)
        if approach.any():
            dxu[:, approach] = si_to_uni(
                _clamp_columns(dp[:, approach], limit), states[:, approach]
            )
        dxu[1, rotate] = kw * eps[rotate]
        return dxu

    return pose_uni_hybrid_controller


# ---------------------------------------------------------------------------
# v2
# ---------------------------------------------------------------------------


def create_uni_position_controller(
    x_velocity_gain: float = 0.8,
    y_velocity_gain: float = 0.8,
    velocity_magnitude_limit: float = 0.15,
    projection_distance: float = 0.03,
) -> Callable[[Array, Array], Array]:
    """v2 unicycle position controller via the ℓ-projected point (no ω clip).

    Returns ``controller(states 3xN, poses 2xN) -> dxu 2xN``: the SI controller
    drives the point ℓ ahead of each robot to its goal, mapped back to (v, ω).
    """
    si = create_si_position_controller(x_velocity_gain, y_velocity_gain, velocity_magnitude_limit)
    si_to_uni, uni_to_si = create_si_to_uni_mapping_v2(projection_distance)

    def position_controller_uni(states: Array, poses: Array) -> Array:
        assert isinstance(states, np.ndarray) and states.ndim == 2 and states.shape[0] == 3, (
            f"states must be 3xN. Got {getattr(states, 'shape', type(states).__name__)}."
        )
        assert isinstance(poses, np.ndarray) and poses.ndim == 2 and poses.shape[0] == 2, (
            f"poses must be 2xN. Got {getattr(poses, 'shape', type(poses).__name__)}."
        )
        return si_to_uni(si(uni_to_si(states), poses), states)

    return position_controller_uni


def _check_pose_pair(states, poses) -> None:
    assert isinstance(states, np.ndarray) and states.ndim == 2 and states.shape[0] == 3, (
        f"states must be 3xN. Got {getattr(states, 'shape', type(states).__name__)}."
    )
    assert isinstance(poses, np.ndarray) and poses.ndim == 2 and poses.shape[0] == 3, (
        f"poses must be 3xN. Got {getattr(poses, 'shape', type(poses).__name__)}."
    )
    assert states.shape[1] == poses.shape[1], "states and poses must have the same N."


def create_pose_controller_clf(
    approach_angle_gain: float = 1,
    desired_angle_gain: float = 2.7,
    rotation_error_gain: float = 1,
    wheel_velocity_limit: float = 10.0,
    wheel_radius: float = 0.016,
    base_length: float = 0.105,
) -> Callable[[Array, Array], Array]:
    """v2 CLF pose controller, scaled uniformly so no wheel exceeds the limit (rad/s).

    The CLF law of v1 (with the α guard); then, per robot, if the largest wheel
    speed |D⁻¹(v, ω)| exceeds ``wheel_velocity_limit``, (v, ω) is scaled by
    limit / max, which keeps the curvature. ``base_length`` defaults to 0.105 m,
    as in v2 (the simulator itself uses 0.11 m).
    """
    gamma, k, h = float(approach_angle_gain), float(desired_angle_gain), float(rotation_error_gain)
    wlim, r, L = float(wheel_velocity_limit), float(wheel_radius), float(base_length)

    def controller_clf(states: Array, poses: Array) -> Array:
        _check_pose_pair(states, poses)
        dxu = _clf_pose_law(states, poses, gamma, k, h)
        wheels = np.vstack(((dxu[0] - L * dxu[1] / 2) / r, (dxu[0] + L * dxu[1] / 2) / r))
        peak = np.max(np.abs(wheels), axis=0)
        scale = np.where(peak > wlim, wlim / np.where(peak > 0, peak, 1.0), 1.0)
        return dxu * scale

    return controller_clf


def create_pose_controller_hybrid(
    linear_velocity_gain: float = 0.8,
    angular_velocity_limit: float = np.pi,
    velocity_magnitude_limit: float = 0.15,
    position_error: float = 0.03,
    position_epsilon: float = 0.01,
    rotation_error: float = 0.05,
) -> Callable[..., Array | tuple[Array, Array]]:
    """v2 hybrid pose controller with approach flags kept between calls.

    Returns ``controller(states, poses, in_approach_state=None)``. The flags live
    in the closure (reset to ones when N changes); given ``in_approach_state``
    (length-N array) that array is used, updated in place, and
    ``(dxu, in_approach_state)`` is returned instead of ``dxu``.
    Per robot (d in m, ε = wrap(θ_g - θ) in rad): approach with the v2 SI->uni map
    of the offset clamped to ``velocity_magnitude_limit`` while flagged and
    d > position_error - position_epsilon; else, if |ε| > rotation_error, set the
    flag to d > position_error and rotate with ω = 2ε; else stop.
    """
    si_to_uni = create_si_to_uni_dynamics_v2(linear_velocity_gain, angular_velocity_limit)
    limit = float(velocity_magnitude_limit)
    approach_radius = position_error - position_epsilon
    state = {"flags": np.ones(0)}

    def controller_hybrid(states: Array, poses: Array, in_approach_state: Array | None = None):
        _check_pose_pair(states, poses)
        n = states.shape[1]
        if in_approach_state is not None:
            flags = in_approach_state
        else:
            if state["flags"].shape != (n,):
                state["flags"] = np.ones(n)
            flags = state["flags"]
        dp = poses[:2] - states[:2]
        d = np.linalg.norm(dp, axis=0)
        eps = _wrap(poses[2] - states[2])
        flagged = np.asarray(flags).reshape(-1) != 0
        dxu = np.zeros((2, n))
        approach = flagged & (d > approach_radius)
        rotate = ~approach & (np.abs(eps) > rotation_error)
        if approach.any():
            dxu[:, approach] = si_to_uni(
                _clamp_columns(dp[:, approach], limit), states[:, approach]
            )
        flat = flags.reshape(-1)  # a view: updates land in the caller's array
        flat[rotate] = (d[rotate] > position_error).astype(flat.dtype)
        dxu[1, rotate] = 2.0 * eps[rotate]
        if in_approach_state is not None:
            return dxu, in_approach_state
        return dxu

    return controller_hybrid


def _parked(states: Array, poses: Array, position_error: float, rotation_error: float) -> Array:
    d = np.linalg.norm(poses[:2] - states[:2], axis=0)
    return (d < position_error) & (np.abs(_wrap(states[2] - poses[2])) < rotation_error)


def create_pose_parking_controller_clf(
    approach_angle_gain: float = 1,
    desired_angle_gain: float = 2.7,
    rotation_error_gain: float = 1,
    wheel_velocity_limit: float = 10.0,
    wheel_radius: float = 0.016,
    base_length: float = 0.105,
    position_error: float = 0.05,
    rotation_error: float = 0.2,
) -> Callable[[Array, Array], Array]:
    """v2 CLF pose controller that stops robots within the tolerances (strict, m / rad)."""
    clf = create_pose_controller_clf(
        approach_angle_gain,
        desired_angle_gain,
        rotation_error_gain,
        wheel_velocity_limit,
        wheel_radius,
        base_length,
    )

    def controller_parking_clf(states: Array, poses: Array) -> Array:
        dxu = clf(states, poses)
        dxu[:, _parked(states, poses, position_error, rotation_error)] = 0.0
        return dxu

    return controller_parking_clf


def create_pose_parking_controller_hybrid(
    linear_velocity_gain: float = 0.8,
    angular_velocity_limit: float = np.pi,
    velocity_magnitude_limit: float = 0.15,
    position_error: float = 0.05,
    position_epsilon: float = 0.01,
    rotation_error: float = 0.2,
) -> Callable[..., Array | tuple[Array, Array]]:
    """v2 hybrid pose controller that stops robots within the tolerances (strict)."""
    hybrid = create_pose_controller_hybrid(
        linear_velocity_gain,
        angular_velocity_limit,
        velocity_magnitude_limit,
        position_error,
        position_epsilon,
        rotation_error,
    )

    def controller_parking_hybrid(
        states: Array, poses: Array, in_approach_state: Array | None = None
    ):
        out = hybrid(states, poses, in_approach_state)
        dxu = out[0] if isinstance(out, tuple) else out
        dxu[:, _parked(states, poses, position_error, rotation_error)] = 0.0
        return out

    return controller_parking_hybrid


def __getattr__(name: str):
    # ``__all__`` (what a star import gives) depends on the importing script's
    # generation, and the official module's own imports resolve lazily: see _star.
    return _star.module_getattr(__name__, name)
