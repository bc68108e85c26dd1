"""The final-marking proof (rmpp.milp.final_marking) against independent oracles.

* the recovered place weights reproduce the side rows on random firings;
* the disjoint flow costs what networkx's min-cost flow (node-split graph) costs,
  and is infeasible exactly when that is;
* whenever the proof returns a plan, the plan is feasible for the model and
  costs what the plain MILP (HiGHS on the whole model, no shortcut) costs;
* on families of maps the planner's plans equal the plain model's, and both
  outcomes occur (proved, and handed back to the MILP when robots must make way).
"""

from __future__ import annotations

import sys
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

import rmpp.milp.final_marking as fm
import rmpp.milp.solve as solve_module
from rmpp.boolean import to_cnf
from rmpp.environment import Environment
from rmpp.milp import highs_backend
from rmpp.milp.model import build_model
from rmpp.petri import build_rmpn
from rmpp.planner import clear_model_cache, goal_formula, plan
from rmpp.scenario import PlannerParams

sys.path.insert(0, str(Path(__file__).parent))
from planner_oracles import check_paths  # noqa: E402
from test_boolean import formulas  # noqa: E402  (random formulas over b..e)
from test_move_bound import ISSUE_GOALS, _zoned, warehouse  # noqa: E402

GOALS = tuple(ISSUE_GOALS)  # the five goal shapes of the issue


@pytest.fixture(autouse=True, scope="module")
def _every_size():
    """Small test models count as large (the shortcut's size floor and column share are
    for speed only)."""
    saved = fm.FINAL_MARKING_MIN_MOVES, fm.FINAL_MARKING_MAX_SHARE
    fm.FINAL_MARKING_MIN_MOVES, fm.FINAL_MARKING_MAX_SHARE = 0, float("inf")
    yield
    fm.FINAL_MARKING_MIN_MOVES, fm.FINAL_MARKING_MAX_SHARE = saved


def _plain_plan(env, starts, goal, monkeypatch, **kw):
    """The whole grid's model solved by the MILP, without the final-marking proof."""
    with monkeypatch.context() as m:
        m.setattr(solve_module, "solve_by_final_marking", lambda *a, **k: None)
        clear_model_cache()
        return plan(env, starts, goal, PlannerParams(), restrict=False, corridors=False, **kw)


def _instance(seed: int, kind: str, n_robots: int):
    rng = np.random.default_rng(seed)
    if kind == "random":
        n = int(rng.integers(8, 16))
        blocked = rng.random((n, n)) < float(rng.choice([0.1, 0.25]))
    else:
        blocked = warehouse(int(kind[2]), int(rng.integers(1, 4)), int(rng.integers(1, 4)))
    env = _zoned(blocked, rng, radius=int(rng.integers(1, 3)))
    free = np.argwhere(env.obstacle_prob == 0.0)
    idx = rng.choice(len(free), size=min(n_robots, len(free)), replace=False)
    return env, [(int(free[i, 1]), int(free[i, 0])) for i in idx]


