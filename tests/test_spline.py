"""Curvature-continuous trajectories: the B-spline stays in its cells, the speed profile
respects the robot's limits, and robots following it finish their laps and missions."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rmpp.arena import Arena
from rmpp.speed_profile import SpeedLimits, speed_profile
from rmpp.spline import DEFAULT_MARGIN, spline_curve
from rmpp.trajectory import build_trajectory

ARENA = Arena(8, 5, secure_area=0.1)
FLAT = Arena(6, 4, secure_area=0.0, bounds=(0.0, 3.0, 0.0, 1.0))  # 0.5 x 0.25 m cells
STEPS = [(1, 0), (-1, 0), (0, 1), (0, -1)]


@st.composite
def walks(draw, arena=ARENA, max_len=16, allow_wait=True):
    """Random 4-adjacent walks on the grid, possibly with waits and doubling back."""
    x, y = draw(st.integers(0, arena.width - 1)), draw(st.integers(0, arena.height - 1))
    path = [(x, y)]
    for _ in range(draw(st.integers(0, max_len))):
        options = [(x + dx, y + dy) for dx, dy in STEPS if arena.contains((x + dx, y + dy))]
        if allow_wait:
            options.append((x, y))
        x, y = draw(st.sampled_from(options))
        path.append((x, y))
    return path


def _held_box(arena: Arena, a, b):
    """The rectangle of two 4-adjacent cells, from their corners (test's own oracle)."""
    corners = []
    for c in (a, b):
        x0, y0, w, h = arena.cell_rect(c)
        corners += [(x0, y0), (x0 + w, y0 + h)]
    xs, ys = zip(*corners)
    return min(xs), max(xs), min(ys), max(ys)


@settings(max_examples=150, deadline=None)
@given(st.sampled_from([ARENA, FLAT]), st.data())
def test_every_move_stays_inside_the_two_cells_it_holds(arena, data):
    path = data.draw(walks(arena=arena))
    margin = data.draw(st.sampled_from([0.0, DEFAULT_MARGIN, 0.25]))
    pull = data.draw(st.sampled_from([0.0, 0.5, 0.9]))
    curve = spline_curve(arena, path, margin=margin, pull=pull)
    m = margin * min(arena.cell_size)
    cells = curve.cells
    assert len(curve.checkpoints) == len(cells)
    assert np.all(np.diff(curve.checkpoints) > 0)
    for k in range(len(cells) - 1):
        s = np.arange(curve.checkpoints[k], curve.checkpoints[k + 1], 0.001)
        p = curve.points_at(np.append(s, curve.checkpoints[k + 1]))
        x0, x1, y0, y1 = _held_box(arena, cells[k], cells[k + 1])
        tol = 1e-9
        assert np.all(p[0] >= x0 + m - tol) and np.all(p[0] <= x1 - m + tol), (k, cells)
        assert np.all(p[1] >= y0 + m - tol) and np.all(p[1] <= y1 - m + tol), (k, cells)
    # Each checkpoint lies in its own cell, the ends on the centres.
    for c, pt in zip(cells, curve.points_at(curve.checkpoints).T):
        assert arena.cell_of(pt) == c
    assert np.allclose(curve.points_at([0.0])[:, 0], arena.cell_center(cells[0]))
    assert np.allclose(curve.points_at([curve.length])[:, 0], arena.cell_center(cells[-1]))


@settings(max_examples=60, deadline=None)
@given(walks(allow_wait=False))
def test_curvature_is_continuous_where_the_robot_moves(path):
    curve = spline_curve(ARENA, path)
    assume(curve.length >= 0.05)
    # Where the path doubles back the curve has a cusp: the robot stops there and turns
    # on the spot (the speed profile plans a stop at every move's end), so the
    # curvature need not be continuous within a few centimetres of it.
    cells = curve.cells
    cusps = [curve.checkpoints[i] for i in range(1, len(cells) - 1) if cells[i - 1] == cells[i + 1]]

    def fd_curvature(h):
        """Curvature from finite differences of the points (not the spline's derivatives)."""
        s = np.arange(2 * h, curve.length - 2 * h, h)
        p = curve.points_at(s)
        d1 = np.gradient(p, h, axis=1)
        d2 = np.gradient(d1, h, axis=1)
        speed = np.hypot(*d1)
        moving = speed > 0.99  # arc length: |dp/ds| = 1
        for c in cusps:
            moving &= np.abs(s - c) >= 0.06
        kappa = (d1[0] * d2[1] - d1[1] * d2[0]) / np.maximum(speed, 1e-9) ** 3
        return s, kappa, moving

    s, kappa, moving = fd_curvature(0.002)
    jump = np.abs(np.diff(kappa))[moving[1:] & moving[:-1]].max(initial=0.0)
    # A line meeting a half-cell arc jumps by 1 / r = 6.25 1/m in one step, whatever h.
    assert jump < 2.0
    # Continuity: the largest step shrinks with the sampling step (a jump would not).
    _, kappa_fine, moving_fine = fd_curvature(0.001)
    ok = moving_fine[1:] & moving_fine[:-1]
    jump_fine = np.abs(np.diff(kappa_fine))[ok].max(initial=0.0)
    assert jump_fine <= 0.8 * jump + 0.05  # halving h about halves a continuous step
    # The spline's own curvature agrees with the finite differences.
    good = moving & (np.abs(kappa) < 50)
    assert np.allclose(curve.curvature_at(s[good]), kappa[good], atol=0.3)


def test_spline_turns_wider_than_the_arcs_and_is_shorter():
    loop = [(1, 1), (2, 1), (3, 1), (3, 2), (3, 3), (2, 3), (1, 3), (1, 2), (1, 1), (2, 1)]
    spline = build_trajectory(ARENA, loop, 4, kind="spline")
    arcs = build_trajectory(ARENA, loop, 4, kind="arcs")
    kappa = np.abs(spline.curve.curvature_at(np.linspace(0, spline.curve.length, 3000)))
    arc_kappa = 1.0 / (min(ARENA.cell_size) / 2)  # quarter circles of half a cell
    assert kappa.max() < arc_kappa
    assert spline.curve.length < arcs.curve.length
    assert spline.curve.arc_cells == arcs.curve.arc_cells  # the same turn cells
    assert len(spline.moves) == len(arcs.moves) and spline.kind == "spline"


@settings(max_examples=80, deadline=None)
@given(walks(), st.floats(-0.45, 0.45), st.floats(-0.45, 0.45))
def test_a_curve_from_where_the_robot_stands_keeps_the_guarantee(path, fx, fy):
    """After a replan the spline starts at the robot's spot in its cell, or at the centre."""
    cx, cy = ARENA.cell_center(path[0])
    w, h = ARENA.cell_size
    spot = np.array([cx + fx * w, cy + fy * h])
    curve = spline_curve(ARENA, path, start=spot)
    first = curve.points_at([0.0])[:, 0]
    assert np.allclose(first, spot) or np.allclose(first, (cx, cy))
    m = DEFAULT_MARGIN * min(ARENA.cell_size)
    for k in range(len(curve.cells) - 1):
        s = np.linspace(curve.checkpoints[k], curve.checkpoints[k + 1], 400)
        p = curve.points_at(s)
        x0, x1, y0, y1 = _held_box(ARENA, curve.cells[k], curve.cells[k + 1])
        # The first move may begin at the spot itself, wherever it is in the first cell.
        ok = (p[0] >= x0 + m - 1e-9) & (p[0] <= x1 - m + 1e-9)
        ok &= (p[1] >= y0 + m - 1e-9) & (p[1] <= y1 - m + 1e-9)
        assert ok.all(), (k, curve.cells, spot)


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="4-adjacent"):
        spline_curve(ARENA, [(0, 0), (1, 1)])
    with pytest.raises(ValueError, match="margin"):
        spline_curve(ARENA, [(0, 0)], margin=0.5)
    with pytest.raises(ValueError, match="off the"):
        spline_curve(ARENA, [(9, 0)])
    with pytest.raises(ValueError, match="kind"):
        build_trajectory(ARENA, [(0, 0)], 4, kind="bezier")


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.floats(-30, 30), min_size=2, max_size=60),
    st.floats(0.0, 0.3),
    st.floats(0.2, 3.0),
)
def test_speed_profile_respects_wheel_turn_and_braking_limits(kappa, v_end, decel):
    limits = SpeedLimits(v_max=0.19, omega_max=1.5, wheel_speed=0.18, base_length=0.11, decel=decel)
    s = np.arange(len(kappa)) * 0.01
    k = np.asarray(kappa)
    v = speed_profile(s, k, limits, v_end=v_end)
    wheels = np.abs(np.vstack([v - 0.11 * v * k / 2, v + 0.11 * v * k / 2]))
    assert np.all(wheels <= 0.18 + 1e-12)
    assert np.all(v * np.abs(k) <= 1.5 + 1e-12)
    assert np.all(v <= 0.19 + 1e-12) and np.all(v >= 0)
    assert v[-1] <= v_end + 1e-12
    # Braking: from each sample the robot can slow to the next one at decel.
    assert np.all(v[:-1] ** 2 <= v[1:] ** 2 + 2 * decel * 0.01 + 1e-12)
    # Not needlessly slow: the first sample is at its pointwise limit or braking-bound.
    turn0 = 1.5 / abs(k[0]) if abs(k[0]) > 1e-12 else math.inf
    lim0 = min(0.19, turn0, 0.18 / (1 + 0.11 * abs(k[0]) / 2))
    assert v[0] == pytest.approx(min(lim0, math.sqrt(v[1] ** 2 + 2 * decel * 0.01)))


