"""Thesis 5.4: tracking error and speed of one robot for several tolerances E_limit.

The robot drives a rectangular cell loop with 4 corners (arcs in the corner
cells), once per tolerance, with the same points per cell.  The data (time,
position error to the planned curve, speed, per run) go to ``thesis_5_4.npz``
and the figure of the thesis to ``thesis_5_4.png``.  A Robotarium submission;
locally: ``python experiments/thesis_5_4/experiment.py --fast --out out/thesis_5_4``.
"""

import rps_compat.robotarium as robotarium
from rmpp.experiment import start_experiment
from rmpp.metrics import follow_path, rectangle_loop
from rmpp.robotarium_setup import arena_of, tracking_params
from rmpp.scenario import load_scenario
from rmpp.tracking import RobotariumSession
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.transformations import *

NAME = "thesis_5_4"
TOLERANCES_M = (0.02, 0.04, 0.06, 0.08)

scenario = load_scenario("scenario.toml", relative_to=__file__)
experiment = start_experiment(NAME, scenario)  # local options (--out, --fast, ...), file names
arena = arena_of(scenario)
loop = rectangle_loop(arena, scenario.robots[0])  # 4 corners, centred on the grid

Robotarium = experiment.robotarium_class(robotarium.Robotarium)  # staged start
r = Robotarium(**experiment.robotarium_kwargs())
session = RobotariumSession(r)
runs = [
    follow_path(
        session,
        arena,
        loop,
        points_per_cell=scenario.execution.points_per_cell,
        params=tracking_params(scenario, tolerance=tol),
        trajectory=scenario.execution.trajectory,
        label=f"E_limit = {tol * 100:.0f} cm",
    )
    for tol in TOLERANCES_M
]

# Verdict per lap: completed, every checkpoint and corner within E_limit, no cell off the loop.
experiment.save_tracking(
    runs,
    r,
    title=f"rectangular loop, {scenario.execution.points_per_cell} points per cell",
    varied="tolerances_m",
    values=TOLERANCES_M,
)
r.debug()
