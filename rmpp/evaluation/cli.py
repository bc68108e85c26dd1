"""``rmpp evaluate``, ``rmpp sweep`` and ``rmpp generate`` (wired into :mod:`rmpp.cli`).

Kept apart from :mod:`rmpp.cli` so that the optional ``eval`` extra (Dask,
pyarrow, tqdm) is only imported by the command that needs it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

__all__ = ["COMMANDS", "add_parsers", "run"]

COMMANDS = ("evaluate", "sweep", "generate")


def _int(lo: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be >= {lo}, got {v}")
        return v

    return parse


def _probability(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"a probability in [0, 1], got {v:g}")
    return v


def _plural(n: int, word: str) -> str:
    """``"1 zone"``, ``"2 zones"`` (as :func:`rmpp.cli.plural`, which imports this module)."""
    return f"{n} {word if n == 1 else word + 's'}"


def _loops(text: str) -> tuple[str, ...]:
    """``--loops``: a comma-separated subset of open, closed."""
    loops = tuple(x.strip() for x in text.split(",") if x.strip())
    bad = [x for x in loops if x not in ("open", "closed")]
    if bad or not loops:
        raise argparse.ArgumentTypeError(f"expected open, closed or open,closed, got {text!r}")
    return tuple(dict.fromkeys(loops))


def add_parsers(sub) -> None:
    """Add the three subcommands to an ``argparse`` subparsers object."""
    ev = sub.add_parser(
        "evaluate", help="success over sampled true worlds: predicted vs observed, both loops"
    )
    ev.add_argument("scenario", help="scenario file (.toml or .json)")
    ev.add_argument("--worlds", type=_int(1), default=100, help="sampled worlds (default 100)")
    ev.add_argument("--seed", type=_int(0), default=None, help="world seed (default: scenario's)")
    ev.add_argument("--out", default=None, help="output directory (default out/eval-<name>)")
    ev.add_argument(
        "--loops", type=_loops, default=("open", "closed"), help="open, closed or open,closed"
    )
    ev.add_argument("--mode", choices=("async", "sync"), default=None, help="supervisor mode")
    faults = ev.add_mutually_exclusive_group()
    faults.add_argument(
        "--fail-prob",
        type=_probability,
        default=None,
        metavar="P",
        help="robot faults: each robot stops with probability P at a random time; adds the "
        "'faults' (recovery on) and 'faults-off' (recovery off) loops",
    )
    faults.add_argument(
        "--fail-robots",
        type=_int(0),
        default=None,
        metavar="K",
        help="robot faults: exactly K random robots stop at random times (as --fail-prob)",
    )
    ev.add_argument(
        "--detection",
        type=float,
        default=None,
        help="closed-loop sensor: P(report yes | true), zones and obstacles (default: the "
        "scenario's [sensor], else 1)",
    )
    ev.add_argument(
        "--false-alarm",
        type=float,
        default=None,
        help="closed-loop sensor: P(report yes | false) (default: the scenario's, else 0)",
    )

    sw = sub.add_parser("sweep", help="run a sweep spec (TOML) on Dask; results in Parquet")
    sw.add_argument("spec", help="sweep spec (.toml), see docs/evaluation.md")
    sw.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    sw.add_argument(
        "--workers",
        type=_int(1),
        default=None,
        help="processes sharing the tasks, this one included (default: the cores); with "
        "--batch-size, the local cluster's workers",
    )
    sw.add_argument("--serial", action="store_true", help="no Dask: run tasks in this process")
    sw.add_argument(
        "--cluster",
        action="store_true",
        help="start the local cluster even when the sweep is too small to pay for it",
    )
    sw.add_argument(
        "--batch-size",
        type=_int(1),
        default=None,
        metavar="N",
        help="N tasks per Dask task (default: from the first task's measured cost)",
    )
    sw.add_argument("--out", default=None, help="results directory (default: the spec's out)")
    sw.add_argument("--no-progress", action="store_true", help="no progress bar")
    sw.add_argument("--no-plots", action="store_true", help="do not draw the figures")
    sw.add_argument(
        "--retry-failed",
        action="store_true",
        help="run the stored tasks that have error rows again (their rows are replaced)",
    )

    ge = sub.add_parser("generate", help="a seeded scenario on a MovingAI map or a plain grid")
    ge.add_argument("map", help="a MovingAI .map file, or WxH for a plain grid (e.g. 12x8)")
    ge.add_argument("--out", "-o", required=True, help="scenario file to write (.toml)")
    ge.add_argument(
        "--zones", type=_int(1), default=2, help="number of zones b, c, ... (default 2)"
    )
    ge.add_argument(
        "--cells-per-zone", type=_int(1), default=3, help="cells of each zone (default 3)"
    )
    ge.add_argument(
        "--layout",
        choices=("cluster", "scatter"),
        default="cluster",
        help="cluster: a connected blob per zone (default); scatter: cells anywhere",
    )
    ge.add_argument(
        "--probability",
        default="uniform(0.3, 0.95)",
        help="zone cell probabilities: uniform(a, b) (default uniform(0.3, 0.95)), "
        "beta(a, b), fixed(p) or a number",
    )
    ge.add_argument(
        "--uncertain-obstacles",
        type=_int(0),
        default=0,
        help="free cells that are obstacles with a probability (default 0)",
    )
    ge.add_argument(
        "--obstacle-probability",
        default="uniform(0.05, 0.6)",
        help="their obstacle probabilities, as --probability (default uniform(0.05, 0.6))",
    )
    ge.add_argument(
        "--goal",
        default="all",
        help="all | any | all-but-last | sequence | until | reach-avoid | a formula (default all)",
    )
    ge.add_argument(
        "--kind", choices=("boolean", "ltl"), default="boolean", help="how a formula --goal is read"
    )
    ge.add_argument("--robots", type=_int(1), default=2, help="team size (default 2)")
    ge.add_argument(
        "--starts",
        choices=("random", "corner"),
        default="random",
        help="random free cells (default) or the nearest to the bottom-left corner",
    )
    ge.add_argument(
        "--seed", type=_int(0), default=0, help="every random choice; the scenario's seed too"
    )
    ge.add_argument("--name", default=None, help="scenario name (default from map and options)")


def run(args: argparse.Namespace) -> int:
    return {"evaluate": cmd_evaluate, "sweep": cmd_sweep, "generate": cmd_generate}[args.command](
        args
    )


def cmd_evaluate(args: argparse.Namespace) -> int:
    from rmpp.evaluation.evaluate import evaluate_scenario, format_summary, write_table
    from rmpp.evaluation.plots import plot_evaluation
    from rmpp.scenario import load_scenario

    loops = args.loops
    scenario = _with_sensor(load_scenario(args.scenario), args.detection, args.false_alarm)
    out = Path(args.out) if args.out else Path("out") / f"eval-{scenario.name}"
    print(
        f"rmpp evaluate: {scenario.name} ({_plural(scenario.n_robots, 'robot')}, "
        f"{scenario.mission.kind} '{scenario.mission.formula}'), "
        f"{_plural(args.worlds, 'world')}" + _sensor_words(scenario)
    )
    faults = None
    if args.fail_prob is not None or args.fail_robots is not None:
        from rmpp.evaluation.faults import FaultModel

        faults = FaultModel(fail_prob=args.fail_prob or 0.0, robots=args.fail_robots)
        print(f"  faults: {faults.describe()} (the same stops with recovery on and off)")
    ev = evaluate_scenario(
        scenario, args.worlds, seed=args.seed, loops=loops, mode=args.mode, faults=faults
    )
    for line in format_summary(ev):
        print(line)
    table = write_table(ev.rows, out / "worlds.csv")
    plot_evaluation(ev.rows, out / "evaluation.png", title=scenario.name)
    print(f"  table  {table}")
    print(f"  figure {out / 'evaluation.png'}")
    return 0


def _sensor_words(scenario) -> str:
    s = scenario.sensor
    if s is None or s.perfect:
        return ""
    z, o = s.zones, s.obstacles
    return (
        f"; sensor zones d={z.detection:g} f={z.false_alarm:g} range {z.range}, "
        f"obstacles d={o.detection:g} f={o.false_alarm:g} range {o.range}"
    )


def _with_sensor(scenario, detection: float | None, false_alarm: float | None):
    """``scenario`` with the sensor's d and/or f set for both kinds (validated as a file)."""
    if detection is None and false_alarm is None:
        return scenario
    from rmpp.scenario import scenario_from_dict, scenario_to_dict

    d = scenario_to_dict(scenario)
    sensor = d.get("sensor") or {"zones": {"range": 0}, "obstacles": {"range": 1}}
    for kind in ("zones", "obstacles"):
        if detection is not None:
            sensor[kind]["detection"] = detection
        if false_alarm is not None:
            sensor[kind]["false_alarm"] = false_alarm
    d["sensor"] = sensor
    return scenario_from_dict(d, source=f"{scenario.source} with --detection/--false-alarm")


