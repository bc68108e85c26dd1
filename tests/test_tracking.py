"""Waypoint tracking on the rps_compat simulator (both API generations)."""

from __future__ import annotations

import numpy as np
import pytest

import rps_compat.robotarium as robotarium
from rmpp.arena import Arena
from rmpp.metrics import (
    TrackingRun,
    distance_to_polyline,
    follow_path,
    rectangle_path,
    speeds,
    tracking_summary,
)
from rmpp.tracking import (
    RobotariumSession,
    TrackingParams,
    WaypointTracker,
    api_generation,
    limit_wheel_speeds,
    platform_tools,
    wheel_speeds,
)
from rmpp.trajectory import build_trajectory

ARENA = Arena(8, 5, secure_area=0.1)


def _robotarium(gen, cells):
    init = ARENA.initial_poses(cells)
    if gen == "v1":
        return robotarium.Robotarium(len(cells), False, False, init)
    return robotarium.Robotarium(
        number_of_robots=len(cells),
        show_figure=False,
        sim_in_real_time=False,
        initial_conditions=init,
        skip_initialization=True,
    )


def _counts(r):
    errors = r._errors
    if api_generation(r) == "v1":
        return (
            max(errors.get("collision", {0: 0}).values()),
            max(errors.get("boundary", {0: 0}).values()),
            errors.get("actuator", 0),
        )
    return (
        errors.get("robots_too_close", 0),
        errors.get("robots_outside_boundaries", 0),
        errors.get("exceeded_actuator_limits", 0),
    )


@pytest.mark.parametrize("gen", ["v1", "v2"])
def test_every_waypoint_reached_below_tolerance_without_actuator_warnings(gen):
    r = _robotarium(gen, [(1, 1)])
    assert api_generation(r) == gen
    session = RobotariumSession(r)
    params = TrackingParams(tolerance=0.03)
    tools = platform_tools(r, params)
    traj = build_trajectory(ARENA, [(1, 1), (2, 1), (3, 1), (3, 2), (3, 3), (2, 3)], 4)
    tracker = WaypointTracker(1, tools, params, hold=session.poses[:2])
    tracker.set_waypoints(0, traj.points[:, 1:])
    closest = np.full(traj.points.shape[1] - 1, np.inf)
    for _ in range(3000):
        if tracker.idle(0):
            break
        before = tracker.reached_count[0]
        dxu = tracker.step(session.poses)
        # The reached count only grows when the robot is within tolerance of that point.
        for j in range(before, tracker.reached_count[0]):
            closest[j] = np.hypot(*(traj.points[:, 1 + j] - session.poses[:2, 0]))
        phi = wheel_speeds(dxu, tools.wheel_radius, tools.base_length)
        assert np.abs(phi).max() <= tools.max_wheel_velocity
        session.step(dxu)
    tracker.advance(session.poses)
    assert tracker.idle(0)
    assert np.all(closest < params.tolerance)
    assert np.hypot(*(session.poses[:2, 0] - traj.goal)) < params.tolerance
    assert _counts(r) == (0, 0, 0)


def test_waiting_robot_holds_its_position():
    r = _robotarium("v2", [(1, 1), (5, 3)])
    session = RobotariumSession(r)
    params = TrackingParams(tolerance=0.03)
    tracker = WaypointTracker(2, platform_tools(r, params), params, hold=session.poses[:2])
    traj = build_trajectory(ARENA, [(1, 1), (2, 1), (3, 1)], 5)
    tracker.set_waypoints(0, traj.points[:, 1:])
    start1 = session.poses[:2, 1].copy()
    for _ in range(400):
        session.step(tracker.step(session.poses))
        assert np.hypot(*(session.poses[:2, 1] - start1)) < 1e-9
    assert tracker.idle(0) and tracker.idle(1)


def test_wheel_limit_scaling_preserves_curvature():
    dxu = np.array([[0.2, 0.1, 0.0, 0.05], [3.0, -5.0, 4.0, 0.1]])
    out = limit_wheel_speeds(dxu, 0.016, 0.11, 12.5)
    assert np.abs(wheel_speeds(out, 0.016, 0.11)).max() <= 12.5 + 1e-9
    # Same direction in (v, omega): only a positive scale per robot.
    for i in range(dxu.shape[1]):
        nz = dxu[:, i] != 0
        s = out[nz, i] / dxu[nz, i]
        assert np.all(s > 0) and np.allclose(s, s[0])
    assert np.allclose(out[:, 3], dxu[:, 3])  # within limits: unchanged


