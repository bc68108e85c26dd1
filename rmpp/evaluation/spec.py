"""Sweep specs (``rmpp sweep SPEC.toml``): what to run, expanded into tasks.

Format (``docs/evaluation.md``)::

    name = "team-size"
    out = "out/sweep-team-size"      # results directory, relative to the spec file
    worlds = 20                      # sampled worlds per configuration and seed
    seeds = [0, 1, 2]                # or a count: seeds = 3 (0, 1, 2)
    loops = ["open", "closed"]

    [[scenarios]]                    # scenario files ...
    path = "../experiments/thesis_5_1/scenario.toml"

    [[generators]]                   # ... and/or generated scenarios (rmpp generate's keys;
    name = "room"                    #     the seed is the sweep's seed)
    map = "../tests/data/maps/room-32-32-4.map"
    zones = 3
    goal = "all"

    [grid]                           # every combination of these (each a list)
    robots = [2, 4, 8]               # team size
    tau = [0.5]
    tau_obs = [0.5]
    lambda_p = [10]
    lambda_obs = [1]
    lambda_b = [10]
    supervisor = ["sync", "async"]
    detection = [0.7, 1.0]           # sensor detection d and false alarm f (closed loop;
    false_alarm = [0.0, 0.2]         #     both kinds; ranges are the scenario's [sensor])

    [tracking]                       # Robotarium-simulator runs (rps_compat), thesis 5.4/5.5
    tolerance_m = [0.02, 0.04]
    points_per_cell = [2, 4, 8]
    grid = [8, 5]                    # cells of the rectangular loop's grid (default 8 x 5)

One task is one configuration (source x grid point) and one seed: it runs every
world of both loops and returns one row per world and loop.  A tracking task is
one (tolerance, points per cell) lap for one seed.  Task ids are hashes of
everything that defines the task, so a resumed sweep recognises its finished tasks.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rmpp.errors import ScenarioError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["SweepSpec", "Task", "GRID_KEYS", "load_spec", "spec_from_dict"]

#: Parameter grid keys -> where they go (planner / execution fields, or the team size).
GRID_KEYS = {
    "robots": "team",
    "tau": "planner",
    "tau_obs": "planner",
    "lambda_p": "planner",
    "lambda_obs": "planner",
    "lambda_b": "planner",
    "supervisor": "execution",
    "fail_prob": "faults",  # robot faults (the "faults" / "faults-off" loops)
    "detection": "sensor",  # the sensor model's d and f, zones and obstacles alike
    "false_alarm": "sensor",
}
#: Every loop a sweep may run.
LOOP_NAMES = ("open", "closed", "faults", "faults-off")
_TOP = {"name", "out", "worlds", "seeds", "loops", "scenarios", "generators", "grid", "tracking"}
_TRACKING = {"tolerance_m", "points_per_cell", "grid", "seconds"}


@dataclass(frozen=True)
class Task:
    """One unit of work of a sweep (picklable: it travels to Dask workers)."""

    task_id: str
    kind: str  # "mission" | "tracking"
    sweep: str
    source: dict  # {"path": ...} or {"generator": {...}} or {"tracking": {...}}
    params: dict  # the grid point
    seed: int
    worlds: int = 0
    loops: tuple[str, ...] = ()
    label: str = ""


@dataclass
class SweepSpec:
    name: str
    out: Path
    worlds: int
    seeds: list[int]
    loops: tuple[str, ...]
    scenarios: list[dict] = field(default_factory=list)
    generators: list[dict] = field(default_factory=list)
    grid: dict[str, list] = field(default_factory=dict)
    tracking: dict[str, Any] | None = None
    source: str = "<dict>"

    def tasks(self) -> list[Task]:
        """Every task of the sweep, in a fixed order."""
        out: list[Task] = []
        keys = sorted(self.grid)
        points = [
            dict(zip(keys, vals)) for vals in itertools.product(*(self.grid[k] for k in keys))
        ]
        sources = [{"path": s["path"]} for s in self.scenarios] + [
            {"generator": g} for g in self.generators
        ]
        for src in sources:
            for point in points or [{}]:
                for seed in self.seeds:
                    out.append(self._task("mission", src, point, seed))
        if self.tracking:
            t = self.tracking
            for tol, ppc in itertools.product(t["tolerance_m"], t["points_per_cell"]):
                point = {"tolerance_m": float(tol), "points_per_cell": int(ppc)}
                src = {"tracking": {"grid": list(t.get("grid", [8, 5]))}}
                for seed in self.seeds:
                    out.append(self._task("tracking", src, point, seed))
        return out

    def _task(self, kind: str, src: dict, point: dict, seed: int) -> Task:
        worlds = self.worlds if kind == "mission" else 0
        loops = list(self.loops) if kind == "mission" else []
        ident = {
            "kind": kind,
            "source": src,
            "params": point,
            "seed": seed,
            "worlds": worlds,
            "loops": loops,
        }
        digest = hashlib.sha1(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:16]
        if "path" in src:
            sp = Path(src["path"])  # experiments/NAME/scenario.toml is known as NAME
            label = sp.parent.name if sp.stem == "scenario" else sp.stem
        elif "generator" in src:
            label = src["generator"].get("name") or "generator"
        else:
            label = "tracking"
        return Task(
            task_id=digest,
            kind=kind,
            sweep=self.name,
            source=src,
            params=dict(point),
            seed=int(seed),
            worlds=worlds,
            loops=tuple(loops),
            label=label,
        )


def _err(msg, fld, value, source) -> ScenarioError:
    return ScenarioError(msg, source=source, field=fld, value=value)


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep spec (TOML); paths inside are relative to the file."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8-sig"))
    except OSError as exc:
        raise ScenarioError(
            f"cannot read sweep spec: {exc.strerror or exc}", source=str(p)
        ) from exc
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"invalid TOML: {exc}", source=str(p)) from exc
    return spec_from_dict(data, source=str(p), base_dir=p.parent)


def _check_file(path: Path, fld: str, value: str, source: str) -> None:
    """A file the spec names must exist (paths are relative to the spec's folder)."""
    if not path.is_file():
        why = "no such file" if not path.exists() else "not a file"
        raise _err(f"{why} ({path})", fld, value, source)


def _list(v, fld, source) -> list:
    if not isinstance(v, list) or not v:
        raise _err("expected a non-empty list", fld, v, source)
    return v


def spec_from_dict(d: dict, source: str = "<dict>", base_dir: str | Path = ".") -> SweepSpec:
    """Check a spec tree; every problem names the spec, the field and the value."""
    from rmpp.evaluation.generator import spec_from_dict as generator_spec
    from rmpp.scenario import load_scenario

    base = Path(base_dir)
    bad = sorted(set(d) - _TOP)
    if bad:
        raise _err(f"unknown key; known: {sorted(_TOP)}", bad[0], d[bad[0]], source)
    name = d.get("name", Path(source).stem if source != "<dict>" else "sweep")
    out = Path(d.get("out", f"out/sweep-{name}"))
    out = out if out.is_absolute() else base / out
    worlds = d.get("worlds", 20)
    if not isinstance(worlds, int) or isinstance(worlds, bool) or worlds < 1:
        raise _err("expected an integer >= 1", "worlds", worlds, source)
    seeds = d.get("seeds", [0])
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        if seeds < 1:
            raise _err("a seed count must be >= 1", "seeds", seeds, source)
        seeds = list(range(seeds))
    seeds = _list(seeds, "seeds", source)
    if not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        raise _err("seeds are integers >= 0", "seeds", seeds, source)
    loops = tuple(_list(d.get("loops", ["open", "closed"]), "loops", source))
    if set(loops) - set(LOOP_NAMES):
        raise _err(f"loops are among {list(LOOP_NAMES)}", "loops", list(loops), source)

    scenarios = []
    for i, s in enumerate(d.get("scenarios", [])):
        if not isinstance(s, dict) or set(s) != {"path"} or not isinstance(s["path"], str):
            raise _err("expected a table with one key, path", f"scenarios[{i}]", s, source)
        sp = Path(s["path"])
        sp = sp if sp.is_absolute() else (base / sp).resolve()
        _check_file(sp, f"scenarios[{i}].path", s["path"], source)
        load_scenario(sp)  # a broken scenario is one error now, not an error row per task
        scenarios.append({"path": str(sp)})
    generators = []
    for i, g in enumerate(d.get("generators", [])):
        if not isinstance(g, dict):
            raise _err("expected a table", f"generators[{i}]", g, source)
        g = dict(g)
        if "seed" in g:
            raise _err(
                "the seed of a generator is the sweep's (seeds)",
                f"generators[{i}].seed",
                g["seed"],
                source,
            )
        if g.get("map"):
            mp = Path(g["map"])
            resolved = mp if mp.is_absolute() else (base / mp).resolve()
            _check_file(resolved, f"generators[{i}].map", g["map"], source)
            g["map"] = str(resolved)
        try:
            generator_spec(g, source=source)
        except TypeError as exc:
            raise _err(str(exc), f"generators[{i}]", g, source) from exc
        generators.append(g)
    if not scenarios and not generators and not d.get("tracking"):
        raise _err(
            "nothing to run: give [[scenarios]], [[generators]] or [tracking]",
            "scenarios",
            None,
            source,
        )

    grid = {}
    for k, v in (d.get("grid") or {}).items():
        if k not in GRID_KEYS:
            raise _err(f"unknown grid key; known: {sorted(GRID_KEYS)}", f"grid.{k}", v, source)
        grid[k] = _list(v if isinstance(v, list) else [v], f"grid.{k}", source)
        if k == "fail_prob" and not all(
            isinstance(p, int | float) and not isinstance(p, bool) and 0 <= p <= 1 for p in grid[k]
        ):
            raise _err("failure probabilities in [0, 1]", f"grid.{k}", grid[k], source)
    tracking = d.get("tracking")
    if tracking is not None:
        bad = sorted(set(tracking) - _TRACKING)
        if bad:
            raise _err(
                f"unknown key; known: {sorted(_TRACKING)}",
                f"tracking.{bad[0]}",
                tracking[bad[0]],
                source,
            )
        for k in ("tolerance_m", "points_per_cell"):
            _list(tracking.get(k), f"tracking.{k}", source)
    return SweepSpec(
        name=str(name),
        out=out,
        worlds=worlds,
        seeds=[int(s) for s in seeds],
        loops=loops,
        scenarios=scenarios,
        generators=generators,
        grid=grid,
        tracking=tracking,
        source=source,
    )
