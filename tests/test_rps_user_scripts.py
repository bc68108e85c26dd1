"""Scripts written for the official ``rps`` simulator run unchanged on ``rps_compat``.

Each script below is written as a Robotarium user writes one (star imports from
``rps.utilities``, the guide's loop shape, the end-of-script report), in the
style of its generation. The only change applied is the one the submission tool
reverses: ``rps`` -> ``rps_compat`` in the imports.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest

import rps_compat
import rps_compat.robotarium as robotarium_module
from rps_compat import api, diagnostics

V1_LEADER_FOLLOWER = """
import rps.robotarium as robotarium
from rps.utilities.transformations import *
from rps.utilities.barrier_certificates import *
from rps.utilities.misc import *
from rps.utilities.controllers import *
from rps.utilities.graph import *
import numpy as np

N = 4
iterations = 600
initial_conditions = np.array([[0, 0.5, 0.3, -0.1], [0.5, 0.5, 0.2, 0], [0, 0, 0, 0]])
r = robotarium.Robotarium(number_of_robots=N, show_figure=True,
                          initial_conditions=initial_conditions, sim_in_real_time=True)

L = completeGL(N - 1)
L = np.block([[np.zeros((1, N))], [np.zeros((N - 1, 1)), L]])
L[1, 0] = -1
L[1, 1] += 1
desired_distance = 0.3
waypoints = np.array([[-1, -1, 1, 1], [0.8, -0.8, -0.8, 0.8]])
state = 0
leader_controller = create_si_position_controller(velocity_magnitude_limit=0.1)
si_barrier_cert = create_single_integrator_barrier_certificate_with_boundary()
si_to_uni_dyn = create_si_to_uni_dynamics(angular_velocity_limit=np.pi / 2)
distances = np.zeros((iterations, N))

for t in range(iterations):
    x = r.get_poses()
    xi = x[:2, :]
    dxi = np.zeros((2, N))
    for i in range(1, N):
        for j in topological_neighbors(L, i):
            error = xi[:, j] - xi[:, i]
            dxi[:, i] += (np.linalg.norm(error) ** 2 - desired_distance ** 2) * error
    waypoint = waypoints[:, state].reshape((2, 1))
    dxi[:, [0]] = leader_controller(x[:2, [0]], waypoint)
    if np.linalg.norm(x[:2, [0]] - waypoint) < 0.05:
        state = (state + 1) % 4
    norms = np.linalg.norm(dxi, 2, 0)
    idxs = np.where(norms > 0.15)
    dxi[:, idxs] *= 0.15 / norms[idxs]
    dxi = si_barrier_cert(dxi, xi)
    dxu = si_to_uni_dyn(dxi, x)
    distances[t] = np.linalg.norm(xi - xi[:, [0]], axis=0)
    r.set_velocities(np.arange(N), dxu)
    r.step()

np.save("distances", distances)
np.savetxt("distances.txt", distances, delimiter=",")
r.call_at_scripts_end()
"""

V1_GO_TO_POINT_PLOTTING = """
import rps.robotarium as robotarium
from rps.utilities.transformations import *
from rps.utilities.barrier_certificates import *
from rps.utilities.misc import *
from rps.utilities.controllers import *
import numpy as np

N = 5
initial_conditions = generate_initial_conditions(N)
r = robotarium.Robotarium(N, True, True, initial_conditions)
goal_points = generate_initial_conditions(N)

single_integrator_position_controller = create_si_position_controller()
si_barrier_cert = create_single_integrator_barrier_certificate_with_boundary()
_, uni_to_si_states = create_si_to_uni_mapping()
si_to_uni_dyn = create_si_to_uni_dynamics_with_backwards_motion()

font_size = determine_font_size(r, 0.1)
marker_size = determine_marker_size(r, 0.15)
captions = [r.axes.text(goal_points[0, i], goal_points[1, i], str(i), fontsize=font_size,
                        color="k", ha="center", va="center", zorder=-2) for i in range(N)]
robot_markers = [r.axes.scatter(0, 0, s=marker_size, marker="o", facecolors="none",
                                edgecolors="b", linewidth=3) for _ in range(N)]

x = r.get_poses()
x_si = uni_to_si_states(x)
r.step()
k = 0
while np.size(at_pose(np.vstack((x_si, x[2, :])), goal_points, rotation_error=100)) != N:
    x = r.get_poses()
    x_si = uni_to_si_states(x)
    for i in range(N):
        robot_markers[i].set_offsets(x_si[:, i].T)
    dxi = single_integrator_position_controller(x_si, goal_points[:2, :])
    dxi = si_barrier_cert(dxi, x_si)
    dxu = si_to_uni_dyn(dxi, x)
    r.set_velocities(np.arange(N), dxu)
    r.step()
    k += 1
    assert k < 3000, "did not converge"

r.call_at_scripts_end()
"""

V2_FORMATION_WITH_SENSORS = """
import rps.robotarium as robotarium
from rps.utilities.transformations import *
from rps.utilities.barrier_certificates import *
from rps.utilities.misc import *
from rps.utilities.controllers import *
from rps.utilities.graph import *
import numpy as np

N = 5
r = robotarium.Robotarium(number_of_robots=N, show_figure=False, sim_in_real_time=True)

L = cycleGL(N)
d = 0.5
weights = d * np.ones((N, N))
si_barrier_cert = create_si_barrier_certificate_with_boundary()
si_to_uni_dyn = create_si_to_uni_dynamics(linear_velocity_gain=0.5,
                                          angular_velocity_limit=np.pi / 2)
