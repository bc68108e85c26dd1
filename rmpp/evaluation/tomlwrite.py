"""A small TOML writer for the scenario and sweep schemas (nested tables, arrays of
tables, lists of scalars or lists).  ``tomllib`` reads; the standard library has no
writer, and the schemas need only this much."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping

__all__ = ["dumps"]


def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v) or math.isinf(v):
            raise ValueError(f"TOML has no {v!r} in these schemas")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_scalar(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_key(k)} = {_scalar(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} as TOML")


def _key(k: str) -> str:
    k = str(k)
    return k if k and all(c.isalnum() or c in "_-" for c in k) else json.dumps(k)


def _is_table_array(v) -> bool:
    return isinstance(v, (list, tuple)) and bool(v) and all(isinstance(x, Mapping) for x in v)


def _table(d: Mapping, prefix: str, out: list[str]) -> None:
    subtables = []
    for k, v in d.items():
        if v is None:
            continue
        if isinstance(v, Mapping) and not _inline(v):
            subtables.append((k, v))
        elif _is_table_array(v):
            subtables.append((k, v))
        else:
            out.append(f"{_key(k)} = {_scalar(v)}")
    for k, v in subtables:
        name = f"{prefix}{_key(k)}"
        if isinstance(v, Mapping):
            out.append("")
            out.append(f"[{name}]")
            _table(v, name + ".", out)
        else:
            for item in v:
                out.append("")
                out.append(f"[[{name}]]")
                _table(item, name + ".", out)


def _inline(v: Mapping) -> bool:
    """Small mappings of lists (zones.cells, zone_cells) stay inline only when empty."""
    return not v


def dumps(d: Mapping) -> str:
    """The TOML text of ``d`` (``tomllib.loads(dumps(d)) == d`` for these schemas)."""
    out: list[str] = []
    _table(d, "", out)
    return "\n".join(out).lstrip("\n") + "\n"
