"""One entry point over the backends: congestion strategy and the result record."""

from __future__ import annotations

import functools
import time
from types import ModuleType

import numpy as np
import scipy.sparse as sp

from rmpp.errors import PlanningError
from rmpp.milp.colgen import colgen_applies, colgen_lp
from rmpp.milp.final_marking import FINAL_MARKING_NOTE, solve_by_final_marking
from rmpp.milp.incumbent import Incumbent, improving_columns
from rmpp.milp.model import MilpModel, _robot_count
from rmpp.milp.result import MilpResult
from rmpp.petri import RMPN

__all__ = ["BACKEND_ENV", "resolve_backend", "solve_model"]


#: Environment variable that chooses the backend behind ``"auto"``.  The bundle
#: bootstrap sets it to ``"scipy"`` (the Robotarium server has no highspy).
BACKEND_ENV = "RMPP_MILP_BACKEND"
_NAMES = ("auto", "highs", "scipy")


def resolve_backend(backend: str) -> str:
    """The concrete backend (``"highs"`` or ``"scipy"``) for a requested one.

    ``"highs"`` and ``"scipy"`` are taken as they are (``"highs"`` raises when
    highspy is missing).  ``"auto"`` first reads the environment variable
    ``RMPP_MILP_BACKEND`` (``"highs"``, ``"scipy"`` or ``"auto"``; unset or
    empty = ``"auto"``), so a deployment can force a backend without
    touching scenarios or code; an explicit request always wins over it.
    Then ``"auto"`` means highspy when it imports, else scipy.

    Raises
    ------
    PlanningError
        For an unknown name (argument or environment variable), or
        ``"highs"`` without highspy.
    """
    import os

    from rmpp.milp import highs_backend

    if backend not in _NAMES:
        raise PlanningError(f"unknown MILP backend {backend!r} (use 'auto', 'highs' or 'scipy')")
    origin = "requested"
    if backend == "auto":
        env = os.environ.get(BACKEND_ENV, "").strip().lower()
        if env and env not in _NAMES:
            raise PlanningError(
                f"environment variable {BACKEND_ENV}={os.environ[BACKEND_ENV]!r} is not a "
                "MILP backend (use 'auto', 'highs' or 'scipy')"
            )
        if env and env != "auto":
            backend, origin = env, f"requested by {BACKEND_ENV}"
    if backend == "auto":
        return "highs" if highs_backend.available() else "scipy"
    if backend == "highs" and not highs_backend.available():
        raise PlanningError(f"backend 'highs' {origin} but highspy is not installed")
    return backend


def _module(backend: str) -> ModuleType:
    """The backend module (imported here: highspy is optional)."""
    if backend == "highs":
        from rmpp.milp import highs_backend

        return highs_backend
    from rmpp.milp import scipy_backend

    return scipy_backend


