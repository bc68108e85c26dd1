"""Discrete-time, cell-level execution of whole missions, without any simulator.

:func:`run_cells` drives a :class:`~rmpp.runtime.MissionRuntime` to the end:
plan, supervise, step, fire events, replan, next stage.

* ``mode="sync"``: synchronous rounds; each round takes
  ``execution.seconds_per_cell`` seconds of mission time and every granted robot
  advances one cell.
* ``mode="async"``: an event-driven simulation of robots that do not arrive
  together.  A granted robot takes ``seconds_per_cell`` seconds
  (``durations="fixed"``) or ``seconds_per_cell * U(1 - jitter, 1 + jitter)``
  seconds (``durations="random"``, drawn from ``make_rng(seed)``) to reach its next
  cell; time-triggered events and temporal replans happen at their own instants,
  between arrivals.

Environment updates observed while the mission runs (closed-loop runs: robots
that discover the world as they go) come from an ``observer``: called after the
start and after every step (a synchronous round, an asynchronous arrival or
timer), it returns the updates seen, and each goes to
:meth:`MissionRuntime.update <rmpp.runtime.MissionRuntime.update>`, which
classifies it as INSTANT CHANGE or CHANGE by its effect.

Robot faults (method.md section 11): ``faults`` lists robots that stop responding
at a mission time (:class:`rmpp.failures.RobotStop`).  A stopped robot never
arrives again.  With failure detection on (``execution.stall_time_s``, the
driver's stall test at cell level) it is declared failed ``stall_time_s`` after
it stopped while moving, or after its next grant when it stopped standing, and the
runtime replans with the others; with detection off (``stall_time_s=None``) the
mission waits for it, as it would without this layer, and ends at the time limit.

The result is the runtime's :class:`~rmpp.runtime.MissionTrace` (``to_dict()`` for
JSON).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Iterable, Sequence
from typing import Literal

from rmpp.environment import EnvironmentUpdate
from rmpp.failures import RobotFailure, RobotStop
from rmpp.runtime import MissionRuntime, MissionTrace
from rmpp.seeding import make_rng

__all__ = ["Observer", "drive", "feed_updates", "run_cells"]

#: ``observer(runtime, now_s)`` -> the updates seen now: each an
#: :class:`~rmpp.environment.EnvironmentUpdate` or ``(update, label)``.
Observer = Callable[
    [MissionRuntime, float], Iterable[EnvironmentUpdate | tuple[EnvironmentUpdate, str]]
]


def feed_updates(rt: MissionRuntime, observer: Observer | None, now_s: float) -> None:
    """Give what ``observer`` sees now to :meth:`MissionRuntime.update` (classified)."""
    if observer is None or rt.done:
        return
    for item in observer(rt, now_s) or ():
        update, label = item if isinstance(item, tuple) else (item, "")
        rt.update(update, now_s, label=label)


def run_cells(
    scenario,
    *,
    mode: Literal["sync", "async"] | None = None,
    seed: int | None = None,
    durations: Literal["fixed", "random"] = "fixed",
    jitter: float = 0.5,
    allow_follow: bool = True,
    backend: str | None = None,
    max_steps: int = 100_000,
    observer: Observer | None = None,
    faults: Sequence[RobotStop] = (),
    stall_time_s: float | None | Literal["scenario"] = "scenario",
) -> MissionTrace:
    """Run the scenario's mission at cell level and return its trace.

    Parameters
    ----------
    scenario:
        A :class:`rmpp.scenario.Scenario`.
    mode:
        ``"sync"`` or ``"async"``; default ``scenario.execution.supervisor``.
    seed:
        Seed of the random move durations; default ``scenario.seed``.
    durations:
        ``"fixed"``: every move takes ``seconds_per_cell`` s; ``"random"``: uniform in
        ``seconds_per_cell * [1 - jitter, 1 + jitter]`` s (async mode only).
    jitter:
        Relative spread of random durations, in ``[0, 1)``.
    allow_follow:
        Synchronous rounds: may a robot enter the cell its leader leaves in the same
        round (:mod:`rmpp.supervisor`).
    backend:
        Planner backend; default ``scenario.planner.backend``.
    max_steps:
        Safety net: stop (``success = False``) after this many steps.
    observer:
        ``observer(runtime, now_s)`` returns the environment updates observed
        now (after the start and after every step); None: scripted events only.
    faults:
        Robots that stop responding, and when (mission time, s).
    stall_time_s:
        How long a stopped robot goes unnoticed (s); None: never (no recovery);
        default the scenario's ``execution.stall_time_s``.

    Returns
    -------
    MissionTrace
        Steps, waits, replans, events, stages, success, makespan and failures.
    """
    if durations not in ("fixed", "random"):
        raise ValueError(f"durations must be 'fixed' or 'random', got {durations!r}")
    if not 0.0 <= jitter < 1.0:
        raise ValueError(f"jitter must be in [0, 1), got {jitter!r}")
    seed = scenario.seed if seed is None else seed
    rt = MissionRuntime(scenario, mode=mode, seed=seed, allow_follow=allow_follow, backend=backend)
    return drive(
        rt,
        seed=seed,
        durations=durations,
        jitter=jitter,
        max_steps=max_steps,
        observer=observer,
        faults=faults,
        stall_time_s=stall_time_s,
    )


def drive(
    rt: MissionRuntime,
    *,
    seed: int | None = None,
    durations: Literal["fixed", "random"] = "fixed",
    jitter: float = 0.5,
    max_steps: int = 100_000,
    observer: Observer | None = None,
    faults: Sequence[RobotStop] = (),
    stall_time_s: float | None | Literal["scenario"] = "scenario",
) -> MissionTrace:
    """Drive a runtime that has not started yet to the end (what :func:`run_cells` does).

    For callers that build their own :class:`~rmpp.runtime.MissionRuntime` (e.g. a
    subclass that senses a true world as each step is recorded,
    :mod:`rmpp.evaluation.loops`).  Parameters as in :func:`run_cells`; ``seed``
    defaults to the runtime's recorded seed.
    """
    dt = float(rt.scenario.execution.seconds_per_cell)
    seed = rt.trace.seed if seed is None else seed
    if isinstance(stall_time_s, str):
        if stall_time_s != "scenario":
            raise ValueError(f"stall_time_s is seconds, None or 'scenario', got {stall_time_s!r}")
        stall_time_s = rt.scenario.execution.stall_time_s
    stops = _Stops(rt, faults, stall_time_s)
    if rt.mode == "sync":
        _run_sync(rt, dt, max_steps, observer, stops)
    else:
        _run_async(rt, dt, durations, jitter, make_rng(seed), max_steps, observer, stops)
    return rt.trace


class _Stops:
    """The fault model of a cell-level run: who stops when, and when it is noticed."""

    def __init__(self, rt: MissionRuntime, faults: Sequence[RobotStop], stall: float | None):
        self.rt = rt
        self.at: dict[int, float] = {}
        for f in faults:
            if not 0 <= f.robot < rt.n:
                raise ValueError(f"fault for robot {f.robot}: the mission has {rt.n} robots")
            self.at[f.robot] = min(f.at_s, self.at.get(f.robot, math.inf))
        self.stall = stall
        self.pending: dict[int, tuple[float, float]] = {}  # robot -> (stopped, detect time)
        self.stuck_robots: set[int] = set()  # granted a move they will never finish

    def stops_before(self, r: int, t_end: float) -> bool:
        """Whether robot ``r`` stops before it would reach the end of a move at ``t_end``."""
        return self.at.get(r, math.inf) < t_end

    def stuck(self, r: int, t_grant: float) -> None:
        """Robot ``r``, granted a move at ``t_grant``, will never arrive."""
        stopped = max(self.at[r], t_grant)
        self.stuck_robots.add(r)
        if self.stall is not None and r not in self.pending:
            self.pending[r] = (stopped, stopped + self.stall)

    def next_detection(self) -> float | None:
        return min((d for _, d in self.pending.values()), default=None)

    def detect(self, now: float) -> None:
        """Report every failure due by ``now`` to the runtime."""
        for r, (stopped, due) in sorted(self.pending.items()):
            if due <= now + 1e-12:
                del self.pending[r]
                self.rt.update(
                    RobotFailure(
                        r,
                        "stall",
                        f"no progress for {self.stall:g} s (stopped at {stopped:.1f} s)",
                        stopped_s=stopped,
                    ),
                    now,
                )

    def give_up(self) -> None:
        """End a run that waits for an unnoticed stopped robot: at the time limit."""
        t0 = self.rt.t0
        if t0 is None:
            raise RuntimeError("MissionRuntime.start() has not been called")
        self.rt.abort(t0 + self.rt.exec.max_time_s, self.unnoticed())

    def unnoticed(self) -> str:
        """The time-limit reason of a run that waits for a stopped robot forever."""
        who = ", ".join(f"robot {r} stopped at {t:.1f} s" for r, t in sorted(self.at.items()))
        return (
            f"mission time limit of {self.rt.exec.max_time_s} s reached: {who} and the mission "
            "waited for it (failure detection off)"
        )


def _run_sync(rt: MissionRuntime, dt: float, max_steps: int, observer, stops: _Stops) -> None:
    t = 0.0
    rt.start(t)
    feed_updates(rt, observer, t)
    rounds = 0
    while not rt.done:
        d = rt.decide_round(t)
        if d is None:
            break
        if not d.granted:
            rt.abort(t, "deadlock: the supervisor granted nobody")
            break
        t_end = t + dt
        stuck = [r for r in d.granted if stops.stops_before(r, t_end)]
        for r in stuck:
            stops.stuck(r, t)
        if stuck:  # the round lasts until the stopped robots are noticed
            due = stops.next_detection()
            if due is None:
                stops.give_up()
                break
            t_end = max(t_end, due)
            stops.detect(t_end)
        t = t_end
        rt.complete_round(d, t)
        feed_updates(rt, observer, t)
        rounds += 1
        if rounds >= max_steps and not rt.done:
            rt.abort(t, f"step limit of {max_steps} reached")


def _run_async(rt, dt, durations, jitter, rng, max_steps, observer, stops: _Stops) -> None:
    t = 0.0
    rt.start(t)
    feed_updates(rt, observer, t)
    arrivals: list[tuple[float, int]] = []  # heap of (time, robot)
    steps = 0
    while not rt.done:
        for r in sorted(rt.poll(t)):
            if r not in {a[1] for a in arrivals} and r not in stops.stuck_robots:
                d = dt if durations == "fixed" else dt * float(rng.uniform(1 - jitter, 1 + jitter))
                if stops.stops_before(r, t + d):
                    stops.stuck(r, t)  # it never gets there
                else:
                    heapq.heappush(arrivals, (t + d, r))
        if rt.done:
            break
        # the next instant something happens: an arrival, a timed event, a temporal
        # replan, a stopped robot noticed
        nxt = [a[0] for a in arrivals[:1]]
        timer = rt.next_timer(t)
        if timer is not None:
            nxt.append(timer)
        due = stops.next_detection()
        if due is not None:
            nxt.append(due)
        if not nxt:
            if any(r in rt.moving for r in stops.stuck_robots):
                stops.give_up()  # it waits for a robot that will never arrive
            else:
                rt.abort(t, "deadlock: nobody moving, nothing granted, nothing scheduled")
            break
        t_next = min(nxt)
        if due is not None and due <= t_next:
            t = max(t, due)
            stops.detect(t)
            rt.tick(t)
        elif arrivals and arrivals[0][0] <= t_next:
            t, r = heapq.heappop(arrivals)
            rt.arrived(r, rt.moving[r], t)
            steps += 1
        else:
            t = max(t, t_next)
            rt.tick(t)
        feed_updates(rt, observer, t)
        if steps >= max_steps and not rt.done:
            rt.abort(t, f"step limit of {max_steps} reached")
