"""One sweep task, run on a Dask worker (or in process): a configuration -> rows.

:func:`run_task` never raises: a run that crashes becomes a row with
``outcome = "error"`` and the exception in ``reason`` (one per world and loop
when a single world crashed, one for the whole task when the configuration
itself cannot be built), so one bad configuration never stops a sweep.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import io
import os
import socket
import time
import traceback
from pathlib import Path
from typing import Any

from rmpp.evaluation.spec import GRID_KEYS, Task

__all__ = ["COLUMNS", "run_task", "configure_scenario", "error_rows", "work_estimate"]

#: Every column of a results row, with its Arrow type (the store's schema).
COLUMNS: dict[str, str] = {
    "run": "string",  # task_id/loop/world: unique per row
    "task_id": "string",
    "sweep": "string",
    "kind": "string",  # "mission" | "tracking"
    "source": "string",
    "map": "string",
    "scenario": "string",
    "formula": "string",
    "n_robots": "int64",
    "tau": "float64",
    "tau_obs": "float64",
    "lambda_p": "float64",
    "lambda_obs": "float64",
    "lambda_b": "float64",
    "supervisor": "string",
    "detection": "float64",
    "false_alarm": "float64",
    "tolerance_m": "float64",
    "points_per_cell": "int64",
    "seed": "int64",
    "world": "int64",
    "loop": "string",  # open | closed | faults | faults-off
    "fail_prob": "float64",  # the fault model's per-robot stop probability
    "stopped": "int64",  # robots the fault model stopped in this run
    "failed": "int64",  # of them, declared failed (recovery on)
    "detect_delay_s": "float64",  # longest stop-to-detection time, s
    "outcome": "string",  # "success" | "failure" | "error"
    "success": "bool",
    "reason": "string",
    "predicted_success": "float64",
    "predicted_goal": "float64",
    "predicted_free": "float64",
    "goal_holds": "bool",
    "path_free": "bool",
    "moves": "int64",
    "makespan_s": "float64",
    "replans": "int64",
    "instant_updates": "int64",
    "change_updates": "int64",
    "plan_time_s": "float64",
    "first_plan_time_s": "float64",
    "wall_s": "float64",
    "observations": "int64",
    "posterior_counts": "string",  # JSON per posterior bin: [[n], [k], [sum p]]
    "mean_error_m": "float64",
    "max_error_m": "float64",
    "mean_speed_mps": "float64",
    "duration_s": "float64",
    "worker": "string",
}


def _base(task: Task) -> dict[str, Any]:
    row = dict.fromkeys(COLUMNS)
    row.update(
        task_id=task.task_id,
        sweep=task.sweep,
        kind=task.kind,
        source=task.label,
        seed=task.seed,
        worker=f"{socket.gethostname()}:{os.getpid()}",
    )
    for k, v in task.params.items():
        row["n_robots" if k == "robots" else k] = v
    return row


def error_rows(task: Task, exc: BaseException | str, *, world: int | None = None) -> list[dict]:
    """The row(s) standing for a crash (one per loop for mission tasks)."""
    if isinstance(exc, BaseException):
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" at {Path(tb[-1].filename).name}:{tb[-1].lineno}" if tb else ""
        why = f"{type(exc).__name__}: {exc}{where}"
    else:
        why = str(exc)
    rows = []
    for loop in task.loops or ("",):
        r = _base(task)
        w = -1 if world is None else world
        r.update(
            run=f"{task.task_id}/{loop}/{w}",
            world=w,
            loop=loop or None,
            outcome="error",
            success=False,
            reason=why,
        )
        rows.append(r)
    return rows


def configure_scenario(task: Task):
    """The scenario of a mission task: its source with the grid point applied (validated)."""
    from rmpp.scenario import load_scenario, scenario_from_dict, scenario_to_dict

    src = task.source
    if "path" in src:
        d = scenario_to_dict(load_scenario(src["path"]))
        base_dir = None
    else:
        from rmpp.evaluation.generator import generate, spec_from_dict

        g = dict(src["generator"])
        g["seed"] = task.seed
        if "robots" in task.params:
            g["robots"] = int(task.params["robots"])
        d = generate(spec_from_dict(g))
        base_dir = None
    planner = dict(d.get("planner", {}))
    execution = dict(d.get("execution", {}))
    sensor = {k: dict(v) if isinstance(v, dict) else v for k, v in d.get("sensor", {}).items()}
    for k, v in task.params.items():
        where = GRID_KEYS[k]
        if where == "faults":  # not a scenario field: the fault loops read it
            continue
        if where == "planner":
            planner[k] = v
        elif where == "execution":
            execution[k] = v
        elif where == "sensor":
            for kind in ("zones", "obstacles"):
                sensor.setdefault(kind, {})[k] = v
    d["planner"], d["execution"] = planner, execution
    if sensor:
        d["sensor"] = sensor
    if "robots" in task.params and "path" in src:
        d["robots"] = _team(d, int(task.params["robots"]), task.seed)
    d["events"] = []  # a sampled world is static (rmpp.evaluation.loops)
    d.pop("world", None)  # the sampled worlds are the truth, not a scenario's hidden one
    return scenario_from_dict(d, source=f"{task.label} (sweep {task.sweep})", base_dir=base_dir)


def _team(d: dict, n: int, seed: int) -> list:
    """The scenario's first ``n`` robots, or all of them plus seeded free start cells."""
    robots = [list(c) for c in d["robots"]]
    if n <= len(robots):
        return robots[:n]
    import numpy as np

    from rmpp.scenario import scenario_from_dict
    from rmpp.seeding import make_rng

    env = scenario_from_dict(d, source="team size").environment
    taken = {tuple(c) for c in robots}
    zone = env.zone_prob.max(axis=2) if env.n_zones else np.zeros_like(env.obstacle_prob)
    free = [
        (x, y)
        for y in range(env.height)
        for x in range(env.width)
        if env.obstacle_prob[y, x] == 0 and zone[y, x] == 0 and (x, y) not in taken
    ]
    if n - len(robots) > len(free):
        raise ValueError(f"{n} robots do not fit: {len(free)} free cells outside the zones")
    rng = make_rng(seed)
    extra = rng.choice(len(free), size=n - len(robots), replace=False)
    return robots + [list(free[i]) for i in sorted(extra)]


