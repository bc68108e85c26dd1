"""Robot failures (issue 19, method.md section 11): the runtime takes a failed robot out
of the team, replans with the others or ends the mission at once, and the verdict is
judged on the remaining robots; the driver's failure tests on measured poses.

The oracles are independent of the runtime: zone activation recomputed from the
scenario's probabilities and the recorded cells of the robots still in the team,
cell occupancy replayed from the step records, and the failure times against the
fault model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from rmpp.arena import Arena
from rmpp.boolean import parse_boolean
from rmpp.environment import EnvironmentUpdate
from rmpp.errors import ScenarioError
from rmpp.executor import run_cells
from rmpp.failure_detection import PROGRESS_M, FailureDetector
from rmpp.failures import RobotFailure, RobotStop
from rmpp.logic import evaluate
from rmpp.mission_check import verify_trace
from rmpp.runtime import MissionRuntime
from rmpp.scenario import load_scenario, scenario_from_dict

# --------------------------------------------------------------------------- oracles


def active_zones(scenario, cells, tau):
    """Zones active on ``cells`` under the activation rule, from the scenario's own
    probabilities (no runtime code): 1 - prod(1 - P) >= tau."""
    env = scenario.environment
    out = set()
    for k, letter in enumerate(env.zone_letters):
        miss = 1.0
        for x, y in set(cells):
            miss *= 1.0 - float(env.zone_prob[y, x, k])
        if 1.0 - miss >= tau - 1e-9:
            out.add(letter)
    return frozenset(out)


def team_cells(step):
    """Cells held by robots still in the team at a step (a mover: both cells)."""
    gone = set(step.failed)
    held = [c for r, c in enumerate(step.cells) if r not in gone]
    held += [c for r, c in step.moving.items() if r not in gone]
    return held


def check_failure_invariants(scenario, trace):
    """What section 11 promises, from the step records alone."""
    dead = {f.robot: {tuple(c) for c in f.cells} for f in trace.failures}
    source = {f.robot: tuple(f.cells[0]) for f in trace.failures}
    for s in trace.steps:
        held = team_cells(s)
        assert len(set(held)) == len(held), f"two robots in one cell at step {s.step}"
        out = {c for r in s.failed for c in dead[r]}
        # nobody of the team stands on or moves into a failed robot's cells
        assert not out & set(held), f"a robot entered a failed robot's cell at step {s.step}"
        for r in s.failed:  # a failed robot stays on the cell it stopped on
            assert s.cells[r] == source[r]
            assert r not in s.moving and r not in s.granted
        # the observation counts the team only, from the scenario's probabilities
        # (these scenarios have no events), failed robots' cells for no zone
        assert s.observation == active_zones(scenario, held, scenario.planner.tau)
    # no wait after a failure is on a failed robot
    for f in trace.failures:
        later = [w for w in trace.waits if w.time_s > f.time_s + 1e-9]
        assert all(w.wait.blocker != f.robot for w in later), "someone waited on a failed robot"


def boolean_holds(scenario, trace):
    """The Boolean goal on the final observation of the robots still in the team."""
    env = scenario.environment
    zones = {n: lt for n, lt in zip(env.zone_names, env.zone_letters)}
    zones.update({lt: lt for lt in env.zone_letters})
    goal = parse_boolean(scenario.mission.formula, zones)
    final = trace.steps[-1]
    return evaluate(goal, active_zones(scenario, team_cells(final), scenario.planner.tau))


# --------------------------------------------------------------------------- scenarios


def corridor(robots, goal, zones, width=7, height=3, **execution):
    return scenario_from_dict(
        {
            "name": "failure-corridor",
            "robots": robots,
            "grid": {"width": width, "height": height},
            "zones": {"rows": zones},
            "mission": {"kind": "boolean", "formula": goal},
            "execution": execution,
        }
    )


TWO_ZONES = [[6, 0, "b", 0.9], [6, 2, "c", 0.9]]


@pytest.mark.parametrize("mode", ["async", "sync"])
def test_a_failed_robot_leaves_and_the_others_finish(mode):
    # three robots, goal b & c: when robot 0 stops at the start, the other two still can
    sc = corridor([[0, 0], [0, 1], [0, 2]], "b & c", TWO_ZONES)
    trace = run_cells(sc, mode=mode, faults=[RobotStop(0, 0.0)], stall_time_s=4.0)
    assert trace.success, trace.reason
    assert boolean_holds(sc, trace)
    (f,) = trace.failures
    assert f.robot == 0 and f.detected_by == "stall" and f.outcome == "replanned"
    # declared stall_time_s after its grant (at 0 s): 4 s
    assert f.time_s == pytest.approx(4.0) and f.stopped_time_s == pytest.approx(0.0)
    assert f.replanned_time_s is not None and f.replanned_time_s >= f.time_s
    assert f.remaining == 2
    assert "with 2 of 3 robots" in trace.reason and "robot 0 failed at 4.0 s" in trace.reason
    check_failure_invariants(sc, trace)
    checks, err = verify_trace(sc, trace)
    assert err is None and checks["kind"] == "strict"


def test_stopped_mid_move_holds_both_cells_until_the_end():
    sc = corridor([[0, 0], [0, 1], [0, 2]], "b & c", TWO_ZONES)
    # moves take 1 s: robot 0 stops half-way through its first move
    trace = run_cells(sc, mode="async", faults=[RobotStop(0, 0.5)], stall_time_s=3.0)
    (f,) = trace.failures
    assert len(f.cells) == 2 and tuple(f.cells[0]) == (0, 0)
    assert f.time_s == pytest.approx(3.5)
    assert trace.success, trace.reason
    rt_env = _final_env(sc, trace)
    for x, y in f.cells:
        assert rt_env.obstacle_prob[y, x] == 1.0
        assert not rt_env.zone_prob[y, x].any()
    check_failure_invariants(sc, trace)


def _final_env(sc, trace):
    """The environment after every applied update: rebuilt from the failure records."""
    env = sc.environment
    for f in trace.failures:
        env = env.apply(
            EnvironmentUpdate(
                obstacle_rows=tuple((x, y, 1.0) for x, y in f.cells),
                zone_rows=tuple((x, y, k, 0.0) for x, y in f.cells for k in range(env.n_zones)),
            )
        )
    return env


@pytest.mark.parametrize("mode", ["async", "sync"])
def test_when_the_rest_cannot_do_it_the_mission_ends_at_once(mode):
    # two robots, two disjoint zones: after one fails the other cannot hold both
    sc = corridor([[0, 0], [0, 2]], "b & c", TWO_ZONES, max_time_s=600.0)
    trace = run_cells(sc, mode=mode, faults=[RobotStop(1, 2.5)], stall_time_s=3.0)
    assert not trace.success and trace.run_kind == "failed"
    (f,) = trace.failures
    assert f.outcome == "infeasible"
    # ends when the remaining robot's move is over, not at the time limit
    assert trace.makespan_s < f.time_s + 2.0 < 600.0
    assert trace.reason.startswith("robot 1 failed at 5.5 s")
    assert "the remaining 1 robot cannot complete the mission" in trace.reason
    assert "planner infeasible" in trace.reason


def test_without_detection_the_mission_waits_until_the_time_limit():
    sc = corridor([[0, 0], [0, 1], [0, 2]], "b & c", TWO_ZONES, max_time_s=120.0)
    for mode in ("async", "sync"):
        trace = run_cells(sc, mode=mode, faults=[RobotStop(0, 0.0)], stall_time_s=None)
        assert not trace.success and not trace.failures
        assert trace.makespan_s == pytest.approx(120.0)
        assert "time limit" in trace.reason and "robot 0 stopped at 0.0 s" in trace.reason


def test_a_robot_that_stops_after_its_last_move_is_not_a_failure():
    sc = corridor([[0, 0], [0, 1], [0, 2]], "b & c", TWO_ZONES)
    trace = run_cells(sc, mode="async", faults=[RobotStop(1, 500.0)], stall_time_s=3.0)
    assert trace.success and not trace.failures


def test_failure_updates_and_their_errors():
    sc = corridor([[0, 0], [0, 1], [0, 2]], "b & c", TWO_ZONES)
    rt = MissionRuntime(sc, mode="async")
    rt.start(0.0)
    with pytest.raises(ValueError, match="not a robot of this mission"):
        rt.update(RobotFailure(7), 0.0)
    with pytest.raises(ValueError, match="INSTANT"):
        rt.update(RobotFailure(0), 0.0, kind="change")
    with pytest.raises(ValueError, match="detected_by"):
        RobotFailure(0, detected_by="magic")
    with pytest.raises(ValueError, match="robot number"):
        RobotFailure(-1)
    assert rt.update(RobotFailure(2, reason="operator"), 0.0) == "instant"
    assert rt.update(RobotFailure(2), 0.0) == "instant"  # told twice: once in the trace
    assert len(rt.trace.failures) == 1 and rt.active == [0, 1]
    # a later full map must not reopen the failed robot's cell
    full = EnvironmentUpdate(obstacle_dense=np.zeros((3, 7)))
    rt.update(full, 0.0, kind="instant")
    assert rt.env.obstacle_prob[2, 0] == 1.0
    grants = rt.poll(0.0)
    assert 2 not in grants
    with pytest.raises(ValueError, match="has failed"):
        rt.arrived(2, (1, 2), 1.0)


SMALL = ["b", "c", "b & c", "b | c", "b & !c"]


@st.composite
def failing_missions(draw):
    w, h = draw(st.integers(5, 8)), draw(st.integers(3, 5))
    cells = [(x, y) for y in range(h) for x in range(w)]
    n = draw(st.integers(3, 4))
    picks = draw(st.permutations(range(len(cells))))
    robots = [cells[i] for i in picks[:n]]
    zone_cells = [cells[i] for i in picks[n : n + 4]]
    zones = [
        [x, y, "bc"[i % 2], draw(st.sampled_from([0.6, 0.8, 0.95]))]
        for i, (x, y) in enumerate(zone_cells)
    ]
    obstacles = [[x, y, 0.2] for x, y in (cells[i] for i in picks[n + 4 : n + 6])]
    sc = scenario_from_dict(
        {
            "name": "failure-random",
            "robots": [list(c) for c in robots],
            "grid": {"width": w, "height": h, "obstacle_rows": obstacles},
            "zones": {"rows": zones},
            "mission": {"kind": "boolean", "formula": draw(st.sampled_from(SMALL))},
        }
    )
    stop = RobotStop(draw(st.integers(0, n - 1)), draw(st.sampled_from([0.0, 0.5, 1.0, 2.5])))
    return sc, stop, draw(st.sampled_from(["async", "sync"]))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(failing_missions())
def test_random_missions_with_a_failure_keep_the_guarantees(case):
    sc, stop, mode = case
    assume(run_cells(sc, mode=mode).success)  # feasible without the fault
    trace = run_cells(sc, mode=mode, faults=[stop], stall_time_s=2.0)
    check_failure_invariants(sc, trace)
    assert trace.makespan_s < sc.execution.max_time_s  # never ends at the time limit
    if trace.success:
        assert boolean_holds(sc, trace)
    else:
        # only a failure may explain it, and the reason names it
        assert trace.failures and f"robot {stop.robot} failed at" in trace.reason
        assert trace.failures[0].outcome == "infeasible"
    for f in trace.failures:
        assert f.robot == stop.robot and f.time_s >= stop.at_s + 2.0 - 1e-9


# --------------------------------------------------------------------------- LTL


def test_ltl_stages_after_a_failure_are_planned_for_the_smaller_team():
    # thesis 5.6 (G(c) & d & X(b)) with a third robot: when one fails in stage 1,
    # the stay guard still binds the others and stage 2 is planned for two robots
    from rmpp.scenario import scenario_to_dict

    d = scenario_to_dict(load_scenario("experiments/thesis_5_6/scenario.toml"))
    d["events"] = []  # the oracle reads the scenario's own probabilities
    d["robots"] = [list(c) for c in d["robots"]] + [[1, d["grid"]["height"] - 1]]
    base = d
    big = scenario_from_dict(base)
    assume_ok = run_cells(big, mode="async")
    assert assume_ok.success, assume_ok.reason
    failed = 0
    for robot in range(3):
        trace = run_cells(big, mode="async", faults=[RobotStop(robot, 0.0)], stall_time_s=2.0)
        check_failure_invariants(big, trace)
        checks, err = verify_trace(big, trace)
        assert err is None
        assert trace.success == (checks["kind"] != "failed")
        if not trace.failures:  # never granted a move: it was not needed, nothing changes
            assert trace.success == assume_ok.success
            continue
        failed += 1
        (f,) = trace.failures
        later = [r for r in trace.replans if r.seq > trace.steps[f.step - 1].seq]
        if trace.success:
            # every later plan (the rest of stage 1, then stage 2) leaves it where it is
            assert later and all(r.paths[robot] == [tuple(f.cells[0])] for r in later if r.paths)
            assert any(r.stage == 2 for r in later) or f.stage == 2
        else:
            assert f"robot {robot} failed at" in trace.reason
    assert failed >= 1


# --------------------------------------------------------------------------- detector


def _arena():
    return Arena(width=6, height=4, secure_area=0.1)


def test_detector_flags_a_stall_after_the_window_and_not_before():
    arena = _arena()
    det = FailureDetector(2, arena, stall_time_s=2.0, off_cell_time_s=None, off_cell_margin=0.5)
    a, b = arena.cell_center((0, 0)), arena.cell_center((1, 0))
    det.granted(0, b, 0.0, 5)
    det.granted(1, b + [0, 0.0], 0.0, 5)
    dt = 0.033
    out = []
    for k in range(140):  # 4.6 s: robot 0 arrives at 3 s, less than a window before the end
        t = k * dt
        x0 = a + (b - a) * min(1.0, t / 3.0)  # robot 0 moves steadily
        poses = np.array([[x0[0], a[0]], [x0[1], a[1]], [0.0, 0.0]])  # robot 1 never moves
        held = {0: [(0, 0), (1, 0)], 1: [(0, 0), (1, 0)]}
        got = det.check(poses, held, t)
        out += [(t, f) for f in got]
    assert [f.robot for _, f in out] == [1]
    t, f = out[0]
    assert 2.0 < t <= 2.0 + 2 * dt and f.detected_by == "stall" and f.stopped_s == 0.0
    # robot 0 reached the end at 3 s and then stood still, with its grant still open:
    # judged too, so a caller must call finished() on arrival (the driver does)
    det2 = FailureDetector(1, arena, stall_time_s=2.0, off_cell_time_s=None, off_cell_margin=0.5)
    det2.granted(0, b, 0.0, 5)
    det2.finished(0)
    assert det2.check(np.array([[a[0]], [a[1]], [0.0]]), {0: [(0, 0)]}, 10.0) == []


def test_detector_ignores_noise_and_slow_progress_and_off_cell_needs_its_window():
    arena = _arena()
    rng = np.random.default_rng(3)
    det = FailureDetector(1, arena, stall_time_s=1.0, off_cell_time_s=1.0, off_cell_margin=0.5)
    a, b = arena.cell_center((0, 0)), arena.cell_center((1, 0))
    det.granted(0, b, 0.0, 5)
    dist = float(np.hypot(*(b - a)))
    # 3 PROGRESS_M per stall window: noise (2 mm) may make one lucky pose the best so far
    speed = 3 * PROGRESS_M / 1.0
    for k in range(int(dist / speed / 0.033)):
        t = k * 0.033
        p = a + (b - a) * min(1.0, speed * t / dist) + rng.normal(0, 0.002, 2)
        assert det.check(np.array([[p[0]], [p[1]], [0.0]]), {0: [(0, 0), (1, 0)]}, t) == []
    # pushed 0.6 cell out of its cells: flagged after off_cell_time_s, not before
    cw, ch = arena.cell_size
    x0, y0, w, h = arena.cell_rect((0, 0))
    far = np.array([[x0 + w / 2], [y0 - 0.6 * min(cw, ch)], [0.0]])
    det2 = FailureDetector(1, arena, stall_time_s=None, off_cell_time_s=1.0, off_cell_margin=0.5)
    assert det2.check(far, {0: [(0, 0)]}, 0.0) == []
    assert det2.check(far, {0: [(0, 0)]}, 0.99) == []
    (f,) = det2.check(far, {0: [(0, 0)]}, 1.01)
    assert f.detected_by == "off_cell" and "outside its cells (0, 0)" in f.reason
    assert det2.longest_off_cell_s == 0.0  # the failed robot is not a healthy one


# --------------------------------------------------------------------------- scenario


def test_execution_failure_parameters_are_validated(tmp_path):
    base = {
        "name": "p",
        "robots": [[0, 0]],
        "grid": {"width": 3, "height": 2},
        "zones": {"rows": [[2, 0, "b", 0.9]]},
        "mission": {"kind": "boolean", "formula": "b"},
    }
    assert scenario_from_dict(base).execution.stall_time_s == 6.0
    off = scenario_from_dict({**base, "execution": {"stall_time_s": False}})
    assert off.execution.stall_time_s is None
    for field, bad in [
        ("stall_time_s", -1.0),
        ("off_cell_time_s", 0.0),
        ("off_cell_margin", 3.0),
        ("stall_time_s", math.inf),
    ]:
        with pytest.raises(ScenarioError, match=f"execution.{field}"):
            scenario_from_dict({**base, "execution": {field: bad}})
    # written back and read again: `false` survives the round trip
    from rmpp.scenario import scenario_to_dict

    again = scenario_from_dict(scenario_to_dict(off))
    assert again.execution.stall_time_s is None


# --------------------------------------------------------------------------- on the simulator


def _robotarium_run(sc, plan, **kw):
    import rps_compat.robotarium as robotarium
    from rmpp.robotarium_mission import run_mission
    from rmpp.robotarium_setup import initial_conditions
    from rps_compat import faults

    r = robotarium.Robotarium(
        number_of_robots=sc.n_robots,
        show_figure=False,
        sim_in_real_time=False,
        initial_conditions=initial_conditions(sc),
        skip_initialization=True,
    )
    faults.attach(r, plan)
    return r, run_mission(r, sc, **kw)


def test_a_robot_stopped_on_the_simulator_is_detected_and_the_mission_goes_on(capsys):
    import matplotlib

    matplotlib.use("Agg")
    from rmpp.mission_view import make_view
    from rps_compat import faults

    sc = corridor([[0, 0], [0, 1], [0, 2]], "b & c", TWO_ZONES, stall_time_s=3.0)
    plan = faults.profile("testbed", seed=2).with_stops(faults.Stop(robot=0, at_s=1.0))
    view = make_view(None, sc)
    r, res = _robotarium_run(sc, plan, view=view)
    assert res.satisfied, res.reason
    (f,) = res.trace.failures
    assert f.robot == 0 and f.detected_by == "stall"
    # noticed stall_time_s after its last progress, which was at or after the stop
    assert 3.0 < f.time_s - 1.0 < 3.0 + 1.5
    printed = capsys.readouterr().out
    assert "rmpp: robot 0 failed at" in printed and "replanning with the 2 others" in printed
    s = res.summary
    assert [x["robot"] for x in s["failures"]] == [0] and s["failures"][0]["outcome"] == "replanned"
    assert "robot 0 stopped at 1.0" in s["injected_faults"]["summary"]
    assert s["failure_detection"]["stall_time_s"] == 3.0
    (injected,) = [e for e in res.log.events if e["kind"] == "faults injected"]
    assert injected["plan"]["stops"][0]["robot"] == 0 and injected["plan"]["profile"] == "testbed"
    events = [e for e in res.log.events if e["kind"] == "failure"]
    assert len(events) == 1 and events[0]["robot"] == 0
    fig = view.figure
    assert set(fig.failed) == {0} and fig.failed[0][0] == pytest.approx(f.time_s)
    true_xy = r._poses[:2, 0]  # the simulator's true pose (get_poses adds the noise)
    np.testing.assert_allclose(fig.failed_markers.get_offsets()[0], true_xy, atol=0.02)
    assert ("robot 0 failed (no progress)") in [label for _, label in fig.events]  # event log
    fig.save_png("out/test-figures/failure.png")  # the legend panel is filled on export
    legend = fig._panel[1]["failed"].get_text()
    assert legend == f"failed: 0 at {f.time_s:.1f} s; cells = obstacles"
    # the robot stood still from its stop on: its true pose is where the cross is
    assert r.fault_injector.stopped(0)


def test_no_false_alarm_and_identical_runs_without_faults():
    from rps_compat import faults

    sc = corridor([[0, 0], [0, 1], [0, 2]], "b & c", TWO_ZONES)
    _, a = _robotarium_run(sc, faults.profile("ideal"))
    _, b = _robotarium_run(sc, faults.profile("testbed", seed=4))
    for res in (a, b):
        assert res.satisfied and not res.trace.failures, res.reason
        d = res.detection
        assert d["longest_stall_s"] < sc.execution.stall_time_s
        assert d["longest_off_cell_s"] < sc.execution.off_cell_time_s
    # turning the failure tests off changes nothing in a fault-free run
    off = dataclasses_replace_execution(sc, stall_time_s=None, off_cell_time_s=None)
    _, c = _robotarium_run(off, faults.profile("ideal"))
    np.testing.assert_array_equal(a.log.arrays()["poses"], c.log.arrays()["poses"])


def dataclasses_replace_execution(sc, **kw):
    import dataclasses

    return dataclasses.replace(sc, execution=dataclasses.replace(sc.execution, **kw))


def test_a_failed_robot_that_responds_again_stays_where_it_stopped():
    from rps_compat import faults

    sc = corridor([[0, 0], [0, 1], [0, 2]], "b & c", TWO_ZONES, stall_time_s=3.0)
    plan = faults.profile("ideal").with_stops(faults.Stop(robot=0, at_s=1.0, duration_s=5.0))
    r, res = _robotarium_run(sc, plan)
    assert res.satisfied, res.reason
    (f,) = res.trace.failures
    assert f.time_s < 6.0 < res.makespan_s  # it responds again before the mission ends
    arrays = res.log.arrays()
    after = arrays["t"] >= f.time_s
    xy = arrays["poses"][after][:, :2, 0]
    assert np.ptp(xy, axis=0).max() < 1e-9  # commanded to stand still: it never moved again
    assert not arrays["moving"][after][:, 0].any()


def test_a_robot_turning_on_the_spot_is_not_stalled_but_a_frozen_one_is():
    # a healthy robot can dither near a waypoint (position controller against the
    # barrier) for seconds, hardly closer but turning; a dead one does not turn
    from rmpp.failure_detection import TURN_PROGRESS_RAD

    arena = _arena()
    det = FailureDetector(2, arena, stall_time_s=2.0, off_cell_time_s=None, off_cell_margin=0.5)
    a, b = arena.cell_center((0, 0)), arena.cell_center((1, 0))
    det.granted(0, b, 0.0, 5)
    det.granted(1, b, 0.0, 5)
    found = []
    for k in range(300):  # 10 s
        t = k * 0.033
        heading = 0.2 * t  # robot 0 turns at 0.2 rad/s and stays on its spot
        poses = np.array([[a[0], a[0]], [a[1], a[1]], [heading, 0.0]])
        found += det.check(poses, {0: [(0, 0), (1, 0)], 1: [(0, 0), (1, 0)]}, t)
    assert [f.robot for f in found] == [1]
    assert det.longest_stall_s <= TURN_PROGRESS_RAD / 0.2 + 0.05


def test_a_robot_held_short_of_its_cell_centre_arrives_after_the_settle_time():
    """The driver's settle rule (rmpp.robotarium_mission.SETTLE_S): a robot on its move's
    last waypoint that comes no closer while inside the central part of its new cell has
    arrived after SETTLE_S; outside that part, or still coming closer, it has not."""
    from types import SimpleNamespace

    import rmpp.robotarium_mission as rm
    from rmpp.tracking import WaypointTracker

    arena = Arena(8, 5, secure_area=0.1)
    cell = (3, 2)
    centre = arena.cell_center(cell)
    x0, y0, w, h = arena.cell_rect(cell)
    tools = SimpleNamespace(time_step=0.033)
    tracker = WaypointTracker(1, tools, hold=centre.reshape(2, 1))  # type: ignore[arg-type]
    tracker.set_waypoints(0, centre.reshape(2, 1))
    driver = object.__new__(rm._Driver)
    driver.tracker, driver.arena, driver.active = tracker, arena, {0: cell}
    driver._settling, driver.t0_step, driver.dt = {}, 0, 0.033
    driver.session = SimpleNamespace(steps=0)

    def held(offset, seconds):
        pose = np.array([[centre[0] + offset[0]], [centre[1] + offset[1]], [0.0]])
        out = []
        for _ in range(int(round(seconds / 0.033)) + 1):
            driver.session.steps += 1
            out.append(driver._settled_short(0, pose))
        return out

    short = (0.0, 0.07)  # 7 cm from the centre, inside the cell's central part
    assert 0.07 <= h / 2 - rm.SETTLE_MARGIN * min(w, h)  # the central part reaches that far
    got = held(short, rm.SETTLE_S + 0.1)
    assert not any(got[: int(rm.SETTLE_S / 0.033) - 1]) and got[-1]
    # near the cell's border: never
    driver._settling.clear()
    edge = (0.0, h / 2 - 0.5 * rm.SETTLE_MARGIN * min(w, h))
    assert not any(held(edge, 3 * rm.SETTLE_S))
    # coming closer keeps it going: the timer restarts at each centimetre
    driver._settling.clear()
    steps = [held((0.0, 0.07 - 0.01 * j), 0.5 * rm.SETTLE_S) for j in range(4)]
    assert not any(v for s in steps for v in s)
    # the move's waypoints left: only the last one settles
    tracker.set_waypoints(0, np.column_stack([centre - 0.05, centre]))
    driver._settling.clear()
    assert not any(held(short, 2 * rm.SETTLE_S))
