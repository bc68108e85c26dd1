"""Cells the planner's first region is sure to hold, found without a search.

The planner refuses a model too large for memory (:mod:`rmpp.model_size`)
on the size of the region it would be built over (:mod:`rmpp.reachability`);
on a very large map the searches that find that region take seconds.  This
module finds, with no search, a set of cells the first region holds whatever
the searches find: when that set alone is too large, the model would be
refused anyway, and the refusal comes at once.

Why the staircase cells are in the region (the argument relied on)
------------------------------------------------------------------
Distances here are the region's: moves on the undirected grid of cells a
robot may enter (passable cells and the robots' own), and no robot is pinned
(with pinned robots nothing is claimed).  A move distance is never shorter
than the Manhattan distance; along a *staircase* (a path whose every step
goes the same way in x, or in y, as the one from its start to its end) it
equals it.

Take a clause ``C`` of positive zones in the goal's CNF (none of them fixed
inactive by a unit ``!k``), its cells ``U_C`` (passable, some zone of ``C``
with ``P > 0``), and the pair (robot ``s``, cell ``u`` of ``U_C``) of least
Manhattan distance.  When a staircase of passable cells joins ``s`` to
``u``, ``d(S, U_C) = |s - u|_1`` (no pair is closer by Manhattan, and this
one is that close by moves), and every cell ``x`` on such a staircase has
``d_s(x) + d_u(x) = |s - u|_1`` (its two parts are staircases).  Those cells
(a dynamic programme over the box of ``s`` and ``u``: reachable from ``s``
by staircase, and reaching ``u``) are in the region of every budget the
planner tries:

* without a move bound passed (:mod:`rmpp.move_bound`), the region holds
  ``d_S(x) + d_R(x) <= M``, the zones of ``C`` are zones of ``R`` (they occur
  positively and are not fixed inactive), and the first budget is at least
  ``far``, the distance to the farthest needed zone, ``>= d(S, U_C)``;
* with one, when ``C`` is counted, the region holds
  ``d_{S_C}(x) + d_{U_C}(x) <= M - A_C``; the budget is at least the bound
  ``A`` and ``A - A_C >= d(S, U_C)`` (the assignment's robot for ``C`` makes
  at least that many moves, and the others cost at least ``A_C``); ``s`` is in
  ``S_C`` (it reaches ``U_C`` within that many moves).

So the cells are claimed for ``C`` when either case holds whatever the
searches find: ``U_C`` shares no cell with any other positive clause's (the
bound then counts ``C``: it is reachable and disjoint from every other
counted clause), or no two positive clauses have disjoint cells (the bound
then counts one clause at most, its ``rest`` is 0, and the planner builds
the region without it).

Budgets only grow from the first, and so do regions.  The union of these
cells (with the robots' own) is therefore a lower bound on the cells (and its adjacent pairs on the
moves) of every model the planner would build: a model estimate from it is
an optimistic one, and over the limit the real one is too.
"""

from __future__ import annotations

import itertools
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field

import numpy as np

from rmpp.boolean import CNF
from rmpp.environment import Cell, Environment
from rmpp.reachability import ZoneSupport, count_transitions, passable_cells

__all__ = ["RegionFloor", "region_floor"]

#: Robot-by-zone-cell pairs compared per zone at most; a zone beyond it adds no box
#: (the floor stays a lower bound, only a weaker one).
_MAX_PAIRS = 4_000_000


@dataclass(frozen=True)
class RegionFloor:
    """Cells every region the planner builds for a goal holds (module docstring).

    Attributes
    ----------
    cells:
        How many cells (robots' cells included).
    transitions:
        Transitions of the RMPN over those cells (two per adjacent pair).
    zones:
        The clauses whose staircases were counted (``"b"``, ``"(b | c)"``).
    mask:
        ``(W * H,)`` bool, the cells; ``None`` when there are none.
    """

    cells: int = 0
    transitions: int = 0
    zones: tuple[str, ...] = ()
    mask: np.ndarray | None = field(default=None, repr=False)


def _forward(free: np.ndarray) -> np.ndarray:
    """Cells of ``free`` (2-D bool) reachable from ``[0, 0]`` by steps of +1 row or column."""
    n_r, n_c = free.shape
    out = np.zeros_like(free)
    idx = np.arange(n_c)
    prev = np.zeros(n_c, dtype=bool)
    prev[0] = True  # the start enters row 0 at column 0
    for r in range(n_r):
        row = free[r]
        seed = row & prev
        # along the row: free cells after a seed with no blocked cell in between
        last_seed = np.maximum.accumulate(np.where(seed, idx, -1))
        last_block = np.maximum.accumulate(np.where(row, -1, idx))
        out[r] = row & (last_seed > last_block)
        prev = out[r]
    return out


