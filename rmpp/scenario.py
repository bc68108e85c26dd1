"""Scenarios: the data a mission starts from, and loading it from TOML/JSON/dicts.

A :class:`Scenario` bundles the environment (grid, zone and obstacle
probabilities), the robots' start cells, the mission, the planner and
execution parameters, and timed environment events.  The file format is
documented in ``docs/scenario_format.md``; TOML and JSON share one schema (a
JSON file is the same tree as the TOML one).

Everything is validated here, at the boundary: every problem raises
:class:`rmpp.errors.ScenarioError` naming the file, the dotted field and the
offending value.  Algorithms downstream trust a loaded scenario.

Dense ``H x W`` matrices in files are written as a map is drawn, first row =
top row (``y = H - 1``); the loader flips them so arrays are ``[y, x]`` with
``y = 0`` at the bottom.
"""

from __future__ import annotations

import difflib
import json
import math
import re
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from rmpp.environment import (
    OBSTACLE_LETTER,
    Cell,
    Environment,
    EnvironmentEvent,
    EnvironmentUpdate,
    zone_letter,
)
from rmpp.errors import FormulaError, ScenarioError
from rmpp.params import ExecutionParams, Mission, PlannerParams
from rmpp.sensor_model import KindSensor, SensorModel
from rmpp.true_world import TrueWorld, sample_world

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "Mission",
    "PlannerParams",
    "ExecutionParams",
    "Scenario",
    "load_scenario",
    "scenario_from_dict",
    "scenario_to_dict",
    "register_embedded",
    "embedded_names",
]


@dataclass
class Scenario:
    """A complete mission set-up.

    Attributes
    ----------
    name:
        Short identifier.
    environment:
        Grid and probabilities at the start.
    robots:
        Start cell of each robot, in robot order.
    mission:
        The goal.
    planner, execution:
        Parameters (see their classes for defaults).
    events:
        Timed environment updates, in file order (``EnvironmentEvent.index``).
    source:
        Where the scenario came from (a path or ``"<dict>"``).
    seed:
        Seed of every random choice of a run (``rmpp.seeding.make_rng``).
    sensor:
        The robots' sensor model (table ``[sensor]``), or None: closed-loop
        evaluation senses perfectly, and a discovery mission too.
    world:
        The hidden true world of a discovery mission (table ``[world]``), or None
        (an ordinary mission: nothing is sensed on the Robotarium).
    """

    name: str
    environment: Environment
    robots: list[Cell]
    mission: Mission = field(default_factory=Mission)
    planner: PlannerParams = field(default_factory=PlannerParams)
    execution: ExecutionParams = field(default_factory=ExecutionParams)
    events: list[EnvironmentEvent] = field(default_factory=list)
    source: str = "<dict>"
    seed: int = 0
    sensor: SensorModel | None = None
    world: TrueWorld | None = None

    @property
    def n_robots(self) -> int:
        return len(self.robots)


# --------------------------------------------------------------------------- registry

_EMBEDDED: dict[str, dict] = {}


def register_embedded(name: str, data: dict) -> None:
    """Register scenario data under a file basename (used by Robotarium bundles).

    :func:`load_scenario` looks the basename of its path up here before
    touching the file system, so a bundle that embeds its scenario as a dict
    never reads a file.  ``data`` has the file's schema (as from ``json.load``).
    """
    if not isinstance(data, Mapping):
        raise ScenarioError("embedded scenario data must be a dict", source=name)
    _EMBEDDED[Path(name).name] = dict(data)


def embedded_names() -> list[str]:
    """Basenames currently registered with :func:`register_embedded`."""
    return sorted(_EMBEDDED)


# --------------------------------------------------------------------------- loading


