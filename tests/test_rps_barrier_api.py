"""Barrier certificates: the originals' surface (signatures, checks, shapes, quirks kept),
the pruning of far pairs against the full QP, and the persistent OSQP problem."""

from __future__ import annotations

import inspect
import warnings

import cvxpy as cp
import numpy as np
import pytest

from rmpp.seeding import make_rng
from rps_compat import api, diagnostics
from rps_compat.utilities import barrier_certificates as bc

V1_DEFAULTS = {
    "create_single_integrator_barrier_certificate": dict(
        barrier_gain=100, safety_radius=0.17, magnitude_limit=0.2
    ),
    "create_single_integrator_barrier_certificate2": dict(
        barrier_gain=100, unsafe_barrier_gain=1e6, safety_radius=0.17, magnitude_limit=0.2
    ),
    "create_unicycle_barrier_certificate": dict(
        barrier_gain=100, safety_radius=0.12, projection_distance=0.05, magnitude_limit=0.2
    ),
    "create_unicycle_barrier_certificate2": dict(
        barrier_gain=500,
        unsafe_barrier_gain=1e6,
        safety_radius=0.12,
        projection_distance=0.05,
        magnitude_limit=0.2,
    ),
    "create_unicycle_differential_drive_barrier_certificate": dict(
        max_num_obstacle_points=100,
        max_num_robots=30,
        disturbance=5,
        wheel_vel_limit=12.5,
        base_length=0.105,
        wheel_radius=0.016,
        projection_distance=0.05,
        barrier_gain=150,
        safety_radius=0.17,
    ),
    "create_si_barrier_certificate": dict(
        safety_radius=0.15, barrier_gain=100.0, magnitude_limit=0.2
    ),
    "create_si_barrier_certificate_with_boundary": dict(
        safety_radius=0.15, barrier_gain=100.0, magnitude_limit=0.2, boundary_points=None
    ),
    "create_uni_barrier_certificate": dict(
        barrier_gain=100.0,
        safety_radius=0.15,
        projection_distance=0.05,
        velocity_magnitude_limit=0.2,
    ),
    "create_uni_barrier_certificate_with_boundary": dict(
        safety_radius=0.12,
        barrier_gain=150.0,
        projection_distance=0.03,
        velocity_magnitude_limit=0.2,
        boundary_points=None,
    ),
}


@pytest.mark.parametrize("name", sorted(V1_DEFAULTS))
def test_signatures_and_defaults(name):
    params = inspect.signature(getattr(bc, name)).parameters
    assert list(params) == list(V1_DEFAULTS[name])
    for key, value in V1_DEFAULTS[name].items():
        assert params[key].default == value


@pytest.mark.parametrize(
    "name",
    [
        "create_single_integrator_barrier_certificate_with_boundary",
        "create_unicycle_barrier_certificate_with_boundary",
        "create_unicycle_differential_drive_barrier_certificate_with_boundary",
    ],
)
def test_v1_boundary_default(name):
    default = inspect.signature(getattr(bc, name)).parameters["boundary_points"].default
    assert np.array_equal(default, [-1.6, 1.6, -1.0, 1.0])


def test_star_import_exposes_transformations_and_certificates():
    # A string exec'd here shows no generation, so the star import gives both generations'
    # names, unless an earlier test's Robotarium set the process's generation: forget it.
    api.set_generation(None)
    ns: dict = {}
    exec("from rps_compat.utilities.barrier_certificates import *", ns)
    for name in (
        "create_si_to_uni_mapping",
        "create_uni_to_si_dynamics",
        "create_unicycle_barrier_certificate",
        "create_uni_barrier_certificate",
    ):
        assert name in ns
    assert "_solve_qp" not in ns and hasattr(bc, "_solve_qp")


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(barrier_gain=0),
        dict(barrier_gain="1"),
        dict(safety_radius=0.11),
        dict(magnitude_limit=0.0),
        dict(magnitude_limit=0.21),
        dict(safety_radius=None),
    ],
)
@pytest.mark.parametrize(
    "factory",
    [
        bc.create_single_integrator_barrier_certificate,
        bc.create_single_integrator_barrier_certificate_with_boundary,
        bc.create_single_integrator_barrier_certificate2,
        bc.create_unicycle_barrier_certificate,
        bc.create_unicycle_barrier_certificate_with_boundary,
        bc.create_unicycle_barrier_certificate2,
    ],
)
def test_v1_factory_assertions(factory, kwargs):
    with pytest.raises(AssertionError, match="In the function create_"):
        factory(**kwargs)


