"""Evaluation benchmark: closed-loop worlds per second, and sweep throughput on Dask.

1. 1,000 sampled worlds of a thesis-scale mission (thesis 5.1: 7 x 5 grid, 2 robots,
   zones b and c, goal ``b & c``), closed loop (sensing, updates through
   ``MissionRuntime.update``, replans), in one process: wall time (target < 30 s),
   with the open-loop and closed-loop success rates.
2. The same sweep (generated scenarios x team sizes x seeds, both loops) run as a
   serial loop in this process and by ``run_sweep`` (this process sharing the tasks
   with an embedded ``distributed.LocalCluster`` when that pays): the throughput
   ratio (target >= 1.8 on 2 cores), the cluster's start-up included when the tasks
   ran here meanwhile, printed apart otherwise; and the resident
   memory of each worker before and after the sweep beside that of a fresh process
   before and after one task of it (a worker should grow by no more than one run needs).

The machine may be shared (2 cores, other jobs running): the figures are noisy
then; the load average is printed with them.

Run: ``python bench/bench_evaluation.py`` (``--worlds N``, ``--tasks N``, ``--skip-sweep``).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
ROOT = Path(__file__).resolve().parents[1]
# the benchmark maps shipped with the tests; RMPP_MAPS=DIR reads them from elsewhere
MAPS = Path(os.environ.get("RMPP_MAPS") or ROOT / "tests" / "data" / "maps")
sys.path.insert(0, str(ROOT))


def closed_loop_worlds(n: int) -> None:
    from rmpp.evaluation.evaluate import evaluate_scenario, format_summary
    from rmpp.scenario import load_scenario

    s = load_scenario(ROOT / "experiments" / "thesis_5_1" / "scenario.toml")
    evaluate_scenario(s, 5, seed=99, loops=("closed",))  # imports, solver start
    t0 = time.perf_counter()
    ev = evaluate_scenario(s, n, seed=0, loops=("closed",))
    dt = time.perf_counter() - t0
    replans = sum(r.replans for r in ev.rows) / len(ev.rows)
    print(
        f"closed loop, {n} worlds of thesis 5.1 (7 x 5, 2 robots, 'b & c'): {dt:.1f} s "
        f"({1000 * dt / n:.1f} ms/world, {replans:.2f} replans/world; target < 30 s)"
    )
    t0 = time.perf_counter()
    ev_open = evaluate_scenario(s, n, seed=0, loops=("open",))
    print(f"open loop, the same {n} worlds: {time.perf_counter() - t0:.2f} s")
    for line in format_summary(ev_open) + format_summary(ev):
        print(line)


def _spec(tmp: Path, tasks: int):
    from rmpp.evaluation.spec import spec_from_dict

    seeds = max(1, tasks // 4)
    return spec_from_dict(
        {
            "name": "bench",
            "out": str(tmp / "unused"),
            "worlds": 30,
            "seeds": seeds,
            "generators": [
                {
                    "name": "grid",
                    "width": 12,
                    "height": 9,
                    "zones": 3,
                    "cells_per_zone": 3,
                    "uncertain_obstacles": 8,
                    "layout": "scatter",
                },
                {
                    "name": "room",
                    "map": str(MAPS / "room-32-32-4.map"),
                    "zones": 2,
                    "uncertain_obstacles": 20,
                },
            ],
            "grid": {"robots": [2, 4]},
        },
        base_dir=tmp,
    )


def _rss_mb() -> float:
    import psutil

    return psutil.Process().memory_info().rss / 2**20


def _spin(_=None) -> float:
    t = time.perf_counter()
    s = 0
    for i in range(4_000_000):
        s += i * i
    return time.perf_counter() - t


def _parallel_control() -> float:
    """Speed-up of two CPU-bound processes over running the two jobs in turn."""
    import multiprocessing as mp

    t0 = time.perf_counter()
    _spin()
    _spin()
    serial = time.perf_counter() - t0
    with mp.get_context("spawn").Pool(2) as pool:
        pool.map(_spin, [0])  # start-up out of the timing
        t0 = time.perf_counter()
        pool.map(_spin, [0, 1], chunksize=1)
        par = time.perf_counter() - t0
    return serial / par


def sweep_throughput(tasks: int) -> None:
    from distributed import Client, LocalCluster

    from rmpp.evaluation.runner import _warm, run_sweep
    from rmpp.evaluation.store import ResultStore
    from rmpp.evaluation.tasks import run_task

    tmp = Path(tempfile.mkdtemp(prefix="rmpp-bench-eval-"))
    try:
        spec = _spec(tmp, tasks)
        todo = spec.tasks()
        n_rows = sum(t.worlds * len(t.loops) for t in todo)
        _warm()
        run_task(todo[0])  # the serial loop starts warm too
        t0 = time.perf_counter()
        for t in todo:
            run_task(t)
        serial = time.perf_counter() - t0
        res = run_sweep(spec, out=tmp / "dask", progress=False, plots=False)
        rows = ResultStore(res.rows_dir).rows()
        assert len(rows) == n_rows, (len(rows), n_rows)
        ratio = serial / res.seconds
        print(
            f"sweep of {len(todo)} tasks ({n_rows} runs: 2 generated maps x 2 team sizes x "
            f"{spec.seeds[-1] + 1} seeds x 30 worlds x 2 loops):"
        )
        print(f"  serial loop in one process: {serial:.1f} s")
        if res.startup_overlapped:  # the tasks ran here while the workers started
            start = f"start-up included: the cluster up after {res.startup_s:.1f} s of it"
        else:
            start = f"+ {res.startup_s:.1f} s cluster start"
        print(f"  {res.where}: {res.seconds:.1f} s ({start})")
        print(
            f"  throughput ratio local cluster / serial: {ratio:.2f}x (target >= 1.8x on 2 cores)"
        )
        control = _parallel_control()
        print(
            f"  control: two pure-Python CPU jobs in 2 processes vs one after the other: "
            f"{control:.2f}x (what this machine offers right now; 2.0 on 2 idle cores)"
        )
        # memory: each worker before and after the whole sweep vs a fresh process that ran
        # the largest task alone (the same imports, no Dask)
        with (
            LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
            ) as cluster,
            Client(cluster) as client,
        ):
            client.run(_warm)
            before = sorted(client.run(_rss_mb).values())
            futs = client.map(run_task, todo, pure=False)
            client.gather(futs)
            worker_mb = sorted(client.run(_rss_mb).values())
        code = (
            "import pickle,sys; from rmpp.evaluation.tasks import run_task; "
            "from bench_evaluation import _rss_mb; "
            "from rmpp.evaluation.runner import _warm; _warm(); "
            "ts = pickle.loads(sys.stdin.buffer.read()); a = _rss_mb(); run_task(ts[0]); "
            "b = _rss_mb(); [run_task(t) for t in ts[1:]]; print(a, b, _rss_mb())"
        )
        import pickle

        one = max(todo, key=lambda t: t.params.get("robots", 0))
        out = subprocess.run(
            [sys.executable, "-c", code],
            input=pickle.dumps([one, *[t for t in todo if t is not one][: len(todo) // 2 - 1]]),
            capture_output=True,
            env={**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'bench'}"},
            check=True,
        )
        last = out.stdout.decode().strip().splitlines()[-1]
        idle, single, half = (float(x) for x in last.split())
        print(
            f"  resident memory per worker: {', '.join(f'{m:.0f}' for m in before)} MB "
            f"after start-up, {', '.join(f'{m:.0f}' for m in worker_mb)} MB after all "
            f"{len(todo)} tasks (+{worker_mb[-1] - before[-1]:.0f} MB at most); a fresh "
            f"process without Dask: {idle:.0f} MB after the imports, {single:.0f} MB after "
            f"the largest task alone (+{single - idle:.0f} MB: what one run needs), "
            f"{half:.0f} MB after {len(todo) // 2} tasks, a worker's share "
            f"(+{half - idle:.0f} MB)"
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=1000)
    ap.add_argument("--tasks", type=int, default=16)
    ap.add_argument("--skip-sweep", action="store_true")
    args = ap.parse_args()
    print(
        f"cores available: {len(os.sched_getaffinity(0))}; load average "
        f"{' '.join(f'{x:.1f}' for x in os.getloadavg())} (shared machine: figures are noisy)"
    )
    closed_loop_worlds(args.worlds)
    if not args.skip_sweep:
        sweep_throughput(args.tasks)
    print(f"load average at the end: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
