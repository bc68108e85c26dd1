"""v1: ring consensus with the projection mapping; no numpy import (np from a star import)."""

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.graph import *
from rps_compat.utilities.misc import *
from rps_compat.utilities.transformations import *

N = 5
initial_conditions = generate_initial_conditions(N, spacing=0.4, width=2.6, height=1.6)
r = robotarium.Robotarium(number_of_robots=N, show_figure=False, initial_conditions=initial_conditions,
                          sim_in_real_time=False)
L = cycle_GL(N)
si_to_uni_dyn, uni_to_si_states = create_si_to_uni_mapping()
si_barrier_cert = create_single_integrator_barrier_certificate()

log = np.zeros((300, 2, N))
for t in range(300):
    x = r.get_poses()
    x_si = uni_to_si_states(x)
    log[t] = x_si
    dxi = np.zeros((2, N))
    for i in range(N):
        for j in topological_neighbors(L, i):
            dxi[:, i] += x_si[:, j] - x_si[:, i]
    dxi = si_barrier_cert(dxi, x_si)
    r.set_velocities(np.arange(N), si_to_uni_dyn(dxi, x))
    r.step()

np.save("consensus_log", log)
r.call_at_scripts_end()
