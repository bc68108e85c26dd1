"""The result record every MILP backend returns."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

__all__ = ["MilpResult", "MilpStatus"]

MilpStatus = Literal["optimal", "feasible", "infeasible", "time_limit", "error", "incumbent"]


@dataclass
class MilpResult:
    """Outcome of one planning MILP.

    Attributes
    ----------
    status:
        ``"optimal"``; ``"feasible"`` (time limit reached with an incumbent);
        ``"infeasible"``; ``"time_limit"`` (no incumbent); ``"error"``;
        ``"incumbent"`` only when :func:`rmpp.milp.solve_model` was given a
        smaller region's plan and proved it optimal for this model (no
        solution of this model then: the caller keeps that plan).
    reason:
        Words for a user (why infeasible, which congestion level was used, ...).
    objective:
        Cost of the solution (``nan`` without one).
    sigma:
        ``(T,)`` firing count per RMPN transition (zeros for dropped ones), or None.
    m:
        ``(P,)`` final marking ``m0 + C sigma``, or None.
    x:
        Zone letter -> 0/1 activation chosen by the MILP (goal zones only).
    b:
        Largest number of entries into one cell (``None`` without a solution).
    solve_time_s, build_time_s:
        Wall-clock seconds in the solver(s) and in building the model.
    backend:
        ``"highs"`` or ``"scipy"``.
    mip_gap:
        Relative gap reported by the solver (``nan`` when unknown).
    lp_bound:
        Optimum of the LP relaxation at the chosen ``b`` (with
        ``lambda_b * b``, like ``objective``), a lower bound of ``objective`` (``nan`` when not
        solved); ``objective - lp_bound`` is the integrality gap that decides
        how much of the model the exact solve needs.
    milp_columns:
        Columns of the MILP whose solution was returned: 0 when the LP
        relaxation was integral, a few hundred when reduced-cost fixing
        proved the restriction optimal, all of them when it could not
        (-1 when unknown).
    lp_basis:
        Asked for (:func:`rmpp.milp.solve_model`'s ``keep_lp_basis``): a
        function returning the LP's optimal basis statuses ``(per column,
        per row)``; it keeps the LP's solver instance alive, so the planner
        drops it once its rounds are over.
    incumbent_milp:
        With status ``"incumbent"``: True when a MILP over the moves that could beat the
        smaller region's plan (each plan firing one leaving that region) found none,
        False when the LP bound alone proved it (:mod:`rmpp.milp.incumbent`).
    """

    status: MilpStatus
    reason: str = ""
    objective: float = float("nan")
    sigma: np.ndarray | None = None
    m: np.ndarray | None = None
    x: dict[str, int] = field(default_factory=dict)
    b: int | None = None
    solve_time_s: float = 0.0
    build_time_s: float = 0.0
    backend: str = ""
    mip_gap: float = float("nan")
    lp_bound: float = float("nan")
    milp_columns: int = -1
    lp_basis: Callable[[], tuple[np.ndarray, np.ndarray]] | None = field(
        default=None, repr=False, compare=False
    )
    incumbent_milp: bool = False

    @property
    def ok(self) -> bool:
        return self.status in ("optimal", "feasible")