def _robotarium(poses):
    import rps_compat.robotarium as robotarium

    return robotarium.Robotarium(
        number_of_robots=poses.shape[1],
        show_figure=False,
        sim_in_real_time=False,
        initial_conditions=poses,
    )


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_a_robot_follows_the_spline_inside_its_cells_without_actuator_warnings():
    from rmpp.metrics import follow_path
    from rmpp.robotarium_setup import report_counts
    from rmpp.tracking import RobotariumSession, TrackingParams

    path = [(1, 1), (2, 1), (3, 1), (3, 2), (2, 2), (2, 3), (3, 3), (4, 3)]
    r = _robotarium(ARENA.initial_poses([path[0]], 0.0))
    session = RobotariumSession(r)
    runs = {
        kind: follow_path(
            session,
            ARENA,
            path,
            points_per_cell=4,
            params=TrackingParams(tolerance=0.04),
            trajectory=kind,
        )
        for kind in ("arcs", "spline")
    }
    spline = runs["spline"]
    assert spline.satisfied, spline.checks()
    assert spline.error.max() < 0.04
    # Every recorded position is inside the path's cells by the spline's margin less the
    # tracking error (the cells the robot holds are a subset of these).
    assert spline.off_path_steps == 0
    assert spline.duration_s < runs["arcs"].duration_s
    assert report_counts(r)["actuator"] == 0


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_a_mission_runs_on_splines_with_a_clean_report():
    from rmpp.robotarium_mission import run_mission
    from rmpp.robotarium_setup import initial_conditions, report_counts
    from rmpp.scenario import load_scenario

    scenario = load_scenario("experiments/thesis_5_2/scenario.toml")
    scenario.execution = dataclasses.replace(scenario.execution, trajectory="spline")
    r = _robotarium(initial_conditions(scenario))
    result = run_mission(r, scenario)
    assert result.success
    counts = report_counts(r)
    assert counts["too_close"] == counts["boundary"] == counts["actuator"] == 0


