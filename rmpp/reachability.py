"""Which cells can matter to a plan: the move-budget region of the planning MILP.

The planner builds its MILP over a *region* of the grid rather than every
reachable cell.  This module computes that region; :mod:`rmpp.planner`
decides how large it must be (the move budget) and when the answer on it is
the answer on the whole grid.

Why a region is enough (the argument the planner relies on)
-----------------------------------------------------------
Write ``R`` for the *relevant* cells: those with a positive probability of
belonging to a zone the goal mentions, except that a zone the goal fixes
inactive (a unit clause ``!k`` of its CNF, as in ``b & !k``) contributes only
the cells of it where a robot that may move stands.  The MILP (``docs/method.md``
section 3) depends on the final marking ``m`` only through the goal zones'
weights ``w_k . m`` (zero outside the zones) and the bounds ``0 <= m <= 1``;
every move costs at least 1 (``1 + lambda_obs * (-w_obs) >= 1``) and the
congestion ``b`` and ``J_obs`` only grow with moves.

1. *Paths touch R.*  Decompose an optimal firing vector into token paths
   (from a cell that loses a robot to one that gains one) and cycles.  A
   cycle can be removed (same marking, fewer moves), so there is none.  A
   path whose two ends are both outside ``R`` can be removed too.  Its start
   held a robot, so (outside ``R``) it has weight 0 in every goal zone; its
   end has weight 0 in every zone but the ones fixed inactive.  Removing the
   path keeps a robot on the start and leaves the end empty (both within
   ``0..1``), which changes nothing for the other zones and only *lowers*
   the robots on a zone fixed inactive: its rows (``w_k . m >= tau_P +
   margin``, at most ``k - 1`` robots on a set of weak cells, strong cells
   empty) stay satisfied, and its ``J_P`` piece ``-w_k . m`` (the zone
   appears in no other piece once fixed) can only drop.  Cost and congestion
   drop too, so every path of an optimal plan starts or ends in ``R``.

   Why only zones fixed *inactive*, not every zone the goal has only
   negated (``b | !c``): such a zone keeps its indicator ``x_c``, tied to
   the activation both ways (``x_c = 1`` iff ``w_c . m <= tau_P``, ``x_c =
   0`` iff ``w_c . m >= tau_P + margin``).  Removing a robot from a cell of
   an active ``c`` may leave ``w_c . m`` strictly between the two, a marking
   the MILP accepts with neither value, so the removal argument fails there
   (and such a plan may use an empty cell of ``c``, however unlikely); those
   zones keep all their cells in ``R``.
2. *Paths are short.*  If some feasible plan costs ``C`` and the terms other
   than moves are at least ``L``, an optimal plan makes at most
   ``M = floor(C - L)`` moves in all, so each path has at most ``M`` moves.

Hence every cell ``x`` an optimal plan uses satisfies ``d_S(x) + d_R(x) <= M``
(on a path from a start to a cell of ``R``) or ``d_SR(x) <= M`` (on a path
from a start in ``R``), where ``d_S``, ``d_R``, ``d_SR`` are move distances
from the robots' cells, from ``R`` and from the robots' cells inside ``R``.
The distances here are taken on the undirected grid of cells a robot may
enter (plus the robots' own cells), never longer than the directed ones, so
the region is a superset of what the argument needs.  A region whose
searches all ran out before ``M`` (``complete``) holds every cell any
optimal plan can use, whatever the budget.

3. *The other paths take their share.*  With a lower bound ``A`` on the
   moves of the paths other than the one through ``x`` (the goal's clauses
   of positive zones need distinct robots, :mod:`rmpp.move_bound`), that
   path has at most ``M - A`` moves; a path ending in the cells ``U_C`` of a
   counted clause leaves only the assignment ``A_C`` of the other clauses
   to the rest, so ``d_{S_C}(x) + d_{U_C}(x) <= M - A_C`` (``S_C`` the
   robots within ``M - A_C`` moves of ``U_C``).  ``budget_region(bound=...)``
   is the union of these sets with the one above for ``M - A``.

Inside the region the MILP may contract one-cell corridors
(:mod:`rmpp.milp.corridors`), by the same kind of argument: points 1 and 2,
and that a path ending outside ``R`` ends within ``N_R`` moves of it.

Everything is vectorised over frontier arrays: the work is proportional to
the cells reached, not to the grid (a 5000 x 5000 map with 10 robots costs
what their neighbourhood costs), and the loop runs in Python between numpy
calls, so Ctrl-C acts at once.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rmpp.environment import Cell, Environment

if TYPE_CHECKING:
    from rmpp.move_bound import MoveBound

__all__ = [
    "Region",
    "passable_cells",
    "move_distances",
    "budget_region",
    "zone_distances",
    "count_transitions",
    "clear_searches",
    "ZoneSupport",
    "zone_support",
]

#: Distance of a cell not reached (within the limit) by a search.
UNREACHED = np.iinfo(np.int32).max


def _flat(env: Environment, cells: Collection[Cell]) -> np.ndarray:
    out = [y * env.width + x for x, y in cells if env.in_grid((x, y))]
    return np.unique(np.asarray(out, dtype=np.int64))


@dataclass(frozen=True)
class ZoneSupport:
    """Where the zones have a positive probability, as a sparse list.

    Large maps have few zone cells: every whole-grid pass over the
    ``(H, W, Nz)`` zone array costs what the map costs, so the planner's
    preliminaries read this list instead (one pass to build it).

    Attributes
    ----------
    n_cells:
        ``W * H``.
    cells, zones:
        Flat cell index and 0-based zone of every ``P[cell, zone] > 0``.
    """

    n_cells: int
    cells: np.ndarray
    zones: np.ndarray

    def mask(self, zones: Collection[int]) -> np.ndarray:
        """``(W * H,)`` bool: cells with a positive probability of one of ``zones``."""
        out = np.zeros(self.n_cells, dtype=bool)
        pick = np.isin(self.zones, np.asarray(sorted({int(k) for k in zones}), dtype=np.int64))
        out[self.cells[pick]] = True
        return out


#: Zone probabilities read per block by :func:`zone_support`.
_SUPPORT_BLOCK = 1 << 22


def zone_support(env: Environment) -> ZoneSupport:
    """The :class:`ZoneSupport` of ``env``'s zone probabilities (one pass over them)."""
    nz = max(env.zone_prob.shape[2], 1)
    values = env.zone_prob.reshape(-1)
    # in blocks: most of a large map has no zone, and a block with none costs one any();
    # a flatnonzero of the whole float array was 4x slower (0.8 s on 5000 x 5000 x 4)
    found = []
    for lo in range(0, values.size, _SUPPORT_BLOCK):
        block = values[lo : lo + _SUPPORT_BLOCK]
        if block.any():
            found.append(np.flatnonzero(block > 0.0) + lo)
    flat = np.concatenate(found) if found else np.zeros(0, dtype=np.int64)
    return ZoneSupport(n_cells=env.width * env.height, cells=flat // nz, zones=flat % nz)


def enterable(obstacle_prob: np.ndarray, tau_obs: float) -> np.ndarray:
    """Where a robot may enter by the obstacle rule: not certain, probability <= ``tau_obs``."""
    return (obstacle_prob < 1.0) & (obstacle_prob <= tau_obs)


def passable_cells(
    env: Environment,
    tau_obs: float,
    *,
    avoid_cells: Collection[Cell] = (),
    pinned_cells: Collection[Cell] = (),
) -> np.ndarray:
    """``(W * H,)`` bool: cells a robot may enter in this plan.

    Not a certain obstacle, obstacle probability at most ``tau_obs``, not
    avoided and not pinned (the MILP's rule for kept transitions).
    """
    ok = enterable(env.obstacle_prob.reshape(-1), tau_obs)
    ok[_flat(env, avoid_cells)] = False
    ok[_flat(env, pinned_cells)] = False
    return ok


def move_distances(
    width: int,
    height: int,
    passable: np.ndarray,
    sources: np.ndarray,
    limit: int,
    *,
    targets: np.ndarray | None = None,
    enough: int = 0,
) -> tuple[np.ndarray, bool]:
    """Breadth-first move distances from ``sources`` over ``passable`` cells.

    Parameters
    ----------
    width, height:
        Grid size in cells.
    passable:
        ``(W * H,)`` bool, the cells the search may step into.
    sources:
        Flat indices of the cells at distance 0 (passable or not).
    limit:
        Largest distance searched.
    targets, enough:
        Stop as well once ``enough`` of the flat cells ``targets`` have a
        distance (the rest are then :data:`UNREACHED` whatever their distance).

    Returns
    -------
    (dist, exhausted)
        ``dist`` is ``(W * H,)`` int32 with :data:`UNREACHED` beyond ``limit``;
        ``exhausted`` is True when the search ran out of cells before
        ``limit`` (a larger limit would reach nothing more).
    """
    n = width * height
    if n <= _WHOLE_SEARCH_CELLS:
        key = _search_key(width, height, passable, sources)
        got = _SEARCHES.get(key)  # a search from the same cells, with another limit
        if got is not None or limit * _CELLS_PER_LEVEL >= n:
            return _whole_search(width, height, passable, sources, limit, targets, enough, key)
    dist = np.full(n, UNREACHED, dtype=np.int32)
    front = np.unique(np.asarray(sources, dtype=np.int64))
    dist[front] = 0
    d = 0
    stop = targets is not None and enough > 0
    while front.size and d < limit:
        if stop and np.count_nonzero(dist[targets] != UNREACHED) >= enough:
            return dist, False
        d += 1
        new = []
        for nb in _shifts(front, width, n):
            nb = nb[passable[nb] & (dist[nb] == UNREACHED)]
            dist[nb] = d  # before the next direction: each cell joins the front once
            new.append(nb)
        front = np.concatenate(new)
    return dist, front.size == 0


#: Grids up to this many cells are searched in one compiled breadth-first pass
#: when the limit is long enough (below); larger ones level by level, whose cost
#: follows the cells reached, not the grid.
_WHOLE_SEARCH_CELLS = 1 << 19
#: The compiled pass costs about 70 ns per grid cell (4.5 ms on 256 x 256), a level
#: of the level-by-level search 60-110 us whatever its front (its Python loop and
#: four shifted copies): so the compiled pass is taken when ``limit`` times this
#: reaches the grid's cells (from a limit of 44 on 256 x 256, 37 on 164 x 340).
_CELLS_PER_LEVEL = 1500
_GRID_GRAPHS: dict[tuple, object] = {}


def _grid_graph(width: int, height: int, passable: np.ndarray):
    """CSR arrays (row-sorted) of the moves into passable cells, and a row for a super source."""
    key = (width, height, passable.tobytes())
    got = _GRID_GRAPHS.get(key)
    if got is None:
        n = width * height
        idx = np.arange(n, dtype=np.int32)
        x = idx % width
        # each cell's neighbours in ascending order (down, left, right, up): the rows of
        # the CSR come out sorted, with no sort of the arcs (a lexsort was 4x slower)
        nb = np.stack([idx - width, idx - 1, idx + 1, idx + width], axis=1)
        ok = np.stack([idx >= width, x > 0, x < width - 1, idx < n - width], axis=1)
        ok[ok] = passable[nb[ok]]
        indptr = np.zeros(n + 2, dtype=np.int32)
        np.cumsum(ok.sum(axis=1), out=indptr[1 : n + 1])
        indptr[n + 1] = indptr[n]
        got = (indptr, nb[ok])
        _keep(_GRID_GRAPHS, key, got, 4)  # a plan's searches use a few masks of one map
    return got


_CACHE_LOCK = threading.Lock()


def _keep(cache: dict, key: tuple, value, size: int) -> None:
    """Store ``value`` in ``cache``, dropping the oldest entries beyond ``size`` (plans
    may run in threads: the eviction must not race another thread's)."""
    with _CACHE_LOCK:
        cache[key] = value
        while len(cache) > size:
            cache.pop(next(iter(cache)))


def _search_key(width: int, height: int, passable: np.ndarray, sources) -> tuple:
    src = np.unique(np.asarray(sources, dtype=np.int64)).astype(np.int32)
    return (width, height, passable.tobytes(), src.tobytes())


def _whole_search(width, height, passable, sources, limit, targets, enough, key=None):
    """:func:`move_distances` by one compiled breadth-first search (:func:`_levels`).

    The untruncated distances of a search are kept for the next few calls:
    a plan searches from the same cells more than once (a clause's cells for
    the move bound, then for its region, with each region round's limits),
    and a kept search answers any limit.
    """
    key = _search_key(width, height, passable, sources) if key is None else key
    got = _SEARCHES.get(key)
    if got is None:
        got = _levels(width, height, passable, np.frombuffer(key[3], dtype=np.int32))
        _keep(_SEARCHES, key, got, 8)
    full, far = got
    if targets is not None and enough > 0:
        td = np.sort(full[np.asarray(targets, dtype=np.int64)])
        if td.size >= enough and td[enough - 1] < limit:
            stop = int(td[enough - 1])  # the level-by-level search stops after this level
            return np.where(full > stop, UNREACHED, full).astype(np.int32, copy=False), False
    return np.where(full > limit, UNREACHED, full).astype(np.int32, copy=False), far < limit


#: Untruncated distances of recent compiled searches, by grid, mask and sources.
_SEARCHES: dict[tuple, tuple[np.ndarray, int]] = {}


def clear_searches() -> None:
    """Forget the kept searches and grid graphs (:func:`rmpp.planner.clear_model_cache`)."""
    with _CACHE_LOCK:
        _SEARCHES.clear()
        _GRID_GRAPHS.clear()


def _levels(width: int, height: int, passable: np.ndarray, src: np.ndarray):
    """Distances from the cells ``src`` over ``passable`` (:data:`UNREACHED` where none),
    and the largest one.

    The search's order lists the cells level by level, each cell's children in
    one run and the runs in their parents' order.  So the children of the first
    ``e`` cells of the order fill positions ``1 .. C[e - 1]`` (``C`` the running
    count of children along the order), and the level after one ending before
    position ``e`` ends before ``1 + C[e - 1]``: one scalar step per level.
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import breadth_first_order

    n = width * height
    indptr, indices = _grid_graph(width, height, passable)
    ptr = indptr.copy()
    ptr[n + 1] = indptr[n] + src.size
    g = sp.csr_matrix(
        (np.ones(int(ptr[-1])), np.concatenate([indices, src]), ptr), shape=(n + 1, n + 1)
    )
    order, pred = breadth_first_order(g, n, directed=True, return_predecessors=True)
    children = np.bincount(pred[order[1:]], minlength=n + 1)[order]
    filled = np.cumsum(children)
    ends = [1]  # level 0 is the super source alone, at position 0
    while ends[-1] < order.size:
        nxt = 1 + int(filled[ends[-1] - 1])
        if nxt <= ends[-1]:
            break
        ends.append(nxt)
    level = np.repeat(np.arange(len(ends), dtype=np.int32), np.diff(ends, prepend=0))
    dist = np.full(n, UNREACHED, dtype=np.int32)
    dist[order[1:]] = level[1:] - 1
    dist.setflags(write=False)  # shared by the calls that find it in _SEARCHES
    return dist, len(ends) - 2


def _shifts(front: np.ndarray, width: int, n: int):
    """The front's neighbours, one array per direction (each free of repeats).

    A shift is one-to-one, so each array repeats no cell; marking each
    direction's new cells before the next one is read keeps the new front
    free of repeats without sorting (``np.unique`` was half the search time).
    """
    x = front % width
    yield front[x > 0] - 1
    yield front[x < width - 1] + 1
    yield front[front >= width] - width
    yield front[front < n - width] + width


@dataclass(frozen=True)
class Region:
    """The cells a plan's MILP is built over.

    Attributes
    ----------
    mask:
        ``(W * H,)`` bool, the cells of the region (robots' cells included).
    budget:
        The move budget ``M`` the region was built for.
    complete:
        True when the region holds every cell an optimal plan can use,
        whatever the budget (every search ran out before ``M``).
    n_cells:
        Number of cells in ``mask``.
    """

    mask: np.ndarray
    budget: int
    complete: bool

    @property
    def n_cells(self) -> int:
        return int(np.count_nonzero(self.mask))


def budget_region(
    env: Environment,
    starts: Sequence[Cell],
    zones: Collection[int],
    budget: int,
    *,
    tau_obs: float,
    avoid_cells: Collection[Cell] = (),
    pinned_cells: Collection[Cell] = (),
    inactive: Collection[int] = (),
    bound: MoveBound | None = None,
    support: ZoneSupport | None = None,
) -> Region:
    """The cells an optimal plan making at most ``budget`` moves can use.

    Parameters
    ----------
    env:
        The environment.
    starts:
        Robot cells.
    zones:
        0-based indices of the zones the goal mentions.
    budget:
        Largest total number of moves (see the module docstring).
    tau_obs, avoid_cells, pinned_cells:
        As for :func:`rmpp.planner.plan`.
    inactive:
        The zones of ``zones`` the goal fixes inactive (unit clauses ``!k``):
        their cells are relevant only where a robot that may move stands (see
        the module docstring).
    bound:
        Lower bounds on the moves of the paths other than the one through a
        cell (:func:`rmpp.move_bound.goal_move_bound`); ``None``: none.
    support:
        ``zone_support(env)`` when the caller has it (built here otherwise).

    Returns
    -------
    Region
        Without ``bound``: ``{x : d_S(x) + d_R(x) <= M} | {x : d_SR(x) <= M}``
        plus the robots' and pinned cells (``M = budget``).  With it, the
        union of that set for ``M = budget - bound.total`` (a path ending
        outside every counted clause's cells) and, per counted clause ``C``,
        ``{x : d_{S_C}(x) + d_{U_C}(x) <= budget - bound.without[C]}`` (a
        path ending in ``U_C``; ``S_C`` the robots that can reach ``U_C``
        within that many moves), see :mod:`rmpp.move_bound`.
    """
    w, h = env.width, env.height
    passable = passable_cells(env, tau_obs, avoid_cells=avoid_cells, pinned_cells=pinned_cells)
    pinned = _flat(env, pinned_cells)
    start_flat = _flat(env, starts)
    movable = np.setdiff1d(start_flat, pinned)
    support = zone_support(env) if support is None else support
    off = sorted({int(k) for k in inactive} & {int(k) for k in zones})
    cols = sorted({int(k) for k in zones} - set(off))
    relevant = support.mask(cols)
    if off:  # a zone fixed inactive: only the robots on it have somewhere to go
        on_off = support.mask(off)
        relevant[movable] |= on_off[movable]
    # robots' cells are stepping stones too (a robot may leave a cell nobody may enter)
    step = passable.copy()
    step[movable] = True
    r_cells = np.flatnonzero(relevant & step)
    mask = np.zeros(w * h, dtype=bool)
    complete = True
    if movable.size and r_cells.size:
        rest = 0 if bound is None or not bound.cells else bound.total
        free = int(budget) - rest
        if free >= 0:
            d_s, ex_s = move_distances(w, h, step, movable, free)
            d_r, ex_r = move_distances(w, h, step, r_cells, free)
            d_sr, ex_sr = move_distances(w, h, step, movable[relevant[movable]], free)
            complete = _ellipse(mask, d_s, d_r, free) and ex_s and ex_r and ex_sr
            mask |= d_sr <= free
        else:
            complete = False
        if rest:
            assert bound is not None
            complete &= _clause_ellipses(mask, w, h, step, movable, bound, int(budget))
    mask[start_flat] = True
    mask[pinned] = True
    return Region(mask=mask, budget=int(budget), complete=complete)


def _ellipse(mask: np.ndarray, d_a: np.ndarray, d_b: np.ndarray, limit: int) -> bool:
    """Mark ``d_a + d_b <= limit`` in ``mask``; True when that test cut no reached cell."""
    both = np.flatnonzero((d_a != UNREACHED) & (d_b != UNREACHED))
    within = d_a[both].astype(np.int64) + d_b[both] <= limit
    mask[both[within]] = True
    # a larger budget adds nothing once the searches have run dry and this cut nothing
    return bool(np.all(within))


def _clause_ellipses(
    mask: np.ndarray,
    w: int,
    h: int,
    step: np.ndarray,
    movable: np.ndarray,
    bound: MoveBound,
    budget: int,
) -> bool:
    """Add the cells of paths ending in a counted clause's cells; True when complete."""
    complete = True
    for cells, without in zip(bound.cells, bound.without):
        limit = budget - int(without)
        if limit < 0:
            complete = False
            continue
        d_c, ex_c = move_distances(w, h, step, cells, limit)
        # the robots that can end in U_C within the limit (a search that ran dry
        # before the limit left out only robots that can never get there)
        src = movable[d_c[movable] <= limit]
        if src.size == 0:
            complete &= ex_c
            continue
        d_s, ex_s = move_distances(w, h, step, src, limit)
        complete &= _ellipse(mask, d_s, d_c, limit) and ex_s and ex_c
    return complete


def count_transitions(width: int, height: int, cells: np.ndarray) -> int:
    """Transitions of the RMPN over ``cells`` (``(W * H,)`` bool): two per adjacent pair."""
    g = cells.reshape(height, width)
    pairs = np.count_nonzero(g[:, :-1] & g[:, 1:]) + np.count_nonzero(g[:-1, :] & g[1:, :])
    return 2 * int(pairs)


def zone_distances(
    env: Environment,
    starts: Sequence[Cell],
    zones: Collection[int],
    *,
    tau_obs: float,
    avoid_cells: Collection[Cell] = (),
    pinned_cells: Collection[Cell] = (),
    support: ZoneSupport | None = None,
    enough: Callable[[dict[int, int], int], bool] | None = None,
) -> dict[int, int]:
    """Moves from the robots to each zone: ``min_{x in zone k} d_S(x)`` per zone ``k``.

    The planner's first move budget starts from these (:mod:`rmpp.planner`): a
    goal that needs zone ``k`` active needs at least that many moves, so smaller
    budgets would be tried in vain.  ``tau_obs``, ``avoid_cells`` and
    ``pinned_cells`` say which cells a robot may enter (:func:`passable_cells`);
    ``support`` is the zones' cells when already found (:func:`zone_support`).
    ``enough(found, d)``, when given, is asked at distance 0 and whenever a
    zone is first reached (at distance ``d``, ``found`` the zones within
    ``d``); True stops the search there.

    Returns
    -------
    dict
        Zone index -> moves (cells, 4-connected) from the nearest robot that may
        move to the nearest cell where the zone has a positive probability;
        zones no robot can reach (or absent) are left out, and so are the
        zones beyond the distance where ``enough`` stopped the search.  The
        search stops once every zone is reached.
    """
    w, h = env.width, env.height
    cols = sorted(int(k) for k in zones)
    if not cols:
        return {}
    passable = passable_cells(env, tau_obs, avoid_cells=avoid_cells, pinned_cells=pinned_cells)
    movable = np.setdiff1d(_flat(env, starts), _flat(env, pinned_cells))
    support = zone_support(env) if support is None else support
    bits = np.zeros(w * h, dtype=np.uint32)
    for i, k in enumerate(cols):  # bit i: zone cols[i]
        bits[support.cells[support.zones == k]] |= np.uint32(1 << i)
    standable = passable.copy()
    standable[movable] = True
    wanted = int(np.bitwise_or.reduce(bits[standable]))
    out: dict[int, int] = {}
    if movable.size == 0 or wanted == 0:
        return out
    seen = np.zeros(w * h, dtype=bool)
    front = movable
    seen[front] = True
    hit, d = 0, 0
    n = w * h
    while front.size:
        found = int(np.bitwise_or.reduce(bits[front])) & ~hit
        if found:
            hit |= found
            for i, k in enumerate(cols):
                if found >> i & 1:
                    out[k] = d
            if hit == wanted:
                break
        if (found or d == 0) and enough is not None and enough(dict(out), d):
            break
        nxt: list[np.ndarray] = []
        for nb in _shifts(front, w, n):
            nb = nb[passable[nb] & ~seen[nb]]
            seen[nb] = True
            nxt.append(nb)
        front = np.concatenate(nxt)
        d += 1
    return out
