"""Dense primal-dual interior-point QP solver with the official v2 ``_solve_qp`` settings.

The official v2 ``rps.utilities.barrier_certificates._solve_qp`` hands
``min ½ xᵀPx + qᵀx s.t. Gx <= h`` to cvxopt's ``solvers.qp`` with the process-wide
options reltol = feastol = 1e-2 and at most 50 iterations, and returns the point only
when cvxopt reports "optimal". Such an answer is not the minimiser: it is an interior
point that stopped at a 1 % duality gap, pulled towards the middle of the feasible set
by every constraint, active or not. Scripts can depend on that. The official
``sensors/distance_sensor_avoidance.py`` is one (issue 23): driving straight at an
obstacle on a line of symmetry, the exact minimiser has no sideways component and the
robot creeps towards a dead point for ever, while the interior point always has a
little (1e-7 to 1e-4 m/s, from the inactive rows) and the robot slides round.

:func:`solve_ipm` runs the algorithm that cvxopt documents for ``coneqp`` on the
nonnegative orthant (Vandenberghe, "The CVXOPT linear and quadratic cone program
solvers", 2010), so it stops where cvxopt stops and returns what it returns, to
rounding:

- start: the least-squares point of the KKT system with identity scaling
  (``(P + GᵀG) x = Gᵀh - q``, ``s = h - Gx``, ``z = -s``), then ``s`` and ``z``
  each shifted by ``1 - min`` when their smallest entry is not positive;
- each iteration: Nesterov-Todd scaling (for the orthant, ``W = diag(√(s/z))``), an
  affine predictor, the centring ``σ = (clip(1 - α + α² ds·dz / gap, 0, 1))³``, a
  Mehrotra corrector, and a step of 0.99 of the distance to the boundary (at most 1);
- stop before each iteration when ``pres <= feastol``, ``dres <= feastol`` and
  (``gap <= abstol`` or the relative gap is at most ``reltol``), with
  ``pres = ‖s + Gx - h‖ / max(1, ‖h‖)``, ``dres = ‖Px + q + Gᵀz‖ / max(1, ‖q‖)``,
  relative gap ``gap / -pcost`` (pcost < 0) or ``gap / dcost`` (dcost > 0);
  "unknown" after ``maxiters`` iterations, a KKT matrix that is not positive definite,
  or iterates that leave the orthant or stop being finite (where cvxopt raises).

cvxopt's ``qp`` has no infeasibility certificate: an infeasible problem ends
"unknown", so both give None. A slightly infeasible one (violation within feastol of
the scale ``max(1, ‖h‖)``) may end "optimal" with a point that violates a row by that
much, in both. One deliberate difference: a row that reads ``0 <= h`` with ``h < 0``
(coefficients zero, or below 1e-12 of the largest in G: two robots on one spot, or
closer than rounding can tell apart, give one) ends "unknown" at once. cvxopt
runs on there with a diverging dual and ends "optimal" or not, at points up to 1e11
apart, as rounding decides (cvxopt and this implementation of its algorithm disagreed
on 52 of 300 such problems), so nothing can reproduce it.

The solver is dense and small-problem oriented (one Cholesky factorisation of an
n x n matrix per iteration): the v2 helper's problems have 2N <= 44 variables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The official v2 module sets these cvxopt options at import time.
RELTOL = 1e-2
FEASTOL = 1e-2
MAXITERS = 50
_ZERO_ROW = "a row 0 <= b with b < 0 admits no point"
#: A row whose largest coefficient is below this fraction of G's largest is a zero row.
NEGLIGIBLE_ROW = 1e-12
#: cvxopt's own defaults for the options the official leaves alone.
ABSTOL = 1e-7
STEP = 0.99
EXPON = 3


@dataclass
class IPMResult:
    """Outcome of :func:`solve_ipm`.

    Attributes
    ----------
    status : str
        "optimal" or "unknown" (cvxopt's words).
    x : ndarray
        The last primal iterate (returned whatever the status, as cvxopt does).
    iterations : int
        Iterations done when the solver stopped.
    gap : float
        Duality gap sᵀz at the end.
    pres, dres : float
        Relative primal and dual residuals at the end.
    reason : str
        Why the solver stopped with "unknown" ("" when optimal).
    """

    status: str
    x: np.ndarray
    iterations: int
    gap: float
    pres: float
    dres: float
    reason: str = ""


def _inverse_pd(k: np.ndarray) -> np.ndarray:
    """K⁻¹ through the Cholesky factor (LinAlgError when K is not positive definite, where
    cvxopt's factorisation fails too). The matrices are at most 44 x 44."""
    l_inv = np.linalg.inv(np.linalg.cholesky(k))
    return l_inv.T @ l_inv


def _newton(k_inv, g_mat, d, s, z, rx, rz, bs):
    """The Newton step of the KKT system ``P dx + Gᵀdz = -rx``, ``G dx + ds = -rz``,
    ``s∘dz + z∘ds = bs``, with dz and ds eliminated (``k_inv``: (P + GᵀDG)⁻¹)."""
    dx = k_inv @ (-rx + g_mat.T @ (-d * rz - bs / s))
    dz = d * (g_mat @ dx + rz) + bs / s
    ds = (bs - s * dz) / z
    return dx, dz, ds


def _to_boundary(s, z, ds, dz) -> float:
    """1 / (the largest step that keeps s + t ds and z + t dz nonnegative), or 0."""
    return max(0.0, float((-ds / s).max()), float((-dz / z).max()))


def solve_ipm(
    p_mat: np.ndarray,
    q: np.ndarray,
    g_mat: np.ndarray,
    h: np.ndarray,
    *,
    reltol: float = RELTOL,
    feastol: float = FEASTOL,
    abstol: float = ABSTOL,
    maxiters: int = MAXITERS,
) -> IPMResult:
    """Minimise ``½ xᵀPx + qᵀx`` subject to ``Gx <= h``.

    Parameters
    ----------
    p_mat : (n, n) array
        Symmetric positive definite.
    q : (n,) array
    g_mat : (m, n) array
    h : (m,) array
    reltol, feastol, abstol, maxiters
        Stopping rule (module docstring); the defaults are the official v2 settings.

    Returns
    -------
    IPMResult
    """
    with np.errstate(all="ignore"):  # a diverging (infeasible) solve ends "unknown"
        return _solve(p_mat, q, g_mat, h, reltol, feastol, abstol, maxiters)


def unsatisfiable_rows(g_mat: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Rows ``g·x <= h`` with ``h < 0`` whose coefficients are zero to rounding.

    Two barrier points 1e-103 m apart give a pair row of 1e-103 coefficients: no
    input of reachable size satisfies it, and cvxopt's verdict on it is rounding.
    """
    size = np.abs(g_mat).max(axis=1) if g_mat.size else np.zeros(h.size)
    scale = float(size.max(initial=0.0))
    return (size <= NEGLIGIBLE_ROW * scale) & (h < 0)


def _solve(p_mat, q, g_mat, h, reltol, feastol, abstol, maxiters) -> IPMResult:
    p_mat = np.asarray(p_mat, dtype=float)
    q = np.asarray(q, dtype=float).ravel()
    g_mat = np.asarray(g_mat, dtype=float).reshape(-1, q.size)
    h = np.asarray(h, dtype=float).ravel()
    m = h.size
    if m == 0:
        x = np.linalg.solve(p_mat, -q)
        return IPMResult("optimal", x, 0, 0.0, 0.0, 0.0)
    if np.any(unsatisfiable_rows(g_mat, h)):
        # 0 <= h < 0: no point satisfies the row. cvxopt runs on and ends either way,
        # decided by rounding (its dual diverges); not reproducible, so not attempted.
        return IPMResult("unknown", np.zeros(q.size), 0, np.nan, np.nan, np.nan, _ZERO_ROW)
    gt = g_mat.T
    resx0 = max(1.0, math.sqrt(q @ q))
    resz0 = max(1.0, math.sqrt(h @ h))

    def unknown(x, it, gap, pres, dres, reason):
        return IPMResult("unknown", x, it, gap, pres, dres, reason)

    try:
        x = _inverse_pd(p_mat + gt @ g_mat) @ (gt @ h - q)
    except np.linalg.LinAlgError:
        return unknown(np.zeros(q.size), 0, np.nan, np.nan, np.nan, "singular KKT matrix")
    s = h - g_mat @ x
    z = -s
    # Shift each of s, z into the interior by 1 - min when its smallest entry is not
    # (relatively) positive; the tolerance is cvxopt's.
    for v in (s, z):
        t = -float(np.min(v))
        if t >= -1e-8 * max(math.sqrt(v @ v), 1.0):
            v += 1.0 + t
    gap = float(s @ z)

    pres = dres = np.nan
    for it in range(maxiters + 1):
        px = p_mat @ x
        rx = px + q + gt @ z
        rz = s + g_mat @ x - h
        pcost = 0.5 * float(x @ px) + float(q @ x)
        dcost = pcost + float(z @ rz) - gap
        if pcost < 0.0:
            relgap = gap / -pcost
        elif dcost > 0.0:
            relgap = gap / dcost
        else:
            relgap = None
        pres = math.sqrt(rz @ rz) / resz0
        dres = math.sqrt(rx @ rx) / resx0
        if (
            pres <= feastol
            and dres <= feastol
            and (gap <= abstol or (relgap is not None and relgap <= reltol))
        ):
            return IPMResult("optimal", x, it, gap, pres, dres)
        if it == maxiters:
            return unknown(x, it, gap, pres, dres, "maximum number of iterations reached")

        d = z / s  # W⁻² of the Nesterov-Todd scaling on the orthant
        kkt = p_mat + gt @ (d[:, None] * g_mat)
        if not np.isfinite(kkt).all():
            return unknown(x, it, gap, pres, dres, "iterates no longer finite")
        try:
            k_inv = _inverse_pd(kkt)
        except np.linalg.LinAlgError:
            return unknown(x, it, gap, pres, dres, "singular KKT matrix")

        mu = gap / m
        sz = s * z
        dx, dz, ds = _newton(k_inv, g_mat, d, s, z, rx, rz, -sz)  # affine predictor
        t = _to_boundary(s, z, ds, dz)
        step = 1.0 if t == 0.0 else min(1.0, 1.0 / t)
        sigma = min(1.0, max(0.0, 1.0 - step + float(ds @ dz) / gap * step**2)) ** EXPON
        # Mehrotra corrector: second-order term of the predictor plus centring
        dx, dz, ds = _newton(k_inv, g_mat, d, s, z, rx, rz, -sz - ds * dz + sigma * mu)
        t = _to_boundary(s, z, ds, dz)
        step = 1.0 if t == 0.0 else min(1.0, STEP / t)

        x = x + step * dx
        s = s + step * ds
        z = z + step * dz
        gap = float(s @ z)
        if not (s.min() > 0 and z.min() > 0 and math.isfinite(gap) and np.isfinite(x).all()):
            # cvxopt's scaling update takes square roots of s and z: it raises here
            return unknown(x, it + 1, gap, pres, dres, "iterates left the orthant")
    raise AssertionError("unreachable")  # pragma: no cover
