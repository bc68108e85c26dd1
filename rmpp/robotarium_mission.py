"""Run a scenario's mission on a ``Robotarium`` (either API generation, simulated or real).

The cell-level mission state machine (:class:`rmpp.runtime.MissionRuntime`) plans,
supervises, fires environment events, replans and changes stages; this module
turns its decisions into robot motion (method.md section 8):

* every plan's cell paths become smooth curves (:mod:`rmpp.trajectory`);
* a robot granted its next cell gets that move's waypoints
  (:class:`rmpp.tracking.WaypointTracker`: the platform's position controller,
  ``si_to_uni`` dynamics, barrier certificates, wheel-speed limits); with
  ``execution.trajectory = "spline"`` it follows that move's B-spline instead
  (:class:`rmpp.curve_tracking.CurveTracker`, same barrier and limits);
* a robot that reaches the move's last waypoint has *arrived*: the runtime is told
  and may grant it the next cell at once; robots without a grant hold position;
* grants follow the scenario's ``execution.supervisor`` unless the caller picks a
  mode: asynchronous (robots do not arrive together, what every experiment uses)
  or synchronous rounds (the thesis's), without "follow the leader", because
  continuous robots do not move in lockstep;
* after every control step the measured poses go through the failure tests
  (:mod:`rmpp.failure_detection`, method.md section 11): a robot that makes no
  progress toward its granted cell for ``execution.stall_time_s``, or stays away
  from the cells it holds for ``execution.off_cell_time_s``, has failed; it is
  commanded to stand still for the rest of the run, the runtime takes it out of
  the team (an INSTANT update: its cells become certain obstacles, the stage is
  replanned with the others) and the mission goes on, or ends then when the
  others cannot complete it;
* the figure (:mod:`rmpp.visual`) and the run log (:mod:`rmpp.datalog`) are
  updated as things change.

The mission clock is the simulated time ``steps * TIME_STEP`` (s).  When the
runtime says the mission is over, every executed mission is checked by the LTL
trace checker (:func:`rmpp.ltl.trace.check_trace`, independent of the translator):
on the stage trace, and on the step trace for formulas without ``X``.  A Boolean
goal is checked on the final observation.  The runtime's verdict is that check's
(:mod:`rmpp.mission_check`), so the result, its summary (``run_kind``: strict,
positioned or failed) and the figure's status line say the same.

The end-of-script report is left to the script (:func:`end_of_script_report`),
so one script can run several missions on one Robotarium (thesis 5.1).
"""

from __future__ import annotations

import sys
import time
import traceback
import warnings
from typing import TYPE_CHECKING

import numpy as np

from rmpp.curve_tracking import make_tracker
from rmpp.datalog import RunLog
from rmpp.environment import Cell, as_cell
from rmpp.failure_detection import FailureDetector
from rmpp.failures import RobotFailure
from rmpp.metrics import distance_to_polyline
from rmpp.mission_check import verify_trace
from rmpp.mission_result import MissionResult, mission_summary
from rmpp.mission_view import MissionView
from rmpp.robotarium_setup import (
    GridTooFineWarning,
    arena_of,
    grid_clearance_problem,
    tracking_params,
)
from rmpp.tracking import (
    RobotariumSession,
    TrackingParams,
    platform_tools,
)
from rmpp.trajectory import Trajectory, build_trajectory

if TYPE_CHECKING:
    from rmpp.runtime import Mode

__all__ = ["run_mission", "prepare_mission", "PreparedMission", "applied_events"]

#: A robot on its move's last waypoint that has come no closer to it (by
#: SETTLE_PROGRESS_M) for SETTLE_S while standing in the central part of the cell it
#: moves to (SETTLE_MARGIN of the cell's smaller side inside its border) has arrived:
#: the barrier can keep two robots on neighbouring cells from both reaching their
#: centres (its 0.18 m between the points 3 cm ahead of them, on cells 0.23 m apart
#: with the other robot up to E_limit off its own centre), and a robot held there
#: would turn back and forth until the stall test declared it failed (robot 1 of
#: large_mission, cells (5, 1) -> (5, 2): docs/robot_failures.md).  Where it stands it
#: already holds only its new cell, which is what arriving means at the cell level.
SETTLE_S = 1.0
SETTLE_PROGRESS_M = 0.005
SETTLE_MARGIN = 0.2


