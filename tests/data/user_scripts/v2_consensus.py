"""v2: ring consensus on the projected points; the log saved under a unique file name."""

import numpy as np

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.graph import *
from rps_compat.utilities.misc import *
from rps_compat.utilities.transformations import *

N = 5
r = robotarium.Robotarium(number_of_robots=N, show_figure=False, sim_in_real_time=False,
                          initial_conditions=generate_random_poses(N, spacing=0.4, width=2.6,
                                                                   height=1.5))
L = cycleGL(N)
si_to_uni_dyn, uni_to_si_states = create_si_to_uni_mapping()
si_barrier_cert = create_si_barrier_certificate()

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

np.save(unique_filename("consensus_log"), log)
r.debug()
