"""Planner benchmark: MILP build and solve times on MovingAI maps.

Prints, per case, the RMPN size, model size, build time, solve time (both
backends where requested), status, b, moves and success probability, and the
replan time when only probabilities change between two solves: ``plan()``
from scratch (cold) and with the model's probability-independent part reused
(warm), and the replan's LP relaxation from scratch and from the previous
optimal basis.

Scenario generator (seeded, ``rmpp.seeding.make_rng``): 4 zones, each a disc of
radius 3 cells around a random free cell with probabilities uniform in
[0.3, 0.95]; 5 % of the free cells get an obstacle probability uniform in
[0, 0.6]; robots on distinct random free cells. Goal: ``b & c & d & !e``.

Cases are ``map:robots``; ``synthetic-WxH`` is a seeded random map with 20 % blocked
cells (largest free component), for the design scale beyond the shared maps, e.g.
``--cases synthetic-100x100:1000`` (about 7,500 places).

``LP-gap`` is the MILP optimum minus its LP relaxation and ``milp-cols`` the
columns of the MILP that gave the answer (0: the LP was integral; all: the
reduced-cost restriction could not prove optimality, see ``--lambda-p``).

Usage: ``python bench/bench_planner.py [--scipy] [--maps DIR] [--repeat N] [--cases ...]
[--lambda-p L]``
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from rmpp.boolean import parse_boolean, to_cnf
from rmpp.environment import Environment
from rmpp.milp import build_model, solve_model
from rmpp.movingai import read_map
from rmpp.petri import build_rmpn
from rmpp.planner import clear_model_cache, decompose, plan
from rmpp.probability import success_probability
from rmpp.scenario import PlannerParams
from rmpp.seeding import make_rng

#: The maps shipped with the tests; ``--maps DIR`` or ``RMPP_MAPS=DIR`` reads others.
MAPS = os.environ.get("RMPP_MAPS") or str(Path(__file__).resolve().parents[1] / "tests/data/maps")
GOAL = "b & c & d & !e"


def make_env(blocked: np.ndarray, n_zones: int, rng, radius: int = 3) -> Environment:
    h, w = blocked.shape
    free = np.argwhere(~blocked)  # (y, x)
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


def robots_on(env: Environment, n: int, rng) -> list[tuple[int, int]]:
    free = np.argwhere(env.obstacle_prob < 1.0)
    idx = rng.choice(len(free), size=n, replace=False)
    return [(int(free[i, 1]), int(free[i, 0])) for i in idx]


def synthetic_map(w: int, h: int, density: float, rng) -> np.ndarray:
    """A random ``h x w`` grid with ``density`` blocked cells, largest component kept free."""
    from scipy.ndimage import label

    blocked = rng.random((h, w)) < density
    lab, n = label(~blocked)
    sizes = np.bincount(lab.ravel())
    sizes[0] = 0
    return lab != int(np.argmax(sizes))


def run_case(
    map_path: Path,
    n_robots: int,
    seed: int,
    backends,
    repeat: int,
    radius: int = 3,
    goal_text: str = GOAL,
    lambda_p: float = 10.0,
) -> None:
    rng = make_rng(seed)
    if map_path.stem.startswith("synthetic-"):
        w, h = (int(v) for v in map_path.stem.split("-")[1].split("x"))
        blocked = synthetic_map(w, h, 0.2, rng)
    else:
        blocked = read_map(map_path)
    env = make_env(blocked, 4, rng, radius)
    starts = robots_on(env, n_robots, rng)
    goal = parse_boolean(goal_text)
    cnf = to_cnf(goal)
    params = PlannerParams(lambda_p=lambda_p)
    t0 = time.perf_counter()
    net = build_rmpn(env, starts)
    t_net = time.perf_counter() - t0
    for be in backends:
        builds, solves = [], []
        for _ in range(repeat):
            model = build_model(net, cnf, params)
            res = solve_model(
                model, net, backend=be, time_limit_s=params.time_limit_s, mip_gap=params.mip_gap
            )
            builds.append(model.build_time_s)
            solves.append(res.solve_time_s)
        moves = int(res.sigma.sum()) if res.sigma is not None else -1
        t1 = time.perf_counter()
        paths, removed = decompose(net, res.sigma, starts) if res.ok else ([], 0)
        t_dec = time.perf_counter() - t1
        ps = success_probability(env, goal, [p[-1] for p in paths]) if res.ok else float("nan")
        lp_gap = max(res.objective - res.lp_bound, 0.0)  # >= 0 up to solver tolerance
        print(
            f"{map_path.stem:16s} robots={n_robots:4d} places={net.n_places:5d} "
            f"trans={net.n_transitions:5d} cols={model.n_cols:5d} rows={model.n_rows:5d} "
            f"{be:5s} rmpn={t_net * 1e3:6.1f}ms build={min(builds) * 1e3:6.1f}ms "
            f"solve={min(solves) * 1e3:7.1f}ms (median {np.median(solves) * 1e3:7.1f}ms) "
            f"decomp={t_dec * 1e3:5.1f}ms status={res.status} b={res.b} moves={moves} "
            f"removed={removed} P(goal)={ps:.3f} LP-gap={lp_gap:.3f} "
            f"milp-cols={res.milp_columns}"
        )
    # replan: only probabilities change (same robots, same goal), through plan():
    # cold = model built from scratch, warm = probability-independent part reused
    env2 = env.copy()
    env2.zone_prob = np.clip(env2.zone_prob * rng.uniform(0.8, 1.2, env2.zone_prob.shape), 0, 1)
    be = backends[0]
    cold, warm = [], []
    for _ in range(repeat):
        clear_model_cache()
        t0 = time.perf_counter()
        pc = plan(env2, starts, goal, params, backend=be)
        cold.append((time.perf_counter() - t0, pc.build_time_s, pc.solve_time_s))
        clear_model_cache()
        plan(env, starts, goal, params, backend=be)
        t0 = time.perf_counter()
        pw = plan(env2, starts, goal, params, backend=be)
        warm.append((time.perf_counter() - t0, pw.build_time_s, pw.solve_time_s))
        assert pw.reused_structure and pw.paths == pc.paths and pw.objective == pc.objective
    for label, runs in (("cold", cold), ("warm", warm)):
        tot, bld, sol = (min(r[i] for r in runs) * 1e3 for i in range(3))
        print(
            f"{'':16s} replan after a probability change, {label} ({be}): plan()={tot:6.1f}ms "
            f"(build {bld:5.1f}ms, solve {sol:6.1f}ms) status={pc.status}"
        )
    if be == "highs":
        lp_warm_start(net, build_rmpn(env2, starts), cnf, params)


def lp_warm_start(net, net2, cnf, params) -> None:
    """Times the replan's LP relaxation from scratch and from the previous optimal basis.

    Measured to decide whether warm starts are worth it (they were not adopted:
    see the figures).  Uses highspy directly.
    """
    from rmpp.milp import highs_backend

    m1 = build_model(net, cnf, params).with_b(1, 1, params.lambda_b)
    m2 = build_model(net2, cnf, params, structure=m1.structure).with_b(1, 1, params.lambda_b)
    if m1.n_rows != m2.n_rows or m1.n_cols != m2.n_cols:
        print(f"{'':16s} LP warm start: row layout changed, no basis to reuse")
        return
    h = highs_backend._highs(m1, 60.0, integer=False)
    h.setOptionValue("presolve", "off")
    h.run()
    basis = h.getBasis()
    out = {}
    for label in ("cold", "warm"):
        best = (float("inf"), 0)
        for _ in range(3):
            t0 = time.perf_counter()
            h2 = highs_backend._highs(m2, 60.0, integer=False)
            h2.setOptionValue("presolve", "off")
            if label == "warm":
                h2.setBasis(basis)
            h2.run()
            best = min(best, (time.perf_counter() - t0, h2.getInfo().simplex_iteration_count))
        out[label] = best
    print(
        f"{'':16s} replan LP relaxation: from scratch {out['cold'][0] * 1e3:.1f}ms "
        f"({out['cold'][1]} iterations), from the previous basis {out['warm'][0] * 1e3:.1f}ms "
        f"({out['warm'][1]} iterations)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", default=MAPS, help=f"folder of the .map files (default {MAPS})")
    ap.add_argument("--scipy", action="store_true", help="also time the scipy backend")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--cases", default="room-32-32-4:20,den312d:100,den312d:500,synthetic-100x100:1000"
    )
    ap.add_argument("--radius", type=int, default=3, help="zone disc radius, cells")
    ap.add_argument("--goal", default=GOAL)
    ap.add_argument(
        "--lambda-p",
        type=float,
        default=10.0,
        help="J_P weight (large values widen the LP gap: see docs/scenario_format.md)",
    )
    args = ap.parse_args()
    backends = ["highs"] + (["scipy"] if args.scipy else [])
    for case in args.cases.split(","):
        name, n = case.split(":")
        run_case(
            Path(args.maps) / f"{name}.map",
            int(n),
            args.seed,
            backends,
            args.repeat,
            args.radius,
            args.goal,
            args.lambda_p,
        )


if __name__ == "__main__":
    main()
