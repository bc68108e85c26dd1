"""v2 distance readings over many steps follow the official reading model (issue 23).

Robots drive through a walled arena under ``rps_compat``'s v2 ``Robotarium`` for many
steps; after each step the readings (``get_distances()``) are compared with the true
distances at the post-step poses (``get_poses()``), computed noise-free by the same ray
geometry (itself checked against a scalar oracle in ``test_rps_sensors.py``). The
oracle is the distribution the official facts state (API notes B6, the official
``rps/utilities/sensors.py``), computed here in closed form: nothing hit -> -1; else
-1 with probability p_d = 0.035; else uniform on [0, R] with probability p_o = 0.014;
else clip(d + N(0, (0.03 d)²), 0, R). Checked: the dropout and outlier rates, the
outliers' values, the Gaussian part, and that outliers and dropouts are independent
from step to step and between neighbouring sensors (no clustering). The same checks
run on the scalar reference model of ``tests/sensor_reference.py`` so that the test
itself is known to accept the stated model.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats
from sensor_reference import ReferenceReadings

import rps_compat
import rps_compat.robotarium as robotarium
from rps_compat import api
from rps_compat.robotarium_abc import ARobotarium
from rps_compat.utilities import sensors as sn

R = ARobotarium.DISTANCE_SENSOR_RANGE
P_D = ARobotarium.DISTANCE_SENSOR_DROPOUT_PROB
P_O = ARobotarium.DISTANCE_SENSOR_OUTLIER_PROB
ERR = ARobotarium.DISTANCE_SENSOR_ERROR
#: |reading - d| beyond this many noise sds (0.03 d) is not the Gaussian part (P < 2e-9)
FAR_SD = 6.0
#: Readings of rays whose true distance exceeds this are left out of the Gaussian
#: check (below it the window stays inside [0, R], so clipping never acts)
D_GAUSS = 1.0
WALLS = np.array(
    [
        [[-1.6, -1.0], [1.6, -1.0]],
        [[-1.6, 1.0], [1.6, 1.0]],
        [[-1.6, -1.0], [-1.6, 1.0]],
        [[1.6, -1.0], [1.6, 1.0]],
        [[-0.3, -0.4], [0.3, 0.4]],
    ]
)
N_ROBOTS = 12
STEPS = 600
#: z-score bound of the count checks (two-sided, about 7e-6 per check)
Z = 4.5


@pytest.fixture(autouse=True)
def _reset():
    yield
    api.set_generation(None)


def _drive(seed: int):
    """Readings (T, 7, N) and noise-free true distances (T, 7, N; inf where nothing hit)."""
    rps_compat.seed(seed)
    g = np.random.default_rng(seed)
    start = np.vstack(
        (
            np.linspace(-1.3, 1.3, N_ROBOTS),
            np.where(np.arange(N_ROBOTS) % 2, 0.6, -0.6),
            g.uniform(-np.pi, np.pi, N_ROBOTS),
        )
    )
    r = robotarium.Robotarium(
        number_of_robots=N_ROBOTS,
        show_figure=False,
        sim_in_real_time=False,
        initial_conditions=start,
        obstacles=WALLS,
        use_distance_sensors=True,
        skip_initialization=True,
    )
    # slow forward drive with a varying turn rate, so every ray sweeps the walls
    omega = g.uniform(-1.0, 1.0, N_ROBOTS)
    readings, truth = [], []
    r.get_poses()
    for t in range(STEPS):
        r.set_velocities(np.arange(N_ROBOTS), np.vstack((np.full(N_ROBOTS, 0.02), omega)))
        r.step()
        x = r.get_poses()
        readings.append(r.get_distances())
        exact = sn.simulate_distance_sensors(
            x,
            WALLS,
            ARobotarium.DISTANCE_SENSORS_ORIENTATION,
            0.11,
            0.01,
            R,
            0.0,
            0.0,
            0.0,
            rng=np.random.default_rng(0),
        )
        truth.append(np.where(exact >= 0, exact, np.inf))
        if t % 100 == 99:
            omega = g.uniform(-1.0, 1.0, N_ROBOTS)
    return np.array(readings), np.array(truth)


def _count_check(observed: int, p: np.ndarray, what: str) -> None:
    """``observed`` successes of independent trials with success probabilities ``p``."""
    mean, sd = p.sum(), np.sqrt((p * (1 - p)).sum())
    assert abs(observed - mean) <= Z * sd, (
        f"{what}: {observed} seen, {mean:.1f} ± {sd:.1f} expected"
    )


def _window(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The interval around d holding the Gaussian part (m)."""
    w = FAR_SD * ERR * d
    return np.maximum(d - w, 0.0), np.minimum(d + w, R)


