"""Open-loop and closed-loop runs of a scenario's mission in true worlds.

* **Open loop**: the mission is planned once on the scenario's probabilities and
  executed as planned (cell level, the scenario's supervisor, no environment
  events, no scheduled replans: nothing new is learnt, so nothing changes the
  plan).  Its outcome in a true world: the run **fails at the first cell a robot
  enters that is an obstacle** in that world (the robot cannot go on; the row names
  the robot, the cell and the step), otherwise it succeeds when the mission's goal
  holds in the true world at the planned final cells (LTL: the independent trace
  checker on the stage observations of the true world).  The run does not depend
  on the world, so one nominal execution serves every world.
* **Closed loop**: the robots discover the true world as they move
  (:mod:`rmpp.evaluation.sensing`, with the scenario's sensor model: reports turn
  into posteriors by Bayes' rule, :mod:`rmpp.belief`); each step's changed
  posteriors are one update through the runtime's update entry point
  (``MissionRuntime.update``), and the mission replans on the posterior.  Success:
  the runtime completes the mission, no robot entered a true obstacle, and the goal
  holds in the true world.  The row also counts the reports and, for calibration,
  the final posterior of every zone membership that was looked at
  (:func:`posterior_counts`).

The scenario's own ``[[events]]`` are not used: the true world is static, drawn
from the probabilities at the start (:mod:`rmpp.evaluation.worlds`).

Predicted success (the calibration target) is that of the open-loop plan:
``P(goal | final cells) * P(every entered cell is free)`` (``docs/method.md`` section 4;
zones and obstacles are independent in the model, so the product is the probability
that the open-loop run succeeds).  For an LTL mission it is the product of its
stages' values, which treats stages as independent (they are not when they share
cells): an approximation, exact for one stage.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rmpp.belief import look
from rmpp.environment import Cell
from rmpp.evaluation.sensing import discovery_kind
from rmpp.evaluation.worlds import TrueWorld
from rmpp.runtime import MissionRuntime, MissionTrace, Mode
from rmpp.seeding import make_rng
from rmpp.sensor_model import PERFECT, SensorModel

__all__ = [
    "RunRow",
    "NominalRun",
    "nominal_run",
    "open_loop",
    "closed_loop",
    "SensingRuntime",
    "PlanMemo",
    "CALIBRATION_BINS",
    "posterior_counts",
    "sensor_seed",
]

#: Bins of the posterior reliability diagram: [0, 0.1), ..., [0.9, 1.0].
CALIBRATION_BINS = 10


@dataclass
class RunRow:
    """The outcome of one mission run in one true world (one row of a results table).

    ``predicted_*`` are the open-loop plan's probabilities (the same for both loops
    of a world); ``outcome`` is ``"success"``, ``"failure"`` or ``"error"`` (the run
    itself crashed; ``reason`` says why).
    """

    scenario: str
    loop: str  # "open" | "closed"
    world: int
    seed: int
    success: bool
    outcome: str
    reason: str
    predicted_success: float
    predicted_goal: float
    predicted_free: float
    goal_holds: bool | None = None  # the goal in the true world at the final cells
    path_free: bool | None = None  # no robot entered a true obstacle
    moves: int = 0
    makespan_s: float | None = None
    replans: int = 0
    instant_updates: int = 0
    change_updates: int = 0
    plan_time_s: float = 0.0
    wall_s: float = 0.0
    stopped: int = 0  # robots the fault model stopped (rmpp.evaluation.faults)
    failed: int = 0  # of them, declared failed (recovery on)
    detect_delay_s: float | None = None  # longest stop-to-detection time, s
    observations: int = 0  # sensor reports (closed loop)
    #: JSON ``[[n_0, ...], [k_0, ...], [s_0, ...]]``: per posterior bin, the zone
    #: memberships looked at whose final posterior falls in the bin, how many of them
    #: truly hold, and the sum of their posteriors (:func:`posterior_counts`)
    posterior_counts: str = ""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# ----------------------------------------------------------------------------- verdicts


def _zone_map(env) -> dict[str, str]:
    zones = {name: letter for name, letter in zip(env.zone_names, env.zone_letters)}
    zones.update({letter: letter for letter in env.zone_letters})
    return zones


class _Mission:
    """The scenario's mission, parsed once, evaluated on true observations."""

    def __init__(self, scenario):
        self.kind = scenario.mission.kind
        self.letters = scenario.environment.zone_letters
        zones = _zone_map(scenario.environment)
        if self.kind == "boolean":
            from rmpp.boolean import parse_boolean

            self.formula = parse_boolean(scenario.mission.formula, zones)
        else:
            from rmpp.ltl.parser import parse_ltl

            self.formula = parse_ltl(scenario.mission.formula, zones)

    def holds(self, world: TrueWorld, stage_cells: Sequence[Sequence[Cell]]) -> bool:
        """Whether the mission holds in ``world`` given each stage's final cells."""
        obs = [world.active_zones(cells, self.letters) for cells in stage_cells]
        if not obs:
            return False
        if self.kind == "boolean":
            from rmpp.logic import evaluate

            return bool(evaluate(self.formula, obs[-1]))
        from rmpp.ltl.trace import check_trace

        return bool(check_trace(self.formula, obs))


