"""Cells the planner's first region is sure to hold, found with small searches only.

The planner refuses a model too large for memory (:mod:`rmpp.model_size`)
on the size of the region it would be built over (:mod:`rmpp.reachability`);
on a very large map the searches that find that region take seconds.  This
module finds, with searches confined to small windows, a set of cells the
first region holds whatever the whole-grid searches find: when that set
alone is too large, the model would be refused anyway, and the refusal comes
at once.

Why the claimed cells are in the region (the argument relied on)
----------------------------------------------------------------
Distances here are the region's: moves on the undirected grid of cells a
robot may enter (passable cells and the robots' own), and no robot is pinned
(with pinned robots nothing is claimed).  A move distance is never shorter
than the Manhattan distance, and a path found inside a window of the grid is
a path of the grid, so a distance inside a window is never shorter than the
grid's.  Hence for a robot ``s``, a cell set ``U`` and a limit ``L``, every
cell ``x`` with ``d^W_s(x) + d^W_U(x) <= L`` (distances inside a window
``W``) has ``d_s(x) + d_U(x) <= L``: it lies on a path from ``s`` to ``U`` of
at most ``L`` moves.  Such cells are claimed in two cases.

* **No two positive clauses have disjoint cells** (a positive clause has
  only positive zone literals, its cells ``U_C`` are those a robot may end on
  with ``P > 0`` for one of its zones).  The move bound (:mod:`rmpp.move_bound`)
  then counts one clause at most, its ``rest`` is 0, and the planner builds
  the plain region ``d_S(x) + d_R(x) <= M`` plus ``d_SR(x) <= M``, with ``R``
  the cells of every zone of the goal not fixed inactive.  Its first budget
  is ``M >= B(far)``, increasing in ``far``, the distance after which the
  goal could hold judging zones by their distance from the robots
  (``_reach_moves`` in :mod:`rmpp.planner`); ``B`` is the caller's
  ``first_budget``.  With every distance replaced by its Manhattan lower
  bound, ``far`` can only shrink, provided the same zones count as reachable
  (``far``'s rule reads which zones are within ``d``, and which zones are
  reachable at all): so each zone the goal wants active must be reached by
  a window search first, and otherwise nothing is claimed this way.  Then
  ``L = B(far_Manhattan) <= M`` and, for every zone ``k`` of ``R`` and any
  robot ``s``, the cells with ``d^W_s(x) + d^W_{U_k}(x) <= L`` are in the
  region (``d_S <= d_s``, ``d_R <= d_{U_k}``), and so are the cells with
  ``d^W_s(x) <= L`` for a robot standing in ``R``.
* **A positive clause ``C`` shares no cell with any other positive clause's.**
  When the bound counts ``C`` (it is reachable and disjoint from every other
  counted clause) and its ``rest`` is positive, the region holds
  ``d_{S_C}(x) + d_{U_C}(x) <= M - A_C``, ``S_C`` the robots that reach
  ``U_C`` within that many moves.  The first budget is at least ``A`` plus
  the caller's margin, and ``A - A_C >= d(S, U_C)`` (the assignment's robot
  for ``C`` makes at least that many moves, the others cost at least
  ``A_C``), so ``M - A_C >= d(S, U_C) + clause_slack``.  When the bound is
  empty (fewer robots than clauses, ``tau <= 0``) or its ``rest`` is 0, the
  plain region is built, with ``M`` at least ``far`` (``>= d(S, U_C)``,
  ``C`` is a positive clause) plus the first budget's own margin, and at
  least ``A + margin >= d(S, U_C) + margin`` with a bound; ``clause_slack``
  is the smaller of the margins.  Either way the region holds every ``x``
  with ``d_s(x) + d_{U_C}(x) <= L`` for ``L = d(S, U_C) + clause_slack``
  (a lower bound of ``d`` in its place): such a cell has ``d_s(U_C) <= L``,
  so ``s`` is in ``S_C``.  When one robot is nearest to two clauses, the
  assignment gives one of them a farther robot and ``A - A_C`` is well
  above ``d(S, U_C)``; so, when every positive clause is disjoint from the
  others, ``tau > 0`` and paths to them all were found for distinct robots
  (then the bound counts every positive clause and is not empty, and the
  plain region, when built, holds ``M >= A + margin`` too), ``L`` is also
  at least ``A_lo - A_C_hi + clause_slack``: ``A_lo`` the assignment over
  lower bounds of the robots' distances, ``A_C_hi`` the assignment of the
  other clauses over the path lengths found (:func:`_served_apart`).

Without ``first_budget`` the first case claims, per positive clause, the
cells with ``d^W_s(x) + d^W_{U_C}(x) <= |s - u|_1`` for the pair (robot
``s``, cell ``u``) of least Manhattan distance (the cells on a *staircase*,
a path whose every step goes the same way in x, or in y, as the one from
its start to its end): the first budget is at least ``far``, which is at
least ``d(S, U_C)``, equal to ``|s - u|_1`` when such a path exists.

Each window is the box of the robot and its nearest cell of the set, widened
by half the slack ``L - |s - u|_1`` (a cell farther out is more than ``L``
moves from the two), and shrunk to at most ``_WINDOW_CELLS`` cells (a box
over that alone to ``_BOX_CELLS``): a
smaller window claims fewer cells, never a wrong one.  A box larger than that
on its own keeps the staircase cells only (a dynamic programme over the box,
no search).

Budgets only grow from the first, and so do regions.  The union of these
cells (with the robots' own) is therefore a lower bound on the cells (and its
adjacent pairs on the moves) of every model the planner would build: a model
estimate from it is an optimistic one, and over the limit the real one is too.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from rmpp.boolean import CNF
from rmpp.environment import Cell, Environment
from rmpp.move_bound import assignment_cost
from rmpp.reachability import (
    UNREACHED,
    ZoneSupport,
    enterable,
    move_distances,
)

__all__ = ["RegionFloor", "region_floor"]

#: Robot-by-zone-cell pairs compared per zone at most; a zone beyond it adds no box
#: (the floor stays a lower bound, only a weaker one).
_MAX_PAIRS = 4_000_000

#: Robots searched at most to measure a set's distance (:func:`_measured`).
_MEASURED_ROBOTS = 8
#: Moves beyond the Manhattan distance the first robot's search allows for detours.
_DETOUR = 32

#: Cells a claim's window is widened to at most: one search of
#: :func:`rmpp.reachability.move_distances`, tens of milliseconds.
_WINDOW_CELLS = 1 << 18
#: Largest box searched at all (a pair's own box, or a distance's proof), when the
#: pair alone needs more than ``_WINDOW_CELLS``: a long thin box between a robot and a
#: far zone (204 x 1,563 cells on a 5000 x 5000 map), 0.1-0.2 s a search.
_BOX_CELLS = 1 << 19
#: Largest box whose monotone paths are looked for in one pass (a row at a time, some
#: 40 ms at this size) to prove a distance equals the Manhattan one.
_STAIRCASE_CELLS = 1 << 20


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
        The clauses or zones whose cells were counted (``"b"``, ``"(b | c)"``).
    flat:
        The cells' flat indices (``y * W + x``), sorted; ``None`` when there
        are none.
    """

    cells: int = 0
    transitions: int = 0
    zones: tuple[str, ...] = ()
    flat: np.ndarray | None = field(default=None, repr=False)