def _implied_rows(
    A: sp.csr_matrix, row_lo: np.ndarray, row_hi: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """Rows that the column bounds alone keep within their bounds (they cannot bind).

    The least and greatest value of ``A_r . z`` over the box ``lo <= z <= hi``
    is within ``[row_lo_r, row_hi_r]``: every solution of the other rows
    satisfies row ``r``, so dropping it changes no feasible set.
    """
    big = 1e30  # stands for an infinite bound: an "implied" row then needs it finite
    lo_f = np.where(np.isinf(lo), -big, lo)
    hi_f = np.where(np.isinf(hi), big, hi)
    pos, neg = A.maximum(0).tocsr(), A.minimum(0).tocsr()
    least = pos @ lo_f + neg @ hi_f
    most = pos @ hi_f + neg @ lo_f
    tol = 1e-9
    return (least >= row_lo - tol) & (most <= row_hi + tol) & (np.abs(least) < big / 2)


def _columns(model: MilpModel, keep: np.ndarray) -> MilpModel:
    """The model restricted to the columns in ``keep`` (the others fixed at 0).

    A row left without a kept column reads 0 whatever the solution: it is
    dropped when 0 is within its bounds (it can no longer bind; most rows of a
    restricted planning model are the marking and congestion rows of places
    no kept move touches), and kept otherwise (the model is then infeasible).
    So is a row the kept columns' bounds alone keep within its bounds
    (:func:`_implied_rows`: the congestion row ``-b <= 0`` of a place no kept
    move enters, half the rows of a large restricted model).
    """
    A = model.A[:, keep].tocsr()
    live = (np.diff(A.indptr) > 0) | (model.row_lo > 0.0) | (model.row_hi < 0.0)
    live &= ~_implied_rows(A, model.row_lo, model.row_hi, model.col_lo[keep], model.col_hi[keep])
    return MilpModel(
        **{
            **model.__dict__,
            "c": model.c[keep],
            "A": A[live],
            "row_lo": model.row_lo[live],
            "row_hi": model.row_hi[live],
            "col_lo": model.col_lo[keep],
            "col_hi": model.col_hi[keep],
            "integrality": model.integrality[keep],
            # column positions no longer match the structure's sigma columns
            "structure": None,
            "start_places": None,
        }
    )


def _solve_columns(
    mod,
    model: MilpModel,
    keep: np.ndarray,
    time_limit_s: float,
    gap: float,
    start: np.ndarray | None = None,
):
    """The MILP over the columns in ``keep``; ``start``: a solution of ``model`` (0 off
    ``keep``) to start from."""
    first = None if start is None else start[keep]
    status, z, obj, g, dt = mod.solve_raw(_columns(model, keep), time_limit_s, gap, False, first)
    return status, _lifted(model, keep, z), obj, g, dt


def _lifted(model: MilpModel, keep: np.ndarray, z: np.ndarray | None) -> np.ndarray | None:
    """A solution over the columns in ``keep`` as one of ``model`` (0 elsewhere)."""
    if z is None:
        return None
    full = np.zeros(model.n_cols)
    full[keep] = z
    return full


#: Largest share of a restricted MILP's columns that the "fires one of them" row of
#: :func:`_cheaper_plan` may name.  A row naming most columns hardly constrains the LP,
#: and HiGHS's proof that nothing beats the bound then cost up to 16 times the plain
#: MILP started from the solution (rnd-64, 40 robots: 4,190 of 4,376 columns, 2.6 s
#: against 0.16 s); naming at most three quarters, it took 0.001-0.13 s where the plain
#: MILP took 0.004-0.45 s (62 such MILPs on random maps and warehouses, 10-1000 robots).
_ROW_SHARE = 0.75


def _row_pays(keep: np.ndarray, new: np.ndarray) -> bool:
    """Whether :func:`_cheaper_plan`'s row over ``new`` (a subset of ``keep``) is worth it."""
    return int(new.sum()) <= _ROW_SHARE * int(keep.sum())


def _cheaper_plan(
    mod,
    model: MilpModel,
    keep: np.ndarray,
    outside: np.ndarray,
    bound: float,
    time_limit_s: float,
    gap: float,
):
    """The MILP over the columns in ``keep``, firing some column of ``outside`` (a subset
    of ``keep``) and costing less than ``bound`` (:mod:`rmpp.milp.incumbent`).

    Returns ``solve_raw``'s tuple; ``z`` is ``None`` (status ``"optimal"``) when its
    optimum does not beat ``bound``, and ``"infeasible"`` when it has no solution.
    """
    if not outside.any():  # no column to fire: nothing to search
        return "infeasible", None, float("nan"), float("nan"), 0.0
    sub = _columns(model, keep)
    tol = 1e-7 * max(1.0, abs(bound))
    rows = sp.vstack(
        [sub.A, sp.csr_matrix(outside[keep].astype(float)), sp.csr_matrix(sub.c)]
    ).tocsr()
    sub = MilpModel(
        **{
            **sub.__dict__,
            "A": rows,
            "row_lo": np.append(sub.row_lo, [1.0, -np.inf]),
            "row_hi": np.append(sub.row_hi, [np.inf, bound + tol]),
        }
    )
    status, z, obj, g, dt = mod.solve_raw(sub, time_limit_s, gap, False)
    if z is not None and obj >= bound - tol:
        return "optimal", None, float("nan"), float("nan"), dt
    return status, _lifted(model, keep, z), obj, g, dt


def _path_reduced_costs(model: MilpModel, fixable: np.ndarray, dj: np.ndarray) -> np.ndarray:
    """Reduced costs raised by the cheapest way a robot can get to each move.

    LP duality gives ``c.z - z_LP >= sum_{j in S} d_j z_j`` for every feasible
    ``z`` and any set ``S`` of columns at their lower bound 0 in the LP
    optimum (every other term of ``c.z - z_LP`` is non-negative).  An optimal
    plan fires a move only on some robot's path (a detached cycle costs
    moves and changes no marking), so a plan that fires move ``i -> j`` also
    fires every move of a path from a robot's cell to ``i``: its cost is at
    least ``z_LP + dist(i) + d_ij``, with ``dist`` the shortest path from the
    robots' cells under edge weights ``d`` (0 for moves outside ``S``).
    Single-column reduced costs of moves far from every robot are about one
    move; these path costs grow with the distance, so far fewer columns
    survive the fixing (that is what keeps large ``lambda_p`` tractable).
    """
    st = model.structure
    out = dj.copy()
    if st is None or model.start_places is None or st.kept.size == 0:
        return out
    from scipy.sparse.csgraph import dijkstra

    n_s = st.kept.size
    w = np.where(fixable[:n_s], np.maximum(dj[:n_s], 0.0), 0.0)
    n_p = st.reach.size
    # explicit zero weights are edges for csgraph.  A contracted model may have
    # parallel arcs (two corridors between the same nodes), which csr_matrix
    # would add up: keep the cheapest of each ordered pair.
    order = np.lexsort((w, st.dst, st.src))
    s_o, d_o = st.src[order], st.dst[order]
    first = np.ones(order.size, dtype=bool)
    first[1:] = (s_o[1:] != s_o[:-1]) | (d_o[1:] != d_o[:-1])
    g = sp.csr_matrix((w[order][first], (s_o[first], d_o[first])), shape=(n_p, n_p))
    dist = dijkstra(g, directed=True, indices=model.start_places, min_only=True)
    out[:n_s] = np.where(fixable[:n_s], dist[st.src] + w, dj[:n_s])
    return out


# Reduced-cost thresholds of the restricted solves.  Every move costs at least 1, so
# the reduced costs of the columns the LP leaves at 0 cluster at 0 and at >= 1.
_DELTAS = (0.5, 2.0, 8.0)


def _split(
    model: MilpModel,
    backend: str,
    time_limit_s: float,
    mip_gap: float,
    stats: dict | None = None,
    incumbent: Incumbent | None = None,
    keep_basis: bool = False,
):
    """:func:`_raw`, with one MILP per entry of ``model.implicant_splits`` when needed.

    Each entry fixes the implicant of every implicant piece to a prime
    (:func:`rmpp.milp.model._implicant_splits`); the least cost over the
    entries is the optimum of the model.  First the joint model gets the
    quick proof of :func:`_raw` (LP, then one small restricted MILP); when
    that proves nothing, every entry's LP relaxation is solved, and the
    entries are solved in the order of their LP bounds, least first, each
    skipped when its bound cannot beat the best cost found (the joint
    incumbent included).  With highspy the LPs share
    one warm-started :class:`rmpp.milp.highs_backend.LpSession`.
    ``incumbent`` goes to the joint model's :func:`_raw` (the joint model is
    the model; the entries only split its MILP).
    """
    stats = {} if stats is None else stats
    # few robots on a large model: the final marking's relaxation and a flow, when they
    # prove the optimum (rmpp.milp.final_marking), spare the LPs over every move
    proved = solve_by_final_marking(model, _module(backend), time_limit_s, mip_gap, stats)
    if proved is not None:
        return proved
    if not model.implicant_splits:
        return _raw(
            model, backend, time_limit_s, mip_gap, stats, incumbent=incumbent, keep_basis=keep_basis
        )
    t0 = time.perf_counter()

    def left() -> float:
        return max(time_limit_s - (time.perf_counter() - t0), 1e-3)

    session = None
    # the entries have the joint model's columns and rows: column generation applies to
    # all or none (colgen_applies reads no column bound)
    large = backend == "highs" and colgen_applies(model)
    if backend == "highs" and not large:  # large ones: _raw's colgen_lp
        from rmpp.milp.highs_backend import LpSession

        session = LpSession(model, time_limit_s)

    def lp_for(m: MilpModel):
        if session is None:
            return None
        return lambda _m, limit: session.solve(m.col_lo, m.col_hi, limit)

    st_j: dict = {}
    joint = _raw(
        model, backend, left(), mip_gap, st_j, lp=lp_for(model), quick=True, incumbent=incumbent
    )
    if joint[0] != "unproven":
        stats.update(st_j)
        return joint
    best, best_stats = (joint, st_j) if joint[1] is not None else (None, {})
    statuses = []
    # every entry's LP first (each entry's solve needs it anyway), then the entries by
    # their LP bound, least first: the first incumbent is then often the optimum, and
    # the others' bounds prune them with no MILP (rnd-64, 1,000 robots: the entry the
    # joint LP leaned to had bound 55.4, a MILP of 0.7 s; the other's LP was integral
    # at 31.0)
    entries: list[tuple] = []
    for cols, vals in model.implicant_splits:
        fixed = model.with_fixed(cols, vals)
        # with column generation, each entry re-solves the joint model's last restricted
        # LP with its own bounds (the dual simplex from that basis), in turn
        solved = _lp_solver(
            fixed,
            backend,
            lp_for(fixed),
            colgen_start=st_j.get("colgen_keep"),
            colgen_reuse=st_j.get("colgen_lp"),
            colgen=large,
        )
        lp_out = solved(fixed, left())
        bound = lp_out[2] if lp_out[0] == "optimal" else float("inf")
        entries.append((bound, len(entries), fixed, lp_out))
    entries.sort(key=lambda e: e[:2])
    for _, _, fixed, lp_out in entries:
        cutoff = None if best is None else best[2]
        st_i: dict = {}
        out = _raw(
            fixed,
            backend,
            left(),
            mip_gap,
            st_i,
            cutoff=cutoff,
            lp=lambda _m, _limit, lp_out=lp_out: lp_out,
        )
        statuses.append(out[0])
        if out[1] is not None and (best is None or out[2] < best[2]):
            best, best_stats = out, st_i
    dt = time.perf_counter() - t0
    stats.update(best_stats)
    if best is None:
        if all(s in ("infeasible", "pruned") for s in statuses):
            return "infeasible", None, float("nan"), float("nan"), dt
        bad = [s for s in statuses if s not in ("infeasible", "pruned")]
        return bad[0], None, float("nan"), float("nan"), dt
    exact = all(s in ("optimal", "infeasible", "pruned") for s in statuses)
    return ("optimal" if exact else "feasible"), best[1], best[2], best[3], dt


def _lp_solver(
    model: MilpModel,
    backend: str,
    lp=None,
    start: tuple[np.ndarray, np.ndarray] | None = None,
    colgen_start: np.ndarray | None = None,
    readers: list | None = None,
    colgen_stats: dict | None = None,
    colgen_reuse=None,
    colgen: bool | None = None,
):
    """The function :func:`_raw` solves ``model``'s LP relaxation with.

    ``lp`` when given; with highspy, by column generation on a large model
    (from ``colgen_start``, and from ``start``, a carried basis, when there is
    one, or re-solving ``colgen_reuse``, the restricted LP of a model with the
    same rows and columns; ``colgen_stats`` gets its statistics), else plainly
    (from ``start``).
    ``readers`` (a list) receives a reader of the LP's basis.  ``colgen``:
    :func:`rmpp.milp.colgen.colgen_applies` when the caller knows it already.
    """
    if lp is not None:
        return lp
    mod = _module(backend)
    if backend != "highs":
        return mod.solve_lp
    if colgen is None:
        colgen = colgen_applies(model)
    if colgen:
        # the same LP optimum and reduced costs, over fewer columns
        return functools.partial(
            colgen_lp,
            stats=colgen_stats,
            start=colgen_start,
            basis_out=readers,
            start_basis=start,
            reuse=colgen_reuse,
        )
    if start is not None or readers is not None:
        return functools.partial(mod.solve_lp, start=start, basis_out=readers)
    return mod.solve_lp


def _raw(
    model: MilpModel,
    backend: str,
    time_limit_s: float,
    mip_gap: float,
    stats: dict | None = None,
    cutoff: float | None = None,
    lp=None,
    quick: bool = False,
    incumbent: Incumbent | None = None,
    keep_basis: bool = False,
    colgen_start: np.ndarray | None = None,
):
    """Exact MILP solve with reduced-cost fixing around the LP relaxation.

    Most columns of a planning MILP are moves no robot makes.  The LP
    relaxation gives a bound ``z_LP`` and reduced costs ``d``.  A MILP over
    the columns with ``d_j <= delta`` gives an incumbent ``UB``; a solution
    that fires a column with ``d_j > UB - z_LP`` costs more than ``UB`` (LP
    duality), so when ``UB - z_LP <= delta`` the incumbent is optimal for the
    full model, and otherwise the columns with ``d_j > UB - z_LP`` are
    dropped and the rest solved to optimality.  Either way the result is
    optimal for the full model (within ``mip_gap``).  The restricted models
    hold only a few hundred columns, so this costs one LP plus one or two
    small MILPs; HiGHS does the same fixing internally, but only after
    expensive root heuristics on the full model.

    The proof needs ``UB - z_LP`` (the LP's integrality gap) below the
    reduced costs of the unused moves.  Per column these are about one move
    even far from every robot, so the reduced costs used are path reduced
    costs (:func:`_path_reduced_costs`), which grow with the distance from
    the robots.  A large ``lambda_p`` widens the gap (the relaxation splits
    robots and buys success probability with fractions of moves), so the
    second solve keeps more columns: with ``lambda_p = 100`` on room-32-32-4
    a few hundred of 1913, 30-210 ms (docs/scenario_format.md).
    ``stats`` (when given) receives ``lp_bound`` and ``columns`` (the
    columns of the MILP whose solution is returned).  With ``cutoff``, a
    model whose LP bound reaches it is not solved (status ``"pruned"``);
    ``lp`` replaces the backend's ``solve_lp`` (a warm-started session, or
    a relaxation already solved).
    ``quick``: stop after the first restricted MILP when it proves nothing
    (status ``"unproven"``, with its incumbent when it has one).  A large
    model's LP (highspy,
    :func:`rmpp.milp.colgen.colgen_applies`) is solved by column generation,
    which returns the same optimum with reduced costs of every column that
    are dual feasible for the whole model, all this argument needs.
    ``incumbent``: a smaller region's optimal plan; when the LP's path reduced
    costs prove it optimal here too (:func:`rmpp.milp.incumbent.incumbent_proved`,
    the argument is that module's docstring), no MILP is solved and the
    status is ``"incumbent"`` (no ``z``; the objective is the incumbent's).
    Its ``lp_start`` (a basis carried over from the smaller model,
    :mod:`rmpp.milp.warm_start`) starts the LP.  ``keep_basis``: ``stats``
    gets ``lp_basis``, a function reading the LP's basis, when the LP is a
    highspy solve (the planner carries it to a next round): the optimal one,
    or column generation's last one read on the whole model (primal
    feasible, :func:`rmpp.milp.colgen.colgen_lp`'s ``basis_out``).
    When the LP is solved by column generation, ``stats`` gets its last
    column set (``colgen_keep``) and restricted LP (``colgen_lp``, for a model
    with other bounds to re-solve), and ``colgen_start`` is a set to start
    from (:func:`rmpp.milp.colgen.colgen_lp`'s ``start``).
    """
    stats = {} if stats is None else stats
    mod = _module(backend)
    t0 = time.perf_counter()

    def left() -> float:
        return max(time_limit_s - (time.perf_counter() - t0), 1e-3)

    def done(status, z, obj, gap):
        return status, z, obj, gap, time.perf_counter() - t0

    start = None if incumbent is None else incumbent.lp_start
    readers: list | None = [] if keep_basis else None
    colgen_stats: dict = {}
    solve_lp = _lp_solver(model, backend, lp, start, colgen_start, readers, colgen_stats)
    st, z_lp, obj_lp, dj, _ = solve_lp(model, left())
    if readers:
        stats["lp_basis"] = readers[-1]
    if "keep" in colgen_stats:
        stats["colgen_keep"] = colgen_stats["keep"]
        stats["colgen_lp"] = colgen_stats.get("restricted")
    stats["lp_bound"], stats["columns"] = obj_lp, model.n_cols
    if st == "infeasible":
        return done("infeasible", None, float("nan"), float("nan"))
    if cutoff is not None and st == "optimal" and obj_lp >= cutoff - 1e-9 * max(1.0, abs(cutoff)):
        return done("pruned", None, float("nan"), float("nan"))  # cannot beat the cutoff
    if st != "optimal" or dj is None:
        return done(*mod.solve_raw(model, left(), mip_gap)[:4])
    n_int = model.integrality.astype(bool)
    if np.all(np.abs(z_lp[n_int] - np.rint(z_lp[n_int])) <= 1e-9):
        # the tightened relaxation is often integral: that vertex is optimal
        z = z_lp.copy()
        z[n_int] = np.rint(z[n_int])
        stats["columns"] = 0
        return done("optimal", z, float(model.c @ z), 0.0)
    # columns that may be fixed at 0: integer, at their lower bound 0 in the LP
    fixable = n_int & (z_lp <= 1e-9) & (model.col_lo == 0.0)
    dj = _path_reduced_costs(model, fixable, dj)
    beat = None
    if incumbent is not None:
        can_fire, outside = improving_columns(fixable, dj, obj_lp, incumbent)
        if not outside.any():
            stats["columns"] = 0
            return done("incumbent", None, incumbent.objective, 0.0)
        # (not for a joint model of implicant entries: its MILP is what splits avoid)
        if not quick and _row_pays(can_fire, outside):
            beat = (can_fire, outside, incumbent.objective)

    def beat_incumbent():
        # one MILP searches the plans that could beat the smaller region's: over the
        # columns they can fire, with at least one move leaving that region
        # (rnd-64, 20-100 robots: 0.01-0.04 s, where the restricted MILPs took 0.3-0.4 s)
        assert beat is not None
        can_fire, outside, bound = beat
        out = _cheaper_plan(mod, model, can_fire, outside, bound, left(), mip_gap)
        stats["columns"] = int(can_fire.sum())
        if out[1] is None and out[0] in ("optimal", "infeasible"):
            stats["incumbent_milp"] = True
            return done("incumbent", None, bound, 0.0)
        return done(*out[:4])

    tol = 1e-7 * max(1.0, abs(obj_lp))
    for delta in _DELTAS:
        keep = ~(fixable & (dj > delta + tol))
        leaving = None  # the row "some column leaving the smaller region fires", if used
        if beat is not None:
            # a plan over keep beats the smaller region's only by leaving that region
            leaving = keep & beat[1]
            if not leaving.any():
                return beat_incumbent()
            if not _row_pays(keep, leaving):
                leaving = None
        if beat is not None and leaving is not None:
            status, z, obj, gap, _ = _cheaper_plan(
                mod, model, keep, leaving, beat[2], left(), mip_gap
            )
            if z is None and status in ("optimal", "infeasible"):
                return beat_incumbent()
            # z beats it: z is optimal over keep (the other plans there are the smaller
            # region's, dearer), and the search goes on from z as from any restricted optimum
        else:
            status, z, obj, gap, _ = _solve_columns(mod, model, keep, left(), mip_gap)
        beat = None
        if status == "time_limit":
            return done(status, None, float("nan"), float("nan"))
        if z is None:
            if quick:
                return done("unproven", None, float("nan"), float("nan"))
            continue
        limit = obj - obj_lp + tol
        stats["columns"] = int(keep.sum())
        if status == "optimal" and limit <= delta + tol:
            return done(status, z, obj, gap)  # the dropped columns are provably useless
        if quick:
            return done("unproven", z, obj, gap)
        keep2 = ~(fixable & (dj > limit))  # holds keep (limit > delta)
        new = keep2 & ~keep
        if status == "optimal" and _row_pays(keep2, new):
            # z is optimal over keep: a cheaper plan fires a column of keep2 outside it
            # (rnd-64, 20-100 robots: the MILP over keep2 took 0.11-0.25 s to prove z
            # optimal, this one 0.01-0.03 s to find no such plan)
            out = _cheaper_plan(mod, model, keep2, new, obj, left(), mip_gap)
            if out[1] is not None:
                stats["columns"] = int(keep2.sum())
                return done(*out[:4])
            exact = out[0] in ("optimal", "infeasible")
            return done("optimal" if exact else "feasible", z, obj, gap)
        # keep2's MILP starts from z (a solution of it): HiGHS then only proves the optimum
        s2, z2, o2, g2, _ = _solve_columns(mod, model, keep2, left(), mip_gap, start=z)
        if z2 is not None and o2 <= obj + tol:
            stats["columns"] = int(keep2.sum())
            return done(s2, z2, o2, g2)
        return done("optimal" if s2 == "optimal" else "feasible", z, obj, gap)
    return done(*mod.solve_raw(model, left(), mip_gap)[:4])


def _congestion_search(
    model: MilpModel,
    backend: str,
    time_limit_s: float,
    mip_gap: float,
    incumbent: Incumbent | None = None,
    keep_basis: bool = False,
    partial: bool = False,
):
    """Solve over ``b``; returns ``(status, z, objective, gap, note, stats)``.

    ``incumbent`` is offered to the solve at its own ``b`` only.  ``partial``:
    the model is a region that may be too small; infeasible at ``b = 1`` and
    ``b = 2``, it is reported infeasible with no search over larger ``b`` (the
    caller grows the region, and the complete one gets the whole search).
    """
    t0 = time.perf_counter()
    cache: dict[int, tuple] = {}
    stats: dict[int, dict] = {}

    def left() -> float:
        return max(time_limit_s - (time.perf_counter() - t0), 1e-3)

    def at(b: int):
        if b not in cache:
            stats[b] = {}
            offer = incumbent if incumbent is not None and incumbent.b == b else None
            cache[b] = _split(
                model.with_b(b, b, model.lambda_b),
                backend,
                left(),
                mip_gap,
                stats[b],
                offer,
                keep_basis=keep_basis,
            )[:4]
        return cache[b]

    def feasible(b: int) -> bool:
        return at(b)[0] != "infeasible"

    if model.b_fixed is not None:  # planner.b: thesis A.17 with a given bound
        k = int(model.b_fixed)
        out = at(k)
        if out[0] == "infeasible":
            return (*out, f"infeasible with the congestion bound fixed to b = {k} (planner.b)", {})
        return (*out, f"b = {k} (fixed by planner.b)", stats[k])
    hi = model.b_max
    if at(1)[0] in ("time_limit", "error") or feasible(1):
        b_min = 1
    elif stats[1].get("infeasible_every_b"):
        note = "infeasible at every b (the final-marking relaxation, which has no congestion rows)"
        return (*at(1), note, {})
    else:
        # feasibility is monotone in b: exponential search up from 2, then binary
        # search (a blocked corridor usually needs b = 2: one extra solve)
        lo, step = 1, 1
        if partial and 2 <= hi and not feasible(2):
            # a region too small for the goal is infeasible at every b: on rnd-128 with
            # 10 robots, five infeasible solves of 0.3 s each before the region grew
            return (*at(2), "infeasible at b = 1 and 2 in this region", {})
        while lo + step < hi and not feasible(lo + step):
            lo, step = lo + step, step * 2
        hi = min(lo + step, hi)
        if not feasible(hi):
            return (*at(hi), "infeasible even when every robot may enter every cell", {})
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
        b_min = hi
    best_b = b_min
    if b_min == 1:
        note = "b = 1 (no cell entered twice)"
    else:
        note = f"b = 1 infeasible; smallest feasible b = {b_min}"
    if model.congestion == "weighted" and np.isfinite(at(b_min)[2]):
        free = model.with_b(1, model.b_max, 0.0)
        st, _, lb, _, _ = _module(backend).solve_lp(free, left())
        b = b_min + 1
        while st == "optimal" and b <= model.b_max and lb + model.lambda_b * b < at(best_b)[2]:
            # a larger b only for a real saving: with lambda_b = 0 an equal plan comes
            # back at every b, a rounding error cheaper or dearer (same model, other columns)
            best = at(best_b)[2]
            if at(b)[2] < best - 1e-9 * max(1.0, abs(best)):
                best_b = b
            b += 1
        note += f"; weighted cost: b = {best_b}"
    return (*at(best_b), note, stats[best_b])


def solve_model(
    model: MilpModel,
    net: RMPN,
    *,
    backend: str = "auto",
    time_limit_s: float = 60.0,
    mip_gap: float = 1e-6,
    incumbent: Incumbent | None = None,
    keep_lp_basis: bool = False,
    partial_region: bool = False,
) -> MilpResult:
    """Solve a built model and decode the solution.

    ``b`` is never left free in a MILP: with ``b`` fixed the congestion rows
    are plain capacities and the model stays a flow with side rows, whose LP
    relaxation is nearly integral, while a free ``b`` makes it fractional
    (measured: 25 s instead of 60 ms on den312d with 500 robots).

    * ``"lexicographic"``: the smallest feasible ``b`` (``b = 1`` first:
      collision-free plans), then the least cost at that ``b``.
    * ``"weighted"``: the least ``J + lambda_b * b`` (thesis A.20), by trying
      ``b`` upwards from the smallest feasible one until ``lambda_b * b`` plus
      a lower bound of the other terms exceeds the best cost found.
    * ``planner.b = k`` (``model.b_fixed``): one solve at ``b = k`` (A.17).

    The objective always includes ``J_col = lambda_b * b``.

    ``incumbent`` (:class:`rmpp.milp.incumbent.Incumbent`): the optimal plan of
    a smaller region whose moves all lie in this model.  When this model's LP
    proves it optimal here too, the status is ``"incumbent"``: no solution of
    this model is returned (``objective`` and ``b`` are the incumbent's), the
    caller keeps the smaller region's plan.

    ``keep_lp_basis``: the result's ``lp_basis`` reads the LP's basis at the
    chosen ``b`` (when that LP was a highspy solve), for the next region's
    model (:mod:`rmpp.milp.warm_start`).

    ``partial_region``: the model is a region the planner grows when it is
    infeasible; with ``"lexicographic"`` or ``"weighted"`` congestion, a model
    infeasible at ``b = 1`` and ``b = 2`` is then reported infeasible without
    the search over larger ``b``.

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
    t0 = time.perf_counter()
    status, z, obj, gap, note, stats = _congestion_search(
        model,
        name,
        time_limit_s,
        mip_gap,
        incumbent,
        keep_basis=keep_lp_basis,
        partial=partial_region,
    )
    total = time.perf_counter() - t0
    res = MilpResult(
        status=status,
        objective=obj,
        solve_time_s=total,
        build_time_s=model.build_time_s,
        backend=name,
        mip_gap=gap,
        lp_bound=float(stats.get("lp_bound", float("nan"))),
        milp_columns=int(stats.get("columns", -1)),
        lp_basis=stats.get("lp_basis"),
    )
    if status == "incumbent":
        res.b = None if incumbent is None else incumbent.b
        res.incumbent_milp = bool(stats.get("incumbent_milp"))
        how = "no cheaper plan leaves it" if res.incumbent_milp else "LP bound"
        res.reason = note + f"; the smaller region's plan is optimal here too ({how})"
        return res
    if z is None:
        if status == "infeasible" and model.b_fixed is not None:
            res.reason = note + (
                ": no final placement satisfying the goal is reachable with every cell "
                f"entered at most {int(model.b_fixed)} time(s)"
            )
        elif status == "infeasible":
            res.reason = (
                f"no final placement of the {_robot_count(model.n_robots, model.n_pinned)} "
                "that they can reach "
                "(avoiding cells above tau_obs and forbidden cells) satisfies the goal "
                "with the activation threshold tau"
            )
        elif status == "time_limit":
            res.reason = f"no solution found within the time limit of {time_limit_s:g} s"
        else:
            res.reason = "the solver failed"
        return res
    sig = np.rint(z[: model.kept.size]).astype(np.int64)
    if model.expand is None:
        sigma = np.zeros(net.n_transitions, dtype=np.int64)
        sigma[model.kept] = sig
    else:  # arcs of a contracted model: every transition along them
        sigma = np.asarray(model.expand @ sig, dtype=np.int64)
    res.sigma = sigma
    res.m = net.fire(sigma)
    res.b = int(round(z[model.b_col]))
    res.x = {v: int(round(z[j])) for v, j in model.x_cols.items() if not v.startswith("_")}
    res.x.update({v: int(val) for v, val in model.units.items()})
    res.reason = note + ("" if status == "optimal" else "; time limit reached, best found")
    if stats.get("final_marking"):
        res.reason += f"; {FINAL_MARKING_NOTE}"
    return res
