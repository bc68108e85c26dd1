"""The region floor (rmpp.region_floor): cells the planner's region is sure to hold, found
without a search, and the early refusal of a model too large for memory it allows."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, event, given, settings
from hypothesis import strategies as st

import rmpp.planner as planner
import rmpp.reachability as reachability
import rmpp.region_floor as region_floor_module
from rmpp.boolean import to_cnf
from rmpp.environment import Environment
from rmpp.errors import ModelTooLarge
from rmpp.planner import clear_model_cache, goal_formula, plan
from rmpp.reachability import (
    UNREACHED,
    count_transitions,
    move_distances,
    passable_cells,
    zone_support,
)
from rmpp.region_floor import _measured, _Passable, _staircase_cells, region_floor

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
    """The first region the planner builds (mask; ``None``: it builds none) and the floor
    the planner found (a :class:`RegionFloor`)."""
    seen, floors = [], []
    real, real_floor = planner.budget_region, planner.region_floor

    def spy(*a, **k):
        r = real(*a, **k)
        seen.append(r.mask.copy())
        return r

    def spy_floor(*a, **k):
        f = real_floor(*a, **k)
        floors.append(f)
        return f

    monkeypatch.setattr(planner, "budget_region", spy)
    monkeypatch.setattr(planner, "region_floor", spy_floor)
    monkeypatch.setattr(planner, "_floor_needed", lambda *a: True)  # small maps fit whole
    clear_model_cache()
    plan(env, starts, goal)
    return (seen[0] if seen else None), (floors[0] if floors else None)


def _assert_inside(floor, region, env, starts):
    assert floor.flat is not None and floor.cells == floor.flat.size
    mask = np.zeros(env.width * env.height, dtype=bool)
    mask[floor.flat] = True
    assert np.all(region[mask]), np.argwhere(mask & ~region)
    assert mask[[y * env.width + x for x, y in starts]].all()
    assert floor.transitions == count_transitions(env.width, env.height, mask)


@settings(max_examples=80, deadline=None)
@given(
    st.one_of(open_instances(), family_instances()),
    st.sampled_from([(1 << 18, 1 << 19), (1 << 18, 1 << 19), (8, 40)]),
)
def test_the_floor_is_inside_the_first_region(case, caps):
    """Every cell the floor counts is in the first region the planner builds (so in every
    later one), on open maps with scattered obstacles, warehouses and random maps: the
    floor of the shortest paths alone, and the one the planner finds with its first
    budget's lower bound (paths with slack, robots standing in zones, the move bound's
    assignment).  Its transitions are those of its cells.  With small window caps too,
    so that large boxes are claimed by their monotone paths or searched up to the box
    cap."""
    env, starts, goal = case
    cnf = to_cnf(goal_formula(goal, env))
    support = zone_support(env)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(region_floor_module, "_WINDOW_CELLS", caps[0])
        mp.setattr(region_floor_module, "_BOX_CELLS", caps[1])
        bare = region_floor(env, starts, cnf, support, tau_obs=0.5)
        region, floor = _first_region(env, starts, goal, mp)
    assume(bare.cells > 0 or (floor is not None and floor.cells > 0))
    assert region is not None
    for f in (bare, floor):
        if f is not None and f.cells:
            _assert_inside(f, region, env, starts)
    if bare.cells and floor is not None:  # the budget's bound only adds cells
        assert floor.cells >= bare.cells


@settings(max_examples=60, deadline=None)
@given(open_instances(), st.integers(0, 40))
def test_a_window_of_the_passable_cells_is_the_whole_grids(case, seed):
    """_Passable per window and per cell agrees with passable_cells plus the robots' cells,
    with avoided cells and robots standing on cells nobody may enter."""
    env, starts, _ = case
    rng = np.random.default_rng(seed)
    w, h = env.width, env.height
    avoid = [(int(x), int(y)) for x, y in zip(rng.integers(0, w, 4), rng.integers(0, h, 4))]
    env.obstacle_prob[starts[0][1], starts[0][0]] = 0.9  # a robot on a cell nobody may enter
    want = passable_cells(env, 0.5, avoid_cells=avoid)
    robots = np.unique([y * w + x for x, y in starts])
    want[robots] = True
    grid = _Passable(env, 0.5, np.unique([y * w + x for x, y in avoid]), robots)
    x0, x1 = sorted(rng.integers(0, w + 1, 2))
    y0, y1 = sorted(rng.integers(0, h + 1, 2))
    assert np.array_equal(grid[y0:y1, x0:x1], want.reshape(h, w)[y0:y1, x0:x1])
    cells = rng.integers(0, w * h, 20)
    assert np.array_equal(grid.of(cells), want[cells])


def test_the_budgets_slack_claims_the_cells_around_the_nearer_zone():
    """``b | (c & d)``: far is d's distance (30, b is 50 away), the first budget 42, so the
    region holds c's ellipse with slack 32: every x with ``|x - s| + |x - c| <= 42``, where
    the shortest paths alone give c's row."""
    n = 60
    env = Environment(n, n, np.zeros((n, n, 3)), np.zeros((n, n)))
    env.zone_prob[30, 50, 0] = 0.9  # b: 50 moves along the robot's row
    env.zone_prob[30, 10, 1] = 0.9  # c: 10 moves
    env.zone_prob[0, 0, 2] = 0.9  # d: 30 moves
    starts = [(0, 30)]
    with pytest.MonkeyPatch.context() as mp:
        region, floor = _first_region(env, starts, "b | (c & d)", mp)
    assert floor is not None and region is not None
    _assert_inside(floor, region, env, starts)
    mask = np.zeros(n * n, dtype=bool)
    mask[floor.flat] = True
    g = mask.reshape(n, n)
    ys, xs = np.mgrid[0:n, 0:n]
    ellipse = xs + np.abs(ys - 30) + np.abs(xs - 10) + np.abs(ys - 30) <= 42
    assert np.all(g[ellipse]) and g[30 + 16, 5] and not g[30 + 17, 5]  # d lies above
    assert not g[30, 50]  # b is beyond the budget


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