@st.composite
def instances(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    kind = draw(st.sampled_from(["random", "wh1", "wh2", "wh3"]))
    env, starts = _instance(seed, kind, draw(st.integers(1, 8)))
    goal = draw(st.one_of(st.sampled_from(GOALS), formulas))
    return env, starts, goal


def _model(env: Environment, starts, goal, params=None):
    params = params or PlannerParams()
    net = build_rmpn(env, starts)
    cnf = to_cnf(goal_formula(goal, env))
    model = build_model(net, cnf, params, zone_names=env.zone_names)
    return model.with_b(1, 1, model.lambda_b)


@settings(max_examples=40, deadline=None)
@given(instances(), st.integers(0, 2**31 - 1))
def test_the_weights_reproduce_the_side_rows_on_random_firings(case, seed):
    env, starts, goal = case
    model = _model(env, starts, goal)
    if model.precheck is not None or model.structure is None:
        return
    found = fm.marking_weights(model)
    assert found is not None  # every side row of a planning model reads the marking
    rows, W = found
    st_ = model.structure
    rng = np.random.default_rng(seed)
    n_s = st_.kept.size
    sigma = rng.integers(0, 3, size=n_s).astype(float)
    direct = model.A[rows][:, :n_s] @ sigma
    through_marking = W @ (st_.Cs @ sigma)
    assert np.allclose(direct, through_marking, rtol=1e-9, atol=1e-9)
    # every row with a move coefficient is covered; the others read no move
    first = st_.touched.size + st_.n_congestion
    others = np.setdiff1d(np.arange(first, model.n_rows), rows)
    assert model.A[others][:, :n_s].nnz == 0


def test_a_side_row_that_is_not_a_marking_function_is_refused():
    env, starts = _instance(3, "random", 4)
    model = _model(env, starts, "b & c")
    rows, _ = fm.marking_weights(model)
    A = model.A.tolil()
    st_ = model.structure
    # one move's coefficient changed alone: no place weights give it any more
    j = int(model.A[rows[0], : st_.kept.size].indices[0])
    A[rows[0], j] += 0.5
    bad = type(model)(**{**model.__dict__, "A": A.tocsr()})
    assert fm.marking_weights(bad) is None


def _networkx_flow_cost(model, targets) -> float | None:
    """Min-cost flow on the node-split graph (entries of a place <= 1), by networkx."""
    st_ = model.structure
    n_s = st_.kept.size
    G = nx.DiGraph()
    for p in st_.entered:
        G.add_edge(("in", int(p)), ("out", int(p)), capacity=1, weight=0)
    scale = 10**6  # networkx wants integer weights
    for j in range(n_s):
        w = int(round(model.c[j] * scale))
        G.add_edge(("out", int(st_.src[j])), ("in", int(st_.dst[j])), capacity=1, weight=w)
    for s in model.start_places:
        G.add_edge("S", ("out", int(s)), capacity=1, weight=0)
    for t in targets:
        G.add_edge(("out", int(t)), "T", capacity=1, weight=0)
    n = len(model.start_places)
    G.nodes["S"]["demand"] = -n
    G.nodes["T"]["demand"] = n
    try:
        flow = nx.min_cost_flow(G)
    except nx.NetworkXUnfeasible:
        return None
    return nx.cost_of_flow(G, flow) / scale


@settings(max_examples=40, deadline=None)
@given(instances(), st.integers(0, 2**31 - 1))
def test_the_disjoint_flow_is_networkxs_min_cost_flow(case, seed):
    env, starts, goal = case
    model = _model(env, starts, goal)
    if model.structure is None or model.start_places is None:
        return
    st_ = model.structure
    rng = np.random.default_rng(seed)
    reach = np.flatnonzero(st_.row_of >= 0)
    n = model.start_places.size
    if reach.size < n:
        return
    targets = rng.choice(reach, size=n, replace=False)
    got = fm.disjoint_flow(model, targets)
    want = _networkx_flow_cost(model, targets)
    event("feasible" if want is not None else "infeasible")
    if want is None:
        assert got is None
        return
    assert got is not None
    assert float(model.c[: st_.kept.size] @ got) == pytest.approx(want, abs=1e-5)
    # the firing reaches the targets and enters no place twice
    m0 = np.zeros(st_.reach.size)
    m0[model.start_places] = 1
    m = m0 + st_.Cs @ got
    want_m = np.zeros_like(m)
    want_m[targets] = 1
    assert np.allclose(m, want_m)
    entries = np.bincount(st_.dst, weights=got, minlength=st_.reach.size)
    assert entries.max(initial=0) <= 1 + 1e-9


@settings(max_examples=60, deadline=None)
@given(instances())
def test_a_proved_plan_is_feasible_and_as_good_as_the_plain_milp(case):
    env, starts, goal = case
    model = _model(env, starts, goal)
    if model.precheck is not None:
        return
    stats: dict = {}
    got = fm.solve_by_final_marking(model, highs_backend, 30.0, 1e-7, stats)
    plain = highs_backend.solve_raw(model, 60.0, 1e-7)
    event("not proved" if got is None else got[0])
    if got is None:
        return
    status, z, obj, gap, _ = got
    if status == "infeasible":  # the relaxation is: so is the model, at every b
        assert stats["infeasible_every_b"] and plain[0] == "infeasible"
        loose = model.with_b(2, 2, model.lambda_b)
        assert highs_backend.solve_raw(loose, 60.0, 1e-7)[0] == "infeasible"
        return
    assert status == "optimal" and stats["final_marking"]
    assert plain[0] == "optimal"
    act = model.A @ z
    assert np.all(act >= model.row_lo - 1e-6) and np.all(act <= model.row_hi + 1e-6)
    assert np.all(np.abs(z[model.integrality > 0] - np.rint(z[model.integrality > 0])) < 1e-9)
    assert obj == pytest.approx(float(model.c @ z), abs=1e-9)
    assert obj == pytest.approx(plain[2], rel=1e-5, abs=1e-5)
    assert stats["lp_bound"] <= plain[2] + 1e-5 * max(1.0, abs(plain[2]))


def _bottleneck() -> tuple[Environment, list]:
    """Two robots left of a one-cell gap, their two zones right of it.

    Both shortest paths enter the gap; entering no cell twice, one robot takes
    the long way round (a corridor below): the flow costs more than the
    assignment, so the proof hands the model back to the MILP.
    """
    blocked = np.zeros((5, 9), dtype=bool)
    blocked[0:3, 4] = True
    blocked[1, 4] = False  # the gap
    blocked[3, 1:8] = True  # row 4 is the way round, joined at x = 0 and x = 8
    zp = np.zeros((5, 9, 2))
    zp[0, 5, 0] = 0.9  # zone b
    zp[2, 5, 1] = 0.9  # zone c
    env = Environment(9, 5, zp, blocked.astype(float))
    return env, [(3, 0), (3, 2)]


def test_when_robots_must_make_way_the_milp_decides(monkeypatch):
    env, starts = _bottleneck()
    model = _model(env, starts, "b & c")
    assert fm.solve_by_final_marking(model, highs_backend, 30.0, 1e-7, {}) is None
    clear_model_cache()
    got = plan(env, starts, "b & c", PlannerParams())
    full = _plain_plan(env, starts, "b & c", monkeypatch)
    assert got.status == full.status
    assert fm.FINAL_MARKING_NOTE not in got.reason


@pytest.mark.parametrize("kind", ["random", "wh2", "wh3"])
def test_plans_through_the_final_marking_equal_the_plain_model(kind, monkeypatch):
    """Across a family of maps and goals, planner plans equal the plain model's, and
    the proof decides most of them."""
    proved = 0
    cases = 0
    for seed in range(4):
        env, starts = _instance(100 + seed, kind, 6)
        for goal in GOALS[:: 1 + seed % 2]:
            clear_model_cache()
            cut = plan(env, starts, goal, PlannerParams())
            full = _plain_plan(env, starts, goal, monkeypatch)
            assert cut.status == full.status, (cut.reason, full.reason)
            cases += 1
            if full.ok:
                assert cut.objective == pytest.approx(full.objective, rel=1e-6, abs=1e-6)
                check_paths(env, starts, cut.paths, PlannerParams().tau_obs)
                proved += fm.FINAL_MARKING_NOTE in cut.reason
    assert proved >= cases // 2


def test_the_scipy_backend_proves_the_same_plans():
    """Bundles solve with scipy's milp: the proof there gives the same optimum."""
    from rmpp.milp import scipy_backend

    both = 0
    for seed in range(6):
        env, starts = _instance(200 + seed, "random", 5)
        for goal in GOALS[:3]:
            model = _model(env, starts, goal)
            if model.precheck is not None:
                continue
            a = fm.solve_by_final_marking(model, highs_backend, 30.0, 1e-7, {})
            b = fm.solve_by_final_marking(model, scipy_backend, 30.0, 1e-7, {})
            assert (a is None) == (b is None)
            if a is not None:
                both += 1
                assert b[0] == a[0]
                if a[0] == "optimal":
                    assert b[2] == pytest.approx(a[2], rel=1e-6, abs=1e-6)
    assert both > 0


def test_pinned_robots_and_avoided_cells_plan_as_the_plain_model(monkeypatch):
    """Replanning pins robots that cannot move and avoids cells: same plans either way."""
    proved = 0
    for seed in range(5):
        env, starts = _instance(300 + seed, "random", 6)
        rng = np.random.default_rng(seed)
        pinned = [starts[0]]
        free = [
            (int(x), int(y))
            for y, x in np.argwhere(env.obstacle_prob == 0.0)
            if (int(x), int(y)) not in starts
        ]
        avoid = [free[i] for i in rng.choice(len(free), size=3, replace=False)]
        for goal in ("b & c", "(b | c) & !d"):
            kw = {"avoid_cells": avoid, "pinned_cells": pinned}
            clear_model_cache()
            cut = plan(env, starts, goal, PlannerParams(), **kw)
            full = _plain_plan(env, starts, goal, monkeypatch, **kw)
            assert cut.status == full.status, (cut.reason, full.reason)
            if full.ok:
                assert cut.objective == pytest.approx(full.objective, rel=1e-6, abs=1e-6)
                check_paths(env, starts, cut.paths, PlannerParams().tau_obs, avoid, pinned)
                proved += fm.FINAL_MARKING_NOTE in cut.reason
    assert proved > 0
