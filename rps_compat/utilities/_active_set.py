"""Exact dual active-set solver for the barrier QPs (private to :mod:`_qp`).

The barrier QPs are projections: with P = c·I (c > 0) the objective
½ c‖u‖² + qᵀu equals ½ c‖u - û‖² + const with û = -q/c, so the problem is

    minimise ½‖u - û‖²   subject to   nᵢ·u <= bᵢ  for every one-sided row i

(each two-sided row ``l <= a·u <= r`` is the two one-sided rows a·u <= r and
-a·u <= -l). Most of them are far from binding and only a few are active,
and from one control step to the next the active set rarely changes, so an
active-set method warm-started from the previous step's active set usually
needs no iteration at all.

Method (Goldfarb and Idnani's dual method, specialised to P = I). The state
is a working set W of linearly independent rows with multipliers λ_W >= 0 and
u = û - N_Wᵀλ_W, where N_W u = b_W: u minimises the objective over the rows
of W taken as equalities, so (u, λ) is dual feasible. Each iteration takes the
most violated row p and moves along z = (I - N_Wᵀ(N_W N_Wᵀ)⁻¹N_W) n_p (the
part of n_p that leaves the rows of W active), with λ_p growing and λ_W
changing by -t (N_W N_Wᵀ)⁻¹N_W n_p; the step stops where row p becomes active
(p joins W) or where a multiplier of W reaches 0 first (that row leaves W and
the step goes on). The dual objective increases strictly at every full step,
so no working set repeats and the method ends: either with no violated row
(u is then the minimiser: stationarity by construction, feasibility,
λ >= 0 and complementarity on W are the KKT conditions, which are sufficient
for a convex QP and P positive definite makes the minimiser unique), or with
a row p that no step can reduce (z = 0 and no multiplier of W decreases:
then n_p is a non-negative combination of W's normals with a contradictory
right-hand side, and the QP is infeasible).

Warm start. The previous answer's active rows, re-solved on the new data
(N_W N_Wᵀ λ_W = N_W û - b_W); rows with negative multipliers are dropped one
at a time (most negative first) until λ_W >= 0: every such state satisfies
the invariant above, so the method runs from it unchanged.

The caller accepts the answer only after an independent KKT test of the
final point (:meth:`ActiveSetQP.solve` returns None otherwise: iteration cap,
near-dependent rows, infeasibility, or rounding), and then falls back to OSQP.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dposv

Array = np.ndarray

#: A row counts as violated (and is added) above this violation, relative to
#: 1 + |b| (the row's own units): rounding in the data is ~1e-16 of that.
ADD_TOL = 1e-11
#: n_p is taken to lie in the span of the working set's normals when the squared
#: norm of its remainder is below this fraction of ‖n_p‖² (near-dependent rows).
DEPENDENT_TOL = 1e-12
#: Outer iterations before giving up (the caller then falls back to OSQP).
MAX_ITER = 200


_EMPTY = np.zeros(0)
_EMPTY.setflags(write=False)
#: Working-set layouts kept per shape (the last few working sets).
_LAYOUTS_KEPT = 8
_ONES4 = np.ones(4)
_ONES4.setflags(write=False)


def _solve_spd(g: Array, rhs: Array) -> Array | None:
    """x with g x = rhs for the Gram matrix g = N Nᵀ of independent rows (Cholesky).

    None when g is not numerically positive definite (near-dependent rows) or the
    answer is not finite. LAPACK's dposv directly: ``np.linalg.solve`` spends several
    times the factorisation's cost in its Python wrapper at these sizes (<= ~100 rows).
    """
    _, x, info = dposv(g, rhs)
    # x·x is finite only if every entry is (and |x| < 1e154: beyond that the caller
    # falls back, as for any uncertified answer)
    if info != 0 or not math.isfinite(x @ x):
        return None
    return x


class ActiveSetQP:
    """min ½‖u - û‖² over ``l <= A u <= r``, rows given per agent pair, warm-started.

    The rows are those of :meth:`rps_compat.utilities._qp.PairQP.solve`: "pair rows"
    ``rl <= ci·u_i + cj·u_j <= ru`` (``rj = -1``: single-agent row) followed by the
    agent rows ``sl <= sc·u_a <= su``, numbered in that order. The active set of
    the last successful solve is kept (as signed row numbers) for the next call
    with the same shape.
    """

    def __init__(self) -> None:
        self._shape: tuple[int, int, int] | None = None
        self._active: Array = np.zeros(0, dtype=np.int64)
        self._single: Array = np.zeros(0, dtype=bool)
        # Per shape (built by _index, reused by every call of that shape, so a solve
        # allocates no row arrays): the two agents of every row as one (R, 2) index,
        # the rows' coefficients on them as (R, 4) = [on agent 1 | on agent 2], bounds.
        self._agents: Array = np.zeros((0, 2), dtype=np.int64)
        self._coef: Array = np.zeros((0, 4))
        self._lo: Array = np.zeros(0)
        self._hi: Array = np.zeros(0)
        self._b: Array = np.zeros(0)
        self._u2: Array = np.zeros((1, 2))
        self._flat_agents: Array = np.zeros(0, dtype=np.int64)
        self._pos: Array = np.zeros((0, 4), dtype=np.int64)
        self._any_single = False
        self._sc_seen: Array | None = None
        self._layouts: dict[tuple[int, ...], tuple[Array, Array | None, Array, Array]] = {}
        #: number of calls that needed at least one iteration (for benchmarks)
        self.iterated = 0

    def _index(self, m: int, ri: Array, rj: Array, s: int) -> None:
        """Agents of every row (pair rows, then agent rows); ``-1`` becomes ``m``
        (a padding agent whose velocity is always 0)."""
        k = ri.size
        n_rows = k + m * s
        agents = np.empty((n_rows, 2), dtype=np.int64)
        agents[:k, 0] = ri
        agents[:k, 1] = np.where(rj < 0, m, rj)
        agents[k:, 0] = np.repeat(np.arange(m, dtype=np.int64), s)
        agents[k:, 1] = m
        self._agents = agents
        self._flat_agents = agents.ravel()
        # the four columns of the dense (R, 2M + 2) row matrix that row r occupies
        self._pos = np.repeat(2 * agents, 2, axis=1) + np.array([0, 1, 0, 1])
        self._coef = np.zeros((n_rows, 4))  # agent rows: 0 on the padding agent, kept
        self._lo = np.empty(n_rows)
        self._hi = np.empty(n_rows)
        self._b = np.empty(2 * n_rows)
        self._u2 = np.zeros((m + 1, 2))  # the agents' velocities and the padding agent's 0
        self._layouts.clear()
        self._sc_seen = None
        self._single = rj < 0
        self._any_single = bool(self._single.any())
        self._active = np.zeros(0, dtype=np.int64)

    def solve(
        self,
        u_hat: Array,
        ri: Array,
        rj: Array,
        ci: Array,
        cj: Array,
        rl: Array,
        ru: Array,
        sc: Array,
        sl: Array,
        su: Array,
        kkt_tol: float,
    ) -> Array | None:
        """The minimiser (2M,) or None when it cannot be certified (caller falls back).

        Parameters
        ----------
        u_hat : ndarray, shape (2M,)
            The unconstrained minimiser û (m/s), column-major agent 2-vectors.
        ri, rj, ci, cj, rl, ru, sc, sl, su
            The rows, as :meth:`rps_compat.utilities._qp.PairQP.solve` takes them.
        kkt_tol : float
            Largest accepted violation of any row by the returned point (row units).
        """
        m = u_hat.size // 2
        s = sc.shape[1]
        k = ri.size
        shape = (m, k, s)
        if shape != self._shape:
            self._shape = shape
            self._index(m, ri, rj, s)
        if self._lo.size == 0:
            return u_hat.copy()  # no rows: û is the minimiser
        # All rows as one list (written into this shape's buffers): coefficients on
        # the two agents, bounds.
        coef, lo, hi = self._coef, self._lo, self._hi
        coef[:k, :2] = ci
        coef[:k, 2:] = cj
        if self._any_single:
            coef[:k, 2:][self._single] = 0.0  # (ignored by contract; made 0)
        if not (sc is self._sc_seen and not sc.flags.writeable and sc.base is None):
            # (a read-only array that owns its data and was seen last call holds the
            # same values: the SI certificates pass their constant agent rows so)
            coef[k:, :2] = sc.reshape(-1, 2)
            self._sc_seen = sc
        lo[:k] = rl
        lo[k:] = sl.reshape(-1)
        hi[:k] = ru
        hi[k:] = su.reshape(-1)
        # signed rows: id 2k is  a_k·u <= hi_k,  id 2k+1 is  -a_k·u <= -lo_k
        b_signed = self._b
        b_signed[0::2] = hi
        np.negative(lo, out=b_signed[1::2])
        inv_hi = inv_lo = _EMPTY  # the violations' scales, made when first needed
        args = (m, self._pos, self._flat_agents, coef, b_signed, u_hat, self._u2, self._layouts)
        solver = _Working(*args)
        act0 = self._active
        if act0.size:
            start = act0[np.isfinite(b_signed.take(act0))]
            if start.size and not solver.warm_start(start):
                solver = _Working(*args)
        iterations = 0
        while True:
            lhs = solver.lhs()
            d_hi = lhs - hi
            d_lo = lo - lhs
            # A row is violated when d > ADD_TOL·(1 + |b|) (relative to its bound), which
            # needs d > ADD_TOL: when no row has that, none is violated and the scaled
            # scores below are not needed (the usual warm-started step).
            max_hi, max_lo = float(d_hi[d_hi.argmax()]), float(d_lo[d_lo.argmax()])
            if not (max_hi > ADD_TOL or max_lo > ADD_TOL):
                break
            if inv_hi is _EMPTY:
                # violations are scored relative to 1 + |b| (infinite bounds: never violated)
                scale = np.where(np.isfinite(b_signed), b_signed, 0.0)
                np.abs(scale, out=scale)
                scale += 1.0
                np.reciprocal(scale, out=scale)
                inv_hi, inv_lo = scale[0::2], scale[1::2]
            v_hi = d_hi * inv_hi
            v_lo = d_lo * inv_lo
            k_hi, k_lo = int(v_hi.argmax()), int(v_lo.argmax())
            w_hi, w_lo = float(v_hi[k_hi]), float(v_lo[k_lo])
            p, worst = (2 * k_hi, w_hi) if w_hi >= w_lo else (2 * k_lo + 1, w_lo)
            if not worst > ADD_TOL:
                break
            if p in solver.ids:
                return None  # a working row "violated": rounding trouble, let OSQP decide
            iterations += 1
            if iterations > MAX_ITER or not solver.add(p):
                return None
        if iterations:
            # the point re-solved on the final working set (steps accumulate rounding)
            self.iterated += 1
            polished = solver.polish()
            if polished is None:
                return None
            u = polished
            lhs = solver.lhs(u)
            d_hi = lhs - hi
            d_lo = lo - lhs
            max_hi, max_lo = float(d_hi[d_hi.argmax()]), float(d_lo[d_lo.argmax()])
        else:
            u = solver.u  # the warm start's exact solve
            if u is u_hat:
                u = u_hat.copy()  # no working rows: û itself, not the caller's array
        # Independent KKT test of the final point: every row within kkt_tol,
        # multipliers non-negative, working rows active (stationarity holds by
        # construction of u = û - N_Wᵀλ). (x[x.argmax()] is max(x) with fewer layers.)
        if max_hi > kkt_tol or max_lo > kkt_tol:
            return None
        if solver.ids:
            lam = solver.lam
            if lam[lam.argmin()] < -kkt_tol:
                return None
            act = np.abs(solver.normals() @ u - b_signed.take(solver._layout(solver.ids)[3]))
            if act[act.argmax()] > kkt_tol:
                return None
        self._active = np.array(solver.ids, dtype=np.int64)
        return u


class _Working:
    """Working set, multipliers and point of one dual active-set solve.

    ``pos`` (R, 4) are the columns of every row in the dense row matrix (2M + 2
    columns: the padding agent M last), ``flat_agents`` (2R,) the two agents of every
    row (M where a row has one), ``coef`` (R, 4) its coefficients on them,
    ``b_signed`` (2R,) the right-hand sides of the signed rows.

    (Indexing with ``take`` throughout: NumPy's fancy indexing ``a[idx]`` costs several
    times more per call at these sizes, and this runs every control step.)
    """

    def __init__(
        self,
        m: int,
        pos: Array,
        flat_agents: Array,
        coef: Array,
        b_signed: Array,
        u_hat: Array,
        u2: Array,
        layouts: dict[tuple[int, ...], tuple[Array, Array | None, Array, Array]],
    ) -> None:
        self.m = m
        self.pos, self.flat_agents, self.coef = pos, flat_agents, coef
        self.width = 2 * m + 2
        self.b = b_signed
        self.u_hat = u_hat
        self.u = u_hat  # never written in place (every update makes a new array)
        self.ids: list[int] = []
        self.lam = _EMPTY
        self._n: Array = np.zeros((0, 2 * m))
        self._u2 = u2  # (M+1, 2) scratch: the agents' velocities and the padding agent's 0
        self.layouts = layouts

    # -- rows ------------------------------------------------------------------

    def normal(self, sid: int) -> Array:
        """Dense normal (2M,) of signed row ``sid``."""
        k = sid >> 1
        out = np.zeros(self.width)
        out.put(self.pos[k], self.coef[k] if not sid & 1 else -self.coef[k])
        return out[: 2 * self.m]

    def _layout(self, sids: list[int]) -> tuple[Array, Array | None, Array, Array]:
        """Where the rows ``sids`` sit: (unsigned rows, mask of the negated ones or None,
        their positions in the flat dense matrix, ``sids`` as an array).

        Kept per working set in ``layouts`` (shared by the solves of one shape): from one
        control step to the next the working set is usually the same, and only the
        coefficients change.
        """
        key = tuple(sids)
        lay = self.layouts.get(key)
        if lay is None:
            ids = np.array(sids, dtype=np.int64)
            n, w = ids.size, self.width
            k = ids >> 1
            odd = (ids & 1).astype(bool)
            cols = self.pos.take(k, 0)
            cols += np.arange(0, n * w, w)[:, None]  # row offsets in the flat matrix
            lay = (k, odd if np.count_nonzero(odd) else None, cols, ids)
            if len(self.layouts) >= _LAYOUTS_KEPT:
                self.layouts.clear()
            self.layouts[key] = lay
        return lay

    def dense(self, sids: list[int]) -> Array:
        """Dense normals (len(sids), 2M) of the signed rows ``sids``."""
        k, odd, cols, _ = self._layout(sids)
        c = self.coef.take(k, 0)
        if odd is not None:
            c[odd] *= -1.0
        out = np.zeros(cols.size // 4 * self.width)  # + the padding agent's columns
        out.put(cols, c)  # the two agents of a row differ: no position is written twice
        return out.reshape(-1, self.width)[:, : 2 * self.m]

    def normals(self) -> Array:
        return self._n

    def lhs(self, u: Array | None = None) -> Array:
        """a_k·u for every (unsigned) row k."""
        u = self.u if u is None else u
        u2 = self._u2
        u2[: self.m] = u.reshape(self.m, 2)
        v = u2.take(self.flat_agents, 0).reshape(-1, 4)  # (u on agent 1 | agent 2) per row
        v *= self.coef
        return v @ _ONES4  # row sums (a matrix-vector product beats .sum(1) here)

    # -- steps -----------------------------------------------------------------

    def _multipliers(self, ids: list[int], n: Array | None = None) -> tuple[Array, Array] | None:
        """Normals and multipliers of ``ids`` as equalities: N N^T λ = N û - b."""
        if n is None:
            n = self.dense(ids)
        lam = _solve_spd(n @ n.T, n @ self.u_hat - self.b.take(self._layout(ids)[3]))
        if lam is None:
            return None
        return n, lam

    def warm_start(self, ids: Array) -> bool:
        """Start from the rows ``ids`` (dropping negative multipliers); False if singular."""
        work: list[int] = ids.tolist()
        n: Array | None = None
        while work:
            res = self._multipliers(work, n)
            if res is None:
                return False
            n, lam = res
            k = int(lam.argmin())
            if lam[k] >= 0.0:
                self.ids, self.lam, self._n = work, lam, n
                self.u = self.u_hat - n.T @ lam
                return True
            del work[k]
            n = n[[r for r in range(n.shape[0]) if r != k]]
        return True

    def add(self, p: int) -> bool:
        """One Goldfarb-Idnani iteration on the violated row ``p``; False: infeasible or
        numerically dependent rows (the caller falls back)."""
        n_p = self.normal(p)
        lam_p = 0.0
        np2 = float(n_p @ n_p)
        if np2 == 0.0:
            return False
        for _ in range(len(self.ids) + 1):
            if self.ids:
                nw = self._n
                r_sol = _solve_spd(nw @ nw.T, nw @ n_p)
                if r_sol is None:
                    return False
                r = r_sol
                z = n_p - nw.T @ r
            else:
                r = np.zeros(0)
                z = n_p
            zz = float(z @ z)
            s = float(n_p @ self.u) - self.b[p]
            t1 = s / zz if zz > DEPENDENT_TOL * np2 else np.inf
            pos = r > 0
            t2, drop = np.inf, -1
            if np.count_nonzero(pos):
                ratios = np.full(r.size, np.inf)
                ratios[pos] = self.lam[pos] / r[pos]
                drop = int(ratios.argmin())
                t2 = float(ratios[drop])
            if not np.isfinite(t1) and not np.isfinite(t2):
                return False  # infeasible
            t = min(t1, t2)
            self.u = self.u - t * z
            self.lam = self.lam - t * r
            lam_p += t
            if t1 <= t2:
                self.ids.append(p)
                self.lam = np.append(self.lam, lam_p)
                self._n = np.vstack([self._n, n_p[None, :]])
                return True
            # a working row's multiplier reached 0: it leaves, the step continues
            keep = np.ones(len(self.ids), dtype=bool)
            keep[drop] = False
            self.ids = [i for i, k in zip(self.ids, keep) if k]
            self.lam = np.maximum(self.lam[keep], 0.0)
            self._n = self._n[keep]
        return False

    def polish(self) -> Array | None:
        """The point re-solved exactly on the final working set (removes drift)."""
        if not self.ids:
            self.lam = np.zeros(0)
            return self.u_hat.copy()
        # self._n holds the working rows' normals in the order of self.ids
        res = self._multipliers(self.ids, self._n)
        if res is None:
            return None
        self._n, self.lam = res
        return self.u_hat - self._n.T @ self.lam
