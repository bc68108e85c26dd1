"""The exact active-set barrier QP solver against independent oracles.

``rps_compat.utilities._active_set.ActiveSetQP`` solves min ½‖u - û‖² over pair rows
and agent rows. Oracles: cvxpy + Clarabel at 1e-10 on the same rows written out
densely (feasible problems), known answers built from the KKT conditions (degenerate
problems: duplicated rows, weakly active rows with zero multipliers), and
contradictory rows (infeasible problems: no point may be returned). Warm starts are
checked by solving sequences of perturbed problems with one solver object.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rps_compat.utilities._active_set import ActiveSetQP
from rps_compat.utilities._qp import KKT_TOL, PairQP

SETTINGS = settings(max_examples=40, derandomize=True, deadline=None)


def _dense(m, ri, rj, ci, cj, sc):
    """The rows as a dense matrix (pair rows, then agent rows)."""
    k, s = ri.size, sc.shape[1]
    a = np.zeros((k + m * s, 2 * m))
    for r in range(k):
        a[r, 2 * ri[r] : 2 * ri[r] + 2] += ci[r]
        if rj[r] >= 0:
            a[r, 2 * rj[r] : 2 * rj[r] + 2] += cj[r]
    for agent in range(m):
        for t in range(s):
            a[k + agent * s + t, 2 * agent : 2 * agent + 2] = sc[agent, t]
    return a


def _oracle(u_hat, a, lo, hi):
    u = cp.Variable(u_hat.size)
    cons = []
    fin_hi, fin_lo = np.isfinite(hi), np.isfinite(lo)
    if fin_hi.any():
        cons.append(a[fin_hi] @ u <= hi[fin_hi])
    if fin_lo.any():
        cons.append(a[fin_lo] @ u >= lo[fin_lo])
    prob = cp.Problem(cp.Minimize(cp.sum_squares(u - u_hat)), cons)
    prob.solve(solver="CLARABEL", tol_feas=1e-10, tol_gap_abs=1e-10, tol_gap_rel=1e-10)
    return prob.status, u.value


@st.composite
def problems(draw, feasible=True):
    """Random pair + agent rows; when ``feasible``, a random point u0 satisfies them all."""
    m = draw(st.integers(2, 7))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    i, j = np.triu_indices(m, 1)
    take = rng.random(i.size) < draw(st.sampled_from([0.3, 0.7, 1.0]))
    ri, rj = i[take].astype(np.int64), j[take].astype(np.int64)
    n_single = draw(st.integers(0, 3))  # single-agent pair rows (rj = -1, obstacles)
    ri = np.concatenate([ri, rng.integers(0, m, n_single)])
    rj = np.concatenate([rj, np.full(n_single, -1, dtype=np.int64)])
    k = ri.size
    ci = rng.uniform(-1, 1, (k, 2))
    cj = rng.uniform(-1, 1, (k, 2))
    s = draw(st.sampled_from([0, 2, 4]))
    sc = np.broadcast_to(np.vstack([np.eye(2), np.eye(2)])[:s], (m, s, 2)).copy()
    sc += rng.uniform(-0.2, 0.2, sc.shape)
    u0 = rng.uniform(-0.2, 0.2, 2 * m)
    a = _dense(m, ri, rj, ci, cj, sc)
    lhs0 = a @ u0
    slack = rng.exponential(0.05, (2, lhs0.size))
    slack[rng.random(slack.shape) < 0.3] = 0.0  # rows tight at u0
    hi = lhs0 + slack[0]
    lo = lhs0 - slack[1]
    # some rows one-sided (±inf), as the barrier rows are
    hi[rng.random(hi.size) < 0.2] = np.inf
    lo[rng.random(lo.size) < 0.6] = -np.inf
    u_hat = u0 + rng.normal(0, draw(st.sampled_from([0.05, 0.3, 1.0])), 2 * m)
    return m, ri, rj, ci, cj, lo[:k], hi[:k], sc, lo[k:].reshape(m, s), hi[k:].reshape(m, s), u_hat


def _solve(solver, prob):
    m, ri, rj, ci, cj, rl, ru, sc, sl, su, u_hat = prob
    return solver.solve(u_hat, ri, rj, ci, cj, rl, ru, sc, sl, su, KKT_TOL)


def _rows(prob):
    m, ri, rj, ci, cj, rl, ru, sc, sl, su, u_hat = prob
    a = _dense(m, ri, rj, ci, cj, sc)
    return a, np.concatenate([rl, sl.ravel()]), np.concatenate([ru, su.ravel()]), u_hat


@SETTINGS
@given(problems())
def test_feasible_problems_match_the_interior_point_oracle(prob):
    a, lo, hi, u_hat = _rows(prob)
    status, ref = _oracle(u_hat, a, lo, hi)
    assert status == "optimal"
    u = _solve(ActiveSetQP(), prob)
    # no certified answer: only allowed where the active rows are near-dependent (the
    # caller then asks OSQP); the problems here are rarely so, see the counter test
    assume(u is not None)
    assert np.max(np.abs(u - ref)) < 1e-6
    # the returned point is feasible to the KKT tolerance (not only close to the oracle)
    lhs = a @ u
    assert np.all(lhs <= hi + KKT_TOL) and np.all(lhs >= lo - KKT_TOL)


def test_most_feasible_problems_are_certified():
    # the test above may not pass vacuously: the solver answers nearly all of them
    answered = 0
    for seed in range(60):
        answered += _solve(ActiveSetQP(), _seeded_problem(seed)) is not None
    assert answered >= 57


def _seeded_problem(seed):
    rng = np.random.default_rng(seed)
    m = 6
    i, j = np.triu_indices(m, 1)
    ri, rj = i.astype(np.int64), j.astype(np.int64)
    ci, cj = rng.uniform(-1, 1, (ri.size, 2)), rng.uniform(-1, 1, (ri.size, 2))
    sc = np.broadcast_to(np.eye(2), (m, 2, 2)).copy()
    u0 = rng.uniform(-0.2, 0.2, 2 * m)
    a = _dense(m, ri, rj, ci, cj, sc)
    hi = a @ u0 + rng.exponential(0.05, a.shape[0])
    lo = np.full(a.shape[0], -np.inf)
    lo[ri.size :] = (a @ u0)[ri.size :] - 0.1
    u_hat = u0 + rng.normal(0, 0.5, 2 * m)
    k = ri.size
    return m, ri, rj, ci, cj, lo[:k], hi[:k], sc, lo[k:].reshape(m, 2), hi[k:].reshape(m, 2), u_hat


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.integers(1, 4))
def test_degenerate_known_answer(seed, n_dup):
    # Rows tight at u0, some duplicated, û = u0 + Nᵀλ with λ >= 0 having zeros (weakly
    # active rows): by the KKT conditions u0 is the minimiser.
    rng = np.random.default_rng(seed)
    m = 5
    i, j = np.triu_indices(m, 1)
    ri, rj = i.astype(np.int64), j.astype(np.int64)
    dup = rng.integers(0, ri.size, n_dup)
    ri, rj = np.concatenate([ri, ri[dup]]), np.concatenate([rj, rj[dup]])
    ci, cj = rng.uniform(-1, 1, (ri.size, 2)), rng.uniform(-1, 1, (ri.size, 2))
    ci[-n_dup:], cj[-n_dup:] = ci[dup], cj[dup]  # exact duplicates
    u0 = rng.uniform(-0.2, 0.2, 2 * m)
    sc = np.zeros((m, 0, 2))
    a = _dense(m, ri, rj, ci, cj, sc)
    tight = rng.random(ri.size) < 0.4
    tight[dup] = True
    tight[-n_dup:] = True
    ru = a @ u0 + np.where(tight, 0.0, rng.exponential(0.1, ri.size))
    rl = np.full(ri.size, -np.inf)
    lam = np.where(tight & (rng.random(ri.size) < 0.6), rng.exponential(0.1, ri.size), 0.0)
    u_hat = u0 + a.T @ lam
    empty = np.zeros((m, 0))
    u = ActiveSetQP().solve(u_hat, ri, rj, ci, cj, rl, ru, sc, empty, empty, KKT_TOL)
    if u is not None:
        assert np.max(np.abs(u - u0)) < 1e-7


@SETTINGS
@given(problems())
def test_infeasible_problems_never_return_a_point(prob):
    # add a pair of contradictory rows: a·u <= -0.1 and a·u >= 0.1 on one pair
    m, ri, rj, ci, cj, rl, ru, sc, sl, su, u_hat = prob
    ri2, rj2 = np.concatenate([ri, [0, 0]]), np.concatenate([rj, [1, 1]])
    c = np.array([[0.3, -0.2]])
    ci2, cj2 = np.vstack([ci, c, c]), np.vstack([cj, -c, -c])
    rl2 = np.concatenate([rl, [-np.inf, 0.1]])
    ru2 = np.concatenate([ru, [-0.1, np.inf]])
    bad = (m, ri2, rj2, ci2, cj2, rl2, ru2, sc, sl, su, u_hat)
    a, lo, hi, _ = _rows(bad)
    status, _ = _oracle(u_hat, a, lo, hi)
    assert status == "infeasible"
    assert _solve(ActiveSetQP(), bad) is None
    qp = PairQP(2.0 * np.eye(2))
    keep = np.ones(ri2.size, dtype=bool)
    res = qp.solve(-2.0 * u_hat, ri2, rj2, ci2, cj2, rl2, ru2, keep, keep, sc, sl, su)
    assert not res.ok  # and the OSQP fallback reports it


@settings(max_examples=10, derandomize=True, deadline=None)
@given(problems(), st.integers(0, 2**32 - 1))
def test_warm_started_sequences_match_the_oracle(prob, seed):
    # one solver object over a drifting sequence (as the control loop calls it)
    rng = np.random.default_rng(seed)
    m, ri, rj, ci, cj, rl, ru, sc, sl, su, u_hat = prob
    solver = ActiveSetQP()
    for _ in range(6):
        u_hat = u_hat + rng.normal(0, 0.02, u_hat.size)
        ci = ci + rng.normal(0, 0.01, ci.shape)
        step = (m, ri, rj, ci, cj, rl, ru, sc, sl, su, u_hat)
        a, lo, hi, _ = _rows(step)
        status, ref = _oracle(u_hat, a, lo, hi)
        u = _solve(solver, step)
        if status == "infeasible":
            assert u is None
        elif status == "optimal" and u is not None:
            assert np.max(np.abs(u - ref)) < 1e-6
