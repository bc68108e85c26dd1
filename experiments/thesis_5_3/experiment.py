"""Thesis 5.3: the LTL mission ``F(d & F(c)) & (!d U c) & !(b & c & d)``.

Stage 1 reaches c without entering d; stage 2 reaches d while c stays visited;
never b, c and d at once.  The whole environment (zones and obstacles) is
replaced in the middle of stage 2 (an INSTANT CHANGE) and the robots replan.
A Robotarium submission; locally:
``python experiments/thesis_5_3/experiment.py --fast --out out/thesis_5_3``.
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

NAME = "thesis_5_3"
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
