"""The probabilistic world the planner sees, and the updates that change it.

Conventions (``docs/method.md`` section 1):

* A cell is ``(x, y)`` with ``x`` in ``0..W-1`` left to right and ``y`` in
  ``0..H-1`` bottom to top.  Its flat index is ``y * W + x``.
* ``zone_prob[y, x, k]`` is the probability that cell ``(x, y)`` belongs to
  zone ``k``; ``obstacle_prob[y, x]`` that it is an obstacle.  Both arrays are
  indexed bottom row first (``y = 0``), whatever order a file lists rows in.
* Zone ``k`` (0-based) has the letter ``chr(ord('b') + k)``: the thesis
  reserves ``a`` for obstacles.  Optional names are aliases of the letters.

These are plain data; validation happens where data enters
(:mod:`rmpp.scenario`), and algorithms live elsewhere.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

Cell = tuple[int, int]


def as_cell(c: Iterable[int]) -> Cell:
    """``c`` (a cell as a tuple, list or array of two ints) as a :data:`Cell` tuple.

    Raises ``ValueError`` when ``c`` does not hold exactly two values.
    """
    x, y = c
    return (x, y)


OBSTACLE_LETTER = "a"


def zone_letter(k: int) -> str:
    """Letter of the 0-based zone ``k``: 0 -> 'b', 1 -> 'c', ..."""
    if not 0 <= k < 25:
        raise ValueError(f"zone index {k} outside 0..24 (letters b..z)")
    return chr(ord("b") + k)


@dataclass
class Environment:
    """Grid size, zone probabilities and obstacle probabilities at one moment."""

    width: int
    height: int
    zone_prob: np.ndarray  # (H, W, Nz), float in [0, 1]
    obstacle_prob: np.ndarray  # (H, W), float in [0, 1]
    zone_names: tuple[str, ...] = ()  # optional names, same order as letters

    def __post_init__(self) -> None:
        self.zone_prob = np.asarray(self.zone_prob, dtype=float).reshape(
            self.height, self.width, -1
        )
        self.obstacle_prob = np.asarray(self.obstacle_prob, dtype=float).reshape(
            self.height, self.width
        )
        if not self.zone_names:
            self.zone_names = self.zone_letters

    @property
    def n_zones(self) -> int:
        return int(self.zone_prob.shape[2])

    @property
    def n_cells(self) -> int:
        return self.width * self.height

    @property
    def zone_letters(self) -> tuple[str, ...]:
        return tuple(zone_letter(k) for k in range(self.zone_prob.shape[2]))

    def zone_index(self, key: str) -> int:
        """0-based index of a zone given by letter (any case) or by name."""
        low = key.lower()
        letters = self.zone_letters
        if low in letters:
            return letters.index(low)
        if key in self.zone_names:
            return self.zone_names.index(key)
        raise KeyError(key)

    def index(self, cell: Cell) -> int:
        x, y = cell
        return y * self.width + x

    def cell(self, index: int) -> Cell:
        return (int(index % self.width), int(index // self.width))

    def in_grid(self, cell: Cell) -> bool:
        x, y = cell
        return 0 <= x < self.width and 0 <= y < self.height

    def neighbours(self, cell: Cell) -> list[Cell]:
        """The 4-adjacent cells inside the grid."""
        x, y = cell
        out = [(x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)]
        return [c for c in out if self.in_grid(c)]

    def copy(self) -> Environment:
        return replace(
            self, zone_prob=self.zone_prob.copy(), obstacle_prob=self.obstacle_prob.copy()
        )

    def apply(self, update: EnvironmentUpdate) -> Environment:
        """A new environment with ``update`` applied (``self`` is unchanged)."""
        env = self.copy()
        if update.zone_dense is not None:
            env.zone_prob = np.array(update.zone_dense, dtype=float).reshape(env.zone_prob.shape)
        elif update.replace_zones:
            env.zone_prob[:] = 0.0
        for x, y, k, p in update.zone_rows:
            env.zone_prob[y, x, k] = p
        if update.obstacle_dense is not None:
            env.obstacle_prob = np.array(update.obstacle_dense, dtype=float).reshape(
                env.obstacle_prob.shape
            )
        for x, y, p in update.obstacle_rows:
            env.obstacle_prob[y, x] = p
        return env


@dataclass(frozen=True, eq=False)  # dense arrays: compare by identity
class EnvironmentUpdate:
    """A change of zone and/or obstacle probabilities.

    Rows are applied after the dense arrays, so an update can replace
    everything and then patch a few cells.  Zone rows use 0-based zone indices
    (the scenario loader turns letters and names into indices).
    """

    zone_rows: tuple[tuple[int, int, int, float], ...] = ()  # (x, y, k, p)
    obstacle_rows: tuple[tuple[int, int, float], ...] = ()  # (x, y, p)
    zone_dense: np.ndarray | None = None  # (H, W, Nz) full replacement
    obstacle_dense: np.ndarray | None = None  # (H, W) full replacement
    replace_zones: bool = False  # clear every zone probability before the rows

    def touched_cells(self, env: Environment) -> set[Cell]:
        """Cells whose probabilities this update may change."""
        if self.zone_dense is not None or self.obstacle_dense is not None or self.replace_zones:
            return {(x, y) for y in range(env.height) for x in range(env.width)}
        return {(x, y) for x, y, _, _ in self.zone_rows} | {
            (x, y) for x, y, _ in self.obstacle_rows
        }


EventKind = Literal["instant", "change"]


@dataclass(frozen=True)
class EnvironmentEvent:
    """A timed environment update (thesis 3.1).

    ``kind == "instant"`` is INSTANT CHANGE: apply now and replan now.
    ``kind == "change"`` is CHANGE: buffer it; it is applied at the next replan.

    Trigger: either ``time_s`` (mission clock, seconds since the mission loop
    began) or ``stage`` + ``cells`` (once the team has made ``cells`` cell moves
    in the 1-based LTL/Boolean stage ``stage``).  Exactly one of the two forms.
    """

    kind: EventKind
    update: EnvironmentUpdate
    time_s: float | None = None
    stage: int | None = None
    cells: int | None = None
    label: str = ""
    index: int = field(default=0, compare=False)  # position in the scenario's list