def _first_obstacle(trace: MissionTrace, world: TrueWorld):
    """(step, robot, cell) of the first entry into a true obstacle, or None."""
    prev = trace.steps[0].cells if trace.steps else []
    for s in trace.steps[1:]:
        for r, (a, b) in enumerate(zip(prev, s.cells)):
            if a != b and world.obstacle[b[1], b[0]]:
                return s, r, b
        prev = s.cells
    return None


def _moves_until(trace: MissionTrace, step: int) -> int:
    """Cell moves made up to and including step ``step``."""
    n = 0
    for a, b in zip(trace.steps[:step], trace.steps[1 : step + 1]):
        n += sum(1 for c, d in zip(a.cells, b.cells) if c != d)
    return n


def _plan_time(trace: MissionTrace) -> float:
    return float(sum((r.solve_time_s or 0.0) + (r.build_time_s or 0.0) for r in trace.replans))


# ----------------------------------------------------------------------------- open loop


@dataclass
class NominalRun:
    """The open-loop execution (the same in every world) and its predictions."""

    scenario: Any
    trace: MissionTrace
    predicted_goal: float
    predicted_free: float
    wall_s: float
    mission: _Mission = field(repr=False)

    @property
    def predicted_success(self) -> float:
        return self.predicted_goal * self.predicted_free


def _quiet(scenario):
    """The scenario without events or scheduled replans (nothing new is ever learnt)."""
    ex = dataclasses.replace(scenario.execution, replan_every_cells=None, replan_period_s=None)
    return dataclasses.replace(scenario, events=[], execution=ex)


def nominal_run(scenario, *, mode: Mode | None = None) -> NominalRun:
    """Plan and execute the mission once on the scenario's probabilities."""
    from rmpp.executor import run_cells

    t0 = time.perf_counter()
    trace = run_cells(_quiet(scenario), mode=mode)
    wall = time.perf_counter() - t0
    # one plan per stage (the one each stage started with)
    first: dict[int, Any] = {}
    for rec in trace.replans:
        if rec.stage not in first and rec.status in ("optimal", "feasible"):
            first[rec.stage] = rec
    if first and all(r.success_probability is not None for r in first.values()):
        pg = math.prod(r.success_probability for r in first.values())
        pf = math.prod(r.obstacle_free_probability or 0.0 for r in first.values())
    else:
        pg, pf = 0.0, 0.0
    if not trace.success:
        pg = 0.0  # the open-loop run cannot succeed anywhere (no plan, or it failed)
    return NominalRun(scenario, trace, float(pg), float(pf), wall, _Mission(scenario))


def open_loop(nominal: NominalRun, world: TrueWorld) -> RunRow:
    """The open-loop run of ``nominal`` judged in ``world``."""
    t0 = time.perf_counter()
    tr = nominal.trace
    row = RunRow(
        scenario=nominal.scenario.name,
        loop="open",
        world=world.index,
        seed=world.seed,
        success=False,
        outcome="failure",
        reason="",
        predicted_success=nominal.predicted_success,
        predicted_goal=nominal.predicted_goal,
        predicted_free=nominal.predicted_free,
        moves=tr.moves,
        makespan_s=tr.makespan_s,
        replans=len(tr.replans),
        plan_time_s=_plan_time(tr),
    )
    if not tr.success:
        row.reason = f"no open-loop plan: {tr.reason}"
        row.wall_s = nominal.wall_s
        return row
    hit = _first_obstacle(tr, world)
    if hit is not None:
        step, r, cell = hit
        row.path_free = False
        row.reason = (
            f"robot {r} drove into an obstacle at cell {cell} (step {step.step}, "
            f"t = {step.time_s:.1f} s): the run stops there"
        )
        row.moves = _moves_until(tr, step.step)  # the last one into the obstacle
        row.makespan_s = step.time_s
    else:
        row.path_free = True
        row.goal_holds = nominal.mission.holds(world, tr.team_stage_cells())
        row.success = bool(row.goal_holds)
        row.outcome = "success" if row.success else "failure"
        row.reason = (
            "mission holds in the true world"
            if row.success
            else "the goal does not hold in the true world at the planned final cells"
        )
    row.wall_s = time.perf_counter() - t0
    return row


