"""Stage search: scenario feasibility of guards, stage goals, infeasibility reasons."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from ltl_helpers import LETTERS, ZONES, formulas

from rmpp import logic
from rmpp.environment import Environment
from rmpp.errors import InfeasibleMission
from rmpp.ltl import check_trace, iter_stage_sequences, parse_ltl, stage_goals, translate
from rmpp.ltl.search import GuardFeasibility


def env_with(cells: dict[tuple[int, int], dict[str, float]], w=4, h=3, obstacles=()):
    zp = np.zeros((h, w, 3))
    for (x, y), probs in cells.items():
        for z, p in probs.items():
            zp[y, x, ZONES.index(z)] = p
    obs = np.zeros((h, w))
    for x, y in obstacles:
        obs[y, x] = 1.0
    return Environment(w, h, zp, obs)


DISJOINT = env_with({(3, 0): {"b": 0.9}, (0, 2): {"c": 0.9}, (3, 2): {"d": 0.9}})


def cube(*lits: str) -> frozenset:
    return frozenset((lit.lstrip("!"), not lit.startswith("!")) for lit in lits)


def test_robot_count_and_shared_cells():
    one = GuardFeasibility(DISJOINT, 1)
    assert one.feasible(cube("b"))
    assert "needs at least 2 robots" in one.why_not(cube("b", "c"))
    assert GuardFeasibility(DISJOINT, 2).feasible(cube("b", "c"))
    assert "at least 3 robots" in GuardFeasibility(DISJOINT, 2).why_not(cube("b", "c", "d"))
    shared = env_with({(1, 1): {"b": 0.8, "c": 0.7}, (3, 2): {"d": 0.9}})
    assert GuardFeasibility(shared, 1).feasible(cube("b", "c"))
    assert not GuardFeasibility(shared, 1).feasible(cube("b", "c", "d"))
    assert GuardFeasibility(shared, 2).feasible(cube("b", "c", "d"))


def test_zero_probability_low_probability_and_obstacles():
    env = env_with({(0, 0): {"b": 0.3}, (1, 0): {"b": 0.3}, (3, 2): {"c": 0.9}})
    assert "zero probability" in GuardFeasibility(env, 3).why_not(cube("d"))
    # Two cells of 0.3 give 1 - 0.7**2 = 0.51 >= 0.5: needs two robots.
    assert "threshold" in GuardFeasibility(env, 1).why_not(cube("b"))
    assert GuardFeasibility(env, 2).feasible(cube("b"))
    blocked = env_with({(3, 2): {"c": 0.9}}, obstacles=[(3, 2)])
    assert "zero probability in every usable cell" in GuardFeasibility(blocked, 2).why_not(
        cube("c")
    )


def test_negated_zone_that_covers_the_positive_one():
    env = env_with({(1, 1): {"b": 0.9, "c": 0.9}})
    feas = GuardFeasibility(env, 2)
    assert feas.feasible(cube("b", "c"))
    assert "must stay inactive" in feas.why_not(cube("b", "!c"))
    assert feas.feasible(cube("!b", "!c"))


def _realise(stages):
    """One observation per stage: the positive zones of the goal's first cube."""
    return [frozenset(z for z, v in s.goal_cubes[0] if v) for s in stages]


def test_thesis_mission_one_robot_and_two_robots():
    aut = translate(parse_ltl("F(d & F(c)) & (!d U c) & !(b & c & d)"))
    one = stage_goals(aut, DISJOINT, 1)
    assert len(one) == 3
    # Stage 1 reaches c without d; then d; then c again.
    assert logic.evaluate(one[0].goal, {"c"}) and not logic.evaluate(one[0].goal, {"c", "d", "b"})
    assert logic.evaluate(one[1].goal, {"d"}) and logic.evaluate(one[2].goal, {"c"})
    # While moving to c, d must stay inactive.
    assert one[0].stay is not None and not logic.evaluate(one[0].stay, {"d"})
    assert check_trace(aut.formula, _realise(one))
    two = stage_goals(aut, DISJOINT, 2)
    assert len(two) == 1
    assert {frozenset(a) for a in LETTERS if logic.evaluate(two[0].goal, a)} == {
        frozenset({"c", "d"})
    }


def test_thesis_mission_g_c_d_x_b():
    aut = translate(parse_ltl("G(c) & d & X(b)"))
    stages = stage_goals(aut, DISJOINT, 2)
    assert [logic.to_str(s.goal) for s in stages] == ["c & d", "b & c"]
    assert stages[1].stay == logic.Var("c")  # c stays occupied while moving to b
    assert check_trace(aut.formula, _realise(stages))


@pytest.mark.parametrize(
    "text, robots, words",
    [
        ("F(b & c & d)", 2, "needs at least 3 robots"),
        ("b & !b", 3, "unsatisfiable"),
        ("G F b & G F !b", 3, "self-loop"),
        ("G(c) & d & X(b)", 1, "needs at least 2 robots"),
    ],
)
def test_infeasible_missions_name_the_reason(text, robots, words):
    with pytest.raises(InfeasibleMission, match=words):
        stage_goals(translate(parse_ltl(text)), DISJOINT, robots)


def test_next_best_sequences_are_longer_or_equal():
    aut = translate(parse_ltl("F b & F c"))
    lengths = [len(s) for s in itertools.islice(iter_stage_sequences(aut, DISJOINT, 2), 5)]
    assert lengths == sorted(lengths) and lengths[0] == 1 and len(lengths) > 1


