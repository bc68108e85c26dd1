"""Corridor contraction: the planning MILP over a graph whose one-cell corridors are arcs.

In a warehouse almost every cell is an aisle cell with two neighbours, and
most of them can never be where a robot ends an optimal plan.  The MILP is
then built over a *contracted* graph: the cells that may hold a robot at the
end, or where paths branch, are *nodes*; every maximal chain of other cells
with exactly two neighbours becomes two arcs between the nodes at its ends
(one per direction).  A column of ``sigma`` is an arc; :class:`Contraction`
maps arc counts back to the RMPN's transitions, so the planner's flow
decomposition, the final marking and every reported figure are those of the
expanded firing vector.

Why the contracted MILP has the same optimum (exact, not a bound)
-------------------------------------------------------------------
Write ``R`` for the places with a nonzero weight of a zone the goal mentions
(the MILP sees the final marking ``m`` only through ``w_k . m`` on ``R``,
and ``0 <= m <= 1``), ``S`` for the robots' places, and assume every move
costs more than 0 (``1 + lambda_obs * (-w_obs) >= 1`` for
``lambda_obs >= 0``; contraction is off otherwise).  Take any optimal firing
vector at any congestion bound ``b`` (the argument never raises the entries
of a cell, so it holds for every ``b`` the congestion search tries, for a
fixed ``planner.b`` and for every implicant split).  Decompose it into token
paths, from a place that loses its robot to one that gains one, and cycles.

1. *No cycles, simple paths.*  A cycle, or a loop inside a path, can be
   removed: same marking, fewer entries, strictly lower cost.
2. *Paths touch R* (:mod:`rmpp.reachability`, point 1): a path with both
   ends outside ``R`` can be removed.
3. *A path that ends outside R ends near R.*  Let a path leave ``R`` for the
   last time at ``r`` and end at ``y`` outside ``R``, through ``z_1, ...,
   z_l = y``.  If some ``z_i`` (``i < l``) is empty at the end, stopping
   there instead of at ``y`` changes ``m`` only on two places of weight 0
   (``z_i`` gets the robot, ``y`` stays empty), keeps ``m <= 1`` and costs
   less.  So every ``z_i`` holds a robot at the end: either it held one at
   the start (a robot's place, ``m0 = 1``), or it is the end of another
   path, which ends outside ``R`` and so (point 2) starts in ``R``.  Those
   ends are distinct, so at most ``N_R`` of the ``z_i`` are not robots'
   places, ``N_R`` the number of robots that may move and start in ``R``:
   the distance from ``R`` to ``y``, counting a move into a robot's place
   as 0 and any other as 1, is at most ``N_R``.  With no robot in ``R``
   (the usual case) every path ends in ``R``.

Hence every place that gains a robot is in ``R`` or within that distance
``N_R`` of it (:func:`end_places`), and every path starts in ``S``.  Make all
those places nodes, together with every place whose moves in and out do not
go to the same two neighbours (junctions, dead ends, the neighbours of a
cell above ``tau_obs``, an avoided or a pinned cell: whatever makes the net
not symmetric there).  A path of step 1 enters a chain of other places from
one end and cannot stop or turn inside it (a turn revisits a place), so it
crosses the whole chain: the optimal firing vector is a sum of whole arcs,
an arc flow of the contracted MILP with the same cost.  Conversely every
arc flow expands to a firing vector of the RMPN with the same marking on the
nodes, an empty interior (``m = 0 <= 1``), the same cost and the same
entries.  The rows that carry over:

* marking ``0 <= m <= 1`` and the activation / ``J_P`` rows: on nodes only
  (the interior keeps ``m = m0 = 0``);
* moves and ``J_obs``: an arc costs the sum of its transitions' costs
  (length, plus ``lambda_obs`` times the entered cells' ``-w_obs``);
* ``tau_obs``, avoided and pinned cells: their transitions are not kept, so
  no chain passes through them;
* congestion ``Post sigma <= b``: a node's entries are the arcs ending in
  it; every interior place of a chain is entered once per use of either of
  its two arcs, so one row ``sigma(a) + sigma(reverse a) <= b`` per chain.

An arc from a node back to itself (a loop corridor) only carries cycles and
is left out.  When contraction would not shrink the model much (open maps:
few cells have two neighbours), :func:`contract` says so and the planner
builds the plain model (:func:`interior_places`, :data:`MIN_SHRINK`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = [
    "Contraction",
    "MIN_SHRINK",
    "MIN_TRANSITIONS",
    "contract",
    "end_places",
    "interior_places",
]

#: Contract only when it removes at least this share of the kept transitions.
#: Measured (``bench/bench_planner_large.py``, the same plans with
#: ``corridors=False`` and ``True``): the warehouse maps lose 75-90 % of their
#: move columns and solve 5-12 times faster; random open maps with 20 % blocked
#: cells lose 10-14 % and still solve 5-30 % faster; on obstacle-free open maps
#: (2-4 %) it makes no difference either way.  Below the threshold the model
#: keeps the RMPN's transitions, and with them structure reuse when robots move
#: (a contracted structure depends on the robots' cells).
MIN_SHRINK = 0.1
#: ... and only models with at least this many kept transitions (below it the
#: solve takes milliseconds either way).
MIN_TRANSITIONS = 500


@dataclass(frozen=True, eq=False, repr=False)
class Contraction:
    """The contracted move graph of a planning MILP.

    Attributes
    ----------
    nodes:
        ``(P,)`` bool, the places kept as nodes (every place a robot can
        start or end on, plus junctions); the others are interiors of chains
        or touched by no kept transition.
    interior:
        ``(P,)`` bool, the corridor interiors (:func:`interior_places`).
    src, dst:
        ``(A,)`` node place at each end of each arc.
    first:
        ``(A,)`` the RMPN transition each arc starts with.
    expand:
        ``(T, A)`` 0/1 matrix: ``sigma_rmpn = expand @ sigma_arcs``.
    chain:
        ``(A,)`` index of the corridor an arc runs along (its reverse arc has
        the same), ``-1`` for an arc of one move (no interior place).
    n_chains:
        Number of corridors with an interior (one congestion row each).
    """

    nodes: np.ndarray
    interior: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    first: np.ndarray
    expand: sp.csr_matrix
    chain: np.ndarray
    n_chains: int

    @property
    def n_arcs(self) -> int:
        return int(self.src.size)


def end_places(
    n_places: int,
    src: np.ndarray,
    dst: np.ndarray,
    relevant: np.ndarray,
    robots: np.ndarray,
    movable: np.ndarray,
) -> np.ndarray:
    """``(P,)`` bool: the places where a path of an optimal plan can end, and robots' places.

    ``relevant`` (``R``), ``robots`` (``m0 > 0``) and ``movable`` (robots that may
    move) are ``(P,)`` bool; ``src``/``dst`` the kept transitions.  Point 3 of the
    module docstring: ``R``, the robots' places, and the places within distance
    ``N_R`` of ``R`` along kept moves, a move into a robot's place counting 0.
    """
    out = relevant | robots
    n_r = int(np.count_nonzero(relevant & movable))
    if n_r == 0 or src.size == 0:
        return out
    from scipy.sparse.csgraph import dijkstra

    # the free moves weigh 1e-9, not 0: an explicit zero of a sparse matrix is an
    # edge for csgraph but easily dropped on the way (any sum below N_R + 1/4 is within)
    w = np.where(robots[dst], 1e-9, 1.0)
    g = sp.csr_matrix((w, (src, dst)), shape=(n_places, n_places))
    d = dijkstra(g, directed=True, indices=np.flatnonzero(relevant), min_only=True, limit=n_r + 0.5)
    return out | (d <= n_r + 0.25)


def _interior(n_places: int, src: np.ndarray, dst: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Places with moves to and from exactly the same two neighbours, not forced nodes.

    ``src`` must be sorted (the RMPN groups transitions by source, then
    destination), so a place's two out-neighbours are adjacent and ordered.
    """
    outdeg = np.bincount(src, minlength=n_places)
    indeg = np.bincount(dst, minlength=n_places)
    cand = (outdeg == 2) & (indeg == 2) & ~nodes
    c = np.flatnonzero(cand)
    if c.size == 0:
        return cand
    o_start = np.searchsorted(src, c)
    order = np.lexsort((src, dst))
    s_in, d_in = src[order], dst[order]
    i_start = np.searchsorted(d_in, c)
    same = (dst[o_start] == s_in[i_start]) & (dst[o_start + 1] == s_in[i_start + 1])
    cand[c[~same]] = False
    return cand


