"""J_P follows P(phi | m) (issue 12): pieces, tangents, brute-force oracle, the bound, planner.b."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rmpp.boolean import parse_boolean, to_cnf
from rmpp.environment import Environment
from rmpp.logic import evaluate
from rmpp.milp.model import JP_P_LOW, JP_TANGENT_EPS, build_model, jp_tangents
from rmpp.milp.objective import cover_size, objective_terms, tangent_error
from rmpp.petri import build_rmpn
from rmpp.planner import plan
from rmpp.scenario import PlannerParams, load_scenario
from rmpp.seeding import make_rng

sys.path.insert(0, str(Path(__file__).parent))
sys.path.insert(0, str(Path(__file__).parents[1] / "bench"))
from bench_objective_oracle import compare, random_case  # noqa: E402
from milp_reference import reference_optimum  # noqa: E402
from objective_oracle import SHAPES, evaluate_markings  # noqa: E402

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def thesis():
    return load_scenario(DATA / "thesis_5_1.toml")


# --- the pieces -------------------------------------------------------------------


@pytest.mark.parametrize(
    "goal, kinds, cover",
    [
        ("b | c", ["clause"], 1),
        ("b & c & !d", ["clause", "clause", "negation"], 1),
        ("(b | c) & e & !f", ["clause", "clause", "negation"], 1),
        ("b & (!b | c)", ["clause", "clause"], 1),  # unit propagation
        ("(b | c) & (b | c | d)", ["clause"], 1),  # subsumption
        ("b <-> c", ["implicant"], 2),
        ("b -> c", ["implicant"], 2),
        ("(b & !c) | (d & e & !g)", ["implicant"], 2),
        ("(b | c) & (b | d)", ["implicant"], 2),  # b | (c & d)
        ("(b & c) | (b & d) | (c & d)", ["implicant"], 3),  # majority
    ],
)
def test_pieces_of_goals(goal, kinds, cover):
    terms = objective_terms(to_cnf(parse_boolean(goal)))
    assert sorted(t.kind for t in terms) == sorted(kinds)
    assert max(t.cover for t in terms) == cover


def _implies(clauses, pos, neg):
    return all(any((v in pos) if p else (v in neg) for v, p in c) for c in clauses)


@pytest.mark.parametrize("goal", SHAPES + ["(b & c) | (b & d) | (c & d)", "(b<->c)&(c<->d)"])
def test_cover_size_is_the_size_of_some_cover(goal):
    """``N`` is at least the fewest implicants whose union is the goal (brute force)."""
    import itertools

    for t in objective_terms(to_cnf(parse_boolean(goal))):
        if t.kind != "implicant":
            continue
        zs = t.zones
        imps = []
        for lits in itertools.product((0, 1, 2), repeat=len(zs)):
            pos = {z for z, v in zip(zs, lits) if v == 1}
            neg = {z for z, v in zip(zs, lits) if v == 2}
            if _implies(t.clauses, pos, neg):
                imps.append((pos, neg))
        models = [
            set(a)
            for r in range(len(zs) + 1)
            for a in itertools.combinations(zs, r)
            if _implies(t.clauses, set(a), set(zs) - set(a))
        ]
        smallest = next(
            k
            for k in range(1, len(imps) + 1)
            if any(
                all(any(p <= m and not (n & m) for p, n in sel) for m in models)
                for sel in itertools.combinations(imps, k)
            )
        )
        assert smallest <= t.cover == cover_size(t.clauses, t.zones, False)


@pytest.mark.parametrize("tau", [0.1, 0.3, 0.5, 0.7, 0.9])
def test_tangents_are_below_f_and_within_eps(tau):
    for tans, p_from in ((jp_tangents(tau), tau), (jp_tangents(tau, p_low=JP_P_LOW), JP_P_LOW)):
        p = np.concatenate([np.linspace(p_from, 0.999, 4000), 1 - np.geomspace(1e-3, 1e-7, 400)])
        u = np.log1p(-p)
        f = -np.log(p)
        approx = np.maximum(0, np.max([fj + gj * (u - uj) for fj, gj, uj in tans], axis=0))
        assert np.all(approx <= f + 1e-12)
        assert np.max(f - approx) <= JP_TANGENT_EPS + 1e-9
        assert tangent_error(tans) <= JP_TANGENT_EPS + 1e-12


# --- thesis 5.1: disjunctions are served ------------------------------------------


@pytest.mark.parametrize("backend", ["highs", "scipy"])
def test_thesis_5_1_disjunction(thesis, backend):
    s = thesis
    # one robot in b and one in c: P = 1 - 0.1 * 0.2 = 0.98, 10 moves
    for lam in (100.0, 1000.0):
        p = plan(
            s.environment, s.robots, "b | c", replace(s.planner, lambda_p=lam), backend=backend
        )
        assert p.final_cells == [(5, 0), (5, 4)] and p.n_moves == 10
        assert math.isclose(p.success_probability, 0.98, rel_tol=1e-12)
    # lambda_p = 10: the second robot costs 5 moves (0.5 nats) for log(0.98/0.9) = 0.085
    p = plan(s.environment, s.robots, "b | c", s.planner, backend=backend)
    assert p.final_cells == [(5, 0), (0, 4)] and math.isclose(p.success_probability, 0.9)
    # the 5.1 script after "!b & c": robots at (4, 0) and (5, 4), P = 0.8 in place;
    # one move into (5, 0) gives 0.98, worth log(0.98 / 0.8) = 0.2 nats > 0.1
    p = plan(s.environment, [(4, 0), (5, 4)], "b | c", s.planner, backend=backend)
    assert p.final_cells == [(5, 0), (5, 4)] and p.n_moves == 1
    assert math.isclose(p.success_probability, 0.98, rel_tol=1e-12)


# --- brute-force oracle -----------------------------------------------------------


def _cases(n, seed, lambda_p=10.0):
    rng = make_rng(seed)
    for i in range(n):
        yield random_case(rng, SHAPES[i % len(SHAPES)], lambda_p)


@pytest.mark.parametrize("backend", ["highs", "scipy"])
def test_plan_equals_brute_force_optimum_and_bound_holds(backend):
    """The MILP's objective is the brute-force optimum of its own objective; where every
    piece is exact it is within the tangent error of the best true objective; and the
    plan's true objective is within the documented bound of the best one."""
    n_exact = n_imp = 0
    for env, starts, goal, params in _cases(34, seed=3 if backend == "highs" else 4):
        r = compare(env, starts, goal, params, backend)
        if r is None:
            continue
        assert r["surrogate_match"], (goal, r["surrogate_diff"])
        assert r["gap"] <= r["bound"] + 1e-6
        if r["exact"]:
            n_exact += 1
            # exact pieces: the surrogate is -log P up to the tangents (only E)
            model = build_model(build_rmpn(env, starts), to_cnf(goal), params)
            assert model.jp_cover_nats == 0.0
            assert r["gap"] <= params.lambda_p * model.jp_tangent_nats + 1e-6
        else:
            n_imp += 1
    assert n_exact >= 8 and n_imp >= 8


