"""Waypoint tracking on the Robotarium (thesis 4.4-4.5).

Each robot follows a queue of waypoints (metres) with the platform's own tools:

1. the single-integrator position controller
   (``rps.utilities.controllers.create_si_position_controller``) towards the
   current waypoint; a waypoint counts as reached once the position error
   ``||p - p_target||`` is below ``E_limit`` (:attr:`TrackingParams.tolerance`),
   and the next one becomes the target;
2. the platform's ``create_si_to_uni_dynamics`` map to unicycle commands;
3. the platform's unicycle barrier certificate with the arena boundary (v2:
   ``create_uni_barrier_certificate_with_boundary``; v1:
   ``create_unicycle_barrier_certificate_with_boundary``);
4. a uniform scaling of each robot's ``(v, omega)`` so both wheel speeds stay
   below ``wheel_margin * MAX_WHEEL_VELOCITY``.  Scaling a command towards zero
   keeps the barrier's constraints satisfied inside the safe set (their right-hand
   sides are non-negative there and the projected velocity is linear in
   ``(v, omega)``), and it preserves the curvature, unlike the simulator's
   per-wheel clipping; so the end-of-script report never counts an actuator
   exceedance.

A robot whose queue is empty holds the last waypoint it reached: it is commanded
to stand still while within the tolerance of it and steered back otherwise.

The platform functions are looked up on the running ``rps`` (or ``rps_compat``)
package when a :class:`PlatformTools` is built, so this module imports nothing
from it at import time and runs unchanged on the testbed.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = [
    "TrackingParams",
    "PlatformTools",
    "platform_tools",
    "api_generation",
    "WaypointTracker",
    "wheel_speeds",
    "limit_wheel_speeds",
    "RobotariumSession",
    "RobotariumLike",
]


class RobotariumLike(Protocol):
    """What :class:`RobotariumSession` needs of a ``Robotarium``, either API generation.

    The simulator's ``rps_compat.robotarium.Robotarium`` (v1 and v2) and the
    testbed's ``rps.robotarium.Robotarium`` both offer it.
    """

    @property
    def number_of_robots(self) -> int: ...

    def get_poses(self) -> np.ndarray: ...

    def set_velocities(self, ids: np.ndarray, velocities: np.ndarray) -> None: ...

    def step(self) -> None: ...


@dataclass(frozen=True)
class TrackingParams:
    """Parameters of the waypoint tracker.

    Attributes
    ----------
    tolerance:
        ``E_limit``: a waypoint is reached below this position error, metres.
    velocity_limit:
        Norm limit of the position controller's output, m/s (<= 0.2).
    gain:
        Proportional gain of the position controller, 1/s.  High enough that the
        command saturates at ``velocity_limit`` until the robot is within a few
        centimetres of a waypoint (the platform default 0.8-1 crawls between
        closely spaced waypoints).
    angular_velocity_limit:
        The ``angular_velocity_limit`` of ``create_si_to_uni_dynamics``, rad/s.
    wheel_margin:
        Fraction of the platform's wheel-speed limit the final commands may use.
    """

    tolerance: float = 0.05
    velocity_limit: float = 0.15
    gain: float = 3.0
    angular_velocity_limit: float = np.pi / 2
    wheel_margin: float = 0.95

    def __post_init__(self) -> None:
        if not self.tolerance > 0:
            raise ValueError(f"tolerance (E_limit) must be > 0 m, got {self.tolerance!r}")
        if not 0 < self.velocity_limit <= 0.2:
            raise ValueError(f"velocity_limit must be in (0, 0.2] m/s, got {self.velocity_limit!r}")
        if not self.gain > 0:
            raise ValueError(f"gain must be > 0, got {self.gain!r}")
        if not self.angular_velocity_limit > 0:
            raise ValueError(
                f"angular_velocity_limit must be > 0 rad/s, got {self.angular_velocity_limit!r}"
            )
        if not 0 < self.wheel_margin <= 1:
            raise ValueError(f"wheel_margin must be in (0, 1], got {self.wheel_margin!r}")


def api_generation(robotarium: object) -> str:
    """``'v1'`` or ``'v2'``: which API generation a ``Robotarium`` object follows."""
    if hasattr(robotarium, "debug") and not hasattr(robotarium, "call_at_scripts_end"):
        return "v2"
    if hasattr(robotarium, "call_at_scripts_end") and not hasattr(robotarium, "debug"):
        return "v1"
    # An object offering both (or neither): v2 attributes are upper case constants.
    return "v2" if hasattr(robotarium, "TIME_STEP") else "v1"


def _constant(robotarium: object, v2_name: str, v1_name: str, default: float) -> float:
    for name in (v2_name, v1_name):
        value = getattr(robotarium, name, None)
        if value is not None:
            return float(value)
    return default


@dataclass
class PlatformTools:
    """The platform functions and constants the tracker uses.

    Attributes
    ----------
    generation:
        ``'v1'`` or ``'v2'``.
    position_controller:
        ``f(xi: 2xN, targets: 2xN) -> dxi (2xN)``.
    si_to_uni:
        ``f(dxi: 2xN, poses: 3xN) -> dxu (2xN)``.
    barrier:
        ``f(dxu: 2xN, poses: 3xN) -> dxu (2xN)``.
    time_step, wheel_radius, base_length, max_wheel_velocity:
        Platform constants (s, m, m, rad/s).
    barrier_separation:
        The distance the barrier keeps between the certified points ahead of
        the robots, m (its radius: v2 ``r_s + 2 l`` = 0.12 + 2 * 0.03 = 0.18,
        v1 ``r_s + l`` = 0.12 + 0.05 = 0.17 with the factories' defaults).
    """

    generation: str
    position_controller: Callable[[np.ndarray, np.ndarray], np.ndarray]
    si_to_uni: Callable[[np.ndarray, np.ndarray], np.ndarray]
    barrier: Callable[[np.ndarray, np.ndarray], np.ndarray]
    time_step: float
    wheel_radius: float
    base_length: float
    max_wheel_velocity: float
    barrier_separation: float = 0.18


#: Safety radius and projection distance (m) of the unicycle barriers as built below
#: (the factories' defaults), and the radius each certifies between projected points.
_BARRIER_DEFAULTS = {"v2": (0.12, 0.03), "v1": (0.12, 0.05)}


def _barrier_separation(kind: str) -> float:
    r_s, ell = _BARRIER_DEFAULTS[kind]
    # v2 certifies radius r_s + 2 l at the projected points, v1 r_s + l.
    return r_s + 2 * ell if kind == "v2" else r_s + ell


_PLATFORM_MODULES = ("controllers", "transformations", "barrier_certificates")


def _platform_modules(robotarium: object) -> tuple:
    """The ``utilities`` modules (controllers, transformations, barriers) to use.

    The package of ``type(robotarium)`` when it is ``rps`` or ``rps_compat``;
    otherwise the first of ``rps``, ``rps_compat`` whose modules import.
    """
    import importlib

    root = type(robotarium).__module__.split(".")[0]
    candidates = (root,) if root in ("rps", "rps_compat") else ("rps", "rps_compat")

    def load(package: str) -> tuple:
        return tuple(
            importlib.import_module(f"{package}.utilities.{name}") for name in _PLATFORM_MODULES
        )

    for package in candidates[:-1]:
        try:
            return load(package)
        except ImportError:
            continue
    return load(candidates[-1])


def platform_tools(robotarium: object, params: TrackingParams | None = None) -> PlatformTools:
    """Build the controller, the SI-to-unicycle map and the barrier for ``robotarium``.

    The functions come from the package of the ``Robotarium`` class: a script on
    the testbed gets ``rps``'s, a local run ``rps_compat``'s.  A class from
    elsewhere (a user's subclass or wrapper) gets ``rps`` when it can be imported
    (the server has it), else ``rps_compat``.
    """
    params = params or TrackingParams()
    gen = api_generation(robotarium)
    controllers, transformations, barriers = _platform_modules(robotarium)

    controller = controllers.create_si_position_controller(
        x_velocity_gain=params.gain,
        y_velocity_gain=params.gain,
        velocity_magnitude_limit=params.velocity_limit,
    )
    si_to_uni = transformations.create_si_to_uni_dynamics(
        linear_velocity_gain=1.0, angular_velocity_limit=params.angular_velocity_limit
    )
    boundary = np.array([-1.6, 1.6, -1.0, 1.0])
    if gen == "v2" and hasattr(barriers, "create_uni_barrier_certificate_with_boundary"):
        kind = "v2"
        r_s, ell = _BARRIER_DEFAULTS[kind]
        barrier = barriers.create_uni_barrier_certificate_with_boundary(
            safety_radius=r_s, projection_distance=ell, boundary_points=boundary
        )
    else:
        kind = "v1"
        r_s, ell = _BARRIER_DEFAULTS[kind]
        barrier = barriers.create_unicycle_barrier_certificate_with_boundary(
            safety_radius=r_s, projection_distance=ell, boundary_points=boundary
        )
    return PlatformTools(
        generation=gen,
        position_controller=controller,
        si_to_uni=si_to_uni,
        barrier=barrier,
        time_step=_constant(robotarium, "TIME_STEP", "time_step", 0.033),
        wheel_radius=_constant(robotarium, "WHEEL_RADIUS", "wheel_radius", 0.016),
        base_length=_constant(robotarium, "BASE_LENGTH", "base_length", 0.11),
        max_wheel_velocity=_constant(robotarium, "MAX_WHEEL_VELOCITY", "max_wheel_velocity", 12.5),
        barrier_separation=_barrier_separation(kind),
    )


def wheel_speeds(dxu: np.ndarray, wheel_radius: float, base_length: float) -> np.ndarray:
    """Left and right wheel speeds (rad/s, ``2 x N``) of unicycle commands ``dxu``."""
    v, w = dxu[0], dxu[1]
    return np.vstack(
        [
            (2 * v - base_length * w) / (2 * wheel_radius),
            (2 * v + base_length * w) / (2 * wheel_radius),
        ]
    )


def limit_wheel_speeds(
    dxu: np.ndarray, wheel_radius: float, base_length: float, max_wheel: float
) -> np.ndarray:
    """Scale each column of ``dxu`` uniformly so ``|wheel speed| <= max_wheel`` (rad/s)."""
    phi = np.abs(wheel_speeds(dxu, wheel_radius, base_length)).max(axis=0)
    scale = np.ones_like(phi)
    over = phi > max_wheel
    scale[over] = max_wheel / phi[over]
    return dxu * scale[None, :]


class WaypointTracker:
    """Waypoint queues for ``n`` robots and the command pipeline that follows them.

    Parameters
    ----------
    n:
        Number of robots.
    tools:
        The platform functions (:func:`platform_tools`).
    params:
        Tolerance and limits.
    hold:
        ``2 x n`` initial hold points (metres), usually the start cell centres.
    """

    def __init__(
        self,
        n: int,
        tools: PlatformTools,
        params: TrackingParams | None = None,
        hold: np.ndarray | None = None,
    ) -> None:
        self.n = int(n)
        self.tools = tools
        self.params = params or TrackingParams()
        self._queues: list[deque[np.ndarray]] = [deque() for _ in range(self.n)]
        self.hold_points = np.zeros((2, self.n)) if hold is None else np.array(hold, dtype=float)
        self.targets = self.hold_points.copy()
        self.reached_count = np.zeros(self.n, dtype=int)
        self.frozen = np.zeros(self.n, dtype=bool)  # failed robots: always commanded 0

    # -- queues -------------------------------------------------------------------------

    def set_waypoints(self, i: int, points: np.ndarray) -> None:
        """Replace robot ``i``'s queue with the columns of ``points`` (``2 x k``, metres)."""
        pts = np.asarray(points, dtype=float).reshape(2, -1)
        self._queues[i] = deque(pts[:, j].copy() for j in range(pts.shape[1]))

    def add_waypoints(self, i: int, points: np.ndarray) -> None:
        """Append the columns of ``points`` to robot ``i``'s queue."""
        pts = np.asarray(points, dtype=float).reshape(2, -1)
        self._queues[i].extend(pts[:, j].copy() for j in range(pts.shape[1]))

    def clear(self, i: int, hold: np.ndarray | None = None) -> None:
        """Empty robot ``i``'s queue; it holds ``hold`` (default: its last reached point)."""
        self._queues[i].clear()
        if hold is not None:
            self.hold_points[:, i] = np.asarray(hold, dtype=float)[:2]

    def freeze(self, i: int) -> None:
        """Command robot ``i`` to stand still from now on (it failed: method.md section 11)."""
        self._queues[i].clear()
        self.frozen[i] = True

    def settle(self, i: int) -> None:
        """Count robot ``i``'s remaining waypoints as reached, its last one held.

        The driver calls it for a robot held short of its move's end inside the cell it
        moves to (``rmpp.robotarium_mission._Driver._settled_short``).
        """
        q = self._queues[i]
        if not q:
            return
        last = np.array(q[-1], dtype=float)
        self.reached_count[i] += len(q)
        self.clear(i, hold=last)
        self.targets[:, i] = last

    def idle(self, i: int) -> bool:
        """Whether robot ``i`` has reached every waypoint it was given."""
        return not self._queues[i]

    def remaining(self, i: int) -> int:
        return len(self._queues[i])

    # -- control ------------------------------------------------------------------------

    def advance(self, poses: np.ndarray) -> None:
        """Pop every waypoint reached (error below tolerance) and update the targets."""
        tol = self.params.tolerance
        for i in range(self.n):
            q = self._queues[i]
            p = poses[:2, i]
            while q and np.hypot(*(q[0] - p)) < tol:
                self.hold_points[:, i] = q.popleft()
                self.reached_count[i] += 1
            self.targets[:, i] = q[0] if q else self.hold_points[:, i]

    def follow(self, i: int, trajectory, k: int) -> None:
        """Send robot ``i`` on move ``k`` of ``trajectory`` (:class:`rmpp.trajectory.Trajectory`).

        The waypoint tracker queues the move's waypoints; a subclass may also use
        the curve between them (:class:`rmpp.curve_tracking.CurveTracker`).
        """
        self.set_waypoints(i, np.asarray(trajectory.moves[k], dtype=float).reshape(2, -1))

    def nominal_commands(self, poses: np.ndarray) -> np.ndarray:
        """Unicycle commands (``2 x n``) before the barrier and the wheel-speed limit."""
        tools = self.tools
        xi = np.array(poses[:2, :], dtype=float)
        dxi = tools.position_controller(xi, self.targets.copy())
        # Robots standing on their hold point stay still rather than dither around it.
        err = np.hypot(*(self.targets - xi))
        holding = np.array([not q for q in self._queues]) & (err < self.params.tolerance)
        dxi[:, holding | self.frozen] = 0.0
        return np.asarray(tools.si_to_uni(dxi, np.array(poses, dtype=float)), dtype=float)

    def commands(self, poses: np.ndarray) -> np.ndarray:
        """Unicycle commands (``2 x n``: m/s, rad/s) for ``poses`` (``3 x n``).

        Call :meth:`advance` first (or use :meth:`step`).
        """
        return self.certify(self.nominal_commands(poses), poses)

    def certify(self, dxu: np.ndarray, poses: np.ndarray) -> np.ndarray:
        """The barrier certificate, then the uniform wheel-speed scaling, on ``dxu``."""
        tools = self.tools
        dxu = tools.barrier(np.asarray(dxu, dtype=float), np.array(poses, dtype=float))
        dxu = np.nan_to_num(np.asarray(dxu, dtype=float))
        dxu[:, self.frozen] = 0.0  # the barrier may not move a robot that failed
        return limit_wheel_speeds(
            dxu,
            tools.wheel_radius,
            tools.base_length,
            self.params.wheel_margin * tools.max_wheel_velocity,
        )

    def step(self, poses: np.ndarray) -> np.ndarray:
        """:meth:`advance`, then :meth:`commands`."""
        self.advance(poses)
        return self.commands(poses)


class RobotariumSession:
    """A ``Robotarium`` with the one-``get_poses``-per-``step`` rule kept for its callers.

    ``poses`` always holds the latest poses (a copy); :meth:`step` sends commands
    to every robot, advances the simulation (or the testbed) by one step and reads
    the new poses.
    """

    def __init__(self, robotarium: RobotariumLike) -> None:
        self.robotarium = robotarium
        self.n = int(robotarium.number_of_robots)
        self.ids = np.arange(self.n)
        self.poses = np.array(robotarium.get_poses(), dtype=float)
        self.steps = 0

    def step(self, dxu: np.ndarray) -> np.ndarray:
        """Apply ``dxu`` (``2 x N``), step, and return the new ``3 x N`` poses."""
        self.robotarium.set_velocities(self.ids, np.asarray(dxu, dtype=float))
        self.robotarium.step()
        self.poses = np.array(self.robotarium.get_poses(), dtype=float)
        self.steps += 1
        return self.poses
