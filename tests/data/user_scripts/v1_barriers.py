"""v1: robots swap sides through the middle; unicycle barrier with boundary keeps them apart."""

import numpy as np

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.misc import *

N = 4
angles = np.linspace(0, 2 * np.pi, N, endpoint=False)
start = np.vstack([0.6 * np.cos(angles), 0.6 * np.sin(angles), angles + np.pi])
goals = np.vstack([-start[0], -start[1], start[2]])
r = robotarium.Robotarium(number_of_robots=N, show_figure=False, initial_conditions=start.copy(),
                          sim_in_real_time=False)
unicycle_position_controller = create_clf_unicycle_position_controller()
uni_barrier_cert = create_unicycle_barrier_certificate_with_boundary()
closest = []
for t in range(500):
    x = r.get_poses()
    d = np.linalg.norm(x[:2, :, None] - x[:2, None, :], axis=0) + 10 * np.eye(N)
    closest.append(d.min())
    dxu = unicycle_position_controller(x, goals[:2])
    dxu = uni_barrier_cert(dxu, x)
    r.set_velocities(np.arange(N), dxu)
    r.step()
np.save("closest_distance", np.array(closest))
r.call_at_scripts_end()
