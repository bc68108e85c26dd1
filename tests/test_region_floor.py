"""The region floor (rmpp.region_floor): cells the planner's region is sure to hold, found
without a search, and the early refusal of a model too large for memory it allows."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import rmpp.planner as planner
from rmpp.boolean import to_cnf
from rmpp.environment import Environment
from rmpp.errors import ModelTooLarge
from rmpp.planner import clear_model_cache, goal_formula, plan
from rmpp.reachability import zone_support
from rmpp.region_floor import _staircase_cells, region_floor

sys.path.insert(0, str(Path(__file__).parent))
from test_move_bound import _zoned, family_instances  # noqa: E402

FLOOR_GOALS = [
    "b",
    "b & c",
    "b & c & d & e & f",
    "b & c & !d",
    "(b | c) & d & e",
    "b & !c",
    "(b & !c) | (d & e)",
    "(b | c) & (c | d)",
    "b | c",
]


@settings(max_examples=120, deadline=None)
@given(st.data())
def test_staircase_cells_are_the_union_of_monotone_paths(data):
    """Against every monotone path of the box (brute force): the cells on some passable one,
    ``None`` when there is none."""
    w, h = data.draw(st.integers(1, 5)), data.draw(st.integers(1, 5))
    grid = np.array(data.draw(st.lists(st.booleans(), min_size=w * h, max_size=w * h)))
    grid = grid.reshape(h, w) | (np.arange(w * h).reshape(h, w) % 3 == 0)
    a = (data.draw(st.integers(0, w - 1)), data.draw(st.integers(0, h - 1)))
    b = (data.draw(st.integers(0, w - 1)), data.draw(st.integers(0, h - 1)))
    grid[a[1], a[0]] = grid[b[1], b[0]] = True
    dx, dy = abs(b[0] - a[0]), abs(b[1] - a[1])
    sx, sy = (1 if b[0] >= a[0] else -1), (1 if b[1] >= a[1] else -1)
    union = set()
    for xs in itertools.combinations(range(dx + dy), dx):  # which steps go in x
        x, y = a
        cells = [(x, y)]
        for i in range(dx + dy):
            x, y = (x + sx, y) if i in xs else (x, y + sy)
            cells.append((x, y))
        if all(grid[cy, cx] for cx, cy in cells):
            union |= set(cells)
    got = _staircase_cells(grid, a, b)
    if not union:
        assert got is None
        return
    assert got is not None
    x0, y0 = min(a[0], b[0]), min(a[1], b[1])
    have = {(x0 + i, y0 + j) for j, i in zip(*np.nonzero(got))}
    assert have == union


@st.composite
def open_instances(draw):
    """Open maps with a few scattered blocked or uncertain cells, far zones, few robots."""
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    n = draw(st.integers(8, 24))
    blocked = rng.random((n, n)) < draw(st.sampled_from([0.0, 0.02, 0.08]))
    env = _zoned(blocked, rng, n_zones=5)
    free = np.argwhere(env.obstacle_prob == 0.0)
    n_r = draw(st.integers(1, min(6, len(free))))
    idx = rng.choice(len(free), size=n_r, replace=False)
    starts = [(int(free[i, 1]), int(free[i, 0])) for i in idx]
    return env, starts, draw(st.sampled_from(FLOOR_GOALS))


def _first_region(env, starts, goal, monkeypatch):
    """The mask of the first region the planner builds (``None``: it builds none)."""
    seen = []
    real = planner.budget_region

    def spy(*a, **k):
        r = real(*a, **k)
        seen.append(r.mask.copy())
        return r

    monkeypatch.setattr(planner, "budget_region", spy)
    clear_model_cache()
    plan(env, starts, goal)
    return seen[0] if seen else None


@settings(max_examples=60, deadline=None)
@given(st.one_of(open_instances(), family_instances()))
def test_the_floor_is_inside_the_first_region(case):
    """Every cell the floor counts is in the first region the planner builds (so in every
    later one), on open maps with scattered obstacles, warehouses and random maps."""
    env, starts, goal = case
    cnf = to_cnf(goal_formula(goal, env))
    support = zone_support(env)
    floor = region_floor(env, starts, cnf, support, tau_obs=0.5)
    assume(floor.cells > 0)
    with pytest.MonkeyPatch.context() as mp:
        region = _first_region(env, starts, goal, mp)
    assert region is not None
    assert floor.mask is not None and floor.cells == int(floor.mask.sum())
    assert np.all(region[floor.mask]), np.argwhere(floor.mask & ~region)
    for x, y in starts:
        assert floor.mask[y * env.width + x]


def test_pinned_robots_or_no_positive_clause_give_no_floor():
    env = Environment(10, 10, np.zeros((10, 10, 2)), np.zeros((10, 10)))
    env.zone_prob[9, 9, 0] = env.zone_prob[0, 9, 1] = 0.9
    sup = zone_support(env)
    cnf = to_cnf(goal_formula("b & c", env))
    assert region_floor(env, [(0, 0)], cnf, sup, tau_obs=0.5).cells > 0
    pinned = region_floor(env, [(0, 0), (5, 5)], cnf, sup, tau_obs=0.5, pinned_cells=[(5, 5)])
    assert pinned.cells == 0
    # b | c: robot (0, 0) to c's cell (9, 0) along the bottom row, the staircase's only path
    either = region_floor(env, [(0, 0)], to_cnf(goal_formula("b | c", env)), sup, tau_obs=0.5)
    assert either.cells == 10 and either.zones == ("(b | c)",)
    mixed = to_cnf(goal_formula("b | !c", env))
    assert region_floor(env, [(0, 0)], mixed, sup, tau_obs=0.5).cells == 0


def _far_zones(n: int):
    """An open ``n x n`` map, two robots in one corner, zones b and c at the far sides."""
    env = Environment(n, n, np.zeros((n, n, 2)), np.zeros((n, n)))
    env.zone_prob[n - 3 : n, n - 3 : n, 0] = 0.9
    env.zone_prob[n - 3 : n, 0:3, 1] = 0.9
    return env, [(0, 0), (1, 0)]


def test_an_oversize_model_is_refused_before_any_search(monkeypatch):
    """The floor alone is over the limit: refused with "at least", the estimate and the
    limit in the message, and none of the searches run (they would raise here)."""
    monkeypatch.setenv("RMPP_MODEL_MEMORY_MB", "300")

    def no_search(*a, **k):
        raise AssertionError("searched before refusing")

    for name in ("zone_distances", "goal_move_bound", "budget_region"):
        monkeypatch.setattr(planner, name, no_search)
    env, starts = _far_zones(600)
    with pytest.raises(ModelTooLarge) as err:
        plan(env, starts, "b & c")
    msg = str(err.value)
    floor = region_floor(
        env, starts, to_cnf(goal_formula("b & c", env)), zone_support(env), tau_obs=0.5
    )
    # robot (1, 0) to b's corner (597, 597): a full 597 x 598 box; robot (0, 0) to c's
    # (0, 597): the column x = 0 beside it
    assert floor.cells == 597 * 598 + 598 and floor.zones == ("b", "c")
    assert f"at least {floor.cells:,} cells" in msg and f"{floor.transitions:,} moves" in msg
    assert "300 MB allowed" in msg and "RMPP_MODEL_MEMORY_MB" in msg
    assert err.value.needed_bytes > err.value.limit_bytes == 300 * 2**20


def test_a_large_map_the_region_makes_small_is_planned_under_a_small_limit(monkeypatch):
    """A 3,000 x 3,000 map (9 million cells, far over 100 MB as a whole) with a goal next to
    the robots: the floor and the region are small, the plan is made."""
    monkeypatch.setenv("RMPP_MODEL_MEMORY_MB", "100")
    env = Environment(3000, 3000, np.zeros((3000, 3000, 1)), np.zeros((3000, 3000)))
    env.zone_prob[10, 12, 0] = 0.9
    p = plan(env, [(10, 10), (2000, 2000)], "b")
    assert p.ok and p.n_moves == 2 and p.final_cells[0] == (12, 10)
    with pytest.raises(ModelTooLarge):
        plan(env, [(10, 10), (2000, 2000)], "b", restrict=False)
