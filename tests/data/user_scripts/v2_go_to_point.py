"""v2: drive to points with the SI position controller behind the boundary barrier."""

import numpy as np

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.misc import *

N = 4
initial_conditions = np.array([[-1.0, -0.4, 0.4, 1.0], [0.3, -0.3, 0.3, -0.3], [0, 0, 0, 0]])
goals = np.array([[1.0, 0.4, -0.4, -1.0], [-0.3, 0.3, -0.3, 0.3]])
r = robotarium.Robotarium(number_of_robots=N, show_figure=False, sim_in_real_time=False,
                          initial_conditions=initial_conditions)

position_controller = create_si_position_controller()
barrier = create_si_barrier_certificate_with_boundary()
si_to_uni = create_si_to_uni_dynamics()
arrived = create_at_position(position_error=0.05)

x = r.get_poses()
r.step()
for _ in range(1500):
    x = r.get_poses()
    done, _ = arrived(x, goals)
    if done:
        break
    dxi = barrier(position_controller(x[:2, :], goals), x[:2, :])
    r.set_velocities(np.arange(N), si_to_uni(dxi, x))
    r.step()

np.save("go_to_point_final", x[:2, :])
r.debug()