# ----------------------------------------------------------------------------- closed loop


class PlanMemo:
    """Plans of knowledge states already met, shared by the worlds of one evaluation.

    The planner is deterministic: the same environment, cells, goal, avoided and
    pinned cells and parameters give the same plan.  Worlds share most of their
    knowledge states (every world starts alike and the early discoveries have few
    outcomes), so closed-loop runs over many worlds replan far less than once per
    discovery.  Boolean stages only (LTL stages plan through :mod:`rmpp.ltl`).
    """

    def __init__(self, size: int = 512):
        self.size = size
        self._plans: OrderedDict = OrderedDict()
        self.hits = 0
        self.misses = 0

    def get(self, rt, goal, avoid, pinned, plan):
        env = rt.env
        key = (
            hash(env.zone_prob.tobytes()),
            hash(env.obstacle_prob.tobytes()),
            tuple(rt.cells),
            str(goal),
            tuple(sorted(avoid)),
            tuple(sorted(pinned)),
            rt.params,
            rt.backend,
        )
        got = self._plans.get(key)
        if got is not None:
            self.hits += 1
            self._plans.move_to_end(key)
            return got
        self.misses += 1
        got = plan(goal, avoid, pinned)
        self._plans[key] = got
        if len(self._plans) > self.size:
            self._plans.popitem(last=False)
        return got


def sensor_seed(world: TrueWorld) -> int:
    """The seed of the sensor reports' stream in ``world`` (its own, apart from the draw)."""
    return int(np.random.SeedSequence([world.seed, world.index, 1]).generate_state(1)[0])


class SensingRuntime(MissionRuntime):
    """A :class:`MissionRuntime` whose robots sense ``world`` at every recorded step.

    Sensing happens as the step is recorded (:meth:`MissionRuntime.on_step`),
    before the runtime settles (replans, stage ends), so what a robot learns on
    arriving is used by the decision that follows, e.g. a robot that reaches its
    final cell and finds it outside the zone makes the mission replan instead of
    ending.

    Parameters
    ----------
    sensor:
        The sensor model; default the scenario's, else the perfect one.
    rng:
        The reports' stream; default seeded by :func:`sensor_seed` of ``world``.
    """

    def __init__(
        self,
        scenario,
        world: TrueWorld,
        *,
        plans: PlanMemo | None = None,
        sensor: SensorModel | None = None,
        rng: np.random.Generator | None = None,
        **kw,
    ):
        super().__init__(scenario, **kw)
        self.world = world
        self.known = scenario.environment.copy()  # the posterior (applied or buffered)
        self.sensor = sensor or getattr(scenario, "sensor", None) or PERFECT
        self.rng = rng if rng is not None else make_rng(sensor_seed(world))
        self.observations = 0
        self.looked = np.zeros(self.known.zone_prob.shape, dtype=bool)  # zone looks made
        self.instant_updates = 0
        self.change_updates = 0
        self.plans = plans

    def plan_goal(self, goal, avoid, pinned):
        """The plan, from :attr:`plans` when this knowledge state was met before."""
        if self.plans is None:
            return super().plan_goal(goal, avoid, pinned)
        return self.plans.get(self, goal, avoid, pinned, super().plan_goal)

    def on_step(self, now_s) -> None:
        """Look from the cells the team holds now; give the changed posteriors to :meth:`update`."""
        seen = look(self.known, self.world, self.team_cells(), self.sensor, self.rng)
        self.observations += len(seen.observations)
        for o in seen.observations:
            if o.zone is not None:
                self.looked[o.cell[1], o.cell[0], o.zone] = True
        if seen.update is not None:
            before = self.known
            self.known = before.apply(seen.update)
            goal = self.stages[self.stage].goal if self.stage < len(self.stages) else None
            raised = seen.obstacles_raised
            kind = discovery_kind(raised, before, self.known, self.remaining_paths(), goal)
            kind = self.update(seen.update, now_s, label=seen.label, kind=kind)
            if kind == "instant":
                self.instant_updates += 1
            else:
                self.change_updates += 1


