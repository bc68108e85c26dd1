"""Following the curve itself, at the speed its curvature allows.

:class:`CurveTracker` is a :class:`~rmpp.tracking.WaypointTracker` whose robots,
while on a granted move, track the continuous curve between the move's two
checkpoints instead of steering from waypoint to waypoint:

* the robot's progress is its closest point on the move's curve (searched near
  the previous one, so a curve that passes close to itself is not confused);
* the speed is the move's :func:`~rmpp.speed_profile.speed_profile` at that
  point (curvature, turn-rate and wheel-speed limits, braking to a stop at the
  move's end, where the robot may have to wait for its next grant), ramped up at
  ``accel`` m/s^2 (top speed within one control step, as the waypoint tracker);
* the turn rate is the curve's own ``v * kappa`` plus a correction of the lateral
  and heading errors (a kinematic path-following law:
  ``omega = v kappa - k_y v e_y - k_theta e_theta``);
* a robot facing more than ``turn_in_place`` rad away from the curve (at a
  start, or where the path doubles back), or so far that the heading term alone
  needs the whole turn-rate limit (``omega_max / k_theta``: 0.39 rad with the
  defaults), first turns on the spot: driving on with a clipped turn rate, it
  would drift off the curve;
* on v2, every command is scaled into the barrier's speed octagon
  (:func:`octagon_scale`): on a straight move along a grid axis that is 0.1846 m/s,
  and in a turn the barrier has nothing to cut either.

Arrival keeps the waypoint semantics of the cell level: the move is done when its
last waypoint (the next cell's checkpoint) is reached within ``E_limit``; the
intermediate waypoints are passed (popped once the progress is beyond them, or
when reached within ``E_limit``).  In the last centimetre of a move, and for a robot
holding still, the platform's position controller takes over, as in the waypoint
tracker.  Every command then goes through the same barrier certificate and
wheel-speed scaling, so the safety of the pipeline is unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rmpp.speed_profile import SpeedLimits, speed_profile
from rmpp.tracking import _BARRIER_DEFAULTS, PlatformTools, TrackingParams, WaypointTracker

__all__ = [
    "CurveGains",
    "CurveTracker",
    "profile_limits",
    "octagon_scale",
    "V2_AXIS_SPEED_MPS",
    "make_tracker",
]

_TABLE_SPACING_M = 0.005  # resolution of a move's reference table
_END_ZONE_M = 0.01  # the position controller finishes the last centimetre
_PUSHED_ZONE_M = 0.1  # how close to a move's end a pushed robot hands over, m
_BACK_M = 0.1  # how far a move's reference table reaches back before the move, m
#: The v2 unicycle barrier with boundary bounds the velocity of the point
#: ``projection`` ahead of the robot by an octagon whose faces (normals at multiples
#: of pi / 4) are 0.2 m/s * cos(pi / 8) from the origin: a command outside it is cut
#: by the barrier (counted as an intervention).  The tracker scales its commands into
#: the octagon shrunk by 0.1 % (v1 has no such bound).
_OCTAGON_FACE_MPS = 0.2 * float(np.cos(np.pi / 8))
_OCTAGON_SHARE = 0.999
#: The spline's top speed on v2 (m/s): the octagon's face, 0.1 % inside, met head on
#: by a robot moving along a grid axis.
V2_AXIS_SPEED_MPS = _OCTAGON_SHARE * _OCTAGON_FACE_MPS
_OCTAGON_NORMALS = np.array(
    [np.cos(np.arange(8) * np.pi / 4), np.sin(np.arange(8) * np.pi / 4)]
)  # 2 x 8
_SEARCH_BACK, _SEARCH_AHEAD = 8, 40  # progress search window, in table samples


@dataclass(frozen=True)
class CurveGains:
    """Gains and rates of the path-following law.

    Attributes
    ----------
    k_lateral:
        Gain of the lateral error, 1/m^2 (``omega`` term ``-k_y v e_y``).
    k_heading:
        Gain of the heading error, 1/s.
    accel:
        Rate at which the speed command may rise, m/s^2.
    turn_in_place:
        Heading error above which the robot stops and turns on the spot, rad; the
        tracker uses ``angular_velocity_limit / k_heading`` instead where that is smaller.
    turn_gain:
        Gain of that turn, 1/s.
    speed_share:
        Share of the top linear speed (the wheel limit the tracker may use) the
        profile plans with on straight stretches, in (0, 1]; never above what
        the v2 barrier lets through on an axis move (0.999 * 0.2 cos(pi / 8) = 0.1846 m/s).
    wheel_share:
        Share of the wheel-speed limit the profile plans with on curves (the rest
        is left to the corrections), in (0, 1].
    """

    k_lateral: float = 80.0
    k_heading: float = 4.0
    accel: float = 6.0
    turn_in_place: float = 1.0
    turn_gain: float = 3.0
    speed_share: float = 1.0
    wheel_share: float = 1.0


def octagon_scale(dxu: np.ndarray, poses: np.ndarray, projection: float) -> np.ndarray:
    """Commands ``dxu`` scaled, robot by robot, into the v2 barrier's speed octagon.

    The v2 barrier certifies the point ``projection`` metres ahead of each robot, whose
    velocity is ``v (cos th, sin th) + projection * omega (-sin th, cos th)``; it must
    satisfy ``n_k . u <= 0.2 cos(pi / 8)`` for the octagon's eight face normals ``n_k``.
    A command outside (shrunk by 0.1 %) is scaled, ``v`` and ``omega`` alike, onto its
    border, so the turn keeps its curvature and the barrier has nothing to cut.

    Parameters
    ----------
    dxu:
        ``2 x n`` commands (m/s, rad/s).
    poses:
        ``3 x n`` poses (m, m, rad).
    projection:
        The barrier's projection distance, m.
    """
    dxu = np.asarray(dxu, dtype=float)
    th = np.asarray(poses, dtype=float)[2]
    c, s = np.cos(th), np.sin(th)
    lw = projection * dxu[1]
    u = np.vstack([dxu[0] * c - lw * s, dxu[0] * s + lw * c])  # 2 x n
    reach = (_OCTAGON_NORMALS.T @ u).max(axis=0)  # the farthest face, m/s
    bound = _OCTAGON_SHARE * _OCTAGON_FACE_MPS
    scale = np.where(reach > bound, bound / np.maximum(reach, 1e-300), 1.0)
    return dxu * scale[None, :]


def profile_limits(tools: PlatformTools, params: TrackingParams, gains: CurveGains) -> SpeedLimits:
    """The speed-profile limits of the platform ``tools`` under the tracker's ``params``."""
    wheel = params.wheel_margin * tools.max_wheel_velocity * tools.wheel_radius
    cap = V2_AXIS_SPEED_MPS if tools.generation == "v2" else np.inf  # v1: no speed bound
    return SpeedLimits(
        v_max=min(gains.speed_share * wheel, cap),
        omega_max=params.angular_velocity_limit,
        wheel_speed=gains.wheel_share * wheel,
        base_length=tools.base_length,
    )