class _Passable:
    """The cells a robot may enter (and the robots' own), read per window or per cell.

    What :func:`rmpp.reachability.passable_cells` gives with the robots'
    cells set, without a pass over the whole grid: indexing with two slices
    gives that window as a 2-D bool array, :meth:`of` the value of flat cells.
    """

    def __init__(self, env: Environment, tau_obs: float, avoid: np.ndarray, robots: np.ndarray):
        self.obst = env.obstacle_prob
        self.shape = self.obst.shape
        self.tau_obs = tau_obs
        self.avoid = avoid
        self.robots = robots

    def of(self, flat: np.ndarray) -> np.ndarray:
        ok = enterable(self.obst.reshape(-1)[flat], self.tau_obs) & ~np.isin(flat, self.avoid)
        return ok | np.isin(flat, self.robots)

    def __getitem__(self, where: tuple[slice, slice]) -> np.ndarray:
        rows, cols = where
        h, w = self.shape
        y0, y1, _ = rows.indices(h)
        x0, x1, _ = cols.indices(w)
        ok = enterable(self.obst[y0:y1, x0:x1], self.tau_obs)
        for flat, value in ((self.avoid, False), (self.robots, True)):
            fy, fx = np.divmod(flat, w)
            inside = (fy >= y0) & (fy < y1) & (fx >= x0) & (fx < x1)
            ok[fy[inside] - y0, fx[inside] - x0] = value
        return ok


#: A grid of cells a robot may enter: a 2-D bool array, or read per window.
_Grid = np.ndarray | _Passable


def _forward(free: np.ndarray) -> np.ndarray:
    """Cells of ``free`` (2-D bool) reachable from ``[0, 0]`` by steps of +1 row or column."""
    n_r, n_c = free.shape
    if n_r > n_c:  # the same steps on the transpose: a Python pass per row, so fewer rows
        return _forward(free.T).T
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


