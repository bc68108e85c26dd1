"""v2 example: a robot drives forward until its front distance sensor sees a wall.

Run: ``python -m rps_compat.examples.v2_distance_sensor_stop``.
"""

import numpy as np

import rps_compat.robotarium as robotarium

wall = np.array([[[0.9, -0.8], [0.9, 0.8]]])  # one segment, M x 2 x 2
r = robotarium.Robotarium(
    number_of_robots=1,
    show_figure=True,
    sim_in_real_time=True,
    initial_conditions=np.array([[-0.8], [0.0], [0.0]]),
    use_distance_sensors=True,
    obstacles=wall,
    show_distance_rays=True,
)

FRONT = 3
stop_distance = 0.25
readings = []
for t in range(600):  # noqa: B007 (t is reported after the loop)
    x = r.get_poses()
    d = r.get_distances()
    front = d[FRONT, 0]
    readings.append(front)
    # -1 means "nothing seen"; a short valid reading means the wall is close.
    near = 0 <= front < stop_distance
    r.set_velocities(np.arange(1), np.array([[0.0 if near else 0.12], [0.0]]))
    r.step()
    if near:
        break

enc = r.get_encoders()
print(f"stopped at x = {x[0, 0]:.3f} m after {t} steps; encoders {enc[:, 0]}")
r.debug()
