"""The stage loop: plan an LTL mission as a sequence of Boolean goals.

For each stage of the shortest automaton path (:mod:`rmpp.ltl.search`) the
planner (:func:`rmpp.planner.plan`, the MILP of ``docs/method.md`` section 3) is
called from the cells where the previous stage ended.  The stage's stay guard
becomes planner constraints:

* A conjunctive term of the stay guard is chosen: one that the observation at
  the start of the stage satisfies when there is one (so it can be kept),
  fewest literals first.
* Zones the term forbids (negative literals): their cells are ``avoid_cells``.
  A cell "is in" zone ``k`` for this purpose when ``P[cell, k] > 0``: then
  no robot that moves can raise ``P(y_k)``, so a zone inactive at the start
  (``P(y_k) < tau``) stays inactive at every step.  If the stage cannot be
  planned that way it is retried with the weaker rule ``P[cell, k] >= tau``
  (no single robot activates ``k``; several robots on low-probability cells
  could).  A zone the stage's goal needs active is not avoided: the robots
  must enter it at the end of the stage.
* The guard is a joint constraint, so avoided cells alone do not keep it: a
  plan counts only when its paths have a schedule, one robot one cell at a
  time, that keeps the guard at every step (:func:`rmpp.supervisor.find_schedule`
  with :class:`rmpp.ltl.guard.StayGuard`, robots in transit counted as that
  module says).  The supervisor then keeps one at run time (its
  ``admissible`` predicate).  A plan without one is rejected with the reason
  "no schedule of the planned paths keeps the stay guard" (then the weaker
  rule, then the next automaton path).  In the issue-13 case (``!d U (b & c)``,
  both robots must cross a column of two 0.3 cells of d) the weaker rule's paths
  are kept and the robots cross one at a time.
* Zones the term needs active (positive literals): the fewest robots whose
  cells keep zone ``k`` active on their own (highest ``P[cell, k]`` first) stay
  put (``pinned_cells``), so ``P(y_k)`` never drops below ``tau`` during the
  stage while the other robots, in the zone or not, are free (thesis 5.6: robot
  1 holds c, robot 0 crosses a c cell on its way to b).  When that cannot be
  planned, the stage is planned once more with nobody pinned and kept only with
  a schedule that hands the zone over (another robot enters it before the
  keeper leaves); when that fails too the reason says which robots must keep
  which zone and that no other robot can take over.

Of the ``max_sequences`` shortest automaton paths, those whose stay guards
the constraints can enforce are tried first: a stay term that forbids a zone
the stage's goal needs (``!d`` while the goal is ``c & d`` for
``!d U c``) would need the robots to arrive in order, which one MILP does not
express, so for ``F(d & F c) & (!d U c)`` the two stages ``c`` then ``c & d``
are preferred to the single stage ``c & d``.  Every path of the first group
(same enforceability, same length) that can be planned is planned, and the
best plan is kept: highest success probability (product over stages), then
fewest moves; the search's order among equally short paths (the order of the
automaton's edges) says nothing about the scenario.  If a stage cannot be
planned, the next path is tried; when none works
:class:`~rmpp.errors.InfeasibleMission` names the reasons.  Observations are
the zones with ``P(y_k) >= tau`` at a stage's final cells; the stage trace
is checked by the independent trace checker (:func:`rmpp.ltl.trace.check_trace`).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from rmpp import logic
from rmpp.environment import Cell, Environment
from rmpp.errors import InfeasibleMission
from rmpp.ltl.ast import LTL
from rmpp.ltl.automaton import BuchiAutomaton, Cube, cube_holds
from rmpp.ltl.observation import observe
from rmpp.ltl.parser import parse_ltl
from rmpp.ltl.search import Stage, iter_stage_sequences
from rmpp.ltl.trace import check_trace
from rmpp.ltl.translate import translate

__all__ = [
    "LtlMissionPlan",
    "StagePlan",
    "plan_ltl_mission",
    "plan_stage",
    "stay_constraints",
    "synchronous_step_trace",
    "unenforceable_stages",
]


class PlanLike(Protocol):
    """What the stage layer reads from a planner's result.

    :class:`rmpp.planner.Plan` has these; a planner double in the tests may
    return anything else that has them (``success_probability`` is optional
    and read with a default).
    """

    @property
    def ok(self) -> bool: ...

    @property
    def status(self) -> str: ...

    @property
    def paths(self) -> Sequence[Sequence[Cell]]: ...


Planner = Callable[..., PlanLike]


@dataclass
class StagePlan:
    """The plan of one stage.

    Attributes
    ----------
    stage:
        The automaton stage (goal, stay guard, states).
    plan:
        The planner's :class:`rmpp.planner.Plan` (or the planner double's result).
    start_cells, final_cells:
        Robot cells at the start and at the end of the stage (robot order).
    observation:
        Zones active at ``final_cells``.
    stay_term:
        The conjunctive term of the stay guard that was enforced, or None.
    avoid_cells, pinned_cells:
        The constraints given to the planner.
    relaxed:
        True when the weaker avoidance rule (``P >= tau``) had to be used.
    """

    stage: Stage
    plan: PlanLike
    start_cells: list[Cell]
    final_cells: list[Cell]
    observation: frozenset[str]
    stay_term: Cube | None = None
    avoid_cells: frozenset[Cell] = frozenset()
    pinned_cells: frozenset[Cell] = frozenset()
    relaxed: bool = False


@dataclass
class LtlMissionPlan:
    """A planned LTL mission: its stages, their plans and the stage trace."""

    formula: LTL
    automaton: BuchiAutomaton
    stages: list[StagePlan]
    trace: list[frozenset[str]]
    satisfied: bool
    alternatives_tried: int = 1
    failures: list[str] = field(default_factory=list)

    @property
    def success_probability(self) -> float:
        """Product of the stages' success probabilities (stages treated as independent)."""
        p = 1.0
        for s in self.stages:
            p *= float(getattr(s.plan, "success_probability", 1.0))
        return p