def test_scenario_refuses_an_unknown_trajectory(tmp_path):
    from rmpp.scenario import ScenarioError, load_scenario

    text = open("experiments/thesis_5_4/scenario.toml").read()
    f = tmp_path / "s.toml"
    f.write_text(text.replace("[execution]", '[execution]\ntrajectory = "clothoid"'))
    with pytest.raises(ScenarioError, match="execution.trajectory"):
        load_scenario(f)
    f.write_text(text.replace("[execution]", '[execution]\ntrajectory = "spline"'))
    assert load_scenario(f).execution.trajectory == "spline"


def test_experiment_scripts_select_the_trajectory(tmp_path):
    from rmpp.experiment import start_experiment
    from rmpp.scenario import load_scenario

    scenario = load_scenario("experiments/thesis_5_4/scenario.toml")
    assert scenario.execution.trajectory == "arcs"
    start_experiment("t", scenario, ["--out", str(tmp_path), "--trajectory", "spline"])
    assert scenario.execution.trajectory == "spline"  # the script's own scenario sees it
    kept = load_scenario("experiments/thesis_5_4/scenario.toml")
    start_experiment("t", kept, ["--out", str(tmp_path)])
    assert kept.execution.trajectory == "arcs"
    with pytest.raises(SystemExit) as exc:
        start_experiment("t", kept, ["--trajectory", "bezier"])
    assert exc.value.code == 2