def load_scenario(path: str | Path, relative_to: str | Path | None = None) -> Scenario:
    """Load a scenario from a ``.toml`` or ``.json`` file (or the embedded registry).

    Parameters
    ----------
    path:
        File path.  Its basename is looked up in the embedded registry first.
    relative_to:
        Directory (or a file inside it) that a relative ``path`` is resolved
        against; default the current directory.  Paths inside the scenario
        (``grid.map``) are resolved against the scenario file's directory.

    Raises
    ------
    ScenarioError
        When the file cannot be read or parsed, or fails validation.
    """
    p = Path(path)
    if p.name in _EMBEDDED:
        return scenario_from_dict(_EMBEDDED[p.name], source=p.name)
    if relative_to is not None and not p.is_absolute():
        base = Path(relative_to)
        p = (base.parent if base.suffix else base) / p
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ScenarioError(
            f"cannot read scenario file: {exc.strerror or exc}", source=str(p)
        ) from exc
    # utf-8-sig: a byte-order mark (some Windows editors write one) is skipped.
    if p.suffix.lower() == ".json":
        try:
            data = json.loads(raw.decode("utf-8-sig"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"invalid JSON: {exc}", source=str(p)) from exc
    else:
        try:
            data = tomllib.loads(raw.decode("utf-8-sig"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"invalid TOML: {exc}", source=str(p)) from exc
    if not isinstance(data, dict):
        raise ScenarioError("a scenario must be a table/object at top level", source=str(p))
    if "mission" not in data:
        # a file without one would plan the goal 'true' and report success; the dict
        # API keeps that default for programs that build scenarios in pieces
        raise ScenarioError(
            'missing [mission] table (formula = "..."; write formula = "true" for a '
            "scenario that only places robots)",
            source=str(p),
            field="mission",
        )
    return scenario_from_dict(data, source=str(p), base_dir=p.parent)


# Allowed keys per table: the schema in one place (docs/scenario_format.md).
_TOP_KEYS = {
    "name",
    "seed",
    "robots",
    "grid",
    "zones",
    "mission",
    "planner",
    "execution",
    "events",
    "description",
    "sensor",
    "world",
}
_SENSOR_KEYS = {"seed", "zones", "obstacles"}
_KIND_SENSOR_KEYS = {"range", "detection", "false_alarm"}
_WORLD_KEYS = {"seed", "zones", "obstacles"}
_GRID_KEYS = {"width", "height", "map", "obstacles", "obstacle_rows"}
_ZONE_KEYS = {"names", "count", "rows", "cells", "dense"}
_MISSION_KEYS = {"kind", "formula"}
_EVENT_KEYS = {
    "kind",
    "time_s",
    "stage",
    "cells",
    "label",
    "replace_zones",
    "zone_rows",
    "zone_cells",
    "zone_dense",
    "obstacle_rows",
    "obstacles",
}


class _Ctx:
    """Error helper carrying the source name."""

    def __init__(self, source: str):
        self.source = source

    def err(self, msg: str, fld: str, value: Any = ScenarioError._MISSING) -> ScenarioError:
        return ScenarioError(msg, source=self.source, field=fld, value=value)

    def check_keys(self, table: Any, allowed: set[str], where: str) -> dict:
        if not isinstance(table, Mapping):
            raise self.err("expected a table/object", where or "<top>", table)
        for k in table:
            if k not in allowed:
                close = difflib.get_close_matches(str(k), sorted(allowed), n=1)
                hint = f"; did you mean '{close[0]}'?" if close else ""
                known = ", ".join(sorted(allowed))
                raise self.err(
                    f"unknown key{hint} (allowed: {known})", f"{where}.{k}" if where else str(k), k
                )
        return dict(table)

    def number(self, v: Any, fld: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.err("expected a finite number", fld, v)
        return float(v)

    def integer(self, v: Any, fld: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            if isinstance(v, float) and v.is_integer():
                return int(v)
            raise self.err("expected an integer", fld, v)
        return int(v)

    def prob(self, v: Any, fld: str) -> float:
        p = self.number(v, fld)
        if not 0.0 <= p <= 1.0:
            raise self.err("probability outside [0, 1]", fld, v)
        return p

    def cell(self, v: Any, fld: str, w: int, h: int) -> Cell:
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            raise self.err("a cell is [x, y]", fld, v)
        x, y = self.integer(v[0], fld), self.integer(v[1], fld)
        if not (0 <= x < w and 0 <= y < h):
            raise self.err(
                f"cell outside the {w} x {h} grid (x in 0..{w - 1}, y in 0..{h - 1})", fld, list(v)
            )
        return (x, y)

    def dense(self, v: Any, fld: str, w: int, h: int) -> np.ndarray:
        """An H x W matrix written top row first -> array [y, x], y = 0 bottom."""
        if not isinstance(v, (list, tuple)) or len(v) != h:
            raise self.err(
                f"a dense matrix needs {h} rows (top row first)",
                fld,
                f"{len(v)} rows" if isinstance(v, (list, tuple)) else v,
            )
        out = np.zeros((h, w))
        for r, row in enumerate(v):
            if not isinstance(row, (list, tuple)) or len(row) != w:
                raise self.err(f"row {r} of a dense matrix needs {w} entries", f"{fld}[{r}]", row)
            for c, p in enumerate(row):
                out[h - 1 - r, c] = self.prob(p, f"{fld}[{r}][{c}]")
        return out


class _Zones:
    """Zone letters and names, for resolving zone ids in rows and events."""

    def __init__(self, names: list[str]):
        self.names = names
        self.letters = [zone_letter(k) for k in range(len(names))]

    def index(self, key: Any, ctx: _Ctx, fld: str) -> int:
        if isinstance(key, str):
            if key in self.names and len(key) > 1:
                return self.names.index(key)
            low = key.lower()
            if low == OBSTACLE_LETTER:
                raise ctx.err("'a' is reserved for obstacles; zones are b, c, ...", fld, key)
            if low in self.letters:
                return self.letters.index(low)
        defined = ", ".join(
            f"{lt}" + (f" ({n})" if n != lt else "") for lt, n in zip(self.letters, self.names)
        )
        raise ctx.err(f"zone does not exist (defined zones: {defined or 'none'})", fld, key)


def _zone_keys_used(zt: Mapping) -> list[Any]:
    keys: list[Any] = []
    for r in zt.get("rows", []) or []:
        if isinstance(r, (list, tuple)) and len(r) == 4:
            keys.append(r[2])
    keys.extend((zt.get("cells") or {}).keys())
    keys.extend((zt.get("dense") or {}).keys())
    return keys


def _zone_names(zt: Mapping, ctx: _Ctx) -> list[str]:
    """Defined zones: ``names``, else ``count``, else inferred from the letters used."""
    names = zt.get("names")
    count = zt.get("count")
    if names is not None:
        if not isinstance(names, list) or not all(isinstance(n, str) and n for n in names):
            raise ctx.err("expected a list of non-empty strings", "zones.names", names)
        if len(set(names)) != len(names):
            raise ctx.err("zone names must be distinct", "zones.names", names)
        if len(names) > 25:
            raise ctx.err("at most 25 zones (letters b..z)", "zones.names", len(names))
        for i, n in enumerate(names):
            if len(n) == 1 and n.lower() != zone_letter(i):
                raise ctx.err(
                    f"a one-letter name must be the zone's own letter '{zone_letter(i)}'",
                    f"zones.names[{i}]",
                    n,
                )
            if n.lower() == OBSTACLE_LETTER:
                raise ctx.err("'a' is reserved for obstacles", f"zones.names[{i}]", n)
            if n.lower() in ("true", "false"):
                raise ctx.err("'true'/'false' cannot name a zone", f"zones.names[{i}]", n)
            if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", n):
                raise ctx.err(
                    "a zone name is an identifier (letters, digits, _)", f"zones.names[{i}]", n
                )
        if count is not None and ctx.integer(count, "zones.count") != len(names):
            raise ctx.err(
                f"zones.count disagrees with the {len(names)} names", "zones.count", count
            )
        return list(names)
    if count is not None:
        n = ctx.integer(count, "zones.count")
        if not 0 <= n <= 25:
            raise ctx.err("zone count must be in 0..25", "zones.count", count)
        return [zone_letter(k) for k in range(n)]
    top = -1
    for key in _zone_keys_used(zt):
        if isinstance(key, str) and len(key) == 1 and "b" <= key.lower() <= "z":
            top = max(top, ord(key.lower()) - ord("b"))
        elif isinstance(key, str) and key.lower() == OBSTACLE_LETTER:
            raise ctx.err("'a' is reserved for obstacles; zones are b, c, ...", "zones", key)
        else:
            raise ctx.err("zone id not a letter b..z and no zones.names given", "zones", key)
    return [zone_letter(k) for k in range(top + 1)]


def _zone_updates(
    t: Mapping,
    prefix: str,
    zones: _Zones,
    ctx: _Ctx,
    w: int,
    h: int,
    rows_key: str,
    cells_key: str,
    dense_key: str,
):
    """Zone rows (x, y, k, p) and an optional dense (H, W, Nz) array from a table."""
    rows: list[tuple[int, int, int, float]] = []
    for i, r in enumerate(t.get(rows_key, []) or []):
        fld = f"{prefix}{rows_key}[{i}]"
        if not isinstance(r, (list, tuple)) or len(r) != 4:
            raise ctx.err("a zone row is [x, y, zone, p]", fld, r)
        x, y = ctx.cell(r[:2], fld, w, h)
        k = zones.index(r[2], ctx, fld)
        rows.append((x, y, k, ctx.prob(r[3], fld)))
    cells = t.get(cells_key, {}) or {}
    if not isinstance(cells, Mapping):
        raise ctx.err("expected a table zone -> [[x, y, p], ...]", prefix + cells_key, cells)
    for key, lst in cells.items():
        k = zones.index(key, ctx, f"{prefix}{cells_key}.{key}")
        if not isinstance(lst, (list, tuple)):
            raise ctx.err("expected a list of [x, y, p]", f"{prefix}{cells_key}.{key}", lst)
        for i, r in enumerate(lst):
            fld = f"{prefix}{cells_key}.{key}[{i}]"
            if not isinstance(r, (list, tuple)) or len(r) != 3:
                raise ctx.err("a zone cell is [x, y, p]", fld, r)
            x, y = ctx.cell(r[:2], fld, w, h)
            rows.append((x, y, k, ctx.prob(r[2], fld)))
    dense_t = t.get(dense_key)
    dense = None
    if dense_t is not None:
        if not isinstance(dense_t, Mapping):
            raise ctx.err("expected a table zone -> H x W matrix", prefix + dense_key, dense_t)
        dense = np.zeros((h, w, len(zones.names)))
        for key, mat in dense_t.items():
            k = zones.index(key, ctx, f"{prefix}{dense_key}.{key}")
            dense[:, :, k] = ctx.dense(mat, f"{prefix}{dense_key}.{key}", w, h)
    return rows, dense


def _check_zones_off_obstacles(zone_prob, obstacle, zt: Mapping, zones: _Zones, ctx: _Ctx):
    """A zone cell on a certain obstacle is refused: no robot can stand there, so the
    zone could never be active on it (the planner would later say the zone has zero
    probability everywhere, far from the line that caused it)."""
    bad = np.argwhere((obstacle >= 1.0)[:, :, None] & (zone_prob > 0))
    if bad.size == 0:
        return
    y, x, k = (int(v) for v in bad[0])
    fld, value = f"zones.dense.{zones.names[k]}", None
    for i, r in enumerate(zt.get("rows", []) or []):
        if tuple(r[:2]) == (x, y) and zones.index(r[2], ctx, "zones.rows") == k:
            fld, value = f"zones.rows[{i}]", list(r)
            break
    else:
        for key, lst in (zt.get("cells", {}) or {}).items():
            if zones.index(key, ctx, "zones.cells") != k:
                continue
            for i, r in enumerate(lst):
                if tuple(r[:2]) == (x, y):
                    fld, value = f"zones.cells.{key}[{i}]", list(r)
    raise ctx.err(
        f"zone {zones.names[k]} has probability {float(zone_prob[y, x, k]):g} on cell "
        f"({x}, {y}), which is a certain obstacle (obstacle probability 1): no robot can "
        "stand there; remove the zone cell or the obstacle",
        fld,
        value if value is not None else [x, y],
    )


def _obstacle_rows(t: Mapping, prefix: str, ctx: _Ctx, w: int, h: int):
    out: list[tuple[int, int, float]] = []
    for i, r in enumerate(t.get("obstacle_rows", []) or []):
        fld = f"{prefix}obstacle_rows[{i}]"
        if not isinstance(r, (list, tuple)) or len(r) != 3:
            raise ctx.err("an obstacle row is [x, y, p]", fld, r)
        x, y = ctx.cell(r[:2], fld, w, h)
        out.append((x, y, ctx.prob(r[2], fld)))
    return out


def _params(cls, table: Any, where: str, ctx: _Ctx):
    """Build a frozen params dataclass from a table, checking names and types."""
    if table is None:
        return cls()
    allowed = {f.name for f in fields(cls)}
    t = ctx.check_keys(table, allowed, where)
    defaults = cls()
    kw: dict[str, Any] = {}
    types = {f.name: str(f.type) for f in fields(cls)}
    for k, v in t.items():
        d = getattr(defaults, k)
        fld = f"{where}.{k}"
        if v is False and d is not None and types[k].endswith("| None"):
            kw[k] = None  # `false` turns off a test whose default is on (TOML has no null)
        elif isinstance(d, str):
            if not isinstance(v, str):
                raise ctx.err("expected a string", fld, v)
            kw[k] = v
        elif isinstance(d, bool):
            if not isinstance(v, bool):
                raise ctx.err("expected true or false", fld, v)
            kw[k] = v
        elif isinstance(d, int):
            kw[k] = ctx.integer(v, fld)
        elif isinstance(d, float):
            kw[k] = ctx.number(v, fld)
        elif d is None:  # optional numbers
            kw[k] = None if v is None else ctx.number(v, fld)
        else:  # pragma: no cover - every field has one of the types above
            kw[k] = v
    return cls(**kw)


def _check_planner(p: PlannerParams, ctx: _Ctx) -> None:
    if not 0.0 < p.tau < 1.0:
        raise ctx.err("tau must be in (0, 1)", "planner.tau", p.tau)
    if not 0.0 <= p.tau_obs <= 1.0:
        raise ctx.err("tau_obs must be in [0, 1]", "planner.tau_obs", p.tau_obs)
    for k in ("lambda_p", "lambda_obs", "lambda_b", "activation_margin"):
        if getattr(p, k) < 0:
            raise ctx.err("must be >= 0", f"planner.{k}", getattr(p, k))
    if p.weight_floor >= 0:
        raise ctx.err(
            "weight_floor is a log weight and must be negative",
            "planner.weight_floor",
            p.weight_floor,
        )
    if math.log1p(-p.tau) <= p.weight_floor:
        raise ctx.err(
            "tau is so close to 1 that log(1 - tau) is below weight_floor", "planner.tau", p.tau
        )
    if p.congestion not in ("lexicographic", "weighted"):
        raise ctx.err(
            "congestion is 'lexicographic' or 'weighted'", "planner.congestion", p.congestion
        )
    if p.time_limit_s <= 0:
        raise ctx.err("must be > 0 seconds", "planner.time_limit_s", p.time_limit_s)
    if not 0 <= p.mip_gap < 1:
        raise ctx.err("must be in [0, 1)", "planner.mip_gap", p.mip_gap)
    if p.backend not in ("auto", "highs", "scipy"):
        raise ctx.err("backend is 'auto', 'highs' or 'scipy'", "planner.backend", p.backend)
    if p.b is not None and (isinstance(p.b, bool) or float(p.b) != int(p.b) or p.b < 1):
        raise ctx.err(
            "b (the congestion bound, thesis A.17) must be a whole number >= 1", "planner.b", p.b
        )


def _check_execution(e: ExecutionParams, ctx: _Ctx) -> None:
    if not 0.0 <= e.secure_area < 0.5:
        raise ctx.err(
            "secure_area is a fraction in [0, 0.5)", "execution.secure_area", e.secure_area
        )
    if e.points_per_cell < 1:
        raise ctx.err("must be >= 1", "execution.points_per_cell", e.points_per_cell)
    if e.tolerance_m <= 0:
        raise ctx.err("must be > 0 metres", "execution.tolerance_m", e.tolerance_m)
    if e.replan_period_s is not None and e.replan_period_s <= 0:
        raise ctx.err("must be > 0 seconds", "execution.replan_period_s", e.replan_period_s)
    if e.replan_every_cells is not None:
        if float(e.replan_every_cells) != int(e.replan_every_cells) or e.replan_every_cells < 1:
            raise ctx.err(
                "must be an integer >= 1", "execution.replan_every_cells", e.replan_every_cells
            )
    if e.supervisor not in ("sync", "async"):
        raise ctx.err("supervisor is 'sync' or 'async'", "execution.supervisor", e.supervisor)
    if e.api not in ("v1", "v2"):
        raise ctx.err("api is 'v1' or 'v2'", "execution.api", e.api)
    if e.seconds_per_cell <= 0:
        raise ctx.err("must be > 0 seconds", "execution.seconds_per_cell", e.seconds_per_cell)
    if e.max_time_s <= 0:
        raise ctx.err("must be > 0 seconds", "execution.max_time_s", e.max_time_s)
    if e.velocity_limit_mps is not None and not 0.0 < e.velocity_limit_mps <= 0.2:
        raise ctx.err(
            "must be in (0, 0.2] m/s (the Robotarium's speed limit)",
            "execution.velocity_limit_mps",
            e.velocity_limit_mps,
        )
    if e.position_gain is not None and e.position_gain <= 0:
        raise ctx.err("must be > 0 (1/s)", "execution.position_gain", e.position_gain)
    if not 0.0 <= e.update_threshold <= 1.0:
        raise ctx.err(
            "is a change of success probability, in [0, 1]",
            "execution.update_threshold",
            e.update_threshold,
        )
    for name in ("stall_time_s", "off_cell_time_s"):
        value = getattr(e, name)
        if value is not None and not (isinstance(value, int | float) and 0 < value < math.inf):
            raise ctx.err(
                "must be a time > 0 seconds (or left out: the default; a failure test is "
                "turned off in code with None)",
                f"execution.{name}",
                value,
            )
    if not (isinstance(e.off_cell_margin, int | float) and 0.0 < e.off_cell_margin <= 2.0):
        raise ctx.err(
            "is a fraction of a cell in (0, 2]", "execution.off_cell_margin", e.off_cell_margin
        )
    if e.trajectory not in ("arcs", "spline"):
        raise ctx.err(
            "trajectory is 'arcs' (lines and arcs) or 'spline' (curvature-continuous B-spline)",
            "execution.trajectory",
            e.trajectory,
        )


def _check_formula(mission: Mission, zones: _Zones, ctx: _Ctx) -> None:
    """Parse the mission formula with the parser that will run it (Boolean or LTL)."""
    names = {n: lt for n, lt in zip(zones.names, zones.letters)}
    names.update({lt: lt for lt in zones.letters})
    try:
        if mission.kind == "boolean":
            from rmpp.boolean import parse_boolean

            parse_boolean(mission.formula, names)
        else:
            from rmpp.ltl import parse_ltl  # one LTL grammar: the planner's

            parse_ltl(mission.formula, names)
    except FormulaError as exc:
        text = mission.formula
        shown = text if len(text) <= 120 else f"{text[:60]}... ({len(text):,} characters)"
        raise ctx.err(str(exc), "mission.formula", shown) from exc


def _event(e: Any, i: int, zones: _Zones, ctx: _Ctx, w: int, h: int) -> EnvironmentEvent:
    where = f"events[{i}]"
    t = ctx.check_keys(e, _EVENT_KEYS, where)
    kind = t.get("kind")
    if kind not in ("instant", "change"):
        raise ctx.err(
            "kind is 'instant' (INSTANT CHANGE) or 'change' (CHANGE)", f"{where}.kind", kind
        )
    has_time = t.get("time_s") is not None
    has_stage = t.get("stage") is not None or t.get("cells") is not None
    if has_time == has_stage:
        raise ctx.err(
            "give exactly one trigger: time_s, or stage + cells",
            where,
            {k: t.get(k) for k in ("time_s", "stage", "cells") if k in t},
        )
    time_s = stage = cells = None
    if has_time:
        time_s = ctx.number(t["time_s"], f"{where}.time_s")
        if time_s < 0:
            raise ctx.err("must be >= 0 seconds", f"{where}.time_s", t["time_s"])
    else:
        if t.get("stage") is None or t.get("cells") is None:
            raise ctx.err(
                "a stage trigger needs both stage and cells",
                where,
                {k: t.get(k) for k in ("stage", "cells")},
            )
        stage = ctx.integer(t["stage"], f"{where}.stage")
        cells = ctx.integer(t["cells"], f"{where}.cells")
        if stage < 1:
            raise ctx.err("stages are numbered from 1", f"{where}.stage", stage)
        if cells < 0:
            raise ctx.err("must be >= 0", f"{where}.cells", cells)
    label = t.get("label", "")
    if not isinstance(label, str):
        raise ctx.err("expected a string", f"{where}.label", label)
    replace_zones = t.get("replace_zones", False)
    if not isinstance(replace_zones, bool):
        raise ctx.err("expected true or false", f"{where}.replace_zones", replace_zones)
    zrows, zdense = _zone_updates(
        t, where + ".", zones, ctx, w, h, "zone_rows", "zone_cells", "zone_dense"
    )
    orows = _obstacle_rows(t, where + ".", ctx, w, h)
    odense = ctx.dense(t["obstacles"], f"{where}.obstacles", w, h) if "obstacles" in t else None
    if not (zrows or orows or zdense is not None or odense is not None or replace_zones):
        raise ctx.err(
            "an event must change something (zone_rows, zone_cells, zone_dense, "
            "obstacle_rows, obstacles or replace_zones)",
            where,
        )
    upd = EnvironmentUpdate(
        zone_rows=tuple(zrows),
        obstacle_rows=tuple(orows),
        zone_dense=zdense,
        obstacle_dense=odense,
        replace_zones=replace_zones,
    )
    return EnvironmentEvent(
        kind=kind, update=upd, time_s=time_s, stage=stage, cells=cells, label=label, index=i
    )


def _kind_sensor(t: Any, where: str, default: KindSensor, ctx: _Ctx) -> KindSensor:
    if t is None:
        return default
    t = ctx.check_keys(t, _KIND_SENSOR_KEYS, where)
    rng = ctx.integer(t.get("range", default.range), f"{where}.range")
    if rng < 0:
        raise ctx.err(
            "a range is a number of cells >= 0 (0: the robot's own cell)", f"{where}.range", rng
        )
    d = ctx.prob(t.get("detection", default.detection), f"{where}.detection")
    f = ctx.prob(t.get("false_alarm", default.false_alarm), f"{where}.false_alarm")
    if not f < d:
        raise ctx.err(
            f"needs false_alarm < detection (0 <= f < d <= 1), got detection = {d:g}",
            f"{where}.false_alarm",
            t.get("false_alarm", default.false_alarm),
        )
    return KindSensor(range=rng, detection=d, false_alarm=f)


def _sensor(t: Any, ctx: _Ctx) -> SensorModel | None:
    """The ``[sensor]`` table (docs/scenario_format.md); absent: None."""
    if t is None:
        return None
    t = ctx.check_keys(t, _SENSOR_KEYS, "sensor")
    base = SensorModel()
    seed = None
    if t.get("seed") is not None:
        seed = ctx.integer(t["seed"], "sensor.seed")
        if seed < 0:
            raise ctx.err("must be >= 0 (numpy seeds are non-negative)", "sensor.seed", seed)
    return SensorModel(
        zones=_kind_sensor(t.get("zones"), "sensor.zones", base.zones, ctx),
        obstacles=_kind_sensor(t.get("obstacles"), "sensor.obstacles", base.obstacles, ctx),
        seed=seed,
    )


def _world(t: Any, env: Environment, robots: list[Cell], zones: _Zones, ctx: _Ctx):
    """The ``[world]`` table: a hidden true world, drawn from a seed or given by cells."""
    if t is None:
        return None
    t = ctx.check_keys(t, _WORLD_KEYS, "world")
    w, h = env.width, env.height
    if "seed" in t:
        if "zones" in t or "obstacles" in t:
            raise ctx.err(
                "give either world.seed (drawn) or world.zones / world.obstacles (cells), not both",
                "world.seed",
                t["seed"],
            )
        seed = ctx.integer(t["seed"], "world.seed")
        if seed < 0:
            raise ctx.err("must be >= 0 (numpy seeds are non-negative)", "world.seed", seed)
        return sample_world(env, seed, 0, known_free=robots)
    # Given cells: certain priors are the truth; listed cells are the uncertain ones
    # that truly hold; a listed cell whose prior is 0 contradicts a certain belief.
    zone = env.zone_prob >= 1.0
    obstacle = env.obstacle_prob >= 1.0
    zt = t.get("zones", {}) or {}
    if not isinstance(zt, Mapping):
        raise ctx.err("expected a table zone -> [[x, y], ...]", "world.zones", zt)
    for key, cells in zt.items():
        k = zones.index(key, ctx, f"world.zones.{key}")
        if not isinstance(cells, (list, tuple)):
            raise ctx.err("expected a list of [x, y] cells", f"world.zones.{key}", cells)
        for i, c in enumerate(cells):
            fld = f"world.zones.{key}[{i}]"
            x, y = ctx.cell(c, fld, w, h)
            if env.zone_prob[y, x, k] <= 0.0:
                raise ctx.err(
                    f"cell has zone probability 0, so it cannot be in zone {key} "
                    "(a certain prior stays certain)",
                    fld,
                    list(c),
                )
            zone[y, x, k] = True
    ol = t.get("obstacles", []) or []
    if not isinstance(ol, (list, tuple)):
        raise ctx.err("expected a list of [x, y] cells", "world.obstacles", ol)
    start = set(robots)
    for i, c in enumerate(ol):
        fld = f"world.obstacles[{i}]"
        x, y = ctx.cell(c, fld, w, h)
        if env.obstacle_prob[y, x] <= 0.0:
            raise ctx.err(
                "cell has obstacle probability 0, so it cannot be an obstacle "
                "(a certain prior stays certain)",
                fld,
                list(c),
            )
        if (x, y) in start:
            raise ctx.err("a robot starts on this cell, so it is free", fld, list(c))
        obstacle[y, x] = True
    return TrueWorld(zone=zone, obstacle=obstacle, index=0, seed=0)


def scenario_from_dict(
    d: Mapping, source: str = "<dict>", *, base_dir: str | Path | None = None
) -> Scenario:
    """Build and validate a :class:`Scenario` from the file schema.

    Parameters
    ----------
    d:
        The parsed TOML/JSON tree (see ``docs/scenario_format.md``).
    source:
        Named in error messages and stored in ``Scenario.source``.
    base_dir:
        Directory against which ``grid.map`` is resolved (default: cwd).

    Raises
    ------
    ScenarioError
        Naming the source, the dotted field and the offending value.

    Examples
    --------
    One robot on a 4 x 1 corridor, zone b on its last cell (probability 0.9), an
    uncertain obstacle on the way:

    >>> s = scenario_from_dict({
    ...     "name": "line",
    ...     "robots": [[0, 0]],
    ...     "grid": {"width": 4, "height": 1, "obstacle_rows": [[2, 0, 0.2]]},
    ...     "zones": {"rows": [[3, 0, "b", 0.9]]},
    ...     "mission": {"formula": "b"},
    ... })
    >>> s.n_robots, s.environment.width, s.mission.formula
    (1, 4, 'b')
    >>> scenario_from_dict({"robots": [[5, 0]], "grid": {"width": 4, "height": 1}})
    Traceback (most recent call last):
    ...
    rmpp.errors.ScenarioError: <dict>, field 'robots[0]', value [5, 0]: cell outside ...
    """
    ctx = _Ctx(source)
    top = ctx.check_keys(d, _TOP_KEYS, "")
    name = top.get("name", Path(source).stem if source != "<dict>" else "scenario")
    if not isinstance(name, str):
        raise ctx.err("expected a string", "name", name)
    seed = ctx.integer(top.get("seed", 0), "seed")
    if seed < 0:
        raise ctx.err("must be >= 0 (numpy seeds are non-negative)", "seed", seed)

    # --- grid and obstacles
    if "grid" not in top:
        raise ctx.err("missing table [grid] (width/height or map)", "grid")
    g = ctx.check_keys(top["grid"], _GRID_KEYS, "grid")
    blocked = None
    if "map" in g:
        mp = g["map"]
        if not isinstance(mp, str):
            raise ctx.err("expected a path string", "grid.map", mp)
        from rmpp.movingai import read_map

        mpath = Path(mp)
        if not mpath.is_absolute() and base_dir is not None:
            mpath = Path(base_dir) / mpath
        try:
            blocked = read_map(mpath)
        except ScenarioError as exc:
            raise ctx.err(
                exc.message + (f" ({exc.source})" if exc.source else ""), "grid.map", mp
            ) from exc
    for k in ("width", "height"):
        if k not in g and blocked is None:
            raise ctx.err(f"missing grid.{k} (or grid.map)", f"grid.{k}")
    # without a map both sizes are there (checked just above)
    w = (
        ctx.integer(g["width"], "grid.width")
        if "width" in g or blocked is None
        else blocked.shape[1]
    )
    h = (
        ctx.integer(g["height"], "grid.height")
        if "height" in g or blocked is None
        else blocked.shape[0]
    )
    if w < 1 or h < 1:
        raise ctx.err("grid dimensions must be >= 1", "grid", [w, h])
    if blocked is not None and blocked.shape != (h, w):
        raise ctx.err(
            f"grid.width/height {w} x {h} disagree with the map's "
            f"{blocked.shape[1]} x {blocked.shape[0]}",
            "grid.map",
            g["map"],
        )
    if blocked is not None and "obstacles" in g:
        raise ctx.err(
            "give either grid.map or a dense grid.obstacles matrix, not both", "grid.obstacles"
        )
    if "obstacles" in g:
        obstacle = ctx.dense(g["obstacles"], "grid.obstacles", w, h)
    else:
        obstacle = np.zeros((h, w)) if blocked is None else blocked.astype(float)
    for x, y, p in _obstacle_rows(g, "grid.", ctx, w, h):
        obstacle[y, x] = p

    # --- zones
    zt = ctx.check_keys(top.get("zones", {}), _ZONE_KEYS, "zones")
    zones = _Zones(_zone_names(zt, ctx))
    rows, dense = _zone_updates(zt, "zones.", zones, ctx, w, h, "rows", "cells", "dense")
    zone_prob = dense if dense is not None else np.zeros((h, w, len(zones.names)))
    for x, y, k, p in rows:
        zone_prob[y, x, k] = p
    _check_zones_off_obstacles(zone_prob, obstacle, zt, zones, ctx)
    env = Environment(w, h, zone_prob, obstacle, zone_names=tuple(zones.names))

    # --- planner / execution (before robots: tau_obs is not used for robots, see docs)
    planner = _params(PlannerParams, top.get("planner"), "planner", ctx)
    _check_planner(planner, ctx)
    if planner.b is not None:
        planner = replace(planner, b=int(planner.b))
    execution = _params(ExecutionParams, top.get("execution"), "execution", ctx)
    _check_execution(execution, ctx)
    if execution.replan_every_cells is not None:
        execution = _replace(execution, replan_every_cells=int(execution.replan_every_cells))

    # --- robots
    if "robots" not in top:
        raise ctx.err("missing robots = [[x, y], ...]", "robots")
    rl = top["robots"]
    if not isinstance(rl, (list, tuple)) or not rl:
        raise ctx.err("expected a non-empty list of [x, y] cells", "robots", rl)
    robots: list[Cell] = []
    seen: dict[Cell, int] = {}
    for i, c in enumerate(rl):
        cell = ctx.cell(c, f"robots[{i}]", w, h)
        if cell in seen:
            raise ctx.err(
                f"robots {seen[cell]} and {i} start in the same cell", f"robots[{i}]", list(c)
            )
        if obstacle[cell[1], cell[0]] >= 1.0:
            raise ctx.err(
                "robot starts in a certain obstacle (obstacle probability 1)",
                f"robots[{i}]",
                list(c),
            )
        if obstacle[cell[1], cell[0]] > 0.0:
            # a robot stands there, so the cell is known free (docs/scenario_format.md,
            # "Start cells"): the open-loop prediction and the sampled worlds agree
            raise ctx.err(
                f"a robot starts here, so the cell is known free, but its obstacle "
                f"probability is {float(obstacle[cell[1], cell[0]]):g}; set it to 0",
                f"robots[{i}]",
                list(c),
            )
        seen[cell] = i
        robots.append(cell)

    # --- mission
    mt = ctx.check_keys(top.get("mission", {}), _MISSION_KEYS, "mission")
    kind = mt.get("kind", "boolean")
    if kind not in ("boolean", "ltl"):
        raise ctx.err("mission.kind is 'boolean' or 'ltl'", "mission.kind", kind)
    formula = mt.get("formula", "true")
    if not isinstance(formula, str) or not formula.strip():
        raise ctx.err("expected a non-empty formula string", "mission.formula", formula)
    mission = Mission(kind=kind, formula=formula)
    _check_formula(mission, zones, ctx)

    # --- events
    ev = top.get("events", [])
    if not isinstance(ev, (list, tuple)):
        raise ctx.err("expected a list of event tables", "events", ev)
    events = [_event(e, i, zones, ctx, w, h) for i, e in enumerate(ev)]

    # --- sensing (discovery missions and closed-loop evaluation)
    sensor = _sensor(top.get("sensor"), ctx)
    world = _world(top.get("world"), env, robots, zones, ctx)

    return Scenario(
        name=name,
        environment=env,
        robots=robots,
        mission=mission,
        planner=planner,
        execution=execution,
        events=events,
        source=source,
        seed=seed,
        sensor=sensor,
        world=world,
    )


def _replace(obj, **kw):
    from dataclasses import replace

    return replace(obj, **kw)


# --------------------------------------------------------------------------- writing


def _dense_out(a: np.ndarray) -> list[list[float]]:
    return [[float(v) for v in row] for row in a[::-1]]


def _sparse_zone_cells(zp: np.ndarray, letters: list[str]) -> dict[str, list]:
    out: dict[str, list] = {}
    for k, lt in enumerate(letters):
        ys, xs = np.nonzero(zp[:, :, k])
        if len(xs):
            out[lt] = [[int(x), int(y), float(zp[y, x, k])] for x, y in zip(xs, ys)]
    return out


def _params_out(p) -> dict:
    out = {}
    defaults = type(p)()
    for f in fields(p):
        value = getattr(p, f.name)
        if value is not None:
            out[f.name] = value
        elif getattr(defaults, f.name) is not None:
            out[f.name] = False  # turned off (see _params)
    return out


def scenario_to_dict(s: Scenario) -> dict:
    """The file schema of ``s`` (JSON-serialisable; :func:`scenario_from_dict` reads it back).

    Zone and obstacle probabilities are written in the sparse forms
    (``zones.cells``, ``grid.obstacle_rows``) so large maps stay compact.
    """
    env = s.environment
    letters = list(env.zone_letters)
    ys, xs = np.nonzero(env.obstacle_prob)
    d: dict[str, Any] = {
        "name": s.name,
        "seed": int(s.seed),
        "grid": {
            "width": env.width,
            "height": env.height,
            "obstacle_rows": [
                [int(x), int(y), float(env.obstacle_prob[y, x])] for x, y in zip(xs, ys)
            ],
        },
        "zones": {
            "names": list(env.zone_names) if env.zone_names else letters,
            "cells": _sparse_zone_cells(env.zone_prob, letters),
        },
        "robots": [[int(x), int(y)] for x, y in s.robots],
        "mission": {"kind": s.mission.kind, "formula": s.mission.formula},
        "planner": _params_out(s.planner),
        "execution": _params_out(s.execution),
    }
    events = []
    for i, e in enumerate(s.events):
        u = e.update
        t: dict[str, Any] = {"kind": e.kind}
        if e.time_s is not None:
            t["time_s"] = float(e.time_s)
        elif e.stage is not None and e.cells is not None:
            t["stage"] = int(e.stage)
            t["cells"] = int(e.cells)
        else:
            raise ValueError(
                f"scenario {s.name!r}: events[{i}] has neither time_s nor both stage and cells"
            )
        if e.label:
            t["label"] = e.label
        if u.replace_zones:
            t["replace_zones"] = True
        if u.zone_rows:
            t["zone_rows"] = [[int(x), int(y), letters[k], float(p)] for x, y, k, p in u.zone_rows]
        if u.zone_dense is not None:
            zd = np.asarray(u.zone_dense).reshape(env.height, env.width, -1)
            t["zone_dense"] = {lt: _dense_out(zd[:, :, k]) for k, lt in enumerate(letters)}
        if u.obstacle_rows:
            t["obstacle_rows"] = [[int(x), int(y), float(p)] for x, y, p in u.obstacle_rows]
        if u.obstacle_dense is not None:
            t["obstacles"] = _dense_out(np.asarray(u.obstacle_dense))
        events.append(t)
    if events:
        d["events"] = events
    if s.sensor is not None:
        sm = s.sensor
        d["sensor"] = {
            k: {"range": int(ks.range), "detection": ks.detection, "false_alarm": ks.false_alarm}
            for k, ks in (("zones", sm.zones), ("obstacles", sm.obstacles))
        }
        if sm.seed is not None:
            d["sensor"]["seed"] = int(sm.seed)
    if s.world is not None:
        # The cells of the uncertain properties that hold (certain ones follow the prior).
        wz = s.world.zone & (env.zone_prob < 1.0)
        wo = s.world.obstacle & (env.obstacle_prob < 1.0)
        zones_out = {}
        for k, lt in enumerate(letters):
            ys, xs = np.nonzero(wz[:, :, k])
            if len(xs):
                zones_out[lt] = [[int(x), int(y)] for x, y in zip(xs, ys)]
        ys, xs = np.nonzero(wo)
        d["world"] = {"zones": zones_out, "obstacles": [[int(x), int(y)] for x, y in zip(xs, ys)]}
    return d