def _zone_cells(env: Environment, k: int, strict: bool, tau: float) -> set[Cell]:
    p = env.zone_prob[:, :, k]
    ys, xs = np.nonzero(p > 0 if strict else p >= tau)
    return {(int(x), int(y)) for x, y in zip(xs, ys)}


def _choose_term(stage: Stage, obs: frozenset[str]) -> Cube | None:
    if not stage.stay_cubes:
        return None
    terms = sorted(stage.stay_cubes, key=lambda c: (not cube_holds(c, obs), len(c), sorted(c)))
    return terms[0]


def stay_constraints(
    env: Environment,
    stage: Stage,
    cells: Sequence[Cell],
    tau: float,
    *,
    strict: bool = True,
) -> tuple[frozenset[Cell], frozenset[Cell]]:
    """Planner constraints that keep a stage's stay guard while its robots move.

    The stay term is chosen for the observation at ``cells`` (the module doc
    says how); its negative literals become ``avoid_cells`` and its positive
    literals ``pinned_cells``.

    Parameters
    ----------
    env:
        Zone and obstacle probabilities.
    stage:
        The stage (its ``stay_cubes`` and ``goal_cubes`` are read).
    cells:
        Robot cells at the start of the stage, robot order.
    tau:
        Activation threshold of a zone, ``P(y_k) >= tau``.
    strict:
        True: avoid every cell with ``P[cell, k] > 0`` of a forbidden zone ``k``
        (no robot that moves can raise ``P(y_k)``); False: only the cells with
        ``P[cell, k] >= tau`` (the weaker rule, tried when the strict one
        cannot be planned).

    Returns
    -------
    avoid_cells, pinned_cells : frozenset of Cell
        Both empty when the stage has no stay guard.
    """
    term = _choose_term(stage, observe(env, cells, tau))
    return _term_constraints(env, stage, term, cells, strict, tau)


