"""Large maps: the move-budget region never changes the plan, and oversize models are refused."""

from __future__ import annotations

import sys
from collections import deque
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rmpp.planner as planner
from rmpp.cli import main
from rmpp.environment import Environment
from rmpp.errors import ModelTooLarge
from rmpp.planner import clear_model_cache, plan
from rmpp.reachability import UNREACHED, budget_region, move_distances
from rmpp.scenario import PlannerParams

sys.path.insert(0, str(Path(__file__).parent))
from planner_oracles import check_paths, draw_grid  # noqa: E402

GOALS = [
    "b",
    "b & c",
    "b & !c",
    "!b",
    "b | c",
    "(b & !c) | (c & !b)",
    "(b | c) & !d",
    "b & c & d",
    "(b | c) & (c | d)",
    "!(b & c)",
]


def _assert_same_plan(cut, full, env, starts, tau_obs, **cells) -> None:
    """The region's plan is the whole grid's: status, objective, b, valid paths, reason."""
    assert cut.status == full.status, (cut.reason, full.reason)
    if full.ok:
        assert cut.objective == pytest.approx(full.objective, rel=1e-6, abs=1e-6)
        assert cut.b == full.b
        check_paths(env, starts, cut.paths, tau_obs, **cells)
    else:
        assert cut.reason == full.reason


@st.composite
def spread_instances(draw):
    """Grids up to 9 x 5 with zones in patches and robots anywhere."""
    w = draw(st.integers(3, 9))
    h = draw(st.integers(1, 5))
    obst, zp, starts = draw_grid(
        draw, w, h, [0.0] * 6 + [0.3, 0.7, 1.0], [0.0] * 8 + [0.3, 0.6, 0.9, 1.0], 3, 4
    )
    params = PlannerParams(
        tau=draw(st.sampled_from([0.3, 0.5, 0.7])),
        lambda_p=draw(st.sampled_from([1.0, 10.0, 100.0])),
        congestion=draw(st.sampled_from(["lexicographic", "weighted"])),
    )
    cells = [(x, y) for y in range(h) for x in range(w)]
    avoid = draw(st.lists(st.sampled_from(cells), max_size=2, unique=True))
    pinned = draw(st.lists(st.sampled_from(starts), max_size=1))
    return Environment(w, h, zp, obst), starts, draw(st.sampled_from(GOALS)), params, avoid, pinned


@settings(max_examples=20, deadline=None)
@given(spread_instances(), st.sampled_from([0, 1, 2, 3]))
def test_the_region_never_changes_the_optimum(case, first_budget):
    """Restricted and unrestricted models agree on status, objective and b.

    A tiny first budget forces the restriction (and its enlargement rounds)
    on grids small enough for the unrestricted model to be the oracle.
    """
    env, starts, goal, params, avoid, pinned = case
    saved = planner._FIRST_BUDGET
    planner._FIRST_BUDGET = first_budget
    try:
        clear_model_cache()
        cut = plan(env, starts, goal, params, avoid_cells=avoid, pinned_cells=pinned)
        clear_model_cache()
        full = plan(
            env, starts, goal, params, avoid_cells=avoid, pinned_cells=pinned, restrict=False
        )
    finally:
        planner._FIRST_BUDGET = saved
    _assert_same_plan(cut, full, env, starts, params.tau_obs, avoid=avoid, pinned=pinned)
    assert cut.model_places <= full.model_places


