"""``rmpp evaluate``: one scenario over many sampled worlds, open and closed loop.

:func:`evaluate_scenario` draws the worlds, runs both loops in each and returns
the rows; :func:`loop_summary` turns rows into predicted-vs-observed lines with a
binomial interval; :func:`write_table` writes the per-world table (CSV).
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from rmpp.evaluation.faults import FAULT_LOOPS, FaultModel, draw_stops, fault_loop
from rmpp.evaluation.loops import PlanMemo, RunRow, closed_loop, nominal_run, open_loop
from rmpp.evaluation.stats import Interval, binomial_interval
from rmpp.evaluation.worlds import sample_world
from rmpp.runtime import Mode

__all__ = [
    "Evaluation",
    "LoopSummary",
    "evaluate_scenario",
    "loop_summary",
    "write_table",
    "format_summary",
]

LOOPS = ("open", "closed")


@dataclass
class LoopSummary:
    """Predicted vs observed success of one loop over the worlds."""

    loop: str
    predicted: float  # mean predicted P(success) over the rows
    observed: Interval

    @property
    def agrees(self) -> bool:
        return self.observed.contains(self.predicted)


@dataclass
class Evaluation:
    scenario: str
    seed: int
    rows: list[RunRow]

    def summaries(self, level: float = 0.95) -> list[LoopSummary]:
        return [
            loop_summary(self.rows, loop, level)
            for loop in LOOPS + FAULT_LOOPS
            if any(r.loop == loop for r in self.rows)
        ]


def evaluate_scenario(
    scenario,
    n_worlds: int,
    *,
    seed: int | None = None,
    loops: Sequence[str] = LOOPS,
    mode: Mode | None = None,
    first_world: int = 0,
    faults: FaultModel | None = None,
) -> Evaluation:
    """Run ``scenario``'s mission in ``n_worlds`` true worlds.

    Parameters
    ----------
    n_worlds:
        Number of worlds (>= 1), ``first_world .. first_world + n_worlds - 1``.
    seed:
        World seed; default ``scenario.seed``.
    loops:
        Any of ``"open"``, ``"closed"``.
    mode:
        Supervisor mode; default the scenario's ``execution.supervisor``.
    faults:
        Robots that stop (:class:`rmpp.evaluation.faults.FaultModel`): adds the
        ``"faults"`` loop (closed loop, failures detected and recovered) and the
        ``"faults-off"`` loop (the same stops, no detection) in every world.

    Examples
    --------
    The corridor of :func:`rmpp.scenario.scenario_from_dict`'s example: the plan
    crosses the cell that is an obstacle with probability 0.2, so it succeeds with
    probability 0.9 x 0.8 = 0.72; the observed rate over 500 worlds:

    >>> from rmpp.scenario import scenario_from_dict
    >>> s = scenario_from_dict({
    ...     "name": "line",
    ...     "robots": [[0, 0]],
    ...     "grid": {"width": 4, "height": 1, "obstacle_rows": [[2, 0, 0.2]]},
    ...     "zones": {"rows": [[3, 0, "b", 0.9]]},
    ...     "mission": {"formula": "b"},
    ... })
    >>> ev = evaluate_scenario(s, 500, seed=0, loops=("open",))
    >>> summary = loop_summary(ev.rows, "open")
    >>> round(summary.predicted, 3), summary.observed.k, summary.observed.n
    (0.72, 361, 500)
    >>> summary.observed.contains(0.72)
    True
    """
    if n_worlds < 1:
        raise ValueError(f"n_worlds must be >= 1, got {n_worlds}")
    bad = set(loops) - set(LOOPS)
    if bad:
        raise ValueError(f"unknown loop(s) {sorted(bad)}; use 'open' and/or 'closed'")
    seed = scenario.seed if seed is None else int(seed)
    nominal = nominal_run(scenario, mode=mode)
    plans = PlanMemo()
    rows: list[RunRow] = []
    for i in range(first_world, first_world + n_worlds):
        world = sample_world(scenario.environment, seed, i, known_free=scenario.robots)
        if "open" in loops:
            rows.append(open_loop(nominal, world))
        if "closed" in loops:
            rows.append(closed_loop(scenario, world, nominal, mode=mode, plans=plans))
        if faults is not None:
            horizon = nominal.trace.makespan_s or 0.0
            stops = draw_stops(faults, scenario.n_robots, horizon, seed, i)
            for recovery in (True, False):
                rows.append(
                    fault_loop(
                        scenario, world, nominal, stops, recovery=recovery, mode=mode, plans=plans
                    )
                )
    return Evaluation(scenario.name, seed, rows)


def loop_summary(rows: Iterable, loop: str, level: float = 0.95) -> LoopSummary:
    """Mean predicted success and observed success rate (with interval) of one loop.

    ``rows`` are :class:`RunRow` objects or dicts with the same keys.
    """

    def get(r, k):
        return r[k] if isinstance(r, dict) else getattr(r, k)

    sel = [r for r in rows if get(r, "loop") == loop]
    k = sum(bool(get(r, "success")) for r in sel)
    pred = sum(float(get(r, "predicted_success")) for r in sel) / len(sel) if sel else float("nan")
    return LoopSummary(loop, pred, binomial_interval(k, len(sel), level))


def format_summary(ev: Evaluation, level: float = 0.95) -> list[str]:
    out = []
    for s in ev.summaries(level):
        if s.loop in FAULT_LOOPS:
            sel = [r for r in ev.rows if r.loop == s.loop]
            what = "recovery on " if s.loop == "faults" else "recovery off"
            out.append(
                f"  {s.loop:10s}: observed {s.observed} ({what}; {sum(r.stopped for r in sel)} "
                f"robot stop(s), {sum(r.failed for r in sel)} detected)"
            )
            continue
        tag = "within" if s.agrees else "OUTSIDE"
        out.append(
            f"  {s.loop:6s} loop: predicted P(success) {s.predicted:.3f}, observed {s.observed}"
            + (f"  [prediction {tag} the interval]" if s.loop == "open" else "")
        )
    return out


def write_table(rows: Sequence[RunRow], path: str | Path) -> Path:
    """Write the per-world rows as CSV (one row per world and loop)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    dicts = [r.to_dict() for r in rows]
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(dicts[0]) if dicts else ["scenario"])
        w.writeheader()
        w.writerows(dicts)
    return path