def _oriented_box(grid: _Grid, a: tuple[int, int], b: tuple[int, int]):
    """The box of ``a`` and ``b`` (``(x, y)``) turned so that ``a`` is its first corner.

    Returns ``(oriented, (fy, fx))``: indexing ``oriented`` with the slices turns it back.
    """
    (ax, ay), (bx, by) = a, b
    x0, x1 = sorted((ax, bx))
    y0, y1 = sorted((ay, by))
    box = grid[y0 : y1 + 1, x0 : x1 + 1]
    fx, fy = (
        (slice(None, None, -1) if ax > bx else slice(None)),
        (slice(None, None, -1) if ay > by else slice(None)),
    )
    return box[fy, fx], (fy, fx)


def _staircase_cells(grid: _Grid, a: tuple[int, int], b: tuple[int, int]) -> np.ndarray | None:
    """Cells of the box of ``a`` and ``b`` (``(x, y)``) on a monotone path between them.

    ``None`` when no path from ``a`` to ``b`` of ``|a - b|_1`` steps through
    ``grid``'s True cells exists; otherwise a bool array over the box (rows
    ``min y..max y``, columns ``min x..max x``).
    """
    oriented, (fy, fx) = _oriented_box(grid, a, b)
    if oriented.all():  # an open box: every cell is on a monotone path (one pass)
        return np.ones(oriented.shape, dtype=bool)
    fwd = _forward(oriented)
    if not fwd[-1, -1]:
        return None
    back = _forward(oriented[::-1, ::-1])[::-1, ::-1]
    return (fwd & back)[fy, fx]


def _staircase_exists(grid: _Grid, a: tuple[int, int], b: tuple[int, int]) -> bool:
    """Whether a path of ``|a - b|_1`` steps joins ``a`` and ``b`` (half the DP above)."""
    oriented = _oriented_box(grid, a, b)[0]
    return bool(oriented.all() or _forward(oriented)[-1, -1])


@dataclass(frozen=True)
class _Nearest:
    """A robot, a cell of a set near it, and a lower bound of the set's distance.

    ``manhattan`` is the pair's Manhattan distance; ``bound`` a lower bound
    of ``d(S, U)`` (the least move distance from a robot to the set): the
    least Manhattan distance, or with ``exact`` the distance itself, which
    the pair's robot attains.
    """

    robot: tuple[int, int]
    cell: tuple[int, int]
    manhattan: int
    bound: int = 0
    exact: bool = False
    #: per robot (in the caller's robot order), bounds ``lo <= d(s, U) <= hi`` (``hi``
    #: infinite where no path was found); set by :func:`_measured`
    lo: np.ndarray | None = field(default=None, repr=False, compare=False)
    hi: np.ndarray | None = field(default=None, repr=False, compare=False)


def _manhattan(rx: np.ndarray, ry: np.ndarray, cells: np.ndarray, w: int) -> np.ndarray | None:
    """Robots x cells Manhattan distances; None when empty or more than ``_MAX_PAIRS``."""
    if cells.size == 0 or cells.size * rx.size > _MAX_PAIRS:
        return None
    ux, uy = cells % w, cells // w
    return np.abs(rx[:, None] - ux[None, :]) + np.abs(ry[:, None] - uy[None, :])


def _nearest(
    rx: np.ndarray, ry: np.ndarray, cells: np.ndarray, w: int, man: np.ndarray | None = None
) -> _Nearest | None:
    """The (robot, cell) pair of least Manhattan distance; None when too many pairs."""
    man = _manhattan(rx, ry, cells, w) if man is None else man
    if man is None:
        return None
    ux, uy = cells % w, cells // w
    i, j = np.unravel_index(int(np.argmin(man)), man.shape)
    m = int(man[i, j])
    return _Nearest((int(rx[i]), int(ry[i])), (int(ux[j]), int(uy[j])), m, bound=m)


