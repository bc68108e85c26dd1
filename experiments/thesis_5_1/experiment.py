"""Thesis 5.1: one map, 2 robots, zones b (green) and c (blue), several Boolean goals.

The goals run one after the other on the same robots, each planned from where
the previous one left them; the figure after each goal is written as
``thesis_5_1_goal<k>.png`` (its paths and final positions), as the thesis shows
the trajectories of each goal.  A Robotarium submission; locally:
``python experiments/thesis_5_1/experiment.py --fast --out out/thesis_5_1``.
"""

import dataclasses

import rps_compat.robotarium as robotarium
from rmpp.experiment import start_experiment
from rmpp.robotarium_mission import run_mission
from rmpp.robotarium_setup import next_scenario
from rmpp.scenario import Mission, load_scenario
from rmpp.tracking import RobotariumSession
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.transformations import *

NAME = "thesis_5_1"
GOALS = ("b & c", "b & !c", "!b & c", "b | c", "!b & !c")

scenario = load_scenario("scenario.toml", relative_to=__file__)
experiment = start_experiment(NAME, scenario)  # local options (--out, --fast, ...), file names

# The first goal is planned at t = 0: if it is infeasible the script exits 1 here, unmoved.
first = dataclasses.replace(scenario, mission=Mission("boolean", GOALS[0]))
mission = experiment.prepare(first)

Robotarium = experiment.robotarium_class(robotarium.Robotarium)  # staged start
r = Robotarium(**experiment.robotarium_kwargs())
session = RobotariumSession(r)
view = experiment.view(r)
results = []
for goal in GOALS:
    if results:  # each later goal starts from the cells where the previous one left them
        mission_scenario = next_scenario(scenario, session, mission=Mission("boolean", goal))
        results.append(run_mission(session, mission_scenario, view=view))
    else:
        results.append(run_mission(session, first, view=view, prepared=mission))
    # The figure after each goal shows that goal's paths: NAME_goal<k>.png.
    experiment.save_figure(view, f"_goal{len(results)}.png", results[-1])

experiment.save(results, view)  # NAME_goal<k>.* per goal, NAME_summary.json, NAME.png
r.debug()