def _bfs_oracle(w, h, passable, sources):
    dist = {s: 0 for s in sources}
    q = deque(sources)
    while q:
        c = q.popleft()
        x, y = c % w, c // w
        for nx_, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            n = ny * w + nx_
            if 0 <= nx_ < w and 0 <= ny < h and passable[n] and n not in dist:
                dist[n] = dist[c] + 1
                q.append(n)
    return dist


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 12),
    st.integers(1, 12),
    st.data(),
)
def test_move_distances_match_a_plain_bfs(w, h, data):
    passable = np.array(data.draw(st.lists(st.booleans(), min_size=w * h, max_size=w * h)))
    sources = data.draw(st.lists(st.integers(0, w * h - 1), min_size=1, max_size=3, unique=True))
    limit = data.draw(st.integers(0, 30))
    dist, exhausted = move_distances(w, h, passable, np.array(sources), limit)
    oracle = _bfs_oracle(w, h, passable, sources)
    for c in range(w * h):
        want = oracle.get(c)
        if want is not None and want <= limit:
            assert dist[c] == want
        else:
            assert dist[c] == UNREACHED
    assert exhausted == (max(oracle.values()) < limit)


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 14), st.integers(1, 14), st.data())
def test_the_compiled_search_equals_the_level_by_level_one(w, h, data):
    """``move_distances``' two searches agree, early stop on enough targets included."""
    import rmpp.reachability as reachability

    passable = np.array(data.draw(st.lists(st.booleans(), min_size=w * h, max_size=w * h)))
    sources = data.draw(st.lists(st.integers(0, w * h - 1), min_size=1, max_size=4, unique=True))
    limit = data.draw(st.integers(0, 40))
    targets, enough = None, 0
    if data.draw(st.booleans()):
        targets = np.array(data.draw(st.lists(st.integers(0, w * h - 1), min_size=1, max_size=5)))
        enough = data.draw(st.integers(0, 6))
    saved = reachability._WHOLE_SEARCH_CELLS
    try:
        reachability._WHOLE_SEARCH_CELLS = 0  # the level-by-level search
        want = move_distances(
            w, h, passable, np.array(sources), limit, targets=targets, enough=enough
        )
        reachability._WHOLE_SEARCH_CELLS = 1 << 30
        got = reachability._whole_search(w, h, passable, np.array(sources), limit, targets, enough)
    finally:
        reachability._WHOLE_SEARCH_CELLS = saved
    assert np.array_equal(got[0], want[0])
    assert got[1] == want[1]


def test_a_repeated_compiled_search_answers_each_limit_afresh():
    """The compiled search keeps its untruncated distances for the next calls: a call
    with another limit gets its own truncation, and changing a returned array changes
    no later answer."""
    import rmpp.reachability as reachability

    rng = np.random.default_rng(5)
    w, h = 30, 20
    passable = rng.random(w * h) > 0.2
    sources = np.flatnonzero(passable)[:3]
    oracle = _bfs_oracle(w, h, passable, sources.tolist())
    for limit in (40, 5, 12, 40):
        dist, exhausted = reachability._whole_search(w, h, passable, sources, limit, None, 0)
        for c in range(w * h):
            want = oracle.get(c)
            assert dist[c] == (want if want is not None and want <= limit else UNREACHED)
        assert exhausted == (max(oracle.values()) < limit)
        dist[:] = 0  # the caller's own array


@pytest.mark.parametrize("goal", ["b & c", "b & !c"])
def test_a_region_holding_most_of_the_grid_becomes_the_complete_one(monkeypatch, goal):
    """1,000 robots on a 48 x 48 map: the first region holds over 3/4 of the free cells,
    so the complete region is solved in its place (the whole grid's model), with the
    optimum of the restricted rounds and of the plain model."""
    rng = np.random.default_rng(1)
    w = h = 48
    zp = np.zeros((h, w, 2))
    zp[2:5, 40:44, 0], zp[40:44, 3:6, 1] = 0.8, 0.7
    obst = (rng.random((h, w)) < 0.1).astype(float)
    obst[zp.sum(axis=2) > 0] = 0.0
    env = Environment(w, h, zp, obst)
    free = np.argwhere(obst == 0)
    starts = [(int(free[i, 1]), int(free[i, 0])) for i in rng.choice(len(free), 1000, False)]
    full = plan(env, starts, goal, restrict=False)
    monkeypatch.setattr(planner, "_WHOLE_REGION_MIN_CELLS", 0)
    clear_model_cache()
    whole = plan(env, starts, goal)
    monkeypatch.setattr(planner, "_WHOLE_REGION_SHARE", 2.0)  # never
    clear_model_cache()
    kept = plan(env, starts, goal)
    assert full.ok and whole.ok and kept.ok
    assert whole.model_places == full.model_places > kept.model_places
    assert whole.objective == pytest.approx(full.objective, rel=1e-9)
    assert kept.objective == pytest.approx(full.objective, rel=1e-9)
    check_paths(env, starts, whole.paths, 0.5)