def test_tracking_params_are_validated():
    with pytest.raises(ValueError, match="tolerance"):
        TrackingParams(tolerance=0)
    with pytest.raises(ValueError, match="velocity_limit"):
        TrackingParams(velocity_limit=0.5)


def test_distance_to_polyline_matches_a_known_geometry():
    square = np.array([[0, 1, 1, 0, 0], [0, 0, 1, 1, 0]], dtype=float)
    pts = np.array([[0.5, 0.5, 2.0, -1.0], [0.5, -0.25, 0.5, -1.0]])
    assert np.allclose(distance_to_polyline(pts, square), [0.5, 0.25, 1.0, np.sqrt(2)])
    t = np.arange(5) * 0.5
    pos = np.vstack([0.1 * t, np.zeros(5)])
    assert np.allclose(speeds(t, pos), 0.1)


def test_smaller_tolerance_tracks_closer_on_the_rectangle():
    r = _robotarium("v2", [(1, 1)])
    session = RobotariumSession(r)
    path = rectangle_path(1, 1, 4, 3)
    runs = [
        follow_path(session, ARENA, path, points_per_cell=4, params=TrackingParams(tolerance=tol))
        for tol in (0.02, 0.08)
    ]
    assert runs[0].error.mean() < runs[1].error.mean()
    assert runs[0].error.max() < 0.03  # never far from the curve
    assert runs[0].duration_s > runs[1].duration_s  # tighter tolerance, slower lap
    assert _counts(r) == (0, 0, 0)


def test_lap_verdict_holds_on_a_full_lap_and_fails_on_a_cut_one():
    r = _robotarium("v2", [(1, 1)])
    session = RobotariumSession(r)
    path = rectangle_path(1, 1, 4, 3)
    params = TrackingParams(tolerance=0.04)
    full = follow_path(session, ARENA, path, points_per_cell=4, params=params)
    assert full.satisfied and all(full.checks().values())
    assert full.t[0] == 0.0 and full.corner_error.size == 4
    # Independent oracle: the corners are the arc midpoints of the 4 turn cells, each
    # the cell's checkpoint; recompute the closest approach by brute force.
    curve = build_trajectory(ARENA, path, 4).curve
    corners = curve.points_at(curve.checkpoints[curve.arc_cells])
    brute = [
        min(np.hypot(*(full.positions[:, k] - corners[:, j])) for k in range(full.t.size))
        for j in range(4)
    ]
    assert np.allclose(full.corner_error, brute)
    assert {ARENA.cell_of(corners[:, j]) for j in range(4)} == {(1, 1), (4, 1), (4, 3), (1, 3)}

    cut = follow_path(session, ARENA, path, points_per_cell=4, params=params, max_steps=60)
    checks = cut.checks()
    assert not cut.satisfied and not checks["lap_completed"]
    assert not checks["checkpoints_reached"]  # the far checkpoints were never passed
    summary = tracking_summary("probe", [full, cut])
    assert summary["satisfied"] is False and "lap_completed" in summary["reason"]
    assert tracking_summary("probe", [full])["satisfied"] is True


def test_lap_verdict_catches_a_corner_missed_and_a_cell_off_the_path():
    t = np.array([0.0, 0.1])
    run = TrackingRun(
        "probe",
        t,
        np.zeros((2, 2)),
        np.zeros(2),
        np.zeros(2),
        np.zeros((2, 2)),
        0.1,
        tolerance=0.03,
        checkpoint_error=np.array([0.01, 0.02]),
        corner_error=np.array([0.01, 0.031]),
    )
    assert run.checks() == {
        "lap_completed": True,
        "checkpoints_reached": True,
        "corners_reached": False,
        "stayed_in_path_cells": True,
    }
    run.corner_error = np.array([0.01, 0.02])
    assert run.satisfied
    run.off_path_steps = 3
    assert run.checks()["stayed_in_path_cells"] is False and not run.satisfied
    run.off_path_steps, run.corner_error = 0, np.zeros(0)  # no corner at all is no verdict
    assert run.checks()["corners_reached"] is False


