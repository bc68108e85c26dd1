"""v2: robots swap sides through the middle; unicycle barrier with boundary keeps them apart."""

import numpy as np

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.misc import *

N = 4
angles = np.linspace(0, 2 * np.pi, N, endpoint=False)
start = np.vstack([0.6 * np.cos(angles), 0.6 * np.sin(angles), angles + np.pi])
goals = np.vstack([-start[0], -start[1], start[2]])
r = robotarium.Robotarium(number_of_robots=N, show_figure=False, initial_conditions=start,
                          sim_in_real_time=False)
position_controller = create_uni_position_controller()
uni_barrier_cert = create_uni_barrier_certificate_with_boundary()
closest = []
for t in range(500):
    x = r.get_poses()
    d = np.linalg.norm(x[:2, :, None] - x[:2, None, :], axis=0) + 10 * np.eye(N)
    closest.append(d.min())
    dxu = position_controller(x, goals[:2])
    dxu = uni_barrier_cert(dxu, x)
    r.set_velocities(np.arange(N), dxu)
    r.step()
np.savez("closest_distance.npz", closest=np.array(closest), gyros=r.get_gyros())
r.debug()