def _planners_floors(mp) -> list:
    """The floors ``plan`` finds from now on (region_floor spied on)."""
    floors: list = []
    real = planner.region_floor

    def spy(*a, **k):
        floors.append(real(*a, **k))
        return floors[-1]

    mp.setattr(planner, "region_floor", spy)
    return floors


def test_an_oversize_model_is_refused_before_any_search(monkeypatch):
    """The floor alone is over the limit: refused with "at least", the estimate and the
    limit in the message, and none of the searches run (they would raise here).  The
    floor stops claiming once over the limit."""
    monkeypatch.setenv("RMPP_MODEL_MEMORY_MB", "300")

    def no_search(*a, **k):
        raise AssertionError("searched before refusing")

    for name in ("zone_distances", "goal_move_bound", "budget_region"):
        monkeypatch.setattr(planner, name, no_search)
    env, starts = _far_zones(600)
    floors = _planners_floors(monkeypatch)
    with pytest.raises(ModelTooLarge) as err:
        plan(env, starts, "b & c")
    msg = str(err.value)
    floor = floors[-1]
    assert f"at least {floor.cells:,} cells" in msg and f"{floor.transitions:,} moves" in msg
    assert "300 MB allowed" in msg and "RMPP_MODEL_MEMORY_MB" in msg
    assert err.value.needed_bytes > err.value.limit_bytes == 300 * 2**20
    # b's box alone is over 300 MB: c is not claimed
    assert floor.zones == ("b",)
    bare = region_floor(
        env, starts, to_cnf(goal_formula("b & c", env)), zone_support(env), tau_obs=0.5
    )
    # robot (1, 0) to b's corner (597, 597): a full 597 x 598 box; robot (0, 0) to c's
    # (0, 597): the column x = 0 beside it
    assert bare.cells == 597 * 598 + 598 and bare.zones == ("b", "c")
    # with no limit to stop at, the planner's floor also has the bound's slack: more cells
    monkeypatch.setenv("RMPP_MODEL_MEMORY_MB", "100000")
    monkeypatch.setattr(planner, "_floor_needed", lambda *a: True)  # the grid fits whole
    with pytest.raises(AssertionError, match="searched before refusing"):
        plan(env, starts, "b & c")
    assert floors[-1].cells > bare.cells and floors[-1].zones == ("b", "c")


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


