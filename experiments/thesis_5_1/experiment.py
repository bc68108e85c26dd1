"""Thesis 5.1: one map, 2 robots, zones b (green) and c (blue), several Boolean goals.

The goals run one after the other on the same robots, each planned from where
the previous one left them.  A Robotarium submission; locally:
``python experiments/thesis_5_1/experiment.py --fast --out out/thesis_5_1``.
"""

import rps_compat.robotarium as robotarium
from rmpp.datalog import save_summary
from rmpp.robotarium_mission import (
    make_view,
    next_scenario,
    robotarium_kwargs,
    run_mission,
    save_result,
    script_options,
)
from rmpp.scenario import Mission, load_scenario
from rmpp.tracking import RobotariumSession
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.transformations import *

NAME = "thesis_5_1"
GOALS = ("b & c", "b & !c", "!b & c", "b | c", "!b & !c")

options = script_options()
scenario = load_scenario("scenario.toml", relative_to=__file__)

r = robotarium.Robotarium(**robotarium_kwargs(scenario, options))
session = RobotariumSession(r)
view = make_view(r, scenario, video=options.out / NAME if options.video else None)
results = []
for k, goal in enumerate(GOALS):
    mission_scenario = next_scenario(scenario, session, mission=Mission("boolean", goal))
    result = run_mission(session, mission_scenario, view=view)
    results.append(result)
    print(f"{NAME} goal {goal!r}: satisfied={result.satisfied} makespan={result.makespan_s:.1f} s")
    save_result(result, options.out, f"{NAME}_goal{k + 1}")
r.debug()

view.close(session.poses, options.out / f"{NAME}.png")
save_summary(
    {"experiment": NAME, "goals": [res.summary for res in results]},
    options.out / f"{NAME}_summary.json",
)
