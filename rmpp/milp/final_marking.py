"""A plan proved optimal through its final marking alone (few robots, large maps).

With ten robots on an open 256 x 256 map the planning MILP has tens of
thousands of move columns, most of them on the many equally short paths,
and HiGHS spends seconds on its LP relaxations.  Every row of the model
except the marking and congestion rows reads the moves only through the
final marking ``m = m0 + C sigma`` (activation, clique and tangent rows are
``w . m`` for some place weights ``w``; the clause rows read no move), so
the MILP is ``min_m [F(m) + G(m)]`` with ``F(m)`` the cheapest firing that
reaches ``m`` with no cell entered twice and ``G(m)`` the best choice of the
other columns for ``m``.

The relaxation ``R`` (what is solved here)
------------------------------------------
``R`` replaces ``F(m)`` by the cheapest *assignment* of the robots to the
cells of ``m``, each robot along its own shortest path (move costs of the
model, the congestion rows dropped).  Any firing that reaches ``m``
decomposes into one path per robot, each at least as costly as the robot's
shortest path to where it ends, so ``R <= MILP`` for every marking.  ``R``'s
columns are ``y[r, p]`` (robot ``r`` ends on place ``p``) and the model's
own non-move columns, with the model's non-move rows rewritten through
``w . (m - m0) = sum y[r, p] (w_p - w_{start(r)})``.

``R`` does not need a column for every place.  Places with the same weights
in every row and the same marking bounds are interchangeable for every row;
in a class of them each robot keeps only its ``N`` nearest (``N`` robots):
a robot ending on a farther member of the class can move to one of its
``N`` nearest that no other robot ends on (at most ``N - 1`` are taken),
which is no farther and changes no row.  The zone cells have weights of
their own and are all kept; the cells outside every goal zone form one
class, so a robot keeps its own cell and the nearest free cells.

The proof
---------
``R``'s optimum gives a final marking ``m*`` and a lower bound ``LB`` of the
MILP (HiGHS's dual bound of ``R``).  A min-cost flow (successive shortest
paths, every cell entered at most once, ``b = 1``) from the robots' cells to
the cells of ``m*`` gives a firing ``sigma``; when it costs what ``R``'s
assignment costs, ``sigma`` with ``R``'s other columns is a plan of the MILP
costing ``R``'s objective, within ``R``'s gap of ``LB``: optimal within the
same tolerance as a direct solve.  The plan is checked against every row of
the model before it is returned.  When any step does not hold (weights that
are not of that form, a flow dearer than the assignment because robots
must make way, ``b != 1``, a contracted model), nothing is returned and the
MILP is solved as before.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from rmpp.milp.model import MilpModel
from rmpp.milp.move_graph import MoveGraph, move_graph

__all__ = [
    "FINAL_MARKING_MAX_ROBOTS",
    "FINAL_MARKING_MAX_SHARE",
    "FINAL_MARKING_NOTE",
    "disjoint_flow",
    "final_marking_applies",
    "final_marking_likely",
    "marking_weights",
    "solve_by_final_marking",
]

#: Words added to a plan's reason when this module proved it.
FINAL_MARKING_NOTE = (
    "proved optimal through its final marking (assignment relaxation and a flow, "
    "no LP over the moves)"
)

#: Robots above which the relaxation is not tried (its columns grow as N^2).
FINAL_MARKING_MAX_ROBOTS = 40
#: Move columns below which the relaxation is not tried (the MILP is quick there).
FINAL_MARKING_MIN_MOVES = 3000
#: The relaxation is solved when its columns are at most this share of the model's
#: moves, or at most :data:`FINAL_MARKING_PAIRS_FLOOR` on a model of at least
#: :data:`FINAL_MARKING_LARGE_MOVES` moves.  Over 189 models (random maps of 64 x 64 to
#: 256 x 256 and warehouses with aisles 1-3, 10-40 robots) it paid at every share up
#: to 0.12, by up to 5 s; on models under 9,000 moves, from 0.13 the plain MILP, warm
#: started, was as quick or quicker (by up to 0.24 s: 1,735 columns of 7,418 moves
#: took HiGHS 0.28 s), and a relaxation plan leaves a next region round no LP basis.
#: From 9,000 moves the plain model's LP alone costs about what the relaxation does,
#: and every relaxation of up to 2,000 columns paid (10,196 moves with 1,396
#: columns: 0.16 s saved).
FINAL_MARKING_MAX_SHARE = 0.125
FINAL_MARKING_LARGE_MOVES = 9000
#: Relaxation columns allowed on large models (above), and up to which
#: :func:`final_marking_likely` expects the proof (the planner's first budget,
#: chosen before any model is built).
FINAL_MARKING_PAIRS_FLOOR = 2000
_TOL = 1e-7


def final_marking_likely(n_robots: int, n_zone_cells: int) -> bool:
    """Whether a model with these robots and goal-zone cells will likely get the proof.

    The relaxation has about ``n_robots * (n_zone_cells + n_robots)`` columns
    (every zone cell and the nearest plain ones per robot); the planner reads
    this before it builds anything, to choose its first budget.
    """
    return (
        0 < n_robots <= FINAL_MARKING_MAX_ROBOTS
        and n_robots * (n_zone_cells + n_robots) <= FINAL_MARKING_PAIRS_FLOOR
    )


def _relaxation_pays(n_pairs: int, n_moves: int) -> bool:
    """Whether a relaxation of ``n_pairs`` columns is worth solving for ``n_moves`` moves."""
    if n_pairs <= FINAL_MARKING_MAX_SHARE * n_moves:
        return True
    return n_moves >= FINAL_MARKING_LARGE_MOVES and n_pairs <= FINAL_MARKING_PAIRS_FLOOR


def final_marking_applies(model: MilpModel) -> bool:
    """True when ``model`` has the structure :func:`solve_by_final_marking` needs.

    Moves as plain transitions (no corridor arcs), ``b`` fixed to 1, moves
    that cost nothing negative, and between :data:`FINAL_MARKING_MIN_MOVES`
    moves and :data:`FINAL_MARKING_MAX_ROBOTS` robots.
    """
    st = model.structure
    if st is None or model.start_places is None or st.interior is not None:
        return False
    n_s = st.kept.size
    b = model.b_col
    return (
        n_s >= FINAL_MARKING_MIN_MOVES
        and 0 < model.start_places.size <= FINAL_MARKING_MAX_ROBOTS
        and model.col_lo[b] == 1.0
        and model.col_hi[b] == 1.0
        and bool(np.all(model.c[:n_s] >= 0.0))
    )


def _first_side_row(model: MilpModel) -> int:
    st = model.structure
    assert st is not None
    return int(st.touched.size + st.n_congestion)


def marking_weights(model: MilpModel) -> tuple[np.ndarray, sp.csr_matrix] | None:
    """Place weights of the rows after the marking and congestion rows.

    Returns ``(rows, W)``: the model rows (those with a move coefficient) and
    ``W`` (rows x places, sparse) with ``A[row, move i -> j] = W[j] - W[i]``
    for every move column, so ``A[row, moves] . sigma = W . (m - m0)``.  The
    weights are sought zero off the goal zones' cells and found there by a
    breadth-first walk in from the cells around them; the identity is then
    checked on every move column.  ``None`` when it does not hold.
    """
    st = model.structure
    assert st is not None
    n_s, n_p = st.kept.size, st.reach.size
    first = _first_side_row(model)
    side = model.A[first:, :n_s].tocsr()
    rows = np.flatnonzero(np.diff(side.indptr) > 0)
    side = side[rows]
    zone = np.zeros(n_p, dtype=bool)
    for places in model.zone_places.values():
        zone[places] = True
    src, dst = st.src, st.dst
    # moves with an end in a zone: the only ones a weight can reach through
    near = np.flatnonzero(zone[src] | zone[dst])
    known = ~zone
    cells = np.flatnonzero(zone)  # W is kept on the zone cells only (0 elsewhere)
    col_of = np.full(n_p, -1, dtype=np.int64)
    col_of[cells] = np.arange(cells.size)
    Wz = np.zeros((rows.size, cells.size))
    coef = side[:, near].toarray() if near.size else np.zeros((rows.size, 0))
    s_n, d_n = src[near], dst[near]

    def at(places: np.ndarray) -> np.ndarray:
        c = col_of[places]
        return np.where(c[None, :] >= 0, Wz[:, np.maximum(c, 0)], 0.0)

    while True:
        fwd = known[s_n] & ~known[d_n]  # W[dst] = W[src] + a
        bwd = known[d_n] & ~known[s_n] & ~fwd  # W[src] = W[dst] - a
        if not (np.any(fwd) or np.any(bwd)):
            break
        # one move per newly known place (any one: the check below covers the rest)
        tgt = np.concatenate([d_n[fwd], s_n[bwd]])
        val = np.concatenate([at(s_n[fwd]) + coef[:, fwd], at(d_n[bwd]) - coef[:, bwd]], axis=1)
        tgt, pos = np.unique(tgt, return_index=True)
        Wz[:, col_of[tgt]] = val[:, pos]
        known[tgt] = True
    Wsp = sp.csr_matrix(
        (Wz.ravel(), (np.repeat(np.arange(rows.size), cells.size), np.tile(cells, rows.size))),
        shape=(rows.size, n_p),
    )
    Wsp.eliminate_zeros()
    pred = (Wsp @ st.Cs).tocsr()
    diff = abs(pred - side)
    scale = max(1.0, float(np.abs(side.data).max(initial=0.0)))
    if diff.nnz and float(diff.max()) > 1e-9 * scale:
        return None
    return rows + first, Wsp


def _distances(model: MilpModel, g: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray]:
    """Cheapest move cost from each robot's place to every place, and the search trees."""
    from scipy.sparse.csgraph import dijkstra

    assert model.start_places is not None
    d, pred = dijkstra(g, directed=True, indices=model.start_places, return_predecessors=True)
    return np.atleast_2d(d), np.atleast_2d(pred)


