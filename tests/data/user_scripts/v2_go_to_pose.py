"""v2: each robot to a pose with the stateful hybrid pose controller, inside main()."""

import numpy as np

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.misc import *


def main():
    n = 3
    start = np.array([[-0.8, 0.0, 0.8], [-0.4, 0.4, -0.4], [0.0, np.pi / 2, np.pi]])
    targets = np.array([[0.8, 0.0, -0.8], [0.4, -0.4, 0.4], [np.pi / 2, 0.0, -np.pi / 2]])
    r = robotarium.Robotarium(number_of_robots=n, sim_in_real_time=False,
                              initial_conditions=start)
    controller = create_pose_controller_hybrid()
    safety = create_uni_barrier_certificate_with_boundary()
    at_target = create_at_pose()
    x = r.get_poses()
    r.step()
    for _ in range(2000):
        x = r.get_poses()
        done, _ = at_target(x, targets)
        if done:
            break
        dxu = controller(x, targets)
        r.set_velocities(np.arange(n), safety(dxu, x))
        r.step()
    r.debug()


if __name__ == "__main__":
    main()
