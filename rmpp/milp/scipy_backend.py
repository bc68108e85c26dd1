"""Solving a :class:`~rmpp.milp.model.MilpModel` with ``scipy.optimize.milp``.

The fallback for the Robotarium server (scipy, no highspy); scipy's MILP is
HiGHS too, so both backends find the same optimum.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp

from rmpp.milp.model import MilpModel

__all__ = ["solve_raw"]


def solve_raw(model: MilpModel, time_limit_s: float, mip_gap: float):
    """Solve; returns ``(status, z, objective, gap, seconds)`` like the highs backend."""
    t0 = time.perf_counter()
    cons = [LinearConstraint(model.A, model.row_lo, model.row_hi)] if model.n_rows else []
    res = milp(
        model.c,
        integrality=model.integrality.astype(int),
        bounds=Bounds(model.col_lo, model.col_hi),
        constraints=cons,
        options={"time_limit": float(time_limit_s), "mip_rel_gap": float(mip_gap), "disp": False},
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