def _far_apart(width: int, height: int) -> tuple[Environment, list]:
    """Zone b at the far end of the bottom rows, c in the far corner, two robots bottom left."""
    zp = np.zeros((height, width, 2))
    zp[:3, width - 3 :, 0] = 0.8
    zp[height - 2 :, width - 2 :, 1] = 0.9
    return Environment(width, height, zp, np.zeros((height, width))), [(0, 0), (1, 0)]


@pytest.mark.parametrize("relaxation", [True, False])
def test_a_region_too_small_grows_without_searching_larger_congestion_bounds(
    monkeypatch, relaxation
):
    """The bench's rnd-128 map with 10 robots (seed 12) and `(b & c) | (d & e)`: the first
    region cannot hold the goal.  The final-marking relaxation proves it infeasible at
    every b in one solve; without it, the region is infeasible at b = 1 and 2 and grows
    then, with no solve at a larger b (there were five before).  Either way the plan is
    the plain model's."""
    sys.path.insert(0, str(Path(__file__).parents[1] / "bench"))
    from bench_planner_warehouse import scenario

    from rmpp.milp import solve as solve_module

    env, starts = scenario("rnd-128", 10, 12)
    goal = "(b & c) | (d & e)"
    full = plan(env, starts, goal, restrict=False)
    tried: list[tuple[int, float]] = []
    split = solve_module._split

    def counting(model, *a, **k):
        out = split(model, *a, **k)
        tried.append((model.n_cols, float(model.col_lo[model.b_col])))
        return out

    monkeypatch.setattr(solve_module, "_split", counting)
    if not relaxation:
        monkeypatch.setattr(solve_module, "solve_by_final_marking", lambda *a, **k: None)
    clear_model_cache()
    p = plan(env, starts, goal)
    assert p.ok and p.objective == pytest.approx(full.objective, rel=1e-9)
    first = [b for cols, b in tried if cols == tried[0][0]]
    assert first == ([1.0] if relaxation else [1.0, 2.0])  # then the region grew
    assert len(tried) > len(first)


def test_a_large_map_with_few_robots_plans_over_a_small_region():
    env, starts = _far_apart(1200, 500)  # 600,000 cells
    p = plan(env, starts, "b & !c")
    assert p.ok and p.n_moves >= 1200 - 3 - 1  # a robot must cross the map
    assert any(x >= 1197 and y < 3 for x, y in p.final_cells)
    assert p.model_places < 0.05 * env.n_cells
    check_paths(env, starts, p.paths, 0.5)


def test_a_near_goal_on_a_large_map_builds_a_tiny_model():
    env = Environment(3000, 3000, np.zeros((3000, 3000, 1)), np.zeros((3000, 3000)))
    env.zone_prob[10, 12, 0] = 0.9
    p = plan(env, [(10, 10), (2000, 2000)], "b")
    assert p.ok and p.n_moves == 2 and p.final_cells[0] == (12, 10)
    assert p.model_places < 2000 and p.move_budget is not None


def test_region_keeps_robot_cells_and_is_complete_without_zones():
    env = Environment(50, 50, np.zeros((50, 50, 1)), np.zeros((50, 50)))
    r = budget_region(env, [(3, 4), (40, 40)], [0], 5, tau_obs=0.5)
    assert r.complete and r.n_cells == 2 and r.mask[4 * 50 + 3] and r.mask[40 * 50 + 40]
    p = plan(env, [(3, 4), (40, 40)], "!b")
    assert p.ok and p.n_moves == 0 and p.model_places == 2


def test_an_oversize_model_is_refused_before_it_is_built(monkeypatch):
    monkeypatch.setenv("RMPP_MODEL_MEMORY_MB", "100")
    n = 300
    rng = np.random.default_rng(1)
    env = Environment(n, n, rng.uniform(0, 0.2, (n, n, 1)), np.zeros((n, n)))
    starts = [(int(x), int(y)) for x, y in rng.choice(n, size=(50, 2), replace=False)]
    with pytest.raises(ModelTooLarge) as err:
        plan(env, starts, "b", restrict=False)
    msg = str(err.value)
    assert "too large" in msg and "90,000 cells" in msg and "358,800 moves" in msg
    assert "RMPP_MODEL_MEMORY_MB" in msg and "100 MB" in msg
    assert err.value.needed_bytes > err.value.limit_bytes == 100 * 2**20


