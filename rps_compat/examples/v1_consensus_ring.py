# ruff: noqa: F403, F405  (star imports, as the Robotarium guide writes scripts)
"""v1 example: ring consensus of 8 robots with the SI boundary barrier.

Run: ``python -m rps_compat.examples.v1_consensus_ring``.
"""

import numpy as np

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.graph import *
from rps_compat.utilities.misc import *
from rps_compat.utilities.transformations import *

N = 8
r = robotarium.Robotarium(N, True, True, generate_initial_conditions(N, spacing=0.4))

L = cycle_GL(N)
si_barrier_cert = create_single_integrator_barrier_certificate_with_boundary()
si_to_uni_dyn, uni_to_si_states = create_si_to_uni_mapping()

edges = []
for i in range(N):
    j = (i + 1) % N
    (line,) = r.axes.plot([0, 0], [0, 0], "k-", linewidth=1, zorder=-1)
    edges.append((i, j, line))

for _ in range(500):
    x = r.get_poses()
    x_si = uni_to_si_states(x)
    dxi = np.zeros((2, N))
    for i in range(N):
        for j in topological_neighbors(L, i):
            dxi[:, i] += x_si[:, j] - x_si[:, i]
    norms = np.linalg.norm(dxi, axis=0)
    scale = np.minimum(1.0, 0.15 / np.maximum(norms, 1e-9))
    dxi = dxi * scale
    dxi = si_barrier_cert(dxi, x_si)
    dxu = si_to_uni_dyn(dxi, x)
    for i, j, line in edges:
        line.set_data([x_si[0, i], x_si[0, j]], [x_si[1, i], x_si[1, j]])
    r.set_velocities(np.arange(N), dxu)
    r.step()

r.call_at_scripts_end()
