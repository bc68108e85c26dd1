"""Thesis 5.6: the full system on ``G(c) & d & X(b)`` with 2 robots.

Stage 1 ends with one robot in c and one in d, stage 2 with robots in c and b,
and c stays occupied all along.  Obstacles and zones are updated progressively
(a buffered CHANGE, then INSTANT CHANGEs in stage 2) and the robots replan.
A Robotarium submission; locally:
``python experiments/thesis_5_6/experiment.py --fast --out out/thesis_5_6``.
"""

import rps_compat.robotarium as robotarium
from rmpp.robotarium_mission import (
    make_view,
    robotarium_kwargs,
    run_mission,
    save_result,
    script_options,
)
from rmpp.scenario import load_scenario
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.transformations import *

NAME = "thesis_5_6"
options = script_options()
scenario = load_scenario("scenario.toml", relative_to=__file__)

r = robotarium.Robotarium(**robotarium_kwargs(scenario, options))
view = make_view(r, scenario, video=options.out / NAME if options.video else None)
result = run_mission(r, scenario, view=view)

stages = [s["observation"] for s in result.summary["stages"]]
print(f"{NAME}: satisfied={result.satisfied} stages={stages} makespan={result.makespan_s:.1f} s")
r.debug()

view.close(result.final_poses, options.out / f"{NAME}.png")
save_result(result, options.out, NAME)