gyros, encoders = [], []
for t in range(400):
    x = r.get_poses()
    dxi = np.zeros((2, N))
    for i in range(N):
        for j in topological_neighbors(L, i):
            error = x[:2, [j]] - x[:2, [i]]
            dxi[:, [i]] += 2 * (np.linalg.norm(error) ** 2 - weights[i, j] ** 2) * error
    norms = np.linalg.norm(dxi, axis=0)
    dxi[:, norms > 0.15] *= 0.15 / norms[norms > 0.15]
    dxi = si_barrier_cert(dxi, x)
    dxu = si_to_uni_dyn(dxi, x)
    r.set_velocities(np.arange(N), dxu)
    r.step()
    gyros.append(r.get_gyros())
    encoders.append(r.get_encoders())

np.savez("sensor_log.npz", gyros=np.array(gyros), encoders=np.array(encoders))
np.save(unique_filename("poses")[:-4], r.get_poses())
r.debug()
"""

V2_POSE_CLF_PLOTTING = """
import rps.robotarium as robotarium
from rps.utilities.barrier_certificates import *
from rps.utilities.misc import *
from rps.utilities.controllers import *
import numpy as np

N = 3
initial_conditions = np.array([[-1.0, 0.0, 1.0], [-0.5, 0.5, -0.5], [0.0, 0.0, 0.0]])
r = robotarium.Robotarium(number_of_robots=N, show_figure=True, sim_in_real_time=True,
                          initial_conditions=initial_conditions, skip_initialization=True)
goals = np.array([[1.0, 0.0, -1.0], [0.5, -0.5, 0.5], [np.pi / 2, -np.pi / 2, np.pi]])
controller = create_pose_controller_clf()
barrier = create_uni_barrier_certificate_with_boundary()
at_pose = create_at_pose()
for i in range(N):
    r._axes_handle.plot(goals[0, i], goals[1, i], "s", markersize=12,
                        color=r.robot_colormap()(i))
text = r._axes_handle.text(-1.5, 0.9, "", fontsize=determine_font_size(r, 0.05))

x = r.get_poses()
r.step()
it = 0
done = False
while not done:
    x = r.get_poses()
    done, _ = at_pose(x, goals)
    dxu = barrier(controller(x, goals), x)
    r.set_velocities(np.arange(N), dxu)
    text.set_text("iteration {}".format(it))
    r.step()
    it += 1
    assert it < 3000, "did not converge"
r.debug()
"""

SCRIPTS = {
    "v1_leader_follower": V1_LEADER_FOLLOWER,
    "v1_go_to_point_plotting": V1_GO_TO_POINT_PLOTTING,
    "v2_formation_with_sensors": V2_FORMATION_WITH_SENSORS,
    "v2_pose_clf_plotting": V2_POSE_CLF_PLOTTING,
}


def to_rps_compat(source: str) -> str:
    """The one rewrite a script needs: its ``rps`` imports point at ``rps_compat``."""
    source = re.sub(r"^(\s*)import rps\.", r"\1import rps_compat.", source, flags=re.M)
    return re.sub(r"^(\s*)from rps\.", r"\1from rps_compat.", source, flags=re.M)


@pytest.fixture(autouse=True)
def _clean(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(
        robotarium_module, "_wait_for_real_time", lambda prev, dt: time.perf_counter()
    )
    api.set_generation(None)
    yield
    api.set_generation(None)
    diagnostics.reset()


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_user_script_runs_unchanged(name, monkeypatch, capsys, tmp_path):
    source = SCRIPTS[name]
    # No RPS_COMPAT_API: the generation comes from the script (exec'd from a string, so
    # from its code objects), also for v1_leader_follower's keyword-only constructor.
    monkeypatch.delenv("RPS_COMPAT_API", raising=False)
    rps_compat.seed(7)
    code = compile(to_rps_compat(source), f"<{name}>", "exec")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        exec(code, {"__name__": "__main__"})
    out = capsys.readouterr().out
    if name.startswith("v1"):
        assert "##### DEBUG OUTPUT #####" in out and "Initializing" not in out
        assert "collided" not in out and "outside the boundaries" not in out
    else:
        assert "Your simulation took approximately" in out and "will NOT run" not in out
    if name == "v1_leader_follower":
        assert np.load(tmp_path / "distances.npy").shape == (600, 4)
        assert np.loadtxt(tmp_path / "distances.txt", delimiter=",").shape == (600, 4)
    if name == "v2_formation_with_sensors":
        log = np.load(tmp_path / "sensor_log.npz")
        assert log["gyros"].shape == (400, 3, 5) and log["encoders"].dtype == np.int32


def test_rewrite_only_touches_rps_imports():
    src = "import rps.robotarium as robotarium\nfrom rps.utilities.misc import *\nx = 'rps.'\n"
    assert to_rps_compat(src) == (
        "import rps_compat.robotarium as robotarium\nfrom rps_compat.utilities.misc import *\n"
        "x = 'rps.'\n"
    )


def test_user_script_as_a_separate_process(tmp_path):
    """A v2 script run by the interpreter, headless, as a user would run it."""
    script = tmp_path / "experiment.py"
    script.write_text(
        to_rps_compat(
            V2_FORMATION_WITH_SENSORS.replace("sim_in_real_time=True", "sim_in_real_time=False")
        )
    )
    env = dict(os.environ, MPLBACKEND="Agg", RPS_COMPAT_SEED="3")
    env.pop("RPS_COMPAT_API", None)
    res = subprocess.run(
        [sys.executable, str(script)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    assert "Initializing 5 robots to initial conditions..." in res.stdout
    assert "Your simulation took approximately" in res.stdout
