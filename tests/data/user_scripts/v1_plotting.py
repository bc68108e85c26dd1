"""v1: goal markers and labels on the arena (r.axes), sized in metres; drawn every step."""

import numpy as np

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.misc import *
from rps_compat.utilities.transformations import *


def main():
    n = 3
    start = np.array([[-1.0, 0.0, 1.0], [-0.5, -0.5, -0.5], [np.pi / 2] * 3])
    r = robotarium.Robotarium(number_of_robots=n, show_figure=True, sim_in_real_time=False,
                              initial_conditions=start)
    goals = np.array([[-1.0, 0.0, 1.0], [0.4, 0.4, 0.4]])
    marker_size = determine_marker_size(r, 0.1)
    font_size = determine_font_size(r, 0.08)
    r.axes.scatter(goals[0], goals[1], s=marker_size, marker="s", facecolors="none",
                   edgecolors="g", linewidth=2, zorder=-2)
    labels = [r.axes.text(goals[0, i], goals[1, i] + 0.12, f"goal {i}", fontsize=font_size,
                          ha="center", zorder=-2) for i in range(n)]
    trail = r.axes.scatter(start[0], start[1], s=marker_size / 4, c="b", zorder=-3)
    controller = create_si_position_controller()
    barrier = create_single_integrator_barrier_certificate_with_boundary()
    si_to_uni = create_si_to_uni_dynamics()
    for _ in range(250):
        x = r.get_poses()
        trail.set_offsets(x[:2].T)
        dxi = barrier(controller(x[:2], goals), x[:2])
        r.set_velocities(np.arange(n), si_to_uni(dxi, x))
        r.step()
    r.figure.savefig("v1_plotting.png")
    assert len(labels) == n
    r.call_at_scripts_end()


main()
