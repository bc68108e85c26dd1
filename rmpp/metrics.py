"""Tracking metrics (thesis 5.1.2, figures 5.4 and 5.5).

* :func:`distance_to_polyline`: position error of a robot to its planned curve
  (the exact distance to the densely sampled curve, metres);
* :func:`speeds`: speed over time from logged positions (m/s);
* :func:`follow_path`: one robot tracks a cell path on a ``Robotarium`` and the
  error and speed are recorded at every step (used by experiments 5.4 and 5.5);
* :func:`rectangle_path`, :func:`rectangle_loop`: the closed rectangular cell path
  with 4 corners;
* :meth:`TrackingRun.checks`, :func:`tracking_summary`: a tracking run's computed
  verdict (lap completed, every checkpoint and corner within ``E_limit``, no cell
  off the path entered), recorded like a mission's;
* :func:`plot_tracking`: the two-panel figure (error and speed against time).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from rmpp.arena import Arena
from rmpp.curve_tracking import make_tracker
from rmpp.environment import Cell
from rmpp.tracking import (
    RobotariumSession,
    TrackingParams,
    WaypointTracker,
    limit_wheel_speeds,
    platform_tools,
)
from rmpp.trajectory import build_trajectory

__all__ = [
    "distance_to_polyline",
    "speeds",
    "rectangle_path",
    "rectangle_loop",
    "TrackingRun",
    "tracking_summary",
    "follow_path",
    "plot_tracking",
]


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (metres) from each column of ``points`` (``2 x T``) to a ``2 x M`` polyline."""
    pts = np.asarray(points, dtype=float).reshape(2, -1).T  # (T, 2)
    poly = np.asarray(polyline, dtype=float).reshape(2, -1).T  # (M, 2)
    if len(poly) == 1:
        return np.linalg.norm(pts - poly[0], axis=1)
    a, b = poly[:-1], poly[1:]
    ab = b - a
    denom = np.maximum((ab**2).sum(axis=1), 1e-18)
    out = np.full(len(pts), np.inf)
    # Chunked to bound memory at (chunk x M).
    for start in range(0, len(pts), 512):
        p = pts[start : start + 512, None, :]
        t = np.clip(((p - a) * ab).sum(axis=2) / denom, 0.0, 1.0)
        proj = a + t[:, :, None] * ab
        out[start : start + 512] = np.sqrt(((p - proj) ** 2).sum(axis=2)).min(axis=1)
    return out


