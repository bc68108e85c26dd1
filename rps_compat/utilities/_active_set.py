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

import numpy as np

Array = np.ndarray

#: A row counts as violated (and is added) above this violation, relative to
#: 1 + |b| (the row's own units): rounding in the data is ~1e-16 of that.
ADD_TOL = 1e-11
#: n_p is taken to lie in the span of the working set's normals when the squared
#: norm of its remainder is below this fraction of ‖n_p‖² (near-dependent rows).
DEPENDENT_TOL = 1e-12
#: Outer iterations before giving up (the caller then falls back to OSQP).
MAX_ITER = 200

_PAIR = np.arange(2)[None, :]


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
        self._ri: Array = np.zeros(0, dtype=np.int64)
        self._rj: Array = np.zeros(0, dtype=np.int64)
        self._active: Array = np.zeros(0, dtype=np.int64)
        self._single = False
        self._zeros: Array = np.zeros((0, 2))
        #: number of calls that needed at least one iteration (for benchmarks)
        self.iterated = 0

    def _index(self, m: int, ri: Array, rj: Array, s: int) -> None:
        """Agents of every row (pair rows, then agent rows); ``-1`` becomes ``m``
        (a padding agent whose velocity is always 0)."""
        agent = np.repeat(np.arange(m, dtype=np.int64), s)
        self._ri = np.concatenate([ri, agent])
        rj_all = np.concatenate([rj, np.full(agent.size, -1, dtype=np.int64)])
        self._rj = np.where(rj_all < 0, m, rj_all)
        self._active = np.zeros(0, dtype=np.int64)
        self._single = bool(np.any(rj < 0))
        self._zeros = np.zeros((m * s, 2))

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
        shape = (m, ri.size, s)
        if shape != self._shape:
            self._shape = shape
            self._index(m, ri, rj, s)
        # All rows as one list: coefficients on the two agents, bounds.
        if self._single:
            cj = np.where((rj < 0)[:, None], 0.0, cj)  # (ignored by contract; made 0)
        c1 = np.concatenate([ci, sc.reshape(-1, 2)])
        c2 = np.concatenate([cj, self._zeros])
        lo = np.concatenate([rl, sl.ravel()])
        hi = np.concatenate([ru, su.ravel()])
        # signed rows: id 2k is  a_k·u <= hi_k,  id 2k+1 is  -a_k·u <= -lo_k
        b_signed = np.empty(2 * lo.size)
        b_signed[0::2] = hi
        b_signed[1::2] = -lo
        if lo.size == 0:
            return u_hat.copy()  # no rows: û is the minimiser
        finite = np.isfinite(b_signed)
        inv_hi = 1.0 / (1.0 + np.abs(np.where(finite[0::2], hi, 0.0)))
        inv_lo = 1.0 / (1.0 + np.abs(np.where(finite[1::2], lo, 0.0)))
        solver = _Working(m, self._ri, self._rj, c1, c2, b_signed, u_hat)
        start = self._active[finite[self._active]] if self._active.size else None
        if start is not None and start.size:
            if not solver.warm_start(start):
                solver = _Working(m, self._ri, self._rj, c1, c2, b_signed, u_hat)
        iterations = 0
        while True:
            lhs = solver.lhs()
            v_hi = (lhs - hi) * inv_hi
            v_lo = (lo - lhs) * inv_lo
            k_hi, k_lo = int(np.argmax(v_hi)), int(np.argmax(v_lo))
            p, worst = (
                (2 * k_hi, v_hi[k_hi]) if v_hi[k_hi] >= v_lo[k_lo] else (2 * k_lo + 1, v_lo[k_lo])
            )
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
        else:
            u = solver.u  # the warm start's exact solve
        # Independent KKT test of the final point: every row within kkt_tol,
        # multipliers non-negative, working rows active (stationarity holds by
        # construction of u = û - N_Wᵀλ).
        if np.max(lhs - hi, initial=-1.0) > kkt_tol or np.max(lo - lhs, initial=-1.0) > kkt_tol:
            return None
        if solver.lam.size:
            if np.min(solver.lam) < -kkt_tol:
                return None
            act = np.abs(solver.normals() @ u - b_signed[solver.ids])
            if np.max(act) > kkt_tol:
                return None
        self._active = np.array(solver.ids, dtype=np.int64)
        return u


