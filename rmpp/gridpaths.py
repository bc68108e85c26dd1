"""Shortest 4-connected paths on a bare grid (no probabilities).

The supervisor's tests and benchmark need plain crossing paths without running the
MILP; keeping the search here means they share one implementation.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Collection

import numpy as np

from rmpp.environment import Cell


def shortest_path(
    width: int,
    height: int,
    start: Cell,
    goal: Cell,
    *,
    blocked: Collection[Cell] = (),
    rng: np.random.Generator | None = None,
) -> list[Cell] | None:
    """A shortest 4-connected path from ``start`` to ``goal`` avoiding ``blocked``.

    Breadth-first search; with ``rng`` the neighbour order is shuffled at every cell,
    so ties between equally short paths are broken at random (crossing paths for
    benchmarks).  Returns the cells from ``start`` to ``goal`` inclusive, or ``None``
    when ``goal`` cannot be reached.
    """
    blocked = set(blocked)
    prev: dict[Cell, Cell | None] = {start: None}
    queue = deque([start])
    while queue:
        c = queue.popleft()
        if c == goal:
            break
        nbs = [(c[0] + 1, c[1]), (c[0] - 1, c[1]), (c[0], c[1] + 1), (c[0], c[1] - 1)]
        if rng is not None:
            rng.shuffle(nbs)
        for d in nbs:
            if 0 <= d[0] < width and 0 <= d[1] < height and d not in prev and d not in blocked:
                prev[d] = c
                queue.append(d)
    if goal not in prev:
        return None
    path = [goal]
    while (p := prev[path[-1]]) is not None:
        path.append(p)
    return path[::-1]
