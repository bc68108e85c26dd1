"""Solving a :class:`~rmpp.milp.model.MilpModel` with ``highspy`` (HiGHS).

``highspy`` is imported inside the functions: bundles run where it is absent.
The model is passed in one call (row-wise CSR arrays through ``passModel``),
never row by row from Python.
"""

from __future__ import annotations

import time

import numpy as np

from rmpp.milp.model import MilpModel

__all__ = ["available", "basis_statuses", "solve_raw", "solve_lp", "LpSession"]


def available() -> bool:
    """True when ``highspy`` can be imported."""
    try:
        import highspy  # noqa: F401
    except ImportError:
        return False
    return True


def _new_highs():
    """A silent HiGHS instance (no banner, no log).

    HiGHS prints its banner at the first call on an instance other than
    setting an option, so ``output_flag`` must be false before anything else
    (HiGHS issue #1702).  ``highspy.Highs.__init__`` itself makes such a call
    (it installs its Python callback handler), so with it the banner appears
    once per process whatever the options.  The core class ``Highs`` derives
    from, exported by highspy as ``_Highs`` (listed in its ``__all__``), has
    every method used here and no such call; the wrapper's extras
    (callbacks, the modelling layer) are not used.  Older highspy releases
    without ``_Highs`` fall back to ``Highs``, banner included.  Nothing is
    redirected: other threads' output is untouched.
    """
    import highspy

    cls = getattr(highspy, "_Highs", None) or highspy.Highs
    h = cls()
    h.setOptionValue("output_flag", False)
    return h


def _highs(model: MilpModel, time_limit_s: float, integer: bool):
    import highspy

    inf = highspy.kHighsInf
    h = _new_highs()
    h.setOptionValue("time_limit", float(time_limit_s))
    # No "threads" option: HiGHS keeps one process-wide scheduler, and asking
    # for a thread count other than the one it was first started with (e.g. by
    # cvxpy's HiGHS interface in the same process) makes run() fail.
    lp = highspy.HighsLp()
    lp.num_col_ = model.n_cols
    lp.num_row_ = model.n_rows
    lp.col_cost_ = model.c
    lp.col_lower_ = np.where(np.isinf(model.col_lo), -inf, model.col_lo)
    lp.col_upper_ = np.where(np.isinf(model.col_hi), inf, model.col_hi)
    lp.row_lower_ = np.where(np.isinf(model.row_lo), -inf, model.row_lo)
    lp.row_upper_ = np.where(np.isinf(model.row_hi), inf, model.row_hi)
    A = model.A
    lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
    lp.a_matrix_.start_ = A.indptr.astype(np.int32)
    lp.a_matrix_.index_ = A.indices.astype(np.int32)
    lp.a_matrix_.value_ = A.data.astype(float)
    lp.a_matrix_.num_col_ = model.n_cols
    lp.a_matrix_.num_row_ = model.n_rows
    if integer:
        kint, kcont = highspy.HighsVarType.kInteger, highspy.HighsVarType.kContinuous
        lp.integrality_ = [kint if v else kcont for v in model.integrality]
    h.passModel(lp)
    return h


def _status(h, has_sol: bool) -> str:
    import highspy

    S = highspy.HighsModelStatus
    st = h.getModelStatus()
    if st == S.kOptimal:
        return "optimal"
    if st in (S.kInfeasible, S.kUnboundedOrInfeasible):
        return "infeasible"
    if st in (S.kTimeLimit, S.kIterationLimit, S.kSolutionLimit, S.kInterrupt):
        return "feasible" if has_sol else "time_limit"
    return "error"


def solve_raw(
    model: MilpModel,
    time_limit_s: float,
    mip_gap: float,
    presolve: bool = True,
    start: np.ndarray | None = None,
):
    """Solve the MILP; returns ``(status, z, objective, gap, seconds)``.

    ``status`` is one of optimal / feasible / infeasible / time_limit / error.
    ``presolve=False`` skips HiGHS's presolve (the restricted models of
    :func:`rmpp.milp.solve._raw` are small flows where it costs more than it
    saves: measured 0.7 s instead of 1.7-2.7 s CPU on 1,581 columns), and
    with it the analytic centre HiGHS computes at the root (an interior-point
    solve racing the root simplex on the same two cores) and the
    feasibility-jump heuristic: on these models the root LP with a few cuts
    proves the optimum, and the two took 40 % of the time (7,121 columns of
    rnd-256: 1.3-1.7 s instead of 2.6-3.6 s).  Neither changes what is
    proved, only how the search gets there.
    ``start``: a feasible solution (``(n_cols,)``), HiGHS's first incumbent; a
    MILP whose root cuts prove the optimum then spends no time finding it (rnd-64,
    40 robots, 4,376 columns: 0.10 s instead of 0.06 s).  HiGHS checks it and
    ignores an infeasible one.
    """
    t0 = time.perf_counter()
    h = _highs(model, time_limit_s, integer=True)
    h.setOptionValue("mip_rel_gap", float(mip_gap))
    if not presolve:
        h.setOptionValue("presolve", "off")
        # options unknown to an older HiGHS return an error status and change nothing
        h.setOptionValue("mip_find_analytic_centre", False)
        h.setOptionValue("mip_heuristic_run_feasibility_jump", False)
    if start is not None:
        import highspy

        sol = highspy.HighsSolution()
        sol.col_value = np.where(model.integrality.astype(bool), np.rint(start), start).tolist()
        sol.value_valid = True
        h.setSolution(sol)
    h.run()
    info = h.getInfo()
    has_sol = info.primal_solution_status == 2  # kSolutionStatusFeasible
    z = np.asarray(h.getSolution().col_value) if has_sol else None
    obj = float(info.objective_function_value) if has_sol else float("nan")
    gap = float(getattr(info, "mip_gap", float("nan")))
    return _status(h, has_sol), z, obj, gap, time.perf_counter() - t0


