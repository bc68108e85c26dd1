"""A tiny Robotarium submission: robot 0 drives to the zone-b cell, robot 1 holds.

Written exactly as an upload: ``rps_compat`` imports (the packager rewrites
them to ``rps``), the scenario loaded by file name (the bundle embeds it), the
end-of-script call of v2 (the packager renames it for v1), data saved to the
working directory.
"""

from __future__ import annotations

# ruff: noqa: F403, F405  (the Robotarium guide's star-import style, kept on purpose)
import numpy as np

import rps_compat.robotarium as robotarium
import rps_compat.utilities.barrier_certificates as barriers
from rmpp.arena import Arena
from rmpp.scenario import load_scenario
from rps_compat.utilities.controllers import create_si_position_controller
from rps_compat.utilities.transformations import *

scenario = load_scenario("scenario.toml", relative_to=__file__)
env = scenario.environment
arena = Arena(env.width, env.height, scenario.execution.secure_area)
n = scenario.n_robots

starts = arena.cell_centers(scenario.robots)
initial = np.vstack([starts, np.zeros((1, n))])
ys, xs = np.nonzero(env.zone_prob[:, :, 0] > 0)
goal_cell = (int(xs[0]), int(ys[0]))
goals = starts.copy()
goals[:, 0] = arena.cell_center(goal_cell)

r = robotarium.Robotarium(
    number_of_robots=n, show_figure=False, sim_in_real_time=True, initial_conditions=initial
)
controller = create_si_position_controller(velocity_magnitude_limit=0.1)
si_to_uni = create_si_to_uni_dynamics(angular_velocity_limit=np.pi / 2)
if hasattr(barriers, "create_uni_barrier_certificate_with_boundary"):
    barrier = barriers.create_uni_barrier_certificate_with_boundary()
else:  # v1 name
    barrier = barriers.create_unicycle_barrier_certificate_with_boundary()

trace = []
for _ in range(1500):
    x = r.get_poses()
    trace.append(x.copy())
    if np.linalg.norm(x[:2, 0] - goals[:, 0]) < 0.03:
        break
    dxu = si_to_uni(controller(x[:2, :], goals), x)
    r.set_velocities(np.arange(n), barrier(dxu, x))
    r.step()

x0, y0, w, h = arena.cell_rect(goal_cell)
final = trace[-1][:2, 0]
inside = x0 <= final[0] <= x0 + w and y0 <= final[1] <= y0 + h
np.savez("tiny_data.npz", poses=np.stack(trace), goal_cell=np.array(goal_cell))
print(f"rmpp mission verdict: {'satisfied' if inside else 'not satisfied'}")
r.debug()
