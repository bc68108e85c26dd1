"""Thesis 5.4: tracking error and speed of one robot for several tolerances E_limit.

The robot drives a rectangular cell loop with 4 corners (arcs in the corner
cells), once per tolerance, with the same points per cell.  The data (time,
position error to the planned curve, speed, per run) go to ``thesis_5_4.npz``
and the figure of the thesis to ``thesis_5_4.png``.  A Robotarium submission;
locally: ``python experiments/thesis_5_4/experiment.py --fast --out out/thesis_5_4``.
"""

import numpy as np

import rps_compat.robotarium as robotarium
from rmpp.datalog import save_summary
from rmpp.metrics import follow_path, plot_tracking, rectangle_path
from rmpp.robotarium_mission import (
    arena_of,
    report_counts,
    robotarium_kwargs,
    script_options,
    tracking_params,
)
from rmpp.scenario import load_scenario
from rmpp.tracking import RobotariumSession
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.transformations import *

NAME = "thesis_5_4"
TOLERANCES_M = (0.02, 0.04, 0.06, 0.08)

options = script_options()
scenario = load_scenario("scenario.toml", relative_to=__file__)
arena = arena_of(scenario)
x0, y0 = scenario.robots[0]
loop = rectangle_path(x0, y0, arena.width - 1 - x0, arena.height - 1 - y0)

r = robotarium.Robotarium(**robotarium_kwargs(scenario, options))
session = RobotariumSession(r)
runs = []
for tol in TOLERANCES_M:
    run = follow_path(
        session,
        arena,
        loop,
        points_per_cell=scenario.execution.points_per_cell,
        params=tracking_params(scenario, tolerance=tol),
        label=f"E_limit = {tol * 100:.0f} cm",
    )
    runs.append(run)
    print(NAME, run.summary())
r.debug()

options.out.mkdir(parents=True, exist_ok=True)
ppc = scenario.execution.points_per_cell
plot_tracking(runs, f"rectangular loop, {ppc} points per cell", options.out / f"{NAME}.png")
np.savez(
    options.out / f"{NAME}.npz",
    tolerances_m=np.array(TOLERANCES_M),
    **{f"t_{k}": run.t for k, run in enumerate(runs)},
    **{f"error_{k}": run.error for k, run in enumerate(runs)},
    **{f"speed_{k}": run.speed for k, run in enumerate(runs)},
    **{f"positions_{k}": run.positions for k, run in enumerate(runs)},
    curve=runs[0].curve,
)
save_summary(
    {"experiment": NAME, "runs": [run.summary() for run in runs], "report": report_counts(r)},
    options.out / f"{NAME}_summary.json",
)
