"""Solving a :class:`~rmpp.milp.model.MilpModel` with ``scipy.optimize``.

The fallback for the Robotarium server (scipy, no highspy); ``milp`` and
``linprog(method="highs")`` are HiGHS too, so both backends find the same optimum.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from scipy.optimize import Bounds, LinearConstraint, linprog, milp

from rmpp.milp.model import MilpModel

__all__ = ["solve_raw", "solve_lp"]


def solve_raw(
    model: MilpModel,
    time_limit_s: float,
    mip_gap: float,
    presolve: bool = True,
    start: np.ndarray | None = None,
):
    """Solve the MILP; returns ``(status, z, objective, gap, seconds)`` (``presolve``: HiGHS's).

    ``start`` (a feasible solution) is not used: ``scipy.optimize.milp`` takes none.
    """
    t0 = time.perf_counter()
    cons = [LinearConstraint(model.A, model.row_lo, model.row_hi)] if model.n_rows else []
    res = milp(
        model.c,
        integrality=model.integrality.astype(int),
        bounds=Bounds(model.col_lo, model.col_hi),
        constraints=cons,
        options={
            "time_limit": float(time_limit_s),
            "mip_rel_gap": float(mip_gap),
            "disp": False,
            "presolve": bool(presolve),
        },
    )
    elapsed = time.perf_counter() - t0
    z = None if res.x is None else np.asarray(res.x)
    obj = float(res.fun) if res.x is not None else float("nan")
    gap = float(getattr(res, "mip_gap", np.nan) or 0.0) if res.x is not None else float("nan")
    if res.status == 0:
        status = "optimal"
    elif res.status == 2:
        status = "infeasible"
    elif res.status == 1:
        status = "feasible" if z is not None else "time_limit"
    else:
        status = "error"
    return status, z, obj, gap, elapsed


def solve_lp(model: MilpModel, time_limit_s: float):
    """Solve the LP relaxation; returns ``(status, z, objective, reduced_costs, seconds)``.

    ``linprog`` takes ``A_ub x <= b_ub`` and ``A_eq x = b_eq``: ranged rows are
    split into their finite sides.
    """
    t0 = time.perf_counter()
    A, lo, hi = model.A, model.row_lo, model.row_hi
    eq = np.isfinite(lo) & np.isfinite(hi) & (lo == hi)
    up = np.isfinite(hi) & ~eq
    dn = np.isfinite(lo) & ~eq
    A_ub = sp.vstack([A[up], -A[dn]]).tocsr()
    b_ub = np.concatenate([hi[up], -lo[dn]])
    bounds = np.column_stack([model.col_lo, model.col_hi])
    res = linprog(
        model.c,
        A_ub=A_ub if A_ub.shape[0] else None,
        b_ub=b_ub if A_ub.shape[0] else None,
        A_eq=A[eq] if eq.any() else None,
        b_eq=lo[eq] if eq.any() else None,
        bounds=bounds,
        method="highs",
        options={"time_limit": float(time_limit_s)},
    )
    elapsed = time.perf_counter() - t0
    if res.status == 0:
        dj = np.asarray(res.lower.marginals) + np.asarray(res.upper.marginals)
        return "optimal", np.asarray(res.x), float(res.fun), dj, elapsed
    if res.status == 2:
        return "infeasible", None, float("nan"), None, elapsed
    if res.status == 1:
        return "time_limit", None, float("nan"), None, elapsed
    return "error", None, float("nan"), None, elapsed