@settings(max_examples=300)
@given(st.integers(1, 4).flatmap(formulas), st.integers(1, 3))
def test_every_stage_sequence_realises_the_formula(f, robots):
    """Observations meeting each stage goal form a trace that satisfies the formula."""
    aut = translate(f)
    try:
        seqs = list(itertools.islice(iter_stage_sequences(aut, DISJOINT, robots), 3))
    except InfeasibleMission:
        # Then no stay-put trace realisable with these robots may satisfy f.
        for n in (1, 2):
            for trace in itertools.product(LETTERS, repeat=n):
                if all(len(o) <= robots for o in trace):
                    assert not check_trace(f, list(trace)), (str(f), trace)
        return
    for stages in seqs:
        trace = _realise(stages)
        assert all(len(o) <= robots for o in trace)
        assert check_trace(f, trace), (str(f), [logic.to_str(s.goal) for s in stages])


# Weak cells shared by b, c, d: two robots on them give each zone 1 - 0.7**2 = 0.51.
SHARED_WEAK = env_with(
    {
        (3, 2): {"b": 0.9},
        (3, 0): {"c": 0.9},
        (0, 2): {"d": 0.9},
        (1, 1): {"b": 0.3, "c": 0.3, "d": 0.3},
        (2, 1): {"b": 0.3, "c": 0.3, "d": 0.3},
    }
)


def test_shared_weak_cells_activate_several_zones_at_once():
    assert GuardFeasibility(SHARED_WEAK, 2).feasible(cube("b", "c", "d"))
    assert "at least 2 robots" in GuardFeasibility(SHARED_WEAK, 1).why_not(cube("b", "c", "d"))
    stages = stage_goals(translate(parse_ltl("F(b & c & d)")), SHARED_WEAK, 2)
    assert len(stages) == 1 and logic.evaluate(stages[0].goal, {"b", "c", "d"})


def _satisfiable(P, usable, n_robots, tau, cube_):
    """Brute force: some placement of ``n_robots`` robots on distinct usable cells
    activates the cube's positive zones and none of its negated ones."""
    cells = np.flatnonzero(usable)
    for s in itertools.combinations(cells, n_robots):
        py = 1.0 - np.prod(1.0 - P[list(s)], axis=0)
        active = py >= tau - 1e-12
        if all(active[ZONES.index(z)] == v for z, v in cube_):
            return True
    return False


PROBS = st.sampled_from([0.0, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.9, 1.0])
# A cell: random probabilities, one strong zone, or one weak probability shared by all.
CELL = st.one_of(
    st.tuples(PROBS, PROBS, PROBS),
    st.integers(0, 2).map(lambda k: tuple(0.9 if j == k else 0.0 for j in range(3))),
    st.sampled_from([0.2, 0.3, 0.4]).map(lambda p: (p, p, p)),
)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(CELL, min_size=6, max_size=6),
    st.lists(st.sampled_from([False, False, False, True]), min_size=6, max_size=6),
    st.integers(1, 3),
    st.sampled_from([0.3, 0.5, 0.75]),
    st.lists(st.sampled_from([None, True, True, False]), min_size=3, max_size=3),
)
# The reviewer's case: three strong single-zone cells, two weak cells shared by all.
@example(
    [(0.9, 0, 0), (0, 0.9, 0), (0, 0, 0.9), (0.3, 0.3, 0.3), (0.3, 0.3, 0.3), (0, 0, 0)],
    [False] * 6,
    2,
    0.5,
    [True, True, True],
)
def test_feasibility_never_discards_a_satisfiable_guard(rows, blocked, n_robots, tau, signs):
    """Oracle: brute force over placements on a 3 x 2 grid, shared weak cells included."""
    zp = np.array(rows, dtype=float).reshape(2, 3, 3)
    obs = np.array(blocked, dtype=float).reshape(2, 3)
    env = Environment(3, 2, zp, obs)
    usable = ~np.array(blocked)
    if usable.sum() < n_robots:
        return  # the robots do not fit
    cube_ = frozenset((z, v) for z, v in zip(ZONES, signs) if v is not None)
    if _satisfiable(zp.reshape(-1, 3), usable, n_robots, tau, cube_):
        feas = GuardFeasibility(env, n_robots, tau=tau)
        assert feas.feasible(cube_), (feas.why_not(cube_), rows, blocked)


def test_last_stage_merges_every_equally_short_way_to_finish():
    """G(b -> X c): finishing by keeping !b and by reaching c are one goal."""
    env = env_with({(3, 2): {"b": 0.9}, (3, 0): {"c": 0.8}})
    aut = translate(parse_ltl("G(b -> X c)"))
    (stage,) = stage_goals(aut, env, 2)
    meets = {a for a in LETTERS if logic.evaluate(stage.goal, a)}
    assert frozenset() in meets and frozenset({"c"}) in meets
    assert meets == {a for a in LETTERS if "b" not in a or "c" in a}
    # Each end guard names the accepting state it reaches, and both accept stay-put.
    assert {stage.reached_state(frozenset()), stage.reached_state(frozenset({"c"}))} == {
        t for _, t in stage.end_targets
    }
    for obs in (frozenset(), frozenset({"c"})):
        assert stage.reached_state(obs) in aut.accepting
        assert check_trace(aut.formula, [obs])


def test_zones_that_no_usable_cells_activate_together_are_named():
    # b needs both 0.3 cells; one of them also activates c, which must stay inactive.
    env = env_with({(0, 0): {"b": 0.3}, (1, 0): {"b": 0.3, "c": 0.6}, (3, 2): {"d": 0.9}})
    feas = GuardFeasibility(env, 3)
    assert feas.feasible(cube("b", "d"))
    assert "cannot be active at once" in feas.why_not(cube("b", "d", "!c"))
    assert "keep c inactive" in feas.why_not(cube("b", "d", "!c"))