def _term_constraints(
    env: Environment,
    stage: Stage,
    term: Cube | None,
    cells: Sequence[Cell],
    strict: bool,
    tau: float,
) -> tuple[frozenset[Cell], frozenset[Cell]]:
    if term is None:
        return frozenset(), frozenset()
    needed_by_goal = {z for c in stage.goal_cubes for z, v in c if v}
    avoid: set[Cell] = set()
    pinned: set[Cell] = set()
    letters = list(env.zone_letters)
    for z, v in term:
        if z not in letters:
            continue
        k = letters.index(z)
        if not v and z not in needed_by_goal:
            avoid |= _zone_cells(env, k, strict, tau)
        elif v:
            pinned |= _keepers(env, k, cells, tau)
    return frozenset(avoid - pinned), frozenset(pinned)


def _keepers(env: Environment, k: int, cells: Sequence[Cell], tau: float) -> set[Cell]:
    """The fewest robots' cells that keep zone ``k`` active on their own.

    Highest ``P[cell, k]`` first; robots only add to ``P(y_k)``, so while these
    stay the zone stays active whatever the others do.  Pinning every robot in
    the zone would also hold robots the goal needs elsewhere (two robots on c,
    one of them due in b).  When the robots in the zone do not make it active,
    all of them are kept (the guard does not hold at the start anyway).
    """
    z = env.zone_letters[k]
    on = sorted(
        {(c[0], c[1]) for c in cells if env.zone_prob[c[1], c[0], k] > 0},
        key=lambda c: (-float(env.zone_prob[c[1], c[0], k]), c),
    )
    for i in range(1, len(on) + 1):
        if z in observe(env, on[:i], tau):
            return set(on[:i])
    return set(on)


def _default_planner() -> Planner:
    from rmpp.planner import plan  # imported here: the planner pulls in the MILP stack

    return plan


def plan_ltl_mission(
    env: Environment,
    starts: Sequence[Cell],
    formula: str | LTL,
    params=None,
    *,
    planner: Planner | None = None,
    max_sequences: int = 8,
    start_state: int | None = None,
    backend: str = "auto",
    keep_guard: bool | None = None,
    transit: bool = True,
) -> LtlMissionPlan:
    """Plan every stage of an LTL mission.

    Parameters
    ----------
    env:
        Zone and obstacle probabilities.
    starts:
        Robot cells at the start, robot order.
    formula:
        LTL text (zone letters or names of ``env``) or a parsed formula.
    params:
        :class:`rmpp.scenario.PlannerParams` (``tau``, ``tau_obs`` are read
        from it; default 0.5 each).
    planner:
        A function with the signature of :func:`rmpp.planner.plan`; default
        the real planner.
    max_sequences:
        How many automaton paths (shortest first) to consider: the equally
        short ones of the first group that plans are all planned, the best
        kept (module doc); longer ones are tried only when those fail.
    start_state:
        Automaton state to start from (a replan mid-mission).
    keep_guard:
        Whether the first stage's paths must have a schedule that keeps its stay
        guard (see :func:`plan_stage`); None: when the guard holds at ``starts``.
    transit:
        Whether that schedule must keep the guard during each move too (robots
        run asynchronously) or only after it (synchronous rounds); see
        :func:`plan_stage`.

    Returns
    -------
    LtlMissionPlan
        Stage plans, the stage trace and whether the trace checker accepts it.

    Raises
    ------
    InfeasibleMission
        When no automaton path exists or none of the tried ones can be planned.
    FormulaError
        When the formula does not parse or names an undefined zone.
    """
    ast = parse_ltl(formula, env) if isinstance(formula, str) else formula
    aut = translate(ast)
    tau = float(getattr(params, "tau", 0.5))
    tau_obs = float(getattr(params, "tau_obs", 0.5))
    run = planner if planner is not None else _default_planner()
    failures: list[str] = []
    tried = 0
    candidates = list(
        itertools.islice(
            iter_stage_sequences(
                aut, env, len(starts), tau=tau, tau_obs=tau_obs, start_state=start_state
            ),
            max_sequences,
        )
    )
    start_obs = observe(env, starts, tau)

    # Sequences whose stay guards the planner can enforce come first (stable,
    # so shortest first within each group): see ``unenforceable_stages``.
    def rank(seq):
        return (bool(unenforceable_stages(seq, start_obs)), len(seq))

    candidates.sort(key=rank)
    best: list[StagePlan] | None = None
    best_rank = None
    for stages in candidates:
        if best is not None and rank(stages) != best_rank:
            break  # only equally short (and equally enforceable) paths compete
        tried += 1
        result = _plan_sequence(
            env, list(starts), stages, params, run, tau, backend, keep_guard, transit
        )
        if isinstance(result, str):
            failures.append(f"path {tried} ({len(stages)} stages): {result}")
            continue
        if best is None or _quality(result) > _quality(best):
            best = result
        best_rank = rank(stages)
    if best is not None:
        trace = [s.observation for s in best]
        return LtlMissionPlan(
            formula=ast,
            automaton=aut,
            stages=best,
            trace=trace,
            satisfied=check_trace(ast, trace),
            alternatives_tried=tried,
            failures=failures,
        )
    raise InfeasibleMission(
        "mission cannot be satisfied: no automaton path could be planned: " + "; ".join(failures)
    )


