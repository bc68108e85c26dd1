"""v1: each robot to a pose with the hybrid pose controller; positional constructor, main()."""

import numpy as np

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.misc import *


def main():
    n = 3
    start = np.array([[-0.8, 0.0, 0.8], [-0.4, 0.4, -0.4], [0.0, np.pi / 2, np.pi]])
    targets = np.array([[0.8, 0.0, -0.8], [0.4, -0.4, 0.4], [np.pi / 2, 0.0, -np.pi / 2]])
    r = robotarium.Robotarium(n, False, False, start)
    controller = create_hybrid_unicycle_pose_controller()
    safety = create_unicycle_barrier_certificate_with_boundary()
    x = r.get_poses()
    r.step()
    for _ in range(2000):
        x = r.get_poses()
        if len(at_pose(x, targets)[0]) == n:
            break
        dxu = safety(controller(x, targets), x)
        r.set_velocities(np.arange(n), dxu)
        r.step()
    r.call_at_scripts_end()


if __name__ == "__main__":
    main()
