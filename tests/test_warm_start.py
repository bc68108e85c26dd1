"""A smaller region's LP basis carried to a larger model (rmpp.milp.warm_start): the
LP started from it has the cold LP's optimum and dual-feasible reduced costs, and the
planner's rounds give the same plans with and without it."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

import rmpp.planner as planner
from rmpp.boolean import to_cnf
from rmpp.milp import colgen, highs_backend
from rmpp.milp.model import build_model
from rmpp.milp.warm_start import BASIC, LpBasis, ModelKeys, carry_basis, model_keys
from rmpp.petri import build_rmpn
from rmpp.planner import clear_model_cache, goal_formula, plan
from rmpp.scenario import PlannerParams

sys.path.insert(0, str(Path(__file__).parent))
from planner_oracles import check_paths  # noqa: E402
from test_incumbent import _ball, _rounds_case  # noqa: E402
from test_move_bound import family_instances  # noqa: E402

pytestmark = pytest.mark.skipif(not highs_backend.available(), reason="needs highspy")


@pytest.fixture(autouse=True, scope="module")
def _rounds_whatever_the_first_set():
    """Column generation runs its rounds on these small models, whose first set holds
    most moves (else colgen_lp solves the whole LP, and its basis is a plain one)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(colgen, "COLGEN_MAX_START_SHARE", 1.0)
        yield


def _model(env, starts, goal, region):
    net = build_rmpn(env, starts, region=region)
    present = np.any(env.zone_prob[env.obstacle_prob < 1.0] > 0, axis=0)
    model = build_model(
        net,
        to_cnf(goal_formula(goal, env)),
        PlannerParams(),
        zone_names=env.zone_names,
        zones_present=present,
    )
    return net, model.with_b(1, 1, model.lambda_b)  # the planner's LPs have b fixed


def _dual_feasible(model, z, dj, tol=1e-6):
    """Reduced costs of an optimum: >= 0 at a lower bound, <= 0 at an upper, 0 between."""
    lo, hi = model.col_lo, model.col_hi
    at_lo = np.isclose(z, lo, atol=1e-7)
    at_hi = np.isclose(z, hi, atol=1e-7)
    free = ~at_lo & ~at_hi
    return (
        np.all(dj[at_lo & ~at_hi] >= -tol)
        and np.all(dj[at_hi & ~at_lo] <= tol)
        and np.all(np.abs(dj[free]) <= tol)
    )


@settings(max_examples=50, deadline=None)
@given(family_instances(), st.integers(0, 5), st.integers(1, 4))
def test_a_carried_basis_starts_the_same_lp(case, radius, grow):
    """The larger region's LP, started from the smaller one's optimal basis, ends at the
    cold solve's optimum with dual-feasible reduced costs; the carried basis has one
    basic entry per row."""
    env, starts, goal = case
    net1, m1 = _model(env, starts, goal, _ball(env, starts, radius))
    net2, m2 = _model(env, starts, goal, _ball(env, starts, radius + grow))
    if m1.precheck is not None or m2.precheck is not None:
        return
    readers: list = []
    st1 = highs_backend.solve_lp(m1, 30.0, basis_out=readers)
    if st1[0] != "optimal":
        return
    keys1, keys2 = model_keys(net1, m1), model_keys(net2, m2)
    assert keys1 is not None and keys2 is not None
    cols, rows = readers[0]()
    assert cols.size == m1.n_cols and rows.size == m1.n_rows
    assert np.count_nonzero(cols == BASIC) + np.count_nonzero(rows == BASIC) == m1.n_rows
    start = carry_basis(LpBasis(keys1, cols, rows), keys2)
    event("carried" if start is not None else "not carried")
    cold = highs_backend.solve_lp(m2, 30.0)
    if start is None:
        return
    assert start[0].size == m2.n_cols and start[1].size == m2.n_rows
    assert np.count_nonzero(start[0] == BASIC) + np.count_nonzero(start[1] == BASIC) == m2.n_rows
    warm = highs_backend.solve_lp(m2, 30.0, start=start)
    assert warm[0] == cold[0]
    if cold[0] == "optimal":
        assert warm[2] == pytest.approx(cold[2], rel=1e-7, abs=1e-7)
        assert _dual_feasible(m2, warm[1], warm[3])
        assert np.all(m2.A @ warm[1] >= m2.row_lo - 1e-7)
        assert np.all(m2.A @ warm[1] <= m2.row_hi + 1e-7)
    _check_colgen_from(m2, start, cold)


def _check_colgen_from(model, start, cold):
    """Column generation started from the carried basis ends at the cold optimum, with
    dual-feasible reduced costs of every column."""
    if model.structure is None:
        return
    stats: dict = {}
    got = colgen.colgen_lp(model, 30.0, stats, start_basis=start)
    event(f"colgen from a basis: started {stats.get('started')}")
    assert got[0] == cold[0]
    if cold[0] == "optimal":
        assert got[2] == pytest.approx(cold[2], rel=1e-7, abs=1e-7)
        assert _dual_feasible(model, got[1], got[3])


