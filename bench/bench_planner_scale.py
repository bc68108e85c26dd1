"""Planner at scale: build + solve time and peak memory on large maps, worst goal shape.

Each case runs in its own subprocess (so the peak resident memory,
``ru_maxrss``, is that case's alone) under an address-space cap
(``--mem-gb``, default 8) and a wall-clock cap (``--timeout``, default
300 s): a case that would eat the machine fails instead.

Cases (issue 12, section 2), each with the goals of ``GOALS`` (the worst is
reported per case, every goal printed):

* ``open-512``: 512 x 512 open map (262,144 cells), 1,000 robots.
* ``open-1024``: 1024 x 1024 open map, 10,000 robots.
* ``warehouse``: about 40,000 free cells of long shelf rows with one-cell
  aisles, 10 / 100 / 1,000 robots.
* ``open-5000``: 5000 x 5000 open map, 10 robots (the grid that used to eat
  12-19 GB).

Zones: 4 discs of radius 3 cells at random free cells, probabilities uniform in
[0.3, 0.95]; 5 % of free cells get an obstacle probability uniform in [0, 0.6];
robots on distinct random free cells; all seeded.

Columns: ``places``/``trans`` are those of the RMPN the final model was built
over (after the reachability restriction, :mod:`rmpp.reachability`),
``arcs`` its move columns when corridors were contracted
(:mod:`rmpp.milp.corridors`, ``-`` otherwise), ``plan`` the wall time of
``rmpp.planner.plan`` (build + solve + decomposition), ``cpu`` its process CPU
time (the fair figure on a shared machine), ``build``/``solve`` the planner's
own figures, ``rss`` the peak resident memory of the process and ``env`` its
resident memory before ``plan`` was called (the environment arrays
themselves).  ``--before DIR`` runs every case also with the ``rmpp`` package
found in ``DIR`` (another revision: ``git archive REV rmpp | tar -x -C DIR``),
right after the current one, so both see the same load.

Usage: ``python bench/bench_planner_scale.py [--cases open-512:1000,...] [--goals ...]
[--before DIR]``
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

import numpy as np

GOALS = ("b & c & d & !e", "(b | c) & d & !e", "(b & !c) | (d & e)")
CASES = "open-512:1000,open-1024:10000,warehouse:10,warehouse:100,warehouse:1000,open-5000:10"


def warehouse_map() -> np.ndarray:
    """Blocked mask of a warehouse: shelf rows 1 cell high, 30 long, one-cell aisles.

    Shelves sit on every other row, in runs of 30 cells separated by one-cell
    cross aisles, with a two-cell free border: 41,190 free cells of 79,488.
    """
    h, w = 288, 276
    blocked = np.zeros((h, w), dtype=bool)
    for y in range(2, h - 2, 2):
        for x0 in range(2, w - 2, 31):
            blocked[y, x0 : min(x0 + 30, w - 2)] = True
    return blocked


def blocked_of(name: str) -> np.ndarray:
    if name == "warehouse":
        return warehouse_map()
    if name.startswith("open-"):
        n = int(name.split("-")[1])
        return np.zeros((n, n), dtype=bool)
    raise SystemExit(f"unknown map {name!r}")


def make_env(blocked: np.ndarray, rng, n_zones: int = 4, radius: int = 3):
    from rmpp.environment import Environment

    h, w = blocked.shape
    free_flat = np.flatnonzero(~blocked.reshape(-1))
    zp = np.zeros((h, w, n_zones))
    for k in range(n_zones):
        c = free_flat[rng.integers(free_flat.size)]
        cy, cx = divmod(int(c), w)
        y0, y1, x0, x1 = max(cy - radius, 0), cy + radius + 1, max(cx - radius, 0), cx + radius + 1
        yy, xx = np.mgrid[y0:y1, x0:x1]
        disc = ((yy - cy) ** 2 + (xx - cx) ** 2 <= radius**2) & ~blocked[y0:y1, x0:x1]
        zp[yy[disc], xx[disc], k] = rng.uniform(0.3, 0.95, size=int(disc.sum()))
    obst = blocked.astype(float)
    pick = free_flat[rng.random(free_flat.size) < 0.05]
    obst.reshape(-1)[pick] = rng.uniform(0.0, 0.6, size=pick.size)
    return Environment(w, h, zp, obst)


def one(case: str, goal: str, seed: int) -> dict:
    """Run one case in this process; returns the figures."""
    from rmpp.errors import RmppError
    from rmpp.planner import plan
    from rmpp.seeding import make_rng

    name, n = case.split(":")
    rng = make_rng(seed)
    blocked = blocked_of(name)
    env = make_env(blocked, rng)
    free_flat = np.flatnonzero(env.obstacle_prob.reshape(-1) < 1.0)
    pick = rng.choice(free_flat.size, size=int(n), replace=False)
    starts = [(int(f % env.width), int(f // env.width)) for f in free_flat[pick]]
    rss_env = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        p = plan(env, starts, goal)
        wall = time.perf_counter() - t0
        out = {
            "status": p.status,
            "places": getattr(p, "model_places", -1),
            "trans": getattr(p, "model_transitions", -1),
            "arcs": getattr(p, "model_arcs", None),
            "build": p.build_time_s,
            "solve": p.solve_time_s,
            "moves": p.n_moves,
            "P": p.success_probability,
            "reason": p.reason,
        }
    except RmppError as exc:
        wall = time.perf_counter() - t0
        out = {"status": type(exc).__name__, "reason": str(exc)}
    out.update(
        case=case,
        goal=goal,
        cells=int(free_flat.size),
        plan=wall,
        cpu=time.process_time() - c0,
        rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        env_mb=rss_env,
    )
    return out


def run_child(
    case: str, goal: str, seed: int, mem_gb: float, timeout: float, src: str | None = None
) -> dict:
    """One case in a subprocess; ``src``: the directory whose ``rmpp`` it imports."""
    import os

    cmd = [sys.executable, __file__, "--one", case, "--goal", goal, "--seed", str(seed)]
    cmd += ["--mem-gb", str(mem_gb)]
    env = None if src is None else {**os.environ, "PYTHONPATH": src, "MPLBACKEND": "Agg"}
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return {
            "case": case,
            "goal": goal,
            "status": f"killed after {timeout:g} s",
            "plan": timeout,
        }
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    if r.returncode != 0 or not lines:
        tail = (r.stderr.strip().splitlines() or ["?"])[-1]
        return {
            "case": case,
            "goal": goal,
            "status": f"crashed ({tail[:80]})",
            "plan": time.perf_counter() - t0,
        }
    return json.loads(lines[-1])


def show(r: dict, label: str = "") -> None:
    extra = ""
    if "cpu" in r:
        extra = f"cpu={r['cpu']:7.2f}s "
    if "rss_mb" in r:
        extra += f"rss={r['rss_mb']:7.0f}MB env={r['env_mb']:6.0f}MB "
    if "build" in r:
        arcs = r.get("arcs")
        extra += (
            f"places={r['places']:7d} trans={r['trans']:8d} "
            f"arcs={'-' if arcs is None else arcs:>7} build={r['build']:6.2f}s "
            f"solve={r['solve']:6.2f}s moves={r['moves']:4d} P={r['P']:.3f} "
        )
    status = r["status"]
    if status not in ("optimal", "feasible"):
        status += f": {r.get('reason', '')[:160]}"
    print(
        f"{label}{r['case']:16s} {r['goal']:22s} plan={r['plan']:7.2f}s {extra}{status}",
        flush=True,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=CASES)
    ap.add_argument("--goals", default=";".join(GOALS), help="goals separated by ';'")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mem-gb", type=float, default=8.0, help="address-space cap per case")
    ap.add_argument("--timeout", type=float, default=300.0, help="wall-clock cap per case, s")
    ap.add_argument(
        "--before",
        metavar="DIR",
        help="also run every case with the rmpp package in DIR (an older revision)",
    )
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--goal", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        cap = int(args.mem_gb * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
        print(json.dumps(one(args.one, args.goal, args.seed)))
        return
    goals = tuple(g for g in args.goals.split(";") if g.strip())
    for case in args.cases.split(","):
        runs: dict[str, list] = {"now": [], "before": []}
        for g in goals:
            runs["now"].append(run_child(case, g, args.seed, args.mem_gb, args.timeout))
            show(runs["now"][-1], "now    " if args.before else "")
            if args.before:
                runs["before"].append(
                    run_child(case, g, args.seed, args.mem_gb, args.timeout, args.before)
                )
                show(runs["before"][-1], "before ")
        for label, rows in runs.items():
            if not rows:
                continue
            worst = max(rows, key=lambda r: r["plan"])
            cpu = max(r.get("cpu", float("nan")) for r in rows)
            rss = max(r.get("rss_mb", float("nan")) for r in rows)
            print(
                f"{case:16s} {label}: worst goal {worst['goal']!r} plan={worst['plan']:.2f}s; "
                f"worst cpu={cpu:.2f}s; peak rss={rss:.0f}MB\n",
                flush=True,
            )


if __name__ == "__main__":
    main()
