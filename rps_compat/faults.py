"""Opt-in faults and realism for the simulated Robotarium (never on by default).

Not part of the Robotarium's ``rps`` API: a local tool to prove, before a testbed
slot is spent, that a script survives robots that fail and robots that are not
ideal. Nothing here runs unless asked for, and nothing of it reaches an upload
bundle (``python -m submission`` refuses a script importing this module, and its
verification run drops :data:`FAULTS_ENV`): on the server the robots are real.

How to inject
-------------
In code, on a constructed simulator (v1 or v2)::

    from rps_compat import faults
    plan = faults.profile("testbed", seed=5).with_stops(faults.Stop(robot=2, at_s=30.0))
    injector = faults.attach(r, plan)      # r.fault_injector is injector

For a script that runs unchanged, through the environment::

    RPS_COMPAT_FAULTS="profile=testbed;seed=3;stop=3@12.0;stop=1@20+5" python script.py

(:func:`parse_spec` gives the grammar). The constructor then attaches the
injector after the v2 initialization drive, so every time counts from the
mission start, says so on stderr, and the end-of-script report
(``call_at_scripts_end()`` / ``debug()``) prints one line of what was injected.

What each fault does (step k is the k-th ``step()`` since attach; it moves the
robots from time k*dt to (k+1)*dt, dt = 0.033 s; :attr:`FaultInjector.elapsed_s`
is k*dt, the clock every ``at_s`` is read on):

- the TRUE pose (``r.poses`` v1, ``r._poses`` v2) integrates the commands after
  the generation's own per-wheel thresholding, ``latency_steps`` steps late (zero
  commands fill the first ones), each wheel speed scaled by (1 + bias) * (1 + noise)
  (a factor below 0, more than 5 std away, is taken as 0), with both wheels of a
  stopped robot at 0 (it stays where it is);
- a :class:`Stop` holds from the first step k with k*dt >= at_s, for good or
  until the first step with k*dt >= at_s + duration_s;
- ``get_poses()`` returns the true pose plus Gaussian measurement noise (heading
  wrapped to (-pi, pi]); during a :class:`Stale` window (the ``steps`` calls from
  the first one with k*dt >= at_s) a robot's column repeats the value returned
  before the window (a window that begins at the very first call holds that
  first reading);
- the validation and the end-of-script report (collisions, boundary, actuator
  counts) see the true poses and the commands as the script gave them, as the
  server would; the v2 sensors (distances, magnetometer, orientation) read the
  true poses, and the encoders, gyros and accelerometers the wheel speeds the
  robot really had (zero for a stopped robot).

Every random draw comes from ``FaultPlan.seed`` through three independent
streams (wheel bias, wheel noise, pose noise; :class:`numpy.random.SeedSequence`
spawn), never from :func:`rps_compat.api.rng`: the simulator's own draws (v2
sensor noise, initialization waypoints) are the same with or without faults,
and adding a stop to a plan leaves its noise unchanged. With no injector, or
with the ideal plan, a run is bit-identical to one without this module.

The ``"testbed"`` profile
-------------------------
Levels (:func:`profile`); the Robotarium papers we could reach (Pickem et al.,
"The Robotarium: A remotely accessible swarm robotics research testbed", ICRA
2017, arXiv:1609.04730; "Safe, remote-access swarm robotics research on the
Robotarium", arXiv:1604.00640) describe the overhead tracking and the robots but
report no noise, mismatch or latency figures, so every level is an assumption,
chosen on the pessimistic side of what such hardware does:

- pose noise 3 mm (x, y) and 0.02 rad (heading): marker-based motion capture is
  accurate to under 2 mm on moving targets (Merriaux et al., "A study of Vicon
  system positioning performance", Sensors 17(7):1591, 2017); a robot 0.11 m
  across carries its markers a few cm apart, which turns mm into about a degree
  of heading;
- wheel bias 3 % std per wheel (drawn once per robot and wheel): small DC gear
  motors of one batch differ by a few percent at the same command;
- wheel noise 2 % std per step: floor contact and battery sag;
- latency 1 step: a command computed from the poses of iteration k reaches the
  robot over the wireless link during the next 33 ms iteration;
- no stops and no stale poses: those are faults to inject on purpose.
"""