@settings(max_examples=40, deadline=None)
@given(st.one_of(open_instances(), family_instances()), st.sampled_from([1, 7, 64, 1 << 22]))
def test_zone_support_read_in_blocks_is_the_whole_arrays(case, block):
    """zone_support's blocks (any size, a zone cell on a block's edge) give the cells and
    zones of every positive probability, in flat order."""
    env, _, _ = case
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(reachability, "_SUPPORT_BLOCK", block)
        sup = zone_support(env)
    nz = env.zone_prob.shape[2]
    flat = np.flatnonzero(env.zone_prob.reshape(-1) > 0.0)
    assert np.array_equal(sup.cells, flat // nz) and np.array_equal(sup.zones, flat % nz)


@settings(max_examples=80, deadline=None)
@given(
    st.one_of(open_instances(), family_instances()),
    st.sampled_from([0, 2, 32]),
    st.sampled_from([(1 << 18, 1 << 19), (8, 40), (8, 8)]),
)
def test_a_measured_distance_is_a_lower_bound_and_exact_when_it_says_so(case, detour, caps):
    """_measured against a whole-grid search from every robot: its bound never exceeds the
    least move distance to the zone, equals it when marked exact, and the pair's robot
    attains it; its per-robot bounds hold each robot's own distance; with a small detour
    allowance too (the first robot's path may not fit), and with small window caps (a
    large box proved by a monotone path, or not searched at all)."""
    env, starts, _ = case
    w, h = env.width, env.height
    robots = np.unique([y * w + x for x, y in starts])
    grid = _Passable(env, 0.5, np.zeros(0, dtype=np.int64), robots)
    step = grid[0:h, 0:w].reshape(-1)
    sup = zone_support(env)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(region_floor_module, "_DETOUR", detour)
        mp.setattr(region_floor_module, "_WINDOW_CELLS", caps[0])
        mp.setattr(region_floor_module, "_BOX_CELLS", caps[1])
        for k in np.unique(sup.zones):
            cells = np.unique(sup.cells[sup.zones == k])
            cells = cells[step[cells]]
            near = _measured(grid, robots % w, robots // w, cells)
            if near is None:
                continue
            d, _ = move_distances(w, h, step, robots, w * h)
            reach = d[cells][d[cells] != UNREACHED]
            if reach.size == 0:
                assert not near.exact
                continue
            assert near.bound <= int(reach.min())
            if near.exact:
                assert near.bound == int(reach.min())
                rx, ry = near.robot
                d_r, _ = move_distances(w, h, step, np.array([ry * w + rx]), w * h)
                assert int(d_r[cells].min()) == near.bound
            assert near.lo is not None and near.hi is not None
            for i, r in enumerate(robots):
                d_i, _ = move_distances(w, h, step, np.array([r]), w * h)
                got = d_i[cells][d_i[cells] != UNREACHED]
                own = int(got.min()) if got.size else np.inf
                assert near.lo[i] <= own <= near.hi[i]


def test_no_floor_is_sought_when_the_whole_grids_model_fits(monkeypatch):
    """A map whose whole model fits in the limit plans without the floor's searches; one
    that does not seeks it (and plans: the region is small)."""
    n = 60
    env = Environment(n, n, np.zeros((n, n, 1)), np.zeros((n, n)))
    env.zone_prob[0, 5, 0] = 0.9
    floors = _planners_floors(monkeypatch)
    monkeypatch.setenv("RMPP_MODEL_MEMORY_MB", "1000")
    assert plan(env, [(0, 0)], "b").ok and floors == []
    # 3,600 cells: 64 MB + 3,600 x (4 x 1,600 B + 400 B) = 87 MB for the whole grid
    monkeypatch.setenv("RMPP_MODEL_MEMORY_MB", "80")
    assert plan(env, [(0, 0)], "b").ok and len(floors) == 1 and 0 < floors[0].cells < 3600


def _one_robot_near_two_zones(n: int = 40):
    """Zones b and c 3 moves from robot 0, robot 1 30 moves away: the move bound gives
    one of them the far robot, so ``A - A_C`` is about 30 where ``d(S, U_C)`` is 3."""
    env = Environment(n, 12, np.zeros((12, n, 2)), np.zeros((12, n)))
    env.zone_prob[3, 33, 0] = 0.9  # b
    env.zone_prob[9, 33, 1] = 0.9  # c
    return env, [(33, 6), (3, 6)]


def test_a_robot_nearest_to_two_clauses_lets_the_assignment_claim_more():
    """The assignment's limit (module docstring, case 2) claims more than the nearest
    distance does, and every cell it claims is in the planner's first region."""
    env, starts = _one_robot_near_two_zones()
    with pytest.MonkeyPatch.context() as mp:
        region, floor = _first_region(env, starts, "b & c", mp)
    assert floor is not None and region is not None
    _assert_inside(floor, region, env, starts)
    cnf, sup = to_cnf(goal_formula("b & c", env)), zone_support(env)
    kw = dict(tau_obs=0.5, wanted=[0, 1], clause_slack=planner._FIRST_BUDGET // 4)
    without = region_floor(env, starts, cnf, sup, **kw)
    assert floor.cells > 2 * without.cells
    # the far robot's 30 moves to b or c bound them from below: its row is claimed
    mask = np.zeros(env.width * env.height, dtype=bool)
    mask[floor.flat] = True
    assert mask.reshape(12, -1)[6, 3:34].all()


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 6), st.sampled_from([0.0, 0.05]))
def test_the_assignment_bound_is_below_the_move_bounds(seed, n_robots, density):
    """``_served_apart`` never exceeds the move bound's ``total - without_C`` (the limit
    the planner's region uses), on open and sparse maps with two or three disjoint
    clauses and robots placed to share their nearest one."""
    from rmpp.move_bound import goal_move_bound
    from rmpp.region_floor import _served_apart

    rng = np.random.default_rng(seed)
    w, h = 30, 16
    n_zones = int(rng.integers(2, 4))
    blocked = rng.random((h, w)) < density
    env = Environment(w, h, np.zeros((h, w, n_zones)), blocked.astype(float))
    free = np.argwhere(~blocked)
    # one cell per zone, distinct: every clause apart from the others (as region_floor
    # requires before it asks for the assignment)
    for k, i in enumerate(rng.choice(len(free), size=n_zones, replace=False)):
        y, x = free[i]
        env.zone_prob[y, x, k] = 0.8
    idx = rng.choice(len(free), size=min(n_robots, len(free)), replace=False)
    starts = sorted({(int(free[i, 1]), int(free[i, 0])) for i in idx})
    goal = " & ".join(chr(ord("b") + k) for k in range(n_zones))
    cnf, sup = to_cnf(goal_formula(goal, env)), zone_support(env)
    bound = goal_move_bound(env, starts, cnf, tau=0.5, tau_obs=0.5, support=sup)
    w_ = env.width
    robots = np.unique(np.asarray([y * w_ + x for x, y in starts], dtype=np.int64))
    grid = _Passable(env, 0.5, np.zeros(0, dtype=np.int64), robots)
    positive = [(k,) for k in range(n_zones)]
    cells = {}
    for c in positive:
        found = np.unique(sup.cells[np.isin(sup.zones, np.asarray(c))])
        cells[c] = found[grid.of(found)]
    rx, ry = robots % w_, robots // w_
    measured = {c: _measured(grid, rx, ry, cells[c]) for c in positive}
    served = _served_apart(grid, rx, ry, cells, positive, measured)
    event("bounded" if served else "not bounded")
    if not served:
        return
    assert bound.clauses == n_zones  # the bound counts every clause
    chosen = {tuple(np.sort(u)): i for i, u in enumerate(bound.cells)}
    for c in positive:
        i = chosen[tuple(np.sort(cells[c]))]
        assert served[c] <= bound.total - bound.without[i]
