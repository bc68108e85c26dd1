"""Column generation of the planning LP (rmpp.milp.colgen) against the whole model's LP,
and the plans it leads to against the plain model (warehouses with aisles 1-3, random maps)."""

from __future__ import annotations

import contextlib
import itertools
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import rmpp.milp.colgen as colgen
from rmpp.boolean import to_cnf
from rmpp.environment import Environment
from rmpp.milp import highs_backend
from rmpp.milp.model import build_model
from rmpp.milp.solve import _implied_rows
from rmpp.petri import build_rmpn
from rmpp.planner import clear_model_cache, goal_formula, plan
from rmpp.scenario import PlannerParams

sys.path.insert(0, str(Path(__file__).parent))
from planner_oracles import check_paths  # noqa: E402
from test_move_bound import _zoned, family_instances, warehouse  # noqa: E402

pytestmark = pytest.mark.skipif(not highs_backend.available(), reason="needs highspy")


@pytest.fixture(autouse=True, scope="module")
def _rounds_whatever_the_first_set():
    """The rounds run however many of the moves the first set holds: on these small
    models it holds most of them, and colgen_lp would solve the whole LP at once
    (test_a_first_set_of_most_moves_solves_the_whole_lp checks that shortcut)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(colgen, "COLGEN_MAX_START_SHARE", 1.0)
        yield


@contextlib.contextmanager
def _colgen_from(n_columns: int):
    """Column generation on models with at least ``n_columns`` move columns (0: all)."""
    saved = colgen.COLGEN_MIN_COLUMNS
    colgen.COLGEN_MIN_COLUMNS = n_columns
    try:
        yield
    finally:
        colgen.COLGEN_MIN_COLUMNS = saved


def _model(env, starts, goal, params, b: int = 1):
    net = build_rmpn(env, starts)
    m = build_model(net, to_cnf(goal_formula(goal, env)), params, zone_names=env.zone_names)
    return m.with_b(b, b, m.lambda_b)


def _check_lp(m, start=None, reuse=None) -> dict:
    """colgen_lp vs HiGHS on the whole LP: same optimum, feasible z, valid reduced costs."""
    stats: dict = {}
    got = colgen.colgen_lp(m, 60.0, stats, start=start, reuse=reuse)
    want = highs_backend.solve_lp(m, 60.0)
    assert got[0] == want[0]
    if want[0] != "optimal":
        return stats
    _, z, obj, d, _ = got
    assert obj == pytest.approx(want[2], rel=1e-7, abs=1e-7)
    assert float(m.c @ z) == pytest.approx(obj, rel=1e-7, abs=1e-7)
    act = m.A @ z
    assert np.all(act >= m.row_lo - 1e-7) and np.all(act <= m.row_hi + 1e-7)
    # within HiGHS's primal feasibility tolerance (1e-7), as the rows above: a fixed
    # implicant's LP leaves a J_P piece at -4.5e-8 against its bound 0
    assert np.all(z >= m.col_lo - 1e-7) and np.all(z <= m.col_hi + 1e-7)
    # dual feasibility: a column at its lower bound has a reduced cost >= 0
    at_lo = (z <= m.col_lo + 1e-9) & (m.col_hi > m.col_lo)
    assert np.all(d[at_lo] >= -1e-6), d[at_lo].min()
    # and the bound the MILP's fixing relies on: every integer optimum z* of the
    # whole model costs at least z_LP + sum of d over the columns fixable at 0
    st_m, zs, obj_m, _, _ = highs_backend.solve_raw(m, 60.0, 1e-9)
    if zs is not None and st_m == "optimal":
        fix = at_lo & (m.col_lo == 0.0)
        assert obj_m >= obj + float(d[fix] @ zs[fix]) - 1e-6 * max(1.0, abs(obj_m))
    return stats


@settings(max_examples=25, deadline=None)
@given(family_instances())
def test_colgen_lp_is_the_whole_lp(case):
    """On small warehouses (aisles 1-3) and random maps: the LP optimum of the whole model,
    a feasible point of it, and reduced costs that bound every integer solution."""
    env, starts, goal = case
    m = _model(env, starts, goal, PlannerParams())
    assume(m.precheck is None and m.structure is not None and m.structure.kept.size > 0)
    _check_lp(m)


@settings(max_examples=25, deadline=None)
@given(family_instances(), st.integers(0, 2**31 - 1), st.sampled_from([0.0, 0.1, 0.5]))
def test_colgen_from_any_start_is_the_whole_lp(case, seed, share):
    """Started from any column set (an implicant split starts from its joint model's),
    and with each implicant's bounds fixed, the answer is the whole LP's; the set the
    proof ends with holds the start."""
    env, starts, goal = case
    m = _model(env, starts, goal, PlannerParams())
    assume(m.precheck is None and m.structure is not None and m.structure.kept.size > 0)
    start = np.random.default_rng(seed).random(m.n_cols) < share
    stats = _check_lp(m, start)
    if stats.get("proved"):
        assert np.all(stats["keep"][start])
    for cols, vals in m.implicant_splits[:2]:
        _check_lp(m.with_fixed(cols, vals), start)


@settings(max_examples=12, deadline=None)
@given(
    family_instances(),
    st.sampled_from(["!b & (c | d) & !(e & f) & h", "(b & !c) | (d & e & !g)", "(b | c) & e"]),
)
def test_implicant_entries_re_solving_the_joint_restricted_lp_get_the_whole_lp(case, goal):
    """Each implicant entry in turn re-solves the joint model's last restricted LP with
    its own bounds (then grows it): every answer is that entry's whole LP."""
    env, starts, _ = case
    m = _model(env, starts, goal, PlannerParams())
    assume(m.precheck is None and m.structure is not None and m.structure.kept.size > 0)
    assume(m.implicant_splits)
    joint = _check_lp(m)
    lp = joint.get("restricted")
    assume(lp is not None)
    for cols, vals in m.implicant_splits:
        stats = _check_lp(m.with_fixed(cols, vals), reuse=lp)
        assert stats["rounds"] >= 1


def test_colgen_proves_on_an_open_map_with_fewer_columns():
    """An open 40 x 40 map, 6 robots, zones far apart: the proof comes from the restricted
    LP (no fallback to the whole one), over a fraction of the columns."""
    rng = np.random.default_rng(3)
    env = _zoned(np.zeros((40, 40), dtype=bool), rng, radius=2)
    free = np.argwhere(env.obstacle_prob == 0.0)
    idx = rng.choice(len(free), size=6, replace=False)
    starts = [(int(free[i, 1]), int(free[i, 0])) for i in idx]
    m = _model(env, starts, "b & c & d & e", PlannerParams())
    stats = _check_lp(m)
    assert stats["proved"]
    assert stats["columns"] < m.n_cols / 2


@settings(max_examples=25, deadline=None)
@given(family_instances(), st.sampled_from([0.0, 0.3, 0.5]))
def test_a_first_set_of_most_moves_solves_the_whole_lp(case, share):
    """When the first set holds more than COLGEN_MAX_START_SHARE of the moves, the whole
    LP is solved at once (no round), and the answer is the whole LP's as ever."""
    env, starts, goal = case
    m = _model(env, starts, goal, PlannerParams())
    assume(m.precheck is None and m.structure is not None and m.structure.kept.size > 0)
    first = colgen.initial_columns(m)[: m.structure.kept.size].mean()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(colgen, "COLGEN_MAX_START_SHARE", share)
        stats = _check_lp(m)
    assert (stats["rounds"] == 0) == (first > share)
    if first > share:
        assert not stats["proved"]


def test_an_lp_infeasible_over_every_column_is_infeasible_without_the_whole_lp(monkeypatch):
    """Two robots left of a one-cell gap and two zones right of it, no way round: with
    no cell entered twice the LP is infeasible.  The rings grow to every column, and
    then the restricted LP is the whole one with rows left out (fewer constraints), so
    its infeasibility is the whole model's."""
    blocked = np.zeros((3, 5), dtype=bool)
    blocked[:, 2] = True
    blocked[1, 2] = False  # the gap
    zp = np.zeros((3, 5, 2))
    zp[0, 4, 0] = 0.9  # zone b
    zp[2, 4, 1] = 0.9  # zone c
    env = Environment(5, 3, zp, blocked.astype(float))
    m = _model(env, [(0, 0), (0, 2)], "b & c", PlannerParams())
    assert highs_backend.solve_lp(m, 30.0)[0] == "infeasible"
    whole = []
    monkeypatch.setattr(highs_backend, "solve_lp", lambda *a, **k: whole.append(1))
    stats: dict = {}
    got = colgen.colgen_lp(m, 30.0, stats)
    assert got[0] == "infeasible" and got[1] is None
    assert stats["proved"] and stats["rounds"] >= 1 and not whole


@settings(max_examples=30, deadline=None)
@given(family_instances())
def test_plans_with_colgen_equal_the_plain_model(case):
    """Planner with column generation on every model vs the plain model (no region, no
    corridors, no column generation): same status, objective and congestion ``b``."""
    env, starts, goal = case
    params = PlannerParams()
    clear_model_cache()
    with _colgen_from(0):
        cut = plan(env, starts, goal, params)
    clear_model_cache()
    with _colgen_from(10**12):
        full = plan(env, starts, goal, params, restrict=False, corridors=False)
    assert cut.status == full.status, (cut.reason, full.reason)
    if full.ok:
        assert cut.objective == pytest.approx(full.objective, rel=1e-6, abs=1e-6)
        assert cut.b == full.b
        check_paths(env, starts, cut.paths, params.tau_obs)


def test_a_three_wide_warehouse_plan_equals_the_plain_model():
    """A warehouse with three-cell aisles and five far zones: column generation on every
    model vs the plain model solved by the other backend (scipy, no column generation)."""
    rng = np.random.default_rng(11)
    env = _zoned(warehouse(3, 4, 4), rng)
    free = np.argwhere(env.obstacle_prob == 0.0)
    idx = rng.choice(len(free), size=8, replace=False)
    starts = [(int(free[i, 1]), int(free[i, 0])) for i in idx]
    for goal in ("b & c & d & e & f", "(b | c) & e & !f"):
        clear_model_cache()
        with _colgen_from(0):
            cut = plan(env, starts, goal)
        full = plan(env, starts, goal, restrict=False, corridors=False, backend="scipy")
        assert cut.status == full.status == "optimal"
        assert cut.objective == pytest.approx(full.objective, rel=1e-6, abs=1e-6)


@settings(max_examples=80, deadline=None)
@given(st.data())
def test_implied_rows_hold_at_every_corner_of_the_box(data):
    """With finite column bounds, _implied_rows marks exactly the rows within their bounds
    at every vertex of the column box (a linear row's extremes over a box are vertices)."""
    n_r, n_c = data.draw(st.integers(1, 4)), data.draw(st.integers(1, 4))
    coef = st.sampled_from([0.0, 0.0, 1.0, -1.0, 2.0, -0.5])
    A = np.array(data.draw(st.lists(coef, min_size=n_r * n_c, max_size=n_r * n_c)))
    A = A.reshape(n_r, n_c)
    lo = np.array(
        data.draw(st.lists(st.sampled_from([0.0, 1.0, -1.0]), min_size=n_c, max_size=n_c))
    )
    hi = lo + np.array(
        data.draw(st.lists(st.sampled_from([0.0, 1.0, 3.0]), min_size=n_c, max_size=n_c))
    )
    bound = st.sampled_from([-np.inf, -2.0, 0.0, 1.0, 2.0, np.inf])
    r_lo = np.array(data.draw(st.lists(bound, min_size=n_r, max_size=n_r)))
    r_hi = np.maximum(r_lo, np.array(data.draw(st.lists(bound, min_size=n_r, max_size=n_r))))
    implied = _implied_rows(sp.csr_matrix(A), r_lo, r_hi, lo, hi)
    corners = np.array(list(itertools.product(*zip(lo, hi))))  # (2^n, n)
    vals = corners @ A.T  # (2^n, rows)
    holds = np.all((vals >= r_lo - 1e-9) & (vals <= r_hi + 1e-9), axis=0)
    assert np.array_equal(implied, holds)