def speeds(t: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Speed (m/s) at each sample from positions (``2 x T``) at times ``t`` (s)."""
    pos = np.asarray(positions, dtype=float).reshape(2, -1)
    t = np.asarray(t, dtype=float)
    if pos.shape[1] < 2:
        return np.zeros(pos.shape[1])
    d = np.linalg.norm(np.diff(pos, axis=1), axis=0) / np.maximum(np.diff(t), 1e-12)
    return np.concatenate([d[:1], d])


def rectangle_path(x0: int, y0: int, x1: int, y1: int) -> list[Cell]:
    """The closed rectangular cell loop with corners ``(x0, y0)`` and ``(x1, y1)``.

    The loop runs anticlockwise from ``(x0, y0)``; its 4 corner cells are turns.
    """
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"rectangle needs x1 > x0 and y1 > y0, got {(x0, y0, x1, y1)}")
    path = [(x, y0) for x in range(x0, x1 + 1)]
    path += [(x1, y) for y in range(y0 + 1, y1 + 1)]
    path += [(x, y1) for x in range(x1 - 1, x0 - 1, -1)]
    path += [(x0, y) for y in range(y1 - 1, y0 - 1, -1)]
    # Continue one cell past the start so the start corner is a turn too.
    path.append((x0 + 1, y0))
    return path


@dataclass
class TrackingRun:
    """One robot's run along a planned curve.

    Attributes
    ----------
    label:
        What varied (e.g. ``"E_limit = 0.05 m"``).
    t:
        Time since the run began, s (T,); ``t[0] = 0`` is the start pose.
    positions:
        Robot positions, metres (2, T).
    error:
        Distance to the planned curve, metres (T,).
    speed:
        Speed, m/s (T,).
    curve:
        The planned curve as a dense polyline (2, M).
    duration_s:
        Simulated time to reach the last waypoint, s.
    tolerance:
        The tracker's ``E_limit``, metres.
    completed:
        Whether the robot reached the last waypoint within the step limit.
    checkpoint_error:
        For every cell checkpoint of the path (the centre of a straight or end
        cell, the arc midpoint of a turn), the closest the recorded positions came
        to it, metres (K,).
    corner_error:
        The same for the checkpoints of the turn cells only (the rectangle's 4
        corners), metres.
    off_path_steps:
        Recorded positions that lie in a cell that is not on the path.
    """

    label: str
    t: np.ndarray
    positions: np.ndarray
    error: np.ndarray
    speed: np.ndarray
    curve: np.ndarray
    duration_s: float
    tolerance: float = float("nan")
    completed: bool = True
    checkpoint_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    corner_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    off_path_steps: int = 0

    def checks(self) -> dict[str, bool]:
        """The run's verdict, one entry per condition (all must hold).

        ``lap_completed``: the last waypoint was reached; ``checkpoints_reached``:
        every cell checkpoint was passed within ``E_limit``, recomputed from the
        recorded positions (not from the tracker's own bookkeeping);
        ``corners_reached``: the same for the turn cells, and there is at least
        one; ``stayed_in_path_cells``: the robot never entered a cell off its path
        (at cell level that cell could belong to another robot).
        """
        tol = self.tolerance
        return {
            "lap_completed": bool(self.completed),
            "checkpoints_reached": bool(self.checkpoint_error.size)
            and bool(np.all(self.checkpoint_error < tol)),
            "corners_reached": bool(self.corner_error.size)
            and bool(np.all(self.corner_error < tol)),
            "stayed_in_path_cells": self.off_path_steps == 0,
        }

    @property
    def satisfied(self) -> bool:
        return all(self.checks().values())

    def summary(self) -> dict:
        checks = self.checks()
        return {
            "label": self.label,
            "satisfied": all(checks.values()),
            "checks": checks,
            "tolerance_m": self.tolerance,
            "duration_s": round(self.duration_s, 3),
            "mean_error_m": float(np.mean(self.error)) if self.error.size else 0.0,
            "max_error_m": float(np.max(self.error)) if self.error.size else 0.0,
            "mean_speed_mps": float(np.mean(self.speed)) if self.speed.size else 0.0,
            "worst_checkpoint_error_m": (
                float(np.max(self.checkpoint_error)) if self.checkpoint_error.size else None
            ),
            "corner_error_m": [round(float(e), 4) for e in self.corner_error],
            "off_path_steps": int(self.off_path_steps),
        }


def tracking_summary(experiment: str, runs: Sequence[TrackingRun], **extra) -> dict:
    """The summary of a tracking experiment, shaped like a mission's.

    Top-level ``satisfied`` is True when every run's verdict holds
    (:meth:`TrackingRun.checks`); ``reason`` names the first failed condition of
    each failed run (or says that every run passed).
    """
    failed = [
        f"{run.label or f'run {k}'}: " + ", ".join(c for c, ok in run.checks().items() if not ok)
        for k, run in enumerate(runs)
        if not run.satisfied
    ]
    satisfied = bool(runs) and not failed
    if not runs:
        reason = "no tracking run"
    elif failed:
        reason = "failed: " + "; ".join(failed)
    else:
        reason = (
            f"all {len(runs)} laps completed, every checkpoint and corner within E_limit, "
            "no cell off the path entered"
        )
    return {
        "experiment": experiment,
        "satisfied": satisfied,
        "reason": reason,
        "runs": [run.summary() for run in runs],
        **extra,
    }


def rectangle_loop(arena: Arena, corner: Cell) -> list[Cell]:
    """:func:`rectangle_path` with one corner at ``corner`` and the opposite one mirrored.

    The rectangle is centred on the grid: its far corner is
    ``(W - 1 - x0, H - 1 - y0)``.
    """
    x0, y0 = (int(v) for v in corner)
    return rectangle_path(x0, y0, arena.width - 1 - x0, arena.height - 1 - y0)


#: Every lap starts within this distance of the path's start (m) and this angle of its
#: first direction (rad): laps run one after the other then start alike.
_START_TOLERANCE_M = 0.01
_START_HEADING_RAD = 0.05


def follow_path(
    session: RobotariumSession,
    arena: Arena,
    path: Sequence[Cell],
    *,
    points_per_cell: int,
    params: TrackingParams,
    label: str = "",
    max_steps: int = 20000,
    tools=None,
    on_step=None,
    trajectory: str = "arcs",
) -> TrackingRun:
    """Drive robot 0 of ``session``'s Robotarium along ``path``; record error and speed.

    The robot first drives to the path's start and turns to face along the path
    (not recorded), so every lap starts from the same pose whatever the previous
    lap left; then it follows the waypoints with
    :class:`~rmpp.tracking.WaypointTracker`.  The run ends when the last waypoint
    is reached, or after ``max_steps`` control steps of any phase (then
    ``completed`` is False and the verdict fails).  Other robots (if any) hold
    still.  ``on_step(poses)`` is called after every step (e.g. to log or draw).
    ``trajectory``: ``"arcs"`` (lines and arcs, waypoint tracking) or ``"spline"``
    (the B-spline of :mod:`rmpp.spline`, followed by
    :class:`~rmpp.curve_tracking.CurveTracker`).
    """
    tools = tools or platform_tools(session.robotarium, params)
    traj = build_trajectory(arena, path, points_per_cell, kind=trajectory)
    n = session.n
    poses = session.poses
    dt = tools.time_step
    ts: list[float] = []
    ps: list[np.ndarray] = []
    moves: list[int] = []  # spline: the moves still to give, one at each arrival

    def drive(tracker: WaypointTracker, record: bool) -> bool:
        """Step until robot 0 holds its last waypoint; False on the step limit."""
        nonlocal poses
        tol = tracker.params.tolerance
        by_move = record and trajectory == "spline"
        for _ in range(max_steps):
            if by_move:
                tracker.advance(poses)
                if tracker.idle(0) and moves:
                    # The next move is given at arrival, in the same step (as a mission does).
                    tracker.follow(0, traj, moves.pop(0))
                    tracker.advance(poses)
            near = np.hypot(*(poses[:2, 0] - tracker.hold_points[:, 0])) < tol
            if tracker.idle(0) and near:
                return True
            poses = session.step(tracker.commands(poses) if by_move else tracker.step(poses))
            if on_step is not None:
                on_step(poses)
            if record:
                ts.append(len(ts) * dt)
                ps.append(np.array(poses[:2, 0]))
        return False

    def face(heading: float) -> bool:
        """Turn robot 0 in place towards ``heading`` (rad); False on the step limit."""
        nonlocal poses
        for _ in range(max_steps):
            err = float(np.angle(np.exp(1j * (heading - poses[2, 0]))))
            if abs(err) < _START_HEADING_RAD:
                return True
            dxu = np.zeros((2, n))
            dxu[1, 0] = np.clip(
                2.0 * err, -params.angular_velocity_limit, params.angular_velocity_limit
            )
            dxu = np.nan_to_num(np.asarray(tools.barrier(dxu, poses), dtype=float))
            limit = params.wheel_margin * tools.max_wheel_velocity
            poses = session.step(
                limit_wheel_speeds(dxu, tools.wheel_radius, tools.base_length, limit)
            )
            if on_step is not None:
                on_step(poses)
        return False

    hold = np.array(poses[:2], dtype=float)
    approach_params = replace(params, tolerance=min(params.tolerance, _START_TOLERANCE_M))
    approach = WaypointTracker(n, tools, approach_params, hold=hold)
    approach.set_waypoints(0, traj.start[:, None])
    first = traj.points[:, 1] - traj.points[:, 0] if traj.points.shape[1] > 1 else np.zeros(2)
    completed = drive(approach, record=False)
    if completed and np.hypot(*first) > 0:
        completed = face(float(np.arctan2(first[1], first[0])))
    if completed:
        tracker = make_tracker(trajectory, n, tools, params, hold=np.array(poses[:2], dtype=float))
        if trajectory == "spline":
            # Move by move, as the mission grants them (each stops at its end unless the
            # next one is already given: here it always is, at arrival).
            moves[:] = range(len(traj.moves))
            if moves:
                tracker.follow(0, traj, moves.pop(0))
        else:
            tracker.set_waypoints(0, traj.points[:, 1:])
        # The start pose is sample 0: the tracker may pop the first waypoint from it.
        ts.append(0.0)
        ps.append(np.array(poses[:2, 0]))
        completed = drive(tracker, record=True)
    t = np.asarray(ts)
    pos = np.array(ps).T.reshape(2, -1)
    dense = traj.curve.dense(0.002)
    curve = traj.curve
    checkpoints = curve.points_at(curve.checkpoints)
    corners = curve.points_at(curve.checkpoints[curve.arc_cells])
    on_path = {tuple(c) for c in path}
    off_path = sum(cell not in on_path for cell in arena.cells_of(pos)) if pos.size else 0
    return TrackingRun(
        label=label,
        t=t,
        positions=pos,
        error=distance_to_polyline(pos, dense) if pos.size else np.zeros(0),
        speed=speeds(t, pos),
        curve=dense,
        duration_s=float(t[-1]) if t.size else 0.0,
        tolerance=float(params.tolerance),
        completed=completed,
        checkpoint_error=_closest_approach(checkpoints, pos),
        corner_error=_closest_approach(corners, pos),
        off_path_steps=int(off_path),
    )


def _closest_approach(targets: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """For each column of ``targets`` (2 x K), the least distance to any of ``positions``."""
    if positions.size == 0:
        return np.full(targets.shape[1], np.inf)
    d = np.linalg.norm(targets.T[:, None, :] - positions.T[None, :, :], axis=2)
    return d.min(axis=1)


def plot_tracking(runs: Sequence[TrackingRun], title: str, path: str | Path) -> Path:
    """Position error and speed against time, one line per run (thesis 5.4 / 5.5)."""
    import matplotlib.pyplot as plt

    fig, (ax_e, ax_v) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for run in runs:
        ax_e.plot(run.t, run.error * 100, lw=1, label=run.label)
        ax_v.plot(run.t, run.speed * 100, lw=1, label=run.label)
    ax_e.set_ylabel("error to curve (cm)")
    ax_v.set_ylabel("speed (cm/s)")
    ax_v.set_xlabel("time (s)")
    ax_e.set_title(title)
    ax_e.legend(fontsize=8)
    ax_e.grid(alpha=0.3)
    ax_v.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