def test_v1_extra_factory_assertions():
    with pytest.raises(AssertionError, match="projection_distance"):
        bc.create_unicycle_barrier_certificate(projection_distance=0)
    with pytest.raises(AssertionError, match="unsafe_barrier_gain"):
        bc.create_single_integrator_barrier_certificate2(unsafe_barrier_gain=-1)


def test_v1_input_assertions():
    f = bc.create_single_integrator_barrier_certificate()
    with pytest.raises(AssertionError, match="numpy array"):
        f([[0.0], [0.0]], np.zeros((2, 1)))
    with pytest.raises(AssertionError, match="2xN"):
        f(np.zeros((3, 2)), np.zeros((2, 2)))
    with pytest.raises(AssertionError, match="same number of columns"):
        f(np.zeros((2, 2)), np.zeros((2, 3)))
    g = bc.create_unicycle_barrier_certificate()
    with pytest.raises(AssertionError, match="3xN"):
        g(np.zeros((2, 2)), np.zeros((2, 2)))


def test_v1_si_prescales_callers_array_in_place():
    f = bc.create_single_integrator_barrier_certificate()
    dxi = np.array([[3.0, 0.0], [4.0, 0.1]])
    out = f(dxi, np.array([[-1.0, 1.0], [0.0, 0.0]]))
    assert np.allclose(dxi[:, 0], [0.12, 0.16])  # scaled to 0.2 in the caller's array
    assert np.allclose(out, dxi, atol=1e-9)  # far apart: no pair row is active


def test_v1_single_robot():
    f = bc.create_single_integrator_barrier_certificate()
    out = f(np.array([[0.3], [0.4]]), np.zeros((2, 1)))
    assert np.allclose(out, [[0.12], [0.16]])
    g = bc.create_single_integrator_barrier_certificate_with_boundary()
    # a lone robot next to the +x wall is held back (boundary rows apply to N = 1)
    out = g(np.array([[0.2], [0.0]]), np.array([[1.515], [0.0]]))
    assert out[0, 0] <= 0.4 * 100 * (1.6 - 0.085 - 1.515) ** 3 + 1e-9


def test_v2_pass_through_for_one_robot():
    dxi = np.array([[5.0], [0.0]])
    for f in (
        bc.create_si_barrier_certificate(),
        bc.create_si_barrier_certificate_with_boundary(),
        bc.create_uni_barrier_certificate(),
        bc.create_uni_barrier_certificate_with_boundary(),
    ):
        assert f(dxi, np.zeros((3, 1))) is dxi


def test_v2_does_not_mutate_and_uses_octagon():
    f = bc.create_si_barrier_certificate_with_boundary()
    dxi = np.array([[1.0, 0.0], [0.0, 0.0]])
    keep = dxi.copy()
    out = f(dxi, np.array([[-1.0, 1.0], [0.0, 0.0], [0.0, 0.0]]))
    assert np.array_equal(dxi, keep)
    assert np.isclose(out[0, 0], 0.2 * np.cos(np.pi / 8), atol=1e-8)
    g = bc.create_si_barrier_certificate()  # +x face at m in the variant without boundary
    assert np.isclose(g(dxi, np.array([[-1.0, 1.0], [0.0, 0.0]]))[0, 0], 0.2, atol=1e-8)


def test_v2_uni_boundary_obstacle_points_block_the_robot():
    f = bc.create_uni_barrier_certificate_with_boundary()
    poses = np.array([[0.0, 1.0], [0.0, 0.5], [0.0, 0.0]])
    dxu = np.array([[0.2, 0.0], [0.0, 0.0]])
    free = f(dxu, poses)
    blocked = f(dxu, poses, np.array([[0.03 + 0.181], [0.0]]))  # just outside 0.18 ahead
    assert free[0, 0] > 0.15
    # as in the original, obstacle points are QP agents with nominal velocity 0 that may
    # "move away" too: closing speed ~0 is split evenly, the robot keeps about half
    assert abs(blocked[0, 0] - 0.1) < 2e-3
    with pytest.raises(ValueError, match="2xM"):
        f(dxu, poses, np.zeros((3, 2)))


def test_dd_variants_work_with_obstacles_and_check_counts():
    for factory in (
        bc.create_unicycle_differential_drive_barrier_certificate,
        bc.create_unicycle_differential_drive_barrier_certificate_with_boundary,
    ):
        f = factory(max_num_robots=3, max_num_obstacle_points=2)
        poses = np.array([[0.0, 1.0], [0.0, 0.5], [0.0, 0.0]])
        dxu = np.array([[0.1, 0.0], [0.0, 0.0]])
        assert np.allclose(f(dxu, poses), dxu, atol=1e-7)
        out = f(dxu, poses, np.array([[0.05 + 0.172], [0.0]]))
        assert out.shape == (2, 2) and out[0, 0] < 0.05
        with pytest.raises(ValueError, match="max_num_robots"):
            f(np.zeros((2, 4)), np.zeros((3, 4)))
        with pytest.raises(ValueError, match="max_num_obstacle_points"):
            f(dxu, poses, np.ones((2, 3)) * 5)


