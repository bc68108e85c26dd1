"""The move bound of a goal (rmpp.move_bound): below every plan's moves, and the region it
tightens never changes the optimum (warehouse maps with aisles 1-3 cells wide, random maps)."""

from __future__ import annotations

import itertools
import math
import sys
from collections import deque
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import rmpp.planner as planner
from rmpp.boolean import to_cnf
from rmpp.environment import Environment
from rmpp.logic import evaluate
from rmpp.move_bound import goal_move_bound
from rmpp.planner import clear_model_cache, goal_formula, plan
from rmpp.reachability import budget_region
from rmpp.scenario import PlannerParams

sys.path.insert(0, str(Path(__file__).parent))
from planner_oracles import check_paths, draw_grid  # noqa: E402

GOALS = ["b", "b & c", "b & c & d", "b & c & !d", "(b | c) & d", "(b & !c) | (c & d)", "!b"]
ISSUE_GOALS = [
    "b & c & d & e & f",
    "!b & (c | d) & !(e & f) & h",
    "b & c & !d",
    "(b | c) & e & !f",
    "(b & !c) | (d & e & !g)",
]


def _distances(env: Environment, start, tau_obs: float) -> dict:
    """Plain BFS move distances from ``start`` over cells a robot may enter."""
    dist = {tuple(start): 0}
    q = deque([tuple(start)])
    while q:
        c = q.popleft()
        for n in env.neighbours(c):
            if n not in dist and env.obstacle_prob[n[1], n[0]] <= tau_obs:
                dist[n] = dist[c] + 1
                q.append(n)
    return dist


def _brute_force(env: Environment, starts, goal: str, params: PlannerParams):
    """Least moves of a plan, and least moves of all paths but one, over every placement.

    A placement of the robots on distinct cells satisfies the goal when the zones
    with ``w_k . m <= log(1 - tau)`` make it true and every other zone has
    ``w_k . m >= log(1 - tau) + margin`` (the MILP's activation rule).  The paths
    of a plan ending there are at least the BFS distances of some assignment of
    robots to the cells.  ``None`` when no placement satisfies the goal.
    """
    f = goal_formula(goal, env)
    tau_p = math.log1p(-params.tau)
    dist = [_distances(env, s, params.tau_obs) for s in starts]
    cells = sorted(set().union(*dist))
    best_total = best_rest = math.inf
    for place in itertools.combinations(cells, len(starts)):
        active, ok = set(), True
        for k, letter in enumerate(env.zone_letters):
            u = sum(math.log(max(1.0 - env.zone_prob[y, x, k], 1e-9)) for x, y in place)
            if u <= tau_p:
                active.add(letter)
            elif u < tau_p + params.activation_margin:
                ok = False
        if not ok or not evaluate(f, active):
            continue
        for perm in itertools.permutations(place):
            d = [dist[r].get(c, math.inf) for r, c in enumerate(perm)]
            if not all(np.isfinite(d)):
                continue
            best_total = min(best_total, sum(d))
            best_rest = min(best_rest, sum(d) - max(d))
    if not np.isfinite(best_total):
        return None
    return best_total, best_rest


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_the_bound_is_below_every_plans_moves(data):
    """``total`` <= the least moves of any satisfying placement; ``rest`` <= least moves
    of all paths but the longest (brute force over placements and assignments)."""
    w, h = data.draw(st.integers(2, 5)), data.draw(st.integers(1, 4))
    obst, zp, starts = draw_grid(
        data.draw, w, h, [0.0] * 6 + [0.7, 1.0], [0.0] * 5 + [0.4, 0.8, 1.0], 3, 3
    )
    env = Environment(w, h, zp, obst)
    goal = data.draw(st.sampled_from(GOALS))
    params = PlannerParams(tau=data.draw(st.sampled_from([0.3, 0.5, 0.7])))
    cnf = to_cnf(goal_formula(goal, env))
    bound = goal_move_bound(env, starts, cnf, tau=params.tau, tau_obs=params.tau_obs)
    assert 0 <= bound.rest <= bound.total
    best = _brute_force(env, starts, goal, params)
    assume(best is not None)  # an infeasible draw has no plan to bound
    assert bound.total <= best[0]
    assert bound.rest <= best[1]


def test_the_bound_counts_distinct_robots_for_disjoint_zones():
    """Two zones at the ends of a corridor, both robots in the middle: 3 + 3 moves at least,
    3 for the paths but one; a goal needing one zone only bounds nothing for the others."""
    zp = np.zeros((1, 9, 2))
    zp[0, 0, 0] = 0.9
    zp[0, 8, 1] = 0.9
    env = Environment(9, 1, zp, np.zeros((1, 9)))
    starts = [(3, 0), (5, 0)]
    b = goal_move_bound(env, starts, to_cnf(goal_formula("b & c", env)), tau=0.5, tau_obs=0.5)
    assert (b.total, b.rest, b.clauses) == (6, 3, 2)
    p = plan(env, starts, "b & c", restrict=False)
    assert p.n_moves == 6
    one = goal_move_bound(env, starts, to_cnf(goal_formula("b | !c", env)), tau=0.5, tau_obs=0.5)
    assert (one.total, one.rest) == (0, 0)


# -- the region with the bound keeps the plain model's optimum ----------------------


