"""LTL missions: parser, Buchi translation, stage search, trace checker, stage loop.

``parse_ltl`` -> ``translate`` (Gastin-Oddoux) -> ``stage_goals`` (shortest
accepting path under the scenario's feasibility) -> ``plan_ltl_mission``
(one planner call per stage, stay guards as constraints) -> ``check_trace``
(independent evaluator under the stay-put semantics).
"""

from rmpp.ltl.ast import LTL
from rmpp.ltl.automaton import BuchiAutomaton
from rmpp.ltl.parser import parse_ltl
from rmpp.ltl.search import Stage, iter_stage_sequences, stage_goals
from rmpp.ltl.stages import LtlMissionPlan, StagePlan, observe, plan_ltl_mission
from rmpp.ltl.trace import check_trace
from rmpp.ltl.translate import translate

__all__ = [
    "LTL",
    "BuchiAutomaton",
    "LtlMissionPlan",
    "Stage",
    "StagePlan",
    "check_trace",
    "iter_stage_sequences",
    "observe",
    "parse_ltl",
    "plan_ltl_mission",
    "stage_goals",
    "translate",
]