def test_surrogate_and_true_objective_bracket():
    """For every allowed marking: surrogate - true <= lambda B, and >= -lambda E where every
    piece is exact (B, E of the model; B = 0 then)."""
    checked = 0
    for env, starts, goal, params in _cases(40, seed=7):
        model = build_model(build_rmpn(env, starts), to_cnf(goal), params)
        lam = params.lambda_p
        exact = "implicant" not in {t.kind for t in model.jp_terms}
        for _fin, _, sur, true, _p in evaluate_markings(env, starts, goal, params):
            if not math.isfinite(true):
                continue
            assert sur - true <= lam * model.jp_cover_nats + 1e-9
            if exact:
                assert sur - true >= -lam * model.jp_tangent_nats - 1e-9
                checked += 1
    assert checked > 100


def test_reference_model_agrees_on_every_shape(thesis):
    s = thesis
    for goal in SHAPES:
        f = parse_boolean(goal)
        if "d" in goal:
            continue  # the thesis map has two zones
        for lam in (10.0, 100.0):
            params = replace(s.planner, lambda_p=lam)
            p = plan(s.environment, s.robots, f, params)
            ref = reference_optimum(build_rmpn(s.environment, s.robots), to_cnf(f), params)
            if ref is None:
                assert not p.ok
                continue
            assert p.ok and math.isclose(p.objective, ref, rel_tol=1e-6, abs_tol=1e-6), goal
            assert evaluate(f, {z for z, v in p.zone_probabilities.items() if v >= params.tau})


# --- planner.b (thesis A.17) ------------------------------------------------------


