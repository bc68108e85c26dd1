"""Parameter records of a mission: what to achieve, how to plan, how to execute.

Plain data, below every algorithm that reads them: the planner, the LTL stage
search and the runtime import these, and :mod:`rmpp.scenario` builds them from
a file (validation lives there, at the boundary).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

__all__ = ["Mission", "MissionKind", "PlannerParams", "ExecutionParams"]

MissionKind = Literal["boolean", "ltl"]


@dataclass(frozen=True)
class Mission:
    """What the robots must achieve.

    ``kind == "boolean"``: ``formula`` is a Boolean goal over zone letters
    (``rmpp.boolean``); ``"ltl"``: an LTL formula (``rmpp.ltl``).
    """

    kind: MissionKind = "boolean"
    formula: str = "true"


@dataclass(frozen=True)
class PlannerParams:
    """Parameters of the planning MILP (``docs/method.md`` section 3).

    Attributes
    ----------
    tau:
        Activation threshold: zone ``k`` counts as active when
        ``P(y_k) >= tau``.  In ``(0, 1)``.  Default 0.5.
    tau_obs:
        No transition may enter a cell whose obstacle probability exceeds
        ``tau_obs``.  In ``[0, 1]``.  Default 0.5.
    lambda_p:
        Weight of the probability term ``J_P = -lambda_p * log P`` (cost
        units per nat of success probability; one move costs 1, so a move
        is worth ``1 / lambda_p`` nats).  Default 10.
    lambda_obs:
        Weight of ``J_obs = -lambda_obs * w_obs . Post sigma``.  Default 1.
    lambda_b:
        Weight of ``J_col = lambda_b * b`` (only used with
        ``congestion = "weighted"``).  Default 10.
    weight_floor:
        Lower bound of the log weights ``w = log(1 - P)``: probabilities are
        clipped to ``1 - exp(weight_floor)``.  Default ``log(1e-9)`` (about
        -20.7).  Must be negative.
    activation_margin:
        ``x_k = 0`` requires ``w_k . m >= log(1 - tau) + margin`` (nats), so a
        zone exactly at the threshold counts as active.  Default 1e-6.
    congestion:
        ``"lexicographic"`` (default): the smallest feasible ``b`` first
        (``b = 1``: no cell entered twice), then the least cost at that ``b``;
        ``"weighted"``: the least total cost with ``lambda_b * b`` in it, as in
        thesis A.20.  The reported objective always includes ``lambda_b * b``.
    time_limit_s:
        Solver wall-clock limit per MILP, seconds.  Default 60.
    mip_gap:
        Relative MIP gap at which the solver stops.  Default 1e-6.
    backend:
        ``"auto"`` (highspy when importable, else scipy), ``"highs"`` or ``"scipy"``.
    b:
        Congestion bound of thesis A.17 (``Post sigma <= b``: no cell entered
        more than ``b`` times), fixed to this whole number >= 1; ``None``
        (default): ``b`` is chosen as ``congestion`` says.  A plan that needs a
        larger ``b`` is infeasible.
    """

    tau: float = 0.5
    tau_obs: float = 0.5
    lambda_p: float = 10.0
    lambda_obs: float = 1.0
    lambda_b: float = 10.0
    weight_floor: float = math.log(1e-9)
    activation_margin: float = 1e-6
    congestion: Literal["lexicographic", "weighted"] = "lexicographic"
    time_limit_s: float = 60.0
    mip_gap: float = 1e-6
    backend: Literal["auto", "highs", "scipy"] = "auto"
    b: int | None = None


@dataclass(frozen=True)
class ExecutionParams:
    """Parameters of mission execution (cell level and on the Robotarium).

    Attributes
    ----------
    secure_area:
        Margin between the grid and the arena walls, as a fraction of each
        arena dimension, in ``[0, 0.5)``.  Default 0.1.
    points_per_cell:
        Waypoints sampled per cell of a path (>= 1).  Default 5.
    tolerance_m:
        ``E_limit``: a waypoint is reached when the position error is below
        this, metres (> 0).  Default 0.03.
    replan_period_s:
        Temporal replan schedule, seconds; ``None`` = no periodic replans.
    replan_every_cells:
        Spatial replan schedule: replan after the team has advanced this many
        cells; ``None`` = none.
    supervisor:
        ``"sync"`` (every granted robot finishes its step before the next
        decision, the thesis's rounds) or ``"async"`` (a robot asks for its next
        cell when it reaches the current one: what continuous robots need).
        Default ``"async"``.
    api:
        Robotarium API generation, ``"v1"`` or ``"v2"``.  Default ``"v2"``.
    seconds_per_cell:
        Nominal time of one cell move in the cell-level executor, seconds.
        Default 1.0.
    max_time_s:
        Give up a mission after this much mission time, seconds.  Default 600.
    velocity_limit_mps:
        Speed cap of the waypoint tracker's position controller, m/s, in
        ``(0, 0.2]``; ``None`` = the tracker's default (0.15).
    position_gain:
        Gain of the tracker's position controller, 1/s (> 0); ``None`` = the
        tracker's default (3.0).
    update_threshold:
        How an environment update observed while the mission runs
        (:meth:`rmpp.runtime.MissionRuntime.update` without a kind) is
        classified: INSTANT CHANGE (apply and replan now) when it changes the
        current plan's success probability by more than this (absolute, in
        ``[0, 1]``), or puts an obstacle (``P > tau_obs``) on a cell of a
        remaining path; CHANGE (buffered until the next replan) otherwise.
        Default 0.05.
    stall_time_s:
        Robot failure detection on the Robotarium (method.md section 11): a robot
        that has come no closer to the end of its granted move (by 1 cm) for
        longer than this, seconds, has failed; ``None`` turns the test off.  The
        cell-level executor declares a stopped robot failed this long after it
        stopped (or was granted a move, if later).  Default 6.0: the longest a
        healthy robot went without progress in the fault-free runs of
        ``bench/bench_failures.py`` was 3.2 s (1,000 runs; docs/robot_failures.md).
    off_cell_time_s:
        A robot whose measured pose has stayed outside the cells it holds (by more
        than ``off_cell_margin`` of a cell) for longer than this, seconds, has
        failed; ``None`` turns the test off.  Default 5.0.
    off_cell_margin:
        How far outside its cells counts, as a fraction of the cell's smaller side,
        in ``(0, 2]``.  Default 0.5.
    trajectory:
        What the robots drive through their cells on the Robotarium: ``"arcs"``
        (lines and arcs, waypoint tracking: thesis 4.1-4.5) or ``"spline"`` (a
        curvature-continuous cubic B-spline verified inside the cells each move
        holds, followed at the speed its curvature allows: :mod:`rmpp.spline`,
        :mod:`rmpp.curve_tracking`).  Default ``"arcs"``.
    """

    secure_area: float = 0.1
    points_per_cell: int = 5
    tolerance_m: float = 0.03
    replan_period_s: float | None = None
    replan_every_cells: int | None = None
    supervisor: Literal["sync", "async"] = "async"
    api: Literal["v1", "v2"] = "v2"
    seconds_per_cell: float = 1.0
    max_time_s: float = 600.0
    velocity_limit_mps: float | None = None
    position_gain: float | None = None
    update_threshold: float = 0.05
    stall_time_s: float | None = 6.0
    off_cell_time_s: float | None = 5.0
    off_cell_margin: float = 0.5
    trajectory: Literal["arcs", "spline"] = "arcs"
