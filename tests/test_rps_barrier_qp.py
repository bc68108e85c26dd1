"""Barrier certificates against an independent reference QP (cvxpy + Clarabel).

The reference below is written from the API notes (robotarium_api.md A7, B9), not
from rps_compat's code: every constraint row is built one by one in its original
one-sided form (the DD disturbance minimum by enumerating the four corners), all
pairs are kept, and the QP is solved by an interior-point method to 1e-10.

Tolerance: the certified input agrees with the reference to ``ATOL_U`` = 1e-5 m/s
(plus 1e-5 of the largest entry, for the huge unsafe-gain inputs) on the velocity
the QP decides (u for SI variants, the point velocity for unicycle variants, the
wheel speeds times r for DD); the unicycle outputs are compared after the same map.
The relative part is the reference's own accuracy: an interior-point solver stops on
tolerances relative to the problem's scale, and with the 1e6 unsafe gain (robots
pushed apart at 8.9 m/s) Clarabel left 3.4e-5 m/s on an entry whose optimum is
exactly 0 (checked by hand: zero satisfies every row and is the nominal input),
which a relative 1e-6 wrongly blamed on the certificate.

The v2 ``_solve_qp`` helper answers as the official one does (cvxopt at a 1 % gap,
not the minimiser); it is compared with cvxopt in ``test_rps_solve_qp_cvxopt.py``.
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from rps_compat import diagnostics
from rps_compat.utilities import barrier_certificates as bc

ATOL_U = 1e-5
RTOL_U = 1e-5


# ---------------------------------------------------------------------------
# reference QPs
# ---------------------------------------------------------------------------


def _solve_ref(objective, n_vars, rows, rhs):
    """min objective(z) s.t. rows z <= rhs; returns (status, z)."""
    z = cp.Variable(n_vars)
    cons = [np.array(rows).reshape(-1, n_vars) @ z <= np.array(rhs)] if rows else []
    prob = cp.Problem(cp.Minimize(objective(z)), cons)
    try:
        prob.solve(
            solver="CLARABEL", tol_feas=1e-10, tol_gap_abs=1e-10, tol_gap_rel=1e-10, max_iter=500
        )
    except cp.error.SolverError:
        return "reference failed", None
    return prob.status, (None if z.value is None else np.asarray(z.value))


def _row(n_vars, entries):
    r = np.zeros(n_vars)
    for idx, val in entries:
        r[idx] += val
    return r


def si_rows(x, gain, radius, *, unsafe_gain=None, boundary=None, octagon=None):
    """The v1/v2 SI rows ``rows u <= rhs`` at points ``x`` (2xN), in the official order
    (pairs i < j, then per robot the boundary rows +y, -y, +x, -x, then the octagon)."""
    n = x.shape[1]
    nv = 2 * n
    rows, rhs = [], []
    for i in range(n):
        for j in range(i + 1, n):
            e = x[:, i] - x[:, j]
            h = e @ e - radius**2
            g = gain if (unsafe_gain is None or h >= 0) else unsafe_gain
            rows.append(
                _row(
                    nv,
                    [
                        (2 * i, -2 * e[0]),
                        (2 * i + 1, -2 * e[1]),
                        (2 * j, 2 * e[0]),
                        (2 * j + 1, 2 * e[1]),
                    ],
                )
            )
            rhs.append(g * h**3)
    if boundary is not None:
        xmin, xmax, ymin, ymax = boundary
        for k in range(n):
            px, py = x[0, k], x[1, k]
            rows += [
                _row(nv, [(2 * k + 1, 1)]),
                _row(nv, [(2 * k + 1, -1)]),
                _row(nv, [(2 * k, 1)]),
                _row(nv, [(2 * k, -1)]),
            ]
            rhs += [
                0.4 * gain * (ymax - radius / 2 - py) ** 3,
                0.4 * gain * (py - ymin - radius / 2) ** 3,
                0.4 * gain * (xmax - radius / 2 - px) ** 3,
                0.4 * gain * (px - xmin - radius / 2) ** 3,
            ]
    if octagon is not None:
        for k in range(n):
            for f in range(8):
                a = (np.cos(f * np.pi / 4), np.sin(f * np.pi / 4))
                rows.append(_row(nv, [(2 * k, a[0]), (2 * k + 1, a[1])]))
                rhs.append(octagon[f])
    return rows, rhs


def ref_si(dhat, x, gain, radius, **kw):
    """min ‖u - dhat‖² with v1/v2 SI rows; u column-major (u1x, u1y, u2x, ...)."""
    n = dhat.shape[1]
    rows, rhs = si_rows(x, gain, radius, **kw)
    d = dhat.T.ravel()
    status, z = _solve_ref(lambda z: cp.sum_squares(z - d), 2 * n, rows, rhs)
    return status, (None if z is None else z.reshape(n, 2).T)


def _octagon(m, wide):
    b = [m * np.cos(np.pi / 8)] * 8
    if wide:
        b[0] = m
    return b


def _prescale(dxi, m=0.2):
    out = dxi.copy()
    for k in range(out.shape[1]):
        nrm = np.hypot(*out[:, k])
        if nrm > m:
            out[:, k] *= m / nrm
    return out


def _point_vel(dxu, poses, ell):
    c, s = np.cos(poses[2]), np.sin(poses[2])
    return np.vstack([c * dxu[0] - ell * s * dxu[1], s * dxu[0] + ell * c * dxu[1]])


def _points(poses, ell):
    return poses[:2] + ell * np.vstack([np.cos(poses[2]), np.sin(poses[2])])


def _back(u, poses, ell, clip=None):
    c, s = np.cos(poses[2]), np.sin(poses[2])
    w = (-s * u[0] + c * u[1]) / ell
    if clip is not None:
        w = np.clip(w, -clip, clip)
    return np.vstack([c * u[0] + s * u[1], w])


def ref_dd(
    dxu,
    poses,
    obstacles,
    *,
    gain=150,
    radius=0.17,
    ell=0.05,
    r=0.016,
    base=0.105,
    dist=5.0,
    wlim=12.5,
    boundary=None,
):
    n = dxu.shape[1]
    nv = 2 * n
    dmat = np.array([[r / 2, r / 2], [-r / base, r / base]])
    p = _points(poses, ell)
    mds = []
    for k in range(n):
        c, s = np.cos(poses[2, k]), np.sin(poses[2, k])
        mds.append(np.array([[c, -ell * s], [s, ell * c]]) @ dmat)
    corners = [np.array(cn, dtype=float) * dist for cn in ((-1, -1), (-1, 1), (1, 1), (1, -1))]
    rows, rhs = [], []
    for i in range(n):
        for j in range(i + 1, n):
            e = p[:, i] - p[:, j]
            h = e @ e - radius**2
            ai, aj = 2 * e @ mds[i], -2 * e @ mds[j]
            b = -gain * h**3 - min(ai @ c for c in corners) - min(aj @ c for c in corners)
            rows.append(
                -_row(nv, [(2 * i, ai[0]), (2 * i + 1, ai[1]), (2 * j, aj[0]), (2 * j + 1, aj[1])])
            )
            rhs.append(-b)
    for i in range(n):
        for o in obstacles.T:
            e = p[:, i] - o
            h = e @ e - radius**2
            a = 2 * e @ mds[i]
            rows.append(-_row(nv, [(2 * i, a[0]), (2 * i + 1, a[1])]))
            rhs.append(gain * h**3 + min(a @ c for c in corners))
    for k in range(2 * n):
        rows += [_row(nv, [(k, 1)]), _row(nv, [(k, -1)])]
        rhs += [wlim, wlim]
    if boundary is not None:
        xmin, xmax, ymin, ymax = boundary
        for k in range(n):
            mx, my = mds[k]
            rows += [
                _row(nv, [(2 * k, my[0]), (2 * k + 1, my[1])]),
                _row(nv, [(2 * k, -my[0]), (2 * k + 1, -my[1])]),
                _row(nv, [(2 * k, mx[0]), (2 * k + 1, mx[1])]),
                _row(nv, [(2 * k, -mx[0]), (2 * k + 1, -mx[1])]),
            ]
            rhs += [
                0.4 * gain * (ymax - radius / 2 - p[1, k]) ** 3,
                0.4 * gain * (p[1, k] - ymin - radius / 2) ** 3,
                0.4 * gain * (xmax - radius / 2 - p[0, k]) ** 3,
                0.4 * gain * (p[0, k] - xmin - radius / 2) ** 3,
            ]
    lblk = np.kron(np.eye(n), np.diag([1.0, ell]) @ dmat)
    w_hat = np.concatenate([np.linalg.solve(dmat, dxu[:, k]) for k in range(n)])
    status, z = _solve_ref(lambda z: cp.sum_squares(lblk @ (z - w_hat)), nv, rows, rhs)
    if z is None:
        return status, None, None
    w = z.reshape(n, 2).T
    return status, dmat @ w, r * w


# ---------------------------------------------------------------------------
# strategies
# ---------------------------------------------------------------------------


@st.composite
def scenes(draw, max_n=7, min_n=1):
    n = draw(st.integers(min_n, max_n))
    spread = draw(st.sampled_from([0.35, 0.7, 1.4]))
    cx = draw(st.floats(-0.2, 0.2))
    pos = draw(hnp.arrays(float, (2, n), elements=st.floats(-1, 1)))
    pos = pos * np.array([[spread], [spread * 0.65]]) + np.array([[cx], [0.0]])
    theta = draw(hnp.arrays(float, (1, n), elements=st.floats(-np.pi, np.pi)))
    nominal = draw(hnp.arrays(float, (2, n), elements=st.floats(-0.3, 0.3)))
    return pos, theta, nominal


def _separated(points, min_gap=1e-3):
    """Barrier points pairwise at least ``min_gap`` m apart. Closer points make the QP ask
    for separation speeds of km/s (v1, no speed bound), where OSQP may report
    infeasibility that an interior-point method does not; those stop the robots, which is
    covered by the failure tests below."""
    n = points.shape[1]
    if n < 2:
        return True
    i, j = np.triu_indices(n, 1)
    return bool(np.min(np.hypot(*(points[:, i] - points[:, j]))) >= min_gap)


def _close(ours, ref, scale=1.0):
    tol = ATOL_U * scale + RTOL_U * np.max(np.abs(ref), initial=0.0)
    return np.max(np.abs(ours - ref), initial=0.0) <= tol, np.max(np.abs(ours - ref), initial=0.0)


def _run(f, *args):
    """Call a certificate; return (output, failed?) with the failure counter."""
    before = sum(diagnostics.barrier_failures().values())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        out = f(*args)
    return out, sum(diagnostics.barrier_failures().values()) > before


def _compare(status, ours, ref, failed, scale=1.0, *, always_feasible=False):
    """``always_feasible``: v1 SI-type QPs have no speed rows, and u_a = c·x_a with c large
    satisfies every pair row whenever no two points coincide, so an "infeasible" reference
    is a numerical artefact there (it happens for the 1e6 unsafe gain, which asks for
    km/s separations) and nothing can be concluded from it."""
    if always_feasible and status == "infeasible":
        assume(False)
    if status == "optimal":
        assert not failed, "certificate reported a failure where the reference QP is solved"
        ok, err = _close(ours, ref, scale)
        assert ok, f"deviation from the reference QP: {err:.3e}"
    elif status == "infeasible":
        assert failed, "reference QP is infeasible but the certificate did not report it"
        assert np.all(ours == 0.0), "failure must command zeros"
    else:  # inaccurate reference: nothing to compare against
        assume(False)


# Derandomized: the same examples every run, so a run of the suite is reproducible.
# (Hypothesis also draws literals from the code under test, so the examples change
# when that code does.) A random search found the near-degenerate scene of
# test_v2_si_matches_reference_on_a_degenerate_scene below.
SETTINGS = settings(max_examples=25, derandomize=True)


# ---------------------------------------------------------------------------
# v1 SI
# ---------------------------------------------------------------------------


@SETTINGS
@given(scenes(), st.sampled_from(["plain", "boundary", "unsafe"]))
def test_v1_si_matches_reference(scene, kind):
    pos, _, nominal = scene
    if kind == "plain":
        f = bc.create_single_integrator_barrier_certificate()
        kw = {}
    elif kind == "boundary":
        f = bc.create_single_integrator_barrier_certificate_with_boundary()
        kw = {"boundary": (-1.6, 1.6, -1.0, 1.0)}
    else:
        f = bc.create_single_integrator_barrier_certificate2()
        kw = {"unsafe_gain": 1e6}
    assume(_separated(pos))
    status, ref = ref_si(_prescale(nominal), pos, 100, 0.17, **kw)
    ours, failed = _run(f, nominal.copy(), pos.copy())
    _compare(status, ours, ref, failed, always_feasible=kind != "boundary")


# ---------------------------------------------------------------------------
# v2 SI
# ---------------------------------------------------------------------------

#: Where the server's answer is taken (below), it is the interior-point solver's, which
#: agrees with cvxopt's to about 1e-9 m/s (test_rps_solve_qp_cvxopt.py states 1e-7).
SERVER_ATOL = 1e-6


def _server_answer(dxi, pts, gain, radius, **kw):
    """The official v2 certificate's point where the exact QP is infeasible, or None.

    cvxopt ends "optimal" on some infeasible problems (rows met to 1e-2 of max(1, ‖b‖),
    or a diverging dual passing its relative-gap test); the server then moves the
    robots, and so does rps_compat, unless that point leaves the speed octagon by more
    than 1 %, or two points coincide (documented in barrier_certificates and _ipm)."""
    from cvxopt_reference import official_solve_qp

    rows, rhs = si_rows(pts, gain, radius, **kw)
    a_mat, b = np.array(rows), np.array(rhs)
    n = pts.shape[1]
    i, j = np.triu_indices(n, 1)
    if np.any(np.hypot(*(pts[:, i] - pts[:, j])) < bc.COINCIDENT):
        return None  # points on one spot: cvxopt's verdict is rounding (see _ipm)
    u = official_solve_qp(pts.shape[1], dxi, a_mat, b)
    if u is None:
        return None
    octagon = slice(len(rows) - 8 * pts.shape[1], None)  # si_rows puts them last
    if np.max(a_mat[octagon] @ u.reshape(-1, order="F") - b[octagon]) > 1e-2 * max(b[octagon]):
        return None
    return u


#: Robots 0 and 1 1e-103 m apart: a pair row of 1e-103 coefficients (found by Hypothesis).
_ONE_SPOT = (
    np.array([[2.86336332e-103, 0.0, 0.35], [0.2275, 0.2275, 0.2275]]),
    np.zeros((1, 3)),
    np.zeros((2, 3)),
)


@SETTINGS
@given(scenes(min_n=2), st.booleans())
@example(_ONE_SPOT, True)
def test_v2_si_matches_reference(scene, boundary):
    pos, theta, nominal = scene
    if boundary:
        f = bc.create_si_barrier_certificate_with_boundary()
        kw = dict(boundary=(-1.7, 1.7, -1.1, 1.1), octagon=_octagon(0.2, False))
    else:
        f = bc.create_si_barrier_certificate()
        kw = dict(octagon=_octagon(0.2, True))
    status, ref = ref_si(nominal, pos, 100, 0.15, **kw)
    # x may have more than 2 rows in v2: only rows 0-1 count
    ours, failed = _run(f, nominal.copy(), np.vstack([pos, theta]))
    if status == "infeasible":
        server = _server_answer(nominal, pos, 100, 0.15, **kw)
        if server is not None:
            assert not failed, "the server moves the robots here; the certificate stopped them"
            assert np.allclose(ours, server, atol=SERVER_ATOL)
            return
    _compare(status, ours, ref, failed)


# ---------------------------------------------------------------------------
# unicycle (v1, v2)
# ---------------------------------------------------------------------------


def _uni_nominal(nominal):
    return np.vstack([nominal[0], 10 * nominal[1]])  # v in ±0.3 m/s, ω in ±3 rad/s


@SETTINGS
@given(scenes(), st.sampled_from(["plain", "boundary", "unsafe"]))
def test_v1_unicycle_matches_reference(scene, kind):
    pos, theta, nominal = scene
    poses = np.vstack([pos, theta])
    dxu = _uni_nominal(nominal)
    ell = 0.05
    dxi = _prescale(_point_vel(dxu, poses, ell))
    pts = _points(poses, ell)
    assume(_separated(pts))
    if kind == "plain":
        f = bc.create_unicycle_barrier_certificate()
        status, u = ref_si(dxi, pts, 100, 0.17)
    elif kind == "boundary":
        f = bc.create_unicycle_barrier_certificate_with_boundary()
        status, u = ref_si(dxi, pts, 100, 0.17, boundary=(-1.6, 1.6, -1.0, 1.0))
    else:
        f = bc.create_unicycle_barrier_certificate2()
        status, u = ref_si(dxi, pts, 500, 0.17, unsafe_gain=1e6)
    ours, failed = _run(f, dxu.copy(), poses.copy())
    if status == "optimal":
        ref = _back(u, poses, ell, clip=np.pi)
        # compare point velocities where ω is not clipped, (v, ω) otherwise
        _compare(status, ours, ref, failed, scale=1 / ell)
    else:
        _compare(status, ours, None, failed, always_feasible=kind != "boundary")


@SETTINGS
@given(scenes(), st.booleans(), st.integers(0, 3))
def test_v2_unicycle_matches_reference(scene, boundary, n_obstacles):
    pos, theta, nominal = scene
    n = pos.shape[1]
    assume(n >= 2)
    poses = np.vstack([pos, theta])
    dxu = _uni_nominal(nominal)
    if boundary:
        ell, rad, gain = 0.03, 0.18, 150
        obs = np.array([[0.0, 0.6, -0.9], [0.3, -0.4, 0.0]])[:, :n_obstacles]
        f = bc.create_uni_barrier_certificate_with_boundary()
        pts = np.hstack([_points(poses, ell), obs])
        dxi = np.hstack([_point_vel(dxu, poses, ell), np.zeros_like(obs)])
        status, u = ref_si(
            dxi, pts, gain, rad, boundary=(-1.6, 1.6, -1.0, 1.0), octagon=_octagon(0.2, False)
        )
        ours, failed = _run(f, dxu.copy(), poses.copy(), obs if n_obstacles else None)
        kw = dict(boundary=(-1.6, 1.6, -1.0, 1.0), octagon=_octagon(0.2, False))
    else:
        ell, rad, gain = 0.05, 0.25, 100
        f = bc.create_uni_barrier_certificate()
        pts, dxi = _points(poses, ell), _point_vel(dxu, poses, ell)
        kw = dict(octagon=_octagon(0.2, True))
        status, u = ref_si(dxi, pts, gain, rad, **kw)
        ours, failed = _run(f, dxu.copy(), poses.copy())
    if status == "infeasible":
        server = _server_answer(dxi, pts, gain, rad, **kw)
        if server is not None:
            assert not failed, "the server moves the robots here; the certificate stopped them"
            assert np.allclose(_point_vel(ours, poses, ell), server[:, :n], atol=SERVER_ATOL)
            return
    if status == "optimal":
        _compare(status, ours, _back(u[:, :n], poses, ell), failed, scale=1 / ell)
    else:
        _compare(status, ours, None, failed)


# ---------------------------------------------------------------------------
# differential drive (v1)
# ---------------------------------------------------------------------------


@SETTINGS
@given(scenes(max_n=6), st.booleans(), st.integers(0, 3))
def test_v1_differential_drive_matches_reference(scene, boundary, n_obstacles):
    pos, theta, nominal = scene
    poses = np.vstack([pos, theta])
    dxu = _uni_nominal(nominal)
    obs = np.array([[0.0, 0.6, -0.9], [0.3, -0.4, 0.0]])[:, :n_obstacles]
    if boundary:
        f = bc.create_unicycle_differential_drive_barrier_certificate_with_boundary()
        status, ref, _ = ref_dd(dxu, poses, obs, boundary=(-1.6, 1.6, -1.0, 1.0))
    else:
        f = bc.create_unicycle_differential_drive_barrier_certificate()
        status, ref, _ = ref_dd(dxu, poses, obs)
    args = (dxu.copy(), poses.copy()) + ((obs,) if n_obstacles else ())
    ours, failed = _run(f, *args)
    # ω = r(φR - φL)/L amplifies wheel-speed error by 2r/L·(1/r): compare on (v, ℓω)
    if status == "optimal":
        _compare(status, ours * np.array([[1.0], [0.05]]), ref * np.array([[1.0], [0.05]]), failed)
    else:
        _compare(status, ours, None, failed)


# ---------------------------------------------------------------------------
# v2 certificates against the official solver (issue 23's look)
# ---------------------------------------------------------------------------

#: The v2 certificates return the minimiser; the official ones cvxopt's point at a 1 %
#: gap (its ``_solve_qp``). Measured on the scenes below: median 1-2e-3 m/s apart,
#: largest 1.4e-2 m/s. The verdict (a command or the all-zero stop) must be the same:
#: a certificate that stops the robots where the server moves them makes a script
#: hang here and not there.
V2_OFFICIAL_ATOL = 0.02


def _v2_scene(g, family):
    n = int(g.integers(2, 7))
    if family == "spread":
        pos = g.uniform(-0.6, 0.6, (2, n))
    elif family == "crowded":  # every pair inside the safety radius
        pos = g.uniform(-0.08, 0.08, (2, n))
    else:  # pressed against the +x wall, past the boundary rows' margin
        pos = np.vstack([g.uniform(1.45, 1.62, n), g.uniform(-0.2, 0.2, n)])
    theta = g.uniform(-np.pi, np.pi, (1, n))
    return pos, theta, g.uniform(-0.2, 0.2, (2, n))


@pytest.mark.parametrize("family", ["spread", "crowded", "pressed"])
@pytest.mark.parametrize("variant", ["si", "si_boundary", "uni", "uni_boundary"])
def test_v2_certificates_give_the_official_verdict(variant, family):
    from cvxopt_reference import official_solve_qp

    g = np.random.default_rng(2023)
    for case in range(40):
        pos, theta, nominal = _v2_scene(g, family)
        n = pos.shape[1]
        poses = np.vstack([pos, theta])
        if variant.startswith("si"):
            pts, dxi, args = pos, nominal, (nominal.copy(), poses.copy())
        else:
            ell = 0.03 if variant == "uni_boundary" else 0.05
            dxu = _uni_nominal(nominal)
            pts, dxi, args = _points(poses, ell), _point_vel(dxu, poses, ell), (dxu, poses.copy())
        if variant == "si":
            f, kw = bc.create_si_barrier_certificate(), dict(gain=100, radius=0.15, wide=True)
        elif variant == "si_boundary":
            f = bc.create_si_barrier_certificate_with_boundary()
            kw = dict(gain=100, radius=0.15, wide=False, boundary=(-1.7, 1.7, -1.1, 1.1))
        elif variant == "uni":
            f, kw = bc.create_uni_barrier_certificate(), dict(gain=100, radius=0.25, wide=True)
        else:
            f = bc.create_uni_barrier_certificate_with_boundary()
            kw = dict(gain=150, radius=0.18, wide=False, boundary=(-1.6, 1.6, -1.0, 1.0))
        wide = kw.pop("wide")
        rows, rhs = si_rows(
            pts, kw.pop("gain"), kw.pop("radius"), octagon=_octagon(0.2, wide), **kw
        )
        ref = official_solve_qp(n, dxi, np.array(rows), np.array(rhs))
        ours, failed = _run(f, *args)
        where = f"{variant}/{family} case {case}"
        assert failed == (ref is None), f"{where}: official {'fails' if ref is None else 'solves'}"
        if ref is None:
            assert np.all(ours == 0.0)
            continue
        if not variant.startswith("si"):
            ours = _point_vel(ours, poses, ell)  # compare the certified point velocities
        err = float(np.max(np.abs(ours - ref)))
        assert err <= V2_OFFICIAL_ATOL, f"{where}: {err:.2e} m/s from the official answer"


# ---------------------------------------------------------------------------
# failure path
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "factory, args",
    [
        # a 0.1 m wide corridor with r_s = 0.17: u_x <= 0.4γ(-0.035)³ < 0 <= -0.4γ(-0.035)³
        (
            lambda: bc.create_single_integrator_barrier_certificate_with_boundary(
                boundary_points=np.array([-0.05, 0.05, -1.0, 1.0])
            ),
            (np.array([[0.1], [0.0]]), np.array([[0.0], [0.0]])),
        ),
        # two robots on the same spot: the pair row reads 0 <= γ(-r²)³ < 0
        (
            bc.create_single_integrator_barrier_certificate,
            (np.array([[0.1, -0.1], [0.0, 0.0]]), np.array([[0.3, 0.3], [0.2, 0.2]])),
        ),
        # v2: two robots 2 cm apart need a separation speed the octagon does not allow
        (
            lambda: bc.create_si_barrier_certificate(barrier_gain=1e6),
            (np.array([[0.1, -0.1], [0.0, 0.0]]), np.array([[0.0, 0.02], [0.0, 0.0]])),
        ),
        # unicycle and DD: two robots with the same pose (same projected point)
        (
            bc.create_uni_barrier_certificate_with_boundary,
            (np.array([[0.1, 0.1], [0.0, 0.0]]), np.array([[0.0, 0.0], [0.0, 0.0], [0.5, 0.5]])),
        ),
        (
            bc.create_unicycle_differential_drive_barrier_certificate_with_boundary,
            (np.array([[0.1, 0.1], [0.0, 0.0]]), np.array([[0.0, 0.0], [0.0, 0.0], [0.5, 0.5]])),
        ),
    ],
)
def test_failure_warns_counts_and_stops(factory, args):
    f = factory()
    diagnostics.reset()
    with pytest.warns(RuntimeWarning, match="QP failed. Commanding zero velocities."):
        out = f(*[a.copy() for a in args])
    assert out.shape == args[0].shape
    assert np.all(out == 0.0)
    assert sum(diagnostics.barrier_failures().values()) == 1
    # the certificate recovers once the situation is solvable again
    if args[0].shape[1] == 2 and args[1].shape[0] == 2:
        fine = f(np.array([[0.1, -0.1], [0.0, 0.0]]), np.array([[-0.5, 0.5], [0.0, 0.0]]))
        assert np.allclose(fine, [[0.1, -0.1], [0.0, 0.0]], atol=1e-6)
    diagnostics.reset()


def test_failure_never_returns_nominal_for_nan_state():
    f = bc.create_uni_barrier_certificate_with_boundary()
    diagnostics.reset()
    poses = np.array([[0.0, np.nan], [0.0, 0.0], [0.0, 0.0]])
    with pytest.warns(RuntimeWarning):
        out = f(np.array([[0.1, 0.1], [0.0, 0.0]]), poses)
    assert np.all(out == 0.0)
    assert diagnostics.barrier_failures() == {"create_uni_barrier_certificate_with_boundary": 1}
    diagnostics.reset()


def test_v2_si_matches_reference_on_a_degenerate_scene():
    # Found by a random search: OSQP's polished point was accepted ~2e-3 from the
    # reference optimum here (robots inside the safety radius, lined up). The exact
    # active-set solver answers it; OSQP alone still does not, so it stays a test.
    pos = np.array([[0.35, 0.35, 0.0, 0.0, 0.35], [0.11375, 0.2275, 0.0, 0.2275, 0.0]])
    nominal = np.array([[0.0, 0.0, 0.0, 0.0, 0.0], [-0.25, -0.25, 0.0, 0.125, 0.0]])
    status, ref = ref_si(nominal, pos, 100, 0.15, octagon=_octagon(0.2, True))
    ours, failed = _run(
        bc.create_si_barrier_certificate(), nominal.copy(), np.vstack([pos, np.zeros((1, 5))])
    )
    assert status == "optimal" and not failed
    ok, err = _close(ours, ref)
    assert ok, f"deviation from the reference QP: {err:.3e}"
