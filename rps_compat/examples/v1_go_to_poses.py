# ruff: noqa: F403, F405  (star imports, as the Robotarium guide writes scripts)
"""v1 example: drive 6 robots to goal poses with the hybrid controller behind a barrier.

Run: ``python -m rps_compat.examples.v1_go_to_poses``.
"""

import numpy as np

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.misc import *
from rps_compat.utilities.transformations import *

N = 6
initial_conditions = np.array(
    [[-1.0, -0.5, 0.0, 0.5, 1.0, 0.0], [0.5, -0.5, 0.5, -0.5, 0.5, -0.1], [0.0] * 6]
)
# Positional arguments: the v1 constructor.
r = robotarium.Robotarium(N, True, True, initial_conditions)

goal_points = np.array(
    [[1.0, 0.5, 0.0, -0.5, -1.0, 0.0], [-0.5, 0.5, -0.5, 0.5, -0.5, 0.4], [np.pi / 2] * 6]
)

unicycle_pose_controller = create_hybrid_unicycle_pose_controller()
uni_barrier_cert = create_unicycle_barrier_certificate()

# Mark the goals on the projected floor image.
marker_size = determine_marker_size(r, 0.1)
r.axes.scatter(
    goal_points[0],
    goal_points[1],
    s=marker_size,
    marker="s",
    facecolors="none",
    edgecolors="k",
    zorder=-2,
)

x = r.get_poses()
r.step()
steps = 0
while np.size(at_pose(x, goal_points)) != N and steps < 3000:
    x = r.get_poses()
    dxu = unicycle_pose_controller(x, goal_points)
    dxu = uni_barrier_cert(dxu, x)
    r.set_velocities(np.arange(N), dxu)
    r.step()
    steps += 1

r.call_at_scripts_end()
