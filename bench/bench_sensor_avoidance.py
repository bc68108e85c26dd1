"""How often the official v2 distance-sensor avoidance example ends under rps_compat.

Runs the example's loop (``tests/sensor_avoidance.py``: five robots, robot 0 steers
from (-1.2, 0) to (1.2, 0) by its distance sensors through an obstacle barrier on
``barrier_certificates._solve_qp``) once per seed and prints the table of issue 23:
runs, runs where robot 0 reached its goal, runs stuck (no end within ``--max-steps``
control steps), with the steps of each run. ``--solver cvxopt`` puts a cvxopt solve at
the official settings (reltol = feastol = 1e-2, 50 iterations, the answer only when
the status is "optimal") in place of ``_solve_qp``, to tell the solver's part from the
simulator's. ``--sensors reference`` reads the distance sensors through the scalar
model written from the official facts (``tests/sensor_reference.py``: sequential draws
from a ``numpy.random.RandomState`` seeded with the run's seed), to tell the reading
model's part from the rest.

Usage: ``python bench/bench_sensor_avoidance.py [--seeds 0 30] [--max-steps 6000]
[--solver rps_compat|cvxopt] [--sensors rps_compat|reference] [--jobs 2]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from multiprocessing import Pool
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from cvxopt_reference import official_solve_qp  # noqa: E402
from sensor_avoidance import run_avoidance  # noqa: E402
from sensor_reference import reference_readings  # noqa: E402


def _one(job: tuple[int, int, str, str]):
    seed, max_steps, solver, sensors = job
    warnings.simplefilter("ignore")  # the per-step QP-failure warnings are counted instead
    t0 = time.process_time()
    qp = official_solve_qp if solver == "cvxopt" else None
    if sensors == "reference":
        with reference_readings(seed):
            run = run_avoidance(seed, max_steps=max_steps, solve_qp=qp)
    else:
        run = run_avoidance(seed, max_steps=max_steps, solve_qp=qp)
    return run, time.process_time() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs=2, default=[0, 30], metavar=("FIRST", "COUNT"))
    ap.add_argument("--max-steps", type=int, default=6000)
    ap.add_argument("--solver", choices=["rps_compat", "cvxopt"], default="rps_compat")
    ap.add_argument("--sensors", choices=["rps_compat", "reference"], default="rps_compat")
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args()
    first, count = args.seeds
    jobs = [(s, args.max_steps, args.solver, args.sensors) for s in range(first, first + count)]
    print(
        f"solver: {args.solver}; sensors: {args.sensors}; seeds {first}..{first + count - 1}; "
        f"max {args.max_steps} steps"
    )
    print(f"load average at start: {os.getloadavg()[0]:.2f}", flush=True)
    print(
        f"{'seed':>5} {'reached':>7} {'steps':>6} {'x':>7} {'y':>7} {'θ':>7} "
        f"{'obst':>5} {'QP fails':>8} {'CPU s':>6}"
    )
    with Pool(args.jobs) as pool:
        results = []
        for run, cpu in pool.imap(_one, jobs):
            results.append(run)
            x, y, th = run.pose
            print(
                f"{run.seed:>5} {str(run.reached):>7} {run.steps:>6} {x:>7.3f} {y:>7.3f} "
                f"{th:>7.3f} {run.obstacles:>5} {run.qp_failures:>8} {cpu:>6.1f}",
                flush=True,
            )
    reached = [r for r in results if r.reached]
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    print()
    print("| simulator | runs | robot 0 reaches the goal | stuck (loop never ends) |")
    print("|---|---|---|---|")
    print(
        f"| rps_compat, {args.solver} QP, {args.sensors} readings | {len(results)} | "
        f"{len(reached)} | {len(results) - len(reached)} |"
    )
    if reached:
        steps = [r.steps for r in reached]
        print(f"steps of the runs that ended: median {int(np.median(steps))}, max {max(steps)}")


if __name__ == "__main__":
    main()