def _reference_v2_uni_boundary(dxu, poses, obstacles=None):
    """All pairs, one-sided rows, Clarabel (see test_rps_barrier_qp for the variants)."""
    ell, radius, gain, m = 0.03, 0.18, 150.0, 0.2
    c, s = np.cos(poses[2]), np.sin(poses[2])
    pts = poses[:2] + ell * np.vstack([c, s])
    dxi = np.vstack([c * dxu[0] - ell * s * dxu[1], s * dxu[0] + ell * c * dxu[1]])
    n = pts.shape[1]
    u = cp.Variable((2, n))
    cons = []
    i, j = np.triu_indices(n, 1)
    for a, b in zip(i, j):
        e = pts[:, a] - pts[:, b]
        cons.append(-2 * e @ (u[:, a] - u[:, b]) <= gain * (e @ e - radius**2) ** 3)
    k = 0.4 * gain
    cons += [
        u[0] <= k * (1.6 - radius / 2 - pts[0]) ** 3,
        -u[0] <= k * (pts[0] + 1.6 - radius / 2) ** 3,
        u[1] <= k * (1.0 - radius / 2 - pts[1]) ** 3,
        -u[1] <= k * (pts[1] + 1.0 - radius / 2) ** 3,
    ]
    for f in range(8):
        a = np.array([np.cos(f * np.pi / 4), np.sin(f * np.pi / 4)])
        cons.append(a @ u <= m * np.cos(np.pi / 8))
    cp.Problem(cp.Minimize(cp.sum_squares(u - dxi)), cons).solve(
        solver="CLARABEL", tol_feas=1e-10, tol_gap_abs=1e-10, tol_gap_rel=1e-10
    )
    uu = u.value
    return np.vstack([c * uu[0] + s * uu[1], (-s * uu[0] + c * uu[1]) / ell])


def test_pruned_far_pairs_give_the_full_qp_answer_at_40_robots():
    rng = make_rng(7)
    n = 40
    # 40 robots on a jittered 8x5 grid, 0.3 m apart, heading for each other
    gx, gy = np.meshgrid(np.linspace(-1.1, 1.1, 8), np.linspace(-0.6, 0.6, 5))
    poses = np.vstack(
        [
            gx.ravel() + rng.uniform(-0.04, 0.04, n),
            gy.ravel() + rng.uniform(-0.04, 0.04, n),
            rng.uniform(-np.pi, np.pi, n),
        ]
    )
    dxu = np.vstack([rng.uniform(0.05, 0.2, n), rng.uniform(-2, 2, n)])
    f = bc.create_uni_barrier_certificate_with_boundary()
    qp = f.core.qp
    qp.use_active_set = False  # the OSQP path (the fallback of the exact active-set method)
    out = f(dxu, poses)
    assert qp._pattern.size < n * (n - 1) // 2 / 4  # most pairs were left out ...
    ref = _reference_v2_uni_boundary(dxu, poses)
    assert np.max(np.abs(out - ref) * np.array([[1.0], [0.03]])) < 1e-5  # ... exactly
    exact = bc.create_uni_barrier_certificate_with_boundary()
    out_exact = exact(dxu, poses)
    assert exact.core.qp.exact_fallbacks == 0  # the active-set method answered
    assert np.max(np.abs(out_exact - ref) * np.array([[1.0], [0.03]])) < 1e-5


def test_v1_pruning_is_checked_a_posteriori():
    # 30 robots in a tight cluster with huge nominal speeds towards the centre: v1 has no
    # speed bound, so the answer must come out as that of the full QP however it was pruned
    rng = make_rng(3)
    n = 30
    pos = rng.uniform(-1.4, 1.4, (2, n)) * np.array([[1.0], [0.6]])
    nominal = -0.5 * pos
    f = bc.create_single_integrator_barrier_certificate()
    out = f(nominal.copy(), pos.copy())
    pre = nominal * np.minimum(1.0, 0.2 / np.hypot(*nominal))
    u = cp.Variable((2, n))
    i, j = np.triu_indices(n, 1)
    e = pos[:, i] - pos[:, j]
    h = (e**2).sum(0) - 0.17**2
    cons = [cp.sum(cp.multiply(-2 * e, u[:, i] - u[:, j]), axis=0) <= 100 * h**3]
    cp.Problem(cp.Minimize(cp.sum_squares(u - pre)), cons).solve(
        solver="CLARABEL", tol_feas=1e-10, tol_gap_abs=1e-10, tol_gap_rel=1e-10
    )
    assert np.max(np.abs(out - u.value)) < 1e-5


