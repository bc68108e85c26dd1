"""v2: distance-based formation on a complete graph, unicycle barrier; no numpy import."""

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.graph import *


def run_formation(iterations=400):
    n = 4
    side = 0.5
    desired = side * np.array([[0, 1, np.sqrt(2), 1], [1, 0, 1, np.sqrt(2)],
                               [np.sqrt(2), 1, 0, 1], [1, np.sqrt(2), 1, 0]])
    start = np.array([[-0.6, -0.2, 0.3, 0.7], [0.1, -0.3, 0.4, -0.1], [0, 1, 2, 3]], dtype=float)
    r = robotarium.Robotarium(number_of_robots=n, show_figure=False, sim_in_real_time=False,
                              initial_conditions=start)
    laplacian = completeGL(n)
    si_to_uni = create_si_to_uni_dynamics(angular_velocity_limit=np.pi / 2)
    barrier = create_uni_barrier_certificate()
    for _ in range(iterations):
        x = r.get_poses()
        dxi = np.zeros((2, n))
        for i in range(n):
            for j in topological_neighbors(laplacian, i):
                e = x[:2, j] - x[:2, i]
                dxi[:, i] += 2.0 * (np.linalg.norm(e) ** 2 - desired[i, j] ** 2) * e
        speeds = np.linalg.norm(dxi, axis=0)
        fast = speeds > 0.12
        dxi[:, fast] *= 0.12 / speeds[fast]
        r.set_velocities(np.arange(n), barrier(si_to_uni(dxi, x), x))
        r.step()
    np.save("formation_final", r.get_poses())
    r.debug()


run_formation()
