"""v2 sensors (distance, encoders, IMU) and the v2 initialization drive."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import rps_compat
import rps_compat.robotarium as robotarium
from rps_compat import api
from rps_compat.robotarium_abc import ARobotarium
from rps_compat.utilities import sensors as sn

SENSORS = ARobotarium.DISTANCE_SENSORS_ORIENTATION


@pytest.fixture(autouse=True)
def _reset():
    yield
    api.set_generation(None)


def exact(poses, obstacles=None, with_robots=True, **noise):
    """Readings with every noise term off unless given."""
    p = dict(
        distance_sensor_error=0.0,
        distance_sensor_dropout_prob=0.0,
        distance_sensor_outlier_prob=0.0,
    )
    p.update(noise)
    g = np.random.default_rng(0)
    if with_robots:
        return sn.simulate_distance_sensors(
            np.array(poses, float),
            obstacles,
            SENSORS,
            0.11,
            0.01,
            1.2,
            p["distance_sensor_error"],
            p["distance_sensor_dropout_prob"],
            p["distance_sensor_outlier_prob"],
            rng=g,
        )
    return sn.simulate_distance_sensors_without_robots(
        np.array(poses, float),
        obstacles,
        SENSORS,
        1.2,
        p["distance_sensor_error"],
        p["distance_sensor_dropout_prob"],
        p["distance_sensor_outlier_prob"],
        rng=g,
    )


WALL = np.array([[[0.5, -1.0], [0.5, 1.0]]])


def test_front_sensor_sees_a_wall():
    d = exact([[0.0], [0.0], [0.0]], WALL)
    assert d.shape == (7, 1)
    assert d[3, 0] == pytest.approx(0.5 - 0.01 - 0.05)  # shifted centre + sensor x
    # the 45° sensors at (0.04, ±0.05) hit the wall after (0.5 - 0.05) / cos 45°
    assert d[2, 0] == pytest.approx((0.5 - 0.05) * math.sqrt(2))
    assert d[4, 0] == pytest.approx((0.5 - 0.05) * math.sqrt(2))
    assert np.all(d[[0, 1, 5, 6], 0] == -1)  # side and rear rays miss or run parallel
    assert exact([[0.0], [0.0], [0.0]], WALL, with_robots=False)[3, 0] == pytest.approx(0.45)


def test_out_of_range_and_segment_end():
    far = np.array([[[2.0, -1.0], [2.0, 1.0]]])
    assert np.all(exact([[0.0], [0.0], [0.0]], far) == -1)
    short = np.array([[[0.5, 0.1], [0.5, 1.0]]])  # above the front ray
    assert exact([[0.0], [0.0], [0.0]], short)[3, 0] == -1


def test_rotated_robot():
    d = exact([[0.0], [0.0], [np.pi / 2]], np.array([[[-1.0, 0.7], [1.0, 0.7]]]))
    assert d[3, 0] == pytest.approx(0.7 - 0.06)


def test_sensors_see_other_robots_but_not_themselves():
    d = exact([[0.0, 0.5], [0.0, 0.0], [0.0, np.pi]])
    # B's disc (radius 0.055) is centred at its shifted centre 0.49
    assert d[3, 0] == pytest.approx(0.49 - 0.06 - 0.055)
    assert d[3, 1] == pytest.approx((0.5 - 0.06) - 0.01 - 0.055)
    single = exact([[0.0], [0.0], [0.0]])
    assert np.all(single == -1)


def test_noise_model_branches():
    p = [[0.0], [0.0], [0.0]]
    assert np.all(exact(p, WALL, distance_sensor_dropout_prob=1.0) == -1)
    out = exact(p, WALL, distance_sensor_outlier_prob=1.0)
    hit = np.array([2, 3, 4])
    assert np.all((out[hit] >= 0) & (out[hit] <= 1.2))
    g = np.random.default_rng(1)
    poses = np.zeros((3, 4000))
    poses[1] = np.linspace(-0.9, 0.9, 4000)
    # 4000 robots stacked along the wall would see each other: segments only
    d = sn.simulate_distance_sensors_without_robots(
        poses, WALL, SENSORS, 1.2, 0.03, 0.0, 0.0, rng=g
    )[3]
    rel = (d - 0.45) / 0.45
    assert abs(rel.mean()) < 0.003 and rel.std() == pytest.approx(0.03, rel=0.1)


def v2(n=2, **kw):
    p = np.array([[0.0, 0.5], [0.0, 0.0], [0.0, np.pi]])[:, :n]
    return robotarium.Robotarium(
        number_of_robots=n,
        sim_in_real_time=False,
        initial_conditions=p,
        skip_initialization=True,
        **kw,
    )


def test_robotarium_distance_getters():
    r = v2(use_distance_sensors=True, obstacles=WALL)
    assert np.all(np.isnan(r.get_distances()))
    r.get_poses()
    r.step()
    d = r.get_distances()
    assert d.shape == (7, 2) and not np.any(np.isnan(d))
    e = r.get_distance_endpoints()
    assert e.shape == (2, 7, 2)
    origins, dirs = sn.ray_geometry(r._poses, SENSORS)
    for i in range(2):
        for j in range(7):
            if d[j, i] >= 0:
                assert e[:, j, i] == pytest.approx(origins[j, i] + d[j, i] * dirs[j, i])
            else:
                assert np.all(np.isnan(e[:, j, i]))
    r2 = v2()
    r2.get_poses()
    r2.step()
    assert np.all(np.isnan(r2.get_distances()))
    with pytest.raises(AttributeError):
        r2.get_distance_endpoints()


def test_encoders_gyro_magnetometer_orientation_accelerometer():
    rps_compat.seed(5)
    r = v2(1)
    v, w = 0.1, 0.5
    for _ in range(10):
        r.get_poses()
        r.set_velocities([0], np.array([[v], [w]]))
        r.step()
    enc = r.get_encoders()
    assert enc.dtype == np.int32 and enc.shape == (2, 1)
    counts_per_rad = 28 * 100.37 / (2 * np.pi)
    for row, phi in enumerate(((2 * v - 0.11 * w) / 0.032, (2 * v + 0.11 * w) / 0.032)):
        assert enc[row, 0] == pytest.approx(10 * phi * 0.033 * counts_per_rad, abs=40)
    assert r.get_gyros()[:, 0] == pytest.approx([0, 0, w], abs=0.02)
    th = r._poses[2, 0]
    mag = r.get_magnetic_fields()[:, 0]
    assert mag == pytest.approx([6.0712 * np.cos(th), -6.0712 * np.sin(th), -39.8594], abs=30)
    o = r.get_orientations()
    assert o.shape == (1,) and 0 <= o[0] < 360
    assert o[0] == pytest.approx(np.degrees(th) % 360, abs=2.0)
    acc = r.get_accelerations()[:, 0]
    ox, oy = ARobotarium.IMU_ORIENTATION[:2]
    assert acc == pytest.approx([-(w**2) * ox, -(w**2) * oy, -9.81], abs=0.3)


def test_initialization_drive_reaches_targets_counts_iterations_and_skips_validation(capsys):
    rps_compat.seed(11)
    targets = np.array([[-0.5, 0.0, 0.6], [0.2, -0.3, 0.3], [0.0, np.pi / 2, -2.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = robotarium.Robotarium(
            number_of_robots=3, sim_in_real_time=False, initial_conditions=targets
        )
    out = capsys.readouterr().out
    assert "Initializing 3 robots to initial conditions..." in out
    assert "At initial conditions... Starting Experiment" in out
    x = r.get_poses()
    assert np.linalg.norm(x[:2] - targets[:2], axis=0).max() <= 0.05
    dth = np.arctan2(np.sin(x[2] - targets[2]), np.cos(x[2] - targets[2]))
    assert np.abs(dth).max() <= 0.2
    assert r._iteration > 50 and r._errors == {}
    assert np.abs(r.get_encoders()).sum() > 0  # encoders include the drive
    assert r.initializing is False
    assert np.all(r._velocities == 0)
    r.step()  # the guard is ready for the script's loop


def test_unreachable_initial_conditions_fail_clearly(monkeypatch):
    from rps_compat.robotarium import RobotariumV2

    monkeypatch.setattr(RobotariumV2, "INITIALIZATION_MAX_ITERATIONS", 60)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(RuntimeError, match="could not reach initial conditions"):
            robotarium.Robotarium(
                number_of_robots=1,
                sim_in_real_time=False,
                initial_conditions=np.array([[1.0], [0.5], [0.0]]),
            )


def _scalar_reading(o, d, segs, centres, me, radius=0.055, rng_=1.2):
    """Loop-based true distance of one ray (independent of the vectorised code)."""
    best = rng_
    for p, q in segs:
        r = d * rng_
        s = q - p
        den = r[0] * s[1] - r[1] * s[0]
        if abs(den) < 1e-10:
            continue
        qp = p - o
        t = (qp[0] * s[1] - qp[1] * s[0]) / den
        u = (qp[0] * r[1] - qp[1] * r[0]) / den
        if 0 <= t <= 1 and 0 <= u <= 1:
            best = min(best, t * rng_)
    for j, c in enumerate(centres):
        if j == me:
            continue
        rel = c - o
        proj = rel @ d
        perp2 = rel @ rel - proj * proj
        if 0 <= proj <= rng_ and perp2 <= radius**2:
            hit = proj - math.sqrt(radius**2 - perp2)
            if hit >= 0:
                best = min(best, hit)
    return best if best < rng_ else -1.0


def test_vectorised_sensors_match_a_scalar_oracle():
    g = np.random.default_rng(42)
    for _ in range(20):
        n, m = int(g.integers(1, 6)), int(g.integers(0, 5))
        poses = np.vstack((g.uniform(-1, 1, (2, n)), g.uniform(-np.pi, np.pi, n)))
        segs = g.uniform(-1.2, 1.2, (m, 2, 2))
        got = exact(poses, segs if m else None)
        centres = (poses[:2] + 0.01 * np.vstack((np.cos(poses[2]), np.sin(poses[2])))).T
        for i in range(n):
            th = poses[2, i]
            rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
            for k in range(7):
                origin = centres[i] + rot @ SENSORS[:2, k]
                heading = th + SENSORS[2, k]
                direction = np.array([math.cos(heading), math.sin(heading)])
                want = _scalar_reading(origin, direction, segs, centres, i)
                assert got[k, i] == pytest.approx(want, abs=1e-12)


@pytest.mark.slow
def test_initialization_drive_with_twelve_default_targets():
    rps_compat.seed(2026)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = robotarium.Robotarium(number_of_robots=12, sim_in_real_time=False)
    x = r.get_poses()
    # default targets: spaced 0.5 m apart, so every robot is near a distinct one
    d = np.linalg.norm(x[:2, :, None] - x[:2, None, :], axis=0)
    assert d[np.triu_indices(12, 1)].min() > 0.35
    assert r._errors == {} and r._iteration > 100