from __future__ import annotations

import math
import os
import sys
from collections import deque
from dataclasses import asdict, dataclass, replace

import numpy as np

from rps_compat import _kinematics as kin

__all__ = [
    "FAULTS_ENV",
    "PROFILES",
    "FaultInjector",
    "FaultPlan",
    "Stale",
    "Stop",
    "attach",
    "attach_from_environment",
    "parse_spec",
    "plan_from_environment",
    "profile",
]

#: Environment variable holding a profile name or a spec (:func:`parse_spec`).
FAULTS_ENV = "RPS_COMPAT_FAULTS"

#: Largest std of the multiplicative wheel bias and noise: 5 std stay above -100 %.
MAX_WHEEL_STD = 0.2


# ---------------------------------------------------------------------------
# Data types
# ---------------------------------------------------------------------------


def _check_robot(owner: str, robot) -> None:
    if not isinstance(robot, (int, np.integer)) or isinstance(robot, bool) or robot < 0:
        raise ValueError(f"{owner}.robot must be a robot index (int >= 0), got {robot!r}")


def _check_time(owner: str, name: str, value, *, positive: bool = False) -> None:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    ok = ok and math.isfinite(value) and (value > 0 if positive else value >= 0)
    if not ok:
        bound = "> 0" if positive else ">= 0"
        raise ValueError(
            f"{owner}.{name} must be a finite number of seconds {bound}, got {value!r}"
        )


@dataclass(frozen=True)
class Stop:
    """Robot ``robot`` stops responding at ``at_s`` (s since attach).

    Attributes
    ----------
    robot : int
        Column of the robot (0-based).
    at_s : float
        When its wheels stop, seconds on :attr:`FaultInjector.elapsed_s`.
    duration_s : float or None
        None: for good; else it responds again ``duration_s`` seconds later.
    """

    robot: int
    at_s: float
    duration_s: float | None = None

    def __post_init__(self) -> None:
        _check_robot("Stop", self.robot)
        _check_time("Stop", "at_s", self.at_s)
        if self.duration_s is not None:
            _check_time("Stop", "duration_s", self.duration_s, positive=True)
        # Plain Python numbers: records stay JSON-able whatever the caller passed.
        object.__setattr__(self, "robot", int(self.robot))
        object.__setattr__(self, "at_s", float(self.at_s))
        if self.duration_s is not None:
            object.__setattr__(self, "duration_s", float(self.duration_s))


@dataclass(frozen=True)
class Stale:
    """Robot ``robot``'s ``get_poses()`` column is not refreshed for ``steps`` steps.

    Attributes
    ----------
    robot : int
        Column of the robot (0-based).
    at_s : float
        First call of ``get_poses()`` at or after this time (s since attach) that
        repeats the previous value.
    steps : int
        Number of calls (one per step) that repeat it, >= 1.
    """

    robot: int
    at_s: float
    steps: int

    def __post_init__(self) -> None:
        _check_robot("Stale", self.robot)
        _check_time("Stale", "at_s", self.at_s)
        if not isinstance(self.steps, (int, np.integer)) or isinstance(self.steps, bool):
            raise ValueError(f"Stale.steps must be an int >= 1, got {self.steps!r}")
        if self.steps < 1:
            raise ValueError(f"Stale.steps must be an int >= 1, got {self.steps!r}")
        object.__setattr__(self, "robot", int(self.robot))
        object.__setattr__(self, "at_s", float(self.at_s))
        object.__setattr__(self, "steps", int(self.steps))