def test_persistent_problem_follows_changing_robot_counts():
    f = bc.create_si_barrier_certificate()
    rng = make_rng(11)
    for n in (3, 5, 3, 12, 2):
        x = rng.uniform(-1, 1, (2, n))
        out = f(rng.uniform(-0.1, 0.1, (2, n)), x)
        assert out.shape == (2, n)


def test_no_warning_and_no_failure_in_normal_use():
    diagnostics.reset()
    f = bc.create_uni_barrier_certificate_with_boundary()
    rng = make_rng(5)
    poses = np.vstack([np.linspace(-1.2, 1.2, 10), np.zeros(10), rng.uniform(-3, 3, 10)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(20):
            dxu = np.vstack([np.full(10, 0.15), rng.uniform(-1, 1, 10)])
            out = f(dxu, poses)
            assert out.shape == (2, 10)
    assert diagnostics.barrier_failures() == {}


def test_left_out_row_that_binds_is_added_and_the_qp_solved_again():
    from rps_compat.utilities._qp import PairQP

    # two agents heading for each other, one pair row that binds; the caller (wrongly)
    # claims it redundant: the a-posteriori check must catch it and re-solve
    qp = PairQP(2.0 * np.eye(2))
    qp.use_active_set = False  # the OSQP pattern is what is tested here
    e = np.array([-0.3, 0.0])  # x_0 - x_1
    ci, cj = (-2 * e)[None, :], (2 * e)[None, :]
    ri, rj = np.array([0]), np.array([1])
    q = -2.0 * np.array([0.2, 0.0, -0.2, 0.0])  # nominal: closing at 0.4 m/s
    rhs = np.array([0.01])
    sc = np.zeros((2, 0, 2))
    empty = np.zeros((2, 0))
    res = qp.solve(
        q,
        ri,
        rj,
        ci,
        cj,
        np.array([-np.inf]),
        rhs,
        np.array([False]),
        np.array([False]),
        sc,
        empty,
        empty,
    )
    assert res.ok
    # the full-QP answer: project the nominal onto 0.6 (u_0x - u_1x) <= 0.01
    closing = 0.01 / 0.6
    assert np.allclose(res.x, [closing / 2, 0.0, -closing / 2, 0.0], atol=1e-8)
    assert qp._in_pattern[0]  # the row joined the pattern


ALL_UNICYCLE = [
    bc.create_unicycle_barrier_certificate,
    bc.create_unicycle_barrier_certificate_with_boundary,
    bc.create_unicycle_barrier_certificate2,
    bc.create_uni_barrier_certificate,
    bc.create_uni_barrier_certificate_with_boundary,
    # The robust DD rows with the default disturbance (5 rad/s per wheel) demand that
    # pairs closer than about 0.35 m separate, which 50 robots on a 0.3 m grid cannot all
    # do (the reference QP is infeasible too), so the size check uses 2 rad/s.
    lambda: bc.create_unicycle_differential_drive_barrier_certificate(
        max_num_robots=50, disturbance=2
    ),
    lambda: bc.create_unicycle_differential_drive_barrier_certificate_with_boundary(
        max_num_robots=50, disturbance=2
    ),
]
ALL_SI = [
    bc.create_single_integrator_barrier_certificate,
    bc.create_single_integrator_barrier_certificate_with_boundary,
    bc.create_single_integrator_barrier_certificate2,
    bc.create_si_barrier_certificate,
    bc.create_si_barrier_certificate_with_boundary,
]


@pytest.mark.parametrize("n", [1, 2, 50])
def test_every_certificate_handles_one_to_fifty_robots(n):
    rng = make_rng(n)
    gx, gy = np.meshgrid(np.linspace(-1.35, 1.35, 10), np.linspace(-0.75, 0.75, 5))
    pts = np.vstack([gx.ravel(), gy.ravel()])[:, :n]
    poses = np.vstack([pts, rng.uniform(-np.pi, np.pi, n)])
    diagnostics.reset()
    for factory in ALL_UNICYCLE:
        out = factory()(np.vstack([np.full(n, 0.1), rng.uniform(-1, 1, n)]), poses.copy())
        assert out.shape == (2, n) and np.all(np.isfinite(out))
    for factory in ALL_SI:
        out = factory()(rng.uniform(-0.2, 0.2, (2, n)), pts.copy())
        assert out.shape == (2, n) and np.all(np.isfinite(out))
    assert diagnostics.barrier_failures() == {}