def _quality(stages: Sequence[StagePlan]) -> tuple[float, int]:
    """Higher is better: success probability (product over stages), then fewer moves."""
    p = 1.0
    moves = 0
    for sp in stages:
        p *= float(getattr(sp.plan, "success_probability", 1.0))
        moves += sum(len(path) - 1 for path in sp.plan.paths)
    return (round(p, 9), -moves)  # rounding: equal probabilities tie, moves decide


def _stay_conflict(stage: Stage, obs: frozenset[str]) -> bool:
    """True when the stay term to keep forbids a zone the goal needs active.

    Avoided cells cannot express "enter d only after c": one MILP does not
    order arrivals, so such a stage's stay guard is not enforced.
    """
    term = _choose_term(stage, obs)
    if term is None:
        return False
    needed = {z for z, v in stage.goal_cubes[0] if v} if stage.goal_cubes else set()
    for c in stage.goal_cubes[1:]:
        needed &= {z for z, v in c if v}
    return any(not v and z in needed for z, v in term)


def unenforceable_stages(stages: Sequence[Stage], start_obs: frozenset[str]) -> list[int]:
    """0-based indices of stages whose stay guard avoided cells cannot enforce.

    The observation at the start of a later stage is predicted as the positive
    zones of the previous goal's first term (what a plan of that goal shows).
    """
    out = []
    obs = start_obs
    for i, stage in enumerate(stages):
        if _stay_conflict(stage, obs):
            out.append(i)
        if stage.goal_cubes:
            obs = frozenset(z for z, v in stage.goal_cubes[0] if v)
    return out