def posterior_counts(
    posterior: np.ndarray, truth: np.ndarray, mask: np.ndarray, bins: int = CALIBRATION_BINS
) -> tuple[list[int], list[int], list[float]]:
    """Per posterior bin: the masked properties in it, how many hold, their posteriors' sum.

    Bin ``j`` is ``[j / bins, (j + 1) / bins)``; the last one includes 1.  Summed over
    runs, ``k / n`` per bin is the reliability diagram's observed fraction and
    ``sum / n`` its mean posterior (:func:`rmpp.evaluation.plots.plot_posterior_reliability`).
    """
    p = np.asarray(posterior, dtype=float)[mask]
    t = np.asarray(truth, dtype=bool)[mask]
    j = np.minimum((p * bins).astype(int), bins - 1)
    n = np.bincount(j, minlength=bins)
    k = np.bincount(j, weights=t.astype(float), minlength=bins)
    m = np.bincount(j, weights=p, minlength=bins)
    return [int(v) for v in n], [int(v) for v in k], [round(float(v), 6) for v in m]


def closed_loop(
    scenario,
    world: TrueWorld,
    nominal: NominalRun,
    *,
    mode: Mode | None = None,
    plans: PlanMemo | None = None,
    sensor: SensorModel | None = None,
    faults: Sequence = (),
    stall_time_s="scenario",
    with_trace: bool = False,
):
    """Run the mission in ``world`` with discovery and replanning.

    ``plans``: a :class:`PlanMemo` shared by the runs of one evaluation (optional);
    ``sensor``: the sensor model (default the scenario's, else the perfect one).
    ``faults``, ``stall_time_s``: robots that stop and how long until they are noticed
    (:func:`rmpp.executor.drive`; :mod:`rmpp.evaluation.faults`).  Returns the
    :class:`RunRow`, or ``(row, trace)`` with ``with_trace``.
    """
    from rmpp.errors import ModelTooLarge
    from rmpp.executor import drive

    t0 = time.perf_counter()
    sc = dataclasses.replace(scenario, events=[])
    rt = SensingRuntime(sc, world, mode=mode, plans=plans, sensor=sensor)
    try:
        drive(rt, faults=faults, stall_time_s=stall_time_s)
    except ModelTooLarge as exc:  # one world's replan, not the evaluation, is refused
        refused = _refused_row(scenario, world, nominal, rt, exc, time.perf_counter() - t0)
        return (refused, rt.trace) if with_trace else refused
    tr = rt.trace
    row = _closed_row(scenario, world, nominal, rt, outcome="failure", reason=tr.reason)
    row.makespan_s = tr.makespan_s
    row.observations = rt.observations
    counts = posterior_counts(rt.known.zone_prob, world.zone, rt.looked)
    row.posterior_counts = json.dumps(list(counts))
    hit = _first_obstacle(tr, world)
    row.path_free = hit is None
    if hit is not None:
        step, r, cell = hit
        row.reason = f"robot {r} drove into an obstacle at cell {cell} (step {step.step})"
    elif tr.success:
        row.goal_holds = nominal.mission.holds(world, tr.team_stage_cells())
        row.success = bool(row.goal_holds)
        if not row.success:
            row.reason = "the runtime completed the mission but the goal fails in the true world"
    row.outcome = "success" if row.success else "failure"
    row.wall_s = time.perf_counter() - t0
    return (row, tr) if with_trace else row


def _closed_row(scenario, world, nominal, rt, *, outcome: str, reason: str) -> RunRow:
    """A closed-loop row of ``rt``'s run in ``world``, not yet judged (success False)."""
    tr = rt.trace
    return RunRow(
        scenario=scenario.name,
        loop="closed",
        world=world.index,
        seed=world.seed,
        success=False,
        outcome=outcome,
        reason=reason,
        predicted_success=nominal.predicted_success,
        predicted_goal=nominal.predicted_goal,
        predicted_free=nominal.predicted_free,
        moves=tr.moves,
        replans=len(tr.replans),
        instant_updates=rt.instant_updates,
        change_updates=rt.change_updates,
        plan_time_s=_plan_time(tr),
    )


def _refused_row(scenario, world, nominal, rt, exc, wall_s: float) -> RunRow:
    """The row of a closed-loop run whose replan needed a model too large to build."""
    why = f"a replan after {len(rt.trace.replans)} plan(s) was refused: {exc}"
    row = _closed_row(scenario, world, nominal, rt, outcome="error", reason=why)
    row.wall_s = wall_s
    return row