def _measured(grid: _Grid, rx: np.ndarray, ry: np.ndarray, cells: np.ndarray) -> _Nearest | None:
    """:func:`_nearest` with ``d(S, U)`` itself when small windows can prove it.

    A path of ``l`` moves from ``s`` to ``u`` never leaves the box of the two
    widened by ``(l - |s - u|_1) / 2``.  So a search from robot ``s`` within
    ``ell`` moves, in its box with the cells of ``U`` within ``ell``
    (Manhattan) of it widened by ``(ell - its Manhattan distance) / 2``,
    holds every path of ``s`` to ``U`` of at most ``ell`` moves: it finds
    ``d(s, U)`` exactly when that is at most ``ell``, and otherwise shows it
    is more.  With ``UB`` the distance found from the nearest robot (``ell``
    a little over its Manhattan distance), a search within ``UB`` from each
    robot within ``UB`` (Manhattan) of ``U`` decides which is nearest: the
    least of them is ``d(S, U)``.  Falls back to the Manhattan pair when a
    box is too large or there are too many robots to search.  Either way the
    result's ``lo`` and ``hi`` bound each robot's own distance: exact for a
    robot whose search found ``U``, above ``ell`` for one whose search did
    not, the Manhattan distance (and no upper bound) for the others.
    """
    h, w = grid.shape
    man = _manhattan(rx, ry, cells, w)
    near = _nearest(rx, ry, cells, w, man)
    if man is None or near is None:
        return None
    per_robot = man.min(axis=1)
    lo = per_robot.astype(np.int64)
    hi = np.full(rx.size, np.inf)

    def out(found: _Nearest) -> _Nearest:
        return replace(found, lo=lo, hi=hi)

    best: _Nearest | None = None
    upper = None
    for i in np.argsort(per_robot, kind="stable")[:_MEASURED_ROBOTS]:
        m_s = int(per_robot[i])
        if upper is not None and m_s >= upper:
            break  # no farther robot (by Manhattan) can be nearer by moves
        ell = upper if upper is not None else m_s + 2 * _DETOUR
        found = _robot_search(grid, (int(rx[i]), int(ry[i])), cells, man[i], ell)
        if found is None:
            return out(near)  # a robot that could be nearer is not searched: unknown
        dist, cell = found
        if dist < 0:
            lo[i] = max(int(lo[i]), ell + 1)  # every path within ell lies in the box
            if upper is None:
                return out(near)  # the first robot's path detours more: unknown
            continue  # this robot is farther than the best one
        lo[i] = hi[i] = dist
        if upper is None or dist < upper:
            upper = dist
            m_pair = abs(int(rx[i]) - cell[0]) + abs(int(ry[i]) - cell[1])
            best = _Nearest((int(rx[i]), int(ry[i])), cell, m_pair, bound=upper, exact=True)
    else:
        if per_robot.size > _MEASURED_ROBOTS and upper is not None:
            if int(np.sort(per_robot)[_MEASURED_ROBOTS]) < upper:
                return out(near)  # robots left unsearched could be nearer
    return out(best or near)


