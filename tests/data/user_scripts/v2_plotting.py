"""v2: goal markers and labels on the arena (r._axes_handle), sized in metres; drawn every step."""

import numpy as np

import rps_compat.robotarium as robotarium
from rps_compat.utilities.barrier_certificates import *
from rps_compat.utilities.controllers import *
from rps_compat.utilities.misc import *


def determine_marker_size(robotarium_instance, marker_size_meters):
    # v2 misc has no marker helper: metres -> points along the arena's 3.2 m width
    ax = robotarium_instance._axes_handle
    fig = robotarium_instance._fig
    width_pixels = ax.get_window_extent().width
    return marker_size_meters / 3.2 * width_pixels * 72 / fig.dpi


def main():
    n = 3
    start = np.array([[-1.0, 0.0, 1.0], [-0.5, -0.5, -0.5], [np.pi / 2] * 3])
    r = robotarium.Robotarium(number_of_robots=n, show_figure=True, sim_in_real_time=False,
                              initial_conditions=start)
    goals = np.array([[-1.0, 0.0, 1.0], [0.4, 0.4, 0.4]])
    size = determine_marker_size(r, 0.1)
    font_size = determine_font_size(r, 0.08)
    for i in range(n):
        r._axes_handle.plot(goals[0, i], goals[1, i], "s", markersize=size, fillstyle="none",
                            color=r.robot_colormap()(i), zorder=-2)
        r._axes_handle.text(goals[0, i], goals[1, i] + 0.12, f"goal {i}", fontsize=font_size,
                            ha="center", zorder=-2)
    controller = create_si_position_controller()
    barrier = create_si_barrier_certificate_with_boundary()
    si_to_uni = create_si_to_uni_dynamics()
    for _ in range(250):
        x = r.get_poses()
        dxi = barrier(controller(x[:2], goals), x[:2])
        r.set_velocities(np.arange(n), si_to_uni(dxi, x))
        r.step()
    r._fig.savefig("v2_plotting.png")
    r.debug()


main()
