"""How close the MILP's plans come to the best ``P(phi | m)`` (issue 12 section 1).

Random small grids (seeded), every goal shape of ``tests/objective_oracle.SHAPES``,
brute force over every final placement (``tests/objective_oracle.py``).  For each
case it compares the plan with the placement that minimises the *true* objective
``moves + lambda_p * (-log P(phi | m))`` and prints:

* exact matches of the MILP's objective with the brute-force optimum of the same
  (surrogate) objective (every case should match: the MILP is solved exactly);
* how often the plan's true objective equals the best one (within 1e-6), and the
  distribution of the true-objective gap (cost units) and of the success-probability
  shortfall ``P(best) - P(plan)``, per piece kind (exact goals / implicant goals);
* the same figures for the former objective (the probability of one activation
  pattern), computed by brute force, for comparison;
* the largest gap relative to the documented bound ``lambda_p * (B + E)``.

Usage: ``python bench/bench_objective_oracle.py [--cases 400] [--seed 0] [--scipy]
[--lambda-p 10]``
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from objective_oracle import SHAPES, assignment_objective, evaluate_markings  # noqa: E402

from rmpp.boolean import parse_boolean, to_cnf  # noqa: E402
from rmpp.environment import Environment  # noqa: E402
from rmpp.milp.model import build_model  # noqa: E402
from rmpp.petri import build_rmpn  # noqa: E402
from rmpp.planner import plan  # noqa: E402
from rmpp.scenario import PlannerParams  # noqa: E402
from rmpp.seeding import make_rng  # noqa: E402


def random_case(rng, shape: str, lambda_p: float):
    w, h = int(rng.integers(2, 5)), int(rng.integers(2, 4))
    zp = rng.choice([0.0, 0.0, 0.0, 0.3, 0.6, 0.9, 1.0], size=(h, w, 3))
    obst = rng.choice([0.0, 0.0, 0.0, 0.0, 0.3, 1.0], size=(h, w))
    free = [(x, y) for y in range(h) for x in range(w) if obst[y, x] < 1.0]
    if not free:
        obst[0, 0], free = 0.0, [(0, 0)]
    n = int(rng.integers(1, min(3, len(free)) + 1))
    starts = [free[i] for i in rng.choice(len(free), size=n, replace=False)]
    tau = float(rng.choice([0.3, 0.5, 0.7]))
    params = PlannerParams(
        tau=tau, lambda_p=lambda_p, congestion="weighted", lambda_b=0.0, mip_gap=1e-9
    )
    return Environment(w, h, zp, obst), starts, parse_boolean(shape), params


def compare(env, starts, goal, params, backend: str):
    """One case: ``None`` when infeasible, else a dict of figures."""
    cand = evaluate_markings(env, starts, goal, params)
    p = plan(env, starts, goal, params, backend=backend)
    if not cand:
        assert not p.ok, (p.status, p.reason)
        return None
    assert p.ok, (p.status, p.reason)
    model = build_model(build_rmpn(env, starts), to_cnf(goal), params)
    best_s = min(c[2] for c in cand)
    best = min(cand, key=lambda c: c[3])
    fin = sorted(p.final_cells)
    mine = next(c for c in cand if sorted(c[0]) == fin)
    old = min(cand, key=lambda c: assignment_objective(env, goal, params, c[0], c[1]))
    kinds = {t.kind for t in model.jp_terms}
    return {
        "exact": "implicant" not in kinds,
        "surrogate_match": math.isclose(p.objective, best_s, rel_tol=1e-7, abs_tol=1e-5),
        "surrogate_diff": p.objective - best_s,
        "gap": mine[3] - best[3],
        "short": best[4] - p.success_probability,
        "old_gap": old[3] - best[3],
        "old_short": best[4] - old[4],
        "bound": params.lambda_p * (model.jp_cover_nats + model.jp_tangent_nats),
        "p_plan": p.success_probability,
    }


def summary(label: str, rows, key_gap: str, key_short: str) -> None:
    if not rows:
        return
    gaps = np.array([r[key_gap] for r in rows])
    short = np.array([r[key_short] for r in rows])
    same = int(np.sum(gaps <= 1e-6))
    q = np.quantile(gaps, [0.5, 0.9, 1.0])
    qs = np.quantile(short, [0.5, 0.9, 1.0])
    print(
        f"  {label:34s} cases={len(rows):4d} best true objective={same:4d} "
        f"({100 * same / len(rows):5.1f}%)  gap median/p90/max={q[0]:.3f}/{q[1]:.3f}/{q[2]:.3f}  "
        f"P shortfall >0.001: {int(np.sum(short > 1e-3)):3d}, median/p90/max="
        f"{qs[0]:.3f}/{qs[1]:.3f}/{qs[2]:.3f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=400)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--lambda-p", type=float, default=10.0)
    ap.add_argument("--scipy", action="store_true")
    args = ap.parse_args()
    rng = make_rng(args.seed)
    backend = "scipy" if args.scipy else "highs"
    rows = defaultdict(list)
    infeasible = 0
    for i in range(args.cases):
        shape = SHAPES[i % len(SHAPES)]
        env, starts, goal, params = random_case(rng, shape, args.lambda_p)
        r = compare(env, starts, goal, params, backend)
        if r is None:
            infeasible += 1
            continue
        r["shape"] = shape
        rows["exact" if r["exact"] else "implicant"].append(r)
    allr = rows["exact"] + rows["implicant"]
    print(
        f"{args.cases} random cases ({backend}, lambda_p={args.lambda_p:g}), "
        f"{infeasible} infeasible (plan and brute force agree), {len(allr)} compared"
    )
    match = sum(r["surrogate_match"] for r in allr)
    print(f"MILP objective = brute-force optimum of the same objective: {match}/{len(allr)}")
    worst = max((r["gap"] - r["bound"] for r in allr), default=0.0)
    print(f"largest true-objective gap minus the documented bound lambda_p*(B+E): {worst:.4f}")
    print("new objective (follows P(phi | m)):")
    summary("exact pieces only", rows["exact"], "gap", "short")
    summary("with implicant pieces", rows["implicant"], "gap", "short")
    summary("all", allr, "gap", "short")
    print("former objective (probability of one activation pattern), brute force:")
    summary("exact pieces only", rows["exact"], "old_gap", "old_short")
    summary("with implicant pieces", rows["implicant"], "old_gap", "old_short")
    summary("all", allr, "old_gap", "old_short")
    by_shape = defaultdict(list)
    for r in allr:
        by_shape[r["shape"]].append(r)
    print("per shape (new): cases, best-objective matches, max gap, max P shortfall, bound")
    for s in SHAPES:
        rs = by_shape.get(s, [])
        if rs:
            print(
                f"  {s:22s} {len(rs):3d} {sum(r['gap'] <= 1e-6 for r in rs):3d} "
                f"{max(r['gap'] for r in rs):7.3f} {max(r['short'] for r in rs):6.3f} "
                f"{rs[0]['bound']:6.3f}"
            )


if __name__ == "__main__":
    replace  # noqa: B018 - keep the import for interactive use
    main()