def _robot_search(
    grid: _Grid, robot: tuple[int, int], cells: np.ndarray, man: np.ndarray, ell: int
) -> tuple[int, tuple[int, int]] | None:
    """``(d(robot, U), a nearest cell)`` when at most ``ell`` (:func:`_measured`'s box).

    ``man``: the robot's Manhattan distance to each cell of ``U``.  The
    distance is ``-1`` when it is over ``ell`` (the box holds every shorter
    path); ``None`` when the box is over ``_BOX_CELLS`` (not searched).
    """
    h, w = grid.shape
    close = man <= ell
    xs = np.concatenate([[robot[0]], cells[close] % w])
    ys = np.concatenate([[robot[1]], cells[close] // w])
    m = int(man.min())
    pad = (ell - m + 1) // 2
    box = (
        max(int(xs.min()) - pad, 0),
        min(int(xs.max()) + pad, w - 1),
        max(int(ys.min()) - pad, 0),
        min(int(ys.max()) + pad, h - 1),
    )
    area = (box[1] - box[0] + 1) * (box[3] - box[2] + 1)
    if area > _WINDOW_CELLS:
        # a costly search: a monotone path to the nearest cell proves the Manhattan
        # distance (a lower bound) is the distance, with a pass over the pair's box only
        j = int(np.argmin(man))
        cell = (int(cells[j] % w), int(cells[j] // w))
        if _box_cells(robot, cell) <= _STAIRCASE_CELLS and _staircase_exists(grid, robot, cell):
            return m, cell
    if area > _BOX_CELLS:
        return None
    start = np.asarray([robot[1] * w + robot[0]], dtype=np.int64)
    d, flat = _window_distances(grid, box, start, ell)
    hit = np.flatnonzero(np.isin(flat, cells) & (d != UNREACHED))
    if hit.size == 0:
        return -1, robot
    k = hit[np.argmin(d[hit])]
    return int(d[k]), (int(flat[k] % w), int(flat[k] // w))


def _box_cells(a: tuple[int, int], b: tuple[int, int]) -> int:
    """Cells of the box of ``a`` and ``b`` (``(x, y)``), both corners included."""
    return (abs(a[0] - b[0]) + 1) * (abs(a[1] - b[1]) + 1)


def _window(near: _Nearest, limit: int, w: int, h: int) -> tuple[int, int, int, int] | None:
    """``(x0, x1, y0, y1)`` inclusive: the pair's box widened by half the slack, capped.

    ``None`` when the box alone has more than ``_BOX_CELLS`` cells; a box
    over ``_WINDOW_CELLS`` is widened up to ``_BOX_CELLS``.
    """
    (ax, ay), (bx, by) = near.robot, near.cell
    x0, x1 = sorted((ax, bx))
    y0, y1 = sorted((ay, by))
    side_x, side_y = x1 - x0 + 1, y1 - y0 + 1
    area = _box_cells(near.robot, near.cell)
    if area > _BOX_CELLS:
        return None
    cap = _WINDOW_CELLS if area <= _WINDOW_CELLS else _BOX_CELLS
    # the largest pad with (side_x + 2 pad) (side_y + 2 pad) <= cap
    fit = (np.sqrt((side_x - side_y) ** 2 + 4 * cap) - side_x - side_y) / 4
    pad = max(min((limit - near.manhattan + 1) // 2, int(np.floor(fit))), 0)
    return (max(x0 - pad, 0), min(x1 + pad, w - 1), max(y0 - pad, 0), min(y1 + pad, h - 1))


def _window_distances(
    grid: _Grid, box: tuple[int, int, int, int], sources: np.ndarray, limit: int
) -> tuple[np.ndarray, np.ndarray]:
    """Move distances inside ``box`` from the flat grid cells ``sources`` (those in it).

    Returns ``(dist, flat)``: the window's distances (:data:`UNREACHED`
    beyond ``limit``) and the grid's flat index of each window cell.
    """
    h, w = grid.shape
    x0, x1, y0, y1 = box
    ww, wh = x1 - x0 + 1, y1 - y0 + 1
    sub = grid[y0 : y1 + 1, x0 : x1 + 1].reshape(-1)
    sx, sy = sources % w, sources // w
    inside = (sx >= x0) & (sx <= x1) & (sy >= y0) & (sy <= y1)
    local = (sy[inside] - y0) * ww + (sx[inside] - x0)
    dist, _ = move_distances(ww, wh, sub, local, limit)
    ly, lx = np.divmod(np.arange(ww * wh, dtype=np.int64), ww)
    return dist, (ly + y0) * w + (lx + x0)


def _claim(
    grid: _Grid, near: _Nearest, cells: np.ndarray, limit: int
) -> tuple[np.ndarray, bool] | None:
    """Cells with ``d^W_s(x) + d^W_U(x) <= limit`` in the pair's window (module docstring).

    ``grid`` is the 2-D bool of cells a robot may enter (the robot's own
    included), ``cells`` the flat indices of ``U``.  Returns ``(flat cells,
    reached)``, ``reached`` True when the window holds a path from the robot
    to ``U`` of at most ``limit`` moves; ``None`` when ``limit`` is below the
    pair's Manhattan distance (no such path anywhere).
    """
    h, w = grid.shape
    if limit < near.manhattan:
        return None
    (ax, ay), (bx, by) = near.robot, near.cell
    if _box_cells(near.robot, near.cell) > _WINDOW_CELLS:
        # a large box: its staircase cells (no search) when there are any, since a
        # search of it costs a tenth of a second or more
        on = _staircase_cells(grid, near.robot, near.cell)
        if on is not None:
            ys, xs = np.nonzero(on)
            return (ys + min(ay, by)) * w + (xs + min(ax, bx)), True
    box = _window(near, limit, w, h)
    if box is None:  # too large to search, and no staircase
        return np.zeros(0, dtype=np.int64), False
    robot = np.asarray([near.robot[1] * w + near.robot[0]], dtype=np.int64)
    d_s, flat = _window_distances(grid, box, robot, limit)
    d_u, _ = _window_distances(grid, box, cells, limit)
    both = (d_s != UNREACHED) & (d_u != UNREACHED)
    within = both & (np.where(both, d_s.astype(np.int64) + d_u, limit + 1) <= limit)
    got = flat[within]
    return got, bool(got.size)


def _diamond(grid: _Grid, robot: tuple[int, int], limit: int) -> np.ndarray:
    """Flat cells within ``limit`` moves of ``robot``, searched in a capped window."""
    h, w = grid.shape
    box = _window(_Nearest(robot, robot, 0), 2 * limit, w, h)
    assert box is not None  # a one-cell box always fits
    d, flat = _window_distances(grid, box, np.asarray([robot[1] * w + robot[0]]), limit)
    return flat[d != UNREACHED]


def _name(zones: Sequence[int]) -> str:
    names = [chr(ord("b") + k) for k in zones]
    return names[0] if len(names) == 1 else "(" + " | ".join(names) + ")"


def region_floor(
    env: Environment,
    starts: Sequence[Cell],
    cnf: CNF,
    support: ZoneSupport,
    *,
    tau_obs: float,
    avoid_cells: Collection[Cell] = (),
    pinned_cells: Collection[Cell] = (),
    wanted: Collection[int] = (),
    first_budget: Callable[[Mapping[int, int]], int] | None = None,
    clause_slack: int = 0,
    enough: Callable[[int, int], bool] | None = None,
    bounded: bool = False,
) -> RegionFloor:
    """A lower bound on the planner's region for ``cnf``, without a whole-grid search.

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
    wanted:
        The zones (0-based) whose distances the planner's first budget reads
        (those the goal does not only negate).
    first_budget:
        The planner's first budget, a lower bound of it, from lower bounds of
        the distances of the ``wanted`` zones (zone -> moves; zones with no
        cell a robot may stand on left out); nondecreasing in each.  ``None``:
        the budget is only known to be at least the distance to every
        positive clause.
    clause_slack:
        The first budget exceeds the distance of a clause sharing no cell
        with another by at least this (module docstring, case 2).
    enough:
        ``enough(cells, transitions)`` True stops the claims there (the
        floor is already large enough for the caller: a model that large
        would be refused).
    bounded:
        The planner computes the move bound (:mod:`rmpp.move_bound`: ``tau >
        0``); case 2 may then use its assignment (:func:`_served_apart`).

    Returns
    -------
    RegionFloor
        All zero when nothing qualifies (see the module docstring).
    """
    w = env.width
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
    robots = np.unique(np.asarray([y * w + x for x, y in starts], dtype=np.int64))
    avoid = np.unique(np.asarray([y * w + x for x, y in avoid_cells], dtype=np.int64))
    grid = _Passable(env, tau_obs, avoid, robots)
    floor = _Floor(w, w * env.height, robots, enough)
    memo: dict[tuple[int, ...], np.ndarray] = {}

    def cells_of(zones: Collection[int]) -> np.ndarray:
        # U of zones as the move bound and the region have it (cells a robot may stand on)
        key = tuple(sorted(zones))
        if key not in memo:
            found = np.unique(support.cells[np.isin(support.zones, np.asarray(key))])
            memo[key] = found[grid.of(found)]
        return memo[key]

    clause_cells = {c: cells_of(c) for c in positive}

    def disjoint(a: tuple[int, ...], b: tuple[int, ...]) -> bool:
        return np.intersect1d(clause_cells[a], clause_cells[b], assume_unique=True).size == 0

    # no two clauses with disjoint cells: the move bound counts one clause at most, so
    # its rest is 0 and the region is the plain one (module docstring)
    plain_only = not any(disjoint(c, o) for c, o in itertools.combinations(positive, 2))
    rx, ry = robots % w, robots // w
    if plain_only and first_budget is not None:
        _claim_plain(grid, rx, ry, cnf, off, wanted, first_budget, cells_of, floor)
    alone = {c: all(disjoint(c, o) for o in positive if o != c) for c in positive}
    measured: dict[tuple[int, ...], _Nearest | None] = {}

    def measure(c: tuple[int, ...]) -> _Nearest | None:
        if c not in measured:
            found = clause_cells[c].size and (plain_only or alone[c])
            measured[c] = _measured(grid, rx, ry, clause_cells[c]) if found else None
        return measured[c]

    def claim(c: tuple[int, ...], limit: int) -> None:
        near = measure(c)
        assert near is not None
        got = _claim(grid, near, clause_cells[c], limit)
        if got is not None and got[1]:
            floor.add(got[0], _name(c))
            _claim_others(grid, rx, ry, clause_cells[c], limit, near, floor, _name(c))

    # with an off zone, or neither alone nor plain, nothing is sure about a clause
    mine = [c for c in positive if not off & set(c)]
    for c in mine:
        near = None if floor.full else measure(c)
        if near is not None:
            # counted by the bound: the budget is clause_slack above it; else above far
            claim(c, near.bound + (clause_slack if alone[c] and not plain_only else 0))
    # not enough yet: the move bound's assignment may give larger limits (case 2)
    if floor.full or not (bounded and not plain_only and all(alone.values())):
        return floor.result()
    for c in positive:
        measure(c)
    served = _served_apart(grid, rx, ry, clause_cells, positive, measured)
    for c in mine:
        near = measured[c]
        if floor.full or near is None or served.get(c, 0) <= near.bound:
            continue
        claim(c, served[c] + clause_slack)
    return floor.result()


def _served_apart(
    grid: _Grid,
    rx: np.ndarray,
    ry: np.ndarray,
    clause_cells: Mapping[tuple[int, ...], np.ndarray],
    positive: Sequence[tuple[int, ...]],
    measured: Mapping[tuple[int, ...], _Nearest | None],
) -> dict[tuple[int, ...], int]:
    """Per positive clause ``C``, a lower bound of ``A - A_C`` (module docstring, case 2).

    Called when every positive clause is disjoint from the others.  Then the
    move bound counts them all once distinct robots are shown to reach them
    (paths found: when one robot is the nearest to several clauses, the
    nearest robot-clause pairs not searched yet are searched too, a few at
    most), ``A`` (its
    ``total``) is at least the assignment over the robots' lower bounds and
    ``A_C`` (its ``without``) at most the assignment of the other clauses
    over the distances found.  Empty when that cannot be shown.
    """
    found = [measured.get(c) for c in positive]
    if len(positive) < 2 or any(f is None or f.lo is None or f.hi is None for f in found):
        return {}
    lo = np.stack([np.asarray(f.lo) for f in found if f is not None]).astype(float)
    hi = np.stack([np.asarray(f.hi) for f in found if f is not None])
    w = grid.shape[1]
    searched = np.isfinite(hi)
    for _ in range(_MEASURED_ROBOTS):
        if np.isfinite(assignment_cost(hi)):
            break
        # the nearest robot-clause pair not searched yet (the smallest window)
        if searched.all():
            return {}
        j, i = (
            int(v) for v in np.unravel_index(np.argmin(np.where(searched, np.inf, lo)), lo.shape)
        )
        searched[j, i] = True
        cells = clause_cells[positive[j]]
        man = np.abs(rx[i] - cells % w) + np.abs(ry[i] - cells // w)
        got = _robot_search(grid, (int(rx[i]), int(ry[i])), cells, man, int(lo[j, i]) + 2 * _DETOUR)
        if got is None:
            continue  # too large a box to search
        if got[0] < 0:
            lo[j, i] += 2 * _DETOUR + 1  # every path within that many moves is in the box
            continue
        lo[j, i] = hi[j, i] = got[0]
    if not np.isfinite(assignment_cost(hi)):
        return {}  # the bound could be empty (no distinct robots shown to reach them all)
    least = assignment_cost(lo)
    return {
        c: int(least - assignment_cost(np.delete(hi, i, axis=0))) for i, c in enumerate(positive)
    }


def _claim_others(
    grid: _Grid,
    rx: np.ndarray,
    ry: np.ndarray,
    cells: np.ndarray,
    limit: int,
    near: _Nearest,
    floor: _Floor,
    name: str,
) -> None:
    """The claims of the other robots within ``limit`` (Manhattan) of ``cells``, nearest first.

    Whatever robot a cell's path starts from, ``d_S(x) <= d_s(x)``; a few robots
    only (a search each).
    """
    w = grid.shape[1]
    ux, uy = cells % w, cells // w
    others = [i for i in range(rx.size) if (int(rx[i]), int(ry[i])) != near.robot]
    sel = np.asarray(others, dtype=np.int64)
    man = _manhattan(rx[sel], ry[sel], cells, w)
    if man is None:
        return
    best = man.min(axis=1)
    for j in np.argsort(best, kind="stable")[: _MEASURED_ROBOTS - 1]:
        if floor.full or best[j] > limit:
            return
        i, u = int(sel[j]), int(np.argmin(man[j]))
        pair = _Nearest((int(rx[i]), int(ry[i])), (int(ux[u]), int(uy[u])), int(best[j]))
        got = _claim(grid, pair, cells, limit)
        if got is not None and got[1]:
            floor.add(got[0], name)


class _Floor:
    """The claimed cells so far: a mask over the grid, with running counts.

    Adding cells counts the side-by-side pairs they make with the cells already
    claimed and among themselves, so no pass over all the claimed cells is needed
    (a sorted-array count was 0.25 s per claim at 1.8 M cells).
    """

    def __init__(
        self,
        width: int,
        n_cells: int,
        robots: np.ndarray,
        enough: Callable[[int, int], bool] | None,
    ):
        self.width = width
        self.mask = np.zeros(n_cells, dtype=bool)
        self.count = 0
        self.pairs = 0
        self.names: list[str] = []
        self.enough = enough
        self.full = False
        self._mark(robots)

    def _mark(self, cells: np.ndarray) -> None:
        m, w = self.mask, self.width
        x = np.asarray(cells, dtype=np.int64)
        x = x[~m[x]]
        if x.size > 1 and not np.all(x[1:] > x[:-1]):
            x = np.unique(x)  # claims come sorted; anything else is made so
        n = m.size
        # a pair with a cell claimed before: read before the new cells are marked
        pairs = np.count_nonzero((x % w > 0) & m[np.maximum(x - 1, 0)])
        pairs += np.count_nonzero((x >= w) & m[np.maximum(x - w, 0)])
        m[x] = True
        # a pair whose lower-left cell is new, with any claimed cell (new ones once)
        pairs += np.count_nonzero((x % w < w - 1) & m[np.minimum(x + 1, n - 1)])
        pairs += np.count_nonzero((x + w < n) & m[np.minimum(x + w, n - 1)])
        self.pairs += int(pairs)
        self.count += int(x.size)

    def add(self, cells: np.ndarray, name: str) -> None:
        self._mark(cells)
        if name not in self.names:
            self.names.append(name)
        if self.enough is not None and self.enough(self.count, self.transitions()):
            self.full = True

    def transitions(self) -> int:
        """Two per pair of claimed cells side by side (as ``count_transitions``)."""
        return 2 * self.pairs

    def result(self) -> RegionFloor:
        if not self.names:
            return RegionFloor()
        return RegionFloor(
            cells=self.count,
            transitions=self.transitions(),
            zones=tuple(self.names),
            flat=np.flatnonzero(self.mask),
        )


def _claim_plain(
    grid: _Grid,
    rx: np.ndarray,
    ry: np.ndarray,
    cnf: CNF,
    off: set[int],
    wanted: Collection[int],
    first_budget: Callable[[Mapping[int, int]], int],
    cells_of: Callable[[Collection[int]], np.ndarray],
    floor: _Floor,
) -> None:
    """The plain region's cells for the first budget's lower bound (module docstring, case 1)."""
    h, w = grid.shape
    goal_zones = sorted({ord(v) - ord("b") for v in cnf.zones})
    zones = sorted(set(goal_zones) | {int(k) for k in wanted})
    pairs = {k: _measured(grid, rx, ry, cells_of([k])) for k in zones}
    near = {k: p for k, p in pairs.items() if p is not None}
    wanted_here = [int(k) for k in wanted if cells_of([k]).size]
    if any(k not in near for k in wanted_here):
        return  # a wanted zone too large to measure: its distance is unknown
    limit = int(first_budget({k: near[k].bound for k in wanted_here}))
    # far's rule reads which zones are reachable: each wanted one must be, by a real
    # path: a measured distance, a staircase beyond the limit, the others by their claim
    for k in wanted_here:
        pair = near[k]
        if pair.exact or pair.manhattan <= limit:
            continue
        if not _staircase_exists(grid, pair.robot, pair.cell):
            return
    # every wanted zone must be reached before any claim holds; the nearest first
    mine = [k for k in goal_zones if k not in off and k in near]
    first = sorted(
        (k for k in wanted_here if near[k].manhattan <= limit), key=lambda k: near[k].manhattan
    )
    claims: dict[int, np.ndarray] = {}
    for k in first:
        got = _claim(grid, near[k], cells_of([k]), limit)
        if got is None or not got[1]:
            return  # not shown reachable: nothing of this case holds
        claims[k] = got[0]
    for k in first:
        if k in mine:
            floor.add(claims[k], _name([k]))
    for k in sorted((k for k in mine if k not in claims), key=lambda k: near[k].manhattan):
        if floor.full:
            return
        got = _claim(grid, near[k], cells_of([k]), limit)
        if got is not None and got[1]:
            floor.add(got[0], _name([k]))
    for k in sorted(mine, key=lambda k: near[k].manhattan):
        if near[k].manhattan <= limit:
            _claim_others(grid, rx, ry, cells_of([k]), limit, near[k], floor, _name([k]))
    # a robot in R: every cell within the budget of it (a search each: a few robots only)
    in_zone = {int(c): k for k in mine for c in cells_of([k])}
    inside = [(x, y) for x, y in zip(rx, ry) if int(y * w + x) in in_zone]
    for x, y in inside[:_MEASURED_ROBOTS]:
        if floor.full:
            return
        floor.add(_diamond(grid, (int(x), int(y)), limit), _name([in_zone[int(y * w + x)]]))
