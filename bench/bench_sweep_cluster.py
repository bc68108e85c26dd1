"""Sweep wall time: serial against the local cluster, spec by spec.

For each shipped spec in ``sweeps/`` (or those named), back to back in one session:

* ``serial``: ``run_sweep(spec, serial=True)`` (``rmpp sweep SPEC --serial``);
* ``cluster``: ``run_sweep(spec)`` (``rmpp sweep SPEC``: the serial-or-cluster
  policy of :mod:`rmpp.evaluation.batching`);
* with ``--baseline DIR``: also ``run_sweep(spec)`` run from another checkout
  ``DIR`` (e.g. ``git archive main`` unpacked), so old and new meet the same load.

Each run is a fresh Python process into an empty results folder (no progress bar,
no figures), timed end to end: process start, imports, cluster start, every task,
the rows stored; that is what a user waits for.  The variants are interleaved per
spec, and the 1-minute load average is printed before each run, with a control
per spec (two CPU-bound processes against one: 2 means two free cores, 1 means
the machine gives this job one process's worth of CPU whatever it runs).  A
spinning loop does not feel what the spec's tasks do to each other (memory
bandwidth, caches): ``--workload-control`` also runs the spec's own tasks in one,
then two plain processes at once, which bounds what any parallel run of them gets.
``--seeds NAME=N`` and ``--max-tasks NAME=N`` make a spec smaller (a loaded
machine cannot afford the calibration spec's 24 tasks three times).

Run: ``python bench/bench_sweep_cluster.py [SPEC ...] [--baseline DIR]
[--seeds NAME=N] [--max-tasks NAME=N] [--repeat N] [--workload-control]``.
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

ROOT = Path(__file__).resolve().parents[1]


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} {five:.2f} {fifteen:.2f}"


#: One sweep through ``run_sweep`` (what ``rmpp sweep`` calls), with ``max_tasks``:
#: argv = spec, out, serial (0/1), max tasks (0 = all).
_SWEEP = (
    "import sys\n"
    "from rmpp.evaluation.runner import run_sweep\n"
    "from rmpp.evaluation.spec import load_spec\n"
    "spec, out, serial, most = sys.argv[1], sys.argv[2], sys.argv[3] == '1', int(sys.argv[4])\n"
    "r = run_sweep(load_spec(spec), out=out, serial=serial, progress=False, plots=False,\n"
    "              max_tasks=most or None)\n"
    "print('\\n'.join(r.report()))\n"
)


def _spin(_: object = None) -> float:
    t = time.perf_counter()
    s = 0
    for i in range(3_000_000):
        s += i * i
    return time.perf_counter() - t


def parallel_control() -> float:
    """Speed-up of two CPU-bound processes over the same two jobs in turn (2 = two free
    cores; 1 = the machine gives this job one process's worth of CPU, whatever it runs)."""
    import multiprocessing as mp

    t0 = time.perf_counter()
    _spin()
    _spin()
    serial = time.perf_counter() - t0
    with mp.get_context("spawn").Pool(2) as pool:
        pool.map(_spin, [0])
        t0 = time.perf_counter()
        pool.map(_spin, [0, 1], chunksize=1)
        par = time.perf_counter() - t0
    return serial / par


#: Every task of a spec in this process, no Dask and no store, in the spec's order or
#: reversed (argv: spec, "fwd"/"rev", max tasks or 0); prints the wall time of the tasks.
_TASKS = (
    "import sys, time\n"
    "from rmpp.evaluation.runner import _warm\n"
    "from rmpp.evaluation.spec import load_spec\n"
    "from rmpp.evaluation.tasks import run_task\n"
    "ts = load_spec(sys.argv[1]).tasks()\n"
    "ts = ts[: int(sys.argv[3])] if int(sys.argv[3]) else ts\n"
    "_warm(tuple(sorted({t.kind for t in ts})))\n"
    "t = time.perf_counter()\n"
    "for task in ts if sys.argv[2] == 'fwd' else ts[::-1]:\n"
    "    run_task(task)\n"
    "print(time.perf_counter() - t)\n"
)


def workload_control(spec: Path, most: int) -> tuple[float, float, float]:
    """What two processes get on the spec's own tasks: (alone s, together s, speed-up).

    The tasks run in one plain process (no Dask), then in two at once, one in the
    spec's order and one reversed (different tasks side by side, as on a cluster);
    the speed-up is twice the time alone over the longer of the two.  Tasks that
    share memory bandwidth and caches slow each other down, which a spinning
    control does not show.
    """
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}

    def start(order: str) -> subprocess.Popen:
        cmd = [sys.executable, "-c", _TASKS, str(spec), order, str(most)]
        return subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.PIPE, text=True)

    def seconds(proc: subprocess.Popen) -> float:
        out, _ = proc.communicate()
        if proc.returncode != 0:
            raise SystemExit(f"workload control failed ({proc.returncode})")
        return float(out.strip().splitlines()[-1])

    alone = seconds(start("fwd"))
    a, b = start("fwd"), start("rev")
    together = max(seconds(a), seconds(b))
    return alone, together, 2.0 * alone / together