def _map_name(task: Task, scenario) -> str:
    g = task.source.get("generator")
    if g and g.get("map"):
        return Path(g["map"]).stem
    if g:
        return f"grid {scenario.environment.width}x{scenario.environment.height}"
    return scenario.name


def _mission_rows(task: Task) -> list[dict]:
    from rmpp.evaluation.faults import FAULT_LOOPS, FaultModel, draw_stops, fault_loop
    from rmpp.evaluation.loops import PlanMemo, closed_loop, nominal_run, open_loop
    from rmpp.evaluation.worlds import sample_world

    scenario = configure_scenario(task)
    base = _base(task)
    base.update(
        map=_map_name(task, scenario),
        scenario=scenario.name,
        formula=scenario.mission.formula,
        n_robots=scenario.n_robots,
        tau=scenario.planner.tau,
        tau_obs=scenario.planner.tau_obs,
        lambda_p=scenario.planner.lambda_p,
        lambda_obs=scenario.planner.lambda_obs,
        lambda_b=scenario.planner.lambda_b,
        supervisor=scenario.execution.supervisor,
    )
    if scenario.sensor is not None:  # the zones' values (a grid point sets both kinds)
        base.update(
            detection=scenario.sensor.zones.detection,
            false_alarm=scenario.sensor.zones.false_alarm,
        )
    nominal = nominal_run(scenario)
    first = nominal.trace.replans[0] if nominal.trace.replans else None
    first_time = (
        None if first is None else (first.solve_time_s or 0.0) + (first.build_time_s or 0.0)
    )
    plans = PlanMemo()
    faults = FaultModel(fail_prob=float(task.params.get("fail_prob", 0.0)))
    horizon = nominal.trace.makespan_s or 0.0
    rows: list[dict] = []
    for i in range(task.worlds):
        world = sample_world(scenario.environment, task.seed, i, known_free=scenario.robots)
        for loop in task.loops:
            try:
                if loop == "open":
                    r = open_loop(nominal, world)
                elif loop in FAULT_LOOPS:
                    stops = draw_stops(faults, scenario.n_robots, horizon, task.seed, i)
                    r = fault_loop(
                        scenario, world, nominal, stops, recovery=loop == "faults", plans=plans
                    )
                else:
                    r = closed_loop(scenario, world, nominal, plans=plans)
            except Exception as exc:  # noqa: BLE001 - a crash is a row, never a stopped sweep
                rows.extend(
                    {**row, **{k: base[k] for k in base if row.get(k) is None}}
                    for row in error_rows(dataclasses.replace(task, loops=(loop,)), exc, world=i)
                )
                continue
            row = dict(base)
            d = r.to_dict()
            d.pop("scenario")
            row.update(d)
            row["run"] = f"{task.task_id}/{loop}/{i}"
            row["first_plan_time_s"] = first_time
            row["fail_prob"] = faults.fail_prob
            rows.append(row)
    return rows


