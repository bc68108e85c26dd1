"""The MILP model and backends: structure, result record, exactness of the fast path."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from rmpp.boolean import parse_boolean, to_cnf
from rmpp.environment import Environment
from rmpp.errors import PlanningError
from rmpp.milp import (
    BACKEND_ENV,
    build_model,
    highs_backend,
    jp_tangents,
    resolve_backend,
    scipy_backend,
    solve_model,
)
from rmpp.petri import build_rmpn
from rmpp.scenario import PlannerParams, load_scenario

sys.path.insert(0, str(Path(__file__).parent))
from planner_oracles import instances  # noqa: E402

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def thesis():
    s = load_scenario(DATA / "thesis_5_1.toml")
    return s, build_rmpn(s.environment, s.robots)


def test_dropped_transitions(thesis):
    s, net = thesis
    model = build_model(
        net, to_cnf(parse_boolean("b")), s.planner, avoid_cells=[(3, 0)], pinned_cells=[(0, 4)]
    )
    kept_dst = {net.cell(net.t_dst[t]) for t in model.kept}
    kept_src = {net.cell(net.t_src[t]) for t in model.kept}
    assert (3, 0) not in kept_dst
    assert (0, 4) not in kept_dst and (0, 4) not in kept_src
    assert model.n_cols == model.A.shape[1] and model.A.shape[0] == model.row_lo.size


def test_uncertain_cells_follow_tau_obs(thesis):
    s, net = thesis
    cnf = to_cnf(parse_boolean("b"))
    lo = build_model(net, cnf, PlannerParams(tau_obs=0.2))
    hi = build_model(net, cnf, PlannerParams(tau_obs=0.5))
    into = lambda m: {net.cell(net.t_dst[t]) for t in m.kept}  # noqa: E731
    assert (4, 2) not in into(lo) and (4, 2) in into(hi)


def test_result_record_consistent(thesis):
    s, net = thesis
    model = build_model(net, to_cnf(parse_boolean("b & c")), s.planner)
    res = solve_model(model, net, backend="highs")
    assert res.ok and res.status == "optimal" and res.backend == "highs"
    assert res.sigma.shape == (net.n_transitions,) and res.sigma.min() >= 0
    assert np.array_equal(res.m, net.m0 + net.incidence @ res.sigma)
    assert res.m.max() == 1 and res.m.sum() == 2
    assert res.x == {"b": 1, "c": 1} and res.b == 1
    assert res.solve_time_s > 0 and res.build_time_s > 0
    assert res.lp_bound <= res.objective + 1e-9 and 0 <= res.milp_columns <= model.n_cols
    assert math.isclose(
        res.objective,
        s.planner.lambda_b * 1
        + float(model.c[: model.kept.size] @ res.sigma[model.kept])
        + s.planner.lambda_p
        * sum(
            max(f + g * (u - uj) for f, g, uj in jp_tangents(s.planner.tau))
            for u in [math.log(0.1), math.log(0.2)]
        ),
        rel_tol=1e-9,
    )


def test_backend_selection(monkeypatch):
    monkeypatch.delenv(BACKEND_ENV, raising=False)
    assert resolve_backend("auto") == ("highs" if highs_backend.available() else "scipy")
    assert resolve_backend("scipy") == "scipy"
    with pytest.raises(PlanningError, match="unknown MILP backend"):
        resolve_backend("cplex")


def test_big_m_is_tight_for_x_free(thesis):
    """With x free, the inactive big-M uses the N_r most negative weights only."""
    s, net = thesis
    model = build_model(net, to_cnf(parse_boolean("b | c")), s.planner)
    xb = model.x_cols["b"]
    col = model.A[:, xb].toarray().ravel()
    tau_p = math.log1p(-s.planner.tau)
    # two robots: the two best b cells have p = 0.9 and 0.6
    expect = tau_p + s.planner.activation_margin - (math.log(0.1) + math.log(0.4))
    assert np.any(np.isclose(col, expect)) and np.max(np.abs(col)) < 60


def _slack_instance():
    """The case where a plain HiGHS solve reports 13.99995 for the exact optimum 14."""
    zp = np.zeros((3, 4, 2))
    zp[0, 1, 1], zp[0, 3, 1] = 0.4, 1.0
    op = np.zeros((3, 4))
    op[0, 2], op[2, 3] = 0.7, 0.3
    env = Environment(width=4, height=3, zone_prob=zp, obstacle_prob=op, zone_names=("b", "c"))
    params = PlannerParams(
        tau=0.3, tau_obs=0.5, lambda_p=10.0, lambda_obs=1.0, lambda_b=10.0,
        weight_floor=-20.72326583694641,
    )  # fmt: skip
    return env, [(1, 0), (1, 2)], "c", params


_PLAIN_SOLVE_SLACK = _slack_instance()


@settings(max_examples=30)
@given(instances(), st.sampled_from([10.0, 100.0]))
@example(_PLAIN_SOLVE_SLACK, 100.0)
def test_fast_path_equals_plain_solve(inst, lambda_p):
    """Reduced-cost fixing around the LP returns the plain MILP optimum, both backends."""
    env, starts, goal, params = inst
    params = replace(params, lambda_p=lambda_p)
    net = build_rmpn(env, starts)
    model = build_model(net, to_cnf(parse_boolean(goal)), params)
    if model.precheck:
        return
    plain = model.with_b(1, 1, params.lambda_b)
    for mod, name in ((highs_backend, "highs"), (scipy_backend, "scipy")):
        st, _, obj, _, _ = mod.solve_raw(plain, 30, 1e-9)
        res = solve_model(model, net, backend=name)
        if st == "infeasible":
            assert res.status == "infeasible" or res.b > 1
        else:
            # HiGHS meets rows to its feasibility tolerance (1e-7) and the objective's
            # weights reach lambda_p * |log p|: a plain solve with presolve found 13.99995
            # for an exact 14 (the continuous x at a bound to 1e-7), hence 1e-5.
            assert res.b == 1 and math.isclose(res.objective, obj, rel_tol=1e-5, abs_tol=1e-5)
            assert res.lp_bound <= res.objective + 1e-7 * max(1.0, abs(obj))
            assert 0 <= res.milp_columns <= model.n_cols


def test_scipy_lp_reduced_costs_match_highs(thesis):
    s, net = thesis
    model = build_model(net, to_cnf(parse_boolean("b & !c")), s.planner).with_b(1, 1, 0)
    a = highs_backend.solve_lp(model, 10)
    b = scipy_backend.solve_lp(model, 10)
    assert a[0] == b[0] == "optimal" and math.isclose(a[2], b[2], rel_tol=1e-9, abs_tol=1e-9)


def test_unreachable_zone_is_reported():
    zp = np.zeros((1, 3, 1))
    zp[0, 2, 0] = 0.9
    env = Environment(3, 1, zp, np.array([[0.0, 1.0, 0.0]]))
    net = build_rmpn(env, [(0, 0)])
    model = build_model(net, to_cnf(parse_boolean("b")), PlannerParams())
    assert model.precheck and "cannot reach probability" in model.precheck
    res = solve_model(model, net)
    assert res.status == "infeasible" and res.reason == model.precheck


def test_time_limit_and_solver_failure_are_statuses(thesis, monkeypatch):
    s, net = thesis
    model = build_model(net, to_cnf(parse_boolean("b & c")), s.planner)
    nan = float("nan")
    monkeypatch.setattr(highs_backend, "solve_lp", lambda m, t: ("time_limit", None, nan, None, t))
    monkeypatch.setattr(
        highs_backend, "solve_raw", lambda m, t, g: ("time_limit", None, nan, nan, t)
    )
    res = solve_model(model, net, backend="highs", time_limit_s=0.5)
    assert res.status == "time_limit" and not res.ok and "time limit of 0.5 s" in res.reason
    monkeypatch.setattr(highs_backend, "solve_raw", lambda m, t, g: ("error", None, nan, nan, t))
    res = solve_model(model, net, backend="highs")
    assert res.status == "error" and res.reason


def test_incumbent_at_time_limit_is_feasible(thesis, monkeypatch):
    s, net = thesis
    model = build_model(net, to_cnf(parse_boolean("b")), s.planner)
    real = highs_backend.solve_raw

    def limited(m, t, g):
        st, z, obj, gap, dt = real(m, t, g)
        return "feasible", z, obj, 0.5, dt

    nan = float("nan")
    monkeypatch.setattr(highs_backend, "solve_lp", lambda m, t: ("time_limit", None, nan, None, t))
    monkeypatch.setattr(highs_backend, "solve_raw", limited)
    res = solve_model(model, net, backend="highs")
    assert res.status == "feasible" and res.ok and "time limit" in res.reason
    assert res.sigma.sum() == 5


@settings(max_examples=20)
@given(instances())
def test_auxiliary_cnf_variables_give_the_same_optimum(inst):
    """Plaisted-Greenbaum CNF (aux x columns) and distributed CNF: same MILP optimum."""
    env, starts, goal, params = inst
    net = build_rmpn(env, starts)
    f = parse_boolean(goal)
    small = to_cnf(f, max_clauses=0)
    if not small.aux:
        small = to_cnf(f | f, max_clauses=0)
    a = solve_model(build_model(net, to_cnf(f), params), net)
    b = solve_model(build_model(net, small, params), net)
    assert a.status == b.status
    if a.ok:
        assert math.isclose(a.objective, b.objective, rel_tol=1e-6, abs_tol=1e-6)


def test_auto_falls_back_to_scipy_without_highspy(thesis, monkeypatch):
    """Bundles run where highspy is missing: "auto" must pick scipy, "highs" must say why."""
    s, _ = thesis
    monkeypatch.delenv(BACKEND_ENV, raising=False)
    monkeypatch.setattr(highs_backend, "available", lambda: False)
    assert resolve_backend("auto") == "scipy"
    with pytest.raises(PlanningError, match="highspy is not installed"):
        resolve_backend("highs")
    from rmpp.planner import plan

    p = plan(s.environment, s.robots, "b & c", s.planner)
    assert p.backend == "scipy" and p.ok and p.final_cells == [(5, 0), (5, 4)]


@pytest.mark.parametrize("value, expect", [("scipy", "scipy"), (" SciPy ", "scipy"), ("", None)])
def test_environment_variable_chooses_behind_auto(monkeypatch, value, expect):
    """RMPP_MILP_BACKEND picks the backend for "auto"; an explicit request wins over it."""
    assert BACKEND_ENV == "RMPP_MILP_BACKEND"
    monkeypatch.setenv(BACKEND_ENV, value)
    default = "highs" if highs_backend.available() else "scipy"
    assert resolve_backend("auto") == (expect or default)
    assert resolve_backend("scipy") == "scipy"
    if highs_backend.available():
        assert resolve_backend("highs") == "highs"


def test_environment_variable_highs_and_auto(monkeypatch):
    monkeypatch.setenv(BACKEND_ENV, "auto")
    assert resolve_backend("auto") == ("highs" if highs_backend.available() else "scipy")
    monkeypatch.setenv(BACKEND_ENV, "highs")
    monkeypatch.setattr(highs_backend, "available", lambda: False)
    with pytest.raises(PlanningError, match="requested by RMPP_MILP_BACKEND but highspy"):
        resolve_backend("auto")
    assert resolve_backend("scipy") == "scipy"


def test_environment_variable_bad_value_is_named(monkeypatch):
    monkeypatch.setenv(BACKEND_ENV, "gurobi")
    with pytest.raises(PlanningError, match="RMPP_MILP_BACKEND='gurobi' is not a MILP backend"):
        resolve_backend("auto")


def test_environment_variable_reaches_plan(thesis, monkeypatch):
    """plan() with backend and params.backend both "auto" follows the variable."""
    s, _ = thesis
    monkeypatch.setenv(BACKEND_ENV, "scipy")
    from rmpp.planner import plan

    p = plan(s.environment, s.robots, "b & c", s.planner)
    assert p.backend == "scipy" and p.milp.backend == "scipy" and p.ok


@pytest.mark.skipif(not highs_backend.available(), reason="highspy not installed")
def test_highs_backend_prints_nothing():
    """No HiGHS banner or log on stdout/stderr from a process that only uses the planner."""
    import subprocess

    code = (
        "from rmpp.scenario import load_scenario\n"
        "from rmpp.planner import plan\n"
        f"s = load_scenario({str(DATA / 'thesis_5_1.toml')!r})\n"
        "p = plan(s.environment, s.robots, 'b & c', s.planner, backend='highs')\n"
        "assert p.ok and p.backend == 'highs'\n"
        "p = plan(s.environment, s.robots, 'b & !c', s.planner, backend='highs')\n"
        "print('done')\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout == "done\n", out.stdout
    assert "HiGHS" not in out.stderr, out.stderr


@settings(max_examples=30)
@given(instances(), st.sampled_from([1.0, 10.0, 100.0]))
def test_path_reduced_costs_bound_every_move_of_an_optimum(inst, lambda_p):
    """Firing a move costs at least z_LP + its path reduced cost (the fixing is exact)."""
    from rmpp.milp.solve import _path_reduced_costs

    env, starts, goal, params = inst
    net = build_rmpn(env, starts)
    model = build_model(net, to_cnf(parse_boolean(goal)), replace(params, lambda_p=lambda_p))
    plain = model.with_b(1, 1, params.lambda_b)
    st_lp, z_lp, obj_lp, dj, _ = highs_backend.solve_lp(plain, 30)
    st_ip, z, obj, _, _ = highs_backend.solve_raw(plain, 30, 1e-9)
    if model.precheck or st_lp != "optimal" or st_ip != "optimal" or model.kept.size == 0:
        return
    fixable = plain.integrality.astype(bool) & (z_lp <= 1e-9) & (plain.col_lo == 0.0)
    pd = _path_reduced_costs(plain, fixable, dj)
    assert np.all(pd >= dj - 1e-12)
    fired = fixable & (np.rint(z) >= 1)
    tol = 1e-6 * max(1.0, abs(obj))
    assert np.all(obj >= obj_lp + pd[fired] - tol)


def test_path_reduced_costs_on_fractional_relaxations():
    """Seeded 7 x 7 grids with lambda_p = 100 (fractional LPs): the bound holds on every
    move the optimum makes away from the LP support, and is sometimes stronger than d_j."""
    from rmpp.milp.solve import _path_reduced_costs
    from rmpp.seeding import make_rng

    fired_total = stronger = 0
    for seed in range(12):
        rng = make_rng(seed)
        zp = np.where(rng.random((7, 7, 3)) < 0.15, rng.uniform(0.3, 0.95, (7, 7, 3)), 0.0)
        obst = np.where(rng.random((7, 7)) < 0.15, 1.0, 0.0)
        free = [(x, y) for y in range(7) for x in range(7) if obst[y, x] < 1]
        starts = [free[i] for i in rng.choice(len(free), 4, replace=False)]
        net = build_rmpn(Environment(7, 7, zp, obst), starts)
        model = build_model(net, to_cnf(parse_boolean("b & c & !d")), PlannerParams(lambda_p=100))
        if model.precheck:
            continue
        plain = model.with_b(1, 1, 10.0)
        _, z_lp, obj_lp, dj, _ = highs_backend.solve_lp(plain, 30)
        status, z, obj, _, _ = highs_backend.solve_raw(plain, 30, 1e-9)
        assert status == "optimal"
        fixable = plain.integrality.astype(bool) & (z_lp <= 1e-9) & (plain.col_lo == 0.0)
        pd = _path_reduced_costs(plain, fixable, dj)
        fired = fixable & (np.rint(z) >= 1)
        assert np.all(obj >= obj_lp + pd[fired] - 1e-7)
        fired_total += int(fired.sum())
        stronger += int(np.sum(pd[fired] > dj[fired] + 1e-9))
    assert fired_total > 0 and stronger > 0


@pytest.mark.skipif(not highs_backend.available(), reason="highspy not installed")
@settings(max_examples=30)
@given(instances(), st.sampled_from([10.0, 100.0]))
def test_a_start_solution_changes_no_optimum(inst, lambda_p):
    """A MILP started from a solution (the second restricted solve of the fast path
    starts from the first one's) ends at the cold solve's optimum; so does one given
    an infeasible start, which HiGHS sets aside."""
    env, starts, goal, params = inst
    net = build_rmpn(env, starts)
    model = build_model(net, to_cnf(parse_boolean(goal)), replace(params, lambda_p=lambda_p))
    if model.precheck:
        return
    plain = model.with_b(1, 1, params.lambda_b)
    st_cold, z, obj, _, _ = highs_backend.solve_raw(plain, 30, 1e-9, False)
    if st_cold != "optimal":
        return
    tol = 1e-6 * max(1.0, abs(obj))
    for start in (z, np.ones(plain.n_cols), np.zeros(plain.n_cols)):
        st_w, z_w, obj_w, _, _ = highs_backend.solve_raw(plain, 30, 1e-9, False, start)
        assert st_w == "optimal" and math.isclose(obj_w, obj, rel_tol=0, abs_tol=tol)
        assert np.all(plain.A @ z_w >= plain.row_lo - 1e-6)
        assert np.all(plain.A @ z_w <= plain.row_hi + 1e-6)


@pytest.mark.skipif(not highs_backend.available(), reason="highspy not installed")
def test_the_cheaper_plan_search_over_a_superset_keeps_its_optimum():
    """Columns ``keep`` inside ``keep2`` and ``z`` optimal over ``keep``: the MILP over
    ``keep2`` with one column outside ``keep`` fired and a cost below ``z``'s either finds
    ``keep2``'s optimum or there is none cheaper than ``z`` (the plain MILP over ``keep2``
    is the oracle).  Seeded 8 x 8 to 15 x 15 maps; both outcomes occur."""
    from test_move_bound import _zoned

    from rmpp.milp.solve import _cheaper_plan, _solve_columns
    from rmpp.seeding import make_rng

    outcomes = []
    for seed in range(10):
        rng = make_rng(seed)
        n = int(rng.integers(8, 16))
        env = _zoned(rng.random((n, n)) < 0.1, rng)
        free = np.argwhere(env.obstacle_prob == 0.0)
        idx = rng.choice(len(free), size=int(rng.integers(3, 10)), replace=False)
        net = build_rmpn(env, [(int(free[i, 1]), int(free[i, 0])) for i in idx])
        for goal in ("b & c & d", "b & c & !d", "(b | c) & e & !f"):
            model = build_model(net, to_cnf(parse_boolean(goal)), PlannerParams())
            if model.precheck:
                continue
            plain = model.with_b(1, 1, 10.0)
            n_s = plain.kept.size
            # keep: every non-move column, the moves of a plan optimal for perturbed move
            # costs (feasible, often dearer) and a quarter of the others; keep2: some more
            noise = np.zeros(plain.n_cols)
            noise[:n_s] = rng.uniform(0, 3, n_s)
            _, z_o, _, _, _ = highs_backend.solve_raw(replace(plain, c=plain.c + noise), 30, 1e-9)
            if z_o is None:
                continue
            keep = np.ones(plain.n_cols, dtype=bool)
            keep[:n_s] = (rng.random(n_s) < 0.25) | (np.rint(z_o[:n_s]) >= 1)
            keep2 = keep | (rng.random(plain.n_cols) < 0.5)
            st_1, z, obj, _, _ = _solve_columns(highs_backend, plain, keep, 30, 1e-9)
            st_2, _, obj2, _, _ = _solve_columns(highs_backend, plain, keep2, 30, 1e-9)
            assert st_1 == st_2 == "optimal"
            status, z_c, obj_c, _, _ = _cheaper_plan(
                highs_backend, plain, keep2, keep2 & ~keep, obj, 30, 1e-9
            )
            tol = 1e-6 * max(1.0, abs(obj))
            outcomes.append(z_c is not None)
            if z_c is None:
                assert status in ("optimal", "infeasible")
                assert obj2 >= obj - tol
            else:
                assert status == "optimal" and math.isclose(obj_c, obj2, rel_tol=0, abs_tol=tol)
                assert obj_c < obj + tol and np.all(z_c[~keep2] == 0)
                assert np.any(np.rint(z_c[keep2 & ~keep]) >= 1)
    assert any(outcomes) and not all(outcomes)
