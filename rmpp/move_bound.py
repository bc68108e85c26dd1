"""A lower bound on the moves a goal needs, from the clauses that need a robot in a zone.

The move-budget region (:mod:`rmpp.reachability`) keeps a cell ``x`` when a
path through it fits the budget ``M`` (``d_S(x) + d_R(x) <= M``), as if that
path were the plan's only one.  When the goal needs robots in several zones
far apart, the other paths use up most of ``M`` and that test keeps almost
every cell of a large map.  This module bounds the moves of the other paths.

Why the bound holds (the argument the planner relies on)
--------------------------------------------------------
Take the CNF clauses whose literals are all positive zones, ``(k1 | k2 | ...)``.
The MILP (``docs/method.md`` section 3) satisfies such a clause only with some
``x_k = 1``, hence ``w_k . m <= tau_P < 0``: some robot ends on a cell where
``P[., k] > 0``.  Write ``U_C`` for the cells where a robot may end (cells it
may enter, robots' own cells) with a positive probability of a zone of clause
``C``.  Choose clauses whose sets ``U_C`` are pairwise disjoint: a robot ends
on one cell, so each chosen clause has its own robot, and robot ``r`` serving
``C`` makes at least ``d(s_r, U_C)`` moves (the distance on the undirected
grid of cells a robot may enter, never longer than the directed one).  Hence

* every plan makes at least ``total`` moves, the least-cost assignment of
  distinct robots to the chosen clauses (a dynamic programme over subsets of them);
* the paths other than any one path make at least ``rest`` moves: the one
  path ends on one cell, so it serves at most one chosen clause ``C``, and the
  others are served by other robots; ``rest = min_C`` of the assignment of
  the chosen clauses without ``C`` (the paths are those of a flow
  decomposition of ``sigma``, whose lengths add up to the moves).

So a plan making at most ``M`` moves uses only cells ``x`` with
``d_S(x) + d_R(x) + rest <= M`` (or ``d_SR(x) + rest <= M``): the region of
budget ``M - rest`` (:func:`rmpp.reachability.budget_region`, its ``rest``).
Clauses with a negated zone or an auxiliary variable give no bound (they can
hold with nobody moving) and are left out; so are zones nobody can reach
(the MILP then says the goal is infeasible; the bound is 0).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np

from rmpp.boolean import CNF
from rmpp.environment import Cell, Environment
from rmpp.reachability import (
    UNREACHED,
    ZoneSupport,
    move_distances,
    passable_cells,
    zone_support,
)

__all__ = ["MoveBound", "assignment_cost", "goal_move_bound"]


@dataclass(frozen=True)
class MoveBound:
    """Lower bounds on the moves of every plan for a goal.

    Attributes
    ----------
    total:
        Every plan makes at least this many moves.
    rest:
        Whatever single path of a plan is taken out, the others make at
        least this many moves (``rest <= total``).
    clauses:
        How many clauses (pairwise disjoint zone cells) the bounds count.
    cells:
        Per counted clause ``C``, the flat indices of ``U_C``.
    without:
        Per counted clause ``C``, the least moves of serving the other counted
        clauses (the assignment without ``C``): a plan whose path through a
        cell ends in ``U_C`` makes at least that many moves on its other paths.
    """

    total: int = 0
    rest: int = 0
    clauses: int = 0
    cells: tuple[np.ndarray, ...] = ()
    without: tuple[int, ...] = ()


def _flat(env: Environment, cells: Collection[Cell]) -> np.ndarray:
    out = [y * env.width + x for x, y in cells if env.in_grid((x, y))]
    return np.unique(np.asarray(out, dtype=np.int64))


#: Up to this many clauses the assignment is a dynamic programme over subsets of
#: them (no import of ``scipy.optimize``, about 0.3 s of CPU in a fresh process).
_DP_ROWS = 8


def assignment_cost(cost: np.ndarray) -> float:
    """Least cost of giving each row its own column (``inf`` when impossible)."""
    k, n_col = cost.shape
    if k == 0:
        return 0.0
    if k > n_col:
        return float("inf")
    if k <= _DP_ROWS:
        # best[mask]: least cost of serving the rows in mask with the columns seen so far
        best = np.full(1 << k, np.inf)
        best[0] = 0.0
        masks = np.arange(1 << k)
        for j in range(n_col):
            before = best.copy()  # each column serves one row at most
            for i in range(k):
                bit = 1 << i
                src = masks[(masks & bit) == 0]
                np.minimum.at(best, src | bit, before[src] + cost[i, j])
        return float(best[-1])
    from scipy.optimize import linear_sum_assignment

    big = 1e12
    finite = np.where(np.isfinite(cost), cost, big)
    r, c = linear_sum_assignment(finite)
    val = float(finite[r, c].sum())
    return float("inf") if val >= big else val


def goal_move_bound(
    env: Environment,
    starts: Sequence[Cell],
    cnf: CNF,
    *,
    tau: float,
    tau_obs: float,
    avoid_cells: Collection[Cell] = (),
    pinned_cells: Collection[Cell] = (),
    support: ZoneSupport | None = None,
) -> MoveBound:
    """Lower bounds on the moves of any plan whose final marking satisfies ``cnf``.

    Parameters
    ----------
    env:
        The environment.
    starts:
        Robot cells.
    cnf:
        The goal in CNF (:func:`rmpp.boolean.to_cnf`).
    tau:
        The activation threshold; a zone is active only with a robot in it
        when ``tau > 0`` (no bound otherwise).
    tau_obs, avoid_cells, pinned_cells:
        As for :func:`rmpp.planner.plan` (the cells a robot may enter).
    support:
        ``rmpp.reachability.zone_support(env)`` when the caller has it.

    Returns
    -------
    MoveBound
        See the module docstring; all zero when no clause gives a bound.
    """
    if not tau > 0.0:
        return MoveBound()
    w, h = env.width, env.height
    n = w * h
    support = zone_support(env) if support is None else support
    passable = passable_cells(env, tau_obs, avoid_cells=avoid_cells, pinned_cells=pinned_cells)
    start_flat = np.asarray([y * w + x for x, y in starts if env.in_grid((x, y))], dtype=np.int64)
    pinned = _flat(env, pinned_cells)
    movable = np.setdiff1d(start_flat, pinned)
    step = passable.copy()
    step[movable] = True
    stand = step.copy()
    stand[start_flat] = True  # a pinned robot may already stand in a zone
    sets: dict[tuple[int, ...], np.ndarray] = {}
    for clause in cnf.clauses:
        if not clause or any((not pos) or v.startswith("_") for v, pos in clause):
            continue
        cols = tuple(sorted({ord(v) - ord("b") for v, _ in clause}))
        if cols not in sets:
            sets[cols] = support.mask(cols) & stand
    if not sets or start_flat.size == 0:
        return MoveBound()
    # distance from each clause's cells to the robots (one search per clause).  The
    # assignment gives each clause one of its len(sets) nearest robots, so the
    # search stops once it has reached that many (the others count as unreachable)
    dists: dict[tuple[int, ...], np.ndarray] = {}
    for cols, cells in sets.items():
        d, _ = move_distances(
            w, h, step, np.flatnonzero(cells), n, targets=start_flat, enough=len(sets)
        )
        dr = d[start_flat].astype(float)
        dr[d[start_flat] == UNREACHED] = np.inf
        dists[cols] = dr
    # pairwise disjoint clause cells, the farthest clauses first (they bound the most)
    order = sorted(sets, key=lambda c: -float(np.min(dists[c])))
    used = np.zeros(n, dtype=bool)
    chosen = []
    for cols in order:
        if np.isfinite(np.min(dists[cols])) and not np.any(used & sets[cols]):
            chosen.append(cols)
            used |= sets[cols]
    if not chosen:
        return MoveBound()
    cost = np.stack([dists[c] for c in chosen])
    k = len(chosen)
    # an optimal assignment gives each row one of its k cheapest columns
    keep = np.unique(np.argsort(cost, axis=1, kind="stable")[:, :k])
    cost = cost[:, keep]
    total = assignment_cost(cost)
    if not np.isfinite(total):
        return MoveBound()
    without = [assignment_cost(np.delete(cost, i, axis=0)) if k > 1 else 0.0 for i in range(k)]
    return MoveBound(
        total=int(total),
        rest=int(min(without)),
        clauses=k,
        cells=tuple(np.flatnonzero(sets[c]) for c in chosen),
        without=tuple(int(v) for v in without),
    )
