"""What a mission run on the Robotarium produced: the result record, its summary, saving."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rmpp.datalog import RunLog, save_summary
from rmpp.mission_check import MissionChecks
from rmpp.robotarium_setup import report_counts
from rmpp.tracking import TrackingParams, api_generation

__all__ = ["MissionResult", "mission_summary", "save_result"]


@dataclass
class MissionResult:
    """What one mission run produced.

    Attributes
    ----------
    success:
        The runtime's verdict (every stage goal held).
    satisfied:
        The independent trace checker's verdict (stage trace, and step trace for
        X-free formulas; final observation for Boolean goals), the runtime's too;
        ``checks["kind"]`` is the kind of run (``"strict"``, ``"positioned"`` or
        ``"failed"``, :mod:`rmpp.mission_check`).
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
    detection:
        The failure tests' settings and the longest evidence window a robot that
        was not declared failed showed (``longest_stall_s``, ``longest_off_cell_s``:
        how close a healthy run came to a false alarm), s.
    """

    scenario: str
    success: bool
    satisfied: bool
    reason: str
    checks: MissionChecks
    makespan_s: float
    wall_s: float
    steps: int
    replan_latency_s: list[float]
    trace: Any  # rmpp.runtime.MissionTrace
    log: RunLog
    final_poses: np.ndarray
    warnings: list[str] = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    detection: dict = field(default_factory=dict)


def mission_summary(
    scenario, result: MissionResult, robotarium, params: TrackingParams, mode
) -> dict:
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
        "run_kind": result.checks.get("kind", "failed") if result.satisfied else "failed",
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
        "failures": [
            {
                "robot": f.robot,
                "time_s": f.time_s,
                "stopped_time_s": f.stopped_time_s,
                "detected_by": f.detected_by,
                "reason": f.reason,
                "cells": [list(c) for c in f.cells],
                "stage": f.stage,
                "remaining_robots": f.remaining,
                "replanned_time_s": f.replanned_time_s,
                "outcome": f.outcome,
            }
            for f in getattr(trace, "failures", ())
        ],
        "failure_detection": dict(result.detection),
        "injected_faults": _injected(robotarium),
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


def _injected(robotarium) -> dict | None:
    """What ``rps_compat.faults`` injected into this simulator (None: nothing; the testbed)."""
    injector = getattr(robotarium, "fault_injector", None)
    if injector is None:
        return None
    try:
        return {**injector.record(), "summary": injector.summary()}
    except Exception as exc:  # noqa: BLE001 - the summary says so instead of failing the save
        return {"error": f"{type(exc).__name__}: {exc}"}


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
    # The trace is data for programs (checks, replays): every digit is kept.
    paths["trace"] = save_summary(
        result.trace.to_dict(), out_dir / f"{stem}_trace.json", digits=None
    )
    return paths
