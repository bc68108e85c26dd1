"""The staged start: route planning invariants, the server's drive in waves, the fallback."""

from __future__ import annotations

import contextlib
import io
import math
import random
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rps_compat
import rps_compat.robotarium as robotarium
from rmpp import start_routes as sr
from rmpp.robotarium_setup import initial_conditions
from rmpp.scenario import load_scenario
from rmpp.staged_start import staged_start_class

ROOT = Path(__file__).resolve().parents[1]

CHARGERS = [
    (-1.545 + 0.309 * k, y, math.pi / 2 if y < 0 else -math.pi / 2)
    for k in range(11)
    for y in (-0.945, 0.945)
]


def _staging(n: int, seed: int) -> np.ndarray:
    """n charger slots (robotarium_api.md B2), drawn independently of rps_compat."""
    return np.array(random.Random(seed).sample(CHARGERS, n), dtype=float).T


def _starts(n: int, seed: int) -> np.ndarray:
    """n start poses 0.5 m apart inside the grid area, headings in [-pi, pi)."""
    g = np.random.default_rng(seed)
    pts: list[np.ndarray] = []
    while len(pts) < n:
        p = g.uniform([-1.2, -0.7], [1.2, 0.7])
        if all(np.hypot(*(p - q)) >= 0.5 for q in pts):
            pts.append(p)
    xy = np.array(pts).T
    return np.vstack((xy, g.uniform(-np.pi, np.pi, n)))


def _check_plan(plan: sr.StartPlan) -> None:
    """Every wave keeps its clearances (independent pairwise distances too), nothing
    leaves the arena, each robot's route is connected and ends on its start pose."""
    pos = plan.positions()
    scale = plan.clearance_scale
    assert scale in sr.CLEARANCE_SCALES
    for k, wave in enumerate(plan.waves):
        assert wave, "no empty waves"
        assert sr.wave_problems(pos[k], wave, scale) == []
        robots = [mv.robot for mv in wave]
        assert len(robots) == len(set(robots))
        for mv in wave:
            x, y = mv.end
            assert -1.6 + 0.05 <= x <= 1.6 - 0.05 and -1.0 + 0.05 <= y <= 1.0 - 0.05
            np.testing.assert_allclose(pos[k][:, mv.robot], mv.start, atol=1e-9)
        # an independent look at the movers: sampled points of two segments are never
        # closer than the movers' clearance
        s = np.linspace(0, 1, 41)
        for i, a in enumerate(wave):
            pa = np.array(a.start)[:, None] + np.subtract(a.end, a.start)[:, None] * s
            for b in wave[i + 1 :]:
                pb = np.array(b.start)[:, None] + np.subtract(b.end, b.start)[:, None] * s
                d = np.hypot(pa[0][:, None] - pb[0][None], pa[1][:, None] - pb[1][None])
                assert d.min() >= sr.MOVER_CLEARANCE * scale - 1e-9
        goal = plan.goals[k]
        moving = ~np.isnan(goal[0])
        assert sorted(np.flatnonzero(moving).tolist()) == sorted(robots)
    np.testing.assert_allclose(pos[-1], plan.targets[:2], atol=1e-9)
    # each robot's last goal is its start pose exactly
    for i in range(plan.n_robots):
        last = max(k for k, w in enumerate(plan.waves) if any(m.robot == i for m in w))
        np.testing.assert_array_equal(plan.goals[last][:, i], plan.targets[:, i])


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(1, 5), st.integers(0, 2**31 - 1), st.integers(0, 2**31 - 1))
def test_plans_keep_every_clearance_over_random_draws_and_layouts(n, draw, layout):
    plan = sr.plan_start(_staging(n, draw), _starts(n, layout))
    _check_plan(plan)


@pytest.mark.parametrize("draw", [3, 11])
def test_large_mission_plans_keep_every_clearance(draw):
    ic = initial_conditions(load_scenario(ROOT / "experiments/large_mission/scenario.toml"))
    plan = sr.plan_start(_staging(ic.shape[1], draw), ic)
    _check_plan(plan)
    assert plan.n_waves <= 16


