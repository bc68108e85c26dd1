"""From cell paths to smooth curves in metres, and their sampling (thesis 4.1-4.3).

A cell path becomes a curve made of straight segments and circular arcs:

* in a cell the path crosses straight, a line through the cell centre (4.1, 4.2);
* in a cell where the path turns, the two centre lines are joined by a circular
  fillet (4.3) of radius ``turn_radius * min(cell width, cell height) / 2``; with
  square cells and ``turn_radius = 1`` that is the quarter circle centred on the
  cell corner, from one edge midpoint to the other;
* the first cell's piece starts at its centre, the last cell's piece ends at its
  centre; a path that doubles back goes to the centre and returns.

The curve is continuous with a continuous tangent except at doubling-back cusps.

Every cell of the path has a *checkpoint*: the arc-length midpoint of its piece
(the centre for straight and end cells, the arc's midpoint for turns).  Move ``k``
of the path (``path[k] -> path[k+1]``) is the curve between checkpoints ``k`` and
``k+1``, sampled with ``points_per_cell`` points, the last one on checkpoint
``k+1``.  A robot that has reached the last point of move ``k`` is in
``path[k+1]``.  A path may repeat a cell (the robot waits there): that move has a
single point, the checkpoint it already stands on.  A path of length 1 is a single
point.

``build_trajectory(..., kind="spline")`` uses the curvature-continuous B-spline of
:mod:`rmpp.spline` instead, with the same checkpoints, moves and sampling.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rmpp.arena import Arena
from rmpp.environment import Cell, as_cell
from rmpp.spline import DEFAULT_MARGIN, SplineCurve, spline_curve

__all__ = [
    "Segment",
    "CellCurve",
    "Trajectory",
    "TRAJECTORY_KINDS",
    "cell_curve",
    "build_trajectory",
]


@dataclass(frozen=True)
class Segment:
    """One straight line or circular arc of a curve (metres, radians).

    A line goes from ``start`` to ``end``.  An arc has ``centre``, ``radius``, the
    angle ``theta0`` of its start point and the signed ``sweep`` (positive is
    counter-clockwise).
    """

    kind: str  # "line" or "arc"
    start: tuple[float, float]
    end: tuple[float, float]
    centre: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.0
    theta0: float = 0.0
    sweep: float = 0.0

    @property
    def length(self) -> float:
        if self.kind == "arc":
            return abs(self.sweep) * self.radius
        return float(np.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1]))

    def points(self, s: np.ndarray) -> np.ndarray:
        """Points at arc lengths ``s`` (metres from the start) as a ``2 x m`` array."""
        s = np.asarray(s, dtype=float)
        length = self.length
        if self.kind == "arc":
            th = self.theta0 + np.sign(self.sweep) * s / self.radius
            return np.vstack(
                [
                    self.centre[0] + self.radius * np.cos(th),
                    self.centre[1] + self.radius * np.sin(th),
                ]
            )
        t = s / length if length > 0 else np.zeros_like(s)
        p0 = np.asarray(self.start, dtype=float)[:, None]
        p1 = np.asarray(self.end, dtype=float)[:, None]
        return p0 + (p1 - p0) * t[None, :]


def _line(a: np.ndarray, b: np.ndarray) -> Segment:
    return Segment("line", (float(a[0]), float(a[1])), (float(b[0]), float(b[1])))


@dataclass
class CellCurve:
    """The smooth curve of a cell path.

    Attributes
    ----------
    cells:
        The path with consecutive repeats removed.
    segments:
        Lines and arcs in order; their lengths add up to ``length``.
    checkpoints:
        Arc length (metres) of each cell's checkpoint, one per entry of ``cells``.
    arc_cells:
        Indices into ``cells`` of the cells where the path turns (an arc was used).
    """

    cells: list[Cell]
    segments: list[Segment]
    checkpoints: np.ndarray
    arc_cells: list[int]
    origin: np.ndarray = field(default_factory=lambda: np.zeros(2))
    _cum: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        lengths = np.array([seg.length for seg in self.segments], dtype=float)
        self._cum = np.concatenate([[0.0], np.cumsum(lengths)])

    @property
    def length(self) -> float:
        """Total arc length, metres."""
        return float(self._cum[-1])

    def points_at(self, s: Sequence[float] | np.ndarray) -> np.ndarray:
        """Points at arc lengths ``s`` (clipped to ``[0, length]``) as ``2 x m``."""
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, self.length)
        out = np.empty((2, s.size))
        if not self.segments:
            out[:] = self.origin[:, None]
            return out
        idx = np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0, len(self.segments) - 1)
        for k in np.unique(idx):
            mask = idx == k
            seg = self.segments[k]
            out[:, mask] = seg.points(np.minimum(s[mask] - self._cum[k], seg.length))
        return out

    def dense(self, spacing: float = 0.005) -> np.ndarray:
        """The curve as a polyline with at most ``spacing`` metres between vertices."""
        n = max(2, int(np.ceil(self.length / spacing)) + 1)
        return self.points_at(np.linspace(0.0, self.length, n))


def _piece(arena: Arena, prev: Cell | None, cell: Cell, nxt: Cell | None, turn_radius: float):
    """Segments of ``cell``'s piece and whether it turns."""
    c = arena.cell_center(cell)
    half = np.array(arena.cell_size) / 2.0

    def direction(a: Cell, b: Cell) -> np.ndarray:
        d = np.array([b[0] - a[0], b[1] - a[1]], dtype=float)
        if abs(d).sum() != 1:
            raise ValueError(f"cells {a} and {b} are not 4-adjacent")
        return d

    if prev is None:
        if nxt is None:
            return [], False
        d_out = direction(cell, nxt)
        return [_line(c, c + d_out * half)], False
    d_in = direction(prev, cell)
    entry = c - d_in * half
    if nxt is None:
        return [_line(entry, c)], False
    d_out = direction(cell, nxt)
    exit_ = c + d_out * half
    if np.array_equal(d_in, d_out):
        return [_line(entry, exit_)], False
    if np.array_equal(d_in, -d_out):
        return [_line(entry, c), _line(c, entry)], False
    r = turn_radius * float(min(half))
    a0 = c - d_in * r
    a1 = c + d_out * r
    centre = a0 + d_out * r
    theta0 = float(np.arctan2(a0[1] - centre[1], a0[0] - centre[0]))
    ccw = d_in[0] * d_out[1] - d_in[1] * d_out[0] > 0
    arc = Segment(
        "arc",
        (float(a0[0]), float(a0[1])),
        (float(a1[0]), float(a1[1])),
        centre=(float(centre[0]), float(centre[1])),
        radius=r,
        theta0=theta0,
        sweep=np.pi / 2 if ccw else -np.pi / 2,
    )
    segs = []
    if np.linalg.norm(a0 - entry) > 1e-12:
        segs.append(_line(entry, a0))
    segs.append(arc)
    if np.linalg.norm(exit_ - a1) > 1e-12:
        segs.append(_line(a1, exit_))
    return segs, True


