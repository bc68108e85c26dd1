"""v1: drive to points with the SI position controller behind the boundary barrier."""

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.misc import *
from rps_compat.utilities.transformations import *

N = 4
initial_conditions = np.array([[-1.0, -0.4, 0.4, 1.0], [0.3, -0.3, 0.3, -0.3], [0, 0, 0, 0]])
goals = np.array([[1.0, 0.4, -0.4, -1.0], [-0.3, 0.3, -0.3, 0.3]])
r = robotarium.Robotarium(number_of_robots=N, show_figure=False, sim_in_real_time=False,
                          initial_conditions=initial_conditions)

position_controller = create_si_position_controller()
barrier = create_single_integrator_barrier_certificate_with_boundary()
si_to_uni = create_si_to_uni_dynamics()

x = r.get_poses()
r.step()
steps = 0
while np.size(at_position(x[:2, :], goals, position_error=0.05)) != N and steps < 1500:
    x = r.get_poses()
    dxi = position_controller(x[:2, :], goals)
    dxi = barrier(dxi, x[:2, :])
    r.set_velocities(np.arange(N), si_to_uni(dxi, x))
    r.step()
    steps += 1

np.save("go_to_point_final", x[:2, :])
r.call_at_scripts_end()