def warehouse(aisle: int, nx: int, ny: int, block=(4, 2)) -> np.ndarray:
    """Blocked mask of ``nx x ny`` shelf blocks, every aisle and the border ``aisle`` wide."""
    bx, by = block
    w, h = aisle + nx * (bx + aisle), aisle + ny * (by + aisle)
    blocked = np.zeros((h, w), dtype=bool)
    for j in range(ny):
        for i in range(nx):
            y0, x0 = aisle + j * (by + aisle), aisle + i * (bx + aisle)
            blocked[y0 : y0 + by, x0 : x0 + bx] = True
    return blocked


def _zoned(blocked: np.ndarray, rng, n_zones: int = 7, radius: int = 1) -> Environment:
    """Zones b.. as small discs at random free cells, a few uncertain obstacles."""
    h, w = blocked.shape
    free = np.argwhere(~blocked)
    zp = np.zeros((h, w, n_zones))
    yy, xx = np.mgrid[0:h, 0:w]
    for k in range(n_zones):
        cy, cx = free[rng.integers(len(free))]
        disc = ((yy - cy) ** 2 + (xx - cx) ** 2 <= radius**2) & ~blocked
        zp[disc, k] = rng.uniform(0.3, 0.95, size=int(disc.sum()))
    obst = blocked.astype(float)
    pick = free[rng.random(len(free)) < 0.05]
    obst[pick[:, 0], pick[:, 1]] = rng.uniform(0.0, 0.6, size=len(pick))
    return Environment(w, h, zp, obst)


@st.composite
def family_instances(draw):
    """A small warehouse (aisles 1, 2 or 3 wide) or random map, robots anywhere free."""
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(["wh1", "wh2", "wh3", "random"]))
    if kind == "random":
        n = draw(st.integers(6, 14))
        blocked = rng.random((n, n)) < 0.1
    else:
        blocked = warehouse(int(kind[2]), draw(st.integers(1, 3)), draw(st.integers(1, 3)))
    env = _zoned(blocked, rng)
    free = np.argwhere(env.obstacle_prob == 0.0)
    n_r = draw(st.integers(1, min(8, len(free))))
    idx = rng.choice(len(free), size=n_r, replace=False)
    starts = [(int(free[i, 1]), int(free[i, 0])) for i in idx]
    goal = draw(st.sampled_from(ISSUE_GOALS + GOALS))
    return env, starts, goal


@settings(max_examples=30, deadline=None)
@given(family_instances(), st.sampled_from([0, 4, 24]))
def test_the_bounded_region_keeps_the_plain_optimum(case, first_budget):
    """Restricted (with the move bound) and plain models agree: status, objective, b."""
    env, starts, goal = case
    params = PlannerParams()
    saved = planner._FIRST_BUDGET
    planner._FIRST_BUDGET = first_budget
    try:
        clear_model_cache()
        cut = plan(env, starts, goal, params)
        clear_model_cache()
        full = plan(env, starts, goal, params, restrict=False)
    finally:
        planner._FIRST_BUDGET = saved
    assert cut.status == full.status, (cut.reason, full.reason)
    if full.ok:
        assert cut.objective == pytest.approx(full.objective, rel=1e-6, abs=1e-6)
        assert cut.b == full.b
        check_paths(env, starts, cut.paths, params.tau_obs)
        cnf = to_cnf(goal_formula(goal, env))
        bound = goal_move_bound(env, starts, cnf, tau=params.tau, tau_obs=params.tau_obs)
        assert bound.total <= full.n_moves
        lengths = [len(p) - 1 for p in full.paths]
        assert bound.rest <= sum(lengths) - max(lengths)


@settings(max_examples=40, deadline=None)
@given(family_instances())
def test_the_bounded_region_holds_every_cell_of_an_optimal_plan(case):
    """The region for a budget of exactly the optimal plan's moves (plain model) holds
    every cell its paths visit: the cut of the bound is never too tight."""
    env, starts, goal = case
    params = PlannerParams()
    clear_model_cache()
    full = plan(env, starts, goal, params, restrict=False)
    assume(full.ok)
    cnf = to_cnf(goal_formula(goal, env))
    bound = goal_move_bound(env, starts, cnf, tau=params.tau, tau_obs=params.tau_obs)
    zones = sorted(ord(z) - ord("b") for z in cnf.zones)
    off = [ord(z) - ord("b") for z, v in cnf.unit_values().items() if v is False]
    region = budget_region(
        env, starts, zones, full.n_moves, tau_obs=params.tau_obs, inactive=off, bound=bound
    )
    for path in full.paths:
        for x, y in path:
            assert region.mask[y * env.width + x], (path, (x, y), bound)


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_the_assignment_is_the_least_over_every_injection(data):
    """Both ways of solving the assignment (subset programme, scipy above 8 rows) give
    the least cost over every injective choice of columns (``inf`` entries allowed)."""
    import rmpp.move_bound as mb

    k = data.draw(st.integers(1, 4))
    n = data.draw(st.integers(k, 6))
    vals = st.sampled_from([0.0, 1.0, 2.0, 3.0, 5.0, 8.0, math.inf])
    cost = np.array(data.draw(st.lists(vals, min_size=k * n, max_size=k * n))).reshape(k, n)
    want = min(
        (
            sum(cost[i, c] for i, c in enumerate(cols))
            for cols in itertools.permutations(range(n), k)
        ),
        default=math.inf,
    )
    assert mb.assignment_cost(cost) == want
    saved = mb._DP_ROWS
    mb._DP_ROWS = 0
    try:
        assert mb.assignment_cost(cost) == want
    finally:
        mb._DP_ROWS = saved
