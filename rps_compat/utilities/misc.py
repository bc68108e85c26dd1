"""Helpers of both API generations: initial poses, goal checks, sizes in metres.

v1 names: ``generate_initial_conditions``, ``at_pose``, ``at_position``,
``determine_marker_size``, ``determine_font_size``.
v2 names: ``determine_font_size``, ``generate_initial_poses``,
``generate_random_poses``, ``generate_random_positions``, ``create_at_pose``,
``create_at_position``, ``rotation_matrix``, ``unique_filename``.

``determine_font_size`` exists in both with different formulas; it follows the
generation of the Robotarium object it is given.

Differences from the originals:

- v1 ``at_position`` raised NameError on every call (an assertion referred to
  an undefined name); here it works as documented: the ``np.nonzero`` tuple of
  robots within ``position_error`` of their point.
- Random draws use :func:`rps_compat.api.rng` (seedable), not numpy's global
  state (v1). The v2 staging slots use Python's ``random.sample`` on the global
  ``random`` state, as the server does (``rps_compat.seed`` seeds it too). The draw budgets
  and the exceptions on failure are the originals' (v1: 200 candidate draws,
  RuntimeError; v2: 10 000 draws, AssertionError).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from rps_compat import _star
from rps_compat.api import python_random, rng

_NUMBER = (int, float)


def _is_number(x: object) -> bool:
    return isinstance(x, _NUMBER) and not isinstance(x, bool)


def _is_int(x: object) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _wrap(a):
    return np.arctan2(np.sin(a), np.cos(a))


def _sample_spaced(n: int, spacing: float, width: float, height: float, budget: int) -> np.ndarray:
    """Rejection-sample up to ``n`` points in the centred box, pairwise >= spacing apart.

    Returns the accepted points (2xK, K <= n) after at most ``budget`` candidate draws.
    """
    g = rng()
    pts = np.empty((2, n))
    k = 0
    # Candidates come in batches (fewer generator calls) but are accepted one by
    # one in draw order, so the budget counts single candidates as documented.
    draws = 0
    spacing2 = spacing * spacing
    while k < n and draws < budget:
        batch = min(budget - draws, 64)
        cand = np.column_stack(
            (g.uniform(-width / 2, width / 2, batch), g.uniform(-height / 2, height / 2, batch))
        )
        for c in cand:
            draws += 1
            if k == 0 or np.min(np.sum((pts[:, :k].T - c) ** 2, axis=1)) >= spacing2:
                pts[:, k] = c
                k += 1
                if k == n:
                    break
    return pts[:, :k]


# ---------------------------------------------------------------------------
# v1
# ---------------------------------------------------------------------------


def generate_initial_conditions(
    N: int, spacing: float = 0.3, width: float = 3, height: float = 1.8
) -> np.ndarray:
    """v1: random 3xN poses in [-w/2, w/2] x [-h/2, h/2], at least ``spacing`` m apart.

    Parameters
    ----------
    N : int
        Number of robots, > 0.
    spacing, width, height : float
        Minimum pairwise distance and box size, m, all > 0.

    Returns
    -------
    numpy.ndarray
        3xN poses; headings uniform in [-π, π] rad.

    Raises
    ------
    AssertionError
        Bad argument types or values.
    ValueError
        ``N > floor(width * height / spacing**2)`` ("Cannot fit ...").
    RuntimeError
        Rejection sampling used its budget of 200 draws ("Could not generate ...").
    """
    assert _is_int(N), (
        f"In the function generate_initial_conditions, the number of robots (N) must be an "
        f"integer. Received type {type(N).__name__}."
    )
    for name, val in (("spacing", spacing), ("width", width), ("height", height)):
        assert _is_number(val), (
            f"In the function generate_initial_conditions, {name} must be an integer or float. "
            f"Received type {type(val).__name__}."
        )
    assert N > 0, (
        f"In the function generate_initial_conditions, the number of robots (N) must be "
        f"positive. Received {N}."
    )
    for name, val in (("spacing", spacing), ("width", width), ("height", height)):
        assert val > 0, (
            f"In the function generate_initial_conditions, {name} must be positive. Received {val}."
        )
    capacity = int(np.floor(width * height / spacing**2))
    if N > capacity:
        raise ValueError(
            f"Cannot fit {N} robots with spacing {spacing} in a {width} x {height} area "
            f"(at most {capacity})."
        )
    pts = _sample_spaced(N, spacing, width, height, budget=200)
    if pts.shape[1] < N:
        raise RuntimeError(
            f"Could not generate enough points with the given spacing: placed "
            f"{pts.shape[1]} of {N} robots in 200 draws."
        )
    theta = rng().uniform(-np.pi, np.pi, N)
    return np.vstack((pts, theta))


def _check_states_goals(fn: str, states: object, goals: object, goal_name: str, rows: int):
    assert isinstance(states, np.ndarray), (
        f"In the function {fn}, the robot states (states) must be a numpy ndarray. "
        f"Received type {type(states).__name__}."
    )
    assert isinstance(goals, np.ndarray), (
        f"In the function {fn}, the goals ({goal_name}) must be a numpy ndarray. "
        f"Received type {type(goals).__name__}."
    )
    assert states.ndim == 2 and states.shape[0] >= rows, (
        f"In the function {fn}, states must be {3 if rows == 3 else '(2 or 3)'}xN. "
        f"Received shape {states.shape}."
    )
    assert goals.ndim == 2 and goals.shape[0] == rows, (
        f"In the function {fn}, {goal_name} must be {rows}xN. Received shape {goals.shape}."
    )
    assert states.shape[1] == goals.shape[1], (
        f"In the function {fn}, states and {goal_name} must have the same number of columns "
        f"(robots). Received {states.shape[1]} and {goals.shape[1]}."
    )


def at_pose(
    states: np.ndarray, poses: np.ndarray, position_error: float = 0.05, rotation_error: float = 0.2
) -> tuple[np.ndarray, ...]:
    """v1: which robots are within ``position_error`` m and ``rotation_error`` rad of their pose.

    Returns
    -------
    tuple of numpy.ndarray
        ``np.nonzero`` of the done mask (one index array). Scripts test
        ``np.size(at_pose(x, goals)) != N``.
    """
    _check_states_goals("at_pose", states, poses, "poses", 3)
    assert states.shape == poses.shape, (
        f"In the function at_pose, states and poses must have the same shape. Received "
        f"{states.shape} and {poses.shape}."
    )
    for name, val in (("position_error", position_error), ("rotation_error", rotation_error)):
        assert _is_number(val), (
            f"In the function at_pose, {name} must be an integer or float. Received type "
            f"{type(val).__name__}."
        )
    rot = np.abs(_wrap(states[2] - poses[2]))
    dist = np.linalg.norm(states[:2] - poses[:2], axis=0)
    return np.nonzero((rot <= rotation_error) & (dist <= position_error))


def at_position(
    states: np.ndarray, points: np.ndarray, position_error: float = 0.02
) -> tuple[np.ndarray, ...]:
    """v1 (fixed): ``np.nonzero`` tuple of robots within ``position_error`` m of their point.

    ``states`` is 2xN or 3xN (only x, y are used); ``points`` is 2xN.
    """
    _check_states_goals("at_position", states, points, "points", 2)
    assert _is_number(position_error), (
        f"In the function at_position, position_error must be an integer or float. Received "
        f"type {type(position_error).__name__}."
    )
    dist = np.linalg.norm(states[:2] - points, axis=0)
    return np.nonzero(dist <= position_error)


def determine_marker_size(robotarium_instance, marker_size_meters: float) -> float:
    """v1: scatter marker area (points²) that spans ``marker_size_meters`` on ``r.axes``.

    ``(X_px * m / 3.2) ** 2`` with X_px the display x of the data point (3.2, 2.0).
    """
    ax = robotarium_instance.axes
    b = robotarium_instance.boundaries
    x_px = ax.transData.transform((b[2], b[3]))[0]
    return float((x_px * marker_size_meters / b[2]) ** 2)


def determine_font_size(robotarium_instance, font_height_meters: float) -> float:
    """Font size (points) whose height is ``font_height_meters`` on the figure.

    v1 instance: (axes height in pixels / 3.2) * h (the original divides by the
    arena *width*). v2 instance: draws the canvas, then (figure height in pixels)
    * h / 2.0; needs ``show_figure=True`` (AttributeError otherwise, as in v2).
    """
    if getattr(robotarium_instance, "_api_generation", "v2") == "v1":
        ax = robotarium_instance.axes
        height_px = ax.get_window_extent().height
        return float(height_px / robotarium_instance.boundaries[2] * font_height_meters)
    fig = robotarium_instance._fig
    fig.canvas.draw()
    height_px = fig.get_size_inches()[1] * fig.dpi
    return float(height_px * font_height_meters / 2.0)


# ---------------------------------------------------------------------------
# v2
# ---------------------------------------------------------------------------


def generate_initial_poses(N: int, width: float = 3.0, height: float = 1.0) -> np.ndarray:
    """v2: ``N`` of the 22 charger slots, drawn without replacement.

    11 x positions evenly spaced on [-w/2, w/2], rows at y = -h/2 (heading +π/2)
    and y = +h/2 (heading -π/2), so every robot faces into the arena.  As on the
    server, the slots are drawn with Python's ``random.sample`` from the list
    ordered x first, bottom row before top row at each x: the same ``random``
    state gives the same slots.  ``rps_compat.seed(k)`` / ``RPS_COMPAT_SEED=k``
    seed that state too (:func:`rps_compat.api.python_random`).

    Raises
    ------
    ValueError
        ``N > 22`` or ``N < 0`` ("Sample larger than population or is negative").
    """
    xs = np.linspace(-width / 2, width / 2, 11)
    slots = [
        [float(x), y, np.pi / 2 if y < 0 else -np.pi / 2]
        for x in xs
        for y in (-height / 2, height / 2)
    ]
    if not 0 <= N <= len(slots):
        raise ValueError("Sample larger than population or is negative")
    drawn = python_random().sample(slots, N)
    return np.array(drawn, dtype=float).reshape(N, 3).T


def _check_random_args(fn: str, N, spacing, width, height) -> None:
    assert _is_int(N) and N > 0, f"N must be a positive integer. Got {N!r}."
    assert _is_number(spacing) and spacing > 0, f"spacing must be positive. Got {spacing!r}."
    assert _is_number(width) and width > 0, f"width must be positive. Got {width!r}."
    assert _is_number(height) and height > 0, f"height must be positive. Got {height!r}."
    capacity = int(np.floor(width * height / spacing**2))
    assert N <= capacity, (
        f"Cannot fit {N} robots with spacing {spacing} in a {width} x {height} area "
        f"(at most {capacity})."
    )


def generate_random_positions(
    N: int, spacing: float = 0.5, width: float = 3.0, height: float = 1.8
) -> np.ndarray:
    """v2: 2xN random positions, pairwise >= ``spacing`` m apart, 10 000-draw budget."""
    _check_random_args("generate_random_positions", N, spacing, width, height)
    pts = _sample_spaced(N, spacing, width, height, budget=10_000)
    assert pts.shape[1] == N, (
        f"Could not place {N} robots with spacing {spacing} in a {width} x {height} area "
        f"(placed {pts.shape[1]} in 10000 draws)."
    )
    return pts


def generate_random_poses(
    N: int, spacing: float = 0.5, width: float = 3.0, height: float = 1.8
) -> np.ndarray:
    """v2: 3xN random poses: :func:`generate_random_positions` + headings in [-π, π)."""
    pts = generate_random_positions(N, spacing, width, height)
    return np.vstack((pts, rng().uniform(-np.pi, np.pi, N)))


def create_at_pose(
    position_error: float = 0.05, rotation_error: float = 0.2
) -> Callable[[np.ndarray, np.ndarray], tuple[bool, np.ndarray]]:
    """v2: checker ``(states, poses) -> (all_done, done_mask)``, both 3xN.

    A robot is done when ‖Δp‖ <= ``position_error`` (m) and
    |wrap(θ - θ_g)| <= ``rotation_error`` (rad).
    """

    def check_at_pose(states: np.ndarray, poses: np.ndarray) -> tuple[bool, np.ndarray]:
        assert isinstance(states, np.ndarray) and states.ndim == 2 and states.shape[0] == 3, (
            f"states must be 3xN. Got {getattr(states, 'shape', type(states).__name__)}."
        )
        assert isinstance(poses, np.ndarray) and poses.ndim == 2 and poses.shape[0] == 3, (
            f"poses must be 3xN. Got {getattr(poses, 'shape', type(poses).__name__)}."
        )
        assert states.shape[1] == poses.shape[1], "states and poses must have the same N."
        dist = np.linalg.norm(states[:2] - poses[:2], axis=0)
        rot = np.abs(_wrap(states[2] - poses[2]))
        done = (dist <= position_error) & (rot <= rotation_error)
        return bool(np.all(done)), done

    return check_at_pose


def create_at_position(
    position_error: float = 0.05,
) -> Callable[[np.ndarray, np.ndarray], tuple[bool, np.ndarray]]:
    """v2: checker ``(states, positions) -> (all_done, done_mask)``.

    ``states`` has at least 2 rows, ``positions`` is 2xN; done when ‖Δp‖ <= error (m).
    """

    def check_at_position(states: np.ndarray, positions: np.ndarray) -> tuple[bool, np.ndarray]:
        assert isinstance(states, np.ndarray) and states.ndim == 2 and states.shape[0] >= 2, (
            f"states must have at least 2 rows. Got "
            f"{getattr(states, 'shape', type(states).__name__)}."
        )
        assert (
            isinstance(positions, np.ndarray) and positions.ndim == 2 and positions.shape[0] == 2
        ), f"positions must be 2xN. Got {getattr(positions, 'shape', type(positions).__name__)}."
        assert states.shape[1] == positions.shape[1], "states and positions must have the same N."
        done = np.linalg.norm(states[:2] - positions, axis=0) <= position_error
        return bool(np.all(done)), done

    return check_at_position


def rotation_matrix(theta) -> np.ndarray:
    """v2: 3x3xK stack of homogeneous planar rotations, one per angle (rad)."""
    th = np.atleast_1d(np.asarray(theta, dtype=float)).ravel()
    c, s = np.cos(th), np.sin(th)
    out = np.zeros((3, 3, th.size))
    out[0, 0], out[0, 1], out[1, 0], out[1, 1], out[2, 2] = c, -s, s, c, 1.0
    return out


def unique_filename(file_name: str) -> str:
    """v2: ``"{file_name}_{YYYY_mm_dd_HH_MM_SS}.npy"`` in local time."""
    return f"{file_name}_{time.strftime('%Y_%m_%d_%H_%M_%S')}.npy"


def __getattr__(name: str):
    # ``__all__`` (what a star import gives) depends on the importing script's
    # generation, and the official module's own imports resolve lazily: see _star.
    return _star.module_getattr(__name__, name)