@dataclass
class _Reference:
    s: np.ndarray  # arc length of each sample, m (M,)
    p: np.ndarray  # points, m (2, M)
    heading: np.ndarray  # rad (M,)
    curvature: np.ndarray  # 1/m (M,)
    speed: np.ndarray  # planned speed, m/s (M,)
    waypoint_s: list[float]  # arc length of each queued waypoint
    idx: int = -1  # progress sample; -1: not yet located (search the whole table)


class CurveTracker(WaypointTracker):
    """Waypoint queues plus continuous curve following on granted moves.

    Parameters
    ----------
    n, tools, params, hold:
        As for :class:`~rmpp.tracking.WaypointTracker`.
    gains:
        The path-following law's gains.
    """

    def __init__(
        self,
        n: int,
        tools: PlatformTools,
        params: TrackingParams | None = None,
        hold: np.ndarray | None = None,
        gains: CurveGains | None = None,
    ) -> None:
        super().__init__(n, tools, params, hold)
        self.gains = gains or CurveGains()
        self.limits = profile_limits(tools, self.params, self.gains)
        self._refs: list[_Reference | None] = [None] * self.n
        self._v = np.zeros(self.n)  # last speed command, for the ramp

    def follow(self, i: int, trajectory, k: int) -> None:
        """Queue move ``k``'s waypoints and track its curve (see the module doc)."""
        super().follow(i, trajectory, k)
        s0, s1 = trajectory.move_spans[k]
        curve = trajectory.curve
        if s1 - s0 < 1e-9 or not hasattr(curve, "curvature_at"):
            self._refs[i] = None  # a wait (or a curve without curvature): waypoints only
            return
        # The table reaches back along the curve: a robot granted this move on arriving
        # within E_limit of its start still projects onto the curve it is driving
        # (not where the path doubles back there: the curve would overlap itself).
        h = curve.heading_at([s0 - 1e-3, s0 + 1e-3])
        smooth_start = s0 > 1e-3 and np.cos(h[1] - h[0]) > 0
        back = max(0.0, s0 - _BACK_M) if smooth_start else s0
        m = max(2, int(np.ceil((s1 - back) / _TABLE_SPACING_M)) + 1)
        s = np.linspace(back, s1, m)
        kappa = curve.curvature_at(s)
        ppc = int(np.asarray(trajectory.moves[k]).reshape(2, -1).shape[1])
        wp_s = [float(s0 + (s1 - s0) * j / ppc) for j in range(1, ppc + 1)]
        self._refs[i] = _Reference(
            s=s,
            p=curve.points_at(s),
            heading=curve.heading_at(s),
            curvature=kappa,
            # The next grant may not come (and a doubling back stops there): plan a stop.
            speed=speed_profile(s, kappa, self.limits, v_end=0.0),
            waypoint_s=wp_s,
        )

    def set_waypoints(self, i: int, points: np.ndarray) -> None:
        self._refs[i] = None  # a plain waypoint move: no curve (follow() sets one after)
        super().set_waypoints(i, points)

    def clear(self, i: int, hold: np.ndarray | None = None) -> None:
        self._refs[i] = None
        super().clear(i, hold)

    def freeze(self, i: int) -> None:
        self._refs[i] = None
        self._v[i] = 0.0
        super().freeze(i)

    def progress(self, i: int) -> float | None:
        """Arc length (m) of robot ``i``'s closest point on its move, None without one."""
        ref = self._refs[i]
        return None if ref is None else float(ref.s[ref.idx])

    # -- control ------------------------------------------------------------------------

    def _update_progress(self, i: int, p: np.ndarray) -> None:
        ref = self._refs[i]
        if ref is None:
            return
        if ref.idx < 0:
            lo, hi = 0, ref.s.size
        else:
            lo = max(0, ref.idx - _SEARCH_BACK)
            hi = min(ref.s.size, ref.idx + _SEARCH_AHEAD + 1)
        d = np.hypot(ref.p[0, lo:hi] - p[0], ref.p[1, lo:hi] - p[1])
        ref.idx = lo + int(np.argmin(d))

    def advance(self, poses: np.ndarray) -> None:
        """Pop the waypoints reached (within ``E_limit``) or passed, update the targets."""
        tol = self.params.tolerance
        for i in range(self.n):
            q = self._queues[i]
            p = poses[:2, i]
            self._update_progress(i, p)
            ref = self._refs[i]
            while q:
                reached = np.hypot(*(q[0] - p)) < tol
                # An intermediate waypoint the robot has gone past on the curve.
                passed = (
                    ref is not None
                    and len(q) > 1
                    and len(ref.waypoint_s) >= len(q)
                    and ref.waypoint_s[-len(q)] <= ref.s[ref.idx]
                )
                if not (reached or passed):
                    break
                self.hold_points[:, i] = q.popleft()
                self.reached_count[i] += 1
            if not q:
                self._refs[i] = None
            self.targets[:, i] = q[0] if q else self.hold_points[:, i]

    def nominal_commands(self, poses: np.ndarray) -> np.ndarray:
        """Path following on granted moves, the waypoint pipeline elsewhere."""
        dxu = super().nominal_commands(poses)
        g = self.gains
        dt = self.tools.time_step
        for i in range(self.n):
            ref = self._refs[i]
            if ref is None or self.frozen[i] or not self._queues[i]:
                self._v[i] = min(abs(float(dxu[0, i])), self._v[i] + g.accel * dt)
                continue
            if ref.idx < 0:  # granted since the last advance(): find the robot on it now
                self._update_progress(i, poses[:2, i])
            j = ref.idx
            x, y, th = (float(v) for v in poses[:3, i])
            ex, ey = x - ref.p[0, j], y - ref.p[1, j]
            hr = float(ref.heading[j])
            e_lat = -np.sin(hr) * ex + np.cos(hr) * ey
            left = ref.s[-1] - ref.s[j]
            # The position controller finishes the move: in its last centimetre, and
            # earlier when the robot has been pushed off the curve (by the barrier)
            # too far to reach the end within E_limit by following the curve.
            pushed = left < _PUSHED_ZONE_M and abs(e_lat) > 0.5 * self.params.tolerance
            if left < _END_ZONE_M or pushed:
                self._v[i] = abs(float(dxu[0, i]))
                continue
            e_head = float(np.angle(np.exp(1j * (th - hr))))
            # Turn on the spot while the heading term alone needs the whole turn-rate
            # limit: driving on, the turn would be clipped and the robot drift off the
            # curve (a move started facing away from it).
            lim = self.params.angular_velocity_limit
            if abs(e_head) > min(g.turn_in_place, lim / g.k_heading):
                v = 0.0
                w = -g.turn_gain * e_head
            else:
                v = min(float(ref.speed[j]), self._v[i] + g.accel * dt)
                w = v * float(ref.curvature[j]) - g.k_lateral * v * e_lat - g.k_heading * e_head
            # The same turn-rate limit as the waypoint tracker's si_to_uni map.
            dxu[0, i] = v
            dxu[1, i] = float(np.clip(w, -lim, lim))
            self._v[i] = v
        if self.tools.generation == "v2":
            dxu = octagon_scale(dxu, poses, _BARRIER_DEFAULTS["v2"][1])
        return dxu


def make_tracker(
    kind: str,
    n: int,
    tools: PlatformTools,
    params: TrackingParams | None = None,
    hold: np.ndarray | None = None,
) -> WaypointTracker:
    """The tracker of trajectory ``kind``: waypoints for ``"arcs"``, curves for ``"spline"``."""
    if kind == "spline":
        return CurveTracker(n, tools, params, hold)
    if kind == "arcs":
        return WaypointTracker(n, tools, params, hold)
    raise ValueError(f"trajectory kind must be 'arcs' or 'spline', got {kind!r}")
