"""Controllers of both generations: formulas, limits, hybrid state, closed-loop convergence."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rps_compat import _kinematics as kin
from rps_compat import api
from rps_compat.utilities import controllers as c

angles = st.floats(-math.pi, math.pi)
coords = st.floats(-1.0, 1.0)


@pytest.fixture(autouse=True)
def _reset():
    yield
    api.set_generation(None)


def col(*v):
    return np.array(v, dtype=float).reshape(-1, 1)


def wrap(a):
    return math.atan2(math.sin(a), math.cos(a))


def test_si_position_controller_defaults_follow_generation():
    x, g = col(0, 0), col(0.05, 0.0)
    api.set_generation("v1")
    assert c.create_si_position_controller()(x, g)[:, 0] == pytest.approx([0.05, 0.0])
    api.set_generation("v2")
    assert c.create_si_position_controller()(x, g)[:, 0] == pytest.approx([0.04, 0.0])


@given(x=coords, y=coords, gx=coords, gy=coords)
def test_si_position_controller_formula_and_limit(x, y, gx, gy):
    u = c.create_si_position_controller(1.0, 2.0, 0.15)(col(x, y), col(gx, gy))[:, 0]
    raw = np.array([gx - x, 2.0 * (gy - y)])
    n = np.linalg.norm(raw)
    assert u == pytest.approx(raw if n <= 0.15 else raw * 0.15 / n, abs=1e-12)


@given(th=angles, gx=coords, gy=coords)
def test_clf_unicycle_position_controller(th, gx, gy):
    out = c.create_clf_unicycle_position_controller(0.8, 3)(col(0.1, -0.1, th), col(gx, gy))
    d = math.hypot(gx - 0.1, gy + 0.1)
    phi = math.atan2(gy + 0.1, gx - 0.1)
    assert out[:, 0] == pytest.approx(
        [0.8 * d * math.cos(phi - th), 3 * d * math.sin(phi - th)], abs=1e-12
    )


def _clf_reference(x, y, th, gx, gy, gth, gamma=1.0, k=2.7, h=1.0):
    dx, dy = gx - x, gy - y
    tx = math.cos(gth) * dx + math.sin(gth) * dy
    ty = -math.sin(gth) * dx + math.cos(gth) * dy
    e = math.hypot(tx, ty)
    vt = math.atan2(ty, tx)
    a = wrap(vt - (th - gth))
    sinc = 1.0 if abs(a) < 1e-6 else math.sin(a) / a
    return gamma * e * math.cos(a), k * a + gamma * math.cos(a) * sinc * (a + h * vt)


@given(th=angles, gx=coords, gy=coords, gth=angles)
def test_clf_pose_controllers(th, gx, gy, gth):
    x, g = col(0.2, 0.1, th), col(gx, gy, gth)
    v, w = _clf_reference(0.2, 0.1, th, gx, gy, gth)
    assert c.create_clf_unicycle_pose_controller()(x, g)[:, 0] == pytest.approx([v, w], abs=1e-9)
    out = c.create_pose_controller_clf()(x, g)[:, 0]
    wheels = np.abs([(v - 0.105 * w / 2) / 0.016, (v + 0.105 * w / 2) / 0.016])
    scale = min(1.0, 10.0 / max(wheels.max(), 1e-300))
    assert out == pytest.approx([v * scale, w * scale], abs=1e-9)


def test_clf_at_goal_gives_zero_not_nan():
    x = col(0.3, 0.2, 0.5)
    assert np.all(c.create_clf_unicycle_pose_controller()(x, x.copy()) == 0)
    assert np.all(c.create_pose_controller_clf()(x, x.copy()) == 0)


def test_parking_controllers_stop_inside_tolerances():
    x = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    g = np.array([[0.03, 0.5], [0.0, 0.0], [0.1, 0.0]])
    for ctl in (c.create_pose_parking_controller_clf(), c.create_pose_parking_controller_hybrid()):
        out = ctl(x, g)
        assert np.all(out[:, 0] == 0) and np.any(out[:, 1] != 0)


def test_v1_hybrid_phases_and_no_memory():
    ctl = c.create_hybrid_unicycle_pose_controller()
    x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    g = np.array([[0.5, 0.01, 0.01], [0.0, 0.0, 0.0], [0.0, 1.0, 0.02]])
    out = ctl(x, g)
    assert out[:, 0] == pytest.approx([0.15, 0.0])  # approach, clamped to 0.15
    assert out[:, 1] == pytest.approx([0.0, 2.0 * 1.0])  # rotate, gain 2
    assert out[:, 2] == pytest.approx([0.0, 0.0])  # done
    assert np.array_equal(ctl(x, g), out)  # same call, same answer (no state)


def test_v2_hybrid_keeps_state_and_rearms_far_robots():
    ctl = c.create_pose_controller_hybrid()
    x = col(0.0, 0.0, 0.0)
    # inside the approach radius (0.02) with a heading error: rotate, flag := d > 0.03 = 0
    out = ctl(x, col(0.015, 0.0, 1.0))
    assert out[:, 0] == pytest.approx([0.0, 2.0])
    # at 0.025 the flag is now 0, so it keeps rotating instead of approaching
    out = ctl(x, col(0.025, 0.0, 1.0))
    assert out[:, 0] == pytest.approx([0.0, 2.0])
    # a fresh controller would approach at that distance
    fresh = c.create_pose_controller_hybrid()(x, col(0.025, 0.0, 1.0))
    assert fresh[0, 0] > 0
    # beyond position_error the rotate phase re-arms the approach
    ctl(x, col(0.04, 0.0, 1.0))
    assert ctl(x, col(0.04, 0.0, 1.0))[0, 0] > 0


def test_v2_hybrid_with_explicit_state_updates_it_in_place():
    ctl = c.create_pose_controller_hybrid()
    flags = np.ones(2)
    x = np.zeros((3, 2))
    g = np.array([[0.015, 0.5], [0.0, 0.0], [1.0, 0.0]])
    dxu, state = ctl(x, g, flags)
    assert state is flags and flags.tolist() == [0.0, 1.0]
    assert dxu.shape == (2, 2)


@pytest.mark.parametrize("gen", ["v1", "v2"])
def test_pose_controllers_converge_in_closed_loop(gen):
    """Each pose controller drives a thresholded, integrated robot to its goal."""
    L = 0.105 if gen == "v1" else 0.11
    if gen == "v1":
        ctls = [c.create_clf_unicycle_pose_controller(), c.create_hybrid_unicycle_pose_controller()]
    else:
        ctls = [c.create_pose_controller_clf(), c.create_pose_controller_hybrid()]
    goal = np.array([[0.5, -0.4], [0.3, 0.2], [1.0, -2.0]])
    for ctl in ctls:
        x = np.array([[-0.5, 0.4], [-0.3, -0.2], [0.0, 2.5]])
        # Run until at the goal, as the scripts do: the CLF law is singular at e = 0 and
        # wanders numerically if integrated on after convergence.
        for _ in range(3000):
            err_p = np.linalg.norm(x[:2] - goal[:2], axis=0).max()
            err_th = np.abs(np.arctan2(np.sin(x[2] - goal[2]), np.cos(x[2] - goal[2]))).max()
            if err_p < 0.05 and err_th < 0.2:
                break
            kin.integrate(x, kin.threshold(ctl(x, goal), 0.016, L, 12.5), 0.033)
        else:
            pytest.fail(f"{ctl.__name__} did not converge: {err_p:.3f} m, {err_th:.3f} rad")


def test_uni_position_controller_drives_the_projected_point():
    ctl = c.create_uni_position_controller()
    x = np.array([[-0.5], [0.0], [2.0]])
    goal = col(0.6, 0.4)
    for _ in range(1500):
        kin.integrate(x, kin.threshold(ctl(x, goal), 0.016, 0.11, 12.5), 0.033)
    p = x[:2] + 0.03 * np.vstack((np.cos(x[2]), np.sin(x[2])))
    assert np.linalg.norm(p - goal) < 0.01


@pytest.mark.parametrize(
    ("call", "phrase"),
    [
        (lambda: c.create_si_position_controller(0, 1), "x_velocity_gain must be positive"),
        (lambda: c.create_si_position_controller(1, 1, -0.1), "velocity_magnitude_limit"),
        (lambda: c.create_clf_unicycle_position_controller("a"), "integer or float"),
        (lambda: c.create_si_position_controller()(np.zeros((3, 1)), np.zeros((2, 1))), "2xN"),
        (
            lambda: c.create_si_position_controller()(np.zeros((2, 1)), np.zeros((2, 2))),
            "same number of columns",
        ),
        (lambda: c.create_pose_controller_clf()(np.zeros((2, 1)), np.zeros((3, 1))), "3xN"),
        (lambda: c.create_uni_position_controller()(np.zeros((3, 1)), np.zeros((3, 1))), "2xN"),
    ],
)
def test_assertions(call, phrase):
    with pytest.raises(AssertionError, match=phrase):
        call()


def test_module_reexports_transformations_like_v2():
    # A string exec'd here shows no generation, so the star import gives both generations'
    # names, unless an earlier test's Robotarium set the process's generation: forget it.
    api.set_generation(None)
    ns: dict = {}
    exec("from rps_compat.utilities.controllers import *", ns)
    assert "create_si_to_uni_mapping" in ns and "create_pose_controller_hybrid" in ns