class _Working:
    """Working set, multipliers and point of one dual active-set solve."""

    def __init__(
        self,
        m: int,
        ri: Array,
        rj: Array,
        c1: Array,
        c2: Array,
        b_signed: Array,
        u_hat: Array,
    ) -> None:
        self.m = m
        self.ri, self.rj, self.c1, self.c2 = ri, rj, c1, c2
        self.b = b_signed
        self.u_hat = u_hat
        self.u = u_hat.copy()
        self.ids: list[int] = []
        self.lam = np.zeros(0)
        self._n: Array = np.zeros((0, 2 * m))

    # -- rows ------------------------------------------------------------------

    def normal(self, sid: int) -> Array:
        """Dense normal (2M,) of signed row ``sid``."""
        return self.dense([sid])[0]

    def dense(self, sids: list[int]) -> Array:
        """Dense normals (len(sids), 2M) of the signed rows ``sids``."""
        ids = np.asarray(sids, dtype=np.int64)
        k = ids >> 1
        sign = (1.0 - 2.0 * (ids & 1))[:, None]
        out = np.zeros((ids.size, 2 * self.m + 2))  # + the padding agent's columns
        r = np.arange(ids.size)[:, None]
        out[r, 2 * self.ri[k][:, None] + _PAIR] = sign * self.c1[k]
        out[r, 2 * self.rj[k][:, None] + _PAIR] = sign * self.c2[k]  # rj != ri
        return out[:, : 2 * self.m]

    def normals(self) -> Array:
        return self._n

    def lhs(self, u: Array | None = None) -> Array:
        """a_k·u for every (unsigned) row k."""
        u = self.u if u is None else u
        u2 = np.zeros((self.m + 1, 2))
        u2[: self.m] = u.reshape(self.m, 2)
        a = self.c1 * u2[self.ri]
        a += self.c2 * u2[self.rj]
        return a.sum(1)

    # -- steps -----------------------------------------------------------------

    def _multipliers(self, ids: list[int]) -> tuple[Array, Array] | None:
        """Normals and multipliers of ``ids`` as equalities: N N^T λ = N û - b."""
        n = self.dense(ids)
        g = n @ n.T
        rhs = n @ self.u_hat - self.b[ids]
        try:
            lam = np.linalg.solve(g, rhs)
        except np.linalg.LinAlgError:
            return None
        if not np.all(np.isfinite(lam)):
            return None
        return n, lam

    def warm_start(self, ids: Array) -> bool:
        """Start from the rows ``ids`` (dropping negative multipliers); False if singular."""
        work: list[int] = ids.tolist()
        while work:
            res = self._multipliers(work)
            if res is None:
                return False
            n, lam = res
            k = int(np.argmin(lam))
            if lam[k] >= 0.0:
                self.ids, self.lam, self._n = work, lam, n
                self.u = self.u_hat - n.T @ lam
                return True
            del work[k]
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
                g = nw @ nw.T
                try:
                    r = np.linalg.solve(g, nw @ n_p)
                except np.linalg.LinAlgError:
                    return False
                z = n_p - nw.T @ r
            else:
                r = np.zeros(0)
                z = n_p
            zz = float(z @ z)
            s = float(n_p @ self.u) - self.b[p]
            t1 = s / zz if zz > DEPENDENT_TOL * np2 else np.inf
            pos = r > 0
            t2, drop = np.inf, -1
            if np.any(pos):
                ratios = np.full(r.size, np.inf)
                ratios[pos] = self.lam[pos] / r[pos]
                drop = int(np.argmin(ratios))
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
        res = self._multipliers(self.ids)
        if res is None:
            return None
        self._n, self.lam = res
        return self.u_hat - self._n.T @ self.lam
