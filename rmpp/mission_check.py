"""The independent check of an executed mission (method.md section 7).

Every executed trace is checked here, not by the translator: LTL missions by the
trace checker (:func:`rmpp.ltl.trace.check_trace`) on the stage trace and, for
formulas without ``X``, on the step trace; a Boolean goal on the final
observation.  The Robotarium driver and ``rmpp plan`` both use it.
"""

from __future__ import annotations

__all__ = ["check_mission", "verify_trace"]


def _zone_map(env) -> dict[str, str]:
    zones = {name: letter for name, letter in zip(env.zone_names, env.zone_letters)}
    zones.update({letter: letter for letter in env.zone_letters})
    return zones


def check_mission(scenario, trace) -> dict[str, bool | None]:
    """Check an executed mission with an independent checker (method.md section 7).

    Returns ``{"stage_trace": bool, "step_trace": bool | None}``.  LTL missions
    are checked by the LTL trace checker on the stage trace and, for formulas
    without ``X``, on the step trace.  A Boolean goal is about the final marking
    only: it is parsed as a Boolean goal (letters are case-insensitive there,
    whereas the LTL parser reads upper-case ``F G X U R`` as operators) and
    evaluated on the final observation; ``step_trace`` is None then.
    """
    zones = _zone_map(scenario.environment)
    steps = [frozenset(o) for o in trace.step_trace()]
    if scenario.mission.kind == "boolean":
        from rmpp.boolean import parse_boolean
        from rmpp.logic import evaluate

        goal = parse_boolean(scenario.mission.formula, zones)
        final = steps[-1] if steps else frozenset()
        return {"stage_trace": bool(evaluate(goal, final)), "step_trace": None}

    from rmpp.ltl.ast import has_next
    from rmpp.ltl.parser import parse_ltl
    from rmpp.ltl.trace import check_trace

    formula = parse_ltl(scenario.mission.formula, zones)
    stage = [frozenset(o) for o in trace.stage_trace()]
    out: dict[str, bool | None] = {
        "stage_trace": bool(stage) and bool(check_trace(formula, stage)),
        "step_trace": None,
    }
    if not has_next(formula) and steps:
        out["step_trace"] = bool(check_trace(formula, steps))
    return out


def verify_trace(scenario, trace) -> tuple[dict[str, bool | None], str | None]:
    """:func:`check_mission` of any executed trace, never raising: a failed check fails.

    Used after a Robotarium run and by ``rmpp plan`` (cell-level traces).

    After a Robotarium run the robots have already driven the mission; an exception
    here would lose the log and (in a script) skip the end-of-script report,
    which a testbed run must always reach.  Returns the checks and the error's
    description (None when the check ran).
    """
    if not trace.steps:
        return {"stage_trace": False}, None
    try:
        return check_mission(scenario, trace), None
    except Exception as exc:  # noqa: BLE001 - reported in the result, never swallowed silently
        return {"stage_trace": False}, f"mission check failed: {type(exc).__name__}: {exc}"
