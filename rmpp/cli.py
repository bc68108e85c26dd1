"""The ``rmpp`` command line: run a scenario on the simulated Robotarium, plan only, bundle.

``rmpp run SCENARIO [--out DIR] [--show] [--api v1|v2] [--seed N] [--mode async|sync] [--realtime]``
    Run the mission on ``rps_compat`` robots, headless by default, and write the
    video (mp4 with ffmpeg, else gif), the final PNG, the run log (``.npz``,
    ``.csv``), the JSON summary and the trace into ``DIR`` (default
    ``out/<scenario name>``).  ``--show`` opens a live window instead of
    recording; ``--realtime`` paces the simulation at the testbed's 0.033 s per
    step.  Exit status 0 when the mission holds and the end-of-script report has
    no errors, 1 otherwise.
``rmpp plan SCENARIO [--json]``
    Plan only: run the mission at cell level in synchronous rounds (no robots),
    print every plan's paths and probabilities, and check the executed mission
    with the independent trace checker; the last line says whether it holds and
    the kind of run (strict, positioned; docs/method.md section 7), and the exit
    status is 0 exactly when it holds (the runtime's verdict is the same check).
    ``--json`` prints one object instead: ``scenario``, ``holds``, ``run_kind``
    (``"strict"``, ``"positioned"`` or ``"failed"``, as the text's last line and
    ``rmpp run`` say), ``reason`` (the runtime's) and ``replans`` (every plan:
    the fields of :class:`rmpp.runtime.ReplanRecord`).
``rmpp bundle ...``
    The Robotarium upload packager (:mod:`submission`); ``rmpp bundle --help``.
``rmpp evaluate | sweep | generate ...``
    The evaluation layer (:mod:`rmpp.evaluation.cli`, ``docs/evaluation.md``).

Conventions: ``rmpp --version``; Ctrl-C ends any command with one line and exit
status 130 (``rmpp run`` removes the output folder it created if it is still
empty); a closed output pipe (``rmpp plan --json | head``) ends quietly (141);
bad input and impossible choices (``--out`` naming a file, ``--show`` without a
display, a scenario whose goal is ``true`` next to an experiment script: the
5.4 / 5.5 tracking scenarios, which belong to their scripts) are one line on stderr and status 2;
a run into a non-empty folder says that it overwrites; JSON output keeps 4
significant digits; a step still running after 5 s prints a progress line on
stderr every 10 s.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import NoReturn

from rmpp import __version__
from rmpp.errors import RmppError

__all__ = ["main", "build_parser"]

#: Robot limits per API generation: v2 samples its robots from a pool of 22
#: staging slots (robotarium_api.md B2); v1 accepts up to 50.  The testbed has 20.
MAX_ROBOTS = {"v1": 50, "v2": 22}
TESTBED_ROBOTS = 20
#: A step still running after this long gets a progress line, then one every
#: PROGRESS_EVERY_S (s; stderr, so ``--json`` output stays clean).
PROGRESS_AFTER_S = 5.0
PROGRESS_EVERY_S = 10.0
#: The exit status of a run stopped by Ctrl-C (128 + SIGINT, the shell convention).
EXIT_INTERRUPTED = 130


def plural(n: int, word: str, words: str | None = None) -> str:
    """``"1 robot"``, ``"2 robots"``: a count that agrees with its noun."""
    return f"{n} {word if n == 1 else (words or word + 's')}"


@contextmanager
def progress(what: str, status: Callable[[], str] | None = None):
    """While the body runs: after PROGRESS_AFTER_S, a line on stderr every PROGRESS_EVERY_S
    saying that ``what`` is still running, for how long, and ``status()`` if given."""
    done = threading.Event()
    t0 = time.perf_counter()

    def beat() -> None:
        wait = PROGRESS_AFTER_S
        while not done.wait(wait):
            extra = ""
            if status is not None:
                try:
                    extra = f"; {status()}"
                except Exception:  # noqa: BLE001 - a progress line never fails the step
                    extra = ""
            print(f"  ... {what}: {time.perf_counter() - t0:.0f} s{extra}", file=sys.stderr)
            sys.stderr.flush()
            wait = PROGRESS_EVERY_S

    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()


def _display_problem() -> str | None:
    """Why ``--show`` cannot open a window here, or None."""
    import matplotlib

    backend = matplotlib.get_backend().lower()
    if backend in ("agg", "pdf", "ps", "svg", "pgf", "cairo", "template") or "inline" in backend:
        return (
            f"--show needs an interactive matplotlib backend, but it is {backend!r} "
            "(MPLBACKEND?); run without --show to record a video instead"
        )
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return (
            "--show needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set; "
            "run without --show to record a video instead"
        )
    return None


def _script_scenario(scenario, source: str) -> str | None:
    """Why ``rmpp run`` / ``plan`` has nothing to do with this scenario, or None.

    A scenario whose goal is ``true`` next to an experiment script only places
    the robots for that script (thesis 5.4 / 5.5: the tracking sweeps live in the
    scripts).  A goal ``true`` elsewhere is an ordinary, trivially held mission.
    """
    if str(scenario.mission.formula).strip().lower() not in ("true", "1"):
        return None
    script = Path(source).resolve().parent / "experiment.py"
    if not script.is_file():
        return None
    return (
        f"scenario {scenario.name!r} has the goal 'true' (nothing to plan or drive); "
        f"it belongs to its experiment script: run `python {_shown_path(script)}`"
    )


def _shown_path(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _seed(text: str) -> int:
    """``--seed``: a non-negative integer (numpy's generators reject negative seeds)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


class _Parser(argparse.ArgumentParser):
    """argparse with the project's convention for bad options: one line, status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message} ({self.prog} -h for help)\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="rmpp",
        description="Probabilistic, specification-driven multi-robot missions on the "
        "Robotarium (and rps_compat, its local simulator).",
    )
    p.add_argument("--version", action="version", version=f"rmpp {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a scenario's mission on simulated robots")
    run.add_argument("scenario", help="scenario file (.toml or .json)")
    run.add_argument("--out", default=None, help="output directory (default out/<name>)")
    run.add_argument("--show", action="store_true", help="open a live window (no video)")
    run.add_argument(
        "--api",
        choices=("v1", "v2"),
        default=None,
        help="Robotarium API generation (default: the scenario's execution.api)",
    )
    run.add_argument("--seed", type=_seed, default=None, help="override the scenario's seed (>= 0)")
    run.add_argument(
        "--realtime",
        action="store_true",
        help="pace the simulation at 0.033 s per step, as on the testbed",
    )
    run.add_argument(
        "--skip-init",
        action="store_true",
        help="v2: skip the initialization drive from the chargers",
    )
    run.add_argument(
        "--faults",
        metavar="SPEC",
        help=(
            "simulator only: inject robot faults and testbed imperfections from the mission's "
            "start, e.g. 'testbed' or 'profile=testbed;seed=3;stop=3@12' (robot 3 stops at "
            "12 s); the syntax of RPS_COMPAT_FAULTS, docs/rps_compat.md"
        ),
    )
    run.add_argument(
        "--mode",
        choices=("async", "sync"),
        default=None,
        help="supervisor grants: asynchronous or synchronous rounds "
        "(default: the scenario's execution.supervisor)",
    )
    run.add_argument(
        "--video-every",
        type=_positive,
        default=8,
        help="capture every k-th control step in the video (default 8)",
    )
    run.add_argument("--no-video", action="store_true", help="do not write a video")

    plan = sub.add_parser("plan", help="plan only: print paths and probabilities")
    plan.add_argument("scenario", help="scenario file (.toml or .json)")
    plan.add_argument(
        "--json",
        action="store_true",
        help="print the verdict, the run kind and the plans as one JSON object",
    )

    sub.add_parser(
        "bundle", help="package an experiment for the Robotarium (rmpp bundle -h)", add_help=False
    )
    _add_evaluation_commands(sub)
    return p


def _add_evaluation_commands(sub) -> None:
    """``evaluate``, ``sweep``, ``generate``: their own module (optional dependencies)."""
    from rmpp.evaluation.cli import add_parsers

    add_parsers(sub)


def _make_robotarium(scenario, api: str, *, show: bool, realtime: bool, skip_init: bool):
    import rps_compat.robotarium as robotarium
    from rmpp.robotarium_setup import initial_conditions

    init = initial_conditions(scenario)
    n = scenario.n_robots
    if api == "v1":
        return robotarium.Robotarium(n, True, realtime, init)
    kwargs = dict(
        number_of_robots=n, show_figure=True, sim_in_real_time=realtime, initial_conditions=init
    )
    # Naming a v2-only keyword makes the simulator a v2 one whatever the default.
    kwargs["skip_initialization"] = bool(skip_init)
    # The experiments' own start: the drive in waves no robot is blocked in.
    from rmpp.staged_start import staged_start_class

    return staged_start_class(robotarium.Robotarium)(**kwargs)


class _RobotariumFailed(Exception):
    """The simulator could not be set up for this scenario (one line for the user)."""


def _check_team_size(scenario, api: str, source: str) -> None:
    """Reject teams the generation cannot create; warn beyond the testbed's 20."""
    from rmpp.errors import ScenarioError

    n, limit = scenario.n_robots, MAX_ROBOTS[api]
    if not 1 <= n <= limit:
        raise ScenarioError(
            f"{n} robots, but the {api} Robotarium takes 1 to {limit}",
            source=source,
            field="robots",
        )
    if n > TESTBED_ROBOTS:
        print(
            f"rmpp run: warning: {n} robots; the real testbed has {TESTBED_ROBOTS}",
            file=sys.stderr,
        )


def _constructor_failure(scenario, api: str, args: argparse.Namespace, exc: BaseException) -> str:
    """One line saying why ``Robotarium(...)`` failed, with the likely cause."""
    import numpy as np

    from rmpp.robotarium_setup import initial_conditions

    cause = f"{type(exc).__name__}: {exc}".splitlines()[0]
    if api == "v2" and not args.skip_init and isinstance(exc, RuntimeError):
        xy = initial_conditions(scenario)[:2]
        gaps = np.linalg.norm(xy[:, :, None] - xy[:, None, :], axis=0)
        gaps[np.diag_indices_from(gaps)] = np.inf
        closest = float(gaps.min()) if gaps.size > 1 else float("inf")
        return (
            "the v2 initialization drive could not bring the robots to their start cells: "
            f"start cells closer than ~0.3 m? (closest pair {closest:.2f} m apart; use a "
            f"coarser grid or start cells further apart, or --skip-init) [{cause}]"
        )
    return f"could not create the {api} Robotarium for this scenario [{cause}]"


def _output_dir(args: argparse.Namespace, scenario) -> tuple[Path, bool]:
    """The output directory and whether this run creates it; refuses a file."""
    out = Path(args.out) if args.out else Path("out") / scenario.name
    if out.exists() and not out.is_dir():
        raise _UsageError(f"--out {out}: is a file, not a directory")
    created = not out.exists()
    if not created and any(out.iterdir()):
        print(f"rmpp run: note: {out}/ is not empty; files of this run overwrite theirs")
    return out, created


def _report_seconds_note(r, *, drive: bool) -> str:
    """What the simulator's "approximately N real seconds" counts, beside our own times."""
    iters = int(getattr(r, "_iteration", getattr(r, "_iterations", 0)) or 0)
    step = float(getattr(r, "TIME_STEP", getattr(r, "time_step", 0.033)))
    drive_txt = ", the initialization drive included" if drive else ""
    return (
        f"  (that figure is the testbed's time for this script: {iters} iterations x "
        f"{step:.3f} s{drive_txt}; the makespan below is the mission's simulated time, "
        "the wall time this computer's)"
    )


class _UsageError(Exception):
    """A command-line choice that cannot work here (one line for the user)."""


def cmd_run(args: argparse.Namespace) -> int:
    if args.show:
        problem = _display_problem()
        if problem is not None:
            raise _UsageError(problem)
    else:
        import matplotlib

        matplotlib.use("Agg")
    from rmpp.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    problem = _script_scenario(scenario, args.scenario)
    if problem is not None:
        raise _UsageError(problem)
    out, created = _output_dir(args, scenario)
    try:
        return _run(args, scenario, out)
    except BaseException:
        # Ctrl-C, a start drive that fails, ...: nothing is written before the mission
        # ends, so leave no empty folder behind.
        if created and out.is_dir() and not any(out.iterdir()):
            out.rmdir()
        raise


def _run(args: argparse.Namespace, scenario, out: Path) -> int:
    from rmpp.errors import InfeasibleMission
    from rmpp.experiment import Experiment
    from rmpp.robotarium_mission import prepare_mission
    from rmpp.robotarium_setup import end_of_script_report
    from rps_compat import seed as seed_simulator

    if args.seed is not None:
        scenario = dataclasses.replace(scenario, seed=args.seed)
    seed_simulator(scenario.seed)
    api = args.api or scenario.execution.api
    _check_team_size(scenario, api, args.scenario)
    experiment = Experiment(
        name=scenario.name.replace(" ", "_"),
        scenario=scenario,
        out=out,
        realtime=args.realtime,
        skip_init=args.skip_init,
        video=not (args.show or args.no_video),
        video_every=args.video_every,
    )
    # Plan at t = 0 before the Robotarium exists: an infeasible mission fails
    # before the initialization drive moves any robot (exit 1, no report).
    try:
        prepared = prepare_mission(scenario, mode=args.mode)
    except InfeasibleMission as exc:
        print(
            f"rmpp run: {args.scenario}: the mission cannot start, no robot moved: {exc.reason}",
            file=sys.stderr,
        )
        return 1
    out.mkdir(parents=True, exist_ok=True)
    print(
        f"rmpp run: {scenario.name} ({plural(scenario.n_robots, 'robot')}, "
        f"{scenario.mission.kind} '{scenario.mission.formula}', API {api}) -> {out}/"
    )
    if args.faults:  # rps_compat attaches them when its constructor returns
        os.environ["RPS_COMPAT_FAULTS"] = args.faults
    try:
        r = _make_robotarium(
            scenario, api, show=args.show, realtime=args.realtime, skip_init=args.skip_init
        )
    except (RuntimeError, AssertionError, ValueError) as exc:
        raise _RobotariumFailed(_constructor_failure(scenario, api, args, exc)) from exc
    view = experiment.view(r)
    with progress("mission running"):
        # a discovery mission ([world]) senses its hidden world and is judged in it
        result = experiment.run(r, prepared, view)
    with progress("writing the figure, video and logs"):
        files = experiment.save(result, view)
    end_of_script_report(r)
    print(_report_seconds_note(r, drive=api == "v2" and not args.skip_init))
    s = result.summary
    kind = result.summary["run_kind"]
    verdict = f"satisfied ({kind} run)" if result.satisfied else "NOT satisfied"
    if f"({kind} run)" in result.reason:  # the runtime's reason already says it
        verdict = "satisfied" if result.satisfied else verdict
    print(f"mission {verdict}: {result.reason}")
    print(
        f"  {plural(len(s['stages']), 'stage')}, {plural(len(s['replans']), 'replan')}, "
        f"{plural(s['waits'], 'wait')}, {plural(s['cell_moves'], 'cell move')}"
    )
    mean = s["replan_latency_s"]["mean"]
    latency = "-" if mean is None else f"{mean:.2f} s"
    print(
        f"  makespan {result.makespan_s:.1f} s simulated, wall {result.wall_s:.1f} s, "
        f"replan latency mean {latency}"
    )
    if "discovery" in s:
        found = s["discovery"]
        print(
            f"  sensing: {plural(found['observations'], 'report')}, "
            f"{plural(found['posterior_changes'], 'posterior change')}, "
            f"{plural(found['replans_after_sensing'], 'replan')} on what was sensed; "
            f"goal holds in the hidden world: {found['goal_holds_in_world']}"
        )
    print(f"  report: {s['report']}")
    for f in s["failures"]:
        then = (
            f"replanned at {f['replanned_time_s']:.1f} s with "
            f"{plural(f['remaining_robots'], 'robot')}"
            if f["outcome"] == "replanned"
            else "the others could not complete the mission"
            if f["outcome"] == "infeasible"
            else f["outcome"] or "the mission ended first"
        )
        print(
            f"  failure: robot {f['robot']} at {f['time_s']:.1f} s ({f['detected_by']}: "
            f"{f['reason']}); {then}"
        )
    if s["injected_faults"] is not None:
        print(f"  injected (simulator): {_faults_line(s['injected_faults'])}")
    for key, path in sorted(files.items()):
        print(f"  {key:8s} {path}")
    report = s["report"]
    ok = result.satisfied and report["too_close"] == 0 and report["boundary"] == 0
    return 0 if ok else 1


def _faults_line(record: dict) -> str:
    """One line of what rps_compat.faults injected (its record), for the run's printout."""
    summary = record.get("summary")
    if isinstance(summary, str):
        return summary
    return json.dumps(record, default=str)[:300]


def cmd_plan(args: argparse.Namespace) -> int:
    from rmpp.executor import run_cells
    from rmpp.mission_check import verify_trace
    from rmpp.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    problem = _script_scenario(scenario, args.scenario)
    if problem is not None:
        raise _UsageError(problem)
    with progress(f"planning {scenario.name} ({plural(scenario.n_robots, 'robot')})"):
        trace = run_cells(scenario, mode="sync")
    # The runtime's own verdict is not enough (docs/method.md section 7): the executed
    # mission is checked by the independent checker as well.
    checks, check_error = verify_trace(scenario, trace)
    kind = checks["kind"] if check_error is None else "failed"
    holds = bool(trace.success) and kind != "failed"
    if args.json:
        from rmpp.datalog import round_floats

        out = {
            "scenario": scenario.name,
            "holds": holds,
            "run_kind": kind,  # the plan text line's "(strict run)", "run"'s report
            "reason": trace.reason,
            "replans": [dataclasses.asdict(r) for r in trace.replans],
        }
        raw = json.dumps(out, default=str)
        print(json.dumps(round_floats(json.loads(raw)), indent=2))
        return 0 if holds else 1
    print(
        f"{scenario.name}: {plural(scenario.n_robots, 'robot')}, {scenario.mission.kind} "
        f"'{scenario.mission.formula}'"
    )
    for st in trace.stages:
        stay = f", stay {st.stay}" if st.stay else ""
        print(f"  stage {st.stage}: goal {st.goal}{stay}")
    for rec in trace.replans:
        p = rec.success_probability
        q = rec.obstacle_free_probability
        ptxt = "-" if p is None else f"{p:.3f}"
        qtxt = "-" if q is None else f"{q:.3f}"
        print(
            f"plan at t={rec.time_s:.1f} s (stage {rec.stage}, {rec.reason}): {rec.status}, "
            f"P(success) = {ptxt}, P(obstacle-free) = {qtxt}, b = {rec.b}"
        )
        if rec.plan_reason and rec.status not in ("optimal", "feasible"):
            print(f"    {rec.plan_reason}")
        for i, path in enumerate(rec.paths or []):
            cells = " ".join(f"({x},{y})" for x, y in path)
            print(f"    robot {i}: {cells}")
    checked = ", ".join(f"{k} {'-' if v is None else v}" for k, v in checks.items() if k != "kind")
    verdict = f"mission holds ({kind} run)" if holds else "mission fails"
    makespan = "-" if trace.makespan_s is None else f"{trace.makespan_s:.1f} s"
    print(
        f"{verdict}: {trace.reason} (cell-level makespan {makespan}; "
        f"trace checker: {check_error or checked})"
    )
    if trace.success and not holds:
        print("    the runtime reported success but the independent trace check rejects it")
    return 0 if holds else 1


def cmd_bundle(argv: Sequence[str]) -> int:
    try:
        from submission.cli import main as bundle_main
    except ImportError as exc:  # the packager is a separate part of the project
        print(f"rmpp bundle: the submission packager is not available ({exc})", file=sys.stderr)
        return 2
    # Verification runs the whole bundle in a clean process: minutes, silently.
    with progress("packaging and verifying the bundle (a full run in a clean process)"):
        return int(bundle_main(list(argv), prog="rmpp bundle") or 0)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``rmpp`` and ``python -m rmpp``; returns the exit status.

    Ctrl-C ends any command with one line and status 130; a closed output pipe
    (``rmpp plan --json | head``) ends it quietly.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    command = argv[0] if argv and not argv[0].startswith("-") else "rmpp"
    try:
        status = _dispatch(argv)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return status
    except KeyboardInterrupt:
        print(f"rmpp {command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # The reader went away (``| head``): stop writing, say nothing.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as a tool killed by the signal reports


def console() -> int:
    """The ``rmpp`` program (console script and ``python -m rmpp``): :func:`main`, then
    Ctrl-C ignored while the interpreter shuts down.

    When :func:`main` returns, the command's work is done and its output written (a
    sweep's rows are stored, its report printed); what is left is joining the threads
    that Dask and ``concurrent.futures`` started.  A Ctrl-C landing there would print a
    ``KeyboardInterrupt`` traceback from ``threading._shutdown`` over a finished run,
    so from then on the signal is ignored and the status is the command's own.
    """
    status = main()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return status


def _dispatch(argv: list[str]) -> int:
    if argv and argv[0] == "bundle":
        return cmd_bundle(argv[1:])
    args = build_parser().parse_args(argv)
    try:
        if args.command == "run":
            return cmd_run(args)
        if args.command in ("evaluate", "sweep", "generate"):
            from rmpp.evaluation.cli import run as run_evaluation

            return run_evaluation(args)
        return cmd_plan(args)
    except (RmppError, _RobotariumFailed, _UsageError) as exc:
        print(f"rmpp {args.command}: {exc}", file=sys.stderr)
        return 2
