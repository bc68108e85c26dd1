"""Speed along a curve within a differential-drive robot's limits.

A unicycle moving at speed ``v`` on a curve of curvature ``kappa`` turns at
``omega = v * kappa`` and drives its wheels at ``(v -/+ base_length * omega / 2) /
wheel_radius``.  The largest admissible speed at a point is therefore

``v_lim = min(v_max, omega_max / |kappa|, v_wheel / (1 + base_length * |kappa| / 2))``

with ``v_wheel = wheel_fraction * max_wheel_velocity * wheel_radius`` the linear speed
one wheel may reach.  :func:`speed_profile` takes the pointwise limit and, by one
backward pass, lowers it so the robot can brake at ``decel`` m/s^2 to every later
limit and to the end speed (a stop, for a move the robot may not continue); the
acceleration side is left to the tracker, which ramps its command up at its own rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SpeedLimits", "speed_limit", "speed_profile"]


@dataclass(frozen=True)
class SpeedLimits:
    """Limits of the speed profile.

    Attributes
    ----------
    v_max:
        Speed cap, m/s.
    omega_max:
        Turn-rate cap of the curve's own turning ``v * |kappa|``, rad/s.
    wheel_speed:
        Linear speed one wheel may reach, m/s (the platform's wheel limit times the
        wheel radius, times the share of it the profile may use).
    base_length:
        Distance between the wheels, m.
    decel:
        Braking rate planned for, m/s^2.
    """

    v_max: float = 0.19
    omega_max: float = np.pi / 2
    wheel_speed: float = 0.17
    base_length: float = 0.11
    decel: float = 1.0

    def __post_init__(self) -> None:
        for name in ("v_max", "omega_max", "wheel_speed", "base_length", "decel"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"SpeedLimits.{name} must be > 0, got {value!r}")


def speed_limit(curvature: np.ndarray, limits: SpeedLimits) -> np.ndarray:
    """Pointwise largest speed (m/s) on a curve of ``curvature`` (1/m)."""
    k = np.abs(np.asarray(curvature, dtype=float))
    with np.errstate(divide="ignore"):
        turn = np.where(k > 0, limits.omega_max / np.maximum(k, 1e-300), np.inf)
    wheel = limits.wheel_speed / (1.0 + limits.base_length * k / 2.0)
    return np.minimum(np.minimum(limits.v_max, turn), wheel)


def speed_profile(
    s: np.ndarray,
    curvature: np.ndarray,
    limits: SpeedLimits,
    *,
    v_end: float = 0.0,
    stops: np.ndarray | None = None,
) -> np.ndarray:
    """Speed (m/s) at arc lengths ``s`` (increasing, metres) of a curve.

    Parameters
    ----------
    s, curvature:
        Samples of the curve: arc length (m) and curvature (1/m).
    limits:
        The robot's limits.
    v_end:
        Speed allowed at the last sample, m/s (0: stop there).
    stops:
        Boolean mask of samples where the robot must stand (cusps).
    """
    s = np.asarray(s, dtype=float)
    v = speed_limit(curvature, limits)
    if stops is not None:
        v = np.where(np.asarray(stops, dtype=bool), 0.0, v)
    if v.size:
        v[-1] = min(v[-1], max(0.0, float(v_end)))
    ds = np.diff(s)
    two_a = 2.0 * limits.decel
    for i in range(v.size - 2, -1, -1):
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + two_a * ds[i]))
    return v