def _tree_paths(model: MilpModel, pred: np.ndarray, graph: MoveGraph, ends: np.ndarray):
    """Each robot's search-tree path to its end, when no place is entered twice.

    The cheapest case of the flow: the assignment's own shortest paths are
    already apart.  Returns the move columns' values, or ``None``.
    """
    st = model.structure
    assert st is not None and model.start_places is not None
    heads, tails = [], []
    for r, t in enumerate(ends):
        v = int(t)
        while v != model.start_places[r]:
            u = int(pred[r, v])
            if u < 0:
                return None
            heads.append(v)
            tails.append(u)
            v = u
    if not heads:
        return np.zeros(st.kept.size)
    h = np.asarray(heads)
    if np.unique(h).size != h.size:
        return None
    out = np.zeros(st.kept.size)
    out[graph.columns(np.asarray(tails), h)] = 1.0
    return out


def _near_paths(g: sp.csr_matrix, dist: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Places that may lie on a shortest path from robot ``r`` to ``ends[r]``, for some ``r``.

    A place on such a path has ``dist[r, p] + h(p) <= dist[r, ends[r]]``, with
    ``h`` the distance from ``p`` to the nearest end (one search on the
    reversed graph); a flow of the assignment's cost uses only shortest paths.
    """
    from scipy.sparse.csgraph import dijkstra

    h = dijkstra(g.T.tocsr(), directed=True, indices=np.unique(ends), min_only=True)
    need = dist[np.arange(ends.size), ends]
    tol = 1e-9 * max(1.0, float(need.max(initial=0.0)))
    return np.any(dist + h[None, :] <= need[:, None] + tol, axis=0)


def _marking_bounds(model: MilpModel) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of each place's final marking (places without a row keep ``m0``)."""
    st = model.structure
    assert st is not None and model.start_places is not None
    n_p = st.reach.size
    m0 = np.zeros(n_p)
    m0[model.start_places] = 1.0
    lo, hi = m0.copy(), m0.copy()
    t = st.touched
    lo[t] = m0[t] + model.row_lo[st.row_of[t]]
    hi[t] = m0[t] + model.row_hi[st.row_of[t]]
    return lo, hi


def _candidates(model: MilpModel, dist: np.ndarray, W: sp.csr_matrix, hi: np.ndarray):
    """``(robot, place)`` pairs the relaxation needs (module docstring: classes)."""
    st = model.structure
    assert st is not None and model.start_places is not None
    n_r, n_p = dist.shape
    reach = np.isfinite(dist).any(axis=0) & (hi >= 1.0 - _TOL)
    own = np.zeros(n_p, dtype=bool)  # a weight of its own in some row: every one kept
    own[np.unique(W.indices)] = True
    fixed = np.zeros(n_p, dtype=bool)  # a robot that cannot move (no marking row)
    fixed[model.start_places] = st.row_of[model.start_places] < 0
    plain = reach & ~own & ~fixed
    pairs_p = [np.flatnonzero((reach & own | fixed) & np.isfinite(dist[r])) for r in range(n_r)]
    keys = np.round(hi, 9)
    for key in np.unique(keys[plain]):
        members = np.flatnonzero(plain & (keys == key))
        for r in range(n_r):
            d = dist[r, members]
            fin = np.flatnonzero(np.isfinite(d))
            if fin.size > n_r:
                fin = fin[np.argpartition(d[fin], n_r - 1)[:n_r]]
            pairs_p[r] = np.concatenate([pairs_p[r], members[fin]])
    pairs_r = [np.full(pairs_p[r].size, r) for r in range(n_r)]
    return np.concatenate(pairs_r), np.concatenate(pairs_p)


def _relaxation(model, rows, W, dist, pr, pp, lo, hi) -> MilpModel:
    """The relaxation ``R`` as a :class:`MilpModel` (module docstring)."""
    st = model.structure
    assert st is not None and model.start_places is not None
    n_s = st.kept.size
    n_r, n_y = dist.shape[0], pr.size
    starts = model.start_places
    n_o = model.n_cols - n_s  # the model's non-move columns, after the y columns
    # robot rows: each robot ends on exactly one place
    robot = sp.csr_matrix((np.ones(n_y), (pr, np.arange(n_y))), shape=(n_r, n_y))
    # place rows: final marking within its bounds
    used, inv = np.unique(pp, return_inverse=True)
    place = sp.csr_matrix((np.ones(n_y), (inv, np.arange(n_y))), shape=(used.size, n_y))
    # side rows: W . (m - m0) = sum_y (W[p] - W[start(r)]) y
    Wc = W.tocsc()
    side_y = (Wc[:, pp] - Wc[:, starts[pr]]).tocsr()
    other = model.A[rows][:, n_s:]
    A = sp.vstack(
        [
            sp.hstack([robot, sp.csr_matrix((n_r, n_o))]),
            sp.hstack([place, sp.csr_matrix((used.size, n_o))]),
            sp.hstack([side_y, other]),
        ]
    ).tocsr()
    row_lo = np.concatenate([np.ones(n_r), lo[used], model.row_lo[rows]])
    row_hi = np.concatenate([np.ones(n_r), hi[used], model.row_hi[rows]])
    # rows of the model that read no move and are not in ``rows`` (clause rows)
    first = _first_side_row(model)
    rest = np.setdiff1d(np.arange(first, model.n_rows), rows)
    if rest.size:
        extra = model.A[rest]
        A = sp.vstack([A, sp.hstack([sp.csr_matrix((rest.size, n_y)), extra[:, n_s:]])]).tocsr()
        row_lo = np.concatenate([row_lo, model.row_lo[rest]])
        row_hi = np.concatenate([row_hi, model.row_hi[rest]])
    return MilpModel(
        **{
            **model.__dict__,
            "c": np.concatenate([dist[pr, pp], model.c[n_s:]]),
            "A": A,
            "row_lo": row_lo,
            "row_hi": row_hi,
            "col_lo": np.concatenate([np.zeros(n_y), model.col_lo[n_s:]]),
            "col_hi": np.concatenate([np.ones(n_y), model.col_hi[n_s:]]),
            "integrality": np.concatenate([np.ones(n_y), model.integrality[n_s:]]),
            "structure": None,
            "start_places": None,
            "implicant_splits": [],
        }
    )


def disjoint_flow(
    model: MilpModel, targets: np.ndarray, places: np.ndarray | None = None
) -> np.ndarray | None:
    """Cheapest firing from the robots' places to ``targets`` entering no place twice.

    Successive shortest paths on the place graph with every place split in
    an entry node and an exit node joined by an arc of capacity 1 (a robot
    starts on its place's exit node, so its own start is not an entry).
    ``places`` (a bool mask) restricts the moves to those between its places.
    Returns the move columns' values (0/1), or ``None`` when no such firing
    exists.
    """
    from scipy.sparse.csgraph import dijkstra

    st = model.structure
    assert st is not None and model.start_places is not None
    n_s, n_p = st.kept.size, st.reach.size
    S, T = 2 * n_p, 2 * n_p + 1
    n_n = 2 * n_p + 2
    ent = st.entered
    starts = model.start_places
    cols = np.arange(n_s)
    if places is not None:
        ent = ent[places[ent]]
        cols = cols[places[st.src] & places[st.dst]]
    src, dst = st.src[cols], st.dst[cols]
    tail = np.concatenate([ent, n_p + src, np.full(starts.size, S), n_p + targets])
    head = np.concatenate([n_p + ent, dst, n_p + starts, np.full(targets.size, T)])
    cost = np.concatenate([np.zeros(ent.size), model.c[cols], np.zeros(starts.size + targets.size)])
    move0 = ent.size
    n_a = tail.size
    # every arc and its reverse in one graph, built once; an arc that is not in the
    # residual graph gets an infinite weight (csgraph then never takes it)
    g = sp.csr_matrix(
        (np.arange(1, 2 * n_a + 1, dtype=float), (np.r_[tail, head], np.r_[head, tail])),
        shape=(n_n, n_n),
    )
    if g.nnz != 2 * n_a:
        return None  # parallel arcs: not a graph this construction handles
    slot_arc = g.data.astype(np.int64) - 1  # arc of each slot; >= n_a: a reverse arc
    fwd_slot = slot_arc < n_a
    arc = np.where(fwd_slot, slot_arc, slot_arc - n_a)
    flow = np.zeros(n_a, dtype=bool)
    pi = np.zeros(n_n)
    t_s, h_s = tail[arc], head[arc]
    c_s = np.where(fwd_slot, cost[arc], -cost[arc])
    for _ in range(starts.size):
        open_ = np.where(fwd_slot, ~flow[arc], flow[arc])
        # reduced costs; a forward slot goes tail -> head, a reverse one head -> tail
        red = np.where(fwd_slot, c_s + pi[t_s] - pi[h_s], c_s + pi[h_s] - pi[t_s])
        g.data = np.where(open_, np.maximum(red, 0.0), np.inf)
        d, pred = dijkstra(g, directed=True, indices=S, return_predecessors=True)
        if not np.isfinite(d[T]):
            return None
        v = T
        while v != S:
            u = int(pred[v])
            row = slice(g.indptr[u], g.indptr[u + 1])
            k = g.indptr[u] + int(np.flatnonzero(g.indices[row] == v)[0])
            flow[arc[k]] = fwd_slot[k]  # a forward arc fills, a reverse one empties
            v = u
        pi += np.minimum(d, d[T])
    out = np.zeros(n_s)
    out[cols] = flow[move0 : move0 + cols.size]
    return out


def solve_by_final_marking(
    model: MilpModel, backend_module, time_limit_s: float, mip_gap: float, stats: dict
):
    """The MILP's optimum through the relaxation ``R`` and a flow, or ``None``.

    Returns what :func:`rmpp.milp.solve._raw` returns (``(status, z,
    objective, gap, seconds)``) when the proof of the module docstring
    holds; ``stats`` then receives ``lp_bound`` (``R``'s bound), ``columns``
    (``R``'s columns) and ``final_marking = True``.  When ``R`` is
    infeasible, so is the model at every ``b`` (``R`` has a point for each
    of its plans, and no congestion rows): the status is ``"infeasible"`` and
    ``stats`` gets ``infeasible_every_b = True``.
    """
    t0 = time.perf_counter()
    if not final_marking_applies(model):
        return None
    found = marking_weights(model)
    if found is None:
        return None
    rows, W = found
    graph = move_graph(model)
    g = graph.costs
    dist, pred = _distances(model, g)
    lo, hi = _marking_bounds(model)
    st = model.structure
    assert st is not None and model.start_places is not None
    if np.any(lo[st.touched] > _TOL):
        return None  # a place that must end occupied: its class argument does not hold
    pr, pp = _candidates(model, dist, W, hi)
    if not _relaxation_pays(pr.size, st.kept.size):
        return None
    R = _relaxation(model, rows, W, dist, pr, pp, lo, hi)
    left = time_limit_s - (time.perf_counter() - t0)
    if left <= 0:
        return None
    # presolve off: it costs more than the whole solve on these small dense models
    status, zr, obj_r, gap_r, _ = backend_module.solve_raw(R, left, mip_gap, False)
    if status == "infeasible":
        # R holds a point for every plan of the model (the class argument), and it has
        # no congestion rows: no plan exists, whatever b
        stats["infeasible_every_b"] = True
        return "infeasible", None, float("nan"), float("nan"), time.perf_counter() - t0
    if status != "optimal" or zr is None:
        return None
    y = zr[: pr.size] > 0.5
    targets = pp[y]
    if targets.size != model.start_places.size or np.any(np.bincount(pr[y]) != 1):
        return None
    ends = np.empty(targets.size, dtype=np.int64)
    ends[pr[y]] = targets
    # R's other columns as the model's: HiGHS leaves an integer one within its
    # feasibility tolerance (1e-6) of an integer, and a plan's are integers (the
    # rows are checked below with the rounded values)
    other = zr[pr.size :].copy()
    whole = model.integrality[st.kept.size :] > 0
    other[whole] = np.rint(other[whole])
    # the assignment's own paths when they are apart; else the flow near the robots'
    # shortest paths, then (rarely) on every place
    z = None
    for places in ("tree", "near", None):
        if places == "tree":
            moves = _tree_paths(model, pred, graph, ends)
        else:
            mask = _near_paths(g, dist, ends) if places == "near" else None
            moves = disjoint_flow(model, targets, mask)
        if moves is None:
            continue
        z = np.concatenate([moves, other])
        obj = float(model.c @ z)
        if obj <= obj_r + _TOL * max(1.0, abs(obj_r)):
            break
        z = None  # robots must make way: the flow costs more than the assignment
    if z is None:
        return None
    act = model.A @ z
    scale = _TOL * max(1.0, float(np.abs(act).max(initial=0.0)))
    if np.any(act < model.row_lo - scale) or np.any(act > model.row_hi + scale):
        return None
    if np.any(z < model.col_lo - _TOL) or np.any(z > model.col_hi + _TOL):
        return None
    gap = gap_r if np.isfinite(gap_r) else 0.0
    bound = obj_r - gap * max(abs(obj_r), 1e-9)
    stats["lp_bound"], stats["columns"], stats["final_marking"] = bound, int(R.n_cols), True
    gap = max(0.0, (obj - bound) / max(abs(obj), 1e-9))
    return "optimal", z, obj, gap, time.perf_counter() - t0
