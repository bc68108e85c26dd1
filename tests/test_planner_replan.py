"""Replans after a probability change reuse the model structure and give the cold plan."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpp.boolean import parse_boolean, to_cnf
from rmpp.environment import Environment
from rmpp.milp import build_model
from rmpp.petri import build_rmpn
from rmpp.planner import clear_model_cache, plan
from rmpp.scenario import PlannerParams, load_scenario

sys.path.insert(0, str(Path(__file__).parent))
from planner_oracles import check_paths, instances  # noqa: E402

DATA = Path(__file__).parent / "data"


def _same_model(a, b):
    for f in ("c", "row_lo", "row_hi", "col_lo", "col_hi", "integrality", "kept"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert a.A.shape == b.A.shape and (a.A != b.A).nnz == 0
    assert (a.x_cols, a.s_cols, a.t_cols, a.precheck) == (b.x_cols, b.s_cols, b.t_cols, b.precheck)


def _perturbed(env: Environment, factors: np.ndarray, obst: np.ndarray) -> Environment:
    out = env.copy()
    out.zone_prob = np.clip(env.zone_prob * factors.reshape(env.zone_prob.shape), 0.0, 1.0)
    out.obstacle_prob = np.where(
        env.obstacle_prob < 1.0, obst.reshape(env.obstacle_prob.shape), 1.0
    )
    return out


@st.composite
def replans(draw):
    env, starts, goal, params = draw(instances())
    n = env.zone_prob.size
    factors = draw(st.lists(st.sampled_from([0.0, 0.5, 1.0, 1.3, 2.5]), min_size=n, max_size=n))
    m = env.obstacle_prob.size
    obst = draw(st.lists(st.sampled_from([0.0, 0.2, 0.6]), min_size=m, max_size=m))
    env2 = _perturbed(env, np.array(factors), np.array(obst))
    starts2 = starts
    if draw(st.booleans()):  # the robots have moved (to free cells of the first map)
        free = [(x, y) for y in range(env.height) for x in range(env.width)]
        free = [c for c in free if env.obstacle_prob[c[1], c[0]] < 1.0]
        starts2 = draw(st.permutations(free))[: len(starts)]
    return env, env2, starts, starts2, goal, params


@settings(max_examples=50)
@given(replans())
def test_replan_with_reused_structure_equals_cold_plan(case):
    """Same model arrays, same status, reason, objective and paths as planning from scratch."""
    env1, env2, starts1, starts2, goal, params = case
    for restrict in (True, False):  # the move-budget region, and every cell
        clear_model_cache()
        plan(env1, starts1, goal, params, backend="highs", restrict=restrict)
        warm = plan(env2, starts2, goal, params, backend="highs", restrict=restrict)
        clear_model_cache()
        cold = plan(env2, starts2, goal, params, backend="highs", restrict=restrict)
        assert not cold.reused_structure
        assert (warm.status, warm.reason, warm.paths) == (cold.status, cold.reason, cold.paths)
        assert warm.b == cold.b
        assert warm.objective == cold.objective or np.isnan(warm.objective + cold.objective)
        if warm.ok:
            check_paths(env2, starts2, warm.paths, params.tau_obs)
    # which replans reuse the structure, on models over every cell (restrict=False)
    net1, net2 = build_rmpn(env1, starts1), build_rmpn(env2, starts2)
    cnf = to_cnf(parse_boolean(goal))
    first = build_model(net1, cnf, params)
    reused = build_model(net2, cnf, params, structure=first.structure)
    _same_model(reused, build_model(net2, cnf, params))
    same = (
        np.array_equal(net1.place_cells, net2.place_cells)
        and np.array_equal(env1.obstacle_prob > params.tau_obs, env2.obstacle_prob > params.tau_obs)
        and np.array_equal(first.structure.reach, reused.structure.reach)
    )
    assert (reused.structure is first.structure) == same
    assert warm.reused_structure == same


def test_robots_moving_inside_their_region_reuse_the_structure():
    s = load_scenario(DATA / "thesis_5_1.toml")
    clear_model_cache()
    # over every cell: the move-budget region follows the robots, so it changes
    p1 = plan(s.environment, s.robots, "b & c", s.planner, restrict=False)
    moved = [p1.paths[0][2], p1.paths[1][3]]  # part-way along the plan
    p2 = plan(s.environment, moved, "b & c", s.planner, restrict=False)
    assert p2.reused_structure and p2.ok and p2.final_cells == p1.final_cells
    assert p2.n_moves == p1.n_moves - 5


def test_obstacle_crossing_tau_obs_rebuilds():
    """A cell that becomes blocked changes the structure: no reuse, and it is avoided."""
    s = load_scenario(DATA / "thesis_5_1.toml")
    clear_model_cache()
    p1 = plan(s.environment, s.robots, "b & c", s.planner)
    env2 = s.environment.copy()
    env2.zone_prob = env2.zone_prob * 0.99
    p2 = plan(env2, s.robots, "b & c", s.planner)
    assert not p1.reused_structure and p2.reused_structure and p2.ok
    env3 = env2.copy()
    env3.obstacle_prob[0, 3] = 0.9  # cell (3, 0) on robot 0's straight run
    p3 = plan(env3, s.robots, "b & c", s.planner)
    assert not p3.reused_structure and p3.ok
    check_paths(env3, s.robots, p3.paths, s.planner.tau_obs)
    assert all((3, 0) not in p for p in p3.paths)
    # avoiding (3, 0) forbids the same transitions as blocking it: the same structure
    p4 = plan(env2, s.robots, "b & c", s.planner, avoid_cells=[(3, 0)])
    assert p4.reused_structure and p4.paths == p3.paths
    # pinning a robot is another structure
    p5 = plan(env2, s.robots, "b", s.planner, pinned_cells=[s.robots[1]])
    assert not p5.reused_structure and p5.paths[1] == [s.robots[1]]


def test_structure_of_another_net_is_ignored():
    s = load_scenario(DATA / "thesis_5_1.toml")
    cnf = to_cnf(parse_boolean("b"))
    a = build_model(build_rmpn(s.environment, s.robots), cnf, s.planner)
    # fewer robots in the same region: the same structure
    net = build_rmpn(s.environment, s.robots[:1])
    b = build_model(net, cnf, s.planner, structure=a.structure)
    assert b.structure is a.structure
    _same_model(b, build_model(net, cnf, s.planner))
    # a certain obstacle removes a place: another structure
    env = s.environment.copy()
    env.obstacle_prob[0, 3] = 1.0  # cell (3, 0), free in the thesis map
    net = build_rmpn(env, s.robots)
    c = build_model(net, cnf, s.planner, structure=a.structure)
    assert c.structure is not a.structure
    _same_model(c, build_model(net, cnf, s.planner))


def test_structure_arrays_are_read_only():
    s = load_scenario(DATA / "thesis_5_1.toml")
    m = build_model(
        build_rmpn(s.environment, s.robots), to_cnf(parse_boolean("b")), PlannerParams()
    )
    with pytest.raises(ValueError):
        m.structure.reach[0] = False
