"""A smaller region's plan proved optimal by the larger model's LP (rmpp.milp.incumbent),
against the larger model solved in full, and the planner's rounds against the plain model."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

import rmpp.planner as planner
from rmpp.boolean import to_cnf
from rmpp.milp import Incumbent, columns_inside, highs_backend, solve_model
from rmpp.milp.model import build_model
from rmpp.petri import build_rmpn
from rmpp.planner import INCUMBENT_NOTE, clear_model_cache, goal_formula, plan
from rmpp.reachability import move_distances
from rmpp.scenario import PlannerParams

sys.path.insert(0, str(Path(__file__).parent))
from planner_oracles import check_paths  # noqa: E402
from test_move_bound import _zoned, family_instances, warehouse  # noqa: E402

pytestmark = pytest.mark.skipif(not highs_backend.available(), reason="needs highspy")


def _ball(env, starts, radius: int) -> np.ndarray:
    """Flat mask of the free cells within ``radius`` moves of some robot (robots included)."""
    free = (env.obstacle_prob < 1.0).reshape(-1)
    src = np.asarray([y * env.width + x for x, y in starts])
    dist, _ = move_distances(env.width, env.height, free, src, radius)
    return dist <= radius


def _solve(env, starts, goal, params, region=None, incumbent=None):
    net = build_rmpn(env, starts, region=region)
    cnf = to_cnf(goal_formula(goal, env))
    # zones present as the whole grid says (as the planner's rounds build them)
    present = np.any(env.zone_prob[env.obstacle_prob < 1.0] > 0, axis=0)
    model = build_model(
        net, cnf, params, zone_names=env.zone_names, zones_present=present, corridors=None
    )
    return net, model, solve_model(model, net, backend="highs", incumbent=incumbent)


@settings(max_examples=60, deadline=None)
@given(family_instances(), st.integers(0, 6))
def test_a_proved_incumbent_is_the_larger_models_optimum(case, radius):
    """Whenever the test says the small region's plan is optimal for the whole grid's
    model, the whole grid's model solved in full costs exactly that much; whenever it
    does not decide, the solve returns the whole model's own optimum."""
    env, starts, goal = case
    got = _offered(env, starts, goal, radius)
    if got is not None:
        event(f"status {got.status}, by a MILP: {got.incumbent_milp}")


def _offered(env, starts, goal, radius):
    """The whole grid's model solved with the plan of the region within ``radius`` moves
    offered as an incumbent, checked against that model solved in full (None when either
    plain solve is not optimal)."""
    params = PlannerParams()
    net1, _, small = _solve(env, starts, goal, params, region=_ball(env, starts, radius))
    net2, model2, full = _solve(env, starts, goal, params)
    if small.status != "optimal" or full.status != "optimal":
        return None
    assert full.objective <= small.objective + 1e-6 * max(1.0, abs(small.objective))
    inside_cells = np.zeros(env.width * env.height, dtype=bool)
    inside_cells[net1.place_cells] = True
    offer = Incumbent(small.objective, int(small.b), columns_inside(net2, model2, inside_cells))
    got = solve_model(model2, net2, backend="highs", incumbent=offer)
    if got.status == "incumbent":
        assert full.objective == pytest.approx(small.objective, rel=1e-6, abs=1e-6)
        assert got.b == small.b
    else:
        assert got.status == "optimal" and not got.incumbent_milp
        assert got.objective == pytest.approx(full.objective, rel=1e-6, abs=1e-6)
    return got


def test_a_small_region_that_misses_a_cheaper_plan_is_not_proved():
    """A corridor with zone b at both ends: a region holding only the far end has a
    dearer plan, and the test must not take it for the whole grid's optimum."""
    w = 9
    zone = np.zeros((1, w, 1))
    zone[0, 0, 0] = zone[0, w - 1, 0] = 0.9
    from rmpp.environment import Environment

    env = Environment(w, 1, zone, np.zeros((1, w)))
    starts = [(2, 0)]
    region = np.zeros(w, dtype=bool)
    region[2:] = True  # the near end (cell 0) left out: 6 moves instead of 2
    params = PlannerParams()
    net1, _, small = _solve(env, starts, "b", params, region=region)
    net2, model2, full = _solve(env, starts, "b", params)
    assert small.objective > full.objective + 1.0
    inside_cells = np.zeros(w, dtype=bool)
    inside_cells[net1.place_cells] = True
    offer = Incumbent(small.objective, int(small.b), columns_inside(net2, model2, inside_cells))
    got = solve_model(model2, net2, backend="highs", incumbent=offer)
    assert got.status == "optimal"
    assert got.objective == pytest.approx(full.objective, rel=1e-9)


