"""SI <-> unicycle maps of both generations, checked against scalar hand formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rps_compat import api
from rps_compat.utilities import transformations as tf

angles = st.floats(-math.pi, math.pi)
speeds = st.floats(-0.3, 0.3)


@pytest.fixture(autouse=True)
def _reset():
    yield
    api.set_generation(None)


def col(*v):
    return np.array(v, dtype=float).reshape(-1, 1)


@given(th=angles, dx=speeds, dy=speeds, k=st.floats(0.1, 3.0))
def test_v1_si_to_uni_dynamics(th, dx, dy, k):
    out = tf.create_si_to_uni_dynamics_v1(k, math.pi)(col(dx, dy), col(0, 0, th))
    v = k * (math.cos(th) * dx + math.sin(th) * dy)
    w = math.pi * math.atan2(-math.sin(th) * dx + math.cos(th) * dy, v) / (math.pi / 2)
    assert out[:, 0] == pytest.approx([v, w], abs=1e-12)


@given(th=angles, dx=speeds, dy=speeds, k=st.floats(0.1, 3.0))
def test_v2_si_to_uni_dynamics_gain_outside_atan2(th, dx, dy, k):
    out = tf.create_si_to_uni_dynamics_v2(k, 2.0)(col(dx, dy), col(0, 0, th))
    f = math.cos(th) * dx + math.sin(th) * dy
    p = -math.sin(th) * dx + math.cos(th) * dy
    assert out[:, 0] == pytest.approx([k * f, 2.0 * math.atan2(p, f) / (math.pi / 2)], abs=1e-12)


def test_v1_and_v2_differ_only_through_the_gain():
    x, d = col(0, 0, 0.4), col(-0.1, 0.02)
    a1 = tf.create_si_to_uni_dynamics_v1(1.0)(d, x)
    b1 = tf.create_si_to_uni_dynamics_v2(1.0)(d, x)
    assert np.allclose(a1, b1)  # unit gain: identical
    a2 = tf.create_si_to_uni_dynamics_v1(2.0)(d, x)
    b2 = tf.create_si_to_uni_dynamics_v2(2.0)(d, x)
    assert a2[0, 0] == pytest.approx(b2[0, 0])
    assert b2[1, 0] == pytest.approx(b1[1, 0])  # v2: ω independent of the gain
    assert a2[1, 0] != pytest.approx(a1[1, 0])  # v1: the gain enters atan2
    # |ω| can reach 2ω̄ when the goal is straight behind
    w = tf.create_si_to_uni_dynamics_v1(1, 1.0)(col(-0.1, 1e-9), col(0, 0, 0))[1, 0]
    assert abs(w) == pytest.approx(2.0, rel=1e-6)


def test_v1_backwards_is_the_forward_map():
    x, d = col(0.1, 0.2, 2.0), col(0.1, -0.05)
    assert np.array_equal(
        tf.create_si_to_uni_dynamics_with_backwards_motion_v1()(d, x),
        tf.create_si_to_uni_dynamics_v1()(d, x),
    )


@given(th=angles, dx=speeds, dy=speeds)
def test_v2_backwards_motion(th, dx, dy):
    out = tf.create_si_to_uni_dynamics_with_backwards_motion_v2(1.5, 1.0)(
        col(dx, dy), col(0, 0, th)
    )
    beta = math.atan2(math.sin(math.atan2(dy, dx) - th), math.cos(math.atan2(dy, dx) - th))
    if -math.pi / 2 < beta < math.pi / 2:
        h, s = th, 1.0
    else:
        h, s = math.atan2(math.sin(th + math.pi), math.cos(th + math.pi)), -1.0
    vp = 1.5 * (math.cos(h) * dx + math.sin(h) * dy)
    w = 1.0 * math.atan2(-math.sin(h) * dx + math.cos(h) * dy, vp) / (math.pi / 2)
    assert out[:, 0] == pytest.approx([s * vp, w], abs=1e-12)


def test_v2_backwards_drives_backwards_to_a_goal_behind():
    out = tf.create_si_to_uni_dynamics_with_backwards_motion_v2()(col(-0.1, 0.0), col(0, 0, 0))
    assert out[0, 0] == pytest.approx(-0.1) and out[1, 0] == pytest.approx(0.0, abs=1e-12)


@given(th=angles, dx=speeds, dy=speeds)
def test_v1_mapping_clips_and_v2_does_not(th, dx, dy):
    ell = 0.05
    si1, pts1 = tf.create_si_to_uni_mapping_v1(ell, 1.0)
    si2, pts2 = tf.create_si_to_uni_mapping_v2(ell)
    x = col(0.3, -0.2, th)
    v = math.cos(th) * dx + math.sin(th) * dy
    w = (-math.sin(th) * dx + math.cos(th) * dy) / ell
    assert si1(col(dx, dy), x)[:, 0] == pytest.approx([v, max(-1.0, min(1.0, w))], abs=1e-12)
    assert si2(col(dx, dy), x)[:, 0] == pytest.approx([v, w], abs=1e-12)
    expected = [0.3 + ell * math.cos(th), -0.2 + ell * math.sin(th)]
    assert pts1(x)[:, 0] == pytest.approx(expected)
    assert pts2(x)[:, 0] == pytest.approx(expected)


@given(th=angles, v=speeds, w=st.floats(-4, 4))
def test_uni_to_si_round_trips(th, v, w):
    ell = 0.05
    x = col(0.0, 0.0, th)
    dxi1 = tf.create_uni_to_si_dynamics(ell)(col(v, w), x)
    dxi2, si_to_uni_states = tf.create_uni_to_si_mapping(ell)
    assert dxi1[:, 0] == pytest.approx(
        [math.cos(th) * v - ell * math.sin(th) * w, math.sin(th) * v + ell * math.cos(th) * w]
    )
    assert np.allclose(dxi2(col(v, w), x), dxi1)
    si_to_uni, uni_to_si = tf.create_si_to_uni_mapping_v2(ell)
    assert si_to_uni(dxi1, x)[:, 0] == pytest.approx([v, w], abs=1e-9)
    assert si_to_uni_states(x, uni_to_si(x)) == pytest.approx(x[:2])


def test_dispatch_follows_generation():
    x, d = col(0, 0, 0.0), col(0.0, 1.0)
    api.set_generation("v1")
    si, _ = tf.create_si_to_uni_mapping(0.05, 1.0)
    assert si(d, x)[1, 0] == pytest.approx(1.0)  # clipped
    assert tf.create_si_to_uni_dynamics(2)(col(0.1, 0.1), x)[1, 0] == pytest.approx(
        tf.create_si_to_uni_dynamics_v1(2)(col(0.1, 0.1), x)[1, 0]
    )
    api.set_generation("v2")
    si, _ = tf.create_si_to_uni_mapping(0.05)
    assert si(d, x)[1, 0] == pytest.approx(20.0)  # not clipped
    with pytest.raises(TypeError, match="v1 only"):
        tf.create_si_to_uni_mapping(0.05, 1.0)


def test_star_import_gives_the_original_names():
    # A string exec'd here shows no generation, so the star import gives both generations'
    # names, unless an earlier test's Robotarium set the process's generation: forget it.
    api.set_generation(None)
    ns: dict = {}
    exec("from rps_compat.utilities.transformations import *", ns)
    names = {k for k in ns if not k.startswith("__")}
    assert names == set(tf.__all__)
    assert "create_si_to_uni_dynamics_v1" not in names


@pytest.mark.parametrize(
    ("factory", "args", "phrase"),
    [
        (tf.create_si_to_uni_dynamics_v1, (0,), "must be positive"),
        (tf.create_si_to_uni_dynamics_v1, ("1",), "must be an integer or float"),
        (tf.create_si_to_uni_dynamics_v2, (1, -1), "greater than or equal to zero"),
        (tf.create_si_to_uni_mapping_v1, (0.0,), "projection_distance must be positive"),
        (tf.create_si_to_uni_mapping_v1, (0.05, -1.0), "angular_velocity_limit"),
        (tf.create_uni_to_si_dynamics, (-0.1,), "projection_distance"),
        (tf.create_uni_to_si_mapping, (0,), "projection_distance"),
    ],
)
def test_factory_assertions(factory, args, phrase):
    with pytest.raises(AssertionError, match=phrase):
        factory(*args)


@pytest.mark.parametrize(
    "fn",
    [
        tf.create_si_to_uni_dynamics_v1(),
        tf.create_si_to_uni_dynamics_v2(),
        tf.create_si_to_uni_mapping_v1()[0],
        tf.create_si_to_uni_mapping_v2()[0],
        tf.create_uni_to_si_dynamics(),
        tf.create_uni_to_si_mapping()[0],
    ],
)
def test_returned_functions_check_shapes(fn):
    with pytest.raises(AssertionError, match="2xN"):
        fn(np.zeros((3, 2)), np.zeros((3, 2)))
    with pytest.raises(AssertionError, match="3xN"):
        fn(np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(AssertionError, match="columns"):
        fn(np.zeros((2, 2)), np.zeros((3, 3)))
    with pytest.raises(AssertionError, match="ndarray|2xN"):
        fn([[0.0], [0.0]], np.zeros((3, 1)))


def test_inputs_are_not_mutated():
    x, d = col(0.1, 0.2, 0.3), col(0.5, -0.5)
    x0, d0 = x.copy(), d.copy()
    for fn in (
        tf.create_si_to_uni_dynamics_v1(),
        tf.create_si_to_uni_dynamics_v2(),
        tf.create_si_to_uni_dynamics_with_backwards_motion_v2(),
        tf.create_si_to_uni_mapping_v1()[0],
        tf.create_si_to_uni_mapping_v2()[0],
    ):
        fn(d, x)
    assert np.array_equal(x, x0) and np.array_equal(d, d0)