@settings(max_examples=80, deadline=None)
@given(family_instances(), st.integers(0, 5), st.integers(1, 4))
def test_a_column_generation_basis_starts_the_same_lp(case, radius, grow):
    """The basis column generation ends with, read as one of the whole model (left-out
    columns at 0, left-out rows basic), has one basic entry per row and gives a primal
    feasible point of it; the model's own LP and the larger region's, started from it,
    end at the cold solves' optima with dual-feasible reduced costs."""
    env, starts, goal = case
    net1, m1 = _model(env, starts, goal, _ball(env, starts, radius))
    net2, m2 = _model(env, starts, goal, _ball(env, starts, radius + grow))
    if m1.precheck is not None or m2.precheck is not None or m1.structure is None:
        event("precheck")
        return
    readers: list = []
    stats: dict = {}
    got = colgen.colgen_lp(m1, 30.0, stats, basis_out=readers)
    if got[0] != "optimal" or not stats.get("proved"):
        event(f"colgen {got[0]}, proved {stats.get('proved')}")
        return
    cols, rows = readers[0]()
    assert cols.size == m1.n_cols and rows.size == m1.n_rows
    assert np.count_nonzero(cols == BASIC) + np.count_nonzero(rows == BASIC) == m1.n_rows
    assert np.all(cols[~stats["keep"]] != BASIC)  # left-out columns sit at 0
    # the basis's own point is the restricted optimum: feasible for the whole model
    act = m1.A @ got[1]
    assert np.all(act >= m1.row_lo - 1e-7) and np.all(act <= m1.row_hi + 1e-7)
    for m, start in ((m1, (cols, rows)), (m2, None)):
        if start is None:
            keys1, keys2 = model_keys(net1, m1), model_keys(net2, m2)
            assert keys1 is not None and keys2 is not None
            start = carry_basis(LpBasis(keys1, cols, rows), keys2)
            event("carried" if start is not None else "not carried")
            if start is None:
                return
        cold = highs_backend.solve_lp(m, 30.0)
        warm = highs_backend.solve_lp(m, 30.0, start=start)
        assert warm[0] == cold[0]
        if cold[0] == "optimal":
            assert warm[2] == pytest.approx(cold[2], rel=1e-7, abs=1e-7)
            assert _dual_feasible(m, warm[1], warm[3])
        _check_colgen_from(m, start, cold)


def test_the_smaller_models_columns_keep_their_status():
    """Each column and row of the smaller model keeps its status; new columns start at
    their lower bound and new rows basic."""
    keys1 = ModelKeys(cols=np.array([5, 9, -1]), rows=np.array([2, 7, 20]), n_cells=10)
    keys2 = ModelKeys(cols=np.array([9, 4, 5, -1]), rows=np.array([7, 3, 2, 20]), n_cells=10)
    basis = LpBasis(keys1, np.array([1, 0, 1], np.int8), np.array([0, 1, 0], np.int8))
    cols, rows = carry_basis(basis, keys2)
    assert cols.tolist() == [0, 0, 1, 1]  # 9 nonbasic, 4 new, 5 basic, -1 basic
    assert rows.tolist() == [1, 1, 0, 0]  # 7 basic, 3 new (basic), 2 and the other row
    # another goal or parameters: other columns differ in number, nothing is carried
    other = ModelKeys(cols=np.array([9, 5, -1, -2]), rows=keys2.rows, n_cells=10)
    assert carry_basis(basis, other) is None


def test_a_basis_with_too_few_basic_entries_is_not_carried():
    keys1 = ModelKeys(cols=np.array([5, -1]), rows=np.array([2, 20]), n_cells=10)
    # a row of the smaller model missing from the larger one: a basic slack lost
    keys2 = ModelKeys(cols=np.array([5, -1]), rows=np.array([3, 20]), n_cells=10)
    basis = LpBasis(keys1, np.array([1, 0], np.int8), np.array([1, 0], np.int8))
    assert carry_basis(basis, keys2) is not None  # row 3 is new, basic: 2 basic, 2 rows
    basis = LpBasis(keys1, np.array([0, 0], np.int8), np.array([1, 1], np.int8))
    keys3 = ModelKeys(cols=np.array([5, -1]), rows=np.array([20, 30]), n_cells=10)
    assert carry_basis(basis, keys3) is None  # the other-row counts differ (1 vs 2)


@pytest.mark.parametrize(
    ("seed", "aisle", "goal", "colgen_from"),
    [
        (0, 3, "b & c & d & e & f", None),
        (3, 1, "b & c & !d", None),
        (1, 2, "b & c & d & e & f", None),
        (0, 3, "b & c & d & e & f", 0),
        (1, 2, "b & c & d & e & f", 0),
    ],
)
def test_rounds_plan_the_same_with_and_without_the_carried_basis(
    seed, aisle, goal, colgen_from, monkeypatch
):
    """Over first budgets from 0 up, the plans with the carried basis equal those with
    cold LPs (status, objective, b, valid paths), and some round did start warm; also
    when every LP is solved by column generation (``colgen_from`` 0), whose basis is
    the one carried."""
    monkeypatch.setattr(planner, "_reward_moves", lambda *a, **k: 0.0)
    if colgen_from is not None:
        monkeypatch.setattr(colgen, "COLGEN_MIN_COLUMNS", colgen_from)
    env, starts = _rounds_case(seed, aisle)
    params = PlannerParams()
    carried = 0
    real = planner._carried_basis

    def counting(*a):
        nonlocal carried
        got = real(*a)
        carried += got is not None
        return got

    saved = planner._FIRST_BUDGET
    try:
        for first in (0, 2, 4, 8):
            planner._FIRST_BUDGET = first
            monkeypatch.setattr(planner, "_carried_basis", counting)
            clear_model_cache()
            warm = plan(env, starts, goal, params)
            monkeypatch.setattr(planner, "_carried_basis", lambda *a: None)
            clear_model_cache()
            cold = plan(env, starts, goal, params)
            assert warm.status == cold.status
            if cold.ok:
                assert warm.objective == pytest.approx(cold.objective, rel=1e-6, abs=1e-6)
                assert warm.b == cold.b
                check_paths(env, starts, warm.paths, params.tau_obs)
    finally:
        planner._FIRST_BUDGET = saved
    assert carried > 0
