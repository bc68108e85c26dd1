"""Large-map planner benchmark (issue 12 section 2): build + solve time, worst goal shape.

Maps (seeded, generated here):

* ``open-7500``: a 100 x 100 grid with 20 % random blocked cells, largest free
  component kept (about 7,500 places).
* ``warehouse-40k``: a 280 x 280 grid of long shelf rows (every other row is
  shelving) with one-cell aisles between them and a cross aisle every 40 columns,
  about 40,000 places.

Zones: 6 (b..g), each a disc of radius 3 cells around a random free cell
(probabilities uniform in [0.3, 0.95]); 5 % of the free cells get an obstacle
probability uniform in [0, 0.6].  Robots on distinct random free cells.

Prints one line per (map, robots, goal, seed): build and solve seconds of
``rmpp.planner.plan`` (highspy, wall clock), the process CPU time of the whole
``plan()`` call (the fair figure on a shared machine: it does not count time
other processes hold the cores), status, moves, success probability, and a
summary line per (map, robots) with the worst and median figures.
The script uses only ``plan()``, so the same file times any revision:
``--before DIR`` runs each case also with the package in ``DIR`` (e.g.
``git archive <commit> rmpp | tar -x -C DIR``), in a subprocess right after
the current run, so both see the same machine load.

Usage: ``python bench/bench_planner_large.py [--seeds 3] [--cases open-7500:1000,...]
[--goals ...] [--scipy] [--time-limit S] [--before DIR]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

# the synthetic environments of bench_planner (zone discs, 5 % uncertain obstacles)
from bench_planner import make_env  # noqa: E402  (bench/ is the script's directory)

from rmpp.environment import Environment
from rmpp.planner import clear_model_cache, plan
from rmpp.scenario import PlannerParams
from rmpp.seeding import make_rng

GOALS = (
    "b & c & d & !e",
    "(b & !c) | (d & e & !g)",
    "(b | c) & e & !f",
    "b | c | d",
    "(b <-> c) & d",
)
CASES = (
    "open-7500:1000",
    "warehouse-40k:10",
    "warehouse-40k:100",
    "warehouse-40k:1000",
)


def open_map(rng, w: int = 100, h: int = 100, density: float = 0.2) -> np.ndarray:
    """Random blocked cells, largest free component kept (True = blocked)."""
    from scipy.ndimage import label

    blocked = rng.random((h, w)) < density
    lab, _ = label(~blocked)
    sizes = np.bincount(lab.ravel())
    sizes[0] = 0
    return lab != int(np.argmax(sizes))


def warehouse_map(w: int = 280, h: int = 280, cross_every: int = 40) -> np.ndarray:
    """Shelf rows on odd y (blocked), one-cell aisles between, a cross aisle every few columns."""
    blocked = np.zeros((h, w), dtype=bool)
    blocked[1::2, :] = True
    blocked[:, ::cross_every] = False
    blocked[:, -1] = False
    return blocked


def robots_on(env: Environment, n: int, rng) -> list[tuple[int, int]]:
    free = np.argwhere(env.obstacle_prob == 0.0)
    idx = rng.choice(len(free), size=n, replace=False)
    return [(int(free[i, 1]), int(free[i, 0])) for i in idx]


def scenario(name: str, n_robots: int, seed: int):
    rng = make_rng(seed)
    blocked = open_map(rng) if name == "open-7500" else warehouse_map()
    env = make_env(blocked, 6, rng)
    return env, robots_on(env, n_robots, rng)


def run_one(name: str, n: int, seed: int, goal: str, params, backend: str) -> dict:
    """One ``plan()`` call: wall and CPU seconds, status, moves, success probability."""
    env, starts = scenario(name, n, seed)
    clear_model_cache()
    t0, c0 = time.perf_counter(), time.process_time()
    p = plan(env, starts, goal, params, backend=backend)
    return {
        "wall": time.perf_counter() - t0,
        "cpu": time.process_time() - c0,
        "build_solve": p.build_time_s + p.solve_time_s,
        "status": p.status,
        "moves": p.n_moves,
        "P": p.success_probability,
    }


def _before(src: str, case: tuple, args) -> dict:
    """The same run with the package found in ``src`` (another revision), in a subprocess."""
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": src, "MPLBACKEND": "Agg"}
    cmd = [sys.executable, __file__, "--one", ":".join(map(str, case[:3])) + ":" + case[3]]
    cmd += ["--time-limit", str(args.time_limit)] + (["--scipy"] if args.scipy else [])
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _fmt(r: dict) -> str:
    return (
        f"cpu={r['cpu']:6.3f}s build+solve={r['build_solve']:6.3f}s {r['status']:10s} "
        f"moves={r['moves']:4d} P={r['P']:.3f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--goals", default=";".join(GOALS), help="goals separated by ';'")
    ap.add_argument("--scipy", action="store_true", help="scipy backend instead of highspy")
    ap.add_argument("--time-limit", type=float, default=120.0)
    ap.add_argument(
        "--before",
        metavar="DIR",
        help="also time the rmpp package in DIR (an older revision: `git archive REV rmpp | "
        "tar -x -C DIR`), each run right after the current one, and print both",
    )
    ap.add_argument("--one", help=argparse.SUPPRESS)  # name:robots:seed:goal, JSON out
    args = ap.parse_args()
    backend = "scipy" if args.scipy else "highs"
    params = PlannerParams(time_limit_s=args.time_limit)
    if args.one:
        import json

        name, n, seed, goal = args.one.split(":", 3)
        print(json.dumps(run_one(name, int(n), int(seed), goal, params, backend)))
        return
    goals = args.goals.split(";")
    for case in args.cases.split(","):
        name, n = case.split(":")
        runs: dict[str, list] = {"now": [], "before": []}
        for seed in range(args.seeds):
            for goal in goals:
                r = run_one(name, int(n), seed, goal, params, backend)
                runs["now"].append(r)
                line = f"{name:14s} robots={int(n):5d} seed={seed} goal={goal:26s} {_fmt(r)}"
                if args.before:
                    b = _before(args.before, (name, n, seed, goal), args)
                    runs["before"].append(b)
                    line += f" | before: {_fmt(b)}"
                print(line, flush=True)
        for label, rs in runs.items():
            if rs:
                cpu = [r["cpu"] for r in rs]
                bs = [r["build_solve"] for r in rs]
                print(
                    f"== {name} robots={n} {backend} {label}: plan() CPU worst {max(cpu):.3f}s "
                    f"median {np.median(cpu):.3f}s; build+solve wall worst {max(bs):.3f}s "
                    f"median {np.median(bs):.3f}s over {len(rs)} runs",
                    flush=True,
                )


if __name__ == "__main__":
    main()
