"""Tracking metrics (thesis 5.1.2, figures 5.4 and 5.5).

* :func:`distance_to_polyline`: position error of a robot to its planned curve
  (the exact distance to the densely sampled curve, metres);
* :func:`speeds`: speed over time from logged positions (m/s);
* :func:`follow_path`: one robot tracks a cell path on a ``Robotarium`` and the
  error and speed are recorded at every step (used by experiments 5.4 and 5.5);
* :func:`rectangle_path`: the closed rectangular cell path with 4 corners;
* :func:`plot_tracking`: the two-panel figure (error and speed against time).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rmpp.arena import Arena
from rmpp.environment import Cell
from rmpp.tracking import RobotariumSession, TrackingParams, WaypointTracker, platform_tools
from rmpp.trajectory import build_trajectory

__all__ = [
    "distance_to_polyline",
    "speeds",
    "rectangle_path",
    "TrackingRun",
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
        Time since the run began, s (T,).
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
    """

    label: str
    t: np.ndarray
    positions: np.ndarray
    error: np.ndarray
    speed: np.ndarray
    curve: np.ndarray
    duration_s: float

    def summary(self) -> dict:
        return {
            "label": self.label,
            "duration_s": round(self.duration_s, 3),
            "mean_error_m": float(np.mean(self.error)) if self.error.size else 0.0,
            "max_error_m": float(np.max(self.error)) if self.error.size else 0.0,
            "mean_speed_mps": float(np.mean(self.speed)) if self.speed.size else 0.0,
        }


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
) -> TrackingRun:
    """Drive robot 0 of ``session``'s Robotarium along ``path``; record error and speed.

    The robot first drives to the path's start (not recorded), then follows the
    waypoints with :class:`~rmpp.tracking.WaypointTracker`; the run ends when the
    last waypoint is reached.  Other robots (if any) hold still.
    ``on_step(poses)`` is called after every step (e.g. to log or draw).
    """
    tools = tools or platform_tools(session.robotarium, params)
    traj = build_trajectory(arena, path, points_per_cell)
    n = session.n
    poses = session.poses
    tracker = WaypointTracker(n, tools, params, hold=np.array(poses[:2], dtype=float))
    dt = tools.time_step

    def run(record: bool) -> tuple[list[float], list[np.ndarray]]:
        nonlocal poses
        ts: list[float] = []
        ps: list[np.ndarray] = []
        for k in range(max_steps):
            if tracker.idle(0) and np.hypot(*(poses[:2, 0] - tracker.hold_points[:, 0])) < (
                params.tolerance
            ):
                return ts, ps
            poses = session.step(tracker.step(poses))
            if on_step is not None:
                on_step(poses)
            if record:
                ts.append((k + 1) * dt)
                ps.append(np.array(poses[:2, 0]))
        raise RuntimeError(f"robot did not finish the path within {max_steps} steps")

    tracker.set_waypoints(0, traj.start[:, None])
    run(record=False)
    tracker.set_waypoints(0, traj.points[:, 1:])
    ts, ps = run(record=True)
    t = np.asarray(ts)
    pos = np.array(ps).T.reshape(2, -1)
    dense = traj.curve.dense(0.002)
    return TrackingRun(
        label=label,
        t=t,
        positions=pos,
        error=distance_to_polyline(pos, dense),
        speed=speeds(t, pos),
        curve=dense,
        duration_s=float(t[-1]) if t.size else 0.0,
    )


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
