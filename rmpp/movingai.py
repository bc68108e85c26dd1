"""Reading MovingAI grid maps (``.map`` files of the grid-pathfinding benchmark).

Format (N. Sturtevant, "Benchmarks for Grid-Based Pathfinding", 2012): four
header lines ``type octile``, ``height H``, ``width W``, ``map``, then ``H`` rows
of ``W`` characters, the first row being the top of the map.  ``.``, ``G`` and
``S`` are passable; ``@``, ``O``, ``T`` and ``W`` are blocked.

The result is a boolean array indexed ``[y, x]`` with ``y = 0`` the **bottom**
row (the project convention), so the file's first row becomes ``y = H - 1``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rmpp.errors import ScenarioError

__all__ = ["FREE_CHARS", "BLOCKED_CHARS", "parse_map", "read_map"]

FREE_CHARS = frozenset(".GS")
BLOCKED_CHARS = frozenset("@OTW")


def parse_map(text: str, *, source: str = "<map>") -> np.ndarray:
    """Parse the text of a MovingAI map.

    Parameters
    ----------
    text:
        The whole file content.
    source:
        Name used in error messages.

    Returns
    -------
    numpy.ndarray
        ``blocked[y, x]`` (bool, shape ``(H, W)``), ``y = 0`` the bottom row.

    Raises
    ------
    ScenarioError
        On a malformed header, wrong row count or length, or an unknown character.
    """
    lines = text.splitlines()
    header: dict[str, str] = {}
    i = 0
    while i < len(lines) and lines[i].strip().lower() != "map":
        parts = lines[i].split()
        if parts:
            header[parts[0].lower()] = parts[1] if len(parts) > 1 else ""
        i += 1
    if i == len(lines):
        raise ScenarioError("MovingAI map has no 'map' line", source=source)
    try:
        height = int(header["height"])
        width = int(header["width"])
    except (KeyError, ValueError) as exc:
        raise ScenarioError(
            "MovingAI map header needs 'height H' and 'width W'",
            source=source,
            field="header",
            value=header,
        ) from exc
    rows = [ln.rstrip("\r\n") for ln in lines[i + 1 :]]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != height:
        raise ScenarioError(
            f"MovingAI map declares height {height} but has {len(rows)} rows", source=source
        )
    blocked = np.zeros((height, width), dtype=bool)
    for r, row in enumerate(rows):
        if len(row) != width:
            raise ScenarioError(
                f"MovingAI map row {r + 1} has {len(row)} characters, width is {width}",
                source=source,
            )
        y = height - 1 - r  # first row of the file is the top of the map
        for x, ch in enumerate(row):
            if ch in BLOCKED_CHARS:
                blocked[y, x] = True
            elif ch not in FREE_CHARS:
                raise ScenarioError(
                    f"unknown MovingAI map character at row {r + 1}, column {x + 1}",
                    source=source,
                    value=ch,
                )
    return blocked


def read_map(path: str | Path) -> np.ndarray:
    """Read a MovingAI ``.map`` file; see :func:`parse_map`."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ScenarioError(f"cannot read MovingAI map: {exc}", source=str(p)) from exc
    return parse_map(text, source=str(p))