def _collapse(path: Sequence[Cell]) -> list[Cell]:
    out: list[Cell] = []
    for cell in path:
        cell = (int(cell[0]), int(cell[1]))
        if not out or out[-1] != cell:
            out.append(cell)
    return out


def cell_curve(arena: Arena, path: Sequence[Cell], *, turn_radius: float = 1.0) -> CellCurve:
    """The smooth curve of ``path`` on ``arena``.

    Parameters
    ----------
    arena:
        The grid over the Robotarium floor.
    path:
        Cells, 4-adjacent or repeated (waiting); at least one.
    turn_radius:
        Fillet radius in turn cells as a fraction of half the smaller cell side, in (0, 1].

    Raises
    ------
    ValueError
        On an empty path, a cell off the grid or two consecutive cells that are not
        4-adjacent.
    """
    if len(path) == 0:
        raise ValueError("a cell path needs at least one cell")
    if not 0.0 < turn_radius <= 1.0:
        raise ValueError(f"turn_radius must be in (0, 1], got {turn_radius!r}")
    cells = _collapse(path)
    segments: list[Segment] = []
    checkpoints = np.zeros(len(cells))
    arc_cells: list[int] = []
    s = 0.0
    for i, cell in enumerate(cells):
        prev = cells[i - 1] if i > 0 else None
        nxt = cells[i + 1] if i + 1 < len(cells) else None
        segs, turns = _piece(arena, prev, cell, nxt, turn_radius)
        piece_len = sum(seg.length for seg in segs)
        if prev is None:
            checkpoints[i] = s
        elif nxt is None:
            checkpoints[i] = s + piece_len
        else:
            checkpoints[i] = s + piece_len / 2.0
        if turns:
            arc_cells.append(i)
        segments.extend(segs)
        s += piece_len
    return CellCurve(cells, segments, checkpoints, arc_cells, origin=arena.cell_center(cells[0]))


