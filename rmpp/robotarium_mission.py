"""Run a scenario's mission on a ``Robotarium`` (either API generation, simulated or real).

The cell-level mission state machine (:class:`rmpp.runtime.MissionRuntime`) plans,
supervises, fires environment events, replans and changes stages; this module
turns its decisions into robot motion (method.md section 8):

* every plan's cell paths become smooth curves (:mod:`rmpp.trajectory`);
* a robot granted its next cell gets that move's waypoints
  (:class:`rmpp.tracking.WaypointTracker`: the platform's position controller,
  ``si_to_uni`` dynamics, barrier certificates, wheel-speed limits);
* a robot that reaches the move's last waypoint has *arrived*: the runtime is told
  and may grant it the next cell at once; robots without a grant hold position;
* grants follow the scenario's ``execution.supervisor`` unless the caller picks a
  mode: asynchronous (robots do not arrive together, what every experiment uses)
  or synchronous rounds (the thesis's), without "follow the leader", because
  continuous robots do not move in lockstep;
* the figure (:mod:`rmpp.visual`) and the run log (:mod:`rmpp.datalog`) are
  updated as things change.

The mission clock is the simulated time ``steps * TIME_STEP`` (s).  When the
runtime says the mission is over, every executed mission is checked by the LTL
trace checker (:func:`rmpp.ltl.trace.check_trace`, independent of the translator):
on the stage trace, and on the step trace for formulas without ``X``.  A Boolean
goal is checked on the final observation.

The end-of-script report is left to the script (:func:`end_of_script_report`),
so one script can run several missions on one Robotarium (thesis 5.1).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
import traceback
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rmpp.arena import Arena
from rmpp.datalog import RunLog, save_summary
from rmpp.environment import Cell
from rmpp.metrics import distance_to_polyline
from rmpp.tracking import (
    RobotariumSession,
    TrackingParams,
    WaypointTracker,
    api_generation,
    platform_tools,
)
from rmpp.trajectory import Trajectory, build_trajectory

__all__ = [
    "GridTooFineWarning",
    "grid_clearance_problem",
    "MissionResult",
    "MissionView",
    "arena_of",
    "tracking_params",
    "initial_conditions",
    "report_counts",
    "end_of_script_report",
    "make_view",
    "run_mission",
    "next_scenario",
    "check_mission",
    "verify_trace",
    "script_options",
    "save_result",
]


# --------------------------------------------------------------------------- set-up


def arena_of(scenario) -> Arena:
    """The grid of ``scenario`` over the Robotarium arena (its ``secure_area`` margin)."""
    env = scenario.environment
    return Arena(env.width, env.height, secure_area=scenario.execution.secure_area)


#: Optional ``[execution]`` fields -> :class:`TrackingParams` arguments; a field that is
#: absent or None keeps the tracker's default (one source of truth for the defaults).
_TRACKING_FIELDS = (("velocity_limit_mps", "velocity_limit"), ("position_gain", "gain"))


def tracking_params(scenario, **overrides: Any) -> TrackingParams:
    """Tracker parameters from ``scenario.execution``, plus any ``overrides``.

    ``tolerance_m`` gives ``tolerance``; the optional ``velocity_limit_mps`` (m/s)
    and ``position_gain`` (1/s) give ``velocity_limit`` and ``gain`` when set.
    """
    execution = scenario.execution
    kwargs: dict[str, Any] = {"tolerance": execution.tolerance_m}
    for field_name, arg in _TRACKING_FIELDS:
        value = getattr(execution, field_name, None)
        if value is not None:
            kwargs[arg] = float(value)
    return TrackingParams(**{**kwargs, **overrides})


def initial_conditions(scenario, heading: float = 0.0) -> np.ndarray:
    """``3 x N`` initial poses: the centres of the start cells, one heading (rad)."""
    return arena_of(scenario).initial_poses(scenario.robots, heading)


def report_counts(robotarium: object) -> dict[str, int]:
    """The counts behind the end-of-script report, whatever the generation.

    Keys: ``too_close`` (v2: pair-steps; v1: the report's maximum over robots),
    ``boundary`` (v2: steps; v1: maximum over robots), ``actuator`` (steps with a
    wheel over its limit) and ``iterations``.
    """
    errors = dict(getattr(robotarium, "_errors", {}) or {})
    if api_generation(robotarium) == "v1":
        collision = errors.get("collision", {}) or {}
        boundary = errors.get("boundary", {}) or {}
        return {
            "too_close": int(max(collision.values(), default=0)),
            "boundary": int(max(boundary.values(), default=0)),
            "actuator": int(errors.get("actuator", 0)),
            "iterations": int(getattr(robotarium, "_iterations", 0)),
        }
    return {
        "too_close": int(errors.get("robots_too_close", 0)),
        "boundary": int(errors.get("robots_outside_boundaries", 0)),
        "actuator": int(errors.get("exceeded_actuator_limits", 0)),
        "iterations": int(getattr(robotarium, "_iteration", 0)),
    }


def end_of_script_report(robotarium: object) -> None:
    """Print the end-of-script report: v2 ``debug()``, v1 ``call_at_scripts_end()``."""
    if api_generation(robotarium) == "v1":
        robotarium.call_at_scripts_end()
    else:
        robotarium.debug()


def next_scenario(scenario, session: RobotariumSession, **changes: Any):
    """``scenario`` restarted from the robots' current cells, with ``changes`` applied.

    ``mission=...`` (an :class:`rmpp.scenario.Mission`) is the usual change: the
    next goal of a script that runs several missions on the same robots.
    """
    cells = arena_of(scenario).cells_of(session.poses)
    return dataclasses.replace(scenario, robots=cells, **changes)


class GridTooFineWarning(UserWarning):
    """Robots in adjacent cells cannot both settle: the barrier keeps them further apart."""


def grid_clearance_problem(arena: Arena, tolerance: float, separation: float) -> str | None:
    """Why robots cannot occupy adjacent cells of ``arena`` at once, or None if they can.

    Two robots that have reached neighbouring cells stand about one cell width
    apart, less the waypoint tolerance; the barrier certificate keeps the points
    it certifies ``separation`` apart.  Below that, a robot cannot enter a cell
    next to an occupied one: a mission that needs adjacent cells stalls.

    Parameters
    ----------
    arena:
        The grid over the arena (cell size in m).
    tolerance:
        Waypoint tolerance E_limit, m.
    separation:
        The barrier's separation (:attr:`rmpp.tracking.PlatformTools.barrier_separation`), m.
    """
    cw, ch = arena.cell_size
    narrow = min(cw, ch)
    if narrow - tolerance >= separation:
        return None
    gx0, gx1, gy0, gy1 = arena.grid_bounds
    need = separation + tolerance
    w_max, h_max = int((gx1 - gx0) // need), int((gy1 - gy0) // need)
    return (
        f"the grid is too fine for the robots: cells are {narrow:.3f} m across, which "
        f"minus the {tolerance:g} m waypoint tolerance is below the {separation:.2f} m "
        f"the barrier certificate keeps between robots, so two adjacent cells cannot both "
        f"be occupied (robots stall next to each other); use at most {w_max} x {h_max} "
        f"cells, or a smaller tolerance"
    )


# --------------------------------------------------------------------------- view


@dataclass
class MissionView:
    """The figure and (optionally) the video of a run."""

    figure: Any  # rmpp.visual.MissionFigure
    recorder: Any = None  # rmpp.visual.Recorder

    def frame(self, poses: np.ndarray) -> None:
        if self.recorder is not None:
            self.figure.draw_robots(poses)
            self.recorder.maybe_capture()

    def close(self, poses: np.ndarray, png: str | Path | None) -> dict[str, Path]:
        out: dict[str, Path] = {}
        if self.recorder is not None:
            self.figure.draw_robots(poses)
            self.recorder.capture()
            out["video"] = self.recorder.finish()
            self.recorder = None
        if png is not None:
            out["png"] = self.figure.save_png(png, poses)
        return out


def make_view(
    robotarium: object,
    scenario,
    *,
    video: str | Path | None = None,
    every: int = 10,
    fps: int = 10,
) -> MissionView:
    """The mission figure on the Robotarium's axes (or a look-alike figure without one).

    Parameters
    ----------
    video:
        Output path without suffix for a headless video (mp4/gif), or None.
    every:
        Capture every ``every``-th control step.
    """
    from rmpp.visual import MissionFigure, Recorder, robotarium_axes

    fig = MissionFigure(
        arena_of(scenario), scenario.environment, scenario.n_robots, ax=robotarium_axes(robotarium)
    )
    rec = Recorder(fig.figure, video, every=every, fps=fps) if video is not None else None
    return MissionView(fig, rec)


# --------------------------------------------------------------------------- result


@dataclass
class MissionResult:
    """What one mission run produced.

    Attributes
    ----------
    success:
        The runtime's verdict (every stage goal held).
    satisfied:
        The independent trace checker's verdict (stage trace, and step trace for
        X-free formulas; final observation for Boolean goals).
    makespan_s:
        Simulated mission time from the first plan to the end, s.
    wall_s:
        Wall-clock time of the mission loop, s.
    replan_latency_s:
        Wall-clock time of each replan (planning and installing paths), s.
    warnings:
        Problems that may explain a failure: a grid too fine for the barrier
        (:func:`grid_clearance_problem`, found before the run), an error raised
        in the mission loop (which then fails the mission instead of escaping).
    """

    scenario: str
    success: bool
    satisfied: bool
    reason: str
    checks: dict[str, bool | None]
    makespan_s: float
    wall_s: float
    steps: int
    replan_latency_s: list[float]
    trace: Any  # rmpp.runtime.MissionTrace
    log: RunLog
    final_poses: np.ndarray
    warnings: list[str] = field(default_factory=list)
    summary: dict = field(default_factory=dict)


# --------------------------------------------------------------------------- checks


def _zone_map(env) -> dict[str, str]:
    zones = {name: letter for name, letter in zip(env.zone_names, env.zone_letters)}
    zones.update({letter: letter for letter in env.zone_letters})
    return zones


def check_mission(scenario, trace) -> dict[str, bool | None]:
    """Check an executed mission with an independent checker (method.md section 7).

    Returns ``{"stage_trace": bool, "step_trace": bool | None}``.  LTL missions
    are checked by the LTL trace checker on the stage trace and, for formulas
    without ``X``, on the step trace.  A Boolean goal is about the final marking
    only: it is parsed as a Boolean goal (letters are case-insensitive there,
    whereas the LTL parser reads upper-case ``F G X U R`` as operators) and
    evaluated on the final observation; ``step_trace`` is None then.
    """
    zones = _zone_map(scenario.environment)
    steps = [frozenset(o) for o in trace.step_trace()]
    if scenario.mission.kind == "boolean":
        from rmpp.boolean import parse_boolean
        from rmpp.logic import evaluate

        goal = parse_boolean(scenario.mission.formula, zones)
        final = steps[-1] if steps else frozenset()
        return {"stage_trace": bool(evaluate(goal, final)), "step_trace": None}

    from rmpp.ltl.ast import has_next
    from rmpp.ltl.parser import parse_ltl
    from rmpp.ltl.trace import check_trace

    formula = parse_ltl(scenario.mission.formula, zones)
    stage = [frozenset(o) for o in trace.stage_trace()]
    out: dict[str, bool | None] = {
        "stage_trace": bool(stage) and bool(check_trace(formula, stage)),
        "step_trace": None,
    }
    if not has_next(formula) and steps:
        out["step_trace"] = bool(check_trace(formula, steps))
    return out


def verify_trace(scenario, trace) -> tuple[dict[str, bool | None], str | None]:
    """:func:`check_mission` of any executed trace, never raising: a failed check fails.

    Used after a Robotarium run and by ``rmpp plan`` (cell-level traces).

    After a Robotarium run the robots have already driven the mission; an exception
    here would lose the log and (in a script) skip the end-of-script report,
    which a testbed run must always reach.  Returns the checks and the error's
    description (None when the check ran).
    """
    if not trace.steps:
        return {"stage_trace": False}, None
    try:
        return check_mission(scenario, trace), None
    except Exception as exc:  # noqa: BLE001 - reported in the result, never swallowed silently
        return {"stage_trace": False}, f"mission check failed: {type(exc).__name__}: {exc}"


# --------------------------------------------------------------------------- the loop


class _Driver:
    """Couples the runtime to the tracker; one instance per mission."""

    def __init__(self, session, scenario, rt, tracker, arena, view, log, t0_step):
        self.session = session
        self.scenario = scenario
        self.rt = rt
        self.tracker = tracker
        self.arena = arena
        self.view = view
        self.log = log
        self.t0_step = t0_step
        self.dt = tracker.tools.time_step
        self.ppc = scenario.execution.points_per_cell
        self.trajs: list[Trajectory] = []
        self.active: dict[int, Cell] = {}  # robot -> target cell of its current move
        self.move_curve: dict[int, np.ndarray] = {}  # robot -> dense curve of that move
        self.n_replans = 0
        self.latencies: list[float] = []
        self._env = None
        self._paths_id = None

    @property
    def now(self) -> float:
        return (self.session.steps - self.t0_step) * self.dt

    def call(self, fn, *args):
        """Call a runtime method, timing it when it replans."""
        before = len(self.rt.trace.replans)
        t = time.perf_counter()
        out = fn(*args)
        wall = time.perf_counter() - t
        if len(self.rt.trace.replans) > before:
            self.latencies.append(wall)
        self.sync_plan()
        return out

    def sync_plan(self) -> None:
        """Rebuild curves and the figure after a replan; refresh the environment."""
        rt = self.rt
        if rt.env is not self._env:
            self._env = rt.env
            if self.view is not None:
                self.view.figure.update_environment(rt.env)
        if rt.paths is self._paths_id and len(rt.trace.replans) == self.n_replans:
            return
        self._paths_id = rt.paths
        new = rt.trace.replans[self.n_replans :]
        self.n_replans = len(rt.trace.replans)
        self.trajs = [build_trajectory(self.arena, p, self.ppc) for p in rt.paths]
        for rec in new:
            self.log.event(
                self.now,
                "replan",
                reason=rec.reason,
                stage=rec.stage,
                status=rec.status,
                paths=rec.paths,
                success_probability=rec.success_probability,
                events_applied=rec.events_applied,
            )
        if self.view is not None:
            fig = self.view.figure
            fig.update_plans(
                [t.curve.dense(0.01) for t in self.trajs],
                self.arena.cell_centers([p[0] for p in rt.paths]),
            )
            self.status()

    def status(self) -> None:
        if self.view is None:
            return
        rt = self.rt
        stage = min(rt.stage_number, max(1, len(rt.stages)))
        goal = str(rt.stages[stage - 1].goal) if rt.stages else ""
        p = None
        for rec in reversed(rt.trace.replans):
            if rec.success_probability is not None:
                p = rec.success_probability
                break
        ptxt = "-" if p is None else f"{p:.2f}"
        # Once the runtime is done there is no next goal: say how the mission ended.
        if rt.done:
            goal_txt = "mission complete" if rt.success else "mission failed"
        else:
            goal_txt = f"next goal: {goal}"
        self.view.figure.update_status(
            f"stage {stage}/{max(1, len(rt.stages))} | {goal_txt} | P(success) = {ptxt}"
        )

    def give(self, r: int, cell: Cell) -> None:
        """Send robot ``r`` on the move into ``cell`` (the runtime granted it)."""
        k = self.rt.index[r]
        path = self.rt.paths[r]
        if k + 1 >= len(path) or tuple(path[k + 1]) != tuple(cell):
            raise RuntimeError(f"grant of {cell} to robot {r} does not match its path {path}")
        self.tracker.set_waypoints(r, self.trajs[r].moves[k])
        self.active[r] = tuple(cell)
        self.move_curve[r] = self.trajs[r].move_polyline(k, 0.01)
        self.log.event(self.now, "grant", robot=r, cell=cell)

    def control_step(self) -> None:
        rt = self.rt
        poses = self.session.poses
        dxu = self.tracker.commands(poses)
        waiting = rt.waiting if rt.mode == "async" else {}
        if self.view is not None:
            self.view.figure.update_waiting({r: rt.cells[r] for r in waiting})
        error = np.full(rt.n, np.nan)
        for r in self.active:
            error[r] = distance_to_polyline(poses[:2, r : r + 1], self.move_curve[r])[0]
        self.log.record(
            t=self.now,
            poses=poses,
            commands=dxu,
            targets=self.tracker.targets,
            cells=rt.cells,
            moving=[r in self.active for r in range(rt.n)],
            waiting=[r in waiting for r in range(rt.n)],
            stage=rt.stage_number,
            curve_error=error,
        )
        self.session.step(dxu)
        if self.view is not None:
            self.view.frame(self.session.poses)

    def arrivals(self) -> list[int]:
        """Advance waypoints; robots that finished their move."""
        self.tracker.advance(self.session.poses)
        return [r for r in sorted(self.active) if self.tracker.idle(r)]

    # -- modes ------------------------------------------------------------------------

    def run_async(self, max_steps: int) -> None:
        rt = self.rt
        for _ in range(max_steps):
            for r in self.arrivals():
                cell = self.active.pop(r)
                self.call(rt.arrived, r, cell, self.now)
                self.log.event(self.now, "arrive", robot=r, cell=cell)
            if rt.done:
                return
            grants = self.call(rt.poll, self.now)
            for r, cell in sorted(grants.items()):
                if r not in self.active:
                    self.give(r, cell)
            if rt.done:
                return
            if not self.active and rt.next_timer(self.now) is None:
                rt.abort(self.now, "deadlock: nobody moving, nothing granted, nothing scheduled")
                return
            self.control_step()
        rt.abort(self.now, f"step limit of {max_steps} control steps reached")

    def run_sync(self, max_steps: int) -> None:
        rt = self.rt
        steps = 0
        while not rt.done:
            decision = self.call(rt.decide_round, self.now)
            if decision is None:
                return
            if not decision.granted:
                rt.abort(self.now, "deadlock: the supervisor granted nobody")
                return
            for r in decision.granted:
                self.give(r, rt.paths[r][rt.index[r] + 1])
            while self.active:
                for r in self.arrivals():
                    self.active.pop(r)
                if not self.active:
                    break
                self.control_step()
                steps += 1
                if steps >= max_steps:
                    rt.abort(self.now, f"step limit of {max_steps} control steps reached")
                    return
            self.call(rt.complete_round, decision, self.now)


def run_mission(
    robotarium_or_session,
    scenario,
    *,
    mode: str | None = None,
    tracking: TrackingParams | None = None,
    view: MissionView | None = None,
    log: RunLog | None = None,
    max_steps: int | None = None,
    backend: str | None = None,
) -> MissionResult:
    """Run ``scenario``'s mission on a Robotarium until it holds (or fails).

    Parameters
    ----------
    robotarium_or_session:
        A ``Robotarium`` (v1 or v2, ``rps`` or ``rps_compat``) or a
        :class:`~rmpp.tracking.RobotariumSession` wrapping one (to run several
        missions in a row).  Its robots must stand in the scenario's start cells.
    scenario:
        The mission set-up.
    mode:
        ``"async"`` or ``"sync"`` (thesis rounds); default (None) the scenario's
        ``execution.supervisor``.
    tracking:
        Tracker parameters; default :func:`tracking_params` of the scenario.
    view:
        The figure (:func:`make_view`), or None for no drawing.
    log:
        Append to this log (default: a new one).
    max_steps:
        Control-step safety net; default from ``execution.max_time_s``.
    backend:
        Planner backend; default the scenario's.

    Returns
    -------
    MissionResult
    """
    session = (
        robotarium_or_session
        if isinstance(robotarium_or_session, RobotariumSession)
        else RobotariumSession(robotarium_or_session)
    )
    if session.n != scenario.n_robots:
        raise ValueError(
            f"the Robotarium has {session.n} robots but scenario {scenario.name!r} has "
            f"{scenario.n_robots}"
        )
    arena = arena_of(scenario)
    params = tracking or tracking_params(scenario)
    tools = platform_tools(session.robotarium, params)
    # The caller's choice wins; otherwise the scenario's ``execution.supervisor``.
    mode = mode or scenario.execution.supervisor
    if mode not in ("async", "sync"):
        raise ValueError(f"mode is 'async' or 'sync', got {mode!r}")
    from rmpp.runtime import MissionRuntime

    rt = MissionRuntime(scenario, mode=mode, allow_follow=False, backend=backend)
    tracker = WaypointTracker(session.n, tools, params, hold=session.poses[:2])
    log = log or RunLog(session.n)
    problems: list[str] = []  # for MissionResult.warnings
    clearance = grid_clearance_problem(arena, params.tolerance, tools.barrier_separation)
    if clearance is not None and scenario.n_robots > 1:
        warnings.warn(f"{scenario.name}: {clearance}", GridTooFineWarning, stacklevel=2)
        log.event(0.0, "warning", message=clearance)
        problems.append(clearance)
    else:
        clearance = None
    driver = _Driver(session, scenario, rt, tracker, arena, view, log, session.steps)
    if max_steps is None:
        max_steps = int(np.ceil(scenario.execution.max_time_s / tools.time_step)) + 10
    wall0 = time.perf_counter()
    try:
        driver.call(rt.start, driver.now)
        if not rt.done:
            (driver.run_async if mode == "async" else driver.run_sync)(max_steps)
        # One zero command so the robots stand still when the mission is over.
        session.step(np.zeros((2, session.n)))
        driver.status()
    except Exception as exc:  # noqa: BLE001 - printed in full, and the mission fails
        # A script on the testbed must still save what it has and reach its
        # end-of-script report: an error in the loop fails the mission instead.
        traceback.print_exc(file=sys.stderr)
        driver_error = f"driver error: {type(exc).__name__}: {exc}"
        rt.abort(driver.now, driver_error)
        problems.append(driver_error)
        try:  # v2 keeps the last commands: stop the robots if the session still works
            session.step(np.zeros((2, session.n)))
        except Exception:  # noqa: BLE001 - the error above is the one reported
            pass
    wall = time.perf_counter() - wall0
    trace = rt.trace
    checks, check_error = verify_trace(scenario, trace)
    satisfied = check_error is None and bool(rt.success)
    satisfied = satisfied and all(v is not False for v in checks.values())
    reason = trace.reason if check_error is None else f"{trace.reason}; {check_error}"
    if clearance is not None and not rt.success and "limit" in trace.reason:
        # A stall ends at a time or step limit; say what most likely caused it.
        reason = f"{reason}; likely cause: {clearance}"
    result = MissionResult(
        scenario=scenario.name,
        success=bool(rt.success),
        satisfied=satisfied,
        reason=reason,
        checks=checks,
        makespan_s=float(trace.makespan_s or 0.0),
        wall_s=wall,
        steps=session.steps - driver.t0_step,
        replan_latency_s=driver.latencies,
        trace=trace,
        log=log,
        final_poses=session.poses.copy(),
        warnings=problems,
    )
    result.summary = _summary(scenario, result, session.robotarium, params, mode)
    log.summary = result.summary
    return result


def _summary(scenario, result: MissionResult, robotarium, params: TrackingParams, mode) -> dict:
    trace = result.trace
    lat = result.replan_latency_s
    return {
        "scenario": scenario.name,
        "mission": {"kind": scenario.mission.kind, "formula": scenario.mission.formula},
        "seed": scenario.seed,
        "api": api_generation(robotarium),
        "mode": mode,
        "robots": scenario.n_robots,
        "success": result.success,
        "satisfied": result.satisfied,
        "checks": result.checks,
        "reason": result.reason,
        "stages": [
            {
                "stage": s.stage,
                "goal": s.goal,
                "stay": s.stay,
                "end_time_s": s.end_time_s,
                "observation": sorted(s.observation) if s.observation is not None else None,
                "goal_holds": s.goal_holds,
            }
            for s in trace.stages
        ],
        "replans": [
            {
                "time_s": r.time_s,
                "stage": r.stage,
                "reason": r.reason,
                "status": r.status,
                "success_probability": r.success_probability,
                "obstacle_free_probability": r.obstacle_free_probability,
                "events_applied": r.events_applied,
                "solve_time_s": r.solve_time_s,
            }
            for r in trace.replans
        ],
        "success_probabilities": [r.success_probability for r in trace.replans],
        "waits": len(trace.waits),
        "events": [
            {
                "label": e.label,
                "kind": e.kind,
                "fired_time_s": e.fired_time_s,
                "applied_by": e.applied_by,
                "unfired_reason": e.unfired_reason,
            }
            for e in trace.events
        ],
        "cell_moves": trace.moves,
        "makespan_s": round(result.makespan_s, 3),
        "control_steps": result.steps,
        "wall_s": round(result.wall_s, 3),
        "replan_latency_s": {
            "count": len(lat),
            "mean": round(float(np.mean(lat)), 4) if lat else None,
            "max": round(float(np.max(lat)), 4) if lat else None,
        },
        "tracking": dataclasses.asdict(params),
        "tracking_error_m": _error_stats(result.log),
        "points_per_cell": scenario.execution.points_per_cell,
        "warnings": list(result.warnings),
        "report": report_counts(robotarium),
    }


def _error_stats(log: RunLog) -> dict:
    """Mean, 95th percentile and maximum distance of moving robots to their curves, m."""
    err = log.arrays()["curve_error"]
    err = err[np.isfinite(err)]
    if err.size == 0:
        return {"mean": None, "p95": None, "max": None}
    return {
        "mean": round(float(err.mean()), 4),
        "p95": round(float(np.percentile(err, 95)), 4),
        "max": round(float(err.max()), 4),
    }


def save_result(result: MissionResult, out_dir: str | Path, stem: str | None = None) -> dict:
    """Write the log (``.npz``, ``.csv``, ``_summary.json``) and the trace (``_trace.json``)."""
    out_dir = Path(out_dir)
    stem = stem or result.scenario
    paths = result.log.save(out_dir / stem)
    paths["trace"] = save_summary(result.trace.to_dict(), out_dir / f"{stem}_trace.json")
    return paths


# --------------------------------------------------------------------------- scripts


def script_options(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Options of an experiment script; none are given on the Robotarium.

    ``--out DIR`` (default: the working directory, where the Robotarium collects
    data files), ``--fast`` (``sim_in_real_time=False``), ``--skip-init``
    (v2: skip the initialization drive; the server never does), ``--video``
    (write an animated gif / mp4 of the figure; off by default because capturing
    frames costs control-loop time on the testbed).
    Unknown arguments are ignored, so a server that passes its own runs unchanged.
    """
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("--out", default=".")
    p.add_argument("--fast", action="store_true")
    p.add_argument("--skip-init", action="store_true")
    p.add_argument("--video", action="store_true")
    args, _ = p.parse_known_args(argv)
    args.out = Path(args.out)
    args.realtime = not args.fast
    return args


def robotarium_kwargs(scenario, options: Any) -> dict[str, Any]:
    """Keyword arguments of a v2-style ``Robotarium(...)`` call for ``scenario``.

    ``options`` has ``realtime`` and ``skip_init`` (:func:`script_options`'s
    namespace, or an :class:`rmpp.experiment.Experiment`).
    """
    kwargs: dict[str, Any] = {
        "number_of_robots": scenario.n_robots,
        "show_figure": True,
        "sim_in_real_time": bool(options.realtime),
        "initial_conditions": initial_conditions(scenario),
    }
    if options.skip_init:
        kwargs["skip_initialization"] = True
    return kwargs