def _p_far(d: np.ndarray) -> np.ndarray:
    """P(a uniform [0, R] outlier lands outside the window around d)."""
    lo, hi = _window(d)
    return 1.0 - (hi - lo) / R


def _check_model(readings: np.ndarray, truth: np.ndarray) -> None:
    seen = np.isfinite(truth)
    # nothing hit: always -1
    assert np.all(readings[~seen] == -1.0)
    d, rd = truth[seen], readings[seen]
    assert np.all((rd == -1.0) | ((rd >= 0.0) & (rd <= R)))
    drop = rd == -1.0
    _count_check(int(drop.sum()), np.full(d.size, P_D), "dropouts")
    # readings far from the truth are outliers; their expected count is exact
    lo, hi = _window(d)
    far = ~drop & ((rd < lo) | (rd > hi))
    _count_check(int(far.sum()), (1 - P_D) * P_O * _p_far(d), "far outliers")
    # their values are uniform on [0, R] minus the window around d: map to U(0, 1)
    fr, flo, fhi = rd[far], lo[far], hi[far]
    u = np.where(fr < flo, fr, fr - (fhi - flo)) / (R - (fhi - flo))
    assert stats.kstest(u, "uniform").pvalue > 1e-4
    # the Gaussian part: standardised residuals of the near readings are N(0, 1), cut
    # at ±6 (outliers that land in the window are below 0.5 % of them)
    near = ~drop & ~far & (d <= D_GAUSS)
    z = (rd[near] - d[near]) / (ERR * d[near])
    assert stats.kstest(z, "norm").pvalue > 1e-4
    _check_independence(readings, truth)


def _check_independence(readings: np.ndarray, truth: np.ndarray) -> None:
    seen = np.isfinite(truth)
    d, rd = truth[seen], readings[seen]
    drop = rd == -1.0
    lo, hi = _window(d)
    far = ~drop & ((rd < lo) | (rd > hi))
    # independence: an outlier or dropout in one step says nothing about the next step
    # of the same sensor, nor about the neighbouring sensor in the same step
    odd = np.zeros(truth.shape, dtype=bool)
    odd[seen] = drop | far
    rate = np.zeros(truth.shape)
    rate[seen] = P_D + (1 - P_D) * P_O * _p_far(truth[seen])
    for a, b, pa, pb, what in (
        (odd[1:], odd[:-1], rate[1:], rate[:-1], "step t and t+1"),
        (odd[:, 1:], odd[:, :-1], rate[:, 1:], rate[:, :-1], "sensors j and j+1"),
    ):
        _count_check(int((a & b).sum()), (pa * pb).ravel(), f"odd readings at {what}")


@pytest.fixture(scope="module")
def driven():
    try:
        return _drive(7)
    finally:
        api.set_generation(None)


@pytest.mark.slow
def test_readings_follow_the_official_model_over_many_steps(driven):
    readings, truth = driven
    assert np.isfinite(truth).mean() > 0.5  # most rays see a wall or a robot
    _check_model(readings, truth)


@pytest.mark.slow
def test_the_check_accepts_the_scalar_reference_model(driven):
    _, truth = driven
    model = ReferenceReadings(11)
    readings = np.array([model(d, R, ERR, P_D, P_O) for d in truth])
    _check_model(readings, truth)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("p_d", "p_o", "err", "match"),
    [(0.05, P_O, ERR, "dropouts"), (P_D, 2 * P_O, ERR, "far outliers"), (P_D, P_O, 0.04, "kstest")],
)
def test_the_check_rejects_other_rates(driven, p_d, p_o, err, match):
    _, truth = driven
    model = ReferenceReadings(12)
    readings = np.array([model(d, R, err, p_d, p_o) for d in truth])
    with pytest.raises(AssertionError, match=match):
        _check_model(readings, truth)


def test_the_check_rejects_clustered_outliers():
    """A model whose outliers come in bursts (same rate) fails the independence check."""
    g = np.random.default_rng(3)
    t, s, n = 600, 7, 8
    truth = np.full((t, s, n), 0.5)
    readings = 0.5 + ERR * 0.5 * g.standard_normal((t, s, n))
    readings[g.random((t, s, n)) < P_D] = -1.0
    # outliers of one sensor last 5 steps each, starting at a fifth of the rate
    start = g.random((t, s, n)) < (1 - P_D) * P_O / 5
    burst = np.zeros_like(start)
    for k in range(5):
        burst[k:] |= start[: t - k]
    readings[burst] = g.uniform(0.0, R, burst.sum())
    with pytest.raises(AssertionError, match="odd readings at step t and t"):
        _check_independence(readings, truth)
    # the same readings without the bursts (outliers of one step only) pass
    single = readings.copy()
    single[burst & ~start] = 0.5
    _check_independence(single, truth)
