"""Curvature-continuous curves through a cell path: uniform cubic B-splines.

The curve of a cell path ``c_0 ... c_{n-1}`` (consecutive repeats removed) is the
uniform cubic B-spline whose control points are the cell centres, with the first
and last centre tripled so the curve starts and ends exactly on them.  A cubic
B-spline is twice continuously differentiable in its parameter, so where its
derivative does not vanish the tangent and the curvature are continuous (no jump
of the angular velocity at a turn, unlike a line meeting an arc).  The derivative
vanishes only where the path doubles back (control points ``a, b, a``): the robot
stops there and turns on the spot, as it does on the lines and arcs.

Cell-level guarantee.  Each cell has a *checkpoint*: the curve point at the knot of
its control point (the centre for the first and last cell).  Move ``k`` is the
curve between the checkpoints of cells ``k`` and ``k + 1``; a robot on that move
holds exactly those two cells, whose union is a rectangle of 2 x 1 cells.  Every
move is *verified* when the curve is built: sampled at a spacing far finer than
the margin, each sample must lie inside that rectangle shrunk by ``margin`` (a
fraction of the smaller cell side) on every side.  Between two samples ``h``
apart the curve is within ``h**2 * max|B''| / 8`` of the chord joining them
(``B''`` bounded on each segment by the control points' second differences), and
that bound is added to the margin, so the check is conservative, not a sampling
heuristic.  A move that fails (never seen on 4-adjacent paths, but checked rather
than assumed) is made tighter by inserting the shared edge midpoints as extra
control points around it, which pulls the curve onto the centre lines; a curve
still failing is refused with an error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rmpp.arena import Arena
from rmpp.environment import Cell

__all__ = ["SplineCurve", "spline_curve", "DEFAULT_MARGIN", "move_rectangle"]

#: Default clearance between the curve and the border of the two cells a move holds,
#: as a fraction of the smaller cell side.
DEFAULT_MARGIN = 0.15
#: Default widening of the turns (see :func:`spline_curve`).
DEFAULT_PULL = 0.5

# Uniform cubic B-spline basis: segment point = [1, u, u^2, u^3] @ _M @ [P0..P3].
_M = (
    np.array(
        [[1.0, 4.0, 1.0, 0.0], [-3.0, 0.0, 3.0, 0.0], [3.0, -6.0, 3.0, 0.0], [-1.0, 3.0, -3.0, 1.0]]
    )
    / 6.0
)
_SAMPLES_PER_SEGMENT = 64  # arc-length table resolution (chord error < 1e-5 m on a cell)


def _collapse(path: Sequence[Cell]) -> list[Cell]:
    out: list[Cell] = []
    for cell in path:
        c = (int(cell[0]), int(cell[1]))
        if not out or out[-1] != c:
            out.append(c)
    return out


def move_rectangle(arena: Arena, a: Cell, b: Cell) -> tuple[float, float, float, float]:
    """``(x_min, x_max, y_min, y_max)`` of the union of two cells (metres)."""
    ra, rb = arena.cell_rect(a), arena.cell_rect(b)
    x0 = min(ra[0], rb[0])
    y0 = min(ra[1], rb[1])
    x1 = max(ra[0] + ra[2], rb[0] + rb[2])
    y1 = max(ra[1] + ra[3], rb[1] + rb[3])
    return (x0, x1, y0, y1)


@dataclass
class SplineCurve:
    """A uniform cubic B-spline through a cell path, parametrised by arc length.

    Attributes
    ----------
    cells:
        The path with consecutive repeats removed.
    control:
        Control points, ``2 x K`` (metres).
    knots:
        Spline parameter of each cell's checkpoint, one per entry of ``cells``;
        segment ``j`` covers parameter ``[j, j + 1]``.
    checkpoints:
        Arc length (metres) of each cell's checkpoint.
    arc_cells:
        Indices into ``cells`` of the cells where the path turns (the name of
        :class:`rmpp.trajectory.CellCurve`, so both kinds of curve are read alike).
    margin:
        The clearance the curve was verified with, metres.
    """

    cells: list[Cell]
    control: np.ndarray
    knots: np.ndarray
    arc_cells: list[int]
    margin: float
    origin: np.ndarray = field(default_factory=lambda: np.zeros(2))
    checkpoints: np.ndarray = field(init=False)
    _u: np.ndarray = field(init=False, repr=False)
    _s: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n_seg = max(0, self.control.shape[1] - 3)
        if n_seg == 0:
            self._u = np.zeros(1)
            self._s = np.zeros(1)
            self.checkpoints = np.zeros(len(self.cells))
            return
        u = np.linspace(0.0, n_seg, n_seg * _SAMPLES_PER_SEGMENT + 1)
        p = self.eval(u)
        ds = np.linalg.norm(np.diff(p, axis=1), axis=0)
        self._u = u
        self._s = np.concatenate([[0.0], np.cumsum(ds)])
        self.checkpoints = np.interp(self.knots, self._u, self._s)

    # -- the spline in its own parameter ---------------------------------------------

    @property
    def n_segments(self) -> int:
        return max(0, self.control.shape[1] - 3)

    def _basis(self, u: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
        u = np.clip(np.asarray(u, dtype=float), 0.0, self.n_segments)
        j = np.minimum(np.floor(u).astype(int), self.n_segments - 1)
        t = u - j
        one = np.ones_like(t)
        zero = np.zeros_like(t)
        if order == 0:
            powers = np.stack([one, t, t**2, t**3], axis=1)
        elif order == 1:
            powers = np.stack([zero, one, 2 * t, 3 * t**2], axis=1)
        else:
            powers = np.stack([zero, zero, 2 * one, 6 * t], axis=1)
        return j, powers @ _M  # (m, 4) weights of control points j..j+3

    def eval(self, u: np.ndarray, order: int = 0) -> np.ndarray:
        """Point (``order=0``) or derivative (1, 2) at spline parameters ``u``, ``2 x m``."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        if self.n_segments == 0:
            base = self.origin[:, None] if order == 0 else np.zeros((2, 1))
            return np.repeat(base, u.size, axis=1)
        j, w = self._basis(u, order)
        idx = j[:, None] + np.arange(4)[None, :]  # (m, 4)
        ctrl = self.control[:, idx]  # (2, m, 4)
        return (ctrl * w[None, :, :]).sum(axis=2)

    # -- the same interface as CellCurve ----------------------------------------------

    @property
    def length(self) -> float:
        """Total arc length, metres."""
        return float(self._s[-1])

    def param_at(self, s: Sequence[float] | np.ndarray) -> np.ndarray:
        """Spline parameter at arc lengths ``s`` (metres, clipped to ``[0, length]``)."""
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, self.length)
        return np.interp(s, self._s, self._u)

    def points_at(self, s: Sequence[float] | np.ndarray) -> np.ndarray:
        """Points at arc lengths ``s`` (clipped to ``[0, length]``) as ``2 x m``."""
        return self.eval(self.param_at(s))

    def dense(self, spacing: float = 0.005) -> np.ndarray:
        """The curve as a polyline with at most ``spacing`` metres between vertices."""
        n = max(2, int(np.ceil(self.length / spacing)) + 1)
        return self.points_at(np.linspace(0.0, self.length, n))

    def curvature_at(self, s: Sequence[float] | np.ndarray) -> np.ndarray:
        """Signed curvature (1/m, positive turning left) at arc lengths ``s``.

        Zero where the curve stops (the cusp of a doubling back), where it is undefined.
        """
        u = self.param_at(s)
        d1 = self.eval(u, 1)
        d2 = self.eval(u, 2)
        speed = np.hypot(d1[0], d1[1])
        cross = d1[0] * d2[1] - d1[1] * d2[0]
        out = np.zeros_like(speed)
        ok = speed > 1e-9
        out[ok] = cross[ok] / speed[ok] ** 3
        return out

    def heading_at(self, s: Sequence[float] | np.ndarray) -> np.ndarray:
        """Tangent direction (rad) at arc lengths ``s``, from the points (defined at cusps)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        h = 1e-4
        a = self.points_at(s - h)
        b = self.points_at(s + h)
        return np.arctan2(b[1] - a[1], b[0] - a[0])


def _control_points(
    arena: Arena,
    cells: list[Cell],
    tight: set[int],
    pull: float,
    straight: set[int],
    start: np.ndarray | None = None,
) -> tuple[np.ndarray, list]:
    """Control points and, per cell, the index of its own control point.

    A turn cell's control point is moved from its centre towards the turn's inner
    corner by ``pull`` of the way (the curve then turns on a wider radius, so the
    robot can take the corner faster), except in the cells of ``straight``.
    ``tight``: moves ``k`` (cells ``k -> k + 1``) that get the shared edge midpoint
    as an extra control point, which pulls the curve onto the centre line there.
    """
    centres = arena.cell_centers(cells)  # 2 x n
    if start is not None:
        centres[:, 0] = start  # the curve starts where the robot stands
    half = np.asarray(arena.cell_size, dtype=float) / 2.0
    pts: list[np.ndarray] = [centres[:, 0], centres[:, 0]]
    own: list[int] = []
    for i in range(len(cells)):
        own.append(len(pts))
        point = centres[:, i].copy()
        if 0 < i < len(cells) - 1 and i not in straight:
            d_in = np.subtract(cells[i], cells[i - 1])
            d_out = np.subtract(cells[i + 1], cells[i])
            if d_in[0] * d_out[1] - d_in[1] * d_out[0] != 0:  # a 90 degree turn
                point += pull * (d_out - d_in) * half
        pts.append(point)
        if i + 1 < len(cells) and i in tight:
            pts.append((centres[:, i] + centres[:, i + 1]) / 2.0)
    pts += [centres[:, -1], centres[:, -1]]
    return np.array(pts).T, own


def _violations(arena: Arena, curve: SplineCurve, margin_m: float) -> list[int]:
    """Moves whose curve leaves the two cells they hold shrunk by ``margin_m``."""
    bad = []
    ctrl = curve.control
    # |B''| on a segment is at most the largest second difference of its control points.
    second = np.linalg.norm(ctrl[:, 2:] - 2 * ctrl[:, 1:-1] + ctrl[:, :-2], axis=0)
    for k in range(len(curve.cells) - 1):
        u0, u1 = curve.knots[k], curve.knots[k + 1]
        n = max(8, int(np.ceil((u1 - u0) * 200)))
        h_u = (u1 - u0) / n
        u = np.linspace(u0, u1, n + 1)
        p = curve.eval(u)
        j0, j1 = int(np.floor(u0)), int(np.ceil(u1))
        acc = float(second[max(0, j0) : min(second.size, j1 + 2)].max(initial=0.0))
        slack = h_u**2 * acc / 8.0  # the curve's distance from the sampled chords
        x0, x1, y0, y1 = move_rectangle(arena, curve.cells[k], curve.cells[k + 1])
        m = margin_m + slack
        inside = (p[0] >= x0 + m) & (p[0] <= x1 - m) & (p[1] >= y0 + m) & (p[1] <= y1 - m)
        if not inside.all():
            bad.append(k)
    return bad


def _turns(cells: list[Cell]) -> list[int]:
    out = []
    for i in range(1, len(cells) - 1):
        a = (cells[i][0] - cells[i - 1][0], cells[i][1] - cells[i - 1][1])
        b = (cells[i + 1][0] - cells[i][0], cells[i + 1][1] - cells[i][1])
        if a[0] * b[1] - a[1] * b[0] != 0:
            out.append(i)
    return out


def spline_curve(
    arena: Arena,
    path: Sequence[Cell],
    *,
    margin: float = DEFAULT_MARGIN,
    pull: float = DEFAULT_PULL,
    start: Sequence[float] | np.ndarray | None = None,
) -> SplineCurve:
    """The verified cubic B-spline of ``path`` on ``arena``.

    Parameters
    ----------
    arena:
        The grid over the Robotarium floor.
    path:
        Cells, 4-adjacent or repeated (waiting); at least one.
    margin:
        Clearance kept to the border of the two cells of every move, as a fraction
        of the smaller cell side, in ``[0, 0.5)``.
    pull:
        How far a turn cell's control point moves towards the inner corner, as a
        fraction of the way there, in ``[0, 1)``; 0 puts every control point on
        a centre.  Undone cell by cell where the margin would not hold.
    start:
        Where the curve starts (metres), instead of the first cell's centre: where
        a robot stands when it is given a new plan (e.g. the checkpoint of a turn
        it reached).  Ignored when it is not in the first cell or the curve from it
        cannot keep the margin.

    Raises
    ------
    ValueError
        On an empty path, a cell off the grid, two consecutive cells that are not
        4-adjacent, a margin out of range, or (never seen) a curve that cannot be
        kept inside its cells.
    """
    if len(path) == 0:
        raise ValueError("a cell path needs at least one cell")
    if not 0.0 <= margin < 0.5:
        raise ValueError(f"spline margin must be in [0, 0.5) of a cell, got {margin!r}")
    if not 0.0 <= pull < 1.0:
        raise ValueError(f"spline pull must be in [0, 1), got {pull!r}")
    cells = _collapse(path)
    for c in cells:
        if not arena.contains(c):
            raise ValueError(f"cell {c} is off the {arena.width} x {arena.height} grid")
    for a, b in zip(cells, cells[1:]):
        if abs(a[0] - b[0]) + abs(a[1] - b[1]) != 1:
            raise ValueError(f"cells {a} and {b} are not 4-adjacent")
    margin_m = margin * float(min(arena.cell_size))
    if start is not None:
        p0 = np.asarray(start, dtype=float).reshape(2)
        if np.all(np.isfinite(p0)) and arena.cell_of(p0) == cells[0]:
            try:
                return _verified(arena, cells, margin_m, pull, p0)
            except ValueError:
                pass  # from the centre instead
    return _verified(arena, cells, margin_m, pull, None)


def _verified(
    arena: Arena, cells: list[Cell], margin_m: float, pull: float, start: np.ndarray | None
) -> SplineCurve:
    """The first curve of the fallback sequence whose every move keeps ``margin_m``."""
    tight: set[int] = set()
    straight: set[int] = set()  # turn cells whose corner is not widened
    for _ in range(2 * len(cells) + 2):
        control, own = _control_points(arena, cells, tight, pull, straight, start)
        knots = np.array([max(0.0, float(i) - 1.0) for i in own])
        knots[0] = 0.0
        knots[-1] = float(control.shape[1] - 3)
        curve = SplineCurve(
            cells,
            control,
            knots,
            _turns(cells),
            margin_m,
            origin=control[:, 0].copy(),
        )
        bad = _violations(arena, curve, margin_m)
        if not bad:
            return curve
        near = {k + d for k in bad for d in (-1, 0, 1, 2) if 0 <= k + d < len(cells)}
        if not near <= straight:  # first undo the widening around the failing moves
            straight |= near
            continue
        grown = tight | {k + d for k in bad for d in (-1, 0, 1) if 0 <= k + d < len(cells) - 1}
        if grown == tight:
            break
        tight = grown
    raise ValueError(f"no B-spline through {cells} keeps {margin_m:.4f} m inside the held cells")
