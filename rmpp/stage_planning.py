"""Planning the current stage of a running mission (method.md sections 4 to 6).

What a replan of :class:`rmpp.runtime.MissionRuntime` asks the planners, apart from
the bookkeeping around it:

* a Boolean mission: one planner call for its goal (the runtime's
  :meth:`~rmpp.runtime.MissionRuntime.plan_goal`, an extension point);
* an LTL mission: the current stage alone along the automaton path chosen earlier
  (:func:`rmpp.ltl.plan_stage`) while that path is still feasible
  (:func:`rmpp.ltl.feasible_stages`, re-checked only when the environment changed),
  else a new search from the stage's automaton state
  (:func:`rmpp.ltl.plan_ltl_mission`), which also decides whether the run must be
  strict (method.md section 7);
* then the planner's paths checked (one per robot, starting where the robots
  stand; a failed robot stays put), made safe for the supervisor by exchanging
  tails (:func:`rmpp.supervisor.repair_paths`) and, if a precedence cycle remains,
  planned once more with the robots of the cycle but one pinned.

:class:`StagePlanner` keeps the LTL path between replans and the planned final
cells of every stage; it reads the runtime's cells, team and environment and
replaces its ``stages`` when an LTL search picks another path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from rmpp.environment import Cell, Environment
from rmpp.errors import PlanningError
from rmpp.logic import Formula
from rmpp.mission_trace import StageSpec
from rmpp.supervisor import repair_paths, validate_paths

if TYPE_CHECKING:
    from rmpp.ltl import Stage
    from rmpp.runtime import MissionRuntime

__all__ = ["NoPlan", "SafePaths", "StagePlanner"]


@dataclass(frozen=True)
class NoPlan:
    """A stage that could not be planned (the planner's Plan for the same case)."""

    status: str
    reason: str
    ok: bool = False
    paths: tuple = ()


@dataclass(frozen=True)
class SafePaths:
    """The paths a replan installs, or why it cannot.

    Attributes
    ----------
    result:
        The plan the paths come from (the second one when pinning replaced the first).
    paths:
        One path per robot, repaired (:func:`rmpp.supervisor.repair_paths`).
    safe:
        Whether the supervisor can run them (False: ``cycle`` could not be repaired).
    cycle:
        The precedence cycle left when not ``safe``.
    repaired:
        Whether the installed paths differ from the planner's.
    replaced:
        ``(first plan, its paths)`` when those were unsafe and the plan with the
        cycle's robots pinned replaced them (the runtime records both), else None.
    """

    result: Any
    paths: list[list[Cell]]
    safe: bool
    cycle: tuple[int, ...] = ()
    repaired: bool = False
    replaced: tuple[Any, list[list[Cell]]] | None = None


class StagePlanner:
    """Plans the runtime's current stage; see the module docstring.

    Parameters
    ----------
    rt:
        The runtime it plans for.
    """

    def __init__(self, rt: MissionRuntime):
        self.rt = rt
        self.ltl_stages: list[Stage] = []  # one per entry of rt.stages
        self.ltl_env: Environment | None = None  # the env ltl_stages were checked in
        self.finals: dict[int, list[Cell]] = {}  # stage index -> planned final cells

    def planned_finals(self) -> list[tuple[Formula, list[Cell]]]:
        """(goal, planned final cells) of the current and every later planned stage."""
        rt = self.rt
        out = []
        for i in range(rt.stage, len(rt.stages)):
            # the stage's installed plan, else the search's plan of it (a stage that
            # just began; an evacuation under way keeps the plan it interrupted)
            cells = self.finals.get(i)
            if cells is None:
                break
            out.append((rt.stages[i].goal, cells))
        return out

    def plan_stage(self, keep_guard: bool | None):
        """Plan the current stage from the current cells: (plan, avoid, pinned).

        LTL: while the automaton path chosen earlier is still feasible in the
        current environment (:func:`rmpp.ltl.feasible_stages`; re-checked only
        when the environment has changed), only the current stage is planned
        (:func:`rmpp.ltl.plan_stage`: one or two MILPs, stay guard as
        ``avoid_cells`` / ``pinned_cells``).  At the start, when that path has
        become infeasible or the stage cannot be planned along it,
        :func:`rmpp.ltl.plan_ltl_mission` searches again from the automaton state
        the stage starts in, planning every remaining stage (and trying other
        automaton paths); the runtime keeps its first stage's plan and the new
        remaining stages.  ``keep_guard``: whether this stage keeps its stay guard
        (None: not decided yet).
        """
        rt = self.rt
        if rt.scenario.mission.kind == "boolean":
            return rt.plan_goal(rt.stages[rt.stage].goal, set(), set()), set(), set()
        from rmpp.errors import InfeasibleMission
        from rmpp.ltl import feasible_stages, plan_stage

        if self.ltl_stages:
            rest: list[Stage] | None  # None: the path is no longer feasible
            rest = self.ltl_stages[rt.stage :]
            if self.ltl_env is not rt.env:  # an event changed it: re-check the path
                rest = feasible_stages(
                    rest,
                    rt.env,
                    len(rt.active),
                    tau=rt.params.tau,
                    tau_obs=rt.params.tau_obs,
                )
                self.ltl_env = rt.env
            if rest is not None:
                try:
                    sp = plan_stage(
                        rt.env,
                        rt.team_cells(),
                        rest[0],
                        rt.params,
                        backend=rt.backend,
                        keep_guard=keep_guard,
                        transit=rt.mode == "async",
                    )
                except InfeasibleMission:
                    pass  # another automaton path may still work: search again
                else:
                    self.set_ltl_stages(rest)
                    return sp.plan, set(sp.avoid_cells), set(sp.pinned_cells)
        return self.plan_ltl_mission(keep_guard)

    def plan_ltl_mission(self, keep_guard: bool | None):
        """Search and plan every remaining stage (:func:`rmpp.ltl.plan_ltl_mission`):
        (plan of the current stage, avoid, pinned)."""
        from rmpp.errors import InfeasibleMission
        from rmpp.ltl import plan_ltl_mission

        rt = self.rt
        start_state = rt.stages[rt.stage].from_state if rt.stages else None
        self.ltl_env = rt.env
        try:
            mission = plan_ltl_mission(
                rt.env,
                rt.team_cells(),
                rt.scenario.mission.formula,
                rt.params,
                start_state=start_state,
                backend=rt.backend,
                keep_guard=keep_guard,
                transit=rt.mode == "async",
            )
        except InfeasibleMission as e:
            return NoPlan("infeasible", e.reason), set(), set()
        self.set_ltl_stages([sp.stage for sp in mission.stages])
        for i, sp in enumerate(mission.stages):
            self.finals[rt.stage + i] = list(sp.final_cells)
        if rt.trace.strict_required is None:
            rt.trace.strict_required = self.strict_required(mission.automaton, mission.formula)
        if not mission.stages:  # already in an accepting state: nothing to move
            return NoPlan("infeasible", "no stage to plan"), set(), set()
        first = mission.stages[0]
        return first.plan, set(first.avoid_cells), set(first.pinned_cells)

    def strict_required(self, automaton, formula) -> bool:
        """Whether the start observation satisfies the initial state's self-loop guard
        (X-free formulas): then the run must be strict (method.md section 7).  Stage 1
        keeps that guard while it moves (its stay guard), so the automaton stays in
        its initial state from the first observation on."""
        from rmpp.ltl.ast import has_next
        from rmpp.ltl.automaton import cube_holds

        if has_next(formula):
            return False
        loop = automaton.self_loop(automaton.initial)
        u0 = self.rt.trace.steps[0].observation
        return loop is not None and any(cube_holds(c, u0) for c in loop.cubes)

    def set_ltl_stages(self, rest) -> None:
        """The automaton stages from the current one on (rmpp.ltl.Stage objects)."""
        rt = self.rt
        self.ltl_stages = self.ltl_stages[: rt.stage] + list(rest)
        rt.stages = rt.stages[: rt.stage] + [
            StageSpec(st.goal, st.stay, "", st.from_state, st.to_state) for st in rest
        ]

    def checked_paths(self, result) -> list[list[Cell]]:
        """The planner's paths of the team, one per robot (a failed robot stays put)."""
        rt = self.rt
        paths = [[tuple(c) for c in p] for p in result.paths]
        if rt.failed and len(paths) == len(rt.active):
            planned = dict(zip(rt.active, paths))
            paths = [planned.get(r, [rt.cells[r]]) for r in range(rt.n)]
        if len(paths) != rt.n or any(p[0] != c for p, c in zip(paths, rt.cells)):
            raise PlanningError(
                f"planner returned {len(paths)} paths not starting at the robots' cells "
                f"{rt.cells}: {[p[:1] for p in paths]}"
            )
        try:
            validate_paths(paths)
        except ValueError as e:
            raise PlanningError(f"planner returned invalid paths: {e}") from e
        return paths

    def safe_paths(self, result, goal: Formula, avoid: set[Cell], pinned: set[Cell]) -> SafePaths:
        """Paths the supervisor can run from the successful plan ``result`` of ``goal``.

        Repaired by exchanging tails; if a precedence cycle remains, ``goal`` is
        planned once more (:meth:`MissionRuntime.plan_goal`) with every robot of the
        cycle but one pinned, and that plan is used when its repaired paths are safe.
        """
        rt = self.rt
        paths = self.checked_paths(result)
        rest, safety = repair_paths(paths)
        if safety.safe:
            return SafePaths(result, rest, True, repaired=rest != paths)
        keep = set(safety.cycle[1:])
        result2 = rt.plan_goal(goal, avoid, pinned | {rt.cells[r] for r in keep})
        if result2.ok:
            rest2, safety2 = repair_paths(self.checked_paths(result2))
            if safety2.safe:
                return SafePaths(result2, rest2, True, repaired=True, replaced=(result, paths))
        return SafePaths(result, rest, False, cycle=tuple(safety.cycle))
