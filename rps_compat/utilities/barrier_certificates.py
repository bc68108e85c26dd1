"""Barrier certificates of both Robotarium generations, solved with OSQP.

Every factory of the official ``rps.utilities.barrier_certificates`` is here with
the original signature, defaults, factory assertions (v1) and returned shapes:

v1 (2019-2025)
    ``create_single_integrator_barrier_certificate``,
    ``create_single_integrator_barrier_certificate_with_boundary``,
    ``create_single_integrator_barrier_certificate2``,
    ``create_unicycle_barrier_certificate``,
    ``create_unicycle_barrier_certificate_with_boundary``,
    ``create_unicycle_barrier_certificate2``,
    ``create_unicycle_differential_drive_barrier_certificate``,
    ``create_unicycle_differential_drive_barrier_certificate_with_boundary``.
v2 (2026)
    ``create_si_barrier_certificate``, ``create_si_barrier_certificate_with_boundary``,
    ``create_uni_barrier_certificate``, ``create_uni_barrier_certificate_with_boundary``
    and the private ``_solve_qp(N, vhat, A, b)`` that one v2 example uses.

As in v1, the module star-imports :mod:`rps_compat.utilities.transformations`.

Mathematics (identical to the originals; u_i ∈ R² is robot i's velocity, e = x_i - x_j,
h = ‖e‖² - r_s², γ the barrier gain):

- objective min ‖u - û‖² (SI) or min Σ (v_i - v̂_i)² + ℓ²(ω_i - ω̂_i)² (differential drive);
- pair rows -2eᵀ(u_i - u_j) <= γh³ (v1 ``...2``: gain ``unsafe_barrier_gain`` where h < 0);
- boundary rows ±u_x, ±u_y <= 0.4γ(distance to the wall - r_s/2)³;
- v1 SI: û pre-scaled to ``magnitude_limit`` (in the caller's array, as the original
  does), no speed bound inside the QP; v2: the 8-face speed octagon, +x face at m in
  ``create_si_barrier_certificate`` and m·cos(π/8) elsewhere;
- unicycle variants certify the point ℓ ahead of each robot (v1 radius r_s + ℓ, ω
  clipped to ±π on the way back; v2 radius r_s + 2ℓ, no clip);
- differential drive: the robust pair/obstacle rows of the original with the disturbance
  box ±d and the wheel box ±``wheel_vel_limit``, on the wheel speeds w (solved in the
  equivalent coordinates z = (v, ℓω), where the objective is ‖z - ẑ‖²).

Two one-sided rows with opposite normals are passed to OSQP as one two-sided row
(the same feasible set).

What is certified, exactly: after the certified command, the barrier inequality holds
for the barrier's points (the robots' positions for SI variants, the projected points
for unicycle and differential-drive variants) and the barrier's radius (the inner
radius listed above); the boundary rows keep those points inside the boundary shrunk
by r_s/2. The simulator's collision check (offset 0.025 m, 0.135 m) and boundary
check (centre strictly inside the arena) are separate: the v2 unicycle boundary defaults
(0.18 on points 0.03 ahead) imply >= 0.17 m between the collision-check points, but the
v1 unicycle defaults (0.17 on points 0.05 ahead) imply only 0.12 m < 0.135 m, so a v1
head-on encounter can be counted as a collision while the barrier holds (as upstream).

Differences from the originals (documented on purpose):

- **Solver.** An exact dual active-set method (:mod:`rps_compat.utilities._active_set`,
  warm-started from the previous call's active set, its answer accepted only after a
  KKT test to 1e-9), with OSQP as the fallback, instead of cvxopt at reltol 1e-2: the
  returned input is the QP's minimiser (to rounding; to about 1e-8 m/s when OSQP
  answers), not a 1 % answer. Pairs of points less than ``COINCIDENT`` = 1e-9 m apart
  count as on one spot (an unsatisfiable row 0 <= γh³ < 0: the robots stop, where a
  solver's verdict would be rounding). Each OSQP solve first runs OSQP at a loose
  tolerance with polishing and accepts the point only if it passes an independent KKT
  test (stationarity, feasibility, complementarity to 1e-9); otherwise OSQP continues to
  1e-8. If the nominal input already satisfies every row it is returned without a
  solve (it is then the minimiser). The QP is set up once per certificate object and
  robot count and updated in place (q, A values, l/u), warm-started from the previous
  call; it is set up again only when the set of pairs that may interact outgrows the
  kept sparsity pattern.
- **Except ``_solve_qp``.** The v2 helper that user scripts build their own barriers
  on answers as the original does: cvxopt's interior-point method stopped at the
  official 1 % gap (:mod:`rps_compat.utilities._ipm`), not the minimiser. Scripts rely
  on that answer's pull towards the inside of the feasible set (issue 23).
- **Far pairs.** Rows of far-apart pairs are left out of the solve: in v2 and the
  differential-drive variants only rows proven redundant by the speed-octagon or
  wheel-box rows (proofs in :meth:`_SIBarrier.solve` and :meth:`_DDBarrier.solve`); in
  v1 SI/unicycle variants, which have no speed rows, by a heuristic speed bound. In
  every variant each left-out row is checked against the returned input and, if
  violated, added and the QP solved again, so the answer is that of the full QP
  (relaxation argument in :mod:`rps_compat.utilities._qp`).
- **Failure is never silent.** v1 used whatever cvxopt returned, even unsolved; v2
  warned and returned zeros. Here, when OSQP reports infeasible or unsolved (or its
  point violates the constraints), the certificate commands **every robot to stop**
  (zeros: a stopped robot keeps every barrier value h where it is, so it cannot make
  a pair or boundary row worse), calls
  :func:`rps_compat.diagnostics.record_barrier_failure` (a RuntimeWarning whose text
  contains the v2 phrase "QP failed. Commanding zero velocities.") and the
  end-of-script report shows the count. A single robot cannot be singled out because
  infeasibility is a property of the coupled constraint set.
  v2 certificates first ask the official solver's algorithm (as ``_solve_qp``) when
  the exact solve is infeasible: cvxopt ends "optimal" on some infeasible problems
  (rows met to 1e-2 of max(1, ‖b‖), or a diverging dual passing its relative-gap
  test), and where the server moves the robots so do these certificates, with the
  server's point; they stop the robots where that point leaves the speed octagon by
  more than 1 % (large gains), and where two barrier points coincide (the server's
  verdict there is decided by rounding: :mod:`rps_compat.utilities._ipm`). The verdict
  is the server's on every case of ``tests/test_rps_barrier_qp.py``'s comparison
  (issue 23).
- **Differential-drive variants work.** Upstream the plain variant always raises
  NameError (quadprog not imported) and the ``obstacles`` argument of the boundary
  variant raises a broadcasting error; here both take ``obstacles`` as 2xM points with
  the robust obstacle rows a·w_i >= -γh³ + d‖a‖₁ of the original's mathematics. Robot
  or obstacle counts above ``max_num_robots`` / ``max_num_obstacle_points`` (which
  overflow the original's preallocated buffers) raise a ValueError naming the value.
- Single robots keep the originals' behaviour: v1 solves the (trivial) QP, so a lone
  robot is pre-scaled and, with a boundary, kept inside; v2 returns the input unchanged
  for N < 2 (so a lone robot gets neither a speed limit nor the boundary).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rps_compat import _star
from rps_compat.diagnostics import record_barrier_failure
from rps_compat.utilities import transformations as _tf
from rps_compat.utilities._ipm import FEASTOL, solve_ipm
from rps_compat.utilities._qp import PairQP, QPResult

Array = np.ndarray

#: Extra distance (m) beyond the redundancy radius for which pairs are kept in the
#: OSQP pattern, so the pattern survives several control steps (robots move at most
#: 0.2 m/s * 0.033 s = 6.6 mm per step) before it has to be set up again.
PATTERN_MARGIN = 0.06

_FAIL_TEXT = "QP failed. Commanding zero velocities."
#: A v2 certificate passes on a server answer to an infeasible QP only if it exceeds the
#: speed octagon by at most this fraction of the octagon's size (cvxopt's feastol).
SERVER_FEASTOL = FEASTOL
_NON_FINITE = QPResult(None, False, "non-finite data", "non-finite command or state")

_triu_cache: dict[int, tuple[Array, Array]] = {}


def _pairs(m: int) -> tuple[Array, Array]:
    if m not in _triu_cache:
        i, j = np.triu_indices(m, 1)
        _triu_cache[m] = (i.astype(np.int64), j.astype(np.int64))
    return _triu_cache[m]


#: Barrier points closer than this (m) are taken to be on one spot: their pair row is
#: 0·u <= γh³ < 0, which no input satisfies (the robots are stopped). Closer than this
#: the row's coefficients 2e are below rounding of everything else in the QP, and what a
#: solver answers (cvxopt's "optimal" on the server as much as ours) is decided by rounding.
COINCIDENT = 1e-9


def _offsets(x: Array, ii: Array, jj: Array) -> tuple[Array, Array]:
    """e = x_i - x_j (2, K) for every pair and ‖e‖² (K,), both exactly zero for
    coincident points."""
    e = x.take(ii, 1)  # (take: several times cheaper than x[:, ii])
    e -= x.take(jj, 1)
    d2 = e[0] * e[0] + e[1] * e[1]
    tiny = d2 < COINCIDENT * COINCIDENT
    if np.count_nonzero(tiny):  # (faster than .any() at these sizes)
        e[:, tiny] = 0.0
        d2[tiny] = 0.0
    return e, d2


_minus_inf_cache: dict[int, Array] = {}


def _minus_inf(k: int) -> Array:
    """A read-only (k,) array of -inf (the lower bounds of the one-sided pair rows)."""
    if k not in _minus_inf_cache:
        a = np.full(k, -np.inf)
        a.setflags(write=False)
        _minus_inf_cache[k] = a
    return _minus_inf_cache[k]


def _redundant_radius_rule(
    d: Array, h_rhs: Array, rhs_at: Callable[[Array], Array], lhs_per_metre: float
) -> tuple[Array, Array]:
    """Which pair rows may be left out (``needed`` is False) and which to keep in the pattern.

    A pair row reads ``g·(u_i, u_j) <= rhs`` with ``|g·(u_i, u_j)| <= K‖e‖`` for every
    input the QP allows (``K = lhs_per_metre``, derived by each caller from the speed rows
    of its variant). When ``rhs >= K‖e‖`` the row holds for every such input, so removing
    it does not change the feasible set and therefore not the answer. Far pairs have a
    large h and so a large γh³ compared with K‖e‖: these are the rows left out. Where a
    variant has no speed rows (v1 SI) K is a heuristic and exactness rests on the check
    of every left-out row after the solve (:class:`rps_compat.utilities._qp.PairQP`).

    Parameters
    ----------
    d : distances ‖e‖ (m); h_rhs : the rows' current right-hand sides;
    rhs_at : right-hand side as a function of distance (for the pattern margin);
    lhs_per_metre : K above.
    """
    needed = h_rhs < lhs_per_metre * d
    d_near = np.maximum(d - PATTERN_MARGIN, 0.0)
    keep = rhs_at(d_near) < lhs_per_metre * d
    return needed, keep


# ---------------------------------------------------------------------------
# input checks (v1 wording)
# ---------------------------------------------------------------------------


def _num(fn: str, what: str, name: str, value: object) -> None:
    assert isinstance(value, (int, float)), (
        f"In the function {fn}, the {what} ({name}) must be an integer or float. "
        f"Recieved type {type(value).__name__}."
    )


def _check_v1_factory(
    fn: str, barrier_gain, safety_radius, magnitude_limit, projection_distance=None
) -> None:
    _num(fn, "barrier gain", "barrier_gain", barrier_gain)
    _num(fn, "safe distance", "safety_radius", safety_radius)
    if projection_distance is not None:
        _num(fn, "projected point distance", "projection_distance", projection_distance)
    _num(fn, "maximum linear velocity", "magnitude_limit", magnitude_limit)
    assert barrier_gain > 0, (
        f"In the function {fn}, the barrier gain (barrier_gain) must be positive. "
        f"Recieved {barrier_gain!r}."
    )
    assert safety_radius >= 0.12, (
        f"In the function {fn}, the safe distance (safety_radius) must be greater than or "
        f"equal to the diameter of the GRITSbot (0.12 m). Recieved {safety_radius!r}."
    )
    if projection_distance is not None:
        assert projection_distance > 0, (
            f"In the function {fn}, the projected point distance (projection_distance) must "
            f"be positive. Recieved {projection_distance!r}."
        )
    assert magnitude_limit > 0, (
        f"In the function {fn}, the maximum linear velocity (magnitude_limit) must be "
        f"positive. Recieved {magnitude_limit!r}."
    )
    assert magnitude_limit <= 0.2, (
        f"In the function {fn}, the maximum linear velocity (magnitude_limit) must be less "
        f"than the max speed of the robot (0.2 m/s). Recieved {magnitude_limit!r}."
    )


def _check_v1_inputs(
    fn: str, a_name: str, a: object, a_rows: int, b_name: str, b: object, b_rows: int
) -> None:
    assert isinstance(a, np.ndarray), (
        f"In the function {fn}, the {a_name} must be a numpy array. "
        f"Recieved type {type(a).__name__}."
    )
    assert isinstance(b, np.ndarray), (
        f"In the function {fn}, the {b_name} must be a numpy array. "
        f"Recieved type {type(b).__name__}."
    )
    assert a.ndim == 2 and a.shape[0] == a_rows, (
        f"In the function {fn}, the {a_name} must be {a_rows}xN. Recieved shape {a.shape}."
    )
    assert b.ndim == 2 and b.shape[0] == b_rows, (
        f"In the function {fn}, the {b_name} must be {b_rows}xN. Recieved shape {b.shape}."
    )
    assert a.shape[1] == b.shape[1], (
        f"In the function {fn}, the {a_name} ({a.shape[1]} columns) and the {b_name} "
        f"({b.shape[1]} columns) must have the same number of columns."
    )


def _boundary_array(boundary_points: object) -> Array:
    b = np.asarray(boundary_points, dtype=float).ravel()
    if b.size != 4 or not np.all(np.isfinite(b)):
        raise ValueError(
            "boundary_points must be [x_min, x_max, y_min, y_max] (4 finite numbers, m); "
            f"got {boundary_points!r}"
        )
    return b


def _fail(name: str, res: QPResult, n: int) -> Array:
    record_barrier_failure(name, f"{_FAIL_TEXT} OSQP: {res.detail or res.status}")
    return np.zeros((2, n))


# ---------------------------------------------------------------------------
# single-integrator core (shared by every SI and unicycle certificate)
# ---------------------------------------------------------------------------


class _SIBarrier:
    """The SI barrier QP of one certificate object.

    Parameters
    ----------
    gain, radius : γ (1/s·m⁻⁴ scale) and r_s (m).
    unsafe_gain : gain used where h < 0 (v1 ``...2``), or None for ``gain`` everywhere.
    boundary : [x_min, x_max, y_min, y_max] (m) or None.
    octagon : the 8 face offsets b_k (m/s) of the speed octagon, or None (v1: no speed
        bound inside the QP).
    """

    def __init__(
        self,
        gain: float,
        radius: float,
        *,
        unsafe_gain: float | None = None,
        boundary: Array | None = None,
        octagon: Array | None = None,
    ) -> None:
        self.gain = float(gain)
        self.radius = float(radius)
        self.unsafe_gain = None if unsafe_gain is None else float(unsafe_gain)
        self.boundary = boundary
        if boundary is not None:
            # (x_min, y_min) and (x_max - r_s/2, y_max - r_s/2) as columns, for solve()
            self._b_min = np.array([[boundary[0]], [boundary[2]]])
            half = self.radius / 2
            self._b_max_half = np.array([[boundary[1] - half], [boundary[3] - half]])
        self.qp = PairQP(2.0 * np.eye(2))
        rows, lo, hi = [], [], []
        if boundary is not None:
            rows += [[1.0, 0.0], [0.0, 1.0]]
            lo += [0.0, 0.0]
            hi += [0.0, 0.0]  # filled per call
        self._n_boundary = len(rows)
        self.speed_bound: float | None = None
        self.octagon = None if octagon is None else np.asarray(octagon, dtype=float)
        if octagon is not None:
            octagon = np.asarray(octagon, dtype=float)
            ang = np.arange(8) * np.pi / 4
            for k in range(4):
                rows.append([np.cos(ang[k]), np.sin(ang[k])])
                lo.append(-octagon[k + 4])
                hi.append(octagon[k])
            self.speed_bound = _polygon_radius(ang, octagon)
        self._rows = np.array(rows, dtype=float).reshape(-1, 2)
        self._lo = np.array(lo, dtype=float)
        self._hi = np.array(hi, dtype=float)
        self._agent_cache: dict[int, tuple[Array, Array, Array]] = {}

    def _rhs(self, h: Array) -> Array:
        if self.unsafe_gain is None:
            return self.gain * (h * h * h)
        return np.where(h >= 0, self.gain, self.unsafe_gain) * h**3

    def _agent_rows(self, m: int) -> tuple[Array, Array, Array]:
        if m not in self._agent_cache:
            s = self._rows.shape[0]
            sc = np.broadcast_to(self._rows, (m, s, 2)).copy()
            # read-only: the same rows every call (the QP solver then copies them once)
            sc.setflags(write=False)
            self._agent_cache[m] = (sc, np.tile(self._lo, (m, 1)), np.tile(self._hi, (m, 1)))
        sc, sl, su = self._agent_cache[m]
        return sc, sl.copy(), su.copy()

    def solve(self, dxi: Array, x: Array) -> tuple[Array | None, QPResult]:
        """Certified 2xM velocities for nominal ``dxi`` (2xM, m/s) at points ``x`` (2xM, m)."""
        m = dxi.shape[1]
        if not (_all_finite(dxi) and _all_finite(x)):
            return None, _NON_FINITE
        ii, jj = _pairs(m)
        e, d2 = _offsets(x, ii, jj)  # (2, K), (K,)
        h = d2 - self.radius**2
        rhs = self._rhs(h)
        sc, sl, su = self._agent_rows(m)
        if self.boundary is not None:
            # rows x then y of every agent at once: -k(p - min - r/2)³ <= u <= k(max - r/2 - p)³
            # (cubes as t·t·t: np.power is several times slower for an integer exponent)
            k, half = 0.4 * self.gain, self.radius / 2
            t = (x[:2] - self._b_min) - half
            sl[:, :2] = (-k * (t * t * t)).T
            t = self._b_max_half - x[:2]
            su[:, :2] = (k * (t * t * t)).T

        # Redundant far pairs. The row is -2eᵀ(u_i - u_j) <= γh³, and
        # |2eᵀ(u_i - u_j)| <= 2‖e‖(‖u_i‖ + ‖u_j‖) <= 4‖e‖U whenever ‖u_a‖ <= U for all a.
        # * v2: the octagon rows are in every solve and bound every feasible u_a by its
        #   circumradius U, so the row is implied by them when γh³ >= 4‖e‖U.
        # * v1 (no speed rows): nothing in the QP bounds the speeds, so no row can be
        #   shown redundant before solving. (When every h >= 0 and u = 0 satisfies the
        #   boundary rows, 0 is feasible and ‖u*_a‖ <= max_a‖û_a‖ + ‖û‖ is a valid U,
        #   but at 40 robots that is ~1.5 m/s and keeps ~30 % more rows than needed.)
        #   Rows are left out with the heuristic U = 2 max_a‖û_a‖ (û is pre-scaled to
        #   <= 0.2 m/s), and the answer is made exact by the a-posteriori check in
        #   PairQP: a left-out row that the reduced minimiser violates is added and the
        #   QP solved again (relaxation argument in rps_compat.utilities._qp).
        # (Only OSQP prunes; the exact active-set method checks every row, so the rule is
        # evaluated only when OSQP runs.)
        def pattern_rows() -> tuple[Array, Array]:
            if self.speed_bound is not None:
                bound = self.speed_bound
            else:
                bound = 2.0 * float(np.sqrt(np.max(dxi[0] ** 2 + dxi[1] ** 2, initial=0.0)))
            return _redundant_radius_rule(
                np.sqrt(d2), rhs, lambda dd: self._rhs(dd**2 - self.radius**2), 4.0 * bound
            )

        ci = -2.0 * e.T
        cj = 2.0 * e.T
        rl = _minus_inf(ii.size)
        q = -2.0 * dxi.T.ravel()
        res = self.qp.solve(q, ii, jj, ci, cj, rl, rhs, pattern_rows, None, sc, sl, su)
        if not res.ok:
            if self.octagon is not None:
                return self._as_the_server(dxi, x, res)
            return None, res
        assert res.x is not None  # an ok result carries its point
        return res.x.reshape(m, 2).T.copy(), res

    def server_rows(self, x: Array) -> tuple[Array, Array]:
        """Dense ``A u <= b`` of this (v2) QP at points ``x`` (2xM) in the official layout:
        pair rows (i < j), boundary rows +y, -y, +x, -x of every robot, octagon rows."""
        if self.octagon is None:
            raise ValueError("server_rows: only a v2 certificate (with a speed octagon) has them")
        m = x.shape[1]
        ii, jj = _pairs(m)
        e, _ = _offsets(x, ii, jj)
        r = np.arange(ii.size)
        pair = np.zeros((ii.size, 2 * m))
        pair[r, 2 * ii], pair[r, 2 * ii + 1] = -2.0 * e[0], -2.0 * e[1]
        pair[r, 2 * jj], pair[r, 2 * jj + 1] = 2.0 * e[0], 2.0 * e[1]
        rows, rhs = [pair], [self._rhs(e[0] ** 2 + e[1] ** 2 - self.radius**2)]
        normals, offsets = [], []
        if self.boundary is not None:
            xmin, xmax, ymin, ymax = self.boundary
            k, half = 0.4 * self.gain, self.radius / 2
            normals += [[0.0, 1.0], [0.0, -1.0], [1.0, 0.0], [-1.0, 0.0]]
            offsets.append(
                k
                * np.vstack(
                    [ymax - half - x[1], x[1] - ymin - half, xmax - half - x[0], x[0] - xmin - half]
                )
                ** 3
            )
        ang = np.arange(8) * np.pi / 4
        oct_normals = np.column_stack([np.cos(ang), np.sin(ang)])
        for nrm, off in [
            (np.array(normals).reshape(-1, 2), offsets[0] if offsets else np.zeros((0, m))),
            (oct_normals, np.repeat(self.octagon[:, None], m, axis=1)),
        ]:
            s = nrm.shape[0]
            block = np.zeros((m, s, 2 * m))
            for a in range(m):
                block[a, :, 2 * a : 2 * a + 2] = nrm
            rows.append(block.reshape(m * s, 2 * m))
            rhs.append(off.T.ravel())
        return np.vstack(rows), np.concatenate(rhs)

    def _as_the_server(self, dxi: Array, x: Array, res: QPResult) -> tuple[Array | None, QPResult]:
        """A v2 QP that the exact solve rejects, given to the official solver's algorithm.

        cvxopt (the official v2 solver) ends "optimal" on some infeasible problems: its
        residual test accepts rows met to 1e-2 of max(1, ‖b‖), and its relative-gap
        test can pass when the dual objective diverges. The server then moves
        the robots where an exact solve stops them, and scripts meet that behaviour
        there. The certificate follows the server's verdict and returns its point,
        unless that point leaves the speed octagon by more than 1 % of its size (with a
        large gain the server's point can exceed it a hundredfold: a defect no script
        relies on; the robots are stopped instead).
        """
        assert self.octagon is not None  # solve() comes here for v2 certificates only
        m = dxi.shape[1]
        a_mat, b = self.server_rows(x)
        ipm = solve_ipm(2.0 * np.eye(2 * m), -2.0 * dxi.T.ravel(), a_mat, b)
        if ipm.status != "optimal":
            return None, res
        # the octagon rows are the last 8 per agent (server_rows)
        worst = float(np.max(a_mat[-8 * m :] @ ipm.x - b[-8 * m :]))
        if worst > SERVER_FEASTOL * float(np.max(self.octagon)):
            detail = f"{res.detail}; the server's point exceeds the speed octagon by {worst:.2e}"
            return None, QPResult(None, False, res.status, detail)
        return ipm.x.reshape(m, 2).T.copy(), QPResult(ipm.x, True, "solved as the server")


def _polygon_radius(angles: Array, offsets: Array) -> float:
    """Largest ‖u‖ over {u : (cos a_k, sin a_k)·u <= b_k} (a bounded polygon)."""
    best = 0.0
    n = angles.size
    for k in range(n):
        a1, a2 = angles[k], angles[(k + 1) % n]
        mat = np.array([[np.cos(a1), np.sin(a1)], [np.cos(a2), np.sin(a2)]])
        v = np.linalg.solve(mat, np.array([offsets[k], offsets[(k + 1) % n]]))
        best = max(best, float(np.hypot(*v)))
    return best


def _all_finite(a: Array) -> bool:
    """No NaN or inf in ``a`` (np.count_nonzero: faster than .all() on small arrays)."""
    return np.count_nonzero(np.isfinite(a)) == a.size


def _as_float(a: Array) -> Array:
    return np.asarray(a, dtype=float)


# ---------------------------------------------------------------------------
# v1 single-integrator certificates
# ---------------------------------------------------------------------------


def _v1_si_certify(name: str, core: _SIBarrier, limit: float) -> Callable[[Array, Array], Array]:
    """The v1 SI certificate's work after its input checks: pre-limit ``dxi`` (2xN, in
    place, as the original does) and solve."""

    def certify(dxi: Array, x: Array) -> Array:
        n = dxi.shape[1]
        # Pre-limit in the caller's array, as the original does (scripts may see it).
        # ‖column‖ as sqrt(x² + y²): np.linalg.norm(dxi, 2, 0) computes exactly this
        # (the sum of the two squares), through a costlier wrapper.
        norms = np.sqrt(dxi[0] * dxi[0] + dxi[1] * dxi[1])
        big = norms > limit
        if np.count_nonzero(big):
            dxi[:, big] *= limit / norms[big]
        out, res = core.solve(_as_float(dxi), _as_float(x))
        if out is None:
            return _fail(name, res, n)
        return out

    return certify


def _v1_si(
    name: str, barrier_gain, safety_radius, magnitude_limit, *, boundary=None, unsafe_gain=None
) -> Callable[[Array, Array], Array]:
    core = _SIBarrier(barrier_gain, safety_radius, unsafe_gain=unsafe_gain, boundary=boundary)
    certify = _v1_si_certify(name, core, magnitude_limit)

    def f(dxi: Array, x: Array) -> Array:
        _check_v1_inputs(
            name,
            "single-integrator velocity command (dxi)",
            dxi,
            2,
            "single-integrator robot states (x)",
            x,
            2,
        )
        return certify(dxi, x)

    # mypy does not model attributes set on a function
    f.core = core  # type: ignore[attr-defined]  # tests and benchmarks inspect it
    return f


def create_single_integrator_barrier_certificate(
    barrier_gain: float = 100, safety_radius: float = 0.17, magnitude_limit: float = 0.2
) -> Callable[[Array, Array], Array]:
    """v1 SI barrier: pair rows only; nominal pre-scaled to ``magnitude_limit`` (in place).

    Parameters
    ----------
    barrier_gain : float
        γ > 0 of the cubic class-K term γh³ (h in m²).
    safety_radius : float
        r_s >= 0.12 m between robot positions.
    magnitude_limit : float
        0 < m <= 0.2 m/s: nominal columns longer than this are scaled to it first.

    Returns
    -------
    callable
        ``f(dxi, x) -> 2xN`` certified velocities (m/s); ``dxi`` 2xN (m/s), ``x`` 2xN (m).
    """
    fn = "create_single_integrator_barrier_certificate"
    _check_v1_factory(fn, barrier_gain, safety_radius, magnitude_limit)
    return _v1_si(fn, barrier_gain, safety_radius, magnitude_limit)


def create_single_integrator_barrier_certificate_with_boundary(
    barrier_gain: float = 100,
    safety_radius: float = 0.17,
    magnitude_limit: float = 0.2,
    boundary_points: Array = np.array([-1.6, 1.6, -1.0, 1.0]),  # noqa: B008 (original default)
) -> Callable[[Array, Array], Array]:
    """v1 SI barrier plus boundary rows ±u <= 0.4γ(distance to wall - r_s/2)³.

    ``boundary_points`` = [x_min, x_max, y_min, y_max] (m). Otherwise as
    :func:`create_single_integrator_barrier_certificate`.
    """
    fn = "create_single_integrator_barrier_certificate_with_boundary"
    _check_v1_factory(fn, barrier_gain, safety_radius, magnitude_limit)
    return _v1_si(
        fn, barrier_gain, safety_radius, magnitude_limit, boundary=_boundary_array(boundary_points)
    )


def create_single_integrator_barrier_certificate2(
    barrier_gain: float = 100,
    unsafe_barrier_gain: float = 1e6,
    safety_radius: float = 0.17,
    magnitude_limit: float = 0.2,
) -> Callable[[Array, Array], Array]:
    """v1 SI barrier with gain ``unsafe_barrier_gain`` (> 0) on pairs already too close (h < 0)."""
    fn = "create_single_integrator_barrier_certificate2"
    _check_v1_factory(fn, barrier_gain, safety_radius, magnitude_limit)
    _num(fn, "unsafe barrier gain", "unsafe_barrier_gain", unsafe_barrier_gain)
    assert unsafe_barrier_gain > 0, (
        f"In the function {fn}, the unsafe barrier gain (unsafe_barrier_gain) must be "
        f"positive. Recieved {unsafe_barrier_gain!r}."
    )
    return _v1_si(fn, barrier_gain, safety_radius, magnitude_limit, unsafe_gain=unsafe_barrier_gain)


# ---------------------------------------------------------------------------
# v1 unicycle certificates (the SI certificate on points ℓ ahead)
# ---------------------------------------------------------------------------


def _v1_uni(
    name: str, barrier_gain, safety_radius, projection_distance, *, boundary=None, unsafe_gain=None
) -> Callable[[Array, Array], Array]:
    # As the original: inner radius r_s + ℓ, inner magnitude limit left at its default
    # 0.2 (``magnitude_limit`` is not forwarded), ω clipped to ±π on the way back.
    core = _SIBarrier(
        barrier_gain,
        safety_radius + projection_distance,
        unsafe_gain=unsafe_gain,
        boundary=boundary,
    )
    certify = _v1_si_certify(name, core, 0.2)
    # The maps of transformations.create_si_to_uni_mapping_v1 (ω limit π) and
    # create_uni_to_si_dynamics, written out here so that cos θ and sin θ are computed
    # once per call instead of three times: the same expressions in the same order,
    # so the same values (tests/test_rps_barrier_api.py compares them).
    ell = float(projection_distance)
    w_lim = float(np.pi)

    def f(dxu: Array, x: Array) -> Array:
        _check_v1_inputs(
            name, "unicycle velocity command (dxu)", dxu, 2, "unicycle robot states (x)", x, 3
        )
        c, s = np.cos(x[2]), np.sin(x[2])
        ec, es = ell * c, ell * s
        # the points ℓ ahead (uni_to_si_states) and their velocities (uni_to_si_dyn)
        x_si = np.empty((2, x.shape[1]))
        np.add(x[0], ec, out=x_si[0])
        np.add(x[1], es, out=x_si[1])
        dxi = np.empty((2, dxu.shape[1]))
        np.subtract(c * dxu[0], es * dxu[1], out=dxi[0])
        np.add(s * dxu[0], ec * dxu[1], out=dxi[1])
        dxi_c = certify(dxi, x_si)
        # back to (v, ω) (si_to_uni_dyn)
        out = np.empty((2, dxi_c.shape[1]))
        np.add(c * dxi_c[0], s * dxi_c[1], out=out[0])
        w = (-s * dxi_c[0] + c * dxi_c[1]) / ell
        np.minimum(w, w_lim, out=w)
        np.maximum(w, -w_lim, out=out[1])
        return out

    f.core = core  # type: ignore[attr-defined]
    return f


def create_unicycle_barrier_certificate(
    barrier_gain: float = 100,
    safety_radius: float = 0.12,
    projection_distance: float = 0.05,
    magnitude_limit: float = 0.2,
) -> Callable[[Array, Array], Array]:
    """v1 unicycle barrier: SI barrier (radius r_s + ℓ) on the points ℓ ahead.

    Returns ``f(dxu, x) -> 2xN`` (v m/s, ω rad/s) for ``dxu`` 2xN and poses ``x`` 3xN.
    ``magnitude_limit`` is checked but, as in the original, not forwarded (0.2 is used).
    """
    fn = "create_unicycle_barrier_certificate"
    _check_v1_factory(fn, barrier_gain, safety_radius, magnitude_limit, projection_distance)
    return _v1_uni(fn, barrier_gain, safety_radius, projection_distance)


def create_unicycle_barrier_certificate_with_boundary(
    barrier_gain: float = 100,
    safety_radius: float = 0.12,
    projection_distance: float = 0.05,
    magnitude_limit: float = 0.2,
    boundary_points: Array = np.array([-1.6, 1.6, -1.0, 1.0]),  # noqa: B008 (original default)
) -> Callable[[Array, Array], Array]:
    """v1 unicycle barrier with the boundary rows on the projected points."""
    fn = "create_unicycle_barrier_certificate_with_boundary"
    _check_v1_factory(fn, barrier_gain, safety_radius, magnitude_limit, projection_distance)
    return _v1_uni(
        fn,
        barrier_gain,
        safety_radius,
        projection_distance,
        boundary=_boundary_array(boundary_points),
    )


def create_unicycle_barrier_certificate2(
    barrier_gain: float = 500,
    unsafe_barrier_gain: float = 1e6,
    safety_radius: float = 0.12,
    projection_distance: float = 0.05,
    magnitude_limit: float = 0.2,
) -> Callable[[Array, Array], Array]:
    """v1 unicycle barrier built on :func:`create_single_integrator_barrier_certificate2`."""
    fn = "create_unicycle_barrier_certificate2"
    _check_v1_factory(fn, barrier_gain, safety_radius, magnitude_limit, projection_distance)
    _num(fn, "unsafe barrier gain", "unsafe_barrier_gain", unsafe_barrier_gain)
    assert unsafe_barrier_gain > 0, (
        f"In the function {fn}, the unsafe barrier gain (unsafe_barrier_gain) must be "
        f"positive. Recieved {unsafe_barrier_gain!r}."
    )
    return _v1_uni(
        fn, barrier_gain, safety_radius, projection_distance, unsafe_gain=unsafe_barrier_gain
    )


# ---------------------------------------------------------------------------
# v1 differential-drive (robust) certificates
# ---------------------------------------------------------------------------


class _DDBarrier:
    """The robust wheel-speed barrier QP (A7.7 of the API notes) of one certificate object."""

    def __init__(
        self,
        name: str,
        max_num_obstacle_points,
        max_num_robots,
        disturbance,
        wheel_vel_limit,
        base_length,
        wheel_radius,
        projection_distance,
        barrier_gain,
        safety_radius,
        boundary: Array | None,
    ) -> None:
        self.name = name
        self.max_obstacles = int(max_num_obstacle_points)
        self.max_robots = int(max_num_robots)
        self.d = float(disturbance)
        self.w_lim = float(wheel_vel_limit)
        self.ell = float(projection_distance)
        self.gain = float(barrier_gain)
        self.radius = float(safety_radius)
        self.boundary = boundary
        r, base = float(wheel_radius), float(base_length)
        # (v, ω) = D w for wheel speeds w = (φL, φR). The QP is solved in the scaled
        # unicycle coordinates z = (v, ℓω) = B w, B = diag(1, ℓ) D: the objective
        # ‖B(w - ŵ)‖² becomes ‖z - ẑ‖² (P = 2I, well conditioned, in m/s), the point
        # velocity is ṗ = M D w = R(θ) z, and the wheel box |w| <= w_lim becomes
        # |B⁻¹ z| <= w_lim. A linear change of variables: the same QP.
        self.D = np.array([[r / 2, r / 2], [-r / base, r / base]])
        self.B = np.diag([1.0, self.ell]) @ self.D
        self.B_inv = np.linalg.inv(self.B)
        self.qp = PairQP(2.0 * np.eye(2))
        # ‖a‖₁ for a = 2eᵀ M_i D = 2eᵀ R_i B: for the unit vector w = R_iᵀe/‖e‖,
        # ‖wᵀB‖₁ = |w₁r/2 - w₂ℓr/L| + |w₁r/2 + w₂ℓr/L| = 2 max(|w₁|r/2, |w₂|ℓr/L)
        # <= max(r, 2ℓr/L) = c, so ‖a‖₁ <= 2‖e‖c whatever the heading.
        self.c = max(r, 2 * self.ell * r / base)

    def solve(self, dxu: Array, x: Array, obstacles: Array) -> tuple[Array | None, QPResult]:
        n = dxu.shape[1]
        if not (np.isfinite(dxu).all() and np.isfinite(x).all() and np.isfinite(obstacles).all()):
            return None, _NON_FINITE
        cos, sin = np.cos(x[2]), np.sin(x[2])
        p = np.vstack([x[0] + self.ell * cos, x[1] + self.ell * sin])
        rot = np.empty((n, 2, 2))
        rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1] = cos, -sin, sin, cos
        ii, jj = _pairs(n)
        e = p[:, ii] - p[:, jj]
        # row a_i·w_i + a_j·w_j >= ..., written on z: coefficients g = a B⁻¹ = ±2eᵀR
        g_i = 2.0 * np.einsum("dk,kdc->kc", e, rot[ii])
        g_j = -2.0 * np.einsum("dk,kdc->kc", e, rot[jj])
        d2 = e[0] ** 2 + e[1] ** 2
        h = d2 - self.radius**2
        # min over the 4 disturbance corners (±d, ±d) of a·δ is -d‖a‖₁, a = g B
        l1 = np.abs(g_i @ self.B).sum(1) + np.abs(g_j @ self.B).sum(1)
        rl = -self.gain * h**3 + self.d * l1
        ri, rj, ci, cj = ii, jj, g_i, g_j
        k_per_metre = 4.0 * (self.w_lim + self.d) * self.c
        m_obs = obstacles.shape[1]
        per_metre: Array | float  # per row with obstacles, one value without
        if m_obs:
            oi = np.repeat(np.arange(n), m_obs)
            oo = np.tile(np.arange(m_obs), n)
            eo = p[:, oi] - obstacles[:, oo]
            g_o = 2.0 * np.einsum("dk,kdc->kc", eo, rot[oi])
            ho = eo[0] ** 2 + eo[1] ** 2 - self.radius**2
            rl_o = -self.gain * ho**3 + self.d * np.abs(g_o @ self.B).sum(1)
            ri = np.concatenate([ii, oi])
            rj = np.concatenate([jj, np.full(oi.size, -1, dtype=np.int64)])
            ci = np.vstack([g_i, g_o])
            cj = np.vstack([g_j, np.zeros_like(g_o)])
            rl = np.concatenate([rl, rl_o])
            d = np.sqrt(np.concatenate([d2, eo[0] ** 2 + eo[1] ** 2]))
            hh = np.concatenate([h, ho])
            # a robot-obstacle row has one moving side: half the pair bound
            per_metre = np.concatenate(
                [np.full(ii.size, k_per_metre), np.full(oi.size, k_per_metre / 2)]
            )
        else:
            d = np.sqrt(d2)
            hh = h
            per_metre = k_per_metre
        ru = np.full(rl.size, np.inf)
        # Redundant rows. A row a_i·w_i + a_j·w_j >= -γh³ + d(‖a_i‖₁ + ‖a_j‖₁) holds for
        # every wheel vector in the box |w| <= w_lim (rows always in the solve) when
        # γh³ >= (w_lim + d)(‖a_i‖₁ + ‖a_j‖₁), because a·w >= -w_lim‖a‖₁ on the box; with
        # the heading-free bound ‖a‖₁ <= 2‖e‖c this holds when γh³ >= 4(w_lim + d)c‖e‖
        # (2(w_lim + d)c‖e‖ for an obstacle row). Such a row is implied by the box rows,
        # so leaving it out changes neither the feasible set nor the answer.
        gam = self.gain
        needed = gam * hh**3 < per_metre * d
        d_near = np.maximum(d - PATTERN_MARGIN, 0.0)
        keep = gam * (d_near**2 - self.radius**2) ** 3 < per_metre * d

        s_rows = 2 + (2 if self.boundary is not None else 0)
        sc = np.empty((n, s_rows, 2))
        sl = np.empty((n, s_rows))
        su = np.empty((n, s_rows))
        sc[:, :2, :] = self.B_inv  # wheel box on w = B⁻¹ z
        sl[:, :2] = -self.w_lim
        su[:, :2] = self.w_lim
        if self.boundary is not None:
            xmin, xmax, ymin, ymax = self.boundary
            k, half = 0.4 * gam, self.radius / 2
            sc[:, 2:, :] = rot  # (ṗ_x, ṗ_y) = R z
            sl[:, 2] = -k * (p[0] - xmin - half) ** 3
            su[:, 2] = k * (xmax - half - p[0]) ** 3
            sl[:, 3] = -k * (p[1] - ymin - half) ** 3
            su[:, 3] = k * (ymax - half - p[1]) ** 3
        q = -2.0 * np.vstack([dxu[0], self.ell * dxu[1]]).T.ravel()
        res = self.qp.solve(q, ri, rj, ci, cj, rl, ru, needed, keep, sc, sl, su)
        if not res.ok:
            return None, res
        assert res.x is not None  # an ok result carries its point
        z = res.x.reshape(n, 2).T
        return np.vstack([z[0], z[1] / self.ell]), res

    def __call__(self, dxu: Array, x: Array, obstacles: Array) -> Array:
        assert isinstance(dxu, np.ndarray) and dxu.ndim == 2 and dxu.shape[0] == 2, (
            f"In the function {self.name}, dxu must be a 2xN numpy array; got "
            f"{getattr(dxu, 'shape', type(dxu).__name__)}."
        )
        assert isinstance(x, np.ndarray) and x.ndim == 2 and x.shape[0] == 3, (
            f"In the function {self.name}, x must be a 3xN numpy array; got "
            f"{getattr(x, 'shape', type(x).__name__)}."
        )
        assert dxu.shape[1] == x.shape[1], (
            f"In the function {self.name}, dxu and x must have the same number of columns."
        )
        n = dxu.shape[1]
        if n > self.max_robots:
            raise ValueError(
                f"{self.name}: {n} robots exceed max_num_robots={self.max_robots} (the original "
                "overflows its buffers); create the certificate with a larger max_num_robots"
            )
        obs = np.asarray(obstacles, dtype=float)
        if obs.size == 0:
            obs = np.zeros((2, 0))
        elif obs.ndim != 2 or obs.shape[0] != 2:
            raise ValueError(
                f"{self.name}: obstacles must be 2xM points (m); got shape {obs.shape}"
            )
        if obs.shape[1] > self.max_obstacles:
            raise ValueError(
                f"{self.name}: {obs.shape[1]} obstacle points exceed max_num_obstacle_points="
                f"{self.max_obstacles}"
            )
        out, res = self.solve(_as_float(dxu), _as_float(x), obs)
        if out is None:
            return _fail(self.name, res, n)
        return out


def create_unicycle_differential_drive_barrier_certificate(
    max_num_obstacle_points: int = 100,
    max_num_robots: int = 30,
    disturbance: float = 5,
    wheel_vel_limit: float = 12.5,
    base_length: float = 0.105,
    wheel_radius: float = 0.016,
    projection_distance: float = 0.05,
    barrier_gain: float = 150,
    safety_radius: float = 0.17,
) -> Callable[..., Array]:
    """v1 robust differential-drive barrier on wheel speeds (no boundary).

    Upstream every call raises NameError; this one works. ``robust_barriers(dxu, x,
    obstacles=np.empty(0))``: ``dxu`` 2xN (v m/s, ω rad/s), ``x`` 3xN poses, ``obstacles``
    2xM points (m) or empty; returns the certified 2xN (v, ω). The barrier holds for the
    points ℓ ahead at radius ``safety_radius`` against a wheel-speed disturbance box of
    ±``disturbance`` rad/s; wheels stay within ±``wheel_vel_limit`` rad/s.
    """
    core = _DDBarrier(
        "create_unicycle_differential_drive_barrier_certificate",
        max_num_obstacle_points,
        max_num_robots,
        disturbance,
        wheel_vel_limit,
        base_length,
        wheel_radius,
        projection_distance,
        barrier_gain,
        safety_radius,
        None,
    )

    def robust_barriers(dxu: Array, x: Array, obstacles: Array = np.empty(0)) -> Array:  # noqa: B008
        return core(dxu, x, obstacles)

    robust_barriers.core = core  # type: ignore[attr-defined]
    return robust_barriers


def create_unicycle_differential_drive_barrier_certificate_with_boundary(
    max_num_obstacle_points: int = 100,
    max_num_robots: int = 30,
    disturbance: float = 5,
    wheel_vel_limit: float = 12.5,
    base_length: float = 0.105,
    wheel_radius: float = 0.016,
    projection_distance: float = 0.05,
    barrier_gain: float = 150,
    safety_radius: float = 0.17,
    boundary_points: Array = np.array([-1.6, 1.6, -1.0, 1.0]),  # noqa: B008 (original default)
) -> Callable[..., Array]:
    """v1 robust differential-drive barrier with boundary rows on the projected points.

    As :func:`create_unicycle_differential_drive_barrier_certificate` plus, per robot,
    ±ṗ_x, ±ṗ_y <= 0.4γ(distance to wall - r_s/2)³ (no robustness margin, as the original).
    The ``obstacles`` argument works here (upstream it raises a broadcasting error).
    """
    core = _DDBarrier(
        "create_unicycle_differential_drive_barrier_certificate_with_boundary",
        max_num_obstacle_points,
        max_num_robots,
        disturbance,
        wheel_vel_limit,
        base_length,
        wheel_radius,
        projection_distance,
        barrier_gain,
        safety_radius,
        _boundary_array(boundary_points),
    )

    def robust_barriers(dxu: Array, x: Array, obstacles: Array = np.empty(0)) -> Array:  # noqa: B008
        return core(dxu, x, obstacles)

    robust_barriers.core = core  # type: ignore[attr-defined]
    return robust_barriers


# ---------------------------------------------------------------------------
# v2
# ---------------------------------------------------------------------------


def _octagon(m: float, *, wide_plus_x: bool) -> Array:
    b = np.full(8, m * np.cos(np.pi / 8))
    if wide_plus_x:
        b[0] = m
    return b


def _solve_qp(N: int, vhat: Array, A: Array, b: Array) -> Array | None:  # noqa: N803
    """v2 private helper: min ‖v - vhat‖² s.t. A v <= b, v = vec(2xN) column-major.

    Solved as the original solves it, not to optimality: the interior-point method and
    stopping rule of cvxopt at the official settings (1 % relative gap, feasibility
    1e-2, 50 iterations; :mod:`rps_compat.utilities._ipm`). Scripts built on this
    helper can rely on that answer's bias towards the inside of the feasible set (the
    official distance-sensor example leaves symmetric dead points by it; issue 23).

    Returns the 2xN point when the solver ends "optimal", else None (as the original);
    a failure is also counted in :mod:`rps_compat.diagnostics`.

    Raises
    ------
    ValueError
        When A is not K x 2N or b does not have K entries (the original returns None).
    """
    n_vars = 2 * int(N)
    vhat = np.asarray(vhat, dtype=float)
    a_mat = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float).ravel()
    if vhat.size != n_vars or a_mat.ndim != 2 or a_mat.shape != (b.size, n_vars):
        raise ValueError(
            f"_solve_qp: vhat must have 2N = {n_vars} entries, A must be K x {n_vars} and b "
            f"K entries; got vhat {vhat.shape}, A {a_mat.shape}, b {b.shape}"
        )
    q = -2.0 * vhat.reshape(-1, order="F")
    if not (np.isfinite(q).all() and np.isfinite(a_mat).all() and not np.isnan(b).any()):
        reason = "non-finite vhat, A or b"
    else:
        res = solve_ipm(2.0 * np.eye(n_vars), q, a_mat, b)
        if res.status == "optimal":
            return res.x.reshape(2, int(N), order="F")
        reason = f"interior point ended '{res.status}' ({res.reason})"
    record_barrier_failure("_solve_qp", f"{_FAIL_TEXT} {reason}")
    return None


def _v2_si(name: str, core: _SIBarrier) -> Callable[[Array, Array], Array]:
    def barrier_certificate(dxi: Array, x: Array) -> Array:
        n = dxi.shape[1]
        if n < 2:
            return dxi
        out, res = core.solve(np.array(dxi, dtype=float), np.asarray(x, dtype=float)[:2])
        if out is None:
            return _fail(name, res, n)
        return out

    barrier_certificate.core = core  # type: ignore[attr-defined]
    return barrier_certificate


def create_si_barrier_certificate(
    safety_radius: float = 0.15, barrier_gain: float = 100.0, magnitude_limit: float = 0.2
) -> Callable[[Array, Array], Array]:
    """v2 SI barrier: pair rows plus the speed octagon (+x face at m, others m·cos(π/8)).

    Returns ``barrier_certificate(dxi, x) -> 2xN`` (m/s); ``x`` 2xN or larger (rows 0-1
    used). N < 2: ``dxi`` is returned unchanged, as the original.
    """
    core = _SIBarrier(
        barrier_gain, safety_radius, octagon=_octagon(magnitude_limit, wide_plus_x=True)
    )
    return _v2_si("create_si_barrier_certificate", core)


def create_si_barrier_certificate_with_boundary(
    safety_radius: float = 0.15,
    barrier_gain: float = 100.0,
    magnitude_limit: float = 0.2,
    boundary_points: Array | None = None,
) -> Callable[[Array, Array], Array]:
    """v2 SI barrier with boundary rows and the octagon at m·cos(π/8) on all faces.

    ``boundary_points`` None means [-1.7, 1.7, -1.1, 1.1] (m), as the original.
    """
    if boundary_points is None:
        boundary_points = np.array([-1.7, 1.7, -1.1, 1.1])
    core = _SIBarrier(
        barrier_gain,
        safety_radius,
        boundary=_boundary_array(boundary_points),
        octagon=_octagon(magnitude_limit, wide_plus_x=False),
    )
    return _v2_si("create_si_barrier_certificate_with_boundary", core)


def create_uni_barrier_certificate(
    barrier_gain: float = 100.0,
    safety_radius: float = 0.15,
    projection_distance: float = 0.05,
    velocity_magnitude_limit: float = 0.2,
) -> Callable[[Array, Array], Array]:
    """v2 unicycle barrier: :func:`create_si_barrier_certificate` at radius r_s + 2ℓ on the
    points ℓ ahead, ``velocity_magnitude_limit`` forwarded, mapped back without ω clip.

    Returns ``barrier_unicycle(dxu, x) -> 2xN`` (v m/s, ω rad/s).
    """
    name = "create_uni_barrier_certificate"
    ell = projection_distance
    core = _SIBarrier(
        barrier_gain,
        safety_radius + 2 * ell,
        octagon=_octagon(velocity_magnitude_limit, wide_plus_x=True),
    )
    si_to_uni, uni_to_si = _tf.create_si_to_uni_mapping_v2(projection_distance=ell)
    uni_to_si_dyn, _ = _tf.create_uni_to_si_mapping(projection_distance=ell)

    def barrier_unicycle(dxu: Array, x: Array) -> Array:
        n = dxu.shape[1]
        if n < 2:
            return dxu
        out, res = core.solve(uni_to_si_dyn(dxu, x), uni_to_si(x))
        if out is None:
            return _fail(name, res, n)
        return si_to_uni(out, x)

    barrier_unicycle.core = core  # type: ignore[attr-defined]
    return barrier_unicycle


def create_uni_barrier_certificate_with_boundary(
    safety_radius: float = 0.12,
    barrier_gain: float = 150.0,
    projection_distance: float = 0.03,
    velocity_magnitude_limit: float = 0.2,
    boundary_points: Array | None = None,
) -> Callable[..., Array]:
    """v2 unicycle barrier with boundary: :func:`create_si_barrier_certificate_with_boundary`
    at radius r_s + 2ℓ (0.18 m by default) on the points ℓ ahead.

    ``boundary_points`` None means [-1.6, 1.6, -1.0, 1.0] (m). The returned
    ``barrier_unicycle(dxu, x, obstacles=None)`` takes ``obstacles`` as 2xM points (m),
    appended as extra agents with nominal velocity 0 that are themselves subject to the
    pair, boundary and octagon rows (as the original); their velocities are discarded.
    """
    name = "create_uni_barrier_certificate_with_boundary"
    if boundary_points is None:
        boundary_points = np.array([-1.6, 1.6, -1.0, 1.0])
    ell = projection_distance
    core = _SIBarrier(
        barrier_gain,
        safety_radius + 2 * ell,
        boundary=_boundary_array(boundary_points),
        octagon=_octagon(velocity_magnitude_limit, wide_plus_x=False),
    )
    si_to_uni, uni_to_si = _tf.create_si_to_uni_mapping_v2(projection_distance=ell)
    uni_to_si_dyn, _ = _tf.create_uni_to_si_mapping(projection_distance=ell)

    def barrier_unicycle(dxu: Array, x: Array, obstacles: Array | None = None) -> Array:
        n = dxu.shape[1]
        if n < 2:
            return dxu
        pts = uni_to_si(x)
        dxi = uni_to_si_dyn(dxu, x)
        if obstacles is not None and np.size(obstacles):
            obs = np.asarray(obstacles, dtype=float)
            if obs.ndim != 2 or obs.shape[0] != 2:
                raise ValueError(f"{name}: obstacles must be 2xM points (m); got shape {obs.shape}")
            pts = np.hstack([pts, obs])
            dxi = np.hstack([dxi, np.zeros_like(obs)])
        out, res = core.solve(dxi, pts)
        if out is None:
            return _fail(name, res, n)
        return si_to_uni(out[:, :n], x)

    barrier_unicycle.core = core  # type: ignore[attr-defined]
    return barrier_unicycle


def __getattr__(name: str):
    # ``__all__`` (what a star import gives) depends on the importing script's
    # generation, and the official module's own imports resolve lazily: see _star.
    return _star.module_getattr(__name__, name)
