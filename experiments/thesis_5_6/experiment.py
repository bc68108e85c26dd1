"""Thesis 5.6: the full system on ``G(c) & d & X(b)`` with 2 robots.

Stage 1 ends with one robot in c and one in d, stage 2 with robots in c and b,
and c stays occupied all along.  Obstacles and zones are updated progressively
(a buffered CHANGE, then INSTANT CHANGEs in stage 2) and each update changes robot
0's route (see the comment in ``scenario.toml`` and ``experiments/README.md``).
A Robotarium submission; locally:
``python experiments/thesis_5_6/experiment.py --fast``.
"""

import rps_compat.robotarium as robotarium
from rmpp.experiment import start_experiment
from rmpp.robotarium_mission import run_mission
from rmpp.scenario import load_scenario
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.transformations import *

NAME = "thesis_5_6"
scenario = load_scenario("scenario.toml", relative_to=__file__)
experiment = start_experiment(NAME, scenario)  # local options (--out, --fast, ...), file names

mission = experiment.prepare()  # planned at t = 0: an infeasible mission exits 1 here, unmoved

Robotarium = experiment.robotarium_class(robotarium.Robotarium)  # staged start
r = Robotarium(**experiment.robotarium_kwargs())
view = experiment.view(r)
result = run_mission(r, scenario, view=view, prepared=mission)

experiment.save(result, view)  # NAME.npz, .csv, _summary.json, _trace.json, .png
r.debug()