_point = st.tuples(st.floats(-1.6, 1.6), st.floats(-1.0, 1.0))


@settings(max_examples=40, deadline=None)
@given(
    st.lists(_point, min_size=1, max_size=4),
    st.lists(_point, min_size=1, max_size=6),
    st.lists(_point, max_size=4),
    st.lists(st.tuples(_point, _point, st.booleans()), max_size=3),
    st.integers(0, 2**31 - 1),
)
def test_all_pairs_of_moves_are_judged_as_each_move_alone(starts, ends, standing, moves, seed):
    """The search judges every node-to-node move of a wave at once; each verdict is
    the one-segment rule written out: clear of every standing robot while closing in,
    no turn at an end next to one, clear of every mover's segment."""
    turns = np.random.default_rng(seed).random((len(starts), len(ends))) < 0.5
    wave = sr._Wave(
        np.array(standing, dtype=float).reshape(-1, 2).T,
        [sr.Move(9, a, b, t) for a, b, t in moves],
    )
    got = sr._many_moves_ok(np.array(starts).T, np.array(ends).T, turns, wave)
    for i, a in enumerate(starts):
        for k, b in enumerate(ends):
            ok = True
            for q in standing:
                d = sr.approach_distance(np.array([a]).T, np.array([b]).T, np.array([q]).T)
                ok &= bool(d[0, 0] >= sr.PASS_CLEARANCE)
                ok &= not (turns[i, k] and math.dist(b, q) < sr.TURN_CLEARANCE)
            for mv in wave.moves:
                d = sr.segment_distance(np.array([a]).T, np.array([b]).T, mv.start, mv.end)
                ok &= bool(d[0] >= sr.MOVER_CLEARANCE)
            assert got[i, k] == ok, (a, b)


def test_approach_distance_ignores_a_robot_left_behind():
    # leaving a charger next to another one (0.309 m abeam): moving away, never closer
    a, b = np.array([[0.0], [-0.945]]), np.array([[0.0], [-0.5]])
    q = np.array([[0.309, 0.0], [-0.945, -0.3]])
    d = sr.approach_distance(a, b, q)[0]
    assert d[0] == np.inf
    assert d[1] == pytest.approx(0.2)  # the point ahead: closest at the segment's end
    assert sr.segment_distance([0, 0], [1, 0], [0.5, -1], [0.5, 1])[0] == 0.0
    assert sr.segment_distance([0, 0], [1, 0], [2, 0.5], [3, 0.5])[0] == pytest.approx(
        math.hypot(1, 0.5)
    )


