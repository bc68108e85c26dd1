"""Thesis 5.5: tracking error and speed of one robot for several points-per-cell values.

The robot drives a rectangular cell loop with 4 corners (arcs in the corner
cells), once per points-per-cell value, with the same tolerance.  The data (time,
position error to the planned curve, speed, per run) go to ``thesis_5_5.npz``
and the figure of the thesis to ``thesis_5_5.png``.  A Robotarium submission;
locally: ``python experiments/thesis_5_5/experiment.py --fast --out out/thesis_5_5``.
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

NAME = "thesis_5_5"
POINTS_PER_CELL = (2, 4, 8, 12)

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
        points_per_cell=ppc,
        params=tracking_params(scenario),
        trajectory=scenario.execution.trajectory,
        label=f"{ppc} points per cell",
    )
    for ppc in POINTS_PER_CELL
]

# Verdict per lap: completed, every checkpoint and corner within E_limit, no cell off the loop.
experiment.save_tracking(
    runs,
    r,
    title=f"rectangular loop, E_limit = {scenario.execution.tolerance_m * 100:.0f} cm",
    varied="points_per_cell",
    values=POINTS_PER_CELL,
)
r.debug()
