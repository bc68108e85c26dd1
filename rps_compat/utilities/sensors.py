"""v2 time-of-flight distance sensors: 7 rays per robot against segments and robots.

Public names as in ``rps.utilities.sensors`` (v2): ``simulate_distance_sensors``
and ``simulate_distance_sensors_without_robots``. Both are vectorised over all
robots, rays, segments and robots (no Python loop), and take an optional
keyword-only ``rng`` (default :func:`rps_compat.api.rng`) so runs are repeatable.

Reading model (spec B6), for a true distance d along a ray of length R:
d < R: -1 with probability ``dropout``, else uniform on [0, R] with probability
``outlier``, else clip(d + N(0, (error * d)²), 0, R); d >= R (nothing hit): -1.
"""

from __future__ import annotations

import numpy as np

from rps_compat import _star
from rps_compat.api import rng as _default_rng

_PARALLEL_EPS = 1e-10


def ray_geometry(poses: np.ndarray, sensors: np.ndarray, center_offset: float = 0.0):
    """Ray origins and unit directions of every sensor of every robot.

    Parameters
    ----------
    poses : (3, N) array
        Robot poses (m, m, rad).
    sensors : (3, S) array
        Body-frame x, y (m) and heading (rad) of each sensor.
    center_offset : float
        The pose is first moved this far forward along its heading (m).

    Returns
    -------
    origins, directions : (S, N, 2) arrays
    """
    th = poses[2]
    c, s = np.cos(th), np.sin(th)
    cx = poses[0] + center_offset * c
    cy = poses[1] + center_offset * s
    sx, sy, sh = sensors[0][:, None], sensors[1][:, None], sensors[2][:, None]
    ox = cx[None, :] + c[None, :] * sx - s[None, :] * sy
    oy = cy[None, :] + s[None, :] * sx + c[None, :] * sy
    ang = th[None, :] + sh
    origins = np.stack((ox, oy), axis=-1)
    directions = np.stack((np.cos(ang), np.sin(ang)), axis=-1)
    return origins, directions


def _segment_hits(origins: np.ndarray, directions: np.ndarray, obstacles, max_range: float):
    """Nearest hit distance of each ray on the segments (inf where none); shape (S, N)."""
    best = np.full(origins.shape[:2], np.inf)
    if obstacles is None:
        return best
    segs = np.asarray(obstacles, dtype=float)
    if segs.size == 0:
        return best
    segs = segs.reshape(-1, 2, 2)
    p = origins[..., None, :]  # (S, N, 1, 2)
    r = directions[..., None, :] * max_range
    q = segs[:, 0, :]  # (M, 2)
    sv = segs[:, 1, :] - segs[:, 0, :]
    denom = r[..., 0] * sv[:, 1] - r[..., 1] * sv[:, 0]  # (S, N, M)
    qp = q - p
    ok = np.abs(denom) >= _PARALLEL_EPS
    safe = np.where(ok, denom, 1.0)
    t = (qp[..., 0] * sv[:, 1] - qp[..., 1] * sv[:, 0]) / safe
    u = (qp[..., 0] * r[..., 1] - qp[..., 1] * r[..., 0]) / safe
    hit = ok & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    dist = np.where(hit, t * max_range, np.inf)
    return np.minimum(best, dist.min(axis=-1))


def _robot_hits(origins, directions, centres: np.ndarray, radius: float, max_range: float):
    """Nearest hit distance of each ray on the other robots' discs; shape (S, N)."""
    n = centres.shape[1]
    if n < 2:
        return np.full(origins.shape[:2], np.inf)
    rel = centres.T[None, None, :, :] - origins[:, :, None, :]  # (S, N, Nj, 2)
    proj = np.einsum("snjk,snk->snj", rel, directions)
    perp2 = np.einsum("snjk,snjk->snj", rel, rel) - proj**2
    half_chord2 = radius**2 - perp2
    hit = (proj >= 0) & (proj <= max_range) & (half_chord2 >= 0)
    dist = proj - np.sqrt(np.maximum(half_chord2, 0.0))
    hit &= dist >= 0
    hit &= ~np.eye(n, dtype=bool)[None, :, :]  # a robot does not see itself
    return np.where(hit, dist, np.inf).min(axis=-1)