@dataclass
class Trajectory:
    """A robot's planned path in metres, split into one group of waypoints per move.

    Attributes
    ----------
    path:
        The cell path as planned (repeats kept).
    curve:
        Its smooth curve.
    moves:
        ``moves[k]`` is the ``2 x n_k`` array of waypoints of move ``path[k] ->
        path[k+1]``, the last one on the checkpoint of ``path[k+1]``.
    points_per_cell:
        Waypoints per cell moved.
    move_spans:
        ``(s0, s1)``: the arc lengths (metres) where move ``k`` starts and ends.
    kind:
        ``"arcs"`` (lines and arcs, :func:`cell_curve`) or ``"spline"``
        (the curvature-continuous B-spline of :mod:`rmpp.spline`).
    """

    path: list[Cell]
    curve: CellCurve | SplineCurve
    moves: list[np.ndarray]
    points_per_cell: int
    move_spans: list[tuple[float, float]] = field(default_factory=list)
    kind: str = "arcs"

    def move_polyline(self, k: int, spacing: float = 0.005, back: float = 0.0) -> np.ndarray:
        """The curve of move ``k`` as a dense ``2 x m`` polyline (metres).

        ``back`` (m, >= 0): start that far before the move along the curve (not
        before the curve's start), where a robot granted the move on arriving within
        ``E_limit`` of its first checkpoint still is.  A wait (a move of length 0) is
        its checkpoint alone.
        """
        s0, s1 = self.move_spans[k]
        if back < 0:
            raise ValueError(f"back must be >= 0 m, got {back!r}")
        if s1 > s0:
            s0 = max(0.0, s0 - back)
        n = max(2, int(np.ceil((s1 - s0) / spacing)) + 1)
        return self.curve.points_at(np.linspace(s0, s1, n))

    @property
    def points(self) -> np.ndarray:
        """All waypoints in order as ``2 x M`` (the start checkpoint first)."""
        first = self.curve.points_at([0.0])
        return np.hstack([first, *self.moves]) if self.moves else first

    @property
    def start(self) -> np.ndarray:
        return self.curve.points_at([0.0])[:, 0]

    @property
    def goal(self) -> np.ndarray:
        return self.curve.points_at([self.curve.length])[:, 0]


#: The kinds of curve a cell path can become (``execution.trajectory``).
TRAJECTORY_KINDS = ("arcs", "spline")


def build_trajectory(
    arena: Arena,
    path: Sequence[Cell],
    points_per_cell: int = 6,
    *,
    turn_radius: float = 1.0,
    kind: str = "arcs",
    spline_margin: float = DEFAULT_MARGIN,
    start: Sequence[float] | np.ndarray | None = None,
) -> Trajectory:
    """Curve and waypoints of ``path`` with ``points_per_cell`` points per cell moved.

    Parameters
    ----------
    arena:
        The grid over the Robotarium floor.
    path:
        The planned cells (repeats mean waiting).
    points_per_cell:
        Waypoints per move (>= 1), equally spaced in arc length.
    turn_radius:
        See :func:`cell_curve` (lines and arcs only).
    kind:
        ``"arcs"`` or ``"spline"`` (:data:`TRAJECTORY_KINDS`).
    spline_margin:
        Clearance of a spline to the border of each move's two cells, fraction of
        the smaller cell side (:func:`rmpp.spline.spline_curve`).
    start:
        Spline only: where the robot stands in the first cell (metres); the curve
        starts there instead of at the centre (see :func:`rmpp.spline.spline_curve`).
    """
    if kind not in TRAJECTORY_KINDS:
        raise ValueError(f"trajectory kind must be one of {TRAJECTORY_KINDS}, got {kind!r}")
    if int(points_per_cell) != points_per_cell or points_per_cell < 1:
        raise ValueError(f"points_per_cell must be a positive integer, got {points_per_cell!r}")
    ppc = int(points_per_cell)
    curve: CellCurve | SplineCurve
    if kind == "spline":
        curve = spline_curve(arena, path, margin=spline_margin, start=start)
    else:
        curve = cell_curve(arena, path, turn_radius=turn_radius)
    moves: list[np.ndarray] = []
    spans: list[tuple[float, float]] = []
    ci = 0  # index into curve.cells of the current cell
    for k in range(len(path) - 1):
        a, b = tuple(path[k]), tuple(path[k + 1])
        if a == b:
            moves.append(curve.points_at([curve.checkpoints[ci]]))
            spans.append((float(curve.checkpoints[ci]), float(curve.checkpoints[ci])))
            continue
        s0, s1 = curve.checkpoints[ci], curve.checkpoints[ci + 1]
        moves.append(curve.points_at(s0 + (s1 - s0) * np.arange(1, ppc + 1) / ppc))
        spans.append((float(s0), float(s1)))
        ci += 1
    return Trajectory([as_cell(c) for c in path], curve, moves, ppc, spans, kind)
