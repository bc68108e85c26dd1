# ruff: noqa: F403, F405  (star imports, as the Robotarium guide writes scripts)
"""v2 example: 4 robots patrol the corners of a square, each one corner ahead of the next.

Run: ``python -m rps_compat.examples.v2_patrol``.
"""

import numpy as np

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.misc import *

N = 4
corners = np.array([[-0.8, 0.8, 0.8, -0.8], [-0.6, -0.6, 0.6, 0.6]])
initial_conditions = np.array(
    [[-0.8, 0.8, 0.8, -0.8], [-0.6, -0.6, 0.6, 0.6], [0.0, np.pi / 2, np.pi, -np.pi / 2]]
)
r = robotarium.Robotarium(
    number_of_robots=N,
    show_figure=True,
    sim_in_real_time=True,
    initial_conditions=initial_conditions,
)

controller = create_uni_position_controller()
barrier = create_uni_barrier_certificate_with_boundary()
# not "at_position": misc also has a function of that name (the v1 helper)
reached_corner = create_at_position(position_error=0.05)

target = (np.arange(N) + 1) % 4
laps = np.zeros(N, dtype=int)
label = r._axes_handle.text(0, 0, "", ha="center", fontsize=determine_font_size(r, 0.08))

while laps.min() < 1:
    x = r.get_poses()
    goals = corners[:, target]
    done, reached = reached_corner(x[:2], goals)
    target[reached] = (target[reached] + 1) % 4
    laps[reached & (target == (np.arange(N) + 1) % 4)] += 1
    dxu = barrier(controller(x, corners[:, target]), x)
    r.set_velocities(np.arange(N), dxu)
    label.set_text(f"laps: {laps.tolist()}")
    r.step()

r.debug()