def _run(code: Path, spec: Path, out: Path, serial: bool, most: int) -> tuple[float, list[str]]:
    """Wall time (s) of one sweep process run from checkout ``code``; its stdout."""
    env = {**os.environ, "PYTHONPATH": str(code), "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-c", _SWEEP, str(spec), str(out), "1" if serial else "0", str(most)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=code, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr}")
    return dt, proc.stdout.splitlines()


def _smaller(spec: Path, seeds: str | None) -> Path:
    """``spec`` with ``seeds = N`` (written beside it: its relative paths still hold)."""
    if seeds is None:
        return spec
    import re

    text, n = re.subn(r"(?m)^seeds\s*=.*$", f"seeds = {int(seeds)}", spec.read_text())
    if n != 1:
        raise SystemExit(f"{spec}: no top-level 'seeds = ...' line to replace")
    copy = spec.with_name(f".bench-{spec.stem}-seeds{seeds}.toml")
    copy.write_text(text)
    return copy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("specs", nargs="*", help="spec files (default: every sweeps/*.toml)")
    ap.add_argument("--repeat", type=int, default=1, help="repetitions of each pair")
    ap.add_argument("--baseline", type=Path, default=None, help="another checkout to time too")
    ap.add_argument("--skip", action="append", default=[], help="spec name to leave out")
    ap.add_argument(
        "--workload-control",
        action="store_true",
        help="also run each spec's tasks in one, then two plain processes (3x its serial work)",
    )
    ap.add_argument(
        "--max-tasks",
        action="append",
        default=[],
        metavar="NAME=N",
        help="run only the first N tasks of spec NAME (run_sweep's max_tasks)",
    )
    ap.add_argument(
        "--seeds",
        action="append",
        default=[],
        metavar="NAME=N",
        help="run spec NAME with seeds = N (a smaller copy of it, beside it, removed after)",
    )
    args = ap.parse_args()
    specs = [Path(s).resolve() for s in args.specs] or sorted((ROOT / "sweeps").glob("*.toml"))
    specs = [s for s in specs if s.stem not in args.skip]
    fewer = dict(x.split("=", 1) for x in args.seeds)
    most = {k: int(v) for k, v in (x.split("=", 1) for x in args.max_tasks)}
    variants: list[tuple[str, Path, bool]] = [("serial", ROOT, True)]
    if args.baseline is not None:
        variants.append(("cluster (baseline)", args.baseline.resolve(), False))
    variants.append(("cluster", ROOT, False))
    print(f"cores: {os.cpu_count()}, python {sys.version.split()[0]}, code {ROOT}")
    if args.baseline is not None:
        print(f"baseline code {args.baseline.resolve()}")
    summary = []
    tmp = Path(tempfile.mkdtemp(prefix="rmpp-bench-sweep-"))
    try:
        for spec in specs:
            k = most.get(spec.stem, 0)
            spec = _smaller(spec, fewer.get(spec.stem))
            print(
                f"{spec.stem}: parallel control {parallel_control():.2f}x (load {_load()})"
                + (f"; first {k} tasks" if k else ""),
                flush=True,
            )
            for rep in range(args.repeat):
                times = {}
                for name, code, serial in variants:
                    out = tmp / f"{spec.stem}-{rep}-{name.split()[0]}-{len(times)}"
                    load = _load()
                    dt, lines = _run(code, spec, out, serial, k)
                    times[name] = dt
                    print(f"{spec.stem:13s} {name:19s} {dt:7.1f} s  load {load}", flush=True)
                    for x in lines[:3]:  # the header (new code), the summary's first lines
                        print(f"{'':13s}   {x.strip()}", flush=True)
                    shutil.rmtree(out, ignore_errors=True)
                ratios = "  ".join(
                    f"{n}/serial {times[n] / times['serial']:.2f}" for n in times if n != "serial"
                )
                if args.workload_control:
                    alone, together, gain = workload_control(spec, k)
                    print(
                        f"{spec.stem:13s} workload control: its tasks alone {alone:.1f} s, two "
                        f"processes at once (spec order, reversed) {together:.1f} s: {gain:.2f}x "
                        f"(load now {_load()})",
                        flush=True,
                    )
                    ratios += f"  workload control {gain:.2f}x"
                summary.append(f"{spec.stem:13s} serial {times['serial']:7.1f} s  {ratios}")
                print(f"{spec.stem:13s} time ratio  {ratios}  (load now {_load()})", flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        for p in ROOT.glob("sweeps/.bench-*.toml"):
            p.unlink()
    print("\nsummary (time / serial time: < 1 means the cluster is faster):")
    for line in summary:
        print("  " + line)


if __name__ == "__main__":
    main()
