"""Mission benchmark: every experiment's makespan, wall time and replan latency.

Runs each mission experiment's scenario on the simulated Robotarium (v2,
``sim_in_real_time=False``, no initialization drive, no figure) and prints:

* makespan: simulated mission time from the first plan to the end, s;
* wall: wall-clock time of the mission loop without real-time pacing, s;
* steps: control steps (0.033 s each);
* ms/step: wall time per control step;
* replan latency: wall time of each replan (planning + installing paths), mean / max, s;
* the end-of-script report counts (too close, boundary, actuator).

The tracking experiments (5.4, 5.5) have no planner; their lap times are printed
separately.  Run: ``python bench/bench_mission.py`` (``make bench`` runs every bench).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ["thesis_5_2", "thesis_5_3", "thesis_5_6", "large_mission"]
GOALS_5_1 = ("b & c", "b & !c", "!b & c", "b | c", "!b & !c")


def _robotarium(scenario):
    import rps_compat.robotarium as robotarium
    from rmpp.robotarium_mission import initial_conditions

    return robotarium.Robotarium(
        number_of_robots=scenario.n_robots,
        show_figure=False,
        sim_in_real_time=False,
        initial_conditions=initial_conditions(scenario),
        skip_initialization=True,
    )


def _row(name, res, report):
    lat = res.replan_latency_s
    mean = sum(lat) / len(lat) if lat else float("nan")
    worst = max(lat) if lat else float("nan")
    per_step = 1000 * res.wall_s / max(1, res.steps)
    status = "ok" if res.satisfied else f"FAILED ({res.reason})"
    print(
        f"{name:24s} {res.makespan_s:9.1f} {res.wall_s:8.2f} {res.steps:7d} {per_step:8.2f} "
        f"{len(lat):3d} {mean:8.3f} {worst:8.3f}   {report['too_close']}/{report['boundary']}/"
        f"{report['actuator']}  {status}"
    )


def main() -> int:
    from rmpp.metrics import follow_path, rectangle_loop
    from rmpp.robotarium_mission import (
        arena_of,
        next_scenario,
        report_counts,
        run_mission,
        tracking_params,
    )
    from rmpp.scenario import Mission, load_scenario
    from rmpp.tracking import RobotariumSession

    print(f"python {sys.version.split()[0]}, v2 API, sim_in_real_time=False, no figure")
    print(
        f"{'experiment':24s} {'makespan':>9s} {'wall':>8s} {'steps':>7s} {'ms/step':>8s} "
        f"{'#rp':>3s} {'rp mean':>8s} {'rp max':>8s}   close/bound/act"
    )
    for name in MISSIONS:
        scenario = load_scenario(ROOT / "experiments" / name / "scenario.toml")
        r = _robotarium(scenario)
        res = run_mission(r, scenario)
        _row(name, res, report_counts(r))

    scenario = load_scenario(ROOT / "experiments" / "thesis_5_1" / "scenario.toml")
    r = _robotarium(scenario)
    session = RobotariumSession(r)
    for goal in GOALS_5_1:
        res = run_mission(
            session, next_scenario(scenario, session, mission=Mission("boolean", goal))
        )
        _row(f"thesis_5_1 [{goal}]", res, report_counts(r))

    print()
    print(
        f"{'tracking (one lap)':24s} {'lap s':>9s} {'wall':>8s} {'mean err':>9s} {'max err':>8s}"
        f" {'worst corner':>12s}  verdict"
    )
    for name, values in (("thesis_5_4", (0.02, 0.04, 0.06, 0.08)), ("thesis_5_5", (2, 4, 8, 12))):
        scenario = load_scenario(ROOT / "experiments" / name / "scenario.toml")
        arena = arena_of(scenario)
        loop = rectangle_loop(arena, scenario.robots[0])
        session = RobotariumSession(_robotarium(scenario))
        for v in values:
            kw = {"tolerance": v} if name == "thesis_5_4" else {}
            ppc = scenario.execution.points_per_cell if name == "thesis_5_4" else v
            t = time.perf_counter()
            run = follow_path(
                session, arena, loop, points_per_cell=ppc, params=tracking_params(scenario, **kw)
            )
            wall = time.perf_counter() - t
            label = f"{name} E={v}" if name == "thesis_5_4" else f"{name} ppc={v}"
            print(
                f"{label:24s} {run.duration_s:9.1f} {wall:8.2f} {run.error.mean() * 100:7.2f}cm "
                f"{run.error.max() * 100:6.2f}cm {run.corner_error.max() * 100:10.2f}cm  "
                f"{'ok' if run.satisfied else run.checks()}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
