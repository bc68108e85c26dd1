"""Peak memory of the planner's largest cases (issue 21, 1): resident set of a fresh process.

Each case runs in its own subprocess (one cold ``plan()`` call, the code of
``bench_planner_warehouse.py --one`` or ``bench_planner_refusal.py --one``), and
its peak resident set size comes from the kernel (``os.wait4``'s ``ru_maxrss``),
so it counts everything: Python, numpy, scipy, HiGHS and the model.  A process that
only imports the planner and builds the same map is measured too (``imports +
map``): the difference is what planning itself needed.

Cases (default): the largest of the warehouse and random families at 10 and 1000
robots and the hardest goal, and the 5000 x 5000 open map refused under
``RMPP_MODEL_MEMORY_MB=500``.

Usage: ``python bench/bench_planner_memory.py [--cases warehouse,refusal]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

#: (map, robots, seed, goal) of bench_planner_warehouse.py
WAREHOUSE = [
    ("wh3-164x340", 10, 0, "b & c & d & e & f"),
    ("wh3-164x340", 1000, 0, "b & c & d & e & f"),
    ("wh1-164x340", 1000, 0, "b & c & d & e & f"),
    ("rnd-256", 10, 0, "b & c & d & e & f"),
    ("rnd-256", 1000, 0, "b & c & d & e & f"),
]
#: (goal, seed) of bench_planner_refusal.py, refused under 500 MB
REFUSAL = [("b & c & d & !e", 0), ("(b & !c) | (d & e)", 1)]

#: Only the imports and the map of a warehouse case (argv: map, robots, seed).
_MAP_ONLY = (
    "import sys\n"
    "sys.path.insert(0, sys.argv[4])\n"
    "import rmpp.planner\n"
    "from bench_planner_warehouse import scenario\n"
    "scenario(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))\n"
    "print('{}')\n"
)


def _peak(cmd: list[str], env: dict) -> tuple[float, str]:
    """Run ``cmd``; (its peak resident set in MB, its last line of output)."""
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True, cwd=ROOT)
    out = proc.stdout.read() if proc.stdout else ""
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{cmd} exited with status {proc.returncode}")
    lines = out.strip().splitlines()
    return usage.ru_maxrss / 1024.0, lines[-1] if lines else ""  # Linux: kB


def load() -> str:
    return "load " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="warehouse,refusal")
    ap.add_argument("--time-limit", type=float, default=60.0)
    args = ap.parse_args()
    env = {**os.environ, "PYTHONPATH": ROOT + os.pathsep + HERE}
    kinds = args.cases.split(",")
    print(f"# peak resident set of a fresh process per case ({load()})", flush=True)
    if "warehouse" in kinds:
        for name, n, seed, goal in WAREHOUSE:
            base, _ = _peak([sys.executable, "-c", _MAP_ONLY, name, str(n), str(seed), HERE], env)
            one = json.dumps([name, n, seed, goal])
            cmd = [sys.executable, os.path.join(HERE, "bench_planner_warehouse.py"), "--one", one]
            peak, last = _peak(cmd + ["--time-limit", str(args.time_limit)], env)
            r = json.loads(last)
            print(
                f"{name:12s} robots={n:5d} seed={seed} {goal:20s} peak {peak:7.0f} MB "
                f"(imports + map {base:5.0f} MB, planning +{peak - base:5.0f} MB) "
                f"wall={r['wall']:6.2f}s {r['status']} ({load()})",
                flush=True,
            )
    if "refusal" in kinds:
        limited = {**env, "RMPP_MODEL_MEMORY_MB": "500"}
        for goal, seed in REFUSAL:
            one = json.dumps([goal, seed, args.time_limit])
            cmd = [sys.executable, os.path.join(HERE, "bench_planner_refusal.py"), "--one", one]
            peak, last = _peak(cmd, limited)
            r = json.loads(last)
            print(
                f"open-5000    robots=   10 seed={seed} {goal:20s} peak {peak:7.0f} MB "
                f"wall={r['wall']:6.2f}s {r['what'][:60]} ({load()})",
                flush=True,
            )


if __name__ == "__main__":
    main()
