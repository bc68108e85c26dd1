"""The independent check of an executed mission (docs/method.md section 7).

Every executed trace is checked here, not by the translator: LTL missions by the
trace checker (:func:`rmpp.ltl.trace.check_trace`) on the stage trace and, for
formulas without ``X``, on the step trace; a Boolean goal on the final
observation.  The runtime (for its own verdict), the Robotarium driver and
``rmpp plan`` all use it, so the three never disagree.

Kinds of run (docs/method.md section 7):

* ``"strict"``: the formula holds on the whole step trace ``u_0 u_1 ... u_T``;
* ``"positioned"``: it holds on the step trace from the end of stage 1 on
  (robots that had to be put in place first);
* ``"failed"``: neither (or the stage trace fails, or the runtime stopped the
  mission), and also a positioned run whose start allowed a strict one
  (``trace.strict_required``: the start observation satisfies the automaton's
  initial self-loop guard; the one fact this check takes from the runtime,
  because it is a property of the automaton, not of the trace).

Formulas with ``X`` are judged on the stage trace alone, which starts at the end
of stage 1, so a run that holds there is ``"positioned"``.  A Boolean goal is
about the final marking only; a run whose final observation meets it is
``"strict"`` (the goal asks nothing of the way there).

The step trace as checked is the observation after every step, with each stage's
end observation put in where an event changed the environment after that stage's
last step (so the final observation, which stays forever, is the one the last
stage ended with).
"""

from __future__ import annotations

__all__ = ["RUN_KINDS", "MissionChecks", "check_mission", "judge", "run_kind", "verify_trace"]

RUN_KINDS = ("strict", "positioned", "failed")

#: What :func:`verify_trace` returns: each check's verdict (None: not applicable),
#: and under ``"kind"`` the kind of run, one of :data:`RUN_KINDS`.
MissionChecks = dict[str, bool | str | None]


def _zone_map(env) -> dict[str, str]:
    zones = {name: letter for name, letter in zip(env.zone_names, env.zone_letters)}
    zones.update({letter: letter for letter in env.zone_letters})
    return zones


def _step_words(trace) -> tuple[list[frozenset[str]], list[frozenset[str]] | None]:
    """The step trace from the start, and from the end of stage 1 (None: it never ended)."""
    steps = [frozenset(o) for o in trace.step_trace()]
    stages = [s for s in getattr(trace, "stages", ()) if s.observation is not None]
    ends = {s.end_step: frozenset(s.observation) for s in stages}
    first_end = stages[0].end_step if stages and stages[0].stage == 1 else None
    word: list[frozenset[str]] = []
    cut = None
    for i, o in enumerate(steps):
        word.append(o)
        end = ends.get(i)
        if end is not None and end != o:
            word.append(end)  # an event changed what the robots' cells show
        if i == first_end:
            cut = len(word) - 1  # the stage-1 observation starts the positioned trace
    positioned = word[cut:] if cut is not None else None
    return word, positioned


def check_mission(scenario, trace) -> dict[str, bool | None]:
    """Check an executed mission with an independent checker (docs/method.md section 7).

    Returns ``{"stage_trace": bool, "step_trace": bool | None, "positioned": bool |
    None}``: the stage trace; for X-free LTL formulas the whole step trace (a
    strict run) and the step trace from the end of stage 1 on (a positioned one;
    None when stage 1 never ended), None otherwise.  A Boolean goal is about the
    final marking only: it is parsed as a Boolean goal (letters are
    case-insensitive there, whereas the LTL parser reads upper-case ``F G X U R``
    as operators) and evaluated on the final observation.
    """
    zones = _zone_map(scenario.environment)
    word, positioned = _step_words(trace)
    if scenario.mission.kind == "boolean":
        from rmpp.boolean import parse_boolean
        from rmpp.logic import evaluate

        goal = parse_boolean(scenario.mission.formula, zones)
        final = word[-1] if word else frozenset()
        return {"stage_trace": bool(evaluate(goal, final)), "step_trace": None, "positioned": None}

    from rmpp.ltl.ast import has_next
    from rmpp.ltl.parser import parse_ltl
    from rmpp.ltl.trace import check_trace

    formula = parse_ltl(scenario.mission.formula, zones)
    stage = [frozenset(o) for o in trace.stage_trace()]
    out: dict[str, bool | None] = {
        "stage_trace": bool(stage) and bool(check_trace(formula, stage)),
        "step_trace": None,
        "positioned": None,
    }
    if not has_next(formula) and word:
        out["step_trace"] = bool(check_trace(formula, word))
        # None when stage 1 never ended (nothing to start the positioned trace from)
        out["positioned"] = None if not positioned else bool(check_trace(formula, positioned))
    return out


def run_kind(scenario, trace, checks: dict[str, bool | None]) -> tuple[str, str]:
    """The kind of run the checks show, and why it failed (``""`` when it did not).

    Parameters
    ----------
    scenario, trace:
        The mission and its :class:`~rmpp.runtime.MissionTrace` (``strict_required``
        is read from it).
    checks:
        :func:`check_mission` of them.
    """
    if not checks.get("stage_trace"):
        return "failed", "the stage trace does not satisfy the formula"
    if scenario.mission.kind == "boolean":
        return "strict", ""
    if checks.get("step_trace") is None:  # a formula with X: the stage trace decides
        return "positioned", ""
    if checks["step_trace"]:
        return "strict", ""
    if not checks.get("positioned"):
        return "failed", "the step trace does not satisfy the formula, even from the end of stage 1"
    if getattr(trace, "strict_required", None):
        return "failed", (
            "the run is only positioned (the formula holds from the end of stage 1 on) "
            "where the start observation allowed a strict one"
        )
    return "positioned", ""


def judge(scenario, trace) -> tuple[str, dict[str, bool | None], str]:
    """``(kind, checks, why)`` of an executed mission: :func:`check_mission` and
    :func:`run_kind` together (``why`` is ``""`` unless the kind is ``"failed"``)."""
    checks = check_mission(scenario, trace)
    kind, why = run_kind(scenario, trace, checks)
    return kind, checks, why


def verify_trace(scenario, trace) -> tuple[MissionChecks, str | None]:
    """:func:`check_mission` of any executed trace, never raising: a failed check fails.

    Used after a Robotarium run and by ``rmpp plan`` (cell-level traces).

    After a Robotarium run the robots have already driven the mission; an exception
    here would lose the log and (in a script) skip the end-of-script report,
    which a testbed run must always reach.  Returns the checks (with ``"kind"``:
    the :func:`run_kind`, ``"failed"`` also when the runtime stopped the mission)
    and the error's description (None when the check ran).
    """
    if not trace.steps:
        return {"stage_trace": False, "kind": "failed"}, None
    try:
        kind, checks, _ = judge(scenario, trace)
    except Exception as exc:  # noqa: BLE001 - reported in the result, never swallowed silently
        return (
            {"stage_trace": False, "kind": "failed"},
            f"mission check failed: {type(exc).__name__}: {exc}",
        )
    out: MissionChecks = dict(checks)
    out["strict_required"] = getattr(trace, "strict_required", None)
    out["kind"] = kind if trace.success else "failed"
    return out, None