@settings(max_examples=40, deadline=None)
@given(family_instances(), st.booleans(), st.data())
def test_columns_inside_match_a_loop_over_the_transitions(case, contract, data):
    """Contracted or not: a column is inside when each transition it fires stays inside."""
    env, starts, goal = case
    net = build_rmpn(env, starts)
    cnf = to_cnf(goal_formula(goal, env))
    model = build_model(net, cnf, PlannerParams(), zone_names=env.zone_names, corridors=contract)
    cells = np.asarray(
        data.draw(
            st.lists(
                st.booleans(), min_size=env.width * env.height, max_size=env.width * env.height
            )
        )
    )
    got = columns_inside(net, model, cells)
    n_s = model.kept.size
    assert np.all(got[n_s:])
    for j in range(n_s):
        if model.expand is None:
            ts = [int(model.kept[j])]
        else:
            ts = list(model.expand[:, j].nonzero()[0])
        ok = all(
            cells[net.place_cells[net.t_src[t]]] and cells[net.place_cells[net.t_dst[t]]]
            for t in ts
        )
        assert got[j] == ok


def _rounds_case(seed: int, aisle: int):
    """A small warehouse with 5 robots (3 x 3 shelf blocks, aisles ``aisle`` wide)."""
    rng = np.random.default_rng(seed)
    env = _zoned(warehouse(aisle, 3, 3), rng)
    free = np.argwhere(env.obstacle_prob == 0.0)
    idx = rng.choice(len(free), size=5, replace=False)
    return env, [(int(free[i, 1]), int(free[i, 0])) for i in idx]


@pytest.mark.parametrize(
    ("seed", "aisle", "goal"),
    [
        (0, 3, "b & c & d & e & f"),
        (3, 1, "b & c & !d"),
        (0, 2, "(b | c) & e & !f"),
        (2, 3, "!b & (c | d) & !(e & f) & h"),
    ],
)
def test_plans_kept_by_the_incumbent_equal_the_plain_model(seed, aisle, goal, monkeypatch):
    """Over first budgets from 0 up, some round keeps its plan by the LP bound, and
    every plan equals the plain model's (status, objective, b, valid paths).

    The first budget's estimate of ``J_P`` is left out, so that small budgets
    do take a second round (with it, one round is usually enough)."""
    monkeypatch.setattr(planner, "_reward_moves", lambda *a, **k: 0.0)
    env, starts = _rounds_case(seed, aisle)
    params = PlannerParams()
    clear_model_cache()
    full = plan(env, starts, goal, params, restrict=False, corridors=False)
    kept = 0
    saved = planner._FIRST_BUDGET
    try:
        for first in (0, 2, 4, 8, 16):
            planner._FIRST_BUDGET = first
            clear_model_cache()
            cut = plan(env, starts, goal, params)
            assert cut.status == full.status, (cut.reason, full.reason)
            if full.ok:
                assert cut.objective == pytest.approx(full.objective, rel=1e-6, abs=1e-6)
                assert cut.b == full.b
                check_paths(env, starts, cut.paths, params.tau_obs)
            kept += INCUMBENT_NOTE in cut.reason
    finally:
        planner._FIRST_BUDGET = saved
    assert kept > 0


def test_the_milp_that_searches_for_a_cheaper_plan_keeps_the_larger_optimum(monkeypatch):
    """Seeded small maps where the LP bound does not decide: the MILP over the columns a
    cheaper plan can fire, with one leaving the small region, either finds the whole
    model's optimum or proves the small region's plan optimal (checked against the
    whole model solved in full), and both outcomes occur."""
    import rmpp.milp.solve as solve

    real = solve._cheaper_plan
    outcomes: list[bool] = []

    def counted(*args):
        out = real(*args)
        outcomes.append(out[1] is not None)
        return out

    monkeypatch.setattr(solve, "_cheaper_plan", counted)
    by_milp = 0
    for seed in range(12):
        rng = np.random.default_rng(seed)
        n = int(rng.integers(8, 16))
        env = _zoned(rng.random((n, n)) < 0.1, rng)
        free = np.argwhere(env.obstacle_prob == 0.0)
        idx = rng.choice(len(free), size=int(rng.integers(3, 12)), replace=False)
        starts = [(int(free[i, 1]), int(free[i, 0])) for i in idx]
        for goal in ("b & c & d & e & f", "b & c & !d", "b & c & d"):
            for radius in (2, 3, 4):
                got = _offered(env, starts, goal, radius)
                by_milp += got is not None and got.incumbent_milp
    assert by_milp > 0 and any(outcomes) and not all(outcomes)
