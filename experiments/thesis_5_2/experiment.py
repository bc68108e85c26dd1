"""Thesis 5.2: the supervisor holds one robot (red cell) so two crossing robots never collide.

A Robotarium submission: run it as is on the testbed, or locally with
``python experiments/thesis_5_2/experiment.py --fast``.
"""

import rps_compat.robotarium as robotarium
from rmpp.experiment import start_experiment
from rmpp.robotarium_mission import run_mission
from rmpp.scenario import load_scenario
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.transformations import *

NAME = "thesis_5_2"
scenario = load_scenario("scenario.toml", relative_to=__file__)
experiment = start_experiment(NAME, scenario)  # local options (--out, --fast, ...), file names

mission = experiment.prepare()  # planned at t = 0: an infeasible mission exits 1 here, unmoved

Robotarium = experiment.robotarium_class(robotarium.Robotarium)  # staged start
r = Robotarium(**experiment.robotarium_kwargs())
view = experiment.view(r)
result = run_mission(r, scenario, view=view, prepared=mission)

experiment.save(result, view)  # NAME.npz, .csv, _summary.json, _trace.json, .png
r.debug()
