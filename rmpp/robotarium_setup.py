"""Setting a scenario up on a ``Robotarium``: the grid, the tracker, the start and the report.

Platform facts a mission needs before and after it runs, whatever the API
generation: the scenario's grid over the arena, the tracker's parameters from
``[execution]``, the initial poses and ``Robotarium(...)`` keywords, the counts
behind the end-of-script report, and whether the grid leaves room for the
barrier certificate between robots in adjacent cells.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from rmpp.arena import Arena
from rmpp.tracking import RobotariumSession, TrackingParams, api_generation

__all__ = [
    "GridTooFineWarning",
    "grid_clearance_problem",
    "arena_of",
    "tracking_params",
    "initial_conditions",
    "robotarium_kwargs",
    "report_counts",
    "end_of_script_report",
    "next_scenario",
]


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
    # Which of the two an object has is known only at run time (api_generation).
    report = "call_at_scripts_end" if api_generation(robotarium) == "v1" else "debug"
    getattr(robotarium, report)()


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