@dataclass(frozen=True)
class FaultPlan:
    """Every fault and realism level of one run; the default is the ideal robot.

    Attributes
    ----------
    stops : tuple of Stop
        Robots that stop responding.
    wheel_bias : float
        Std of a per-robot, per-wheel multiplicative bias drawn once (0.03 = 3 %),
        at most :data:`MAX_WHEEL_STD`.
    wheel_noise : float
        Std of the per-step multiplicative noise on each wheel speed, at most
        :data:`MAX_WHEEL_STD`.
    pose_noise_xy : float
        Std (m) of the noise added to x and y by ``get_poses()``.
    pose_noise_theta : float
        Std (rad) of the noise added to the heading by ``get_poses()``.
    stale : tuple of Stale
        Windows in which a robot's measured pose is not refreshed.
    latency_steps : int
        Steps by which commands take effect late (0 = none).
    seed : int
        Seed of every random draw of the injector (>= 0).
    profile : str or None
        Name of the profile the plan came from (reports only).
    """

    stops: tuple[Stop, ...] = ()
    wheel_bias: float = 0.0
    wheel_noise: float = 0.0
    pose_noise_xy: float = 0.0
    pose_noise_theta: float = 0.0
    stale: tuple[Stale, ...] = ()
    latency_steps: int = 0
    seed: int = 0
    profile: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "stops", tuple(self.stops))
        object.__setattr__(self, "stale", tuple(self.stale))
        for i, s in enumerate(self.stops):
            if not isinstance(s, Stop):
                raise ValueError(f"FaultPlan.stops[{i}] must be a Stop, got {s!r}")
        for i, st in enumerate(self.stale):
            if not isinstance(st, Stale):
                raise ValueError(f"FaultPlan.stale[{i}] must be a Stale, got {st!r}")
        for name in ("wheel_bias", "wheel_noise", "pose_noise_xy", "pose_noise_theta"):
            value = getattr(self, name)
            ok = isinstance(value, (int, float, np.integer, np.floating))
            ok = ok and not isinstance(value, bool) and math.isfinite(value) and value >= 0
            if name.startswith("wheel"):
                ok = ok and value <= MAX_WHEEL_STD
            if not ok:
                limit = f" and <= {MAX_WHEEL_STD}" if name.startswith("wheel") else ""
                raise ValueError(
                    f"FaultPlan.{name} must be a finite std >= 0{limit}, got {value!r}"
                )
            object.__setattr__(self, name, float(value))
        for name in ("latency_steps", "seed"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 0:
                raise ValueError(f"FaultPlan.{name} must be an int >= 0, got {value!r}")
            object.__setattr__(self, name, int(value))

    def with_stops(self, *stops: Stop) -> FaultPlan:
        """This plan with ``stops`` added."""
        return replace(self, stops=self.stops + tuple(stops))

    def with_stale(self, *windows: Stale) -> FaultPlan:
        """This plan with the stale-pose ``windows`` added."""
        return replace(self, stale=self.stale + tuple(windows))

    @property
    def is_ideal(self) -> bool:
        """True when the plan changes nothing (no fault, every level 0)."""
        return not (
            self.stops
            or self.stale
            or self.latency_steps
            or self.wheel_bias
            or self.wheel_noise
            or self.pose_noise_xy
            or self.pose_noise_theta
        )

    def to_dict(self) -> dict:
        """The plan as JSON-able data (every level, the seed, the profile name)."""
        out = asdict(self)
        out["stops"] = [asdict(s) for s in self.stops]
        out["stale"] = [asdict(s) for s in self.stale]
        return out

    def describe(self) -> str:
        """One line: the planned faults and the levels."""
        parts = [_describe_stop(s) for s in self.stops]
        parts += [
            f"robot {s.robot} pose stale at {s.at_s:g} s for {s.steps} steps" for s in self.stale
        ]
        parts.append(self._levels())
        return "; ".join(parts)

    def _levels(self) -> str:
        name = f"profile {self.profile}" if self.profile else "levels"
        levels = []
        if self.wheel_bias:
            levels.append(f"wheel bias {100 * self.wheel_bias:g} %")
        if self.wheel_noise:
            levels.append(f"wheel noise {100 * self.wheel_noise:g} %")
        if self.pose_noise_xy or self.pose_noise_theta:
            levels.append(
                f"pose noise {1000 * self.pose_noise_xy:g} mm / {self.pose_noise_theta:g} rad"
            )
        if self.latency_steps:
            s = "s" if self.latency_steps > 1 else ""
            levels.append(f"latency {self.latency_steps} step{s}")
        shown = ", ".join(levels) if levels else "no noise, bias or latency"
        return f"{name} (seed {self.seed}): {shown}"


def _describe_stop(s: Stop) -> str:
    how = "for good" if s.duration_s is None else f"for {s.duration_s:g} s"
    return f"robot {s.robot} stops at {s.at_s:g} s ({how})"


#: The named realism profiles (:func:`profile`); levels justified in the module docstring.
PROFILES: dict[str, dict] = {
    "ideal": {},
    "testbed": {
        "wheel_bias": 0.03,
        "wheel_noise": 0.02,
        "pose_noise_xy": 0.003,
        "pose_noise_theta": 0.02,
        "latency_steps": 1,
    },
}


def profile(name: str, *, seed: int = 0) -> FaultPlan:
    """The :class:`FaultPlan` of the named realism profile.

    Parameters
    ----------
    name : str
        ``"ideal"`` (no faults) or ``"testbed"`` (levels in the module docstring).
    seed : int
        Seed of the injector's draws.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the profiles).
    """
    if name not in PROFILES:
        raise ValueError(f"unknown fault profile {name!r}; the profiles are {sorted(PROFILES)}")
    return FaultPlan(seed=seed, profile=name, **PROFILES[name])


# ---------------------------------------------------------------------------
# The injector
# ---------------------------------------------------------------------------


def _steps_from(seconds: float, dt: float) -> int:
    """First step index k with k*dt >= seconds (the 1e-9 absorbs k*dt rounding)."""
    return max(0, math.ceil(seconds / dt - 1e-9))


def _wrap(theta: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - theta, 2 * np.pi)


class FaultInjector:
    """Applies one :class:`FaultPlan` to one simulator; create it with :func:`attach`.

    The simulator calls :meth:`actuate` once per ``step()`` (on the thresholded
    commands, before integrating) and :meth:`measure` in ``get_poses()``.

    Attributes
    ----------
    plan : FaultPlan
    generation : str
        ``"v1"`` or ``"v2"``.
    number_of_robots : int
    time_step : float
        Seconds per step.
    wheel_factors : numpy.ndarray
        2xN constant wheel factors 1 + bias (left row, right row).
    """

    def __init__(self, robotarium, plan: FaultPlan):
        self.plan = plan
        self.generation = robotarium._api_generation
        n = self.number_of_robots = int(robotarium.number_of_robots)
        if self.generation == "v1":
            self.time_step = float(robotarium.time_step)
            self._r, self._L = float(robotarium.wheel_radius), float(robotarium.base_length)
        else:
            self.time_step = float(robotarium.TIME_STEP)
            self._r, self._L = float(robotarium.WHEEL_RADIUS), float(robotarium.BASE_LENGTH)
        dt = self.time_step
        bias_rng, wheel_rng, pose_rng = (
            np.random.default_rng(s) for s in np.random.SeedSequence(plan.seed).spawn(3)
        )
        self.wheel_factors = np.ones((2, n))
        if plan.wheel_bias:
            self.wheel_factors = 1.0 + plan.wheel_bias * bias_rng.standard_normal((2, n))
        self._wheel_rng, self._pose_rng = wheel_rng, pose_rng
        self._touch_wheels = bool(plan.wheel_bias or plan.wheel_noise)
        # Stop and stale windows as step intervals [start, end) (end None: for good).
        self._stop_windows = [
            (
                s.robot,
                _steps_from(s.at_s, dt),
                None if s.duration_s is None else _steps_from(s.at_s + s.duration_s, dt),
            )
            for s in plan.stops
        ]
        self._stale_windows = [
            (s.robot, _steps_from(s.at_s, dt), _steps_from(s.at_s, dt) + s.steps)
            for s in plan.stale
        ]
        self._delay: deque | None = None
        if plan.latency_steps:
            # Commands issued before attach are not replayed: the robots were at rest.
            self._delay = deque(np.zeros((2, n)) for _ in range(plan.latency_steps))
        self._steps = 0
        self._last: np.ndarray | None = None
        self._stopped_now = np.zeros(n, dtype=bool)
        self._stale_now = np.zeros(n, dtype=bool)
        self._events: list[dict] = []

    # -- clock and ground truth ---------------------------------------------

    @property
    def steps(self) -> int:
        """Steps since attach."""
        return self._steps

    @property
    def elapsed_s(self) -> float:
        """Simulated time since attach, s: (steps since attach) * time step."""
        return self._steps * self.time_step

    def _mask(self, windows, k: int) -> np.ndarray:
        mask = np.zeros(self.number_of_robots, dtype=bool)
        for robot, start, end in windows:
            if start <= k and (end is None or k < end):
                mask[robot] = True
        return mask

    def stopped(self, robot: int) -> bool:
        """Ground truth (tests, benches): the robot does not respond at :attr:`elapsed_s`.

        True means the next ``step()`` leaves it where it is.
        """
        return bool(self._mask(self._stop_windows, self._steps)[robot])

    def _note(self, event: tuple[str, str], before: np.ndarray, now: np.ndarray, k: int) -> None:
        for robot in np.flatnonzero(before != now).tolist():
            self._events.append(
                {
                    "event": event[0] if now[robot] else event[1],
                    "robot": robot,
                    "step": k,
                    "time_s": round(k * self.time_step, 9),
                }
            )

    # -- the hooks the simulator calls -----------------------------------------

    def actuate(self, dxu: np.ndarray) -> np.ndarray:
        """The (v, ω) the robots really execute this step, from the thresholded 2xN ``dxu``.

        Advances the injector's clock by one step. Returns ``dxu`` itself when no
        fault touches this step (so an ideal plan integrates the very same array).
        """
        k = self._steps
        self._steps += 1
        out = dxu
        if self._delay is not None:
            self._delay.append(np.array(dxu, dtype=float))
            out = self._delay.popleft()
        stopped = None
        if self._stop_windows:
            now = self._mask(self._stop_windows, k)
            if (now != self._stopped_now).any():
                self._note(("stop", "recovery"), self._stopped_now, now, k)
                self._stopped_now = now
            stopped = now if now.any() else None
        factors = self.wheel_factors
        if self.plan.wheel_noise:
            # Drawn every step, stopped or not, so the stream does not depend on the stops.
            noise = self._wheel_rng.standard_normal((2, self.number_of_robots))
            factors = factors * (1.0 + self.plan.wheel_noise * noise)
        if self._touch_wheels or stopped is not None:
            wheels = kin.uni_to_diff(out, self._r, self._L)
            if self._touch_wheels:
                wheels = wheels * np.maximum(factors, 0.0)
            if stopped is not None:
                wheels[:, stopped] = 0.0
            out = kin.diff_to_uni(wheels, self._r, self._L)
        return out

    def measure(self, poses: np.ndarray) -> np.ndarray:
        """What ``get_poses()`` returns: a new 3xN array from the true ``poses``."""
        plan = self.plan
        out = poses.copy()
        if plan.pose_noise_xy:
            out[:2] += plan.pose_noise_xy * self._pose_rng.standard_normal(out[:2].shape)
        if plan.pose_noise_theta:
            noise = plan.pose_noise_theta * self._pose_rng.standard_normal(out.shape[1])
            out[2] = _wrap(out[2] + noise)
        if self._stale_windows:
            k = self._steps
            now = self._mask(self._stale_windows, k)
            if (now != self._stale_now).any():
                self._note(("stale begins", "stale ends"), self._stale_now, now, k)
                self._stale_now = now
            if self._last is not None and now.any():
                out[:, now] = self._last[:, now]
            self._last = out.copy()
        return out

    # -- reports ---------------------------------------------------------------

    def record(self) -> dict:
        """JSON-able record: the plan, the drawn wheel factors and every event as it happened.

        ``events`` lists, in order, each ``stop``, ``recovery``, ``stale begins``
        and ``stale ends`` with its robot, step (since attach) and time (s).
        """
        return {
            "plan": self.plan.to_dict(),
            "generation": self.generation,
            "number_of_robots": self.number_of_robots,
            "time_step": self.time_step,
            "steps": self._steps,
            "elapsed_s": round(self.elapsed_s, 9),
            "wheel_factors": self.wheel_factors.tolist(),
            "events": [dict(e) for e in self._events],
            "stopped": np.flatnonzero(self._mask(self._stop_windows, self._steps)).tolist(),
        }

    def summary(self) -> str:
        """One line for the end-of-script report: what was injected, as it happened."""
        parts: list[str] = []
        events = self._events
        for robot, start, end in self._stop_windows:
            began = _find(events, "stop", robot, start)
            if began is None:
                parts.append(
                    f"robot {robot} stop planned at {start * self.time_step:.2f} s not reached "
                    f"(run ended at {self.elapsed_s:.2f} s)"
                )
                continue
            text = f"robot {robot} stopped at {began['time_s']:.2f} s"
            if end is None:
                text += " (for good)"
            else:
                back = _find(events, "recovery", robot, end)
                text += (
                    f", moved again at {back['time_s']:.2f} s"
                    if back is not None
                    else " (run ended before it moved again)"
                )
            parts.append(text)
        for robot, start, end in self._stale_windows:
            began = _find(events, "stale begins", robot, start)
            if began is None:
                at = start * self.time_step
                parts.append(f"robot {robot} stale pose planned at {at:.2f} s not reached")
            else:
                parts.append(
                    f"robot {robot} pose stale from {began['time_s']:.2f} s for {end - start} steps"
                )
        parts.append(self.plan._levels())
        return "rps_compat: injected faults: " + "; ".join(parts)


def _find(events: list[dict], kind: str, robot: int, step: int) -> dict | None:
    for e in events:
        if e["event"] == kind and e["robot"] == robot and e["step"] >= step:
            return e
    return None


def attach(robotarium, plan: FaultPlan) -> FaultInjector:
    """Inject ``plan`` into ``robotarium`` from now on; sets ``robotarium.fault_injector``.

    Parameters
    ----------
    robotarium : RobotariumV1 or RobotariumV2
        An ``rps_compat`` simulator (any generation, a script's subclass too).
    plan : FaultPlan

    Returns
    -------
    FaultInjector

    Raises
    ------
    TypeError
        If ``robotarium`` is not an rps_compat simulator or ``plan`` not a FaultPlan.
    ValueError
        If a stop or stale window names a robot the simulator does not have.
    RuntimeError
        If an injector is already attached.
    """
    from rps_compat.robotarium import RobotariumV1, RobotariumV2

    if not isinstance(robotarium, (RobotariumV1, RobotariumV2)):
        raise TypeError(
            f"attach: expected an rps_compat Robotarium (v1 or v2), got {type(robotarium).__name__}"
        )
    if not isinstance(plan, FaultPlan):
        raise TypeError(f"attach: plan must be a FaultPlan, got {type(plan).__name__}")
    if robotarium.fault_injector is not None:
        raise RuntimeError("attach: this Robotarium already has a fault injector")
    n = robotarium.number_of_robots
    windows: list[tuple[str, tuple[Stop | Stale, ...]]] = [
        ("stops", plan.stops),
        ("stale", plan.stale),
    ]
    for name, items in windows:
        for i, item in enumerate(items):
            if item.robot >= n:
                raise ValueError(
                    f"FaultPlan.{name}[{i}].robot is {item.robot}, but the Robotarium has "
                    f"{n} robots (0..{n - 1})"
                )
    injector = FaultInjector(robotarium, plan)
    robotarium.fault_injector = injector
    return injector


# ---------------------------------------------------------------------------
# RPS_COMPAT_FAULTS
# ---------------------------------------------------------------------------

_LEVELS = {
    "wheel_bias": float,
    "wheel_noise": float,
    "pose_noise_xy": float,
    "pose_noise_theta": float,
    "latency": int,
    "latency_steps": int,
    "seed": int,
}


def _bad(token: str, why: str) -> ValueError:
    return ValueError(f"{FAULTS_ENV}: bad token {token!r}: {why}")


def _number(token: str, text: str, kind: type, what: str):
    try:
        return kind(text)
    except ValueError:
        raise _bad(token, f"{what} must be {'an integer' if kind is int else 'a number'}") from None


def _robot_at(token: str, value: str) -> tuple[int, float, str | None]:
    """``R@T`` or ``R@T+X`` -> (R, T, X text or None)."""
    robot_text, at, rest = value.partition("@")
    if not at:
        raise _bad(token, "expected robot@time[+...]")
    time_text, plus, extra = rest.partition("+")
    robot = _number(token, robot_text.strip(), int, "the robot")
    at_s = _number(token, time_text.strip(), float, "the time")
    return robot, at_s, (extra.strip() if plus else None)


def parse_spec(text: str) -> FaultPlan:
    """The :class:`FaultPlan` an ``RPS_COMPAT_FAULTS`` value asks for.

    Either a profile name (``testbed``, ``ideal``), or ``;``-separated
    ``key=value`` tokens: ``profile=NAME`` (the base levels, default ``ideal``),
    ``seed=INT``, ``stop=ROBOT@TIME`` (for good) or ``stop=ROBOT@TIME+DURATION``
    (seconds), ``stale=ROBOT@TIME+STEPS`` (STEPS an integer number of steps),
    ``latency=STEPS``, ``wheel_bias=STD``, ``wheel_noise=STD``,
    ``pose_noise_xy=METRES``, ``pose_noise_theta=RADIANS``. Levels given override
    the profile's whatever their order; stops and stale windows accumulate.

    Examples
    --------
    >>> parse_spec("profile=testbed;seed=3;stop=3@12.0;stop=1@20+5").stops[1]
    Stop(robot=1, at_s=20.0, duration_s=5.0)

    Raises
    ------
    ValueError
        One line naming the variable and the bad token.
    """
    text = text.strip()
    if not text:
        raise ValueError(f"{FAULTS_ENV} is empty; give a profile name or key=value tokens")
    if "=" not in text and ";" not in text:
        if text not in PROFILES:
            raise _bad(text, f"unknown profile; the profiles are {sorted(PROFILES)}")
        return profile(text)
    base: str | None = None
    levels: dict = {}
    stops: list[Stop] = []
    stale: list[Stale] = []
    for raw in text.split(";"):
        token = raw.strip()
        if not token:
            continue
        key, eq, value = token.partition("=")
        key, value = key.strip(), value.strip()
        if not eq or not value:
            raise _bad(token, "expected key=value")
        try:
            if key == "profile":
                if base is not None:
                    raise _bad(token, "profile given twice")
                if value not in PROFILES:
                    raise _bad(token, f"unknown profile; the profiles are {sorted(PROFILES)}")
                base = value
            elif key == "stop":
                robot, at_s, extra = _robot_at(token, value)
                duration = None if extra is None else _number(token, extra, float, "the duration")
                stops.append(Stop(robot=robot, at_s=at_s, duration_s=duration))
            elif key == "stale":
                robot, at_s, extra = _robot_at(token, value)
                if extra is None:
                    raise _bad(token, "expected robot@time+steps")
                stale.append(
                    Stale(robot=robot, at_s=at_s, steps=_number(token, extra, int, "steps"))
                )
            elif key in _LEVELS:
                name = "latency_steps" if key == "latency" else key
                if name in levels:
                    raise _bad(token, f"{key} given twice")
                levels[name] = _number(token, value, _LEVELS[key], key)
                FaultPlan(**{name: levels[name]})  # its range, named with this token
            else:
                known = ", ".join(["profile", "stop", "stale", *_LEVELS])
                raise _bad(token, f"unknown key {key!r} (known: {known})")
        except ValueError as exc:
            if str(exc).startswith(FAULTS_ENV):
                raise
            raise _bad(token, str(exc)) from None
    # Levels alone (no profile=) are no profile's: the report lists them instead.
    plan = replace(profile(base or "ideal"), **levels, profile=base if base or not levels else None)
    return plan.with_stops(*stops).with_stale(*stale)


def plan_from_environment() -> FaultPlan | None:
    """The plan ``RPS_COMPAT_FAULTS`` asks for; None when it is unset or empty."""
    raw = os.environ.get(FAULTS_ENV, "")
    return parse_spec(raw) if raw.strip() else None


def attach_from_environment(robotarium) -> FaultInjector | None:
    """Attach the plan ``RPS_COMPAT_FAULTS`` asks for; say so on stderr (constructors call it)."""
    plan = plan_from_environment()
    if plan is None:
        return None
    injector = attach(robotarium, plan)
    print(
        f"rps_compat: {FAULTS_ENV} injects faults into this simulation (never on the "
        f"Robotarium): {plan.describe()}",
        file=sys.stderr,
        flush=True,
    )
    return injector
