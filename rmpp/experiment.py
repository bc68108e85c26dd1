"""The plumbing every experiment script shares: local options, output names, saving.

An experiment script (``experiments/<name>/experiment.py``) is a Robotarium
submission, and it should read like one: the script itself creates the
``Robotarium``, runs the mission and calls the end-of-script report.  What is
the same in every script lives here, once:

* :func:`start_experiment` parses the local-only options (``--out``, ``--fast``,
  ``--skip-init``, ``--video``, ``--help``; none is given on the testbed) and fixes
  the output names: every file is ``<out>/<name><suffix>``, with ``out`` by
  default the working directory in a bundle (where the Robotarium collects data
  files) and ``out/<name>/`` when the script runs from the repository checkout;
* :meth:`Experiment.robotarium_class`, :meth:`Experiment.robotarium_kwargs` and
  :meth:`Experiment.view`: the ``Robotarium`` with the staged start from the
  chargers (:mod:`rmpp.staged_start`), its keywords and the mission figure (with
  the video when asked);
* :meth:`Experiment.run` runs the mission on the ``Robotarium``; a discovery
  mission (a scenario with a hidden ``[world]``) senses it from the robots'
  measured poses (:mod:`rmpp.discovery`) and is satisfied only when its goal holds
  in that world;
* :meth:`Experiment.save` (missions) and :meth:`Experiment.save_tracking`
  (thesis 5.4 / 5.5) write the figure, the data and the JSON summary, print a
  one-line result and the ``rmpp mission verdict:`` line (docs/submission.md).

A typical script::

    scenario = load_scenario("scenario.toml", relative_to=__file__)
    experiment = start_experiment("thesis_5_2", scenario)

    Robotarium = experiment.robotarium_class(robotarium.Robotarium)
    r = Robotarium(**experiment.robotarium_kwargs())
    view = experiment.view(r)
    result = run_mission(r, scenario, view=view)

    experiment.save(result, view)
    r.debug()

The same :class:`Experiment` serves ``rmpp run`` (:mod:`rmpp.cli`), which builds
it from its own command line.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rmpp.datalog import save_summary
from rmpp.mission_result import MissionResult, save_result
from rmpp.mission_view import MissionView, make_view
from rmpp.robotarium_setup import report_counts, robotarium_kwargs

if TYPE_CHECKING:
    from rmpp.tracking import RobotariumLike

__all__ = [
    "Experiment",
    "start_experiment",
    "script_options",
    "default_out",
    "in_bundle",
    "VERDICT_PREFIX",
]

#: The line a run prints for the packager's verification (``submission.verify``).
VERDICT_PREFIX = "rmpp mission verdict:"


def in_bundle() -> bool:
    """Whether this run is a Robotarium bundle (``main.py``), not the repository checkout.

    The packager's importer gives every embedded module ``__bundled_from__`` (its
    path in the repository, :mod:`submission.bootstrap`); a module imported from
    the checkout has none.  The server only ever runs bundles.
    """
    return globals().get("__bundled_from__") is not None


def default_out(name: str) -> Path:
    """Where outputs go without ``--out``.

    A bundle (the server, and the packager's verification run) writes to the
    working directory, where the Robotarium collects data files; a script run
    from the checkout writes to ``out/<name>/`` under the working directory, so a
    local run never scatters files in the repository root.
    """
    return Path(".") if in_bundle() else Path("out") / name


def script_options(
    argv: Sequence[str] | None = None, *, name: str = "experiment"
) -> argparse.Namespace:
    """Options of experiment script ``name``; none are given on the Robotarium.

    ``--out DIR`` (default :func:`default_out`: the working directory in a
    bundle, ``out/<name>/`` from the checkout), ``--fast`` (``sim_in_real_time=False``),
    ``--skip-init`` (v2: skip the initialization drive; the server never does),
    ``--video`` (write an animated gif / mp4 of the figure; off by default because
    capturing frames costs control-loop time on the testbed), ``--trajectory
    arcs|spline`` (overrides the scenario's ``execution.trajectory``).  ``--help`` prints
    them and exits 0; an unknown option is an error (exit status 2), like any
    command line: a typo such as ``--fats`` must not run a real-time simulation.
    With no arguments (the server) the defaults apply.
    """
    p = argparse.ArgumentParser(
        description=f"Run experiment {name!r} on the local simulator (rps_compat). "
        "On the Robotarium the script runs with no arguments.",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help=f"output directory (default: out/{name}/ from the repository checkout; "
        "the working directory in a bundle, as on the Robotarium)",
    )
    p.add_argument(
        "--fast", action="store_true", help="no real-time pacing (sim_in_real_time=False)"
    )
    p.add_argument(
        "--skip-init",
        action="store_true",
        help="v2: skip the initialization drive from the chargers (the Robotarium never does)",
    )
    p.add_argument("--video", action="store_true", help="also write a video of the figure")
    p.add_argument(
        "--trajectory",
        choices=("arcs", "spline"),
        default=None,
        help="curves the robots drive: 'arcs' (lines and arcs) or 'spline' (curvature-"
        "continuous B-spline); default: the scenario's execution.trajectory",
    )
    args = p.parse_args(argv)
    if args.out is None:
        args.out = default_out(name)
    args.realtime = not args.fast
    return args


def _verdict_line(satisfied: bool) -> str:
    return f"{VERDICT_PREFIX} {'satisfied' if satisfied else 'not satisfied'}"


def _guarded(name: str, what: str, fn: Callable[[], Any], default: Any = None) -> Any:
    """``fn()``, or ``default`` after printing why it failed (to stderr).

    Saving runs after the robots have driven the mission and before the script's
    end-of-script report (``r.debug()``), which a testbed run must always reach:
    a failure to write one output is reported, never allowed to end the script.
    """
    try:
        return fn()
    except Exception as exc:  # noqa: BLE001 - reported, and the script goes on
        print(f"{name}: could not {what}: {type(exc).__name__}: {exc}", file=sys.stderr)
        traceback.print_exc(limit=3, file=sys.stderr)
        return default


@dataclass
class Experiment:
    """One run of an experiment script: its name, scenario, options and outputs.

    Attributes
    ----------
    name:
        The stem of every output file (``<name>.npz``, ``<name>_summary.json``, ...).
    scenario:
        The scenario the script loaded (:class:`rmpp.scenario.Scenario`).
    out:
        The output directory (the working directory on the Robotarium).
    realtime:
        ``sim_in_real_time`` of the ``Robotarium`` (False with ``--fast``).
    skip_init:
        v2: skip the initialization drive (``--skip-init``; the testbed never does).
    video:
        Record the figure as a gif / mp4 (``--video``).
    video_every:
        Capture every ``video_every``-th control step.
    """

    name: str
    scenario: Any
    out: Path = Path(".")
    realtime: bool = True
    skip_init: bool = False
    video: bool = False
    video_every: int = 10

    def path(self, suffix: str) -> Path:
        """``<out>/<name><suffix>`` (e.g. ``suffix=".png"``)."""
        return self.out / f"{self.name}{suffix}"

    # -- before the run -----------------------------------------------------------------

    def prepare(self, scenario=None, *, mode: str | None = None):
        """Plan the mission at t = 0, before the script creates its ``Robotarium``.

        Returns the :class:`rmpp.robotarium_mission.PreparedMission` to pass to
        ``run_mission(..., prepared=...)``.  A mission that cannot start fails
        here, before the initialization drive moves any robot: the reason goes
        to stderr, the verdict line says "not satisfied", and the script exits
        with status 1 (no end-of-script report, so nothing says it will run).
        """
        from rmpp.errors import InfeasibleMission
        from rmpp.robotarium_mission import prepare_mission

        scenario = scenario or self.scenario
        try:
            return prepare_mission(scenario, mode=mode)
        except InfeasibleMission as exc:
            where = getattr(scenario, "source", None) or "<dict>"
            print(
                f"{self.name}: {where}: the mission cannot start, no robot moved: {exc.reason}",
                file=sys.stderr,
            )
            print(_verdict_line(False))
            raise SystemExit(1) from None

    def robotarium_class(self, base: type) -> type:
        """``base`` (the script's ``Robotarium``) with the staged start from the chargers.

        v2: the initialization drive runs in waves no robot can be blocked in
        (:mod:`rmpp.staged_start`), so it reaches the start in every charger draw;
        v1 (no drive) and ``--skip-init`` are unchanged.
        """
        from rmpp.staged_start import staged_start_class

        return staged_start_class(base)

    def robotarium_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of the script's ``Robotarium(...)`` call."""
        return robotarium_kwargs(self.scenario, self)

    def view(self, robotarium: object) -> MissionView:
        """The mission figure on ``robotarium``'s axes, recording ``<name>.gif`` if asked."""
        video = self.out / self.name if self.video else None
        return make_view(robotarium, self.scenario, video=video, every=self.video_every)

    # -- the run ------------------------------------------------------------------------

    def run(self, robotarium: RobotariumLike, mission=None, view: MissionView | None = None):
        """Run the mission on ``robotarium`` (``run_mission(..., prepared=mission)``).

        A discovery mission (``scenario.world`` set) gets the virtual sensing of
        :mod:`rmpp.discovery` as its observer, every report in the run log, the
        summary's ``discovery`` counts, and its verdict judged in the hidden world
        too: satisfied only when the goal truly holds where the robots ended and no
        robot entered one of its obstacles.
        """
        from rmpp.datalog import RunLog
        from rmpp.discovery import virtual_sensing
        from rmpp.robotarium_mission import run_mission
        from rmpp.tracking import RobotariumSession

        session = RobotariumSession(robotarium)
        log = RunLog(session.n)
        sensing = virtual_sensing(self.scenario, session, log=log, view=view)
        result = run_mission(
            session, self.scenario, view=view, prepared=mission, observer=sensing, log=log
        )
        if sensing is not None:
            sensing.judge(result)
        return result

    # -- after the run ------------------------------------------------------------------

    def save(
        self, results: MissionResult | Sequence[MissionResult], view: MissionView | None = None
    ) -> dict[str, Path]:
        """Write a mission's outputs, print its result line and verdict.

        One result writes ``<name>.npz``, ``.csv``, ``_summary.json``,
        ``_trace.json`` and ``.png`` (the figure, from ``view``).  Several results
        (missions run one after the other on the same robots, thesis 5.1) write
        those of mission ``k`` as ``<name>_goal<k>.*`` (from 1), and a
        ``<name>_summary.json`` listing every mission's summary under ``goals``.

        A file that cannot be written is reported on stderr and left out; the
        verdict line is printed whatever happens, and nothing here raises once
        there is a result, so the script always reaches its end-of-script report.

        Returns
        -------
        dict
            The written files by kind (``"png"``, ``"npz"``, ``"summary"``, ...).
        """
        single = isinstance(results, MissionResult)
        runs = [results] if isinstance(results, MissionResult) else list(results)
        if not runs:
            raise ValueError(f"{self.name}: no mission result to save")
        files: dict[str, Path] = {}
        for k, result in enumerate(runs):
            stem = self.name if single else f"{self.name}_goal{k + 1}"
            s = result.summary
            stages = [st["observation"] for st in s.get("stages", [])]
            goal = "" if single else f" goal {s.get('mission', {}).get('formula')!r}"
            print(
                f"{self.name}{goal}: satisfied={result.satisfied} stages={stages} "
                f"waits={s.get('waits')} makespan={result.makespan_s:.1f} s"
            )
            written = _guarded(self.name, f"save {stem}", partial(self._save_one, result, stem), {})
            files.update(written if single else {f"{key}_{k + 1}": p for key, p in written.items()})
        if not single:
            summary = {
                "experiment": self.name,
                "satisfied": all(res.satisfied for res in runs),
                "goals": [res.summary for res in runs],
            }
            path = _guarded(
                self.name,
                "save the summary",
                lambda: save_summary(summary, self.path("_summary.json")),
            )
            if path is not None:
                files["summary"] = path
        if view is not None:
            files.update(
                _guarded(
                    self.name,
                    "save the figure / video",
                    lambda: view.close(
                        runs[-1].final_poses, self.path(".png"), runs[-1].makespan_s
                    ),
                    {},
                )
            )
        print(_verdict_line(all(res.satisfied for res in runs)))
        return files

    def save_figure(self, view: MissionView, suffix: str, result: MissionResult) -> Path | None:
        """Write the figure as it is now as ``<name><suffix>`` (e.g. ``"_goal1.png"``).

        For scripts that run several missions on one figure (thesis 5.1): the
        figure after each mission shows that mission's paths.  A failure is
        reported on stderr and returns None (the script goes on).
        """
        return _guarded(
            self.name,
            f"save the figure {suffix}",
            lambda: view.snapshot(self.path(suffix), result.final_poses, result.makespan_s),
        )

    def _save_one(self, result: MissionResult, stem: str) -> dict[str, Path]:
        self.out.mkdir(parents=True, exist_ok=True)
        return save_result(result, self.out, stem)

    def save_tracking(
        self, runs: Sequence, robotarium: object, *, title: str, varied: str, values: Sequence
    ) -> dict[str, Path]:
        """Write a tracking sweep's outputs (thesis 5.4 / 5.5), print each run and the verdict.

        Parameters
        ----------
        runs:
            The :class:`rmpp.metrics.TrackingRun` of each value, in order.
        robotarium:
            The ``Robotarium`` (its end-of-script report counts go into the summary).
        title:
            The figure's title.
        varied, values:
            What the sweep varied (e.g. ``"tolerances_m"``) and its values, one per run.

        Writes ``<name>.png`` (error and speed against time), ``<name>.npz``
        (``t_k``, ``error_k``, ``speed_k``, ``positions_k`` per run ``k``, the
        planned ``curve`` and ``varied``) and ``<name>_summary.json`` (each run's
        summary and verdict, the report counts, top-level ``satisfied``).
        """
        from rmpp.metrics import plot_tracking, tracking_summary

        if len(runs) != len(values):
            raise ValueError(f"{self.name}: {len(runs)} runs but {len(values)} {varied}")
        for run in runs:
            print(self.name, run.summary())
        files: dict[str, Path] = {}

        def write_data() -> None:
            self.out.mkdir(parents=True, exist_ok=True)
            npz = self.path(".npz")
            np.savez(
                npz,
                allow_pickle=False,  # numbers only; and no array can stand for the keyword
                **{varied: np.array(values)},
                **{f"t_{k}": run.t for k, run in enumerate(runs)},
                **{f"error_{k}": run.error for k, run in enumerate(runs)},
                **{f"speed_{k}": run.speed for k, run in enumerate(runs)},
                **{f"positions_{k}": run.positions for k, run in enumerate(runs)},
                curve=runs[0].curve,
            )
            files["npz"] = npz

        def plot() -> None:
            files["png"] = plot_tracking(runs, title, self.path(".png"))

        _guarded(self.name, "save the tracking data", write_data)
        _guarded(self.name, "plot the tracking figure", plot)
        summary = _guarded(
            self.name,
            "compute the tracking summary",
            lambda: tracking_summary(
                self.name,
                runs,
                seed=self.scenario.seed,
                points_per_cell=self.scenario.execution.points_per_cell,
                report=report_counts(robotarium),
            ),
        )
        if summary is None:
            print(_verdict_line(False))
            return files
        path = _guarded(
            self.name, "save the summary", lambda: save_summary(summary, self.path("_summary.json"))
        )
        if path is not None:
            files["summary"] = path
        print(f"{self.name}: {summary['reason']}")
        print(_verdict_line(summary["satisfied"]))
        return files


def start_experiment(name: str, scenario, argv: Sequence[str] | None = None) -> Experiment:
    """The :class:`Experiment` of a script run: its options parsed, its outputs named.

    Parameters
    ----------
    name:
        Stem of the output files (the experiment folder's name, by convention).
    scenario:
        The scenario the script loaded.
    argv:
        The options; default ``sys.argv[1:]`` (see
        :func:`script_options`: ``--help`` exits, an unknown one is an error,
        and on the Robotarium none is given).  ``--trajectory`` sets
        ``scenario.execution.trajectory`` on the ``scenario`` given (in place).
    """
    options = script_options(argv, name=name)
    if options.trajectory is not None:
        # In place, so the script's own ``scenario`` (which it passes on) sees it too.
        scenario.execution = dataclasses.replace(scenario.execution, trajectory=options.trajectory)
    return Experiment(
        name=name,
        scenario=scenario,
        out=options.out,
        realtime=options.realtime,
        skip_init=options.skip_init,
        video=options.video,
    )
