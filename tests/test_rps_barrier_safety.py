"""Safety invariant of every barrier certificate over one simulated step.

From a configuration that starts safe (barrier points pairwise at least the barrier's
radius apart and, for the boundary variants, inside the boundary shrunk by r_s/2), one
explicit Euler step of length Δt = 0.033 s with the certified input keeps

* every pair of barrier points at least the barrier's radius apart, and
* every barrier point inside the shrunk boundary (boundary variants),

up to 1e-6 m (the QP's feasibility tolerance times Δt, with room).

"Barrier points" and "radius" are what each certificate certifies: the positions and
r_s for SI variants; for unicycle and differential-drive variants the points ℓ ahead
of the axle centres, moved with the point velocity ṗ = R(θ) diag(1, ℓ)(v, ω) of the
returned command, and the inner radius (v1 r_s + ℓ = 0.17, v2 r_s + 2ℓ = 0.25 plain
and 0.18 with boundary, DD r_s = 0.17).
"""

from __future__ import annotations

import warnings

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rmpp.seeding import make_rng
from rps_compat import diagnostics
from rps_compat.utilities import barrier_certificates as bc

DT = 0.033
TOL = 1e-6
ARENA = (-1.6, 1.6, -1.0, 1.0)


def _dart_points(rng, n, radius, box, margin):
    """``n`` points pairwise >= radius + margin apart in box (xmin, xmax, ymin, ymax)."""
    cand = np.vstack([rng.uniform(box[0], box[1], 3000), rng.uniform(box[2], box[3], 3000)])
    chosen = [cand[:, 0]]
    for k in range(1, cand.shape[1]):
        p = cand[:, k]
        if np.min(np.hypot(*(np.array(chosen).T - p[:, None]))) >= radius + margin:
            chosen.append(p)
            if len(chosen) == n:
                return np.array(chosen).T
    return None


@st.composite
def safe_scene(draw, radius, boundary, max_n=8):
    """(points, headings, nominal point velocities); points safe for ``radius``."""
    seed = draw(st.integers(0, 2**31 - 1))
    rng = make_rng(seed)
    n = draw(st.integers(2, max_n))
    margin = draw(st.sampled_from([1e-4, 1e-2, 0.05]))
    half = radius / 2 + 1e-4
    if boundary is None:
        boundary = ARENA
    # a cramped region (near a wall or corner half the time) so rows are active
    w = draw(st.sampled_from([0.3, 0.6, 1.2]))
    cx = draw(st.sampled_from([0.0, boundary[1] - half - w / 2, boundary[0] + half + w / 2]))
    cy = draw(st.sampled_from([0.0, boundary[3] - half - w / 3]))
    box = (
        max(cx - w / 2, boundary[0] + half),
        min(cx + w / 2, boundary[1] - half),
        max(cy - w / 3, boundary[2] + half),
        min(cy + w / 3, boundary[3] - half),
    )
    pts = _dart_points(rng, n, radius, box, margin)
    assume(pts is not None)
    theta = rng.uniform(-np.pi, np.pi, n)
    # nominal: towards the group's centre (so pairs want to collide) plus noise, ≤ 0.3 m/s
    toward = pts.mean(axis=1, keepdims=True) - pts
    nominal = 0.8 * toward + rng.normal(0, 0.1, (2, n))
    nominal = nominal + rng.choice([0.0, 0.2]) * np.array([[1.0], [0.5]])
    nrm = np.maximum(np.hypot(*nominal) / 0.3, 1.0)
    return pts, theta, nominal / nrm


def _check_step(pts, vel, radius, boundary):
    new = pts + DT * vel
    n = new.shape[1]
    i, j = np.triu_indices(n, 1)
    dist = np.hypot(*(new[:, i] - new[:, j]))
    assert np.min(dist) >= radius - TOL, f"pair at {np.min(dist):.6f} m < {radius} m"
    if boundary is not None:
        xmin, xmax, ymin, ymax = boundary
        h = radius / 2
        assert np.all(new[0] <= xmax - h + TOL) and np.all(new[0] >= xmin + h - TOL)
        assert np.all(new[1] <= ymax - h + TOL) and np.all(new[1] >= ymin + h - TOL)


def _call(f, *args):
    before = sum(diagnostics.barrier_failures().values())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        out = f(*args)
    return out, sum(diagnostics.barrier_failures().values()) > before


def _point_velocity(dxu, theta, ell):
    c, s = np.cos(theta), np.sin(theta)
    return np.vstack([c * dxu[0] - ell * s * dxu[1], s * dxu[0] + ell * c * dxu[1]])


