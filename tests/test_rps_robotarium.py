"""The simulated Robotarium: constructors, step semantics, validation, reports, pacing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import rps_compat
import rps_compat.robotarium as robotarium
from rps_compat import api, diagnostics
from rps_compat.robotarium import RobotariumV1, RobotariumV2
from rps_compat.robotarium_abc import ARobotarium, RobotariumABC


@pytest.fixture(autouse=True)
def _clean_api_state():
    yield
    api.set_generation(None)
    diagnostics.reset()


def v1(poses, show_figure=False):
    return robotarium.Robotarium(
        np.asarray(poses).shape[1], show_figure, False, np.array(poses, dtype=float)
    )


def v2(poses, **kw):
    p = np.array(poses, dtype=float)
    return robotarium.Robotarium(
        number_of_robots=p.shape[1],
        sim_in_real_time=False,
        initial_conditions=p,
        skip_initialization=True,
        **kw,
    )


def one_step(r, dxu):
    r.get_poses()
    r.set_velocities(np.arange(dxu.shape[1]), dxu)
    r.step()


def poses_of(r):
    return r.poses if isinstance(r, RobotariumV1) else r._poses


def velocities_of(r):
    return r.velocities if isinstance(r, RobotariumV1) else r._velocities


# --------------------------------------------------------------------------- dispatch


def test_positional_call_is_v1_and_v2_keyword_is_v2():
    r1 = robotarium.Robotarium(2, False, False, np.zeros((3, 2)) + [[0], [0], [0]] + [[0, 0.5]])
    assert isinstance(r1, RobotariumV1) and isinstance(r1, RobotariumABC)
    assert isinstance(r1, robotarium.Robotarium)
    r2 = v2([[0.0], [0.0], [0.0]])
    assert isinstance(r2, RobotariumV2) and isinstance(r2, ARobotarium)


def test_unambiguous_constructor_sets_default_generation():
    v1([[0.0], [0.0], [0.0]])
    assert api.generation() == "v1"
    v2([[0.0], [0.0], [0.0]])
    assert api.generation() == "v2"


def test_ambiguous_keywords_follow_the_switch():
    ic = np.zeros((3, 1))
    api.set_generation("v1")
    r = robotarium.Robotarium(
        number_of_robots=1, show_figure=False, initial_conditions=ic, sim_in_real_time=False
    )
    assert isinstance(r, RobotariumV1)
    api.set_generation("v2")
    r = robotarium.Robotarium(
        number_of_robots=1, initial_conditions=ic, sim_in_real_time=False, skip_initialization=True
    )
    assert isinstance(r, RobotariumV2)


def test_positional_with_v2_keyword_is_rejected():
    with pytest.raises(TypeError, match="v2-only"):
        robotarium.Robotarium(1, skip_initialization=True)


def test_other_generation_names_explain_themselves():
    r = v2([[0.0], [0.0], [0.0]])
    with pytest.raises(AttributeError, match="debug"):
        r.call_at_scripts_end()
    with pytest.raises(AttributeError, match="_axes_handle"):
        r.axes  # noqa: B018
    r1 = v1([[0.0], [0.0], [0.0]])
    with pytest.raises(AttributeError, match="call_at_scripts_end"):
        r1.debug()
    with pytest.raises(AttributeError):
        r1.no_such_thing  # noqa: B018


# --------------------------------------------------------------------------- constructor checks


@pytest.mark.parametrize(
    ("args", "phrase"),
    [
        ((2.0, False, False), "must be an integer type"),
        ((2, "no", False), "must be boolean type"),
        ((2, False, 1), "must be boolean type"),
        ((51, False, False), "must be between 0 and 50"),
        ((-1, False, False), "must be between 0 and 50"),
        ((2, False, False, [[0, 0], [0, 0], [0, 0]]), "must be a numpy ndarray"),
        ((2, False, False, np.zeros((3, 3))), "must of size 3xN"),
        ((1, False, False, np.zeros((2, 1))), "must of size 3xN"),
    ],
)
def test_v1_constructor_assertions(args, phrase):
    with pytest.raises(AssertionError, match=phrase):
        robotarium.Robotarium(*args)


def test_v1_zero_robots_fails_in_initial_conditions():
    with pytest.raises(AssertionError, match="must be positive"):
        robotarium.Robotarium(0, False, False)


@pytest.mark.parametrize(
    ("kw", "phrase"),
    [
        ({"number_of_robots": 2.0}, "NumberOfRobots must be an integer"),
        ({"number_of_robots": 2, "show_figure": 1}, "ShowFigure must be a boolean"),
        ({"number_of_robots": 2, "sim_in_real_time": "x"}, "SimInRealTime must be a boolean"),
        ({"number_of_robots": 2, "initial_conditions": [1]}, "InitialConditions must be a numpy"),
        ({"number_of_robots": 2, "use_distance_sensors": 1}, "UseDistanceSensors must be a bool"),
        ({"number_of_robots": 2, "initial_conditions": np.zeros((3, 3))}, "3xN"),
        ({"number_of_robots": 2, "obstacles": np.zeros((2, 2))}, "Mx2x2"),
    ],
)
def test_v2_constructor_assertions(kw, phrase):
    with pytest.raises(AssertionError, match=phrase):
        robotarium.Robotarium(skip_initialization=True, **kw)


def test_v2_more_than_22_robots_is_a_value_error():
    with pytest.raises(ValueError, match="Sample larger than population"):
        robotarium.Robotarium(
            number_of_robots=23, skip_initialization=True, initial_conditions=np.zeros((3, 23))
        )


def test_v2_unknown_keywords_are_ignored_and_defaults_hold():
    r = robotarium.Robotarium(
        number_of_robots=1,
        skip_initialization=True,
        initial_conditions=np.zeros((3, 1)),
        colour="red",
    )
    assert r.show_figure is False  # v2 default
    assert r._sim_in_real_time is True


def test_v1_initial_conditions_are_copied_and_int_arrays_do_not_truncate():
    ic = np.array([[0], [0], [0]])  # integer dtype
    r = robotarium.Robotarium(1, False, False, ic)
    one_step(r, np.array([[0.2], [0.0]]))
    assert ic.tolist() == [[0], [0], [0]]
    assert r.poses[0, 0] == pytest.approx(0.2 * 0.033)


def test_v1_error_dicts_are_per_instance():
    a = v1([[2.0], [0.0], [0.0]])  # outside the arena
    b = v1([[0.0], [0.0], [0.0]])
    assert a._errors is not b._errors
    one_step(a, np.zeros((2, 1)))
    one_step(b, np.zeros((2, 1)))
    assert "boundary" in a._errors and b._errors == {}


def test_v1_constants():
    r = v1([[0.0], [0.0], [0.0]])
    assert r.time_step == 0.033 and r.base_length == 0.105 and r.wheel_radius == 0.016
    assert r.max_wheel_velocity == pytest.approx(12.5)
    assert r.max_angular_velocity == pytest.approx(0.4 / 0.11)
    assert r.boundaries == [-1.6, -1, 3.2, 2]
    assert r.collision_diameter == 0.135 and r.collision_offset == 0.025


def test_v2_constants():
    assert ARobotarium.BASE_LENGTH == 0.11 and ARobotarium.TIME_STEP == 0.033
    assert ARobotarium.MAX_ANGULAR_VELOCITY == pytest.approx(2 * 0.016 * 12.5 / 0.11)
    assert ARobotarium.BOUNDARIES.tolist() == [-1.6, 1.6, -1.0, 1.0]
    assert ARobotarium.DISTANCE_SENSORS_ORIENTATION.shape == (3, 7)
    assert ARobotarium.IMU_ORIENTATION[:2] == pytest.approx([0.05621, -0.0130372])


# --------------------------------------------------------------------------- guards


@pytest.mark.parametrize("make", [v1, v2])
def test_call_order_guards(make):
    r = make([[0.0], [0.0], [0.0]])
    with pytest.raises(AssertionError, match="get_poses"):
        r.step()  # before the first get_poses
    r.get_poses()
    with pytest.raises(AssertionError, match="Can only call get_poses\\(\\) once per call"):
        r.get_poses()
    r.step()
    with pytest.raises(AssertionError, match="Make sure"):
        r.step()
    r.get_poses()  # allowed again


@pytest.mark.parametrize("make", [v1, v2])
def test_get_poses_returns_a_copy(make):
    r = make([[0.0], [0.0], [0.0]])
    x = r.get_poses()
    x[:] = 99.0
    assert np.all(poses_of(r) == 0.0)


def test_v1_set_velocities_replaces_everything_and_persists():
    r = v1([[0.0, 0.5], [0.0, 0.0], [0.0, 0.0]])
    one_step(r, np.array([[0.1, 0.05], [0.0, 0.0]]))
    r.get_poses()
    r.step()  # no new command: the old one persists
    assert r.poses[0].tolist() == pytest.approx([2 * 0.1 * 0.033, 0.5 + 2 * 0.05 * 0.033])


def test_v2_set_velocities_addresses_columns():
    r = v2([[0.0, 0.5, -0.5], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    r.set_velocities(np.arange(3), np.array([[0.1, 0.1, 0.1], [0.0, 0.0, 0.0]]))
    r.set_velocities([2], np.array([[0.05], [0.0]]))
    assert r._velocities[0].tolist() == [0.1, 0.1, 0.05]
    with pytest.raises(AssertionError, match="must be <= number_of_robots"):
        r.set_velocities(np.arange(4), np.zeros((2, 4)))


# --------------------------------------------------------------------------- dynamics


@pytest.mark.parametrize(
    ("make", "expected"),
    [(v1, (0.01875, 3.452380952)), (v2, (0.0125, 3.409090909))],
)
def test_thresholding_known_answer(make, expected):
    r = make([[0.0], [0.0], [0.0]])
    one_step(r, np.array([[0.1], [5.0]]))
    assert velocities_of(r)[:, 0] == pytest.approx(expected, rel=1e-8)


@pytest.mark.parametrize(
    ("make", "limit"), [(v1, 2 * 0.016 * 12.5 / 0.105), (v2, 2 * 0.016 * 12.5 / 0.11)]
)
def test_pure_rotation_limit(make, limit):
    r = make([[0.0], [0.0], [0.0]])
    one_step(r, np.array([[0.0], [100.0]]))
    assert velocities_of(r)[:, 0] == pytest.approx([0.0, limit])


@pytest.mark.parametrize("make", [v1, v2])
def test_commands_within_limits_pass_unchanged(make):
    r = make([[0.0, 0.5], [0.0, 0.0], [0.0, 1.0]])
    dxu = np.array([[0.1, -0.1], [0.5, -1.0]])
    one_step(r, dxu.copy())
    assert velocities_of(r) == pytest.approx(dxu)


@given(
    v=st.floats(-1.0, 1.0),
    w=st.floats(-20.0, 20.0),
    gen=st.sampled_from(["v1", "v2"]),
)
def test_thresholded_wheels_never_exceed_the_limit(v, w, gen):
    from rps_compat import _kinematics as kin

    L = 0.105 if gen == "v1" else 0.11
    out = kin.threshold(np.array([[v], [w]]), 0.016, L, 12.5)
    wheels = kin.uni_to_diff(out, 0.016, L)
    assert np.all(np.abs(wheels) <= 12.5 + 1e-9)
    # a wheel under the limit is kept, one over it is clipped with its sign
    raw = kin.uni_to_diff(np.array([[v], [w]]), 0.016, L)
    assert wheels == pytest.approx(np.clip(raw, -12.5, 12.5), abs=1e-9)


@pytest.mark.parametrize("make", [v1, v2])
def test_euler_integration_against_hand_recursion(make):
    r = make([[0.1], [-0.2], [0.3]])
    x, y, th = 0.1, -0.2, 0.3
    for v, w in [(0.1, 1.0), (0.1, -1.0), (0.05, 0.5)]:
        one_step(r, np.array([[v], [w]]))
        x, y, th = x + 0.033 * v * math.cos(th), y + 0.033 * v * math.sin(th), th + 0.033 * w
    assert poses_of(r)[:, 0] == pytest.approx([x, y, th])


@pytest.mark.parametrize("make", [v1, v2])
def test_heading_is_wrapped(make):
    r = make([[0.0], [0.0], [math.pi - 0.01]])
    one_step(r, np.array([[0.0], [1.0]]))
    assert poses_of(r)[2, 0] == pytest.approx(math.pi - 0.01 + 0.033 - 2 * math.pi)


# --------------------------------------------------------------------------- validation


def test_v1_validation_counts():
    # robot 0 outside; robots 1, 2, 3 in a tight cluster (3 close pairs); actuator over.
    p = [[1.7, 0.0, 0.1, 0.05], [0.0, 0.0, 0.0, 0.08], [0.0, 0.0, 0.0, 0.0]]
    r = v1(p)
    cmd = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 30.0]])
    for _ in range(3):
        one_step(r, cmd.copy())
    e = r._errors
    assert e["boundary"] == {0: 3}
    assert e["collision"] == {1: 6, 2: 6, 3: 6}  # two partners x 3 steps each
    assert e["actuator"] == 3


def test_v1_validation_uses_offset_points():
    # centres 0.15 apart (> 0.135) but facing each other: offset points 0.10 apart.
    r = v1([[0.0, 0.15], [0.0, 0.0], [0.0, math.pi]])
    one_step(r, np.zeros((2, 2)))
    assert r._errors["collision"] == {0: 1, 1: 1}
    # back to back: offset points 0.20 apart, no collision
    r = v1([[0.0, 0.15], [0.0, 0.0], [math.pi, 0.0]])
    one_step(r, np.zeros((2, 2)))
    assert "collision" not in r._errors


def test_v1_boundary_is_strict():
    r = v1([[1.6, -1.6], [1.0, -1.0], [0.0, 0.0]])
    one_step(r, np.zeros((2, 2)))
    assert "boundary" not in r._errors


def test_v2_validation_counts_per_step_and_per_pair():
    p = [[1.7, -1.7, 0.0, 0.1, 0.05], [0.0, 0.0, 0.0, 0.0, 0.08], [0.0] * 5]
    r = v2(p)
    cmd = np.zeros((2, 5))
    cmd[1, 4] = 30.0
    for _ in range(3):
        one_step(r, cmd.copy())
    assert r._errors == {
        "robots_outside_boundaries": 3,  # two robots out, counted once per step
        "robots_too_close": 9,  # three pairs x three steps
        "exceeded_actuator_limits": 3,
    }


def test_validation_sees_raw_commands_and_start_of_step_poses():
    # The robot starts inside and crosses the boundary during the step: not counted yet.
    r = v2([[1.599], [0.0], [0.0]])
    one_step(r, np.array([[0.2], [0.0]]))
    assert "robots_outside_boundaries" not in r._errors
    one_step(r, np.array([[0.0], [0.0]]))
    assert r._errors["robots_outside_boundaries"] == 1


@given(st.integers(2, 30), st.integers(0, 2**32 - 1))
def test_vectorised_pair_count_matches_brute_force(n, seed):
    from rps_compat import _kinematics as kin

    g = np.random.default_rng(seed)
    p = np.vstack((g.uniform(-0.4, 0.4, (2, n)), g.uniform(-np.pi, np.pi, n)))
    q = p[:2] + 0.025 * np.vstack((np.cos(p[2]), np.sin(p[2])))
    brute = sum(np.hypot(*(q[:, i] - q[:, j])) <= 0.135 for i in range(n) for j in range(i + 1, n))
    assert int(kin.close_pairs(p, 0.025, 0.135).sum()) == brute


# --------------------------------------------------------------------------- reports


def test_v1_report_without_errors(capsys):
    r = v1([[0.0], [0.0], [0.0]])
    for _ in range(40):
        one_step(r, np.array([[0.05], [0.0]]))
    r.call_at_scripts_end()
    out = capsys.readouterr().out
    assert "##### DEBUG OUTPUT #####" in out
    assert (
        "Your simulation will take approximately 2 real seconds when deployed on the "
        "Robotarium." in out
    )  # ceil(40 * 0.033)
    assert "No errors in your simulation! Acceptance of your experiment is likely!" in out
    assert "QP failures" not in out


def test_v1_report_with_errors(capsys):
    r = v1([[1.7, 0.0, 0.1], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    for _ in range(2):
        one_step(r, np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 40.0]]))
    r.call_at_scripts_end()
    out = capsys.readouterr().out
    assert "\t Simulation had 2 iteration(s) robots were outside the boundaries." in out
    assert "\t Simulation had 2 iteration(s) where robots collided." in out
    assert (
        "\t Simulation had 2 iteration(s) where the actuator limits of at least one robot "
        "were exceeded and thresholded to their maximum rotational velocity."
    ) in out
    assert "No errors" not in out


def test_v2_report_variants(capsys):
    r = v2([[0.0], [0.0], [0.0]])
    one_step(r, np.zeros((2, 1)))
    r.debug()
    out = capsys.readouterr().out
    assert "Your simulation took approximately 0.03 real seconds to execute." in out
    assert (
        "No errors or warnings in your simulation!  Your script will run on the Robotarium!" in out
    )

    r = v2([[0.0], [0.0], [0.0]])
    one_step(r, np.array([[0.0], [40.0]]))
    one_step(r, np.zeros((2, 1)))
    one_step(r, np.zeros((2, 1)))
    r.debug()
    out = capsys.readouterr().out
    assert "No hard errors detected, your script will run on the Robotarium!" in out
    assert (
        "WARNING: 1 out of 3 (~33%) timesteps had velocity command(s) exceed actuator "
        "limits." in out
    )

    r = v2([[1.7, 0.0, 0.1], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    one_step(r, np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 40.0]]))
    r.debug()
    out = capsys.readouterr().out
    assert "Errors detected, your script will NOT run on the Robotarium!" in out
    assert "Simulation had 1 time steps where robots were too close (potential collision)." in out
    assert "Simulation had 1 time steps where robots were outside boundaries." in out
    assert (
        "Please fix the noted errors in your simulation; otherwise, your experiment will be "
        "rejected." in out
    )
    assert "WARNING" not in out


@pytest.mark.parametrize("make", [v1, v2])
def test_reports_add_barrier_failures_line(make, capsys):
    r = make([[0.0], [0.0], [0.0]])
    one_step(r, np.zeros((2, 1)))
    with pytest.warns(RuntimeWarning):
        diagnostics.record_barrier_failure("create_si_barrier_certificate", "test")
        diagnostics.record_barrier_failure("create_si_barrier_certificate", "test")
    (r.call_at_scripts_end if make is v1 else r.debug)()
    out = capsys.readouterr().out
    assert "Barrier certificate QP failures" in out and "create_si_barrier_certificate: 2" in out
    # the original phrases are untouched
    assert ("No errors in your simulation!" in out) or ("No errors or warnings" in out)


# --------------------------------------------------------------------------- pacing


class FakeClock:
    def __init__(self):
        self.t = 100.0
        self.sleeps: list[float] = []

    def perf_counter(self):
        return self.t

    def sleep(self, dt):
        self.sleeps.append(dt)
        self.t += dt


@pytest.mark.parametrize("real_time", [True, False])
def test_real_time_pacing(monkeypatch, real_time):
    import rps_compat.robotarium_abc as abc_mod

    clock = FakeClock()
    monkeypatch.setattr(abc_mod.time, "perf_counter", clock.perf_counter)
    monkeypatch.setattr(abc_mod.time, "sleep", clock.sleep)
    r = robotarium.Robotarium(
        number_of_robots=1,
        sim_in_real_time=real_time,
        skip_initialization=True,
        initial_conditions=np.zeros((3, 1)),
    )
    for work in (0.010, 0.050, 0.0):
        r.get_poses()
        clock.t += work  # the script's own computation
        r.step()
    if real_time:
        # 0.033 s per step from the previous sync: 0.023 left, none (late), then 0.033
        assert clock.sleeps == pytest.approx([0.023, 0.033])
    else:
        assert clock.sleeps == []


def test_real_time_pacing_switched_off_by_environment(monkeypatch):
    import rps_compat.robotarium_abc as abc_mod

    clock = FakeClock()
    monkeypatch.setattr(abc_mod.time, "perf_counter", clock.perf_counter)
    monkeypatch.setattr(abc_mod.time, "sleep", clock.sleep)
    monkeypatch.setenv("RPS_COMPAT_REAL_TIME", "0")
    r = robotarium.Robotarium(
        number_of_robots=1,
        sim_in_real_time=True,
        skip_initialization=True,
        initial_conditions=np.zeros((3, 1)),
    )
    for _ in range(3):
        r.get_poses()
        r.step()
    assert clock.sleeps == []


# --------------------------------------------------------------------------- figures


def test_v1_always_has_axes_and_moves_patches():
    r = v1([[0.0], [0.0], [0.0]], show_figure=True)
    assert r.figure is not None and r.axes is not None
    one_step(r, np.array([[0.2], [0.0]]))
    tf = r.chassis_patches[0].get_data_transform() - r.axes.transData
    assert tf.transform([(0.0, 0.0)])[0] == pytest.approx([0.2 * 0.033, 0.0])
    r.figure.canvas.draw()  # renders headless


def test_v1_figure_exists_without_show_figure():
    r = v1([[0.0], [0.0], [0.0]], show_figure=False)
    assert r.axes.get_xlim() == pytest.approx((-1.7, 1.7))


def test_v2_figure_only_with_show_figure(tmp_path):
    r = v2([[0.0], [0.0], [0.0]])
    with pytest.raises(AttributeError):
        r._axes_handle  # noqa: B018
    r = v2(
        [[0.0, 0.5], [0.0, 0.0], [0.0, 1.0]],
        show_figure=True,
        use_distance_sensors=True,
        show_distance_rays=True,
        obstacles=np.array([[[1.0, -1.0], [1.0, 1.0]]]),
    )
    assert r._fig.get_size_inches() == pytest.approx((8.25, 5.25))
    assert r._axes_handle.get_xlim() == pytest.approx((-1.65, 1.65))
    one_step(r, np.array([[0.1, 0.1], [0.0, 0.0]]))
    r._fig.savefig(tmp_path / "frame.png")
    assert (tmp_path / "frame.png").stat().st_size > 0


# --------------------------------------------------------------------------- seeding


def _seeded_run():
    rps_compat.seed(1234)
    r = robotarium.Robotarium(number_of_robots=3, sim_in_real_time=False, use_distance_sensors=True)
    out = []
    for _ in range(20):
        x = r.get_poses()
        r.set_velocities(np.arange(3), np.array([[0.1, 0.05, 0.0], [0.3, -0.2, 1.0]]))
        r.step()
        out.append(
            (x, r.get_distances(), r.get_encoders(), r.get_accelerations(), r.get_orientations())
        )
    return r._iteration, out


def test_seeded_runs_are_identical():
    it_a, a = _seeded_run()
    it_b, b = _seeded_run()
    assert it_a == it_b
    for ra, rb in zip(a, b):
        for xa, xb in zip(ra, rb):
            np.testing.assert_array_equal(xa, xb)


def test_env_seed_is_used(monkeypatch):
    from rps_compat.utilities.misc import generate_initial_conditions

    monkeypatch.setattr(api, "_rng", None)
    monkeypatch.setenv("RPS_COMPAT_SEED", "77")
    a = generate_initial_conditions(5)
    monkeypatch.setattr(api, "_rng", None)
    b = generate_initial_conditions(5)
    np.testing.assert_array_equal(a, b)
    monkeypatch.setattr(api, "_rng", None)
    monkeypatch.setenv("RPS_COMPAT_SEED", "not a number")
    with pytest.raises(ValueError, match="RPS_COMPAT_SEED"):
        api.rng()


def test_bad_velocity_commands_are_assertions():
    r = v1([[0.0, 0.5], [0.0, 0.0], [0.0, 0.0]])
    with pytest.raises(AssertionError, match="velocities must be a 2xN"):
        r.set_velocities(np.arange(2), np.zeros((2, 3)))
    cmd = np.array([[0.1, 0.1], [30.0, 0.0]])
    r.set_velocities(np.arange(2), cmd)
    r.get_poses()
    r.step()
    assert cmd[1, 0] == 30.0  # the caller's array is not thresholded in place
    r2 = v2([[0.0, 0.5], [0.0, 0.0], [0.0, 0.0]])
    with pytest.raises(AssertionError, match="ids"):
        r2.set_velocities([0, 5], np.zeros((2, 2)))
    with pytest.raises(AssertionError, match="2xN"):
        r2.set_velocities([0], np.zeros(2))


# --------------------------------------------------------------------------- v2 drive


def _nudging_barrier(*_args, **_kwargs):
    """A stand-in for the drive's barrier that reproduces the stall of B3 on purpose.

    Robot 1 is slowed so that the drive keeps running; once robot 0's nominal command
    is zero (it reached its pose and finished rotating), a "neighbour" pushes it
    forward for 25 steps (0.08 m at 0.1 m/s), past the 0.05 m tolerance. The hybrid
    controller has cleared robot 0's approach flag, so the original never moves it again.
    """
    left = [25]

    def barrier(dxu, x):
        dxu = np.array(dxu, dtype=float)
        dxu[:, 1] *= 0.3
        if not dxu[:, 0].any() and left[0] > 0:
            dxu[0, 0] = 0.1
            left[0] -= 1
        return dxu

    return barrier


_DRIVE_TARGETS = np.array([[0.0, 0.8], [0.0, 0.0], [0.0, 0.0]])


def _drive(monkeypatch, faithful, targets=_DRIVE_TARGETS, nudge=True, seed=3):
    import warnings

    import rps_compat.utilities.barrier_certificates as bc

    if nudge:
        monkeypatch.setattr(bc, "create_uni_barrier_certificate", _nudging_barrier)
    monkeypatch.setenv(robotarium.FAITHFUL_INIT_ENV, "1" if faithful else "0")
    rps_compat.seed(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the drive's barrier may warn about its QP
        return robotarium.Robotarium(
            number_of_robots=targets.shape[1], sim_in_real_time=False, initial_conditions=targets
        )


def _at_targets(r, targets):
    x = r._poses
    dth = np.arctan2(np.sin(x[2] - targets[2]), np.cos(x[2] - targets[2]))
    return np.linalg.norm(x[:2] - targets[:2], axis=0).max() < 0.05 and np.abs(dth).max() < 0.2


def test_robust_drive_counts_and_reports_the_fix_ups_it_applies(monkeypatch, capsys):
    r = _drive(monkeypatch, faithful=False)
    assert _at_targets(r, _DRIVE_TARGETS)
    counts = r.initialization_intervention_counts
    assert counts["re-armed approach"] >= 1  # robot 0 was re-armed at least once
    assert r.initialization_interventions == sum(counts.values())
    assert r.initialization_faithful is False
    n = r.initialization_interventions
    phrase = f"the initialization drive needed {n} interventions the real Robotarium does not make"
    out = capsys.readouterr().out
    assert out.index("At initial conditions") < out.index(phrase)
    r.get_poses()
    r.step()
    r.debug()
    report = capsys.readouterr().out
    # One verdict: a start the server's drive would hang on never "will run".
    assert "Errors detected, your script will NOT run on the Robotarium!" in report
    assert phrase in report and "will run on the Robotarium" not in report
    assert "the script would hang on the testbed" in report


def test_faithful_drive_reports_the_stall_the_server_would_loop_on(monkeypatch):
    with pytest.raises(RuntimeError, match="initialization drive stalled: robots 0 ") as err:
        _drive(monkeypatch, faithful=True)
    assert "space the initial conditions further apart" in str(err.value)
    # ... long before the iteration cap: the stall limit bounds it
    assert RobotariumV2.INITIALIZATION_STALL_STEPS < RobotariumV2.INITIALIZATION_MAX_ITERATIONS


def test_both_drives_agree_when_no_fix_up_is_needed(monkeypatch):
    """Same seed, a start the drive reaches unaided: identical runs, zero interventions."""
    targets = np.array([[-0.5, 0.0, 0.6], [0.2, -0.3, 0.3], [0.0, np.pi / 2, -2.0]])
    robust = _drive(monkeypatch, faithful=False, targets=targets, nudge=False, seed=11)
    faithful = _drive(monkeypatch, faithful=True, targets=targets, nudge=False, seed=11)
    assert robust.initialization_interventions == 0 == faithful.initialization_interventions
    assert faithful.initialization_faithful is True
    assert robust._iteration == faithful._iteration
    np.testing.assert_array_equal(robust._poses, faithful._poses)
    assert _at_targets(faithful, targets)


def test_skipped_drive_has_no_interventions():
    r = v2([[0.0], [0.0], [0.0]])
    assert r.initialization_interventions == 0


@pytest.mark.parametrize(("raw", "want"), [("", False), ("0", False), ("1", True), ("TRUE", True)])
def test_faithful_switch_values(monkeypatch, raw, want):
    monkeypatch.setenv(robotarium.FAITHFUL_INIT_ENV, raw)
    assert robotarium.faithful_initialization() is want


def test_faithful_switch_rejects_typos(monkeypatch):
    monkeypatch.setenv(robotarium.FAITHFUL_INIT_ENV, "on please")
    with pytest.raises(ValueError, match="RPS_COMPAT_FAITHFUL_INIT must be 0 or 1"):
        robotarium.faithful_initialization()