def _missing_extra(serial: bool) -> list[str]:
    import importlib.util

    need = ["pyarrow"] + ([] if serial else ["distributed"])
    return [m for m in need if importlib.util.find_spec(m) is None]


def cmd_sweep(args: argparse.Namespace) -> int:
    from rmpp.evaluation.runner import run_sweep
    from rmpp.evaluation.spec import load_spec

    spec = load_spec(args.spec)
    missing = _missing_extra(args.serial)
    if missing:
        print(
            f"rmpp sweep: needs {', '.join(missing)} (the eval extra): "
            ".venv/bin/pip install -e '.[eval]'",
            file=sys.stderr,
        )
        return 2
    if not args.no_progress and importlib_missing("tqdm"):
        args.no_progress = True  # the bar is optional; the sweep is not
    result = run_sweep(
        spec,
        out=args.out,
        scheduler=args.scheduler,
        workers=args.workers,
        serial=args.serial,
        cluster=args.cluster,
        batch_size=args.batch_size,
        progress=not args.no_progress,
        plots=not args.no_plots,
        retry_failed=args.retry_failed,
        announce=lambda line: print(f"rmpp sweep: {spec.name}: {line}", flush=True),
    )
    for line in result.report():
        print(line)
    return 130 if result.interrupted else 0


