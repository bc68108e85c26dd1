"""v1: a leader tours waypoints, a chain of followers keeps its distance; positional constructor."""

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.graph import *
from rps_compat.utilities.misc import *
from rps_compat.utilities.transformations import *

N = 4
ic = np.array([[0.6, 0.1, -0.4, -0.9], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
r = robotarium.Robotarium(N, False, False, ic)

waypoints = np.array([[0.8, 0.8, -0.8, -0.8], [0.5, -0.5, -0.5, 0.5]])
leader = create_si_position_controller(velocity_magnitude_limit=0.1)
barrier = create_single_integrator_barrier_certificate_with_boundary()
si_to_uni = create_si_to_uni_dynamics_with_backwards_motion()
gap = 0.35
state = 0
spacing = []
for t in range(500):
    x = r.get_poses()
    xi = x[:2, :]
    dxi = np.zeros((2, N))
    for i in range(1, N):
        e = xi[:, i - 1] - xi[:, i]
        dxi[:, i] = (np.linalg.norm(e) ** 2 - gap ** 2) * e * 4
    dxi[:, [0]] = leader(xi[:, [0]], waypoints[:, [state]])
    if np.linalg.norm(xi[:, 0] - waypoints[:, state]) < 0.05:
        state = (state + 1) % waypoints.shape[1]
    norms = np.linalg.norm(dxi, axis=0)
    dxi[:, norms > 0.15] *= 0.15 / norms[norms > 0.15]
    dxi = barrier(dxi, xi)
    spacing.append(np.linalg.norm(np.diff(xi, axis=1), axis=0))
    r.set_velocities(np.arange(N), si_to_uni(dxi, x))
    r.step()

np.savetxt("leader_follower_spacing.txt", np.array(spacing), delimiter=",")
r.call_at_scripts_end()
