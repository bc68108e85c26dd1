"""Ctrl-C during an OSQP solve reaches the user as KeyboardInterrupt.

OSQP catches SIGINT itself while it solves (it ends the iterations with status
``interrupted``, or loses the signal during polishing); the barrier
certificates hold SIGINT back for the solve, so Python raises KeyboardInterrupt
when it returns (a run must never ignore the user's Ctrl-C).
"""

from __future__ import annotations

import os
import signal
import threading

import numpy as np
import osqp
import pytest
import scipy.sparse as sp

from rps_compat.utilities import _qp


def _slow_problem() -> osqp.OSQP:
    """A QP that keeps OSQP iterating long after the signal's delay (0.1 s).

    Every variable must be both >= 1 and <= -1; with infeasibility detection off
    OSQP iterates until ``max_iter`` (several seconds), and the set-up is cheap.
    """
    n = 400
    rng = np.random.default_rng(0)
    p = sp.random(n, n, density=0.01, random_state=1)
    p = (p @ p.T + sp.identity(n)).tocsc()
    a = sp.vstack([sp.identity(n), sp.identity(n)]).tocsc()
    lower = np.r_[np.ones(n), np.full(n, -np.inf)]
    upper = np.r_[np.full(n, np.inf), -np.ones(n)]
    solver = osqp.OSQP()
    solver.setup(
        p, rng.normal(size=n), a, lower, upper,
        verbose=False, max_iter=20_000, eps_abs=1e-12, eps_rel=1e-12,
        eps_prim_inf=1e-300, eps_dual_inf=1e-300, polishing=False,
    )  # fmt: skip
    return solver


def test_a_sigint_during_a_solve_raises_keyboard_interrupt():
    solver = _slow_problem()
    timer = threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            _qp._solve(solver)
    finally:
        timer.cancel()


def test_other_statuses_pass():
    usable = ("solved", "solved inaccurate", "primal infeasible", "maximum iterations reached")
    for status in usable:
        _qp.raise_if_interrupted(status)
    with pytest.raises(KeyboardInterrupt):
        _qp.raise_if_interrupted("interrupted")