def test_bad_shapes_are_a_plan_error():
    with pytest.raises(sr.StartPlanError, match="3xN"):
        sr.plan_start(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(sr.StartPlanError, match="finite"):
        sr.plan_start(np.full((3, 1), np.nan), np.zeros((3, 1)))


# --------------------------------------------------------------------------- on the drive


def _construct(cls, ic, seed):
    rps_compat.set_generation("v2")
    rps_compat.seed(seed)
    out = io.StringIO()
    try:
        with contextlib.redirect_stdout(out):
            r = cls(
                number_of_robots=ic.shape[1],
                show_figure=False,
                sim_in_real_time=False,
                initial_conditions=ic,
            )
    finally:
        rps_compat.set_generation(None)
    return r, out.getvalue()


# A draw the plain drive does not survive (the oracle test below); the staged start is
# driven from 500 draws by bench/bench_init_drive.py (draw 38 is another such draw).
@pytest.mark.parametrize("draw", [20])
def test_large_mission_staged_start_reaches_the_start_faithfully(draw, monkeypatch):
    monkeypatch.setenv("RPS_COMPAT_FAITHFUL_INIT", "1")
    ic = initial_conditions(load_scenario(ROOT / "experiments/large_mission/scenario.toml"))
    cls = staged_start_class(robotarium.Robotarium)
    r, out = _construct(cls, ic, draw)
    info = r.staged_start
    assert info.staged and info.plan.n_waves == len(info.wave_steps)
    # one line says what happens and how many waves (not the server's pair per wave)
    assert out.count("Initializing 10 robots") == 1 and "At initial conditions" not in out
    assert f"Initializing 10 robots to initial conditions in {info.plan.n_waves} waves" in out
    assert info.plan.n_waves > 1
    assert r.initialization_escapes == 0 and r.initialization_interventions == 0
    x = r.get_poses()
    assert np.all(np.hypot(*(x[:2] - ic[:2])) <= 0.05)
    assert np.all(np.abs(np.angle(np.exp(1j * (x[2] - ic[2])))) <= 0.2)
    assert r._iteration == sum(info.wave_steps)


def test_plain_drive_in_such_a_draw_escapes(monkeypatch):
    """The oracle for the test above: the plain drive needs escapes in draw 20 (and stalls)."""
    monkeypatch.setenv("RPS_COMPAT_FAITHFUL_INIT", "1")
    ic = initial_conditions(load_scenario(ROOT / "experiments/large_mission/scenario.toml"))
    with pytest.raises(RuntimeError, match="stalled|could not reach"):
        _construct(robotarium.Robotarium, ic, 20)


class _OtherServer:
    """A Robotarium-like class without 3xN staging poses (another server class)."""

    def __init__(self, initial_conditions, poses=None):
        self._poses = poses
        self.calls: list[np.ndarray] = []
        self.initialize(initial_conditions)

    def initialize(self, initial_conditions):
        self.calls.append(np.array(initial_conditions))


@pytest.mark.parametrize("poses", [None, np.zeros((2, 2)), np.zeros((3, 3)), "poses"])
def test_without_staging_poses_one_plain_drive_runs(poses, capsys):
    ic = np.array([[0.0, 0.6], [0.0, 0.0], [0.0, 0.0]])
    r = staged_start_class(_OtherServer)(ic, poses)
    assert len(r.calls) == 1
    np.testing.assert_array_equal(r.calls[0], ic)
    assert not r.staged_start.staged
    assert "plain drive" in capsys.readouterr().err


def test_a_planner_failure_falls_back_to_one_plain_drive(monkeypatch):
    import rmpp.staged_start as staged

    def fail(*args, **kwargs):
        raise sr.StartPlanError("no route")

    monkeypatch.setattr(staged, "plan_start", fail)
    ic = np.array([[0.0, 0.6], [0.0, 0.0], [0.0, 0.0]])
    staging = np.array([[0.0, 0.309], [-0.945, -0.945], [np.pi / 2, np.pi / 2]])
    r = staged_start_class(_OtherServer)(ic, staging)
    assert len(r.calls) == 1 and "no route" in r.staged_start.reason


def test_waves_call_the_base_drive_with_standing_robots_at_their_poses():
    ic = np.array([[-1.0, 1.0], [0.2, -0.2], [0.0, np.pi]])
    staging = _staging(2, 4)
    r = staged_start_class(_OtherServer)(ic, staging.copy())
    plan = r.staged_start.plan
    assert len(r.calls) == plan.n_waves
    for k, targets in enumerate(r.calls):  # the fake never moves: standing = staging pose
        moving = ~np.isnan(plan.goals[k][0])
        np.testing.assert_array_equal(targets[:, ~moving], staging[:, ~moving])
        np.testing.assert_array_equal(targets[:, moving], plan.goals[k][:, moving])


def test_a_subclass_of_the_compat_robotarium_gets_its_generation():
    calls = []

    class Mine(robotarium.Robotarium):
        def initialize(self, initial_conditions):
            calls.append(initial_conditions.shape)
            super().initialize(initial_conditions)

    ic = np.array([[0.0], [0.0], [0.0]])
    with contextlib.redirect_stdout(io.StringIO()):
        r2 = Mine(number_of_robots=1, sim_in_real_time=False, initial_conditions=ic)
        r1 = Mine(1, False, False, ic)  # positional: v1, which has no drive
    assert isinstance(r2, Mine) and isinstance(r2, robotarium.RobotariumV2)
    assert isinstance(r1, Mine) and isinstance(r1, robotarium.RobotariumV1)
    assert calls == [(3, 1)]
    assert np.allclose(r2.get_poses()[:2], 0.0, atol=0.05)
