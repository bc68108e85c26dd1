"""Beyond the thesis: 12 robots, six zones, an LTL mission, dynamic updates.

``(!b U (c & d)) & F(b & e & f) & G(!g)``: reach the north (c) and south (d)
zones before anyone enters the depot (b), then hold the depot, east (e) and
west (f) zones together, and never enter the hazard (g).  The hazard grows (a
buffered CHANGE), the west zone moves and a corridor cell is blocked during
stage 2 (INSTANT CHANGEs).  A Robotarium submission; locally:
``python experiments/large_mission/experiment.py --fast --out out/large_mission``
(or ``make demo``, which runs the same scenario through ``python -m rmpp run``).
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

NAME = "large_mission"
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