def plan_stage(
    env: Environment,
    cells: Sequence[Cell],
    stage: Stage,
    params=None,
    *,
    planner: Planner | None = None,
    backend: str = "auto",
    keep_guard: bool | None = None,
    transit: bool = True,
) -> StagePlan:
    """Plan one stage from ``cells``, its stay guard as planner constraints.

    One planner call with the strict avoidance rule, and one more with the
    weaker rule when that fails and the stay term forbids a zone (see
    :func:`stay_constraints`).  A plan counts only when the zones active at
    its final cells satisfy the stage's goal.

    Parameters
    ----------
    env:
        Zone and obstacle probabilities.
    cells:
        Robot cells at the start of the stage, robot order.
    stage:
        The stage to plan (from :func:`rmpp.ltl.iter_stage_sequences` or a
        previous :class:`LtlMissionPlan`).
    params:
        :class:`rmpp.scenario.PlannerParams` (``tau`` is read from it, default
        0.5); passed on to the planner.
    planner:
        A function with the signature of :func:`rmpp.planner.plan`; default
        the real planner.
    backend:
        Planner backend (``"auto"``: the planner's default).
    keep_guard:
        Whether the planned paths must have a schedule that keeps the stay guard
        jointly (one robot one cell at a time, robots in transit counted as
        :mod:`rmpp.ltl.guard` says); a plan without one is rejected ("no schedule
        of the planned paths keeps the stay guard") and the weaker avoidance rule,
        then the caller's next option, is tried.  None: when the guard holds at
        ``cells`` (a mid-stage replan passes what the stage's start decided).
    transit:
        True (asynchronous grants, and the safe default): the schedule keeps the
        guard during every move, the moving robot counted on both cells for a
        forbidden zone; False (synchronous rounds): after every move.  A robot
        stepping between two adjacent weak cells of d (0.3 each) breaks ``!d``
        in transit but not in a synchronous round.

    Returns
    -------
    StagePlan
        The stage's plan, final cells, observation and the constraints used.

    Raises
    ------
    InfeasibleMission
        When neither avoidance rule gives a plan whose final cells meet the goal;
        ``reason`` names the goal and the planner's last reason.
    """
    tau = float(getattr(params, "tau", 0.5))
    run = planner if planner is not None else _default_planner()
    result = _try_stage(env, list(cells), stage, params, run, tau, backend, keep_guard, transit)
    if isinstance(result, str):
        raise InfeasibleMission(f"stage goal {logic.to_str(stage.goal)}: {result}")
    return result


def _try_stage(
    env, cells, stage, params, run, tau, backend, keep=None, transit=True
) -> StagePlan | str:
    """The stage's plan, or the reason it could not be planned.

    The strict avoidance rule, then the weaker one; then, when robots were pinned
    to keep a zone of the stay term active, once more with nobody pinned: another
    robot may take the zone over before a pinned one leaves (the guard is on
    observations, so a hand-over keeps it), an order only the schedule check
    (:func:`_keeps_guard`) can see, so that plan counts only with such a schedule.
    """
    term = _choose_term(stage, observe(env, cells, tau))
    last_reason = ""

    def attempt(avoid, pinned, strict):
        nonlocal last_reason
        kwargs = {"avoid_cells": avoid, "pinned_cells": pinned}
        if backend != "auto":
            kwargs["backend"] = backend
        plan = run(env, cells, stage.goal, params, **kwargs)
        if not plan.ok:
            last_reason = getattr(plan, "reason", "") or plan.status
            return None
        final = [p[-1] for p in plan.paths]
        seen = observe(env, final, tau)
        if not logic.evaluate(stage.goal, seen):
            last_reason = f"final cells observe {sorted(seen)}, not the goal"
            return None
        if not _keeps_guard(env, cells, stage, plan, tau, keep, transit):
            last_reason = "no schedule of the planned paths keeps the stay guard"
            return None
        done = stage
        if stage.end_targets:  # a last stage: the accepting state it reached
            done = dataclasses.replace(stage, to_state=stage.reached_state(seen))
        return StagePlan(done, plan, list(cells), final, seen, term, avoid, pinned, not strict)

    for strict in (True, False):
        avoid, pinned = _term_constraints(env, stage, term, cells, strict, tau)
        done = attempt(avoid, pinned, strict)
        if done is not None:
            return done
        if term is None or not any(not v for _, v in term):
            break  # relaxing the avoidance rule changes nothing
    avoid, pinned = _term_constraints(env, stage, term, cells, True, tau)
    if not pinned:
        return last_reason
    pinned_reason = last_reason
    done = attempt(avoid, frozenset(), True)
    if done is not None:
        return done
    return _pinned_reason(env, stage, cells, term, pinned, tau, pinned_reason, last_reason)