def _uni_nominal(nominal, theta, ell):
    # the unicycle command whose point ℓ ahead moves with ``nominal``
    c, s = np.cos(theta), np.sin(theta)
    return np.vstack([c * nominal[0] + s * nominal[1], (-s * nominal[0] + c * nominal[1]) / ell])


SI_CASES = {
    "v1 si": (bc.create_single_integrator_barrier_certificate, 0.17, None),
    "v1 si boundary": (bc.create_single_integrator_barrier_certificate_with_boundary, 0.17, ARENA),
    "v1 si2": (bc.create_single_integrator_barrier_certificate2, 0.17, None),
    "v2 si": (bc.create_si_barrier_certificate, 0.15, None),
    "v2 si boundary": (
        bc.create_si_barrier_certificate_with_boundary,
        0.15,
        (-1.7, 1.7, -1.1, 1.1),
    ),
}


def _make_si_test(key):
    factory, radius, boundary = SI_CASES[key]

    @settings(max_examples=30)
    @given(safe_scene(radius, boundary))
    def test(scene):
        pts, _, nominal = scene
        out, failed = _call(factory(), nominal.copy(), pts.copy())
        # u = 0 is feasible from a safe start (every RHS >= 0), so the QP must solve
        assert not failed
        _check_step(pts, out, radius, boundary)

    test.__name__ = f"test_safe_step_{key.replace(' ', '_')}"
    return test


for _key in SI_CASES:
    globals()[f"test_safe_step_{_key.replace(' ', '_')}"] = _make_si_test(_key)


UNI_CASES = {
    # factory, projection distance, inner radius, boundary, ω clip of the v1 map
    "v1 uni": (bc.create_unicycle_barrier_certificate, 0.05, 0.17, None, True),
    "v1 uni boundary": (
        bc.create_unicycle_barrier_certificate_with_boundary,
        0.05,
        0.17,
        ARENA,
        True,
    ),
    "v1 uni2": (bc.create_unicycle_barrier_certificate2, 0.05, 0.17, None, True),
    "v2 uni": (bc.create_uni_barrier_certificate, 0.05, 0.25, None, False),
    "v2 uni boundary": (bc.create_uni_barrier_certificate_with_boundary, 0.03, 0.18, ARENA, False),
}


def _make_uni_test(key):
    factory, ell, radius, boundary, clips = UNI_CASES[key]

    @settings(max_examples=30)
    @given(safe_scene(radius, boundary))
    def test(scene):
        pts, theta, nominal = scene
        poses = np.vstack([pts - ell * np.vstack([np.cos(theta), np.sin(theta)]), theta])
        dxu = _uni_nominal(nominal, theta, ell)
        out, failed = _call(factory(), dxu, poses)
        assert not failed
        if clips:
            # v1 clips ω to ±π after the QP, as the original; the clip changes the point
            # velocity, so the certificate's guarantee covers only unclipped steps.
            assume(np.all(np.abs(out[1]) < np.pi - 1e-9))
        _check_step(pts, _point_velocity(out, theta, ell), radius, boundary)

    test.__name__ = f"test_safe_step_{key.replace(' ', '_')}"
    return test


for _key in UNI_CASES:
    globals()[f"test_safe_step_{_key.replace(' ', '_')}"] = _make_uni_test(_key)


@settings(max_examples=30)
@given(safe_scene(0.17, ARENA), st.booleans())
def test_safe_step_v1_differential_drive(scene, boundary):
    pts, theta, nominal = scene
    ell = 0.05
    poses = np.vstack([pts - ell * np.vstack([np.cos(theta), np.sin(theta)]), theta])
    dxu = np.clip(_uni_nominal(nominal, theta, ell), [[-0.2], [-3.0]], [[0.2], [3.0]])
    if boundary:
        f = bc.create_unicycle_differential_drive_barrier_certificate_with_boundary()
    else:
        f = bc.create_unicycle_differential_drive_barrier_certificate()
    out, failed = _call(f, dxu, poses)
    # the robust rows can make a safe start infeasible (they demand separation against
    # the disturbance); the certificate then stops every robot, which is safe too
    if failed:
        assert np.all(out == 0.0)
    # wheel speeds within the limit
    r, base = 0.016, 0.105
    wheels = np.vstack(
        [(2 * out[0] - base * out[1]) / (2 * r), (2 * out[0] + base * out[1]) / (2 * r)]
    )
    assert np.all(np.abs(wheels) <= 12.5 + 1e-6)
    _check_step(pts, _point_velocity(out, theta, ell), 0.17, ARENA if boundary else None)