def test_tracking_params_take_the_optional_execution_fields():
    from types import SimpleNamespace

    from rmpp.robotarium_setup import tracking_params

    def scenario(**execution):
        return SimpleNamespace(execution=SimpleNamespace(tolerance_m=0.04, **execution))

    default = TrackingParams()
    p = tracking_params(scenario())
    assert (p.tolerance, p.velocity_limit, p.gain) == (0.04, default.velocity_limit, default.gain)
    p = tracking_params(scenario(velocity_limit_mps=0.1, position_gain=None))
    assert (p.velocity_limit, p.gain) == (0.1, default.gain)
    p = tracking_params(scenario(velocity_limit_mps=0.1, position_gain=2.0), tolerance=0.02)
    assert (p.tolerance, p.velocity_limit, p.gain) == (0.02, 0.1, 2.0)


def _fake_rps(monkeypatch, calls):
    """An ``rps`` package whose utilities are rps_compat's, recording controller builds."""
    import importlib
    import sys
    import types

    monkeypatch.setitem(sys.modules, "rps", types.ModuleType("rps"))
    monkeypatch.setitem(sys.modules, "rps.utilities", types.ModuleType("rps.utilities"))
    for name in ("controllers", "transformations", "barrier_certificates"):
        real = importlib.import_module(f"rps_compat.utilities.{name}")
        fake = types.ModuleType(f"rps.utilities.{name}")
        fake.__dict__.update({k: v for k, v in vars(real).items() if not k.startswith("__")})
        monkeypatch.setitem(sys.modules, f"rps.utilities.{name}", fake)
    fake = sys.modules["rps.utilities.controllers"]
    real_create = fake.create_si_position_controller

    def create(**kwargs):
        calls.append("rps")
        return real_create(**kwargs)

    fake.create_si_position_controller = create


def test_a_robotarium_class_from_elsewhere_gets_rps_first_then_rps_compat(monkeypatch):
    """A user's subclass (module outside rps / rps_compat) on the server must get rps."""
    import sys

    base = type(_robotarium("v2", [(0, 0)]))
    wrapped = type("MyRobotarium", (base,), {"__module__": "my_lab.robots"})
    r = wrapped(
        number_of_robots=1,
        show_figure=False,
        sim_in_real_time=False,
        initial_conditions=ARENA.initial_poses([(0, 0)]),
        skip_initialization=True,
    )
    calls: list[str] = []
    _fake_rps(monkeypatch, calls)
    tools = platform_tools(r)
    assert calls == ["rps"] and tools.generation == "v2"
    # Without rps (a local machine), rps_compat's functions.
    monkeypatch.setitem(sys.modules, "rps", None)
    for name in ("controllers", "transformations", "barrier_certificates"):
        monkeypatch.delitem(sys.modules, f"rps.utilities.{name}")
    monkeypatch.delitem(sys.modules, "rps.utilities")
    tools = platform_tools(r)
    assert calls == ["rps"]
    assert tools.barrier.__module__.startswith("rps_compat")


@pytest.mark.parametrize("kind", ["arcs", "spline"])
def test_settle_counts_the_moves_waypoints_reached_and_holds_the_last(kind):
    """The driver's settle (a robot held short of its move's end inside its new cell):
    the queue empties, the robot holds the move's last waypoint, which is its target."""
    from rmpp.curve_tracking import make_tracker

    r = _robotarium("v2", [(1, 1), (3, 3)])
    tools = platform_tools(r)
    tracker = make_tracker(kind, 2, tools, TrackingParams(), ARENA.cell_centers([(1, 1), (3, 3)]))
    points = np.array([[0.1, 0.2, 0.3], [0.0, 0.0, 0.05]])
    tracker.set_waypoints(0, points)
    assert tracker.remaining(0) == 3 and not tracker.idle(0)
    tracker.settle(0)
    assert tracker.idle(0) and tracker.reached_count[0] == 3
    assert np.allclose(tracker.hold_points[:, 0], points[:, -1])
    assert np.allclose(tracker.targets[:, 0], points[:, -1])
    tracker.settle(1)  # nothing queued: nothing changes
    assert tracker.reached_count[1] == 0
    assert np.allclose(tracker.targets[:, 1], tracker.hold_points[:, 1])