class PreparedMission:
    """A mission planned at t = 0, before any robot exists (:func:`prepare_mission`).

    Attributes
    ----------
    scenario:
        The scenario it was planned for.
    runtime:
        The started :class:`rmpp.runtime.MissionRuntime` (its clock starts at 0 s,
        which :func:`run_mission` takes as the moment the mission begins).
    mode:
        ``"async"`` or ``"sync"``.
    plan_s:
        Wall time of the first plan, seconds (the first replan latency).
    """

    def __init__(self, scenario, runtime, mode: Mode, plan_s: float):
        self.scenario = scenario
        self.runtime = runtime
        self.mode = mode
        self.plan_s = plan_s
        self.used = False


def _mission_mode(mode: str | None, scenario) -> Mode:
    """The caller's ``mode``, otherwise the scenario's ``execution.supervisor``."""
    chosen = mode or scenario.execution.supervisor
    if chosen == "async":
        return "async"
    if chosen == "sync":
        return "sync"
    raise ValueError(f"mode is 'async' or 'sync', got {chosen!r}")


def prepare_mission(scenario, *, mode: str | None = None, backend: str | None = None):
    """Plan ``scenario``'s mission at t = 0, before a ``Robotarium`` is created.

    A mission that cannot start (no feasible plan from the start cells, an
    automaton with no accepting path, ...) must fail before any robot moves, on
    the testbed too: call this before ``Robotarium(...)``, whose constructor runs
    the v2 initialization drive.

    Raises
    ------
    rmpp.errors.InfeasibleMission
        The mission failed at its start; ``reason`` says why.
    """
    from rmpp.errors import InfeasibleMission
    from rmpp.runtime import MissionRuntime

    chosen = _mission_mode(mode, scenario)
    rt = MissionRuntime(scenario, mode=chosen, allow_follow=False, backend=backend)
    t = time.perf_counter()
    rt.start(0.0)
    plan_s = time.perf_counter() - t
    if rt.done and not rt.success:
        raise InfeasibleMission(rt.trace.reason)
    return PreparedMission(scenario, rt, chosen, plan_s)


def applied_events(trace) -> list[tuple[float, str]]:
    """``(mission time s, label)`` of every applied event of ``trace``, in applied order."""
    out = []
    for position in trace.applied_order:
        rec = trace.events[position]
        out.append((float(rec.applied_time_s), rec.label or f"event {position}"))
    return out