def importlib_missing(name: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(name) is None


def cmd_generate(args: argparse.Namespace) -> int:
    import re

    from rmpp.evaluation.generator import GeneratorSpec, generate_toml
    from rmpp.scenario import load_scenario

    m = re.fullmatch(r"(\d+)x(\d+)", args.map)
    grid = dict(width=int(m.group(1)), height=int(m.group(2))) if m else dict(map=args.map)
    spec = GeneratorSpec(
        **grid,
        zones=args.zones,
        cells_per_zone=args.cells_per_zone,
        layout=args.layout,
        probability=args.probability,
        uncertain_obstacles=args.uncertain_obstacles,
        obstacle_probability=args.obstacle_probability,
        goal=args.goal,
        kind=args.kind,
        robots=args.robots,
        starts=args.starts,
        seed=args.seed,
        name=args.name,
    )
    path = generate_toml(spec, args.out)
    s = load_scenario(path)  # what we wrote must load: say so now, not at first use
    print(
        f"rmpp generate: {path} ({s.environment.width} x {s.environment.height}, "
        f"{_plural(s.environment.n_zones, 'zone')}, {_plural(s.n_robots, 'robot')}, "
        f"{s.mission.kind} '{s.mission.formula}')",
        file=sys.stdout,
    )
    return 0
