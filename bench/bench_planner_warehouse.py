"""Planner on warehouse maps with aisles 1, 2, 3 cells wide and on random maps (issue 21, 1).

Map families (seeded, generated here):

* ``wh<a>-<W>x<H>``: a warehouse of shelf blocks 10 x 2 cells (10 along x) in a
  regular grid, every aisle (between blocks and around them) ``a`` cells wide,
  as many blocks as fit in ``W x H``; e.g. ``wh2-164x340`` is the MovingAI-style
  warehouse of the issue (164 x 340 cells, two-cell aisles).
* ``rnd-<N>``: an ``N x N`` grid with 10 % random blocked cells, largest free
  component kept.

Zones: 7 (b..h), each a disc of radius 3 cells around a random free cell
(probabilities uniform in [0.3, 0.95]); 5 % of the free cells get an obstacle
probability uniform in [0, 0.6]; robots on distinct random free cells
(``bench_planner.make_env``, the environments of the issue's figures).

Goals: the five shapes of the issue.  Each line is one cold ``plan()`` call
(model cache cleared): wall and process-CPU seconds of the whole call, the
planner's build and solve seconds, the model's size (places and transitions
of the region's RMPN, arcs when contracted), status, moves and objective;
then a summary per (map, robots): worst wall time over goals and seeds, with
``uptime``'s load average.  ``--before DIR`` also runs each case with the
``rmpp`` package found in ``DIR`` (``git archive REV rmpp | tar -x -C DIR``),
in a subprocess right after the current run (same load; the subprocess plans a
small case first, so that neither side pays first-call costs), and checks that the
objectives agree where both runs are optimal (a run that hit the time limit has none).
``--repeat N`` times each case N times, cold each time, and keeps the quickest run
(for both sides): on a shared machine other work only slows a run down.

Usage: ``python bench/bench_planner_warehouse.py [--maps wh1-164x340,...]
[--robots 10,100,1000] [--seeds 2] [--first-seed 0] [--goals ...] [--before DIR]
[--repeat N]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np
from bench_planner import make_env  # noqa: E402  (bench/ is the script's directory)

GOALS = (
    "b & c & d & e & f",
    "!b & (c | d) & !(e & f) & h",
    "b & c & !d",
    "(b | c) & e & !f",
    "(b & !c) | (d & e & !g)",
)
MAPS = "wh1-164x340,wh2-164x340,wh3-164x340,rnd-64,rnd-128,rnd-256"
ROBOTS = "10,100,1000"
N_ZONES = 7


def warehouse(aisle: int, width: int, height: int, block: tuple[int, int] = (10, 2)) -> np.ndarray:
    """Blocked mask (H x W, True = shelf) of shelf blocks in a grid, aisles ``aisle`` wide.

    Blocks are ``block = (bx, by)`` cells; the free border and every aisle
    between blocks are ``aisle`` cells wide; the leftover of ``width`` and
    ``height`` widens the border on the far sides.
    """
    bx, by = block
    nx = max((width - aisle) // (bx + aisle), 1)
    ny = max((height - aisle) // (by + aisle), 1)
    blocked = np.zeros((height, width), dtype=bool)
    for j in range(ny):
        y0 = aisle + j * (by + aisle)
        for i in range(nx):
            x0 = aisle + i * (bx + aisle)
            blocked[y0 : y0 + by, x0 : x0 + bx] = True
    return blocked


def random_map(n: int, rng, density: float = 0.1) -> np.ndarray:
    """``n x n`` grid, ``density`` random blocked cells, largest free component kept."""
    from scipy.ndimage import label

    blocked = rng.random((n, n)) < density
    lab, _ = label(~blocked)
    sizes = np.bincount(lab.ravel())
    sizes[0] = 0
    return lab != int(np.argmax(sizes))


def blocked_of(name: str, rng) -> np.ndarray:
    if name.startswith("wh"):
        a, size = name[2:].split("-")
        w, h = size.split("x")
        return warehouse(int(a), int(w), int(h))
    if name.startswith("rnd-"):
        return random_map(int(name[4:]), rng)
    raise SystemExit(f"unknown map {name!r} (wh<a>-<W>x<H> or rnd-<N>)")


def scenario(name: str, n_robots: int, seed: int):
    """Environment and robot cells of one case (seeded)."""
    from rmpp.seeding import make_rng

    rng = make_rng(seed)
    blocked = blocked_of(name, rng)
    env = make_env(blocked, N_ZONES, rng)
    free = np.argwhere(env.obstacle_prob == 0.0)
    idx = rng.choice(len(free), size=n_robots, replace=False)
    return env, [(int(free[i, 1]), int(free[i, 0])) for i in idx]


def run_one(name: str, n: int, seed: int, goal: str, time_limit: float) -> dict:
    """One cold ``plan()`` call and its figures."""
    from rmpp.errors import RmppError
    from rmpp.planner import clear_model_cache, plan
    from rmpp.scenario import PlannerParams

    env, starts = scenario(name, n, seed)
    clear_model_cache()
    params = PlannerParams(time_limit_s=time_limit)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        p = plan(env, starts, goal, params, backend="highs")
    except RmppError as exc:
        return {
            "wall": time.perf_counter() - t0,
            "cpu": time.process_time() - c0,
            "status": type(exc).__name__,
            "reason": str(exc)[:120],
        }
    return {
        "wall": time.perf_counter() - t0,
        "cpu": time.process_time() - c0,
        "build": p.build_time_s,
        "solve": p.solve_time_s,
        "places": p.model_places,
        "trans": p.model_transitions,
        "arcs": getattr(p, "model_arcs", None),
        "status": p.status,
        "moves": p.n_moves,
        "obj": float(p.objective),
    }


def best_of(repeat: int, name: str, n: int, seed: int, goal: str, time_limit: float) -> dict:
    """The quickest of ``repeat`` cold runs of one case (the machine's noise is one-sided:
    other work only ever slows a run down)."""
    runs = [run_one(name, n, seed, goal, time_limit) for _ in range(max(1, repeat))]
    return min(runs, key=lambda r: r["wall"])


def _before(src: str, case: tuple, time_limit: float, repeat: int = 1) -> dict:
    env = {**os.environ, "PYTHONPATH": src + os.pathsep + os.path.dirname(__file__)}
    cmd = [sys.executable, __file__, "--one", json.dumps(list(case)), "--time-limit"]
    cmd += [str(time_limit), "--repeat", str(repeat)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _fmt(r: dict) -> str:
    if "build" not in r:
        return f"wall={r['wall']:6.3f}s cpu={r['cpu']:6.3f}s {r['status']}: {r.get('reason', '')}"
    arcs = "-" if r.get("arcs") is None else r["arcs"]
    return (
        f"wall={r['wall']:6.3f}s cpu={r['cpu']:6.3f}s build={r['build']:6.3f}s "
        f"solve={r['solve']:6.3f}s places={r['places']:6d} trans={r['trans']:6d} "
        f"arcs={arcs!s:>6} {r['status']:8s} moves={r['moves']:5d} obj={r['obj']:.4f}"
    )


def load() -> str:
    return "load " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", default=MAPS)
    ap.add_argument("--robots", default=ROBOTS)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--first-seed", type=int, default=0, help="seeds first..first+seeds-1")
    ap.add_argument("--goals", default=";".join(GOALS), help="goals separated by ';'")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--before", metavar="DIR", help="also time the rmpp package in DIR")
    ap.add_argument("--repeat", type=int, default=1, help="cold runs per case; the quickest counts")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # JSON [map, robots, seed, goal]
    args = ap.parse_args()
    if args.one:
        name, n, seed, goal = json.loads(args.one)
        # a small plan first: the timed one then pays no first-call costs (imports,
        # solver start-up), as the current code's runs in the long-lived process do not
        run_one("rnd-64", 10, 0, goal, args.time_limit)
        print(json.dumps(best_of(args.repeat, name, int(n), int(seed), goal, args.time_limit)))
        return
    goals = args.goals.split(";")
    print(f"# start {load()}", flush=True)
    for name in args.maps.split(","):
        for n in map(int, args.robots.split(",")):
            worst = {"now": 0.0, "before": 0.0}
            worst_cpu = {"now": 0.0, "before": 0.0}
            mismatch = 0
            for seed in range(args.first_seed, args.first_seed + args.seeds):
                for goal in goals:
                    r = best_of(args.repeat, name, n, seed, goal, args.time_limit)
                    worst["now"] = max(worst["now"], r["wall"])
                    worst_cpu["now"] = max(worst_cpu["now"], r["cpu"])
                    line = f"{name:12s} robots={n:5d} seed={seed} {goal:28s} {_fmt(r)}"
                    if args.before:
                        case = (name, n, seed, goal)
                        b = _before(args.before, case, args.time_limit, args.repeat)
                        worst["before"] = max(worst["before"], b["wall"])
                        worst_cpu["before"] = max(worst_cpu["before"], b["cpu"])
                        line += f"\n{'':12s} {'before':>41s} {_fmt(b)}"
                        if r.get("status") == b.get("status") == "optimal":
                            if not np.isclose(r["obj"], b["obj"], rtol=1e-6, atol=1e-6):
                                mismatch += 1
                                line += "  OBJECTIVE DIFFERS"
                    print(line, flush=True)
            summary = (
                f"== {name} robots={n}: worst wall now {worst['now']:.3f}s "
                f"(cpu {worst_cpu['now']:.3f}s)"
            )
            if args.before:
                summary += (
                    f", before {worst['before']:.3f}s (cpu {worst_cpu['before']:.3f}s), "
                    f"objectives differing: {mismatch}"
                )
            print(f"{summary} ({load()})", flush=True)


if __name__ == "__main__":
    main()
