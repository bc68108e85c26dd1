"""The LP relaxation of a large planning model by column generation, with a proof.

On open maps (and warehouses with wide aisles) the move-budget region
(:mod:`rmpp.reachability`) holds tens of thousands of moves, because many
equally short paths fit the budget; HiGHS's simplex then needs seconds for
the relaxation alone, while the optimum uses a few hundred moves.  This
module solves the relaxation over a small set ``K`` of move columns, grows
``K`` with the columns the duals say could improve it, and stops when a dual
solution of the *whole* model proves the restricted optimum optimal.  The
result (optimal ``z``, reduced costs of every column) is what
:func:`rmpp.milp.solve._raw` needs for its reduced-cost fixing, so the MILP
it then solves is exactly as before.

Why the answer is the whole model's LP optimum (the argument relied on)
-----------------------------------------------------------------------
The restricted LP holds the kept columns and the rows they touch; every
row that 0 does not satisfy (``row_lo > 0`` or ``row_hi < 0``) has its
columns kept from the start.  HiGHS returns an optimal ``z`` (0 on the
excluded columns) and row duals ``y``; ``z`` is feasible for the whole
model, since a row no kept column touches reads 0, within its bounds.  Set
``y_r = 0`` on those rows: that keeps complementary slackness and changes
no kept column's reduced cost.  They include the marking row of every place
``p`` no kept move touches; with no robot on it (``m0_p = 0``) its activity
0 sits at its lower bound, so any dual ``pi_p >= 0`` is also allowed there,
and it adds nothing to the dual objective (the bound is 0).  A move
``i -> j`` has ``-1`` in the marking row of ``i`` and ``+1`` in that of
``j``, so its reduced cost is ``d_ij = d0_ij + pi_i - pi_j`` with ``d0`` the
reduced cost under the zeroed duals.  ``pi`` is chosen as the least
potential with ``d >= 0`` on every move leaving an untouched place
(``-pi_x = min(0, min_j d0_xj + (-pi_j))``, a shortest-path problem with
the non-negative weights ``d0`` between untouched places, solved by
Dijkstra).  When then every excluded column has ``d >= 0``, ``(z, y, pi)``
is a primal-dual pair of the whole LP with complementary slackness: ``z``
is optimal for it and ``d`` are its reduced costs (dual feasible, so the
fixing bound ``c.z' - z_LP >= sum d_j z'_j`` of :func:`rmpp.milp.solve._raw`
holds).  Otherwise the columns with ``d < 0`` are added, each with the path
of untouched places its potential came from (the detour the duals price
below zero) and every move touching a place of theirs, and the LP is solved
again, warm-started.  Which columns come in decides only how many rounds it
takes: any set gives the same proof.

Whenever this does not end with that proof (a restricted LP infeasible
after the growth rounds, too many rounds, the time limit), the whole
model's LP is solved as before; the answer is the same, only slower.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict

import numpy as np
import scipy.sparse as sp

from rmpp.milp import highs_backend as hb
from rmpp.milp.model import MilpModel
from rmpp.milp.move_graph import move_graph
from rmpp.milp.warm_start import BASIC, NONBASIC_LOWER

__all__ = [
    "COLGEN_MAX_START_SHARE",
    "COLGEN_MIN_COLUMNS",
    "colgen_applies",
    "colgen_lp",
    "initial_columns",
]

#: Models with at least this many move columns get column generation; below it
#: HiGHS solves the whole relaxation in a few tens of ms.  Measured over 272 LPs of
#: random maps (rnd-64 to rnd-256, 10-1000 robots): from 6,000 moves, column
#: generation took 50-70 % of the whole LP's time in total with up to 100 robots
#: (0.11-0.35 s instead of 0.23-0.92 s on the slowest), and about as long with 1,000.
COLGEN_MIN_COLUMNS = 6_000
#: Pricing rounds before giving up and solving the whole LP.
_MAX_ROUNDS = 60
#: Ring growths of an infeasible restricted LP before giving up.
_MAX_GROWTH = 6
#: Reduced costs above ``-_TOL`` count as non-negative (HiGHS's dual tolerance is 1e-7).
_TOL = 1e-6
#: From this round on, the re-solves use the primal simplex: after columns are added the
#: last basis is still primal feasible (measured: half the LP time of the dual simplex).
_PRIMAL_FROM = 1
#: With the columns priced below zero, those priced below this (a fifth of a move) come
#: in too, when they are no more than the columns kept: the next duals often price them
#: below zero, and each round costs a re-solve (measured, 100 robots on rnd-192/256:
#: 3-4 rounds instead of 11-19, the LP 0.11-0.19 s instead of 0.17-0.46 s).  On open
#: maps with few robots the ties of equally short paths make that set several times
#: the kept one, and it only makes the LPs larger (2x slower measured), so it is left.
_NEAR = 0.2
#: When the first set already holds more than this share of the moves (many robots
#: on a small map: every robot's path to every zone), the whole LP is solved instead:
#: there is little to leave out, and the rounds would cost more than they save
#: (rnd-64 with 1,000 robots: the first set held 97 % of the moves).
COLGEN_MAX_START_SHARE = 0.5
#: When a round brings in at most this many columns, every move touching their places
#: comes in too.  Those places had no row in the restricted LP (their duals read as
#: potentials), and their other moves are the next ones priced below zero, one per
#: round: chains of 6-16 rounds adding one move each were measured.  Over 52 LPs
#: (rnd-128/192/256, 20-1000 robots) the rounds fell from 166 to 128 and the column
#: generation time from 3.4 s to 3.1 s; after a large round (few robots on open maps,
#: many equally short paths) the ring would only make the LPs larger.
_RING_BELOW = 200


def colgen_applies(model: MilpModel) -> bool:
    """True when ``model`` is large enough, has the structure, and leaves enough moves
    out of its first set (:func:`initial_columns`) for :func:`colgen_lp`."""
    st = model.structure
    return (
        st is not None
        and model.start_places is not None
        and st.kept.size >= COLGEN_MIN_COLUMNS
        and st.kept.size <= model.n_cols
        and not _first_set_holds_most(model, initial_columns(model))
    )


def _first_set_holds_most(model: MilpModel, keep: np.ndarray) -> bool:
    """Whether ``keep`` holds more than :data:`COLGEN_MAX_START_SHARE` of the moves."""
    n_s = model.structure.kept.size if model.structure is not None else 0
    return bool(np.count_nonzero(keep[:n_s]) > COLGEN_MAX_START_SHARE * n_s)


def _touched_places(model: MilpModel, keep: np.ndarray) -> np.ndarray:
    st = model.structure
    assert st is not None
    n_s = st.kept.size
    on = np.zeros(st.reach.size, dtype=bool)
    on[st.src[keep[:n_s]]] = True
    on[st.dst[keep[:n_s]]] = True
    return on


def _grow_ring(model: MilpModel, keep: np.ndarray) -> None:
    """Add every move touching a place some kept move touches (in place)."""
    st = model.structure
    assert st is not None
    on = _touched_places(model, keep)
    keep[: st.kept.size] |= on[st.src] | on[st.dst]


def initial_columns(model: MilpModel) -> np.ndarray:
    """The first column set ``K``: every non-move column and a few short paths.

    For each goal zone, the cheapest path (move costs) from every robot to the
    zone's cells, and every move touching a place of those paths or a robot's
    place (room to keep paths apart when ``b = 1``).  Any set gives the same
    answer (module docstring); this one only makes the first LP close.
    """
    st = model.structure
    assert st is not None and model.start_places is not None
    n_s = st.kept.size
    keep = np.zeros(model.n_cols, dtype=bool)
    keep[n_s:] = True
    keep[:n_s] = _path_columns(model)
    # a row whose constant is outside its bounds needs some of its columns: a restricted
    # LP without them would leave it out and miss that the whole model is infeasible
    need = np.flatnonzero((model.row_lo > _TOL) | (model.row_hi < -_TOL))
    if need.size:
        keep[np.unique(model.A[need].indices)] = True
    return keep


#: The last models' path columns (:func:`_path_columns`): a goal's implicant splits
#: share the moves, costs, zones and robots and differ in their rows only.
_PATHS: OrderedDict = OrderedDict()
_PATHS_LOCK = threading.Lock()


def clear_path_columns() -> None:
    """Forget the cached path columns (with the planner's structures)."""
    with _PATHS_LOCK:
        _PATHS.clear()


def _path_columns(model: MilpModel) -> np.ndarray:
    """The move part of :func:`initial_columns`: the zones' cheapest paths and their ring."""
    from scipy.sparse.csgraph import dijkstra

    st = model.structure
    assert st is not None and model.start_places is not None
    n_s = st.kept.size
    key = (
        id(st),
        model.c[:n_s].tobytes(),
        model.start_places.tobytes(),
        tuple((k, v.tobytes()) for k, v in sorted(model.zone_places.items())),
    )
    with _PATHS_LOCK:
        got = _PATHS.get(key)
    if got is not None and got[0] is st:
        return got[1]
    keep = np.zeros(model.n_cols, dtype=bool)
    graph = move_graph(model)
    gt = graph.costs.T.tocsr()
    starts = model.start_places
    for places in model.zone_places.values():
        if places.size == 0:
            continue
        _, pred, _ = dijkstra(
            gt, directed=True, indices=places, min_only=True, return_predecessors=True
        )
        cur = np.unique(starts[pred[starts] >= 0])
        seen = np.zeros(pred.size, dtype=bool)
        seen[cur] = True
        tails, heads = [], []
        while cur.size:  # walk every robot one step toward the zone at a time
            nxt = pred[cur]
            tails.append(cur)
            heads.append(nxt)
            # a place another walk has passed is on the path tree already: each move
            # of the tree is looked up once (1,000 robots share most of their walks)
            nxt = np.unique(nxt[(pred[nxt] >= 0) & ~seen[nxt]])
            seen[nxt] = True
            cur = nxt
        if tails:  # one column lookup for the whole tree
            keep[graph.columns(np.concatenate(tails), np.concatenate(heads))] = True
    on = _touched_places(model, keep)
    on[starts] = True
    keep[:n_s] |= on[st.src] | on[st.dst]
    out = keep[:n_s].copy()
    out.setflags(write=False)
    with _PATHS_LOCK:
        _PATHS[key] = (st, out)
        while len(_PATHS) > 4:
            _PATHS.popitem(last=False)
    return out


def _price(model: MilpModel, keep: np.ndarray, row_dual: np.ndarray):
    """Reduced costs of every column under the extended duals, and columns to add.

    Returns ``(d, add)``: ``d`` the reduced costs (module docstring), ``add``
    a bool mask of excluded columns to bring in (empty when ``d`` proves the
    restricted optimum optimal for the whole model).
    """
    from scipy.sparse.csgraph import dijkstra

    st = model.structure
    assert st is not None and model.start_places is not None
    n_s, n_p = st.kept.size, st.reach.size
    A = model.A
    live = np.asarray(abs(A) @ keep.astype(float)).ravel() > 0
    y = np.where(live, row_dual, 0.0)
    d0 = model.c - A.T @ y
    # untouched places without a robot: their marking rows take a potential pi >= 0
    out = ~_touched_places(model, keep)
    out[model.start_places] = False
    out &= st.row_of >= 0
    src, dst = st.src, st.dst
    excl = ~keep[:n_s]
    d0s = d0[:n_s]
    o_src, o_dst = out[src], out[dst]
    add = np.zeros(model.n_cols, dtype=bool)
    # moves between untouched places priced below zero: no potential helps, bring them in
    inner = excl & o_src & o_dst
    add[:n_s] |= inner & (d0s < -_TOL)
    # -pi_x = D(x) = min(0, min_j d0_xj + D(j)): D(j) = 0 off the untouched set.  On the
    # reversed graph from a super node s (index n_p): s -> x costs the best direct exit
    # of x (s_x, shifted to be >= 0), x <- y costs d0_xy.
    exit_ = np.zeros(n_p)
    leave = excl & o_src & ~o_dst
    np.minimum.at(exit_, src[leave], d0s[leave])
    shift = float(exit_[out].min()) if np.any(out) else 0.0
    ok = inner & (d0s >= -_TOL)
    xs = np.flatnonzero(out)
    rows = np.concatenate([dst[ok], np.full(xs.size, n_p)])
    cols = np.concatenate([src[ok], xs])
    wts = np.concatenate([np.maximum(d0s[ok], 0.0), exit_[xs] - shift])
    order = np.lexsort((wts, cols, rows))
    r_o, c_o = rows[order], cols[order]
    first = np.ones(order.size, dtype=bool)
    first[1:] = (r_o[1:] != r_o[:-1]) | (c_o[1:] != c_o[:-1])
    g = sp.csr_matrix((wts[order][first], (r_o[first], c_o[first])), shape=(n_p + 1, n_p + 1))
    dist, pred = dijkstra(g, directed=True, indices=n_p, return_predecessors=True)
    D = np.zeros(n_p)
    D[xs] = np.minimum(dist[xs] + shift, 0.0)
    D[~np.isfinite(D)] = 0.0
    pi = -D  # >= 0 on the untouched places, 0 elsewhere
    d = d0.copy()
    d[:n_s] = d0s + pi[src] - pi[dst]
    bad = excl & (d[:n_s] < -_TOL)
    add[:n_s] |= bad
    if np.any(bad):
        # bring in the whole detour: from each bad move's head, the chain of untouched
        # places its potential came from, and the exit move that ends it
        cur = np.unique(dst[bad & o_dst])
        seen = np.zeros(n_p, dtype=bool)
        edge_of = _pair_index(src[:n_s], dst[:n_s], d0s, excl)
        while cur.size:
            seen[cur] = True
            nxt = pred[cur]
            step = (nxt >= 0) & (nxt < n_p)
            a, b = cur[step], nxt[step]
            add[edge_of(a, b)] = True
            fin = cur[nxt == n_p]  # the potential is its exit (or 0: ends here)
            if fin.size:
                exit_cols = np.flatnonzero(leave & np.isin(src, fin))
                hit = np.isclose(d0s[exit_cols], exit_[src[exit_cols]], atol=_TOL)
                add[exit_cols[hit]] = True
            cur = np.unique(b[~seen[b]])
    add &= ~keep
    return d, add


def _pair_index(src: np.ndarray, dst: np.ndarray, cost: np.ndarray, mask: np.ndarray):
    """A function ``(a, b) -> column`` of the cheapest column ``a -> b`` among ``mask``."""
    idx = np.flatnonzero(mask)
    order = idx[np.lexsort((cost[idx], dst[idx], src[idx]))]
    key = src[order].astype(np.int64) * (int(dst.max(initial=0)) + 1) + dst[order]
    first = np.ones(order.size, dtype=bool)
    first[1:] = key[1:] != key[:-1]
    key, order = key[first], order[first]
    width = int(dst.max(initial=0)) + 1

    def find(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        k = a.astype(np.int64) * width + b
        pos = np.clip(np.searchsorted(key, k), 0, max(key.size - 1, 0))
        return order[pos[key[pos] == k]] if key.size else np.zeros(0, dtype=np.int64)

    return find


class _Restricted:
    """A HiGHS instance of the LP over some columns and the rows they touch.

    Rows no present column touches are left out (they read their constant,
    0 for every such row of a planning model); rows are added, empty, before
    the first column that touches them.
    """

    def __init__(self, model: MilpModel, cols: np.ndarray, time_limit_s: float) -> None:
        import highspy

        self.inf = highspy.kHighsInf
        self.model = model
        self.A_csc = model.A.tocsc()
        self.absA = abs(model.A)
        self.hrow = np.full(model.n_rows, -1, dtype=np.int64)  # HiGHS row of a model row
        self.rows = np.zeros(0, dtype=np.int64)  # model row of each HiGHS row
        self.cols = np.zeros(0, dtype=np.int64)  # model column of each HiGHS column
        self.h = hb._new_highs()
        self.h.setOptionValue("time_limit", float(time_limit_s))
        # as in highs_backend.solve_lp: presolve costs more than it saves on these LPs
        self.h.setOptionValue("presolve", "off")
        self.add(cols)

    def _bounds(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.where(np.isinf(lo), -self.inf, lo), np.where(np.isinf(hi), self.inf, hi)

    def add(self, cols: np.ndarray) -> None:
        """Add model columns ``cols`` (not present yet), with any row they need."""
        m, h = self.model, self.h
        sub = self.A_csc[:, cols]
        need = np.unique(sub.indices)
        new_rows = need[self.hrow[need] < 0]
        if new_rows.size:
            self.hrow[new_rows] = self.rows.size + np.arange(new_rows.size)
            self.rows = np.concatenate([self.rows, new_rows])
            lo, hi = self._bounds(m.row_lo[new_rows], m.row_hi[new_rows])
            h.addRows(
                int(new_rows.size),
                lo,
                hi,
                0,
                np.zeros(0, np.int32),
                np.zeros(0, np.int32),
                np.zeros(0),
            )
        lo, hi = self._bounds(m.col_lo[cols], m.col_hi[cols])
        h.addCols(
            int(cols.size),
            m.c[cols],
            lo,
            hi,
            int(sub.nnz),
            sub.indptr[:-1].astype(np.int32),
            self.hrow[sub.indices].astype(np.int32),
            sub.data.astype(float),
        )
        self.cols = np.concatenate([self.cols, cols])

    def rebound(self, model: MilpModel) -> None:
        """Take ``model``'s column bounds (a model with the same rows and columns).

        HiGHS keeps the basis, which stays dual feasible (the costs and rows are
        the same): the next solve is the dual simplex's, from there.
        """
        self.model = model
        lo, hi = self._bounds(model.col_lo[self.cols], model.col_hi[self.cols])
        every = np.arange(self.cols.size, dtype=np.int32)  # HiGHS columns, in model order
        self.h.changeColsBounds(int(self.cols.size), every, lo, hi)
        self.h.setOptionValue("simplex_strategy", 1)

    def row_dual(self) -> np.ndarray:
        """Duals of every model row: HiGHS's for present rows, 0 for the others."""
        y = np.zeros(self.model.n_rows)
        y[self.rows] = np.asarray(self.h.getSolution().row_dual)
        return y

    def col_value(self) -> np.ndarray:
        z = np.zeros(self.model.n_cols)
        z[self.cols] = np.asarray(self.h.getSolution().col_value)
        return z


def _whole_basis(lp: _Restricted) -> tuple[np.ndarray, np.ndarray]:
    """The restricted LP's basis as one of the whole model.

    A kept column touches only rows of the restricted LP, so with the
    left-out rows basic the basis matrix is block diagonal (the restricted
    basis and an identity): nonsingular.  The left-out columns sit at their
    bound 0 and the left-out rows read 0, inside their bounds (those that do
    not had their columns kept from the start), so it is primal feasible.
    """
    cols, rows = hb.basis_statuses(lp.h)
    m = lp.model
    col_status = np.full(m.n_cols, NONBASIC_LOWER, dtype=np.int8)
    col_status[lp.cols] = cols
    row_status = np.full(m.n_rows, BASIC, dtype=np.int8)
    row_status[lp.rows] = rows
    return col_status, row_status


def _restricted_start(lp: _Restricted, basis: tuple[np.ndarray, np.ndarray]) -> bool:
    """Start ``lp`` from a primal feasible basis of the whole model.

    ``lp`` holds every column the basis has off its lower bound 0, so the
    left-out columns are nonbasic at 0.  A row the basis has nonbasic is
    touched by a basic column (else the basis matrix would have an empty row),
    so it is in ``lp``: the left-out rows are all basic, and the statuses read
    on ``lp``'s columns and rows are a basis of it (block diagonal with an
    identity, as in :func:`_whole_basis`) at the same point, primal feasible.
    """
    cols, rows = np.asarray(basis[0]), np.asarray(basis[1])
    return hb.start_from(lp.h, cols[lp.cols], rows[lp.rows])


def colgen_lp(
    model: MilpModel,
    time_limit_s: float,
    stats: dict | None = None,
    *,
    start: np.ndarray | None = None,
    basis_out: list | None = None,
    start_basis: tuple[np.ndarray, np.ndarray] | None = None,
    reuse: _Restricted | None = None,
):
    """The whole model's LP relaxation, solved over a growing column set.

    Parameters
    ----------
    model:
        A planning model with its ``structure`` (:func:`colgen_applies`).
    time_limit_s:
        Seconds for the whole computation, fallback included.
    stats:
        When given, receives ``rounds``, ``columns`` (of the last restricted
        LP), ``proved`` (False when the whole LP was solved instead; ``rounds``
        is 0 when the first set held more than :data:`COLGEN_MAX_START_SHARE`
        of the moves) and, when proved, ``keep`` (the last column set, bool
        over the columns).  An LP infeasible with every column in is proved
        infeasible: the rows left out would only add constraints.
    start:
        Columns to keep from the first round on, besides
        :func:`initial_columns` (bool over the columns): the last set of a
        model with the same columns and other bounds (an implicant split of
        the same goal), which the pricing then rarely has to grow.  Any set
        gives the same answer (module docstring).
    basis_out:
        When given and the proof holds, receives a function returning a basis
        of the whole model (HiGHS statuses per column and per row, int8): the
        last restricted LP's, with every left-out column nonbasic at 0 and
        every left-out row basic (:func:`_whole_basis`).  It is primal
        feasible, not always dual feasible: a start for a larger region's LP
        (:mod:`rmpp.milp.warm_start`).
    start_basis:
        A primal feasible basis of the whole model (HiGHS statuses per column
        and per row, a smaller region's carried over): its columns off their
        lower bound join the first set, and the first restricted LP starts
        from it with the primal simplex (:func:`_restricted_start`; ``stats``
        gets ``started``, False when HiGHS rejected it).
    reuse:
        The restricted LP another model with the same rows and columns ended
        with (``stats["restricted"]`` of that call: an implicant entry's
        joint model); it is solved again with this model's bounds, from its
        last basis by the dual simplex, and then grown as usual.  ``start``
        and ``start_basis`` are then not read.  Any column set gives the
        same answer (module docstring).

    Returns
    -------
    tuple
        What :func:`rmpp.milp.highs_backend.solve_lp` returns:
        ``(status, z, objective, reduced_costs, seconds)``, for the whole model.
    """
    import highspy

    stats = {} if stats is None else stats
    t0 = time.perf_counter()
    if reuse is not None and reuse.model.n_cols == model.n_cols:
        lp = reuse
        lp.rebound(model)
        keep = np.zeros(model.n_cols, dtype=bool)
        keep[lp.cols] = True
    else:
        keep = initial_columns(model)
        if start is not None and start.shape == keep.shape:
            keep |= start
        if start_basis is not None:
            keep |= np.asarray(start_basis[0]) != NONBASIC_LOWER
        if _first_set_holds_most(model, keep):
            stats["rounds"], stats["columns"], stats["proved"] = 0, int(keep.sum()), False
            return _whole(model, time_limit_s, t0, basis_out, start_basis)
        lp = _Restricted(model, np.flatnonzero(keep), time_limit_s)
        if start_basis is not None:
            stats["started"] = _restricted_start(lp, start_basis)
    S = highspy.HighsModelStatus
    growth = 0
    for rnd in range(_MAX_ROUNDS):
        left = time_limit_s - (time.perf_counter() - t0)
        if left <= 0:
            break
        lp.h.setOptionValue("time_limit", float(left))
        if rnd == _PRIMAL_FROM:
            lp.h.setOptionValue("simplex_strategy", 4)
        lp.h.run()
        st = lp.h.getModelStatus()
        stats["rounds"], stats["columns"] = rnd + 1, int(keep.sum())
        if st == S.kInfeasible and keep.all():
            # every column is in, and the rows left out only add constraints
            stats["proved"], stats["keep"] = True, keep.copy()
            return "infeasible", None, float("nan"), None, time.perf_counter() - t0
        if st == S.kInfeasible and growth < _MAX_GROWTH:
            growth += 1
            before = keep.copy()
            _grow_ring(model, keep)
            new = np.flatnonzero(keep & ~before)
            if new.size == 0:
                break  # no ring left to add: the whole LP decides
        else:
            if st != S.kOptimal:
                break
            info = lp.h.getInfo()
            if info.dual_solution_status != 2:
                break
            d, add = _price(model, keep, lp.row_dual())
            if not np.any(add):
                stats["proved"] = True
                stats["keep"] = keep.copy()
                stats["restricted"] = lp
                if basis_out is not None:
                    basis_out.append(lambda: _whole_basis(lp))
                obj = float(info.objective_function_value)
                return "optimal", lp.col_value(), obj, d, time.perf_counter() - t0
            near = ~keep & ~add & (d < _NEAR)
            if np.count_nonzero(near) <= np.count_nonzero(keep):
                add |= near
            if np.count_nonzero(add) <= _RING_BELOW:
                _grow_ring(model, add)
                add &= ~keep
            new = np.flatnonzero(add)
            keep |= add
        lp.add(new)
    stats["proved"] = False
    return _whole(model, time_limit_s, t0, basis_out)


def _whole(model: MilpModel, time_limit_s: float, t0: float, basis_out: list | None, start=None):
    """The whole model's LP, in what is left of ``time_limit_s`` since ``t0``."""
    left = max(time_limit_s - (time.perf_counter() - t0), 1e-3)
    out = hb.solve_lp(model, left, basis_out=basis_out, start=start)
    return (*out[:4], time.perf_counter() - t0)
