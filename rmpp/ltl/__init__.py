"""LTL missions: parser, Buchi translation, stage search, trace checker, stage loop.

``parse_ltl`` -> ``translate`` (Gastin-Oddoux) -> ``stage_goals`` (shortest
accepting path under the scenario's feasibility) -> ``plan_ltl_mission``
(one planner call per stage, stay guards as constraints) -> ``check_trace``
(independent evaluator under the stay-put semantics).

A replan mid-mission that keeps the automaton path re-checks it with
``feasible_stages`` and plans the current stage alone with ``plan_stage``
(``stay_constraints`` gives the stay guard's planner constraints).
"""

from rmpp.ltl.ast import LTL
from rmpp.ltl.automaton import BuchiAutomaton
from rmpp.ltl.observation import observe
from rmpp.ltl.parser import parse_ltl
from rmpp.ltl.search import Stage, feasible_stages, iter_stage_sequences, stage_goals
from rmpp.ltl.stages import (
    LtlMissionPlan,
    StagePlan,
    plan_ltl_mission,
    plan_stage,
    stay_constraints,
)
from rmpp.ltl.trace import check_trace
from rmpp.ltl.translate import translate

__all__ = [
    "LTL",
    "BuchiAutomaton",
    "LtlMissionPlan",
    "Stage",
    "StagePlan",
    "check_trace",
    "feasible_stages",
    "iter_stage_sequences",
    "observe",
    "parse_ltl",
    "plan_ltl_mission",
    "plan_stage",
    "stage_goals",
    "stay_constraints",
    "translate",
]
