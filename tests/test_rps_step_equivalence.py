"""The control step's fast paths give exactly what their plain definitions give.

The v1 unicycle certificate computes the transformations inline (cos θ and sin θ once),
step() counts collisions on the pair list and computes the wheel speeds once, and the
boundary test uses one comparison. Each is checked here, value for value (exact
equality, not a tolerance), against the public building blocks it replaces: the
transformations of ``rps_compat.utilities.transformations`` around the SI certificate,
and the N x N ``close_pairs`` matrix, ``outside_boundaries`` and ``threshold``.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rps_compat import _kinematics as kin
from rps_compat import api
from rps_compat.utilities import barrier_certificates as bc
from rps_compat.utilities import transformations as tf

SETTINGS = settings(max_examples=25, derandomize=True, deadline=None)


def _poses(rng: np.random.Generator, n: int, spread: float) -> np.ndarray:
    return np.vstack(
        [
            rng.uniform(-spread * 1.6, spread * 1.6, n),
            rng.uniform(-spread, spread, n),
            rng.uniform(-np.pi, np.pi, n),
        ]
    )


@SETTINGS
@given(st.integers(2, 30), st.integers(0, 2**32 - 1), st.sampled_from([0.3, 0.8, 1.1]))
def test_v1_unicycle_certificate_is_the_composition_of_the_public_maps(n, seed, spread):
    rng = np.random.default_rng(seed)
    x = _poses(rng, n, spread)
    dxu = np.vstack([rng.uniform(-0.3, 0.3, n), rng.uniform(-4, 4, n)])
    api.set_generation("v1")
    try:
        fused = bc.create_unicycle_barrier_certificate_with_boundary()
        ell, radius = 0.05, 0.12
        si = bc.create_single_integrator_barrier_certificate_with_boundary(
            100, radius + ell, 0.2, np.array([-1.6, 1.6, -1.0, 1.0])
        )
        si_to_uni, uni_to_si_states = tf.create_si_to_uni_mapping_v1(projection_distance=ell)
        uni_to_si = tf.create_uni_to_si_dynamics(projection_distance=ell)
        expected = si_to_uni(si(uni_to_si(dxu, x), uni_to_si_states(x)), x)
        got = fused(dxu.copy(), x)
    finally:
        api.set_generation(None)
    np.testing.assert_array_equal(got, expected)


@SETTINGS
@given(st.integers(1, 50), st.integers(0, 2**32 - 1), st.sampled_from([0.05, 0.3, 1.2]))
def test_collisions_per_robot_matches_the_pair_matrix(n, seed, spread):
    rng = np.random.default_rng(seed)
    p = _poses(rng, n, spread)
    pairs = kin.close_pairs(p, 0.025, 0.135)
    got = kin.collisions_per_robot(p, 0.025, 0.135)
    if not pairs.any():
        assert got is None
    else:
        assert got is not None
        np.testing.assert_array_equal(got, pairs.sum(axis=0) + pairs.sum(axis=1))


@SETTINGS
@given(st.integers(1, 50), st.integers(0, 2**32 - 1), st.sampled_from([0.5, 1.0, 1.05]))
def test_any_outside_matches_the_per_robot_mask(n, seed, spread):
    p = _poses(np.random.default_rng(seed), n, spread)
    if seed % 3 == 0:
        p[0, 0] = 1.6  # on the boundary: inside (strict test)
    assert kin.any_outside(p) == bool(kin.outside_boundaries(p).any())


@SETTINGS
@given(st.integers(1, 40), st.integers(0, 2**32 - 1))
def test_wheel_maps_match_their_formulas(n, seed):
    rng = np.random.default_rng(seed)
    dxu = np.vstack([rng.uniform(-0.4, 0.4, n), rng.uniform(-8, 8, n)])
    r, L, lim = 0.016, 0.105, 12.5
    v, w = dxu
    wheels = kin.uni_to_diff(dxu, r, L)
    np.testing.assert_array_equal(wheels[0], (2 * v - L * w) / (2 * r))
    np.testing.assert_array_equal(wheels[1], (2 * v + L * w) / (2 * r))
    clipped = np.clip(wheels, -lim, lim)
    back = kin.threshold(dxu, r, L, lim)
    np.testing.assert_array_equal(back[0], r * (clipped[0] + clipped[1]) / 2)
    np.testing.assert_array_equal(back[1], r * (clipped[1] - clipped[0]) / L)
    np.testing.assert_array_equal(kin.threshold_wheels(wheels.copy(), r, L, lim), back)
    assert kin.exceeds_actuators(dxu, r, L, lim) == bool((np.abs(wheels) > lim).any())