def test_the_cli_refuses_an_oversize_model_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("RMPP_MODEL_MEMORY_MB", "80")
    path = tmp_path / "huge.toml"
    # zone b everywhere with a small probability: every cell is relevant
    path.write_text(
        'name = "huge"\nrobots = [[0, 0], [5, 5]]\n[grid]\nwidth = 400\nheight = 300\n'
        "[zones]\ndense = { b = " + repr([[0.01] * 400] * 300) + " }\n"
        '[mission]\nformula = "b"\n'
    )
    assert main(["plan", str(path)]) == 2
    err = capsys.readouterr().err
    assert "too large" in err and " cells and " in err and "MB of memory" in err
    assert "400 x 300 grid" in err and "RMPP_MODEL_MEMORY_MB" in err
    assert "Traceback" not in err


# -- zones the goal fixes inactive: relevant only where robots stand ----------------

OFF_GOALS = ["b & !c", "!c", "(b | d) & !c", "b & !c & !d", "!b & !c", "c & !b"]


@st.composite
def forbidden_instances(draw):
    """Small grids where the negated zones cover much of the map, robots often on them."""
    w, h = draw(st.integers(3, 8)), draw(st.integers(1, 5))
    n_cells = w * h
    dense = st.sampled_from([0.0, 0.1, 0.3, 0.6, 0.9])
    sparse = st.sampled_from([0.0] * 6 + [0.4, 0.7, 0.95])
    zp = np.zeros((h, w, 3))
    for k in range(3):
        zp[:, :, k] = np.reshape(
            draw(
                st.lists(draw(st.sampled_from([dense, sparse])), min_size=n_cells, max_size=n_cells)
            ),
            (h, w),
        )
    obst = np.reshape(
        draw(st.lists(st.sampled_from([0.0] * 6 + [0.3, 1.0]), min_size=n_cells, max_size=n_cells)),
        (h, w),
    )
    cells = [(x, y) for y in range(h) for x in range(w)]
    n = draw(st.integers(1, min(4, n_cells)))
    starts = draw(st.lists(st.sampled_from(cells), min_size=n, max_size=n, unique=True))
    for x, y in starts:
        obst[y, x] = min(obst[y, x], 0.3)
    params = PlannerParams(
        tau=draw(st.sampled_from([0.3, 0.5, 0.7])),
        lambda_p=draw(st.sampled_from([1.0, 10.0, 100.0])),
        lambda_obs=draw(st.sampled_from([0.0, 1.0])),
        congestion=draw(st.sampled_from(["lexicographic", "weighted"])),
    )
    pinned = draw(st.lists(st.sampled_from(starts), max_size=1))
    return Environment(w, h, zp, obst), starts, draw(st.sampled_from(OFF_GOALS)), params, pinned


@settings(max_examples=40, deadline=None)
@given(forbidden_instances(), st.sampled_from([0, 1, 2]))
def test_zones_fixed_inactive_do_not_change_the_optimum(case, first_budget):
    """The tighter R (cells of a zone fixed inactive only under robots) keeps the
    unrestricted model's status, objective and congestion."""
    env, starts, goal, params, pinned = case
    saved = planner._FIRST_BUDGET
    planner._FIRST_BUDGET = first_budget
    try:
        clear_model_cache()
        cut = plan(env, starts, goal, params, pinned_cells=pinned)
        clear_model_cache()
        full = plan(env, starts, goal, params, pinned_cells=pinned, restrict=False)
    finally:
        planner._FIRST_BUDGET = saved
    _assert_same_plan(cut, full, env, starts, params.tau_obs, pinned=pinned)


