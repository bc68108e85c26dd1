"""Discrete-time, cell-level execution of whole missions, without any simulator.

:func:`run_mission` drives a :class:`~rmpp.runtime.MissionRuntime` to the end:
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

The result is the runtime's :class:`~rmpp.runtime.MissionTrace` (``to_dict()`` for
JSON).
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Iterable
from typing import Literal

from rmpp.environment import EnvironmentUpdate
from rmpp.runtime import MissionRuntime, MissionTrace
from rmpp.seeding import make_rng

__all__ = ["Observer", "drive", "feed_updates", "run_mission"]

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


def run_mission(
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

    Returns
    -------
    MissionTrace
        Steps, waits, replans, events, stages, success and makespan.
    """
    if durations not in ("fixed", "random"):
        raise ValueError(f"durations must be 'fixed' or 'random', got {durations!r}")
    if not 0.0 <= jitter < 1.0:
        raise ValueError(f"jitter must be in [0, 1), got {jitter!r}")
    seed = scenario.seed if seed is None else seed
    rt = MissionRuntime(scenario, mode=mode, seed=seed, allow_follow=allow_follow, backend=backend)
    return drive(
        rt, seed=seed, durations=durations, jitter=jitter, max_steps=max_steps, observer=observer
    )


def drive(
    rt: MissionRuntime,
    *,
    seed: int | None = None,
    durations: Literal["fixed", "random"] = "fixed",
    jitter: float = 0.5,
    max_steps: int = 100_000,
    observer: Observer | None = None,
) -> MissionTrace:
    """Drive a runtime that has not started yet to the end (what :func:`run_mission` does).

    For callers that build their own :class:`~rmpp.runtime.MissionRuntime` (e.g. a
    subclass that senses a true world as each step is recorded,
    :mod:`rmpp.evaluation.loops`).  Parameters as in :func:`run_mission`; ``seed``
    defaults to the runtime's recorded seed.
    """
    dt = float(rt.scenario.execution.seconds_per_cell)
    seed = rt.trace.seed if seed is None else seed
    if rt.mode == "sync":
        _run_sync(rt, dt, max_steps, observer)
    else:
        _run_async(rt, dt, durations, jitter, make_rng(seed), max_steps, observer)
    return rt.trace


def _run_sync(rt: MissionRuntime, dt: float, max_steps: int, observer) -> None:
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
        t += dt
        rt.complete_round(d, t)
        feed_updates(rt, observer, t)
        rounds += 1
        if rounds >= max_steps and not rt.done:
            rt.abort(t, f"step limit of {max_steps} reached")


def _run_async(rt, dt, durations, jitter, rng, max_steps, observer) -> None:
    t = 0.0
    rt.start(t)
    feed_updates(rt, observer, t)
    arrivals: list[tuple[float, int]] = []  # heap of (time, robot)
    steps = 0
    while not rt.done:
        for r in sorted(rt.poll(t)):
            if r not in {a[1] for a in arrivals}:
                d = dt if durations == "fixed" else dt * float(rng.uniform(1 - jitter, 1 + jitter))
                heapq.heappush(arrivals, (t + d, r))
        if rt.done:
            break
        # the next instant something happens: an arrival, a timed event, a temporal replan
        nxt = [a[0] for a in arrivals[:1]]
        timer = rt.next_timer(t)
        if timer is not None:
            nxt.append(timer)
        if not nxt:
            rt.abort(t, "deadlock: nobody moving, nothing granted, nothing scheduled")
            break
        t_next = min(nxt)
        if arrivals and arrivals[0][0] <= t_next:
            t, r = heapq.heappop(arrivals)
            rt.arrived(r, rt.moving[r], t)
            steps += 1
        else:
            t = max(t, t_next)
            rt.tick(t)
        feed_updates(rt, observer, t)
        if steps >= max_steps and not rt.done:
            rt.abort(t, f"step limit of {max_steps} reached")
