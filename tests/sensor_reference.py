"""The official v2 distance-reading model, one reading at a time, as its facts state it.

Facts (the API notes, B6, and the official ``rps/utilities/sensors.py``): for a true
distance d along a ray of length R,

- d >= R (nothing hit): the reading is -1;
- else one uniform draw decides a dropout (-1) with probability ``dropout``;
- if it is not a dropout, a second, fresh uniform draw decides an outlier with
  probability ``outlier``, whose value is uniform on [0, R];
- otherwise the reading is clip(d + N(0, (error d)²), 0, R).

The draws come from numpy's legacy global-style generator (``RandomState``), readings
in the official loop order (robot by robot, sensor by sensor), and only the draws a
branch needs are taken. So the overall outlier rate of a seen ray is
(1 - dropout) * outlier. This is a plain scalar loop: the independent reference the
vectorised ``rps_compat.utilities.sensors`` model is compared with (statistics test,
``bench/bench_sensor_avoidance.py --sensors reference``).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np


class ReferenceReadings:
    """Scalar reading model with its own ``RandomState`` stream.

    Parameters
    ----------
    seed : int
        Seed of the ``numpy.random.RandomState`` the draws come from.
    """

    def __init__(self, seed: int) -> None:
        self.state = np.random.RandomState(seed)

    def __call__(
        self,
        true_d: np.ndarray,
        max_range: float,
        error: float,
        dropout: float,
        outlier: float,
        _g: object = None,
    ) -> np.ndarray:
        """Readings (S, N) in m for true distances (S, N) in m (inf or >= R: nothing hit)."""
        rs = self.state
        out = np.empty(true_d.shape)
        n_sensors, n_robots = true_d.shape
        for i in range(n_robots):
            for j in range(n_sensors):
                d = float(true_d[j, i])
                if not d < max_range:
                    out[j, i] = -1.0
                elif rs.rand() < dropout:
                    out[j, i] = -1.0
                elif rs.rand() < outlier:
                    out[j, i] = rs.uniform(0.0, max_range)
                else:
                    noisy = d + error * d * rs.randn()
                    out[j, i] = min(max(noisy, 0.0), max_range)
        return out


@contextmanager
def reference_readings(seed: int) -> Iterator[ReferenceReadings]:
    """Make ``rps_compat``'s distance sensors read through :class:`ReferenceReadings`.

    The ray geometry (true distances) stays ``rps_compat``'s, which
    ``tests/test_rps_sensors.py`` checks against a scalar oracle; only the reading
    model and its random stream are swapped, for the duration of the block.
    """
    from rps_compat.utilities import sensors

    saved = sensors._noisy_readings
    model = ReferenceReadings(seed)
    sensors._noisy_readings = model  # type: ignore[assignment]
    try:
        yield model
    finally:
        sensors._noisy_readings = saved
