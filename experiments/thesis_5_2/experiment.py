"""Thesis 5.2: the supervisor holds one robot (red cell) so two crossing robots never collide.

A Robotarium submission: run it as is on the testbed, or locally with
``python experiments/thesis_5_2/experiment.py --fast --out out/thesis_5_2``.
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

NAME = "thesis_5_2"
options = script_options()
scenario = load_scenario("scenario.toml", relative_to=__file__)

r = robotarium.Robotarium(**robotarium_kwargs(scenario, options))
view = make_view(r, scenario, video=options.out / NAME if options.video else None)
result = run_mission(r, scenario, view=view)

waits = result.summary["waits"]
print(f"{NAME}: satisfied={result.satisfied} waits={waits} makespan={result.makespan_s:.1f} s")
r.debug()

view.close(result.final_poses, options.out / f"{NAME}.png")
save_result(result, options.out, NAME)
