"""Differential-drive kinematics and step validation shared by both generations.

Pure numpy functions on 2xN / 3xN arrays, all vectorised (``step()`` runs every
33 ms of every mission). Private: the public surface is the Robotarium classes.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

ARENA = (-1.6, 1.6, -1.0, 1.0)  # x_min, x_max, y_min, y_max (m)


def uni_to_diff(dxu: np.ndarray, wheel_radius: float, base_length: float) -> np.ndarray:
    """(v, ω) -> wheel speeds (φL, φR) in rad/s: φ = (2v ∓ Lω) / (2r)."""
    v, w = dxu[0], dxu[1]
    # written into one array (np.vstack costs more than the arithmetic at these sizes);
    # the same operations in the same order as (2v ∓ Lω) / (2r), so the same values
    two_v = 2 * v
    lw = base_length * w
    out = np.empty((2,) + np.shape(two_v), dtype=np.result_type(two_v, lw, 1.0))
    np.subtract(two_v, lw, out=out[0])
    np.add(two_v, lw, out=out[1])
    out /= 2 * wheel_radius
    return out


def diff_to_uni(dxdd: np.ndarray, wheel_radius: float, base_length: float) -> np.ndarray:
    """Wheel speeds (φL, φR) -> (v, ω): v = r(φL + φR)/2, ω = r(φR - φL)/L."""
    out = np.empty((2, dxdd.shape[1]))
    # r(φL + φR)/2 and r(φR - φL)/L, evaluated in that order in place
    v, w = out[0], out[1]
    np.add(dxdd[0], dxdd[1], out=v)
    v *= wheel_radius
    v /= 2
    np.subtract(dxdd[1], dxdd[0], out=w)
    w *= wheel_radius
    w /= base_length
    return out


def threshold(
    dxu: np.ndarray, wheel_radius: float, base_length: float, max_wheel_velocity: float
) -> np.ndarray:
    """Clip each wheel independently to ±max_wheel_velocity, return the new (v, ω).

    Not a uniform scaling: curvature is not preserved (as on the Robotarium).
    """
    return threshold_wheels(
        uni_to_diff(dxu, wheel_radius, base_length), wheel_radius, base_length, max_wheel_velocity
    )


def threshold_wheels(
    wheels: np.ndarray, wheel_radius: float, base_length: float, max_wheel_velocity: float
) -> np.ndarray:
    """:func:`threshold` from the wheel speeds ``uni_to_diff(dxu, ...)`` (clipped in place)."""
    # np.clip's Python wrapper costs more than the two ufuncs (same values, NaN kept)
    np.minimum(wheels, max_wheel_velocity, out=wheels)
    np.maximum(wheels, -max_wheel_velocity, out=wheels)
    return diff_to_uni(wheels, wheel_radius, base_length)


def integrate(poses: np.ndarray, dxu: np.ndarray, dt: float) -> None:
    """Explicit Euler step of the unicycle, in place, heading wrapped to (-π, π]."""
    th = poses[2].copy()  # the update uses the heading from before the step
    ds = dt * dxu[0]  # (dt·v)·cos θ: the same product as dt * v * cos θ, computed once
    poses[0] += ds * np.cos(th)
    poses[1] += ds * np.sin(th)
    th_new = th + dt * dxu[1]
    poses[2] = np.arctan2(np.sin(th_new), np.cos(th_new))


def outside_boundaries(poses: np.ndarray) -> np.ndarray:
    """Bool mask (N,): centre strictly outside the arena."""
    x, y = poses[0], poses[1]
    return (x < ARENA[0]) | (x > ARENA[1]) | (y < ARENA[2]) | (y > ARENA[3])


#: The arena is centred on the origin, so |x| > x_max is x < x_min or x > x_max.
_ARENA_HALF = np.array([[ARENA[1]], [ARENA[3]]])
assert ARENA[0] == -ARENA[1] and ARENA[2] == -ARENA[3]


def any_outside(poses: np.ndarray) -> bool:
    """``outside_boundaries(poses).any()`` with fewer array operations (every step)."""
    return bool(np.count_nonzero(np.abs(poses[:2]) > _ARENA_HALF))


def close_pairs(poses: np.ndarray, offset: float, diameter: float) -> np.ndarray:
    """Bool (N, N) strictly-upper-triangular: pairs whose offset points are <= diameter apart.

    Each robot's reference point is moved ``offset`` m forward along its heading.
    """
    n = poses.shape[1]
    if n < 2:
        return np.zeros((n, n), dtype=bool)
    px = poses[0] + offset * np.cos(poses[2])
    py = poses[1] + offset * np.sin(poses[2])
    dx = px[:, None] - px[None, :]
    dy = py[:, None] - py[None, :]
    return (dx * dx + dy * dy <= diameter * diameter) & _upper(n)


def collisions_per_robot(poses: np.ndarray, offset: float, diameter: float) -> np.ndarray | None:
    """Per robot (N,), the number of pairs of :func:`close_pairs` it is in; None if none.

    The same test on the N(N-1)/2 pairs i < j as a list, not on the N x N matrix
    (half the work, and no 2-D reductions): ``close_pairs(...).sum(0) + .sum(1)``.
    """
    n = poses.shape[1]
    if n < 2:
        return None
    # the offset points (x + offset·cos θ, y + offset·sin θ) as one 2xN array
    pts = np.empty((2, n))
    np.cos(poses[2], out=pts[0])
    np.sin(poses[2], out=pts[1])
    pts *= offset
    pts += poses[:2]
    ii, jj = _pair_list(n)
    d = pts.take(ii, 1)
    d -= pts.take(jj, 1)
    dx, dy = d[0], d[1]
    close = dx * dx + dy * dy <= diameter * diameter
    if not np.count_nonzero(close):
        return None
    return np.bincount(ii[close], minlength=n) + np.bincount(jj[close], minlength=n)


@lru_cache(maxsize=64)
def _pair_list(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The pairs i < j of n robots as two index arrays (row-major order), cached."""
    ii, jj = np.triu_indices(n, 1)
    ii.setflags(write=False)
    jj.setflags(write=False)
    return ii, jj


@lru_cache(maxsize=64)
def _upper(n: int) -> np.ndarray:
    """Strictly-upper-triangular (n, n) mask, cached: step() asks for it every 33 ms."""
    m = np.triu(np.ones((n, n), dtype=bool), k=1)
    m.setflags(write=False)
    return m


def exceeds_actuators(
    dxu: np.ndarray, wheel_radius: float, base_length: float, max_wheel_velocity: float
) -> bool:
    """True when any wheel of any robot would exceed ±max_wheel_velocity."""
    over = np.abs(uni_to_diff(dxu, wheel_radius, base_length)) > max_wheel_velocity
    return bool(np.count_nonzero(over))  # (faster than .any() at these sizes)
