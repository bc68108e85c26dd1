"""Beyond the thesis: 10 robots, six zones, an LTL mission, dynamic updates.

``(!b U (c & d)) & F(b & e & f) & G(!g)``: reach the north (c) and south (d)
zones before anyone enters the depot (b), then hold the depot, east (e) and
west (f) zones together, and never enter the hazard (g).  The hazard grows (a
buffered CHANGE), the west zone moves and a corridor cell is blocked during
stage 2 (INSTANT CHANGEs).  A Robotarium submission; locally:
``python experiments/large_mission/experiment.py --fast``
(or ``make demo``, which runs the same scenario through ``python -m rmpp run``).
"""

import rps_compat.robotarium as robotarium
from rmpp.experiment import start_experiment
from rmpp.robotarium_mission import run_mission
from rmpp.scenario import load_scenario
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.transformations import *

NAME = "large_mission"
scenario = load_scenario("scenario.toml", relative_to=__file__)
experiment = start_experiment(NAME, scenario)  # local options (--out, --fast, ...), file names

mission = experiment.prepare()  # planned at t = 0: an infeasible mission exits 1 here, unmoved

Robotarium = experiment.robotarium_class(robotarium.Robotarium)  # staged start
r = Robotarium(**experiment.robotarium_kwargs())
view = experiment.view(r)
result = run_mission(r, scenario, view=view, prepared=mission)

experiment.save(result, view)  # NAME.npz, .csv, _summary.json, _trace.json, .png
r.debug()