@pytest.mark.parametrize("backend", ["highs", "scipy"])
def test_fixed_congestion_bound(backend):
    # a 1-wide corridor: robots at x = 0, 1 must end at x = 2 (zone c) and 3 (zone b):
    # robot 1 passes through x = 2 and robot 0 enters it, so b = 2 is needed
    zp = np.zeros((1, 4, 2))
    zp[0, 3, 0] = 0.9
    zp[0, 2, 1] = 0.9
    env = Environment(4, 1, zp, np.zeros((1, 4)))
    starts = [(0, 0), (1, 0)]
    p1 = plan(env, starts, "b & c", PlannerParams(b=1), backend=backend)
    assert p1.status == "infeasible" and "b = 1" in p1.reason and "planner.b" in p1.reason
    p2 = plan(env, starts, "b & c", PlannerParams(b=2), backend=backend)
    assert p2.ok and p2.b == 2 and "fixed by planner.b" in p2.reason
    p3 = plan(env, starts, "b & c", PlannerParams(b=3), backend=backend)
    assert p3.ok and p3.b == 3 and sorted(p3.final_cells) == [(2, 0), (3, 0)]
    # the objective carries lambda_b * b; the moves are the same
    assert math.isclose(p3.objective - p2.objective, PlannerParams().lambda_b, rel_tol=1e-9)
    free = plan(env, starts, "b & c", PlannerParams(), backend=backend)
    assert free.b == 2 and math.isclose(free.objective, p2.objective, rel_tol=1e-9)


@pytest.mark.parametrize("backend", ["highs", "scipy"])
def test_one_milp_per_prime_implicant_equals_the_joint_milp(backend):
    """Solving once per combination of prime implicants gives the joint MILP's optimum."""
    from dataclasses import replace as dc_replace

    from rmpp.milp import solve_model

    split = 0
    for env, starts, goal, params in _cases(40, seed=11):
        net = build_rmpn(env, starts)
        model = build_model(net, to_cnf(goal), params)
        if not model.implicant_splits or model.precheck:
            continue
        split += 1
        a = solve_model(model, net, backend=backend, mip_gap=1e-9)
        b = solve_model(dc_replace(model, implicant_splits=[]), net, backend=backend, mip_gap=1e-9)
        assert a.status == b.status
        if a.ok:
            assert math.isclose(a.objective, b.objective, rel_tol=1e-7, abs_tol=1e-5)
    assert split >= 10


def test_implicant_entries_are_solved_least_lp_bound_first(monkeypatch):
    """When the joint model proves nothing, each entry's MILP comes in the order of the
    entries' LP bounds, least first, and an entry whose bound cannot beat the best
    cost found is pruned without a MILP; the optimum is the joint MILP's."""
    from dataclasses import replace as dc_replace

    import rmpp.milp.solve as solve
    from rmpp.milp import solve_model

    real = solve._raw
    calls: list = []

    def recording(model, *a, **k):
        out = real(model, *a, **k)
        if k.get("lp") is not None and not k.get("quick"):  # an entry, its LP solved before
            calls[-1].append((k["lp"](model, 0.0)[2], out[0], k.get("cutoff")))
        return out

    real_split = solve._split

    def one_list_per_split(*a, **k):  # the congestion search splits once per b it tries
        calls.append([])
        return real_split(*a, **k)

    monkeypatch.setattr(solve, "_raw", recording)
    monkeypatch.setattr(solve, "_split", one_list_per_split)
    ordered = pruned = 0
    for env, starts, goal, params in _cases(60, seed=12):
        net = build_rmpn(env, starts)
        model = build_model(net, to_cnf(goal), params)
        if not model.implicant_splits or model.precheck:
            continue
        calls.clear()
        a = solve_model(model, net, backend="highs", mip_gap=1e-9)
        for entries in calls:
            bounds = [b for b, _, _ in entries]
            assert bounds == sorted(bounds)
            ordered += len(entries) >= 2
            for b, status, cutoff in entries:
                if status == "pruned":
                    pruned += 1
                    assert cutoff is not None and b >= cutoff - 1e-9 * max(1.0, abs(cutoff))
        b = solve_model(dc_replace(model, implicant_splits=[]), net, backend="highs", mip_gap=1e-9)
        assert a.status == b.status
        if a.ok:
            assert math.isclose(a.objective, b.objective, rel_tol=1e-7, abs_tol=1e-5)
    assert ordered >= 5 and pruned >= 1
