"""Lines and arcs against the curvature-continuous spline, side by side.

For each trajectory kind (``execution.trajectory = "arcs"`` and ``"spline"``, run
one after the other for every case, so both see the same machine load) on the
simulated Robotarium (v2, ``sim_in_real_time=False``, no initialization drive, no
figure):

* thesis 5.4 (E_limit 2 / 4 / 6 / 8 cm) and 5.5 (2 / 4 / 8 / 12 points per cell):
  one lap of the rectangular loop: lap time (s), mean and maximum distance to the
  planned curve (cm), peak angular velocity (rad/s, from the measured headings),
  barrier interventions (control steps where the barrier certificate changed the
  command by more than 1e-6), and the lap's verdict;
* every mission experiment (5.1's five goals, 5.2, 5.3, 5.6, discovery,
  large_mission): makespan (s), mean and maximum distance of moving robots to
  their move's curve (cm), peak commanded angular velocity (rad/s), barrier
  interventions (robot-steps), the end-of-script report counts (too close /
  boundary / actuator) and the verdict.

Ratios spline / arcs are printed per row; the load average is printed at the start
and the end.  5.1's goals each start from the scenario's start cells (the experiment
chains them).  Run: ``python bench/bench_trajectories.py [--quick] [--control]``
(``--quick``: 5.4 at 4 cm, 5.5 at 4 points per cell, and 5.2 / 5.3 only;
``--control``: a third row per case, lines and arcs with the waypoint tracker's
speed cap raised to the spline's top speed, ``arcs184``).
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parents[1]
KINDS = ["arcs", "spline"]
#: ``--control``: also lines and arcs with the waypoint tracker's speed cap raised to
#: the spline's top speed (0.1846 m/s on v2, rounded down to 0.184), to tell the gain
#: of the faster cap from the gain of the curve.
CONTROL = "arcs184"
CONTROL_SPEED_MPS = 0.184
# the same experiments and simulator set-up as bench_mission.py (bench/ is on sys.path)
from bench_mission import GOALS_5_1, MISSIONS, _robotarium  # noqa: E402


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f}"


class _Counter:
    """Wraps a barrier certificate; counts the robot-steps it changed."""

    def __init__(self, barrier):
        self.barrier = barrier
        self.count = 0

    def __call__(self, dxu, poses):
        out = self.barrier(dxu, poses)
        diff = np.abs(np.asarray(out, dtype=float) - np.asarray(dxu, dtype=float)).max(axis=0)
        self.count += int((diff > 1e-6).sum())
        return out


def _with_kind(scenario, kind):
    import dataclasses

    ex = scenario.execution
    if kind == CONTROL:
        ex = dataclasses.replace(ex, trajectory="arcs", velocity_limit_mps=CONTROL_SPEED_MPS)
    else:
        ex = dataclasses.replace(ex, trajectory=kind)
    return dataclasses.replace(scenario, execution=ex)


def lap(name: str, value, kind: str) -> dict:
    """One lap of experiment ``name`` (5.4: ``value`` = E_limit, 5.5: points per cell)."""
    from rmpp.metrics import follow_path, rectangle_loop
    from rmpp.robotarium_setup import arena_of, report_counts, tracking_params
    from rmpp.scenario import load_scenario
    from rmpp.tracking import RobotariumSession, platform_tools

    scenario = _with_kind(load_scenario(ROOT / "experiments" / name / "scenario.toml"), kind)
    arena = arena_of(scenario)
    loop = rectangle_loop(arena, scenario.robots[0])
    r = _robotarium(scenario)
    session = RobotariumSession(r)
    kw = {"tolerance": value} if name == "thesis_5_4" else {}
    ppc = scenario.execution.points_per_cell if name == "thesis_5_4" else int(value)
    params = tracking_params(scenario, **kw)
    tools = platform_tools(r, params)
    counter = _Counter(tools.barrier)
    tools.barrier = counter
    headings: list[float] = []
    run = follow_path(
        session,
        arena,
        loop,
        points_per_cell=ppc,
        params=params,
        tools=tools,
        trajectory=scenario.execution.trajectory,
        on_step=lambda poses: headings.append(float(poses[2, 0])),
    )
    # Angular velocity measured from the headings of the recorded lap (the last steps).
    h = np.unwrap(np.asarray(headings[-run.t.size :]))
    omega = np.abs(np.diff(h)) / tools.time_step if h.size > 1 else np.zeros(1)
    r.debug()
    rep = report_counts(r)
    return {
        "time": run.duration_s,
        "mean": float(run.error.mean()) * 100,
        "max": float(run.error.max()) * 100,
        "omega": float(omega.max()),
        "barrier": counter.count,
        "report": f"{rep['too_close']}/{rep['boundary']}/{rep['actuator']}",
        "ok": run.satisfied,
    }


def _mission_figures(res, counter, r) -> dict:
    from rmpp.robotarium_setup import report_counts

    arrays = res.log.arrays()
    err = arrays["curve_error"][arrays["moving"]]
    err = err[np.isfinite(err)]
    omega = np.abs(arrays["commands"][:, 1, :]).max(initial=0.0)
    rep = report_counts(r)
    return {
        "time": res.makespan_s,
        "mean": float(err.mean()) * 100 if err.size else 0.0,
        "max": float(err.max()) * 100 if err.size else 0.0,
        "omega": float(omega),
        "barrier": counter.count,
        "report": f"{rep['too_close']}/{rep['boundary']}/{rep['actuator']}",
        "ok": res.satisfied,
    }


def _counting_tools():
    """Patch the mission's platform tools so the barrier counts its interventions."""
    import rmpp.robotarium_mission as rm

    original = rm.platform_tools
    holder: dict = {}

    def patched(robotarium, params=None):
        tools = original(robotarium, params)
        holder["counter"] = _Counter(tools.barrier)
        tools.barrier = holder["counter"]
        return tools

    rm.platform_tools = patched
    return holder, lambda: setattr(rm, "platform_tools", original)