def interior_places(
    n_places: int,
    src: np.ndarray,
    dst: np.ndarray,
    forced: np.ndarray,
    *,
    min_shrink: float | None = None,
    min_transitions: int | None = None,
) -> np.ndarray | None:
    """``(P,)`` bool: the places that become corridor interiors, or ``None`` (no contraction).

    ``src``/``dst`` are the kept transitions (sorted by source, then
    destination), ``forced`` the places that must stay nodes
    (:func:`end_places`).  ``None`` unless there are at least
    ``min_transitions`` kept transitions and contraction removes at least
    ``min_shrink`` of them (``0, 0``: whenever some corridor exists;
    ``None``: :data:`MIN_TRANSITIONS`, :data:`MIN_SHRINK`).
    """
    min_shrink = MIN_SHRINK if min_shrink is None else min_shrink
    min_transitions = MIN_TRANSITIONS if min_transitions is None else min_transitions
    if src.size < max(min_transitions, 1):
        return None
    inner = _interior(n_places, src, dst, forced)
    n_in = int(np.count_nonzero(inner))
    # each interior place takes two transitions out of the model
    if n_in == 0 or 2 * n_in < min_shrink * src.size:
        return None
    return inner


def contract(
    n_places: int, t_src: np.ndarray, t_dst: np.ndarray, kept: np.ndarray, inner: np.ndarray
) -> Contraction:
    """Contract the corridors of the move graph given by the RMPN transitions ``kept``.

    Parameters
    ----------
    n_places:
        Places of the RMPN.
    t_src, t_dst:
        ``(T,)`` the RMPN's transitions (grouped by source, then destination).
    kept:
        Sorted indices of the transitions the MILP keeps.
    inner:
        ``(P,)`` bool, the corridor interiors (:func:`interior_places`).

    Returns
    -------
    Contraction
    """
    src, dst = t_src[kept], t_dst[kept]
    key = t_src.astype(np.int64) * n_places + t_dst  # sorted: transitions by (src, dst)
    c = np.flatnonzero(inner)
    first_out = np.searchsorted(src, c)
    nb0 = np.full(n_places, -1, dtype=np.int64)
    nb1 = np.full(n_places, -1, dtype=np.int64)
    nb0[c], nb1[c] = dst[first_out], dst[first_out + 1]

    direct = np.flatnonzero(~inner[src] & ~inner[dst])
    walk = np.flatnonzero(~inner[src] & inner[dst])
    n_direct, n_walk = direct.size, walk.size
    # walkers step along their corridors in lockstep until they reach a node
    w_id = [np.arange(n_walk)]
    w_tr = [kept[walk]]
    prev, cur = src[walk].copy(), dst[walk].copy()
    low = cur.copy()  # smallest interior place: names the corridor
    act = np.arange(n_walk)
    while act.size:
        p, q = prev[act], cur[act]
        nxt = np.where(nb0[q] != p, nb0[q], nb1[q])
        w_id.append(act)
        w_tr.append(np.searchsorted(key, q * n_places + nxt))
        prev[act], cur[act] = q, nxt
        low[act] = np.minimum(low[act], np.where(inner[nxt], nxt, low[act]))
        act = act[inner[nxt]]
    ends = cur
    loop = ends == src[walk]  # a corridor back to its own node only carries cycles
    keep_w = np.flatnonzero(~loop)
    renum = np.full(n_walk, -1, dtype=np.int64)
    renum[keep_w] = n_direct + np.arange(keep_w.size)
    ids = np.concatenate(w_id)
    trs = np.concatenate(w_tr)
    ok = renum[ids] >= 0
    n_arcs = n_direct + keep_w.size
    arc_rows = np.concatenate([kept[direct], trs[ok]])
    arc_cols = np.concatenate([np.arange(n_direct), renum[ids[ok]]])
    expand = sp.csr_matrix(
        (np.ones(arc_rows.size), (arc_rows, arc_cols)), shape=(t_src.size, n_arcs)
    )
    names, chain_w = np.unique(low[keep_w], return_inverse=True)
    chain = np.concatenate([np.full(n_direct, -1, dtype=np.int64), chain_w.astype(np.int64)])
    nodes = np.zeros(n_places, dtype=bool)
    nodes[src], nodes[dst] = True, True
    nodes &= ~inner
    return Contraction(
        nodes=nodes,
        interior=inner,
        src=np.concatenate([src[direct], src[walk][keep_w]]),
        dst=np.concatenate([dst[direct], ends[keep_w]]),
        first=np.concatenate([kept[direct], kept[walk][keep_w]]),
        expand=expand,
        chain=chain,
        n_chains=int(names.size),
    )