def _staircase_cells(grid: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> np.ndarray | None:
    """Cells of the box of ``a`` and ``b`` (``(x, y)``) on a monotone path between them.

    ``None`` when no path from ``a`` to ``b`` of ``|a - b|_1`` steps through
    ``grid``'s True cells exists; otherwise a bool array over the box (rows
    ``min y..max y``, columns ``min x..max x``).
    """
    (ax, ay), (bx, by) = a, b
    x0, x1 = sorted((ax, bx))
    y0, y1 = sorted((ay, by))
    box = grid[y0 : y1 + 1, x0 : x1 + 1]
    # orient the box so that a is its first corner and b its last
    fx, fy = (
        (slice(None, None, -1) if ax > bx else slice(None)),
        (slice(None, None, -1) if ay > by else slice(None)),
    )
    oriented = box[fy, fx]
    fwd = _forward(oriented)
    if not fwd[-1, -1]:
        return None
    back = _forward(oriented[::-1, ::-1])[::-1, ::-1]
    return (fwd & back)[fy, fx]


def region_floor(
    env: Environment,
    starts: Sequence[Cell],
    cnf: CNF,
    support: ZoneSupport,
    *,
    tau_obs: float,
    avoid_cells: Collection[Cell] = (),
    pinned_cells: Collection[Cell] = (),
) -> RegionFloor:
    """A lower bound on the planner's region for ``cnf``, without a search.

    Parameters
    ----------
    env:
        The environment.
    starts:
        Robot cells.
    cnf:
        The goal in CNF.
    support:
        ``rmpp.reachability.zone_support(env)``.
    tau_obs, avoid_cells, pinned_cells:
        As for :func:`rmpp.planner.plan`; with pinned cells nothing is claimed.

    Returns
    -------
    RegionFloor
        All zero when no box qualifies (see the module docstring).
    """
    w, h = env.width, env.height
    if pinned_cells or not starts:
        return RegionFloor()
    positive = sorted(
        {
            tuple(sorted({ord(v) - ord("b") for v, _ in c}))
            for c in cnf.clauses
            if c and all(pos and not v.startswith("_") for v, pos in c)
        }
    )
    off = {ord(v) - ord("b") for v, pos in cnf.unit_values().items() if pos is False}
    if not positive:
        return RegionFloor()
    step = passable_cells(env, tau_obs, avoid_cells=avoid_cells)
    robots = np.asarray([y * w + x for x, y in starts], dtype=np.int64)
    step[robots] = True
    grid = step.reshape(h, w)
    # U_C of each clause, as the move bound has it (zone cells a robot may stand on)
    cells_of = {
        c: np.unique(support.cells[np.isin(support.zones, c) & step[support.cells]])
        for c in positive
    }
    disjoint_from_all = {
        c: all(
            np.intersect1d(cells_of[c], cells_of[o], assume_unique=True).size == 0
            for o in positive
            if o != c
        )
        for c in positive
    }
    # no two clauses with disjoint cells: the move bound counts one clause at most, so
    # its rest is 0 and the region is the plain one (module docstring)
    plain_only = not any(
        np.intersect1d(cells_of[c], cells_of[o], assume_unique=True).size == 0
        for c, o in itertools.combinations(positive, 2)
    )
    rx, ry = robots % w, robots // w
    floor = np.zeros((h, w), dtype=bool)
    counted = []
    for c in positive:
        mine = cells_of[c]
        if off & set(c) or mine.size == 0 or mine.size * robots.size > _MAX_PAIRS:
            continue
        if not (plain_only or disjoint_from_all[c]):
            continue  # the move bound may count it or not: nothing is sure
        ux, uy = mine % w, mine // w
        man = np.abs(rx[:, None] - ux[None, :]) + np.abs(ry[:, None] - uy[None, :])
        i, j = np.unravel_index(int(np.argmin(man)), man.shape)
        on = _staircase_cells(grid, (int(rx[i]), int(ry[i])), (int(ux[j]), int(uy[j])))
        if on is None:
            continue  # no monotone path: the move distance may exceed the Manhattan one
        x0, x1 = sorted((int(rx[i]), int(ux[j])))
        y0, y1 = sorted((int(ry[i]), int(uy[j])))
        floor[y0 : y1 + 1, x0 : x1 + 1] |= on
        names = [chr(ord("b") + k) for k in c]
        counted.append(names[0] if len(names) == 1 else "(" + " | ".join(names) + ")")
    box_mask = floor.reshape(-1)
    if not counted:
        return RegionFloor()
    box_mask[robots] = True
    return RegionFloor(
        cells=int(np.count_nonzero(box_mask)),
        transitions=count_transitions(w, h, box_mask),
        zones=tuple(counted),
        mask=box_mask,
    )
