"""The planner's first move budget (the goal's cheapest reach, rmpp.planner._reach_moves)
against brute force over zone assignments, zone distances against a plain BFS, and
plans with that budget against the plain model on disjunctive goals."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpp.boolean import parse_boolean, to_nnf, zone_polarity
from rmpp.environment import Environment
from rmpp.logic import evaluate, variables
from rmpp.planner import _goal_within, _reach_moves, clear_model_cache, plan
from rmpp.reachability import zone_distances
from rmpp.scenario import PlannerParams

sys.path.insert(0, str(Path(__file__).parent))
from planner_oracles import check_paths  # noqa: E402
from test_boolean import formulas, letters  # noqa: E402  (random formulas over b..e)
from test_move_bound import family_instances  # noqa: E402
from test_planner_size import _bfs_oracle  # noqa: E402


def _brute(goal, dist: dict[str, int]) -> int | None:
    """Least ``max_{k active} dist[k]`` over the assignments that satisfy ``goal``
    (active zones reachable, the rest inactive); None when none does."""
    zs = sorted(variables(goal))
    best = None
    for bits in itertools.product([False, True], repeat=len(zs)):
        on = {z for z, b in zip(zs, bits) if b}
        if any(z not in dist for z in on) or not evaluate(goal, on):
            continue
        cost = max((dist[z] for z in on), default=0)
        best = cost if best is None else min(best, cost)
    return best


@settings(max_examples=300, deadline=None)
@given(
    formulas,
    st.dictionaries(letters, st.integers(0, 40)),
)
def test_reach_moves_is_a_lower_bound_of_every_satisfying_assignment(goal, dist):
    """Never above the cheapest satisfying assignment's farthest active zone, equal to it
    when every zone has one polarity, and never above the farthest reachable zone."""
    got = _reach_moves(goal, dist)
    want = _brute(goal, dist)
    far = max(dist.values(), default=0)
    assert 0 <= got <= max(far, 0)
    if want is not None:
        assert got <= want
        if "both" not in zone_polarity(goal).values():
            assert got == want


@pytest.mark.parametrize(
    ("goal", "dist", "want"),
    [
        ("b & c & d", {"b": 3, "c": 9, "d": 5}, 9),
        ("b | c", {"b": 30, "c": 4}, 4),
        ("(b & !c) | (d & e & !g)", {"b": 40, "d": 7, "e": 12}, 12),
        ("b & !c", {"b": 6, "c": 1}, 6),
        ("!b", {"b": 5}, 0),
        ("b | c", {"b": 8}, 8),  # c out of reach
        ("b & c", {"b": 8}, 8),  # no assignment: the farthest reachable zone
    ],
)
def test_reach_moves_on_known_goals(goal, dist, want):
    assert _reach_moves(parse_boolean(goal), dist) == want


@settings(max_examples=40, deadline=None)
@given(family_instances())
def test_zone_distances_match_a_plain_bfs(case):
    env, starts, _ = case
    w, h = env.width, env.height
    passable = (env.obstacle_prob.reshape(-1) < 1.0) & (env.obstacle_prob.reshape(-1) <= 0.5)
    flat = [y * w + x for x, y in starts]
    oracle = _bfs_oracle(w, h, passable, flat)
    zones = list(range(env.zone_prob.shape[2]))
    got = zone_distances(env, starts, zones, tau_obs=0.5)
    zp = env.zone_prob.reshape(w * h, -1)
    for k in zones:
        ds = [oracle[c] for c in np.flatnonzero(zp[:, k] > 0) if c in oracle]
        if ds:
            assert got[k] == min(ds)
        else:
            assert k not in got


@settings(max_examples=60, deadline=None)
@given(family_instances())
def test_the_early_stop_keeps_far(case):
    """zone_distances stopped once the goal could hold gives the planner the same far as
    the full search, and every distance it does return is the full search's."""
    env, starts, goal = case
    nnf = to_nnf(parse_boolean(goal))
    wanted = [ord(z) - ord("b") for z, how in zone_polarity(nnf).items() if how != "neg"]
    full = zone_distances(env, starts, wanted, tau_obs=0.5)
    named = {chr(ord("b") + k): d for k, d in full.items()}
    calls = []

    def enough(found, d):
        calls.append((dict(found), d))
        return _goal_within(nnf, {chr(ord("b") + k): v for k, v in found.items()}, d)

    early = zone_distances(env, starts, wanted, tau_obs=0.5, enough=enough)
    assert all(full[k] == d for k, d in early.items())
    assert _reach_moves(nnf, {chr(ord("b") + k): d for k, d in early.items()}) == _reach_moves(
        nnf, named
    )
    for found, d in calls:  # asked with the zones within d, all at their distance
        assert found == {k: v for k, v in full.items() if v <= d}


def _two_ends(width: int) -> tuple[Environment, list]:
    """A corridor: zone b near the robot, zones c and d far, on the other side."""
    zone = np.zeros((1, width, 3))
    zone[0, 2, 0] = 0.9
    zone[0, width - 2, 1] = 0.9
    zone[0, width - 1, 2] = 0.9
    return Environment(width, 1, zone, np.zeros((1, width))), [(0, 0)]


@pytest.mark.parametrize("goal", ["b | (c & d)", "(c & d) | b", "(b & !c) | d", "!b & (c | d)"])
def test_disjunctive_goals_plan_as_the_plain_model(goal):
    """The first budget follows the cheapest disjunct; the plan is still the whole grid's."""
    env, starts = _two_ends(60)
    params = PlannerParams()
    clear_model_cache()
    cut = plan(env, starts, goal, params)
    clear_model_cache()
    full = plan(env, starts, goal, params, restrict=False)
    assert cut.status == full.status
    assert cut.objective == pytest.approx(full.objective, rel=1e-6, abs=1e-6)
    assert cut.b == full.b
    check_paths(env, starts, cut.paths, params.tau_obs)
