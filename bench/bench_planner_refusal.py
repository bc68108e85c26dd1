"""How long the planner takes to refuse a model too large for memory (issue 21, 1).

Case: the ``open-5000`` map of ``bench_planner_scale.py`` (5000 x 5000 open
cells, 4 zone discs, 5 % uncertain cells, 10 robots, seeded), or with
``--map random-5000`` the same with 10 % of the cells blocked at random
(``--robots`` changes the team), with the
memory the planner allows itself set by ``RMPP_MODEL_MEMORY_MB``
(``--limit-mb``, default 500; the first region of these goals needs about
2 GB).  Each line is one ``plan()`` call in a fresh subprocess: wall and
process-CPU seconds from the call to its answer (the refusal, or a plan),
the exception's first words, and ``uptime``'s load average.  ``--before DIR``
runs every case also with the ``rmpp`` package found in ``DIR``, right after
the current one (same load).

Usage: ``python bench/bench_planner_refusal.py [--limit-mb 500] [--seeds 2] [--first-seed 0]
[--map open-5000|random-5000] [--robots 10] [--before DIR]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

GOALS = ("b & c & d & !e", "(b | c) & d & !e", "(b & !c) | (d & e)")


def blocked_map(name: str, seed: int) -> np.ndarray:
    """The map's blocked cells: ``open-N`` none, ``random-N`` 10 % (seeded)."""
    from bench_planner_scale import blocked_of

    kind, n = name.split("-")
    if kind == "random":
        return np.random.default_rng(10_000 + seed).random((int(n), int(n))) < 0.1
    return blocked_of(name)


def one(goal: str, seed: int, time_limit: float, map_name: str, robots: int) -> dict:
    """One ``plan()`` on the 5000 x 5000 map in this process."""
    from bench_planner_scale import make_env

    from rmpp.errors import RmppError
    from rmpp.planner import plan
    from rmpp.scenario import PlannerParams
    from rmpp.seeding import make_rng

    rng = make_rng(seed)
    env = make_env(blocked_map(map_name, seed), rng)
    free_flat = np.flatnonzero(env.obstacle_prob.reshape(-1) < 1.0)
    pick = rng.choice(free_flat.size, size=robots, replace=False)
    starts = [(int(f % env.width), int(f // env.width)) for f in free_flat[pick]]
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        p = plan(env, starts, goal, PlannerParams(time_limit_s=time_limit))
        what = f"{p.status} places={p.model_places}"
    except RmppError as exc:
        what = f"{type(exc).__name__}: {str(exc)[:150]}"
    return {"wall": time.perf_counter() - t0, "cpu": time.process_time() - c0, "what": what}


def _run(src: str, goal: str, seed: int, args) -> dict:
    here = os.path.dirname(os.path.abspath(__file__))
    env = {
        **os.environ,
        "PYTHONPATH": src + os.pathsep + here,
        "RMPP_MODEL_MEMORY_MB": str(args.limit_mb),
    }
    what = [goal, seed, args.time_limit, args.map, args.robots]
    cmd = [sys.executable, __file__, "--one", json.dumps(what)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def load() -> str:
    return "load " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit-mb", type=float, default=500.0)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--map", default="open-5000", help="open-N or random-N")
    ap.add_argument("--robots", type=int, default=10)
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--before", metavar="DIR")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        goal, seed, limit, map_name, robots = json.loads(args.one)
        print(json.dumps(one(goal, int(seed), float(limit), map_name, int(robots))))
        return
    now_src = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    print(
        f"# {args.map}, {args.robots} robots, RMPP_MODEL_MEMORY_MB={args.limit_mb:g} {load()}",
        flush=True,
    )
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        for goal in GOALS:
            runs = [("now", now_src)] + ([("before", args.before)] if args.before else [])
            for label, src in runs:
                r = _run(src, goal, seed, args)
                print(
                    f"seed={seed} {goal:22s} {label:6s} wall={r['wall']:6.2f}s "
                    f"cpu={r['cpu']:6.2f}s {r['what']} ({load()})",
                    flush=True,
                )


if __name__ == "__main__":
    main()
