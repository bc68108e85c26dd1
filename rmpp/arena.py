"""The planning grid laid over the Robotarium arena: cells <-> metres in one place.

The arena is ``x in [-1.6, 1.6]``, ``y in [-1.0, 1.0]`` metres (both API
generations).  A ``SECURE_AREA`` margin is left to the walls on every side
(thesis 4.1): ``secure_area`` is the fraction of each dimension kept free on
*each* side, so ``secure_area = 0.05`` leaves 0.16 m to the left and right walls
and 0.10 m to the top and bottom walls.  The remaining rectangle is cut into the
planner's ``W x H`` cells; cell ``(x, y)`` follows the project convention (``x``
left to right, ``y`` bottom to top).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from rmpp.environment import Cell

ARENA_BOUNDS: tuple[float, float, float, float] = (-1.6, 1.6, -1.0, 1.0)
"""``(x_min, x_max, y_min, y_max)`` of the Robotarium floor, metres."""

DEFAULT_SECURE_AREA = 0.05

__all__ = ["ARENA_BOUNDS", "DEFAULT_SECURE_AREA", "Arena"]


@dataclass(frozen=True)
class Arena:
    """A ``width x height`` grid over the usable part of the arena.

    Parameters
    ----------
    width, height:
        Number of cells along x and y.
    secure_area:
        Fraction of each arena dimension left free on each side, in ``[0, 0.5)``.
    bounds:
        ``(x_min, x_max, y_min, y_max)`` of the whole arena, metres.
    """

    width: int
    height: int
    secure_area: float = DEFAULT_SECURE_AREA
    bounds: tuple[float, float, float, float] = ARENA_BOUNDS

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"Arena.{name} must be a positive integer, got {value!r}")
        if not 0.0 <= float(self.secure_area) < 0.5:
            raise ValueError(f"Arena.secure_area must be in [0, 0.5), got {self.secure_area!r}")
        x0, x1, y0, y1 = self.bounds
        if not (x1 > x0 and y1 > y0):
            raise ValueError(
                f"Arena.bounds must be (x_min, x_max, y_min, y_max), got {self.bounds}"
            )

    # -- geometry of the usable rectangle ------------------------------------------------

    @property
    def margin(self) -> tuple[float, float]:
        """Margin to the walls ``(along x, along y)``, metres."""
        x0, x1, y0, y1 = self.bounds
        return (self.secure_area * (x1 - x0), self.secure_area * (y1 - y0))

    @property
    def grid_bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the gridded rectangle, metres."""
        x0, x1, y0, y1 = self.bounds
        mx, my = self.margin
        return (x0 + mx, x1 - mx, y0 + my, y1 - my)

    @property
    def cell_size(self) -> tuple[float, float]:
        """Cell width and height, metres."""
        gx0, gx1, gy0, gy1 = self.grid_bounds
        return ((gx1 - gx0) / self.width, (gy1 - gy0) / self.height)

    # -- conversions ---------------------------------------------------------------------

    def contains(self, cell: Cell) -> bool:
        """Whether ``cell`` lies on the grid."""
        x, y = cell
        return 0 <= x < self.width and 0 <= y < self.height

    def _check(self, cell: Cell) -> None:
        if not self.contains(cell):
            raise ValueError(f"cell {cell!r} is outside the {self.width} x {self.height} grid")

    def cell_center(self, cell: Cell) -> np.ndarray:
        """Centre of ``cell`` as a ``(2,)`` array, metres."""
        self._check(cell)
        gx0, _, gy0, _ = self.grid_bounds
        cw, ch = self.cell_size
        return np.array([gx0 + (cell[0] + 0.5) * cw, gy0 + (cell[1] + 0.5) * ch])

    def cell_centers(self, cells: Iterable[Cell]) -> np.ndarray:
        """Centres of ``cells`` as a ``2 x n`` array (the Robotarium's column layout)."""
        cols = [self.cell_center(c) for c in cells]
        return np.array(cols, dtype=float).T.reshape(2, len(cols))

    def cell_rect(self, cell: Cell) -> tuple[float, float, float, float]:
        """``(x_left, y_bottom, width, height)`` of ``cell``, metres."""
        self._check(cell)
        gx0, _, gy0, _ = self.grid_bounds
        cw, ch = self.cell_size
        return (gx0 + cell[0] * cw, gy0 + cell[1] * ch, cw, ch)

    def cell_of(self, point: Iterable[float]) -> Cell:
        """The cell containing ``point`` (metres); points off the grid go to the nearest cell."""
        px, py = (float(v) for v in list(point)[:2])
        gx0, _, gy0, _ = self.grid_bounds
        cw, ch = self.cell_size
        ix = int(np.clip(np.floor((px - gx0) / cw), 0, self.width - 1))
        iy = int(np.clip(np.floor((py - gy0) / ch), 0, self.height - 1))
        return (ix, iy)

    def cells_of(self, points: np.ndarray) -> list[Cell]:
        """Cells of the columns of a ``2 x N`` (or ``3 x N`` pose) array."""
        pts = np.asarray(points, dtype=float)
        return [self.cell_of(pts[:2, i]) for i in range(pts.shape[1])]

    def initial_poses(self, cells: Iterable[Cell], heading: float = 0.0) -> np.ndarray:
        """``3 x N`` poses at the centres of ``cells`` with one heading (radians)."""
        centres = self.cell_centers(list(cells))
        return np.vstack([centres, np.full((1, centres.shape[1]), float(heading))])