def _tracking_rows(task: Task) -> list[dict]:
    import rps_compat
    import rps_compat.robotarium as robotarium
    from rmpp.metrics import follow_path, rectangle_loop
    from rmpp.robotarium_setup import arena_of, initial_conditions, tracking_params
    from rmpp.scenario import scenario_from_dict

    w, h = task.source["tracking"]["grid"]
    tol, ppc = float(task.params["tolerance_m"]), int(task.params["points_per_cell"])
    scenario = scenario_from_dict(
        {
            "name": "tracking",
            "seed": task.seed,
            "robots": [[1, 1]],
            "grid": {"width": int(w), "height": int(h)},
            "execution": {"tolerance_m": tol, "points_per_cell": ppc},
        },
        source=f"tracking (sweep {task.sweep})",
    )
    rps_compat.seed(task.seed)
    arena = arena_of(scenario)
    loop = rectangle_loop(arena, scenario.robots[0])
    from rmpp.tracking import RobotariumSession

    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):  # the simulator's banners
        r = robotarium.Robotarium(
            number_of_robots=1,
            show_figure=False,
            sim_in_real_time=False,
            initial_conditions=initial_conditions(scenario),
        )
        run = follow_path(
            RobotariumSession(r),
            arena,
            loop,
            points_per_cell=ppc,
            params=tracking_params(scenario, tolerance=tol),
            label=f"E_limit = {tol * 100:g} cm, {ppc} points per cell",
        )
    s = run.summary()
    row = _base(task)
    row.update(
        run=f"{task.task_id}/tracking/0",
        map=f"grid {w}x{h}",
        scenario="rectangular loop",
        n_robots=1,
        world=0,
        outcome="success" if s["satisfied"] else "failure",
        success=bool(s["satisfied"]),
        reason="lap completed within E_limit"
        if s["satisfied"]
        else ", ".join(k for k, ok in s["checks"].items() if not ok),
        mean_error_m=s["mean_error_m"],
        max_error_m=s["max_error_m"],
        mean_speed_mps=s["mean_speed_mps"],
        duration_s=s["duration_s"],
        wall_s=time.perf_counter() - t0,
    )
    return [row]


def work_estimate(task: Task) -> float:
    """A rough measure of a task's work (no unit), to start the large tasks first.

    Runs (worlds x loops) times, for a mission, its robots times its grid's cells
    (planning grows with the grid, execution with the robots).  It only orders
    tasks: a sweep shared with a cluster takes the largest first so that none
    starts last (:mod:`rmpp.evaluation.runner`).  A task whose size cannot be read
    counts its runs alone; it fails in its own run, with its reason.
    """
    runs = float(max(1, task.worlds) * max(1, len(task.loops)))
    if task.kind != "mission":
        return runs
    import json

    robots = task.params.get("robots")
    try:
        team, cells = _mission_size(json.dumps(task.source, sort_keys=True, default=str))
    except Exception:  # noqa: BLE001 - sized by its runs; its own run reports the error
        return runs
    return runs * float(robots if robots is not None else team) * cells


@functools.lru_cache(maxsize=256)
def _mission_size(source: str) -> tuple[int, int]:
    """(robots, grid cells) of a mission source given as JSON (cached: one read a source)."""
    import json

    src = json.loads(source)
    if "path" in src:
        from rmpp.scenario import load_scenario

        sc = load_scenario(src["path"])
        return len(sc.robots), sc.environment.width * sc.environment.height
    from rmpp.evaluation.generator import spec_from_dict

    g = spec_from_dict(dict(src["generator"]))
    if g.map is not None:
        from rmpp.movingai import read_map

        return g.robots, int(read_map(g.map).size)
    return g.robots, g.width * g.height


def run_task(task: Task) -> list[dict]:
    """Run one task; always returns rows (crashes included, as error rows)."""
    try:
        return _tracking_rows(task) if task.kind == "tracking" else _mission_rows(task)
    except Exception as exc:  # noqa: BLE001 - a crash is a row, never a stopped sweep
        return error_rows(task, exc)