def mission(name: str, kind: str, goal: str | None = None) -> dict:
    """Run experiment ``name``'s mission (5.1: one ``goal``) with trajectory ``kind``."""
    from rmpp.discovery import virtual_sensing
    from rmpp.robotarium_mission import run_mission
    from rmpp.scenario import Mission, load_scenario
    from rmpp.tracking import RobotariumSession

    scenario = _with_kind(load_scenario(ROOT / "experiments" / name / "scenario.toml"), kind)
    if goal is not None:
        import dataclasses

        scenario = dataclasses.replace(scenario, mission=Mission("boolean", goal))
    r = _robotarium(scenario)
    session = RobotariumSession(r)
    holder, restore = _counting_tools()
    try:
        sensing = virtual_sensing(scenario, session)
        res = run_mission(session, scenario, observer=sensing)
    finally:
        restore()
    r.debug()
    return _mission_figures(res, holder["counter"], r)


def _print_pair(label: str, rows: dict) -> None:
    a, s = rows["arcs"], rows["spline"]
    ratio = s["time"] / a["time"] if a["time"] > 0 else float("nan")
    for kind, row in rows.items():
        print(
            f"{label:22s} {kind:6s} {row['time']:8.1f} {row['mean']:7.2f} {row['max']:7.2f} "
            f"{row['omega']:7.2f} {row['barrier']:8d}  {row['report']:>7s}  "
            f"{'ok' if row['ok'] else 'FAILED'}"
        )
    print(f"{'':22s} spline/arcs time {ratio:.3f} ({(1 - ratio) * 100:+.1f} % shorter)")
    if CONTROL in rows and rows[CONTROL]["time"] > 0:
        c = s["time"] / rows[CONTROL]["time"]
        print(f"{'':22s} spline/{CONTROL} time {c:.3f} ({(1 - c) * 100:+.1f} % shorter)")


def main() -> int:
    import warnings

    warnings.simplefilter("ignore")  # rps_compat's generation notices are not figures
    quick = "--quick" in sys.argv[1:]
    if "--control" in sys.argv[1:]:
        KINDS.append(CONTROL)
    print(f"python {sys.version.split()[0]}, v2 API, sim_in_real_time=False, no figure")
    print(f"start: {_load()}")
    header = (
        f"{'case':22s} {'kind':6s} {'time s':>8s} {'mean cm':>7s} {'max cm':>7s} "
        f"{'|w| max':>7s} {'barrier':>8s}  {'report':>7s}  verdict"
    )
    print("\nlaps (time = lap time; |w| = peak measured angular velocity, rad/s)")
    print(header)
    laps = [("thesis_5_4", v) for v in ((0.04,) if quick else (0.02, 0.04, 0.06, 0.08))]
    laps += [("thesis_5_5", v) for v in ((4,) if quick else (2, 4, 8, 12))]
    totals = {k: 0.0 for k in KINDS}
    t0 = time.perf_counter()
    for name, value in laps:
        rows = {kind: lap(name, value, kind) for kind in KINDS}
        for kind in KINDS:
            totals[kind] += rows[kind]["time"]
        label = f"{name} E={value * 100:.0f}cm" if name == "thesis_5_4" else f"{name} ppc={value}"
        _print_pair(label, rows)
    print(f"\nmissions (time = makespan; |w| = peak commanded angular velocity, rad/s); {_load()}")
    print(header)
    cases: list[tuple[str, str | None]] = [(m, None) for m in MISSIONS]
    cases += [("thesis_5_1", g) for g in GOALS_5_1]
    if quick:
        cases = [("thesis_5_2", None), ("thesis_5_3", None)]
    mission_totals = {k: 0.0 for k in KINDS}
    for name, goal in cases:
        rows = {kind: mission(name, kind, goal) for kind in KINDS}
        for kind in KINDS:
            mission_totals[kind] += rows[kind]["time"]
        _print_pair(name if goal is None else f"5_1 [{goal}]", rows)
    for what, tot in (("laps", totals), ("mission makespans", mission_totals)):
        ratio = tot["spline"] / tot["arcs"] if tot["arcs"] else float("nan")
        print(
            f"total {what}: arcs {tot['arcs']:.1f} s, spline {tot['spline']:.1f} s, "
            f"ratio {ratio:.3f}"
        )
    print(f"wall {time.perf_counter() - t0:.0f} s; end: {_load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