class _Driver:
    """Couples the runtime to the tracker; one instance per mission."""

    def __init__(self, session, scenario, rt, tracker, arena, view, log, t0_step, observer=None):
        self.session = session
        self.scenario = scenario
        self.rt = rt
        self.tracker = tracker
        self.arena = arena
        self.view = view
        self.log = log
        self.t0_step = t0_step
        self.observer = observer  # closed loop: updates observed on arrivals
        self.dt = tracker.tools.time_step
        self.ppc = scenario.execution.points_per_cell
        self.trajs: list[Trajectory] = []
        self.active: dict[int, Cell] = {}  # robot -> target cell of its current move
        self.move_curve: dict[int, np.ndarray] = {}  # robot -> dense curve of that move
        self.n_replans = 0
        self.latencies: list[float] = []
        self._env = None
        self._paths_id = None
        self.round_waits: set[int] = set()  # sync: robots the current round leaves waiting
        self._applied = 0  # events already shown on the figure
        ex = scenario.execution
        self.detector = FailureDetector(
            rt.n,
            arena,
            stall_time_s=ex.stall_time_s,
            off_cell_time_s=ex.off_cell_time_s,
            off_cell_margin=ex.off_cell_margin,
        )
        self.failed_at: dict[int, tuple[float, np.ndarray]] = {}  # robot -> (time, where)
        # robot -> (closest it came to its last waypoint, m; when), for _settled_short
        self._settling: dict[int, tuple[float, float]] = {}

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
        if self.view is not None and len(rt.trace.applied_order) != self._applied:
            self._applied = len(rt.trace.applied_order)
            self.view.figure.update_events(applied_events(rt.trace))
        if rt.paths is self._paths_id and len(rt.trace.replans) == self.n_replans:
            return
        self._paths_id = rt.paths
        new = rt.trace.replans[self.n_replans :]
        self.n_replans = len(rt.trace.replans)
        kind = self.scenario.execution.trajectory
        # Replans happen with nobody moving: a spline starts where its robot stands
        # (its hold point), not at the cell centre it may be up to half a cell from.
        starts = [
            None if kind != "spline" or r in self.active else self.tracker.hold_points[:, r]
            for r in range(len(rt.paths))
        ]
        self.trajs = [
            build_trajectory(self.arena, p, self.ppc, kind=kind, start=starts[r])
            for r, p in enumerate(rt.paths)
        ]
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

    def observe(self) -> None:
        """Give the updates the observer sees now to the runtime (it classifies them)."""
        if self.observer is None or self.rt.done:
            return
        from rmpp.executor import feed_updates

        before = len(self.rt.trace.events)
        feed_updates(self.rt, self.observer, self.now)
        for rec in self.rt.trace.events[before:]:
            why = rec.effect_reason
            self.log.event(self.now, "update", label=rec.label, kind=rec.kind, why=why)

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
            kind = rt.trace.run_kind
            goal_txt = f"mission complete ({kind})" if rt.success else "mission failed"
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
        points = np.asarray(self.trajs[r].moves[k], dtype=float).reshape(2, -1)
        self.tracker.follow(r, self.trajs[r], k)
        self.active[r] = as_cell(cell)
        self._settling.pop(r, None)
        # The error is measured against the curve from E_limit before the move: the
        # robot was granted it on arriving within E_limit of its start, still on the
        # previous move's curve (else the arrival tolerance reads as tracking error).
        back = self.tracker.params.tolerance
        self.move_curve[r] = self.trajs[r].move_polyline(k, 0.01, back=back)
        self.detector.granted(r, points[:, -1], self.now, points.shape[1])
        self.log.event(self.now, "grant", robot=r, cell=cell)

    def check_failures(self) -> None:
        """Run the failure tests on the poses of now; hand each failure to the runtime."""
        rt = self.rt
        if not self.detector.enabled or rt.done:
            return
        held = {}
        for r in rt.active:
            target = self.active.get(r)
            held[r] = [rt.cells[r]] if target is None else [rt.cells[r], target]
        left = {r: self.tracker.remaining(r) for r in self.active}
        for failure in self.detector.check(self.session.poses, held, self.now, left):
            self.robot_failed(failure)

    def robot_failed(self, failure: RobotFailure) -> None:
        """Robot ``failure.robot`` left the team: stop commanding it, tell the runtime."""
        r = failure.robot
        rt = self.rt
        self.active.pop(r, None)
        self.move_curve.pop(r, None)
        self.round_waits.discard(r)
        self.tracker.freeze(r)
        self.detector.finished(r)
        where = self.session.poses[:2, r].copy()
        self.failed_at[r] = (self.now, where)
        self.call(rt.update, failure, self.now)
        rec = rt.failed.get(r)
        if rec is None:  # pragma: no cover - update() records every failure it takes
            return
        left = len(rt.active)
        others = "the other robot" if left == 1 else f"the {left} others"
        then = "the mission ends" if rt.done else f"replanning with {others}"
        print(f"rmpp: {rec.describe()}; {then}", flush=True)
        self.log.event(
            self.now,
            "failure",
            robot=r,
            detected_by=rec.detected_by,
            reason=rec.reason,
            cells=rec.cells,
            stopped_s=rec.stopped_time_s,
            pose=where,
        )
        if self.view is not None:
            self.view.figure.update_failed(self.failed_at)
            self.status()

    def control_step(self) -> None:
        rt = self.rt
        poses = self.session.poses
        dxu = self.tracker.commands(poses)
        # Async: the runtime's refused requests; sync: the robots this round holds back.
        waiting = rt.waiting if rt.mode == "async" else self.round_waits
        if self.view is not None:
            self.view.figure.update_waiting({r: rt.cells[r] for r in waiting})
            self.view.figure.update_robots(poses)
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
            self.view.frame(self.session.poses, self.now)
        self.check_failures()

    def arrivals(self) -> list[int]:
        """Advance waypoints; robots that finished their move."""
        poses = self.session.poses
        self.tracker.advance(poses)
        for r in sorted(self.active):
            if self._settled_short(r, poses):
                self.tracker.settle(r)
        done = [r for r in sorted(self.active) if self.tracker.idle(r)]
        for r in done:
            self.detector.finished(r)
            self._settling.pop(r, None)
        return done

    def _settled_short(self, r: int, poses: np.ndarray) -> bool:
        """Whether robot ``r`` has arrived short of its last waypoint (see SETTLE_S)."""
        if self.tracker.remaining(r) != 1:
            self._settling.pop(r, None)
            return False
        x0, y0, w, h = self.arena.cell_rect(self.active[r])
        m = SETTLE_MARGIN * min(w, h)
        x, y = float(poses[0, r]), float(poses[1, r])
        if not (x0 + m <= x <= x0 + w - m and y0 + m <= y <= y0 + h - m):
            self._settling.pop(r, None)
            return False
        d = float(np.hypot(*(poses[:2, r] - self.tracker.targets[:, r])))
        best, since = self._settling.get(r, (np.inf, self.now))
        if d < best - SETTLE_PROGRESS_M:
            self._settling[r] = (d, self.now)
            return False
        return self.now - since >= SETTLE_S

    # -- modes ------------------------------------------------------------------------

    def run_async(self, max_steps: int) -> None:
        rt = self.rt
        for _ in range(max_steps):
            for r in self.arrivals():
                cell = self.active.pop(r)
                self.call(rt.arrived, r, cell, self.now)
                self.log.event(self.now, "arrive", robot=r, cell=cell)
                self.observe()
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
            self.round_waits = {w.robot for w in decision.waits}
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
            self.round_waits = set()
            if rt.done:  # a failure mid-round ended the mission
                return
            self.call(rt.complete_round, decision, self.now)
            self.observe()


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
    observer=None,
    prepared: PreparedMission | None = None,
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
    observer:
        ``observer(runtime, now_s)`` -> environment updates observed now (see
        :data:`rmpp.executor.Observer`); called after the start, every arrival
        (async) and every round (sync); each goes to
        :meth:`rmpp.runtime.MissionRuntime.update`, which classifies it.
    prepared:
        The mission as :func:`prepare_mission` planned it before the
        ``Robotarium`` was created (default: plan it here, at the mission's start).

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
    if prepared is not None:
        if prepared.scenario is not scenario:
            raise ValueError("prepared= was planned for another scenario")
        if mode is not None and mode != prepared.mode:
            raise ValueError(f"mode {mode!r} differs from the prepared mission's {prepared.mode!r}")
        if prepared.used:
            raise ValueError("a prepared mission runs once")
        prepared.used = True
        chosen, rt = prepared.mode, prepared.runtime
    else:
        # The caller's choice wins; otherwise the scenario's ``execution.supervisor``.
        chosen = _mission_mode(mode, scenario)
        from rmpp.runtime import MissionRuntime

        rt = MissionRuntime(scenario, mode=chosen, allow_follow=False, backend=backend)
    tracker = make_tracker(
        scenario.execution.trajectory, session.n, tools, params, hold=session.poses[:2]
    )
    log = log or RunLog(session.n)
    problems: list[str] = []  # for MissionResult.warnings
    clearance = grid_clearance_problem(arena, params.tolerance, tools.barrier_separation)
    if clearance is not None and scenario.n_robots > 1:
        warnings.warn(f"{scenario.name}: {clearance}", GridTooFineWarning, stacklevel=2)
        log.event(0.0, "warning", message=clearance)
        problems.append(clearance)
    else:
        clearance = None
    driver = _Driver(session, scenario, rt, tracker, arena, view, log, session.steps, observer)
    injector = getattr(session.robotarium, "fault_injector", None)
    if injector is not None:  # rps_compat only: say in the log what the simulator injects
        log.event(0.0, "faults injected", plan=injector.plan.to_dict())
    if view is not None:
        view.figure.title = f"{scenario.name}\n{scenario.mission.kind} {scenario.mission.formula}"
        view.figure.update_events([])
    if max_steps is None:
        max_steps = int(np.ceil(scenario.execution.max_time_s / tools.time_step)) + 10
    wall0 = time.perf_counter()
    try:
        if prepared is None:
            driver.call(rt.start, driver.now)
        else:  # planned at t = 0 already: build the curves of that plan
            driver.latencies.append(prepared.plan_s)
            driver.sync_plan()
        driver.observe()
        if not rt.done:
            (driver.run_async if chosen == "async" else driver.run_sync)(max_steps)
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
    # one verdict (method.md section 7): the runtime judged with the same check
    satisfied = check_error is None and bool(rt.success) and checks["kind"] != "failed"
    reason = trace.reason if check_error is None else f"{trace.reason}; {check_error}"
    fixups = int(getattr(session.robotarium, "initialization_interventions", 0) or 0)
    if fixups:
        # rps_compat's robust drive reached the start only through fix-ups the
        # server does not make: on the testbed this run would hang before it began.
        start_problem = (
            f"the initialization drive reached the start only through {fixups} "
            "interventions the Robotarium does not make (its drive would hang)"
        )
        problems.append(start_problem)
        satisfied = False
        reason = f"{reason}; but {start_problem}"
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
        detection={
            "stall_time_s": scenario.execution.stall_time_s,
            "off_cell_time_s": scenario.execution.off_cell_time_s,
            "off_cell_margin": scenario.execution.off_cell_margin,
            "longest_stall_s": round(driver.detector.longest_stall_s, 3),
            "longest_off_cell_s": round(driver.detector.longest_off_cell_s, 3),
        },
    )
    result.summary = mission_summary(scenario, result, session.robotarium, params, chosen)
    log.summary = result.summary
    return result