def _noisy_readings(
    true_d: np.ndarray,
    max_range: float,
    error: float,
    dropout: float,
    outlier: float,
    g: np.random.Generator,
) -> np.ndarray:
    shape = true_d.shape
    u_drop, u_out = g.random(shape), g.random(shape)
    outlier_val = g.uniform(0.0, max_range, shape)
    noise = g.standard_normal(shape)
    seen = true_d < max_range
    d = np.where(seen, true_d, 0.0)
    noisy = np.clip(d + error * d * noise, 0.0, max_range)
    out = np.where(u_out < outlier, outlier_val, noisy)
    out = np.where(u_drop < dropout, -1.0, out)
    return np.where(seen, out, -1.0)


def simulate_distance_sensors(
    poses: np.ndarray,
    obstacles: np.ndarray | None,
    distance_sensors_orientation: np.ndarray,
    robot_diameter: float,
    robot_center_offset: float,
    distance_sensor_range: float,
    distance_sensor_error: float,
    distance_sensor_dropout_prob: float,
    distance_sensor_outlier_prob: float,
    *,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Noisy readings of every sensor of every robot, seeing segments and other robots.

    Parameters
    ----------
    poses : (3, N) array
        Robot poses (m, m, rad).
    obstacles : (M, 2, 2) array or None
        Line segments; ``[k, 0]`` start, ``[k, 1]`` end (m).
    distance_sensors_orientation : (3, S) array
        Body-frame sensor x, y (m) and heading (rad), relative to the shifted centre.
    robot_diameter : float
        Other robots are discs of this diameter (m) around their shifted centres.
    robot_center_offset : float
        Forward shift of each pose before ray casting (m).
    distance_sensor_range : float
        Ray length R (m).
    distance_sensor_error : float
        Fractional noise standard deviation.
    distance_sensor_dropout_prob, distance_sensor_outlier_prob : float
        Probabilities of a -1 dropout and of a uniform outlier.
    rng : numpy.random.Generator, optional
        Noise source (default: the ``rps_compat`` stream).

    Returns
    -------
    (S, N) array
        Readings in m, -1 where nothing was detected or the reading dropped out.
    """
    g = _default_rng() if rng is None else rng
    origins, directions = ray_geometry(poses, distance_sensors_orientation, robot_center_offset)
    th = poses[2]
    centres = np.vstack(
        (poses[0] + robot_center_offset * np.cos(th), poses[1] + robot_center_offset * np.sin(th))
    )
    true_d = np.minimum(
        _segment_hits(origins, directions, obstacles, distance_sensor_range),
        _robot_hits(origins, directions, centres, robot_diameter / 2, distance_sensor_range),
    )
    return _noisy_readings(
        true_d,
        distance_sensor_range,
        distance_sensor_error,
        distance_sensor_dropout_prob,
        distance_sensor_outlier_prob,
        g,
    )


def simulate_distance_sensors_without_robots(
    poses: np.ndarray,
    obstacles: np.ndarray | None,
    distance_sensors_orientation: np.ndarray,
    distance_sensor_range: float,
    distance_sensor_error: float,
    distance_sensor_dropout_prob: float,
    distance_sensor_outlier_prob: float,
    *,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """As :func:`simulate_distance_sensors`, segments only and no centre offset."""
    g = _default_rng() if rng is None else rng
    origins, directions = ray_geometry(poses, distance_sensors_orientation, 0.0)
    true_d = _segment_hits(origins, directions, obstacles, distance_sensor_range)
    return _noisy_readings(
        true_d,
        distance_sensor_range,
        distance_sensor_error,
        distance_sensor_dropout_prob,
        distance_sensor_outlier_prob,
        g,
    )


def __getattr__(name: str):
    # ``__all__`` (what a star import gives) depends on the importing script's
    # generation, and the official module's own imports resolve lazily: see _star.
    return _star.module_getattr(__name__, name)
