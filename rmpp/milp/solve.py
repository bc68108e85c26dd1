"""One entry point over the backends: congestion strategy and the result record."""

from __future__ import annotations

import numpy as np

from rmpp.errors import PlanningError
from rmpp.milp.model import MilpModel
from rmpp.milp.result import MilpResult
from rmpp.petri import RMPN

__all__ = ["resolve_backend", "solve_model"]


def resolve_backend(backend: str) -> str:
    """``"auto"`` -> ``"highs"`` when highspy imports, else ``"scipy"``."""
    from rmpp.milp import highs_backend

    if backend == "auto":
        return "highs" if highs_backend.available() else "scipy"
    if backend == "highs":
        if not highs_backend.available():
            raise PlanningError("backend 'highs' requested but highspy is not installed")
        return "highs"
    if backend == "scipy":
        return "scipy"
    raise PlanningError(f"unknown MILP backend {backend!r} (use 'auto', 'highs' or 'scipy')")


def _raw(model: MilpModel, backend: str, time_limit_s: float, mip_gap: float):
    if backend == "highs":
        from rmpp.milp.highs_backend import solve_raw
    else:
        from rmpp.milp.scipy_backend import solve_raw
    return solve_raw(model, time_limit_s, mip_gap)


def solve_model(
    model: MilpModel,
    net: RMPN,
    *,
    backend: str = "auto",
    time_limit_s: float = 60.0,
    mip_gap: float = 1e-6,
) -> MilpResult:
    """Solve a built model and decode the solution.

    With ``model.congestion == "lexicographic"`` the model is solved with
    ``b = 1`` first (collision-free plans, and a pure unit-capacity flow);
    only when that is infeasible is ``b`` freed with cost ``lambda_b``.
    ``"weighted"`` solves once with ``b`` in ``[1, N_r]`` and cost
    ``lambda_b`` (thesis A.20).

    Returns
    -------
    MilpResult
        Never raises for infeasible or time-limited problems.
    """
    name = resolve_backend(backend)
    base = MilpResult(status="infeasible", build_time_s=model.build_time_s, backend=name)
    if model.precheck is not None:
        base.reason = model.precheck
        return base
    if model.congestion == "weighted":
        stages = [(model.with_b(1, model.b_max, model.lambda_b), "b free (weighted cost)")]
    else:
        stages = [
            (model.with_b(1, 1, 0.0), "b = 1 (no cell entered twice)"),
            (model.with_b(1, model.b_max, model.lambda_b), "b = 1 infeasible; b free"),
        ]
    total = 0.0
    status, z, obj, gap, note = "infeasible", None, float("nan"), float("nan"), ""
    for mdl, stage_note in stages:
        status, z, obj, gap, dt = _raw(mdl, name, max(time_limit_s - total, 1e-3), mip_gap)
        total += dt
        note = stage_note
        if status != "infeasible":
            break
    res = MilpResult(
        status=status,
        objective=obj,
        solve_time_s=total,
        build_time_s=model.build_time_s,
        backend=name,
        mip_gap=gap,
    )
    if z is None:
        if status == "infeasible":
            res.reason = (
                f"no final placement of the {model.n_robots} robot(s) that they can reach "
                "(avoiding cells above tau_obs and forbidden cells) satisfies the goal "
                "with the activation threshold tau"
            )
        elif status == "time_limit":
            res.reason = f"no solution found within the time limit of {time_limit_s:g} s"
        else:
            res.reason = "the solver failed"
        return res
    sig = np.rint(z[: model.kept.size]).astype(np.int64)
    sigma = np.zeros(net.n_transitions, dtype=np.int64)
    sigma[model.kept] = sig
    res.sigma = sigma
    res.m = net.fire(sigma)
    res.b = int(round(z[model.b_col]))
    res.x = {v: int(round(z[j])) for v, j in model.x_cols.items() if not v.startswith("_")}
    res.x.update({v: int(val) for v, val in model.units.items()})
    res.reason = note + ("" if status == "optimal" else "; time limit reached, best found")
    return res