def solve_lp(
    model: MilpModel,
    time_limit_s: float,
    *,
    start: tuple[np.ndarray, np.ndarray] | None = None,
    basis_out: list | None = None,
):
    """Solve the LP relaxation; returns ``(status, z, objective, reduced_costs, seconds)``.

    ``start``: HiGHS basis statuses ``(per column, per row)`` (small integers,
    :mod:`rmpp.milp.warm_start`) to start from, with the primal simplex: a
    basis carried over from a smaller model is primal feasible here.  A
    start HiGHS rejects is dropped (a cold solve, the same optimum).
    ``basis_out``: when given and the LP is optimal, receives a function
    returning the optimal basis's statuses ``(per column, per row)`` (int8
    arrays); read only when needed, since reading a basis costs ~1 us per
    entry.
    """
    t0 = time.perf_counter()
    h = _highs(model, time_limit_s, integer=False)
    # presolve costs more than it saves on these flow LPs (measured: 2-3x slower)
    h.setOptionValue("presolve", "off")
    if start is not None:
        start_from(h, start[0], start[1])
    out = _run_lp(h, t0)
    if basis_out is not None and out[0] == "optimal":
        basis_out.append(lambda: basis_statuses(h))
    return out


def start_from(h, col_status: np.ndarray, row_status: np.ndarray) -> bool:
    """Give the instance ``h`` a primal feasible start basis (HiGHS statuses per column
    and per row, small integers) and the primal simplex; False when HiGHS rejects it
    (the solve then starts cold: the same optimum)."""
    import highspy

    table = sorted(highspy.HighsBasisStatus.__members__.values(), key=int)
    basis = highspy.HighsBasis()
    basis.col_status = [table[v] for v in np.asarray(col_status).tolist()]
    basis.row_status = [table[v] for v in np.asarray(row_status).tolist()]
    basis.valid = True
    if h.setBasis(basis) != highspy.HighsStatus.kOk:
        return False
    h.setOptionValue("simplex_strategy", 4)  # primal: the start is primal feasible
    return True


def basis_statuses(h) -> tuple[np.ndarray, np.ndarray]:
    """The instance's basis statuses, ``(per column, per row)`` as int8 arrays."""
    basis = h.getBasis()
    return (
        np.fromiter(map(int, basis.col_status), dtype=np.int8),
        np.fromiter(map(int, basis.row_status), dtype=np.int8),
    )


def _run_lp(h, t0: float):
    """Run an LP instance; ``(status, z, objective, reduced_costs, seconds since t0)``."""
    h.run()
    info = h.getInfo()
    has_sol = info.primal_solution_status == 2  # kSolutionStatusFeasible
    sol = h.getSolution()
    z = np.asarray(sol.col_value) if has_sol else None
    dj = np.asarray(sol.col_dual) if has_sol and info.dual_solution_status == 2 else None
    obj = float(info.objective_function_value) if has_sol else float("nan")
    return _status(h, has_sol), z, obj, dj, time.perf_counter() - t0


class LpSession:
    """One LP relaxation re-solved under changed column bounds, warm-started.

    The planner solves the same LP once per prime implicant with a few binary
    columns fixed (:func:`rmpp.milp.solve._split`); after a bound change the
    dual simplex restarts from the previous optimal basis instead of from
    scratch.  ``solve`` returns what :func:`solve_lp` returns.
    """

    def __init__(self, model: MilpModel, time_limit_s: float):
        self._h = _highs(model, time_limit_s, integer=False)
        self._h.setOptionValue("presolve", "off")
        self._n = model.n_cols

    def solve(self, col_lo: np.ndarray, col_hi: np.ndarray, time_limit_s: float):
        import highspy

        t0 = time.perf_counter()
        h = self._h
        inf = highspy.kHighsInf
        idx = np.arange(self._n, dtype=np.int32)
        h.changeColsBounds(
            self._n,
            idx,
            np.where(np.isinf(col_lo), -inf, col_lo),
            np.where(np.isinf(col_hi), inf, col_hi),
        )
        h.setOptionValue("time_limit", float(time_limit_s))
        return _run_lp(h, t0)
