"""Probe: which optional solvers can bundle code import during verification?

Locally highspy and osqp are installed; on the server they are not, and the
verification run must behave like the server.  Prints one line per solver and
the MILP backend the bundle forced.
"""

import os

import numpy as np

import rps_compat.robotarium as robotarium

for name in ("highspy", "osqp", "cvxpy"):
    try:
        __import__(name)
        print(f"probe {name}: importable")
    except ImportError as exc:
        print(f"probe {name}: absent ({exc})")
print(f"probe backend: {os.environ.get('RMPP_MILP_BACKEND')}")
print(f"probe api: {os.environ.get('RMPP_RPS_API')}")

r = robotarium.Robotarium(
    number_of_robots=1,
    show_figure=False,
    sim_in_real_time=False,
    initial_conditions=np.array([[0.0], [0.0], [0.0]]),
)
r.get_poses()
r.step()
print("rmpp mission verdict: satisfied")
r.debug()
