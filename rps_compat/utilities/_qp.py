"""QP back end of the barrier certificates (private to :mod:`barrier_certificates`).

Every solve first asks the exact active-set method of :mod:`_active_set` (P = c·I,
every row considered, warm-started, answer KKT-certified); OSQP, as described
below, runs only when that method cannot certify its answer (infeasible,
near-dependent rows, rounding) or when ``PairQP.use_active_set`` is False.

Every barrier QP of both Robotarium generations has the same shape:

    minimise    ½ uᵀ P u + qᵀ u          u = (u_1, ..., u_M), u_a ∈ R², column-major
    subject to  l_r ≤ c_rᵢ·u_i + c_rⱼ·u_j ≤ u_r     for every "pair row" r = (i, j)
                l_s ≤ c_s·u_a ≤ u_s                 for every "agent row" s of agent a

with P block diagonal (one constant 2x2 block per agent). Pair rows are the
robot-robot barrier constraints (and, with ``j = -1``, robot-obstacle rows);
agent rows are the per-robot boundary, speed-octagon and wheel-box rows, a fixed
number per agent.

:class:`PairQP` keeps one OSQP problem alive between calls. Its sparsity pattern
is a subset of the pair rows (the *pattern*) plus all agent rows. Each call
updates q, the A values and l/u in place and warm-starts from the previous
solution; OSQP is set up again only when the agent count changes or a pair row
that the caller marks as *needed* is not in the pattern (then the pattern is
rebuilt from the caller's wider *keep* set, so the next few calls fit again).

Pair rows outside the pattern are left out of the solve. The callers leave out
rows they have proven redundant (v2 and differential-drive variants, whose speed
rows bound every input) or, where nothing bounds the speeds (v1 SI), rows they
expect to be inactive. Either way it is checked after every solve: the reduced
QP is a relaxation of the
full one (same objective, a subset of the constraints), so its minimiser
``u_r`` satisfies ``f(u_r) <= f(u*)``; if ``u_r`` also satisfies every left-out
row, it is feasible for the full QP, hence ``f(u_r) = f(u*)`` and, P being
positive definite, ``u_r = u*``. If some left-out row is violated, those rows
join the pattern and the QP is solved again. So the answer never depends on the
pruning, whether or not the caller's redundancy argument applies.

Failure (OSQP infeasible, not converged, exception, non-finite data, or a
returned point that violates the constraints by more than :data:`FEAS_TOL`) is
reported as a :class:`QPResult` with ``ok=False``; the callers turn it into a
safe command and a counted warning.
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, TypeVar

import numpy as np
import scipy.sparse as sp

from rps_compat.utilities._active_set import ActiveSetQP

#: OSQP is run in two stages. Stage 1 stops ADMM at the loose tolerance EPS_FAST and
#: polishes (solves the KKT system of the guessed active set); its point is accepted only
#: if it passes an independent KKT test at KKT_TOL. Otherwise stage 2 continues from the
#: current iterate to the tight tolerance EPS (absolute and relative) and polishes again.
#: Either way the result agrees with an interior-point reference to about 1e-8 m/s (the
#: tests state and check 1e-5 m/s).
EPS = 1e-8
EPS_FAST = 1e-4
#: KKT test tolerance (stationarity in m/s, since P = 2I; complementarity |y|·slack).
KKT_TOL = 1e-9
#: A returned point may violate a kept constraint by at most this much (in the
#: constraint's own units, (m/s)·m for pair rows) before it counts as a failure.
FEAS_TOL = 1e-6
MAX_ITER = 20000
#: Further OSQP settings (chosen by bench/bench_barriers.py-style replays).
TUNING: dict[str, object] = {"polish_refine_iter": 5}

_OSQP_MAJOR: int | None = None
_INF = 1e30  # OSQP's infinity (OSQP_INFTY); the Python wrapper clips to it too


# The parts of OSQP's Python interface used here (osqp ships no annotations).
# The Python wrapper (``osqp.OSQP``) has them in every version; its extension
# object (``OSQP()._solver``, osqp >= 1) is driven directly on the hot path.


class _OsqpInfo(Protocol):
    status: str


class _OsqpSolution(Protocol):
    """A solution: ``x`` and ``y`` are None (osqp < 1) when there is none."""

    x: np.ndarray | None
    y: np.ndarray | None


class _OsqpResults(_OsqpSolution, Protocol):
    info: _OsqpInfo


class _OsqpSolver(Protocol):
    """``osqp.OSQP`` after ``setup``."""

    def solve(self, raise_error: bool = ...) -> _OsqpResults: ...

    def update(self, **data: np.ndarray) -> None: ...

    def update_settings(self, **settings: float) -> None: ...


class _OsqpExtension(Protocol):
    """The compiled solver inside ``osqp.OSQP`` (osqp >= 1)."""

    info: _OsqpInfo
    solution: _OsqpSolution

    def solve(self) -> object: ...

    def update_data_vec(self, *, q: np.ndarray, l: np.ndarray, u: np.ndarray) -> object: ...

    def update_data_mat(
        self,
        *,
        P_x: np.ndarray | None,
        P_i: np.ndarray | None,
        A_x: np.ndarray | None,
        A_i: np.ndarray | None,
    ) -> object: ...


def _osqp_major() -> int:
    """The installed OSQP's major version (the settings' names changed at 1.0), read once."""
    global _OSQP_MAJOR
    if _OSQP_MAJOR is None:
        import osqp

        _OSQP_MAJOR = int(str(osqp.__version__).split(".")[0])
    return _OSQP_MAJOR


def _osqp_settings(eps: float = EPS) -> dict[str, object]:
    common: dict[str, object] = dict(
        verbose=False,
        eps_abs=eps,
        eps_rel=eps,
        max_iter=MAX_ITER,
    )
    common.update(TUNING)
    if _osqp_major() >= 1:
        return dict(common, polishing=True, warm_starting=True)
    return dict(common, polish=True, warm_start=True)


def _solve(solver: _OsqpSolver) -> _OsqpResults:
    if _osqp_major() >= 1:  # read here too: a solver set up elsewhere may come first
        res = sigint_held(lambda: solver.solve(raise_error=False))
    else:
        res = sigint_held(solver.solve)
    raise_if_interrupted(str(res.info.status))
    return res


_CAN_HOLD_SIGINT = hasattr(signal, "pthread_sigmask")

_T = TypeVar("_T")


def sigint_held(solve: Callable[[], _T]) -> _T:
    """``solve()`` with SIGINT held back until it returns, then delivered to Python.

    OSQP installs its own SIGINT handler while it solves: a Ctrl-C then never
    reaches Python.  Inside the iterations it ends the solve with status
    ``interrupted`` (which a certificate would take for a failure and carry on);
    during polishing it is lost altogether.  Blocking the signal for the solve
    (two system calls, a few microseconds) leaves it pending, and Python raises
    KeyboardInterrupt as soon as it is unblocked.
    """
    if not _CAN_HOLD_SIGINT:
        return solve()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        return solve()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def raise_if_interrupted(status: str) -> None:
    """A solve OSQP ended on Ctrl-C: raise KeyboardInterrupt, as Python would have."""
    if "interrupt" in status.lower():
        raise KeyboardInterrupt(f"OSQP solve {status}")


# OSQP status strings that may still carry a usable point; it is then accepted
# only if it passes the feasibility check.
_MAYBE_USABLE = ("solved", "solved inaccurate", "maximum iterations reached")


@dataclass
class QPResult:
    """Outcome of one barrier QP.

    Attributes
    ----------
    x : ndarray or None
        Minimiser, shape (2M,), column-major agent 2-vectors; None when not ok.
    ok : bool
        True iff ``x`` satisfies every constraint (within :data:`FEAS_TOL`).
    status : str
        OSQP status string, or a short reason found before/after OSQP.
    detail : str
        Human-readable reason for a failure ("" when ok).
    """

    x: np.ndarray | None
    ok: bool
    status: str
    detail: str = ""


def _fail(status: str, detail: str) -> QPResult:
    return QPResult(None, False, status, detail)


class PairQP:
    """A barrier QP of fixed shape kept alive in OSQP between calls.

    Parameters
    ----------
    p_block : ndarray, shape (2, 2)
        The symmetric positive-definite diagonal block of P, the same for every agent.
    """

    def __init__(self, p_block: np.ndarray) -> None:
        self._p_block = np.asarray(p_block, dtype=float)
        self._solver: _OsqpSolver | None = None
        self._key: tuple[int, int, int] | None = None
        # The layout of A: set by _build, which every solve of a new shape runs first
        self._in_pattern: np.ndarray
        self._pattern: np.ndarray
        self._perm: np.ndarray
        self._a_mat: sp.csc_matrix
        self._x_prev: np.ndarray | None = None
        self._low: _OsqpExtension | None = None
        #: number of OSQP set-ups and of stage-2 (tight) solves so far (for benchmarks)
        self.setups = 0
        self.tight_solves = 0
        #: solves the active-set method handed to OSQP (for benchmarks and tests)
        self.exact_fallbacks = 0
        # The exact active-set method applies when P is a multiple of the identity
        # (every certificate: P = 2I); ``use_active_set = False`` forces OSQP.
        c = float(self._p_block[0, 0])
        is_scalar = c > 0 and np.array_equal(self._p_block, c * np.eye(2))
        self._p_scale = c
        self._exact: ActiveSetQP | None = ActiveSetQP() if is_scalar else None

    @property
    def use_active_set(self) -> bool:
        """Whether solves try the exact active-set method before OSQP."""
        return self._exact is not None

    @use_active_set.setter
    def use_active_set(self, value: bool) -> None:
        c = self._p_scale
        if value and not np.array_equal(self._p_block, c * np.eye(2)):
            raise ValueError("the active-set method needs P = c·I")
        self._exact = ActiveSetQP() if value else None

    # -- pattern ---------------------------------------------------------------

    def _build(
        self, n_agents: int, ri: np.ndarray, rj: np.ndarray, n_rows_agent: int, pattern: np.ndarray
    ) -> None:
        """Lay out A for ``pattern`` (indices into the pair rows) and reset OSQP."""
        m = n_agents
        k = pattern.size
        pi, pj = ri[pattern], rj[pattern]
        has_j = pj >= 0
        rows_i = np.repeat(np.arange(k), 2)
        cols_i = (2 * pi[:, None] + np.arange(2)).ravel()
        rows_j = np.repeat(np.flatnonzero(has_j), 2)
        cols_j = (2 * pj[has_j][:, None] + np.arange(2)).ravel()
        agent_rows = k + np.arange(m * n_rows_agent)
        rows_s = np.repeat(agent_rows, 2)
        cols_s = (2 * np.repeat(np.arange(m), n_rows_agent)[:, None] + np.arange(2)).ravel()
        rows = np.concatenate([rows_i, rows_j, rows_s])
        cols = np.concatenate([cols_i, cols_j, cols_s])
        # Tag each entry with its position in the value vector assembled by
        # ``_values`` (+1 so no tag is an implicit zero); the CSC order of the
        # tags is the permutation from that vector to OSQP's Ax.
        tags = np.arange(1, rows.size + 1, dtype=float)
        n_rows = k + m * n_rows_agent
        a_mat = sp.csc_matrix((tags, (rows, cols)), shape=(n_rows, 2 * m))
        a_mat.sort_indices()
        self._perm = a_mat.data.astype(np.int64) - 1
        self._a_mat = a_mat
        self._coo_rows = rows
        self._coo_cols = cols
        self._n_rows = n_rows
        self._pattern = pattern
        self._has_j = has_j
        in_pattern = np.zeros(ri.size, dtype=bool)
        in_pattern[pattern] = True
        self._in_pattern = in_pattern
        self._solver = None  # set up lazily with the first values

    def _values(self, ci: np.ndarray, cj: np.ndarray, sc: np.ndarray) -> np.ndarray:
        """The nonzeros of A in COO (``_build``) order."""
        p = self._pattern
        return np.concatenate([ci[p].ravel(), cj[p][self._has_j].ravel(), sc.ravel()])

    # -- solve -----------------------------------------------------------------

    def solve(
        self,
        q: np.ndarray,
        ri: np.ndarray,
        rj: np.ndarray,
        ci: np.ndarray,
        cj: np.ndarray,
        rl: np.ndarray,
        ru: np.ndarray,
        needed: np.ndarray | Callable[[], tuple[np.ndarray, np.ndarray]],
        keep: np.ndarray | None,
        sc: np.ndarray,
        sl: np.ndarray,
        su: np.ndarray,
    ) -> QPResult:
        """Solve the QP for the current data.

        Parameters
        ----------
        q : ndarray, shape (2M,)
            Linear objective term.
        ri, rj : ndarray of int, shape (K,)
            Agents of each pair row (``rj = -1``: single-agent row). Must be the
            same arrays for the same K and M from call to call.
        ci, cj : ndarray, shape (K, 2)
            Row coefficients on u_i and u_j (``cj`` ignored where ``rj = -1``).
        rl, ru : ndarray, shape (K,)
            Row bounds (``±inf`` allowed).
        needed : ndarray of bool, shape (K,), or callable
            Rows that must be in the solve (the others are claimed redundant). A
            callable returns ``(needed, keep)``; it is called only when OSQP runs
            (the active-set method considers every row), so callers save the work.
        keep : ndarray of bool, shape (K,), or None
            Rows to include when the pattern is rebuilt (a superset of ``needed``
            with some margin, so the pattern lasts several calls); None when
            ``needed`` is a callable.
        sc : ndarray, shape (M, S, 2)
            Agent-row coefficients; ``sl``, ``su`` (M, S) their bounds.
        """
        m = q.size // 2
        n_rows_agent = sc.shape[1]
        if m == 0:
            return QPResult(np.zeros(0), True, "solved")
        # (callers reject non-finite states and inputs before building the rows)

        # Rows that no point can satisfy: l > u, or an all-zero pair row whose bounds
        # exclude 0 (two robots at the same point). OSQP would need many iterations to
        # certify this; it is a one-line test here. (Agent rows are never all-zero.)
        # (Only rows whose bounds exclude 0 can be such all-zero rows, so the coefficients
        # are looked at for those rows alone. np.count_nonzero tests a mask several times
        # faster than .any() at these sizes: this runs every control step.)
        if np.count_nonzero(rl > ru) or np.count_nonzero(sl > su):
            return _fail("primal infeasible", "a constraint row admits no input")
        excl = (rl > 0) | (ru < 0)
        if np.count_nonzero(excl) and not (ci[excl].any(1) | cj[excl].any(1)).all():
            return _fail("primal infeasible", "a constraint row admits no input")

        if self._exact is not None:
            # P = c·I: the exact active-set method first (module docstring of
            # _active_set); OSQP only when it cannot certify its answer.
            u_hat = q / -self._p_scale  # = -q / c exactly, one array operation fewer
            x = self._exact.solve(u_hat, ri, rj, ci, cj, rl, ru, sc, sl, su, KKT_TOL)
            if x is not None:
                self._x_prev = x
                return QPResult(x, True, "solved")
            self.exact_fallbacks += 1
        if callable(needed):
            needed, keep = needed()
        if keep is None:
            raise ValueError("PairQP.solve: keep=None needs a callable needed")

        key = (m, ri.size, n_rows_agent)
        if self._key != key:
            self._key = key
            self._x_prev = None
            self._build(m, ri, rj, n_rows_agent, np.flatnonzero(keep | needed))
        elif np.any(needed & ~self._in_pattern):
            self._build(m, ri, rj, n_rows_agent, np.flatnonzero(keep | needed))
        elif self._pattern.size > 1.5 * np.count_nonzero(keep) + 32:
            # stale rows cost factorisation time; shrink the pattern now and then
            self._build(m, ri, rj, n_rows_agent, np.flatnonzero(keep | needed))

        # If the unconstrained minimiser -P⁻¹q satisfies every row (kept or not), it is
        # the answer; no solve needed (and OSQP's polisher, which prints a line to
        # stdout whenever no constraint is active, is never reached in that case).
        x_free = -np.linalg.solve(self._p_block, q.reshape(m, 2).T).T.ravel()
        if self._satisfies_all(x_free, ri, rj, ci, cj, rl, ru, sc, sl, su):
            self._x_prev = x_free
            return QPResult(x_free, True, "solved")

        for _ in range(8):
            res = self._solve_pattern(q, ci, cj, rl, ru, sc, sl, su)
            if not res.ok:
                return res
            x = res.x
            assert x is not None  # an ok result carries its point
            # Check the left-out rows (relaxation argument in the module docstring).
            out = ~self._in_pattern
            if not np.any(out):
                return res
            u2 = x.reshape(m, 2)
            idx = np.flatnonzero(out)
            lhs = np.einsum("kd,kd->k", ci[idx], u2[ri[idx]])
            jj = rj[idx]
            has = jj >= 0
            lhs[has] += np.einsum("kd,kd->k", cj[idx[has]], u2[jj[has]])
            viol = (lhs > ru[idx] + FEAS_TOL) | (lhs < rl[idx] - FEAS_TOL)
            if not np.any(viol):
                return res
            grow = self._in_pattern | keep | needed
            grow[idx[viol]] = True
            self._build(m, ri, rj, n_rows_agent, np.flatnonzero(grow))
        return _fail("pattern did not settle", "left-out constraints kept being violated")

    @staticmethod
    def _satisfies_all(x, ri, rj, ci, cj, rl, ru, sc, sl, su) -> bool:
        u2 = x.reshape(-1, 2)
        lhs = np.einsum("kd,kd->k", ci, u2[ri])
        has = rj >= 0
        lhs[has] += np.einsum("kd,kd->k", cj[has], u2[rj[has]])
        if np.any(lhs > ru) or np.any(lhs < rl):
            return False
        lhs_s = np.einsum("asd,ad->as", sc, u2)
        return not (np.any(lhs_s > su) or np.any(lhs_s < sl))

    def _solve_pattern(self, q, ci, cj, rl, ru, sc, sl, su) -> QPResult:
        import osqp

        m = q.size // 2
        vals = self._values(ci, cj, sc)
        ax = vals[self._perm]
        lo = np.concatenate([rl[self._pattern], sl.ravel()])
        hi = np.concatenate([ru[self._pattern], su.ravel()])
        if lo.size == 0:
            # No constraint at all (one robot, no boundary): the minimiser of
            # ½uᵀPu + qᵀu is -P⁻¹q, block by block.
            x = -np.linalg.solve(self._p_block, q.reshape(m, 2).T).T.ravel()
            return QPResult(x, True, "solved")
        np.clip(lo, -_INF, _INF, out=lo)
        np.clip(hi, -_INF, _INF, out=hi)
        try:
            if self._solver is None:
                p_mat = sp.block_diag([sp.csc_matrix(np.triu(self._p_block))] * m, format="csc")
                a_mat = self._a_mat.copy()
                a_mat.data = ax
                solver = osqp.OSQP()
                solver.setup(p_mat, q, a_mat, lo, hi, **_osqp_settings(EPS_FAST))
                if self._x_prev is not None and self._x_prev.size == q.size:
                    solver.warm_start(x=self._x_prev)
                self._solver = solver
                self._low = getattr(solver, "_solver", None) if _osqp_major() >= 1 else None
                self.setups += 1
            elif self._low is not None:
                # osqp >= 1: the extension object directly (the Python wrapper adds
                # ~50 µs of bookkeeping per call for derivative support we do not use)
                self._low.update_data_vec(q=q, l=lo, u=hi)
                self._low.update_data_mat(P_x=None, P_i=None, A_x=ax, A_i=None)
            else:
                self._solver.update(q=q, l=lo, u=hi, Ax=ax)
            # Stage 1: loose ADMM tolerance + polishing. Polishing solves the KKT system
            # of the guessed active set exactly; the result is accepted only if it passes
            # the KKT test below, which certifies optimality independently of OSQP.
            status, x, y = self._run()
            lhs = None
            if status in _MAYBE_USABLE and x is not None:
                lhs = self._lhs(vals, x)
                if self._kkt_ok(vals, x, y, lhs, lo, hi, q):
                    self._x_prev = x
                    return QPResult(x, True, status)
            if status not in ("primal infeasible", "dual infeasible"):
                # Stage 2: continue from the current iterate to the tight tolerance.
                self._solver.update_settings(eps_abs=EPS, eps_rel=EPS)
                try:
                    status, x, y = self._run()
                finally:
                    self._solver.update_settings(eps_abs=EPS_FAST, eps_rel=EPS_FAST)
                self.tight_solves += 1
        except Exception as exc:  # noqa: BLE001 - any solver error is a failed certificate
            self._solver = None
            return _fail("solver error", f"OSQP raised {type(exc).__name__}: {exc}")
        if status not in _MAYBE_USABLE or x is None:
            return _fail(status, f"OSQP status '{status}'")
        if not np.all(np.isfinite(x)):
            return _fail(status, "OSQP returned a non-finite point")
        lhs = self._lhs(vals, x)
        worst = float(np.max(np.maximum(lo - lhs, lhs - hi), initial=0.0))
        if worst > FEAS_TOL:
            return _fail(status, f"OSQP status '{status}', constraint violation {worst:.2e}")
        self._x_prev = x
        return QPResult(x, True, status)

    def _run(self) -> tuple[str, np.ndarray | None, np.ndarray | None]:
        if self._low is not None:
            sigint_held(self._low.solve)
            status = str(self._low.info.status)
            raise_if_interrupted(status)
            sol = self._low.solution
            return status, np.array(sol.x, dtype=float), np.array(sol.y, dtype=float)
        assert self._solver is not None  # _solve_pattern sets it up before running it
        res = _solve(self._solver)
        if res.x is None:
            return str(res.info.status), None, None
        return str(res.info.status), np.array(res.x, dtype=float), np.array(res.y, dtype=float)

    def _lhs(self, vals: np.ndarray, x: np.ndarray) -> np.ndarray:
        """A x from the COO triplets (faster than a scipy product at these sizes)."""
        return np.bincount(self._coo_rows, vals * x[self._coo_cols], minlength=self._n_rows)

    def _kkt_ok(self, vals, x, y, lhs, lo, hi, q) -> bool:
        """KKT certificate of ``x`` (with multipliers ``y``) to :data:`KKT_TOL`.

        Stationarity P x + q + Aᵀy = 0, primal feasibility l <= Ax <= u, and
        complementarity y_r > 0 only on rows at their upper bound, y_r < 0 only at the
        lower one (|y_r|·slack_r small). For a strictly convex QP these imply that x is
        the minimiser up to O(KKT_TOL / λ_min(P)).
        """
        m = x.size // 2
        aty = np.bincount(self._coo_cols, vals * y[self._coo_rows], minlength=2 * m)
        grad = (x.reshape(m, 2) @ self._p_block).ravel() + q + aty
        if np.max(np.abs(grad)) > KKT_TOL:
            return False
        if max(np.max(lhs - hi), np.max(lo - lhs)) > KKT_TOL:
            return False
        comp = np.maximum(y, 0.0) * (hi - lhs) - np.minimum(y, 0.0) * (lhs - lo)
        return bool(np.max(comp) <= KKT_TOL)