@pytest.mark.parametrize(
    "goal, b_cells, c_cells, want",
    [
        # b only beyond a wall: out of reach, not absent (the region held no cell of it)
        ("b", [(4, 0)], [], "zone b cannot reach probability tau = 0.5 with 1 robot(s)"),
        ("b & c", [], [(1, 0)], "zone b has zero probability everywhere"),
        # b and c overlap only beyond the wall: a robot cannot serve both
        ("b & c", [(1, 0), (5, 0)], [(2, 0), (5, 0)], "goal needs 2 robots in distinct zones"),
    ],
)
def test_region_infeasible_reasons_are_the_whole_grids(goal, b_cells, c_cells, want):
    """A region's model sees part of the zones: its pre-check reasons must still be the
    whole grid's (they said 'zero probability everywhere' of a zone outside the region,
    and counted an overlap of zones nobody can reach)."""
    zp = np.zeros((1, 6, 2))
    for k, cells in enumerate((b_cells, c_cells)):
        for x, y in cells:
            zp[y, x, k] = 0.9
    obst = np.zeros((1, 6))
    obst[0, 3] = 1.0
    env = Environment(6, 1, zp, obst)
    reasons = set()
    for restrict in (True, False):
        clear_model_cache()
        p = plan(env, [(0, 0)], goal, restrict=restrict)
        assert p.status == "infeasible"
        reasons.add(p.reason)
    assert len(reasons) == 1 and want in reasons.pop()


def test_an_empty_forbidden_zone_attracts_nobody():
    """c (fixed inactive) everywhere but the robots' row: R is b's cells and the
    robots on c, so the region is the strip between the robots and b."""
    w, h = 40, 9
    zp = np.zeros((h, w, 2))
    zp[:, :, 1] = 0.2  # c, weak, on every cell ...
    zp[0, :, 1] = 0.0  # ... but the robots' row
    zp[0, 30, 0] = 0.9  # b on that row
    env = Environment(w, h, zp, np.zeros((h, w)))
    starts = [(0, 0), (1, 0)]
    tight = budget_region(env, starts, [0, 1], 40, tau_obs=0.5, inactive=[1])
    loose = budget_region(env, starts, [0, 1], 40, tau_obs=0.5)
    # with c relevant every cell within 40 moves of a robot is in; without, only the
    # cells on a path of at most 40 moves from a robot to b
    d_s = {(x, y): min(abs(x - sx) + y for sx, _ in starts) for y in range(h) for x in range(w)}
    want = {c for c, d in d_s.items() if d + abs(c[0] - 30) + c[1] <= 40}
    got = {(i % w, i // w) for i in np.flatnonzero(tight.mask)}
    assert got == want | set(starts)
    assert loose.n_cells == sum(d <= 40 for d in d_s.values()) > tight.n_cells
    # a robot standing on c may have to leave it: its cell is relevant
    zp[0, 0, 1] = 0.9
    on_c = budget_region(env, starts, [0, 1], 3, tau_obs=0.5, inactive=[1])
    assert on_c.mask[1] and on_c.mask[2] and on_c.mask[w]  # its neighbours are in reach
    p = plan(env, starts, "b & !c")
    assert p.ok and p.final_cells[0] != (0, 0)  # robot 0 leaves c
    full = plan(env, starts, "b & !c", restrict=False)
    assert p.objective == pytest.approx(full.objective, rel=1e-9)
    assert p.model_places < full.model_places


def test_a_goal_needing_an_absent_zone_is_infeasible_without_growing_the_region(monkeypatch):
    """Closed-loop replans meet this state (the one cell of zone c found empty): the answer
    is the whole grid's, found on the first small region, not after growing the region to a
    model too large to build (before, the 1,500 x 1,500 model below was refused)."""
    monkeypatch.setenv("RMPP_MODEL_MEMORY_MB", "500")
    n = 1500
    env = Environment(n, n, np.zeros((n, n, 2)), np.zeros((n, n)))
    env.zone_prob[10, 12, 0] = 0.9  # b next to robot 0; c nowhere
    p = plan(env, [(10, 10), (1000, 1000)], "b & c")
    assert p.status == "infeasible" and "zone c has zero probability everywhere" in p.reason
    assert p.model_places < 0.01 * env.n_cells
    # the same goal where c exists is planned as before
    env.zone_prob[1000, 1003, 1] = 0.6
    q = plan(env, [(10, 10), (1000, 1000)], "b & c")
    assert q.ok and q.final_cells == [(12, 10), (1003, 1000)]