def _pinned_reason(env, stage, cells, term, pinned, tau, pinned_reason, free_reason) -> str:
    """Why a stage whose stay term needs zones active failed, in the user's words."""
    robots = [str(i) for i, c in enumerate(cells) if tuple(c) in pinned]
    letters = list(env.zone_letters)
    zones = []
    for z, v in sorted(term):
        if v and z in letters and _keepers(env, letters.index(z), cells, tau) & pinned:
            k = letters.index(z)
            name = env.zone_names[k] if k < len(env.zone_names) else z
            zones.append(z if name == z else f"{name} ({z})")
    who = f"robot{'s' if len(robots) > 1 else ''} {', '.join(robots)}"
    return (
        f"{who} must keep zone {', '.join(zones)} active (stay guard "
        f"{logic.to_str(stage.stay)}) and no other robot can take over "
        f"(with {who} kept in place: {pinned_reason}; with a hand-over: {free_reason})"
    )


def _keeps_guard(env, cells, stage, plan, tau, keep=None, transit=True) -> bool:
    """Whether the robots can follow ``plan`` keeping the stage's stay guard.

    The guard is a joint constraint (:class:`rmpp.ltl.guard.StayGuard`): avoided
    cells keep a forbidden zone inactive only when strict, and under the weaker
    rule two robots on weak cells may activate it together.  So the planned
    paths, as the runtime will run them (after :func:`rmpp.supervisor.repair_paths`),
    must have a schedule that moves one robot one cell at a time with the guard
    kept at every step, robots in transit counted on both cells
    (:func:`rmpp.supervisor.find_schedule`; ``transit=True``, the default, judges
    each move with the mover on both cells, good for asynchronous grants and
    synchronous rounds alike; ``transit=False`` after each move, enough for
    synchronous rounds).  A guard the start already
    breaks cannot be kept and is not asked for; a search that runs out of budget
    does not reject the plan.  ``keep``: False asks for nothing, True for a
    schedule even when the guard does not hold at ``cells`` (None decides by it).
    """
    if stage.stay is None or keep is False:
        return True
    from rmpp.ltl.guard import StayGuard
    from rmpp.supervisor import find_schedule, repair_paths

    guard = StayGuard(env, stage.stay, tau)
    if keep is None and not guard(list(cells)):
        return True
    paths = [[tuple(c) for c in p] for p in plan.paths]
    if len(paths) != len(cells):
        return True  # a planner double without one path per robot: nothing to run
    rest, safety = repair_paths(paths)
    if not safety.safe:
        return True  # the runtime replans unsafe paths itself
    return find_schedule(rest, None, guard, transit=transit).found is not False


def _plan_sequence(
    env, cells, stages, params, run, tau, backend, keep_first=None, transit=True
) -> list[StagePlan] | str:
    out: list[StagePlan] = []
    for i, stage in enumerate(stages, start=1):
        keep = keep_first if i == 1 else None
        done = _try_stage(env, cells, stage, params, run, tau, backend, keep, transit)
        if isinstance(done, str):
            return f"stage {i} goal {logic.to_str(stage.goal)}: {done}"
        out.append(done)
        cells = done.final_cells
    return out


def synchronous_step_trace(
    env: Environment, mission: LtlMissionPlan, tau: float = 0.5
) -> list[frozenset[str]]:
    """Observations step by step when all robots move in lock-step along their paths.

    A robot that has finished its stage path waits on its last cell.  This is
    the idealised execution (no supervisor waits); the executor records the
    real one.  Checking it with the trace checker is meaningful for X-free
    formulas only (``rmpp.ltl.ast.has_next``).
    """
    trace: list[frozenset[str]] = []
    for sp in mission.stages:
        paths = sp.plan.paths
        horizon = max((len(p) for p in paths), default=1)
        for t in range(1, horizon):
            trace.append(observe(env, [p[min(t, len(p) - 1)] for p in paths], tau))
        if horizon == 1 or not trace:
            trace.append(sp.observation)
    return trace
