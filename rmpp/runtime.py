"""The cell-level mission state machine (``method.md`` sections 5 and 6).

One :class:`MissionRuntime` runs one mission of a :class:`~rmpp.scenario.Scenario`:
it plans each stage, asks the Banker's supervisor (:mod:`rmpp.supervisor`) which
robots may enter their next cell, fires the timed environment events
(:mod:`rmpp.events`), replans when they or the schedule say so, moves on to the
next stage when every robot has finished its path, and records everything in a
:class:`MissionTrace`.  It knows nothing about time steps or continuous motion: the
discrete executor (:mod:`rmpp.executor`) and the Robotarium driver both drive it.

Driving it
----------
All times are the caller's clock in seconds; the mission clock is ``now_s`` minus
the ``now_s`` given to :meth:`MissionRuntime.start`.

Synchronous rounds (the thesis: every granted robot advances one cell, then the
next round)::

    rt = MissionRuntime(scenario, mode="sync")
    rt.start(0.0)
    t = 0.0
    while not rt.done:
        decision = rt.decide_round(t)      # which robots advance (None: nothing to do)
        ...                                # move them
        t += scenario.execution.seconds_per_cell
        rt.complete_round(decision, t)     # they are there now; events, replans, stages

Asynchronous grants (a robot asks for its next cell when it reaches the current
one and holds both cells while it moves)::

    rt = MissionRuntime(scenario, mode="async")
    rt.start(t)
    while not rt.done:
        for r, cell in rt.poll(t).items(): # grants for every idle robot that may move
            ...                            # send robot r towards `cell`
        ...                                # when robot r reaches its target cell:
        rt.arrived(r, cell, t)
        rt.tick(t)                         # time-triggered events and replans

:meth:`MissionRuntime.request` asks for one robot only (first come, first served);
:meth:`poll` asks for all idle robots at once (the supervisor then grants as many as
it safely can).  Repeated requests of a waiting robot are cheap and a wait is
logged only when its reason or blocker changes.

Replans
-------
A replan plans the current stage from the robots' current cells.  It happens at
the start, at every stage change, when an INSTANT CHANGE fires, every
``execution.replan_period_s`` seconds or ``execution.replan_every_cells`` team cell
moves since the last replan, and when the mission would end with CHANGE events
still buffered (so every fired event is applied exactly once).  It applies the
CHANGE buffer first.  In asynchronous mode no new move is granted while a replan
is due; it runs once the robots in motion have arrived.

Environment updates
-------------------
Scripted events fire on their triggers (:mod:`rmpp.events`); updates observed while
the mission runs come in through :meth:`MissionRuntime.update`, which classifies them
by their effect unless told the kind (``execution.update_threshold``).  Both take the
same path: a CHANGE is buffered, an INSTANT applies the older buffered CHANGEs and
then itself (the order the updates happened in) and makes a replan due.

A robot standing on a cell whose obstacle probability exceeds ``tau_obs`` (it
turned into an obstacle under it) moves out first: the replan first sends such
robots to the nearest free cell (breadth-first search through cells at most
``tau_obs``, avoiding the other robots; a robot boxed in by robots pushes them
one cell each along the shortest route to a free cell), supervised like any
plan, and plans the stage once they are out.  A robot that cannot get out yet is
tried again at every later decision, and no stage ends while one could; the
mission never ends successfully with a robot on such a cell (it fails, saying
which).  The planner never lets a robot enter such a cell.

If the planned paths are unsafe (section 6) they are first repaired by exchanging
tails (:func:`rmpp.supervisor.repair_paths`), then replanned once with the robots
of the precedence cycle but one pinned; if that fails too the mission stops with
``success = False`` and the reason.  An infeasible stage likewise stops the mission.

Verdict
-------
When the last stage ends and every stage goal held, the executed trace is judged by
the independent check (:func:`rmpp.mission_check.judge`, method.md section 7): the
mission is complete for a *strict* run (the formula holds on the whole step trace)
and for a *positioned* one (it holds from the end of stage 1 on) unless the start
allowed a strict one (``trace.strict_required``: the start observation satisfies
the automaton's initial self-loop guard, which stage 1 keeps as its stay guard);
otherwise it fails with the reason.  ``trace.run_kind`` says which.

Stages
------
A Boolean mission has one stage, its goal.  An LTL mission's stages are the
automaton path :func:`rmpp.ltl.plan_ltl_mission` chooses at the start; while a
stage's robots move, the observations must satisfy its stay guard, which the
planner is told as ``avoid_cells`` (cells of zones the guard forbids to become
active) and ``pinned_cells`` (robots that keep a zone the guard needs active).
The guard is a joint constraint (two robots on weak cells may activate a zone
together), so the supervisor is also given it as its ``admissible`` predicate
(:class:`rmpp.ltl.guard.StayGuard`: a robot in transit counts on both cells for a
forbidden zone and on its weaker cell for a required one) and never grants a move
whose resulting observation breaks it; the planner returns only paths with a
schedule that keeps it.  A stage whose start already breaks its guard (stage 1 of
a positioned run) is not held to it.
Later replans keep that path and plan the current stage alone
(:func:`rmpp.ltl.plan_stage`) as long as it is still feasible in the current
environment (:func:`rmpp.ltl.feasible_stages`, re-checked after events only); when
it is not, or the stage cannot be planned along it, ``plan_ltl_mission`` searches
again from the automaton state the stage starts in.  The observation of a set of
cells is the set of zones ``k`` with ``1 - prod(1 - P[i, k]) >= tau`` (the
activation rule of section 3, :func:`rmpp.ltl.observe`).

Extension points
----------------
A subclass may override two public methods, and nothing private:
:meth:`MissionRuntime.on_step` (called as each step is recorded, before the
runtime settles: a sensing layer observes there and calls :meth:`update`) and
:meth:`MissionRuntime.plan_goal` (the planner call for one Boolean stage goal:
a layer may memoise it).  The evaluation layer's closed loop
(:class:`rmpp.evaluation.loops.SensingRuntime`) uses both.

Inside
------
The runtime keeps the state and decides *when*; three units behind it decide
*what*: :class:`rmpp.update_buffer.UpdateBuffer` (the CHANGE buffer and the
apply-in-order rule), :mod:`rmpp.evacuation` (routes off cells that turned into
obstacles) and :class:`rmpp.stage_planning.StagePlanner` (what a replan asks the
planners, and the paths made safe for the supervisor).  The records it writes are
:mod:`rmpp.mission_trace`'s, re-exported here.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Literal

from rmpp import evacuation
from rmpp.environment import (
    Cell,
    Environment,
    EnvironmentEvent,
    EnvironmentUpdate,
    EventKind,
    as_cell,
)
from rmpp.events import EventQueue
from rmpp.failures import NO_REJOIN, FailureRecord, RobotFailure
from rmpp.logic import Formula, evaluate
from rmpp.ltl.observation import observe
from rmpp.mission_trace import (
    FORCED_KIND_REASON,
    EventRecord,
    MissionTrace,
    ReplanRecord,
    StageRecord,
    StageSpec,
    StepRecord,
    WaitRecord,
)
from rmpp.stage_planning import StagePlanner
from rmpp.supervisor import (
    Decision,
    Wait,
    WaitReason,
    check_safety,
    decide_async,
    decide_sync,
    repair_paths,
)
from rmpp.update_buffer import UpdateBuffer

if TYPE_CHECKING:  # the runtime only reads a scenario's fields
    from rmpp.scenario import Scenario

__all__ = [
    "FORCED_KIND_REASON",
    "EventRecord",
    "MissionRuntime",
    "MissionTrace",
    "ReplanRecord",
    "StageRecord",
    "StageSpec",
    "StepRecord",
    "WaitRecord",
]

Mode = Literal["sync", "async"]


def _forced_kind(kind: str | None) -> EventKind | None:
    """The ``kind`` given to :meth:`MissionRuntime.update`, checked."""
    if kind is None:
        return None
    if kind == "instant":
        return "instant"
    if kind == "change":
        return "change"
    raise ValueError(f"kind must be 'instant', 'change' or None, got {kind!r}")


# --------------------------------------------------------------------------- runtime


class MissionRuntime:
    """The mission state machine; see the module docstring for how to drive it.

    Parameters
    ----------
    scenario:
        The mission set-up (:class:`rmpp.scenario.Scenario`).
    mode:
        ``"sync"`` or ``"async"``; default ``scenario.execution.supervisor``.
    seed:
        Recorded in the trace (the runtime makes no random choice itself);
        default ``scenario.seed``.
    allow_follow:
        Synchronous rounds only: whether a robot may enter the cell a robot granted
        in the same round leaves (see :mod:`rmpp.supervisor`).  A driver that
        executes rounds with continuous robots, which do not move in lockstep,
        should pass False (or use ``mode="async"``).
    backend:
        Planner backend; default ``scenario.planner.backend``.

    Attributes
    ----------
    cells : list of Cell
        Each robot's current cell (a moving robot: the cell it is leaving).
    paths, index : list
        The installed plan: ``paths[r]`` starts at the cell robot ``r`` stood on
        when it was planned; ``index[r]`` is its position on it.
    moving : dict
        Asynchronous mode: ``{robot: target cell}`` of the robots in motion.
    env : Environment
        The environment as the runtime knows it (INSTANT events and applied
        CHANGE events included).
    stages : list of StageSpec
        The mission's stages (LTL: may be re-chosen by a replan).
    done, success : bool
        Whether the mission has ended, and whether every stage goal held.
    trace : MissionTrace
        Everything recorded so far.
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        mode: Mode | None = None,
        seed: int | None = None,
        allow_follow: bool = True,
        backend: str | None = None,
    ):
        self.scenario = scenario
        self.mode: Mode = mode or scenario.execution.supervisor
        if self.mode not in ("sync", "async"):
            raise ValueError(f"mode must be 'sync' or 'async', got {self.mode!r}")
        self.allow_follow = allow_follow
        self.params = scenario.planner
        self.exec = scenario.execution
        self.backend = backend or scenario.planner.backend
        self.env: Environment = scenario.environment.copy()
        self.n = len(scenario.robots)
        self.cells: list[Cell] = [as_cell(c) for c in scenario.robots]
        self.paths: list[list[Cell]] = [[c] for c in self.cells]
        self.index: list[int] = [0] * self.n
        self.moving: dict[int, Cell] = {}
        self.queue = EventQueue(scenario.events)
        # the CHANGE buffer (in the queue) and the apply-in-order rule
        self._buffer = UpdateBuffer(self, self.queue)
        self._planner = StagePlanner(self)  # the LTL path and planned finals between replans
        # every event by position: the scenario's, then the updates given to update()
        self.events: list[EnvironmentEvent] = list(scenario.events)
        seed = scenario.seed if seed is None else seed
        self.trace = MissionTrace(
            scenario=scenario.name,
            mode=self.mode,
            seed=int(seed),
            n_robots=self.n,
            mission_kind=scenario.mission.kind,
            formula=scenario.mission.formula,
        )
        self.trace.events = [
            EventRecord(i, ev.label, ev.kind) for i, ev in enumerate(scenario.events)
        ]
        self.stages: list[StageSpec] = []
        self.stage = 0  # 0-based index into self.stages
        self.stage_moves = 0
        self.moves_since_replan = 0
        self.t0: float | None = None
        self.last_replan_t = 0.0
        self.replan_due: str | None = None
        self.evacuating = False
        self.step = 0
        self.done = False
        self.success = False
        self._last_wait: dict[int, tuple[int | None, WaitReason]] = {}
        self._pending_granted: list[int] = []  # async grants since the last step
        self._evac_reason = ""
        self._seq = 0
        # the stage whose first decision decided whether its stay guard is kept
        self._guard_stage: int | None = None
        self._guard_kept = False
        self.failed: dict[int, FailureRecord] = {}  # robots out of the team (section 11)
        self._round: set[int] = set()  # sync: robots granted in the round under way

    # ------------------------------------------------------------------ public API

    @property
    def stage_number(self) -> int:
        """Current 1-based stage."""
        return self.stage + 1

    @property
    def waiting(self) -> dict[int, Wait]:
        """Robots currently waiting for a grant (for the figure's red cells)."""
        out: dict[int, Wait] = {}
        for r, (b, reason) in self._last_wait.items():
            cell = self._next_cell(r)
            if cell is not None:
                out[r] = Wait(r, cell, b, reason)
        return out

    @property
    def active(self) -> list[int]:
        """Robots still in the team (not failed), in order."""
        return [r for r in range(self.n) if r not in self.failed]

    def team_cells(self) -> list[Cell]:
        """The cells of the robots still in the team, in robot order (the planner's starts)."""
        return [self.cells[r] for r in self.active]

    def remaining_paths(self) -> list[list[Cell]]:
        """Each robot's path from its current cell on (a moving robot: from its source)."""
        return [p[k:] for p, k in zip(self.paths, self.index)]

    def mission_time(self, now_s: float) -> float:
        if self.t0 is None:
            raise RuntimeError("MissionRuntime.start() has not been called")
        return now_s - self.t0

    def start(self, now_s: float = 0.0) -> None:
        """Build the stages, fire the events due at the start and plan stage 1."""
        if self.t0 is not None:
            raise RuntimeError("MissionRuntime.start() called twice")
        self.t0 = now_s
        self.stages = self._boolean_stage() if self.scenario.mission.kind == "boolean" else []
        self._record_step(now_s, granted=[], waits=[])
        self._fire(now_s)
        self.replan_due = None  # the first plan applies everything that fired at 0
        self._replan(now_s, "start")
        self._settle(now_s)

    def tick(self, now_s: float) -> None:
        """Time passes: fire time-triggered events, run due replans, change stage."""
        if self.done:
            return
        self._check_limit(now_s)
        self._fire(now_s)
        self._schedule(now_s)
        self._settle(now_s)

    def next_timer(self, now_s: float) -> float | None:
        """The next instant after ``now_s`` (caller's clock, s) at which :meth:`tick`
        has something to do by time alone (a timed event, a temporal replan)."""
        if self.t0 is None or self.done:
            return None
        out = []
        ev = self.queue.next_time()
        if ev is not None:
            out.append(self.t0 + ev)
        period = self.exec.replan_period_s
        if period:
            out.append(self.t0 + self.last_replan_t + period)
        out = [x for x in out if x > now_s + 1e-9]
        return min(out) if out else None

    def abort(self, now_s: float, reason: str) -> None:
        """Stop the mission unsuccessfully (a driver's failure, e.g. a time-out)."""
        if not self.done:
            self._fail(now_s, reason)

    # environment updates observed while the mission runs

    def update(
        self,
        update: EnvironmentUpdate | RobotFailure,
        now_s: float,
        *,
        label: str = "",
        kind: str | None = None,
    ) -> str:
        """Take an environment update observed now; returns ``"instant"`` or ``"change"``.

        The thesis raises an event when the robot and zone data coming in differ
        from the previous state (section 3.1).  ``kind`` None: the update is
        classified by its effect (:meth:`effect_of`): INSTANT CHANGE when it moves
        the current plan's success probability by more than
        ``execution.update_threshold`` or puts an obstacle on a remaining path,
        CHANGE otherwise.  An INSTANT is applied now, after the older CHANGEs
        still buffered, and a replan is due; a CHANGE is buffered until the next
        replan.  The replan runs at the next :meth:`tick` / :meth:`decide_round`
        / :meth:`poll` once no robot is moving (never inside this call: in
        synchronous mode a round may be under way).  Scripted events take the
        same path with their scripted kind.  An update after the mission ended
        is recorded, not applied.

        A :class:`rmpp.failures.RobotFailure` (a driver decided a robot has
        failed, method.md section 11) is always an INSTANT CHANGE: the robot leaves
        the team (its grants are released and nothing waits on it again), every
        cell it holds becomes an obstacle with probability 1 that counts for no
        zone, and the current stage is replanned with the remaining robots; if
        they cannot complete the mission it ends then, with a reason that names
        the robot, the time and the planner's reason.  ``kind`` must then be None
        or ``"instant"``.

        Example::

            from rmpp.environment import EnvironmentUpdate

            rt = MissionRuntime(scenario, mode="async")
            rt.start(0.0)
            ...
            seen = EnvironmentUpdate(obstacle_rows=((3, 0, 1.0),), zone_rows=((4, 0, 0, 0.2),))
            how = rt.update(seen, t, label="lidar sweep")  # "instant" or "change"
            rt.tick(t)  # the replan, when due, runs once nobody moves

        Parameters
        ----------
        update:
            The change (:class:`rmpp.environment.EnvironmentUpdate`; zone rows with
            0-based zone indices), or a :class:`rmpp.failures.RobotFailure`.
        now_s:
            The caller's clock, s.
        label:
            Free text for the logs.
        kind:
            ``"instant"`` or ``"change"`` to force the kind (then it is not
            classified: the record's ``effect_kind`` is None and its
            ``effect_reason`` is :data:`FORCED_KIND_REASON`); None to classify.

        Returns
        -------
        str
            The kind it was taken as.
        """
        if self.t0 is None:
            raise RuntimeError("MissionRuntime.start() has not been called")
        forced = _forced_kind(kind)
        if isinstance(update, RobotFailure):
            if forced == "change":
                raise ValueError("a robot failure is an INSTANT CHANGE, not a CHANGE")
            return self._robot_failed(update, now_s, label)
        # A given kind is taken as is: classifying it too would cost two P(success)
        # evaluations per stage for a figure nobody uses (the caller has decided).
        effect: EventKind | None
        taken: EventKind
        if forced is None:
            effect, why = self.effect_of(update)
            taken = effect
        else:
            effect, why = None, FORCED_KIND_REASON
            taken = forced
        pos = len(self.events)
        t = self.mission_time(now_s)
        ev = EnvironmentEvent(kind=taken, update=update, time_s=t, label=label, index=pos)
        self.events.append(ev)
        rec = EventRecord(pos, label, taken, source="runtime")
        rec.effect_kind, rec.effect_reason = effect, why
        self.trace.events.append(rec)
        if self.done:
            rec.unfired_reason = "observed after the mission ended"
            return taken
        f = self.queue.push(pos, ev, t, self.stage_number, self.stage_moves)
        self._buffer.take(f, now_s)
        return taken

    def _robot_failed(self, failure: RobotFailure, now_s: float, label: str) -> str:
        """Take robot ``failure.robot`` out of the team (method.md section 11).

        Its grants are released and its path ends where it stands, so no decision of
        the supervisor waits on it; the cells it holds become obstacles with
        probability 1 that count for no zone (an INSTANT update, so the stage is
        replanned with the others as soon as nobody moves).
        """
        r = failure.robot
        if r >= self.n:
            raise ValueError(
                f"RobotFailure.robot {r} is not a robot of this mission ({self.n} robots)"
            )
        if r in self.failed:  # reported again: it is out already
            return "instant"
        held = [self.cells[r]]
        target = self.moving.get(r)
        if target is None and r in self._round:
            target = self._next_cell(r)
        if target is not None and target != held[0]:
            held.append(target)  # stopped mid-move: it holds both cells
        t = self.mission_time(now_s)
        stopped = None
        if failure.stopped_s is not None:
            stopped = min(self.mission_time(failure.stopped_s), t)
        self.moving.pop(r, None)
        self._round.discard(r)
        self.paths[r] = [self.cells[r]]
        self.index[r] = 0
        self._last_wait.pop(r, None)
        self._pending_granted = [q for q in self._pending_granted if q != r]
        rec = FailureRecord(
            robot=r,
            detected_by=failure.detected_by,
            reason=failure.reason,
            time_s=t,
            stopped_time_s=stopped,
            step=self.step,
            stage=self.stage_number,
            cells=held,
            remaining=self.n - len(self.failed) - 1,
            event=len(self.events),
        )
        self.failed[r] = rec
        self.trace.failures.append(rec)
        if self.done:  # recorded, not acted on
            rec.outcome = "after the mission ended"
            return "instant"
        kind = self.update(
            self._failure_update(held), now_s, label=label or rec.label(), kind="instant"
        )
        if rec.remaining == 0:
            rec.outcome = "infeasible"
            self._fail(now_s, f"{rec.describe()}; no robot is left to complete the mission")
        return kind

    def _failure_update(self, cells: Sequence[Cell]) -> EnvironmentUpdate:
        """Certain obstacles that count for no zone on ``cells`` (failed robots' cells)."""
        return EnvironmentUpdate(
            obstacle_rows=tuple((x, y, 1.0) for x, y in cells),
            zone_rows=tuple((x, y, k, 0.0) for x, y in cells for k in range(self.env.n_zones)),
        )

    def _failed_cells(self) -> list[Cell]:
        return [c for rec in self.failed.values() for c in rec.cells]

    def _with_failures(self, reason: str) -> str:
        """A mission-ending reason, prefixed with the failures it follows (if any)."""
        if not self.failed:
            return reason
        who = "; ".join(rec.describe() for rec in self.failed.values())
        left = len(self.active)
        return (
            f"{who}; the remaining {left} robot{'s' if left != 1 else ''} cannot complete "
            f"the mission: {reason}"
        )

    def effect_of(self, update: EnvironmentUpdate) -> tuple[EventKind, str]:
        """The kind :meth:`update` takes ``update`` as without a kind given, and why.

        Judged against the newest knowledge (the environment with the buffered
        CHANGEs applied) and the installed plan: ``"instant"`` when a cell of a
        remaining path (a robot's own cell and a moving robot's target included)
        gets obstacle probability above ``tau_obs`` (it was at most that), or
        when the plan's success probability moves by more than
        ``execution.update_threshold``; ``"change"`` otherwise.  The plan's
        success probability is the product over the stages still to come of
        ``P(stage goal | the stage's planned final cells)`` (section 4): the
        current stage's installed paths, later LTL stages as last planned.

        Returns
        -------
        (kind, reason) : tuple of str
        """
        known = self._buffer.known()  # the CHANGEs fired before it applied
        new = known.apply(update)
        tau_obs = self.params.tau_obs
        on_path = {c for p in self.remaining_paths() for c in p} | set(self.moving.values())
        for x, y in sorted(on_path):
            if new.obstacle_prob[y, x] > tau_obs >= known.obstacle_prob[y, x]:
                return "instant", f"obstacle on a remaining path at ({x}, {y})"
        finals = self._planner.planned_finals()
        if not finals:
            return "change", "no plan installed"
        from rmpp.probability import success_probability

        p0 = p1 = 1.0
        for goal, cells in finals:
            p0 *= success_probability(known, goal, cells)
            p1 *= success_probability(new, goal, cells)
        thr = self.exec.update_threshold
        if abs(p1 - p0) > thr:
            return "instant", f"P(success) of the plan {p0:.3f} -> {p1:.3f} (> {thr:g})"
        return "change", f"P(success) of the plan {p0:.3f} -> {p1:.3f} (within {thr:g})"

    # synchronous rounds

    def decide_round(self, now_s: float) -> Decision | None:
        """The supervisor's decision for the next synchronous round.

        Returns None when the mission is done.  The decision is not applied until
        :meth:`complete_round`.
        """
        self._require_mode("sync")
        self.tick(now_s)
        if self.done:
            return None
        d = decide_sync(
            self.paths, self.index, allow_follow=self.allow_follow, admissible=self._stay_guard()
        )
        if not d.safe:  # cannot happen after _install_paths; keep the mission honest
            self._fail(now_s, f"supervisor: unsafe state, cycle {list(d.cycle)}")
            return None
        self._round = set(d.granted)
        return d

    def complete_round(self, decision: Decision, now_s: float) -> None:
        """The granted robots of ``decision`` have reached their next cells."""
        self._require_mode("sync")
        self._round = set()
        # A failed robot did not move; a robot granted into a cell a failed robot
        # holds (it followed it) stopped short of it and stays where it was.
        dead = set(self._failed_cells())
        moved = [
            r
            for r in decision.granted
            if r not in self.failed and self.paths[r][self.index[r] + 1] not in dead
        ]
        for r in moved:
            self.index[r] += 1
            self.cells[r] = self.paths[r][self.index[r]]
        self._note_waits(decision.waits, now_s)
        for r in moved:
            self._last_wait.pop(r, None)
        self._count_moves(len(moved))
        self._record_step(now_s, granted=moved, waits=list(decision.waits))
        self.tick(now_s)

    # asynchronous grants

    def request(self, robot: int, now_s: float) -> Cell | None:
        """Robot ``robot`` stands on its current cell and asks for the next one.

        Returns
        -------
        Cell or None
            The cell it may now move into (it holds both cells until
            :meth:`arrived`), or None: wait and ask again later.  A robot already
            moving gets its current target again.
        """
        self._require_mode("async")
        return self.poll(now_s, [robot]).get(robot)

    def poll(self, now_s: float, robots: Sequence[int] | None = None) -> dict[int, Cell]:
        """Grant as many of ``robots`` (default: all idle ones) as is safe now.

        Returns
        -------
        dict
            ``{robot: target cell}`` for the robots granted now (and for requesting
            robots already moving, their current target).
        """
        self._require_mode("async")
        self.tick(now_s)
        out: dict[int, Cell] = {}
        if robots is None:
            robots = range(self.n)
        asks = []
        for r in robots:
            if r in self.moving:
                out[r] = self.moving[r]
            elif self._next_cell(r) is not None:
                asks.append(r)
        if self.done or not asks or self.replan_due is not None:
            return out
        d = decide_async(
            self.paths, self.index, set(self.moving), asks, admissible=self._stay_guard()
        )
        if not d.safe:
            self._fail(now_s, f"supervisor: unsafe state, cycle {list(d.cycle)}")
            return out
        for r in d.granted:
            self.moving[r] = d.targets[r]
            self._last_wait.pop(r, None)
            out[r] = d.targets[r]
        self._note_waits(d.waits, now_s)
        if d.granted:
            self._pending_granted.extend(d.granted)
        return out

    def arrived(self, robot: int, cell: Cell, now_s: float) -> None:
        """Robot ``robot`` has reached the target cell it was granted."""
        self._require_mode("async")
        cell = as_cell(cell)
        if robot in self.failed:
            raise ValueError(f"robot {robot} has failed and left the mission ({NO_REJOIN})")
        if self.moving.get(robot) != cell:
            raise ValueError(
                f"robot {robot} reported arrival at {cell}, but its grant is "
                f"{self.moving.get(robot)}"
            )
        del self.moving[robot]
        self.index[robot] += 1
        self.cells[robot] = cell
        self._count_moves(1)
        granted, self._pending_granted = self._pending_granted, []
        self._record_step(now_s, granted=granted, waits=[])
        self.tick(now_s)

    # ---------------------------------------------------------- extension points

    def on_step(self, now_s: float) -> None:
        """Called as each step is recorded; does nothing here (an extension point).

        A step is recorded at the start, after every synchronous round and after
        every asynchronous arrival, with the robots' cells of that moment; this
        runs first, before the step record is written and before the runtime
        settles (replans, stage ends), so an update given to :meth:`update` here
        is used by the decision that follows.  ``now_s``: the caller's clock, s.
        """

    def plan_goal(self, goal: Formula, avoid: set[Cell], pinned: set[Cell]):
        """Plan one Boolean stage goal from the current cells (an extension point).

        :func:`rmpp.planner.plan` over the runtime's environment, parameters and
        backend, with cells no robot may enter (``avoid``) and cells whose robot
        stays (``pinned``).  A subclass may wrap it (e.g. memoise plans of
        knowledge states met before) as long as it returns what ``plan`` would.
        """
        from rmpp.planner import plan

        return plan(
            self.env,
            self.team_cells(),
            goal,
            self.params,
            avoid_cells=sorted(avoid),
            pinned_cells=sorted(pinned),
            backend=self.backend,
        )

    # ------------------------------------------------------------------ internals

    def _require_mode(self, mode: Mode) -> None:
        if self.t0 is None:
            raise RuntimeError("MissionRuntime.start() has not been called")
        if self.mode != mode:
            raise RuntimeError(f"this runtime runs in {self.mode!r} mode, not {mode!r}")

    def _next_cell(self, r: int) -> Cell | None:
        k = self.index[r]
        return self.paths[r][k + 1] if k + 1 < len(self.paths[r]) else None

    def _boolean_stage(self) -> list[StageSpec]:
        from rmpp.boolean import parse_boolean

        zones = {name: letter for name, letter in zip(self.env.zone_names, self.env.zone_letters)}
        zones.update({letter: letter for letter in self.env.zone_letters})
        formula = self.scenario.mission.formula
        return [StageSpec(parse_boolean(formula, zones), None, formula)]

    def _stage_record(self) -> StageRecord:
        spec = self.stages[self.stage]
        return StageRecord(
            stage=self.stage_number,
            goal=str(spec.goal),
            stay=None if spec.stay is None else str(spec.stay),
            start_step=self.step,
        )

    def _stay_guard(self):
        """The current stage's stay guard as the supervisor's ``admissible`` (or None).

        A joint constraint (:class:`rmpp.ltl.guard.StayGuard`; robots in transit
        count on both cells for a zone the guard forbids, on the weaker one for a
        zone it needs).  Not enforced while evacuating, in a stage whose start
        broke it (stage 1 of a positioned run: the robots must first get into
        place), nor when the current state breaks it (an event changed the zones).
        """
        spec = self.stages[self.stage] if self.stage < len(self.stages) else None
        if spec is None or spec.stay is None or self.evacuating:
            return None
        from rmpp.ltl.guard import StayGuard

        guard = StayGuard(self.env, spec.stay, self.params.tau)
        # every robot's cell (moving is keyed by robot); a failed robot's cells count
        # for no zone (their zone probabilities are 0), so it adds nothing
        holds = guard(self.cells, self.moving)
        if self._guard_stage != self.stage_number:  # the stage's first decision decides
            self._guard_stage, self._guard_kept = self.stage_number, holds
        return guard if self._guard_kept and holds else None

    def _guard_kept_here(self) -> bool | None:
        """For a replan: whether this stage keeps its stay guard (None: not decided yet)."""
        return self._guard_kept if self._guard_stage == self.stage_number else None

    def _observation(self) -> frozenset[str]:
        """Zones active on the cells the team holds (a failed robot counts for none)."""
        held = set(self.team_cells()) | set(self.moving.values())
        return observe(self.env, held, self.params.tau)

    def _record_step(self, now_s: float, granted: list[int], waits: list[Wait]) -> None:
        self.on_step(now_s)
        self.trace.steps.append(
            StepRecord(
                step=self.step,
                time_s=self.mission_time(now_s),
                stage=self.stage_number,
                cells=list(self.cells),
                moving=dict(self.moving),
                granted=granted,
                waits=waits,
                observation=self._observation(),
                env_version=len(self.trace.applied_order),
                seq=self._next_seq(),
                failed=sorted(self.failed),
            )
        )
        self.step += 1

    def _next_seq(self) -> int:
        self._seq += 1
        return self._seq

    def _note_waits(self, waits: Sequence[Wait], now_s: float) -> None:
        for w in waits:
            key = (w.blocker, w.reason)
            if self._last_wait.get(w.robot) != key:
                self._last_wait[w.robot] = key
                self.trace.waits.append(WaitRecord(self.mission_time(now_s), self.step, w))

    def _count_moves(self, k: int) -> None:
        self.stage_moves += k
        self.moves_since_replan += k
        self.trace.moves += k

    def _check_limit(self, now_s: float) -> None:
        if self.mission_time(now_s) > self.exec.max_time_s and not self.done:
            self._fail(now_s, f"mission time limit of {self.exec.max_time_s} s reached")

    def _fire(self, now_s: float) -> None:
        fired = self.queue.fire(self.mission_time(now_s), self.stage_number, self.stage_moves)
        for f in fired:
            self._buffer.take(f, now_s)

    def _schedule(self, now_s: float) -> None:
        if self.replan_due is not None or self.evacuating:
            return
        # a robot left on an obstacle (it was boxed in): retry until it is out
        if any(self._next_cell(r) is None for r in self._stuck()):
            if self._evacuation_paths() is not None:
                self.replan_due = "evacuate"
                return
        k = self.exec.replan_every_cells
        if k and self.moves_since_replan >= k:
            self.replan_due = "cells"
            return
        period = self.exec.replan_period_s
        if period and self.mission_time(now_s) - self.last_replan_t >= period - 1e-9:
            self.replan_due = "period"

    def _stage_complete(self) -> bool:
        return not self.moving and all(self._next_cell(r) is None for r in range(self.n))

    def _settle(self, now_s: float) -> None:
        """Run what is due while nobody moves: replans, stage changes, the end."""
        for _ in range(4 * (len(self.stages) + len(self.scenario.events)) + 8):
            if self.done or self.moving:
                return
            if self.replan_due is not None:
                # an INSTANT during an evacuation: the replan evacuates afresh if need be
                self.evacuating = False
                reason, self.replan_due = self.replan_due, None
                self._replan(now_s, reason)
                continue
            if not self._stage_complete():
                return
            if self.evacuating:
                self.evacuating = False
                reason = self.replan_due or self._evac_reason
                self.replan_due = None
                self._replan(now_s, reason)
                continue
            if self.queue.buffered:
                self._replan(now_s, "buffer")
                if self._stage_complete():
                    continue
                return
            if self._stuck() and self._evacuation_paths() is not None:
                self._replan(now_s, "evacuate")  # never end a stage on an obstacle
                continue
            self._end_stage(now_s)
            if self.done:
                return
            self._fire(now_s)  # events of the new stage with cells = 0
            self.replan_due = None
            self._replan(now_s, "stage")
        if not self.done:  # bounded loop ran out: a logic error, reported not hidden
            self._fail(now_s, "runtime: no progress while settling")

    def _end_stage(self, now_s: float) -> None:
        rec = self.trace.stages[-1]
        rec.end_step = self.step - 1
        rec.end_time_s = self.mission_time(now_s)
        rec.observation = self._observation()
        rec.goal_holds = evaluate(self.stages[self.stage].goal, rec.observation)
        if self.stage + 1 < len(self.stages):
            self.stage += 1
            self.stage_moves = 0
            self.trace.stages.append(self._stage_record())
            return
        stuck = self._stuck()
        if stuck:
            r = stuck[0]
            x, y = self.cells[r]
            self._fail(
                now_s,
                f"robot {r} stands on an obstacle at ({x}, {y}) (P = "
                f"{float(self.env.obstacle_prob[y, x]):.2f} > tau_obs = {self.params.tau_obs:g}) "
                "and cannot get out",
            )
            return
        self.done = True
        self.success = all(s.goal_holds for s in self.trace.stages)
        self.trace.reason = "mission complete" if self.success else "a stage goal does not hold"
        if self.success:
            self._judge()
        self._finish(now_s)

    def _judge(self) -> None:
        """The verdict of the independent check (method.md section 7) is the runtime's:
        a run is complete only when it is strict, or positioned where the start did
        not allow a strict one."""
        from rmpp.mission_check import judge

        if self.trace.strict_required is None and self.scenario.mission.kind == "boolean":
            self.trace.strict_required = False
        try:
            kind, checks, why = judge(self.scenario, self.trace)
        except Exception as exc:  # noqa: BLE001 - the mission fails and says why
            kind, checks, why = "failed", {}, f"mission check failed: {type(exc).__name__}: {exc}"
        self.trace.checks = checks
        self.trace.run_kind = kind
        if kind == "failed":
            self.success = False
            self.trace.reason = f"stage goals held, but {why}"
        else:
            self.trace.reason = f"mission complete ({kind} run)"
            if self.failed:
                lost = "; ".join(rec.describe() for rec in self.failed.values())
                self.trace.reason += f" with {len(self.active)} of {self.n} robots ({lost})"

    def _fail(self, now_s: float, reason: str) -> None:
        if self.failed and " failed at " not in reason:  # say what happened before
            reason = f"{reason} (after {'; '.join(r.describe() for r in self.failed.values())})"
        self.done = True
        self.success = False
        self.trace.reason = reason
        self._finish(now_s)

    def _finish(self, now_s: float) -> None:
        self.trace.done = True
        self.trace.success = self.success
        if not self.success:
            self.trace.run_kind = "failed"
        self.trace.makespan_s = self.mission_time(now_s)
        for pos, why in self.queue.unfired(
            self.stage_number, self.stage_moves, self.mission_time(now_s)
        ):
            self.trace.events[pos].unfired_reason = why
        for f in self.queue.take_buffer():  # only on failure: say so
            self.trace.events[f.position].unfired_reason = "fired, buffered, mission stopped"

    # ------------------------------------------------------------------ planning

    def _stuck(self) -> list[int]:
        """Robots of the team on a cell above ``tau_obs`` (:func:`rmpp.evacuation.stuck_robots`)."""
        return evacuation.stuck_robots(self.env, self.cells, self.active, self.params.tau_obs)

    def _evacuation_paths(self) -> list[list[Cell]] | None:
        """Paths off such cells (:func:`rmpp.evacuation.evacuation_paths`; None: nobody can
        move).  Robots no route frees stay; the runtime tries again at every later
        decision (:meth:`_schedule`)."""
        spec = self.stages[self.stage] if self.stage < len(self.stages) else None
        return evacuation.evacuation_paths(
            self.env,
            self.cells,
            self.active,
            tau_obs=self.params.tau_obs,
            stay=None if spec is None else spec.stay,
            tau=self.params.tau,
        )

    def _replan(self, now_s: float, reason: str) -> None:
        # the first replan after an INSTANT event is the one that plans with it
        applied = self._buffer.for_replan(now_s, reason)
        self.moves_since_replan = 0
        self.last_replan_t = self.mission_time(now_s)
        if self._stuck() and not self.stages and self.scenario.mission.kind == "ltl":
            # the stages first: evacuations keep stage 1's guard
            self._planner.plan_ltl_mission(self._guard_kept_here())
        evac = self._evacuation_paths()
        if evac is not None:
            safety = check_safety(evac)
            rest, safety = (evac, safety) if safety.safe else repair_paths(evac)
            if safety.safe:
                self._evac_reason = reason
                self.evacuating = True
                self._record_replan(
                    now_s, "evacuate", applied, "evacuation", "robots on new obstacles", rest
                )
                self._install(rest)
                return
        result, avoid, pinned = self._planner.plan_stage(self._guard_kept_here())
        spec = self.stages[self.stage] if self.stage < len(self.stages) else None
        if spec is not None:
            if not self.trace.stages or self.trace.stages[-1].stage != self.stage_number:
                self.trace.stages.append(self._stage_record())
            # an LTL replan may have picked another automaton path: record its goal
            self.trace.stages[-1].goal = str(spec.goal)
            self.trace.stages[-1].stay = None if spec.stay is None else str(spec.stay)
        if not result.ok or spec is None:
            self._record_replan(now_s, reason, applied, result.status, result.reason, None, result)
            for rec in self.failed.values():
                if not rec.outcome:
                    rec.outcome, rec.replanned_time_s = "infeasible", self.mission_time(now_s)
            self._fail(
                now_s,
                self._with_failures(
                    f"stage {self.stage_number}: planner {result.status}: {result.reason}"
                ),
            )
            return
        out = self._planner.safe_paths(result, spec.goal, avoid, pinned)
        if out.replaced is not None:  # the first plan was unsafe; pinning fixed it
            first, first_paths = out.replaced
            self._record_replan(
                now_s, reason, applied, first.status, "unsafe paths", first_paths, first
            )
            applied, reason = [], "unsafe"
        result = out.result
        if not out.safe:
            self._record_replan(
                now_s, reason, applied, result.status, result.reason, out.paths, result
            )
            self._fail(
                now_s,
                f"stage {self.stage_number}: planned paths are unsafe (precedence cycle "
                f"{list(out.cycle)}) and could not be repaired",
            )
            return
        self._record_replan(
            now_s, reason, applied, result.status, result.reason, out.paths, result, out.repaired
        )
        self._install(out.paths)
        self._planner.finals[self.stage] = [out.paths[r][-1] for r in self.active]
        for rec in self.failed.values():
            if not rec.outcome:
                rec.outcome, rec.replanned_time_s = "replanned", self.mission_time(now_s)

    def _install(self, paths: list[list[Cell]]) -> None:
        self.paths = paths
        self.index = [0] * self.n
        self._last_wait.clear()

    def _record_replan(
        self, now_s, reason, applied, status, why, paths, result=None, repaired=False
    ) -> None:
        self.trace.replans.append(
            ReplanRecord(
                step=self.step,
                time_s=self.mission_time(now_s),
                stage=self.stage_number,
                reason=reason,
                events_applied=list(applied),
                starts=list(self.cells),
                status=status,
                plan_reason=why,
                paths=[list(p) for p in paths] if paths is not None else [],
                success_probability=getattr(result, "success_probability", None),
                obstacle_free_probability=getattr(result, "obstacle_free_probability", None),
                b=getattr(result, "b", None),
                repaired=repaired,
                solve_time_s=getattr(result, "solve_time_s", None),
                build_time_s=getattr(result, "build_time_s", None),
                env_version=len(self.trace.applied_order),
                seq=self._next_seq(),
            )
        )
