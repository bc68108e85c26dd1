"""Running a sweep: tasks on Dask (or in process), rows into the store, a progress bar.

* Default: an embedded ``distributed.LocalCluster`` (one single-threaded worker
  process per core, so a worker holds one run at a time), nothing to start.
* ``scheduler="tcp://host:port"``: the same sweep on an existing Dask cluster;
  its workers must be able to import ``rmpp`` (same code, same environment).
* ``serial=True``: no Dask, tasks one after the other in this process.

Results go to ``OUT/rows/`` (the Parquet dataset, one part per task) and
``OUT/figures/``, apart so that a Parquet reader given ``OUT/rows`` finds only rows.
Tasks already in the store are skipped (resume); ``retry_failed=True`` first
forgets the stored tasks that have error rows, so they run again.  Rows are stored as each task
finishes.  A task that raises on the worker (it should not: :func:`run_task`
turns crashes into rows) or whose worker dies is stored as error rows; the sweep
goes on.  The progress bar (tqdm) shows completed / failed / remaining and the ETA.
"""

from __future__ import annotations

import logging
import re
import signal
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from rmpp.errors import ClusterError
from rmpp.evaluation.spec import SweepSpec, Task
from rmpp.evaluation.store import ResultStore
from rmpp.evaluation.tasks import error_rows, run_task

if TYPE_CHECKING:
    from rmpp.evaluation.stats import Interval

__all__ = [
    "SweepResult",
    "run_sweep",
    "draw_figures",
    "calibration_by_task",
    "rows_dir",
    "check_scheduler_address",
    "CONNECT_TIMEOUT_S",
]

#: How long ``--scheduler`` waits for the scheduler to answer (s): a reachable one
#: answers in milliseconds; a wrong address should not keep the user waiting.
CONNECT_TIMEOUT_S = 5.0
#: Address schemes of Dask's comms that a sweep can name.
_SCHEMES = ("tcp", "tls", "ucx", "ws", "wss")


def rows_dir(out: str | Path) -> Path:
    """Where a sweep with results directory ``out`` stores its rows (a Parquet dataset)."""
    return Path(out) / "rows"


def check_scheduler_address(address: str) -> str:
    """``address`` as ``SCHEME://HOST:PORT`` (``HOST:PORT`` means tcp), or ClusterError."""
    m = re.fullmatch(r"(?:([A-Za-z][\w+.-]*)://)?(\[[^\]]+\]|[^:/\s]+):(\d+)/?", address.strip())
    if m is None:
        raise ClusterError(
            f"--scheduler {address!r}: expected a Dask scheduler address such as tcp://HOST:8786"
        )
    scheme = (m.group(1) or "tcp").lower()
    if scheme not in _SCHEMES:
        hint = " (a dashboard's web address, not the scheduler's)" if "http" in scheme else ""
        raise ClusterError(
            f"--scheduler {address!r}: {scheme}:// is not a Dask scheduler protocol{hint}; "
            "expected tcp://HOST:PORT (port 8786 by default)"
        )
    return f"{scheme}://{m.group(2)}:{m.group(3)}"


def _connect(address: str, timeout_s: float):
    """A Client of the scheduler at ``address``, or one ClusterError line."""
    from distributed import Client

    address = check_scheduler_address(address)
    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)  # its retries log tracebacks; our one line says it
    try:
        return Client(address, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError) as exc:
        raise ClusterError(
            f"--scheduler {address}: no Dask scheduler answered within {timeout_s:.0f} s "
            f"({type(exc).__name__}); is `dask scheduler` running there?"
        ) from None
    finally:
        quiet.setLevel(level)


@contextmanager
def _children_ignore_sigint():
    """Processes started inside inherit an ignored SIGINT.

    A terminal's Ctrl-C goes to the whole process group: without this every Dask
    worker process prints its own KeyboardInterrupt traceback while the sweep
    (which alone handles Ctrl-C) stops them.  Python leaves an inherited ignored
    SIGINT ignored.  Only in the main thread (signal handlers live there).
    """
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@dataclass
class SweepResult:
    spec: SweepSpec
    out: Path
    tasks: int
    skipped: int  # stored before this call
    ran: int
    failed: int  # tasks run now with at least one error row
    seconds: float  # from the first submission to the last stored result
    startup_s: float  # starting (or connecting to) the cluster
    where: str
    figures: dict[str, Path] = field(default_factory=dict)
    interrupted: bool = False
    stored_failed: int = 0  # tasks of this spec in the store with error rows, after the call
    retried: int = 0  # failed tasks forgotten by retry_failed before running

    @property
    def rows_dir(self) -> Path:
        """The Parquet dataset of the rows (``pyarrow.dataset.dataset(result.rows_dir)``)."""
        return rows_dir(self.out)

    def report(self) -> list[str]:
        from rmpp.evaluation.evaluate import loop_summary

        if self.interrupted:  # one line: what was stored stays, the rest runs next time
            stored = self.skipped + self.ran
            return [
                "rmpp sweep: interrupted: run the same command again to resume "
                f"({stored} of {self.tasks} tasks stored in {self.rows_dir}/)"
            ]
        rows = ResultStore(self.rows_dir).rows()
        with_errors = f"{self.stored_failed} with errors"
        if self.stored_failed:
            with_errors += "; --retry-failed runs them again"
        again = f", {self.retried} failed before and run again" if self.retried else ""
        lines = [
            f"rmpp sweep: {self.spec.name}: {self.tasks} tasks ({self.skipped} stored before"
            f"{again}, {self.ran} run now, {with_errors}) on {self.where}",
            f"  {len(rows)} rows in {self.rows_dir}/ (Parquet, one part per task); "
            f"{self.seconds:.1f} s for the tasks, {self.startup_s:.1f} s cluster start",
        ]
        missions = [r for r in rows if r["kind"] == "mission" and r["outcome"] != "error"]
        for loop in ("open", "closed"):
            if any(r["loop"] == loop for r in missions):
                s = loop_summary(missions, loop)
                lines.append(
                    f"  {loop:6s} loop: mean predicted P(success) {s.predicted:.3f}, "
                    f"observed {s.observed}"
                )
        per = calibration_by_task(missions)
        if per:
            inside = sum(ok for _, _, ok in per)
            lines.append(
                f"  open loop per configuration: prediction inside the 95% interval of the "
                f"observed rate in {inside}/{len(per)} configurations"
            )
        errors = [r for r in rows if r["outcome"] == "error"]
        for r in errors[:5]:
            lines.append(f"  error in {r['source']} {r['run']}: {r['reason']}")
        if len(errors) > 5:
            lines.append(f"  ... {len(errors) - 5} more error rows")
        for k, p in sorted(self.figures.items()):
            lines.append(f"  figure {k:14s} {p}")
        return lines


def calibration_by_task(rows: list[dict], level: float = 0.95) -> list[tuple[str, Interval, bool]]:
    """Per task (configuration x seed), open loop: (task id, observed interval, whether the
    prediction lies inside it).  The prediction is the same for every world of a task."""
    from collections import defaultdict

    from rmpp.evaluation.stats import binomial_interval

    groups: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        if r["kind"] == "mission" and r["loop"] == "open" and r["outcome"] != "error":
            groups[r["task_id"]].append(r)
    out = []
    for tid, rs in sorted(groups.items()):
        iv = binomial_interval(sum(bool(r["success"]) for r in rs), len(rs), level)
        out.append((tid, iv, iv.contains(float(rs[0]["predicted_success"]))))
    return out


def _warm() -> bool:
    """Import what tasks need once per worker, before timing starts."""
    import rmpp.evaluation.loops  # noqa: F401
    import rmpp.planner  # noqa: F401

    return True


class _Progress:
    def __init__(self, total: int, done: int, enabled: bool):
        self.failed = 0
        self.completed = done
        self.total = total
        self.enabled = enabled
        self.bar = None

    def start(self):
        """Show the bar (once the tasks are about to run, not while a cluster starts)."""
        if self.enabled and self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(
                total=self.total, initial=self.completed, unit="task", dynamic_ncols=True
            )
            self._post()

    def _post(self):
        if self.bar is not None:
            self.bar.set_postfix_str(
                f"completed {self.completed}, failed {self.failed}, "
                f"remaining {self.total - self.completed}"
            )

    def step(self, failed: bool):
        self.completed += 1
        self.failed += bool(failed)
        if self.bar is not None:
            self.bar.update(1)
            self._post()

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _store(store: ResultStore, task: Task, rows: list[dict], progress: _Progress) -> bool:
    store.write(task.task_id, rows)
    failed = any(r.get("outcome") == "error" for r in rows)
    progress.step(failed)
    return failed


def run_sweep(
    spec: SweepSpec,
    *,
    out: str | Path | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    serial: bool = False,
    progress: bool = True,
    plots: bool = True,
    max_tasks: int | None = None,
    retry_failed: bool = False,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
) -> SweepResult:
    """Run every task of ``spec`` not stored yet; see the module docstring.

    ``max_tasks`` runs at most that many of the remaining tasks (the others stay
    for a later call: resuming works the same way).  ``retry_failed`` runs the
    stored tasks with error rows again (their old rows are replaced).  A
    ``scheduler`` that is malformed or does not answer within
    ``connect_timeout_s`` raises :class:`rmpp.errors.ClusterError` before
    anything is written.
    """
    out = Path(out) if out is not None else spec.out
    store = ResultStore(rows_dir(out))
    every: dict[str, Task] = {}
    for t in spec.tasks():
        every.setdefault(t.task_id, t)
    if scheduler and not serial:
        check_scheduler_address(scheduler)  # a typo fails before anything else happens
    retried = 0
    if retry_failed:
        again = store.failed() & set(every)
        store.forget(again)
        retried = len(again)
    done = store.done()
    todo = [t for t in every.values() if t.task_id not in done]
    if max_tasks is not None:
        todo = todo[:max_tasks]
    bar = _Progress(len(every), len(done & set(every)), progress)
    failed = 0
    interrupted = False
    t_start = time.perf_counter()
    startup = 0.0
    where = "this process"
    client = cluster = None
    try:
        if serial:
            t0 = time.perf_counter()
            bar.start()
            for t in todo:
                failed += _store(store, t, run_task(t), bar)
        else:
            from distributed import Client, LocalCluster, as_completed

            if scheduler:
                client = _connect(scheduler, connect_timeout_s)
                where = f"the Dask cluster at {scheduler}"
            else:
                import dask

                n = workers or _cores()
                # the workers' statistical profiler samples every thread each 10 ms: about
                # 10 % of a run's CPU time here, for a profile nobody reads
                with (
                    dask.config.set({"distributed.worker.profile.enabled": False}),
                    _children_ignore_sigint(),
                ):
                    cluster = LocalCluster(
                        n_workers=n,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                        silence_logs=logging.ERROR,
                    )
                client = Client(cluster)
                where = f"a local Dask cluster of {n} worker process(es)"
            client.run(_warm)
            startup = time.perf_counter() - t_start
            t0 = time.perf_counter()
            bar.start()
            futures = {
                client.submit(run_task, t, key=f"rmpp-{t.task_id}", pure=False, retries=0): t
                for t in todo
            }
            for fut in as_completed(futures):
                t = futures[fut]
                try:
                    rows = fut.result()
                except Exception as exc:  # noqa: BLE001 - a lost worker, a pickling error...
                    rows = error_rows(t, exc)
                failed += _store(store, t, rows, bar)
                fut.release()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    seconds = time.perf_counter() - (t0 if "t0" in locals() else t_start)
    result = SweepResult(
        spec=spec,
        out=out,
        tasks=len(every),
        skipped=len(done & set(every)),
        ran=bar.completed - len(done & set(every)),
        failed=failed,
        seconds=seconds,
        startup_s=startup,
        where=where,
        interrupted=interrupted,
        stored_failed=len(store.failed() & set(every)),
        retried=retried,
    )
    if plots and not interrupted and store.done():
        result.figures = draw_figures(store.rows(), out / "figures")
    return result


def _cores() -> int:
    import os

    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 2)


def draw_figures(rows: list[dict], directory: Path) -> dict[str, Path]:
    """The figures the table has data for (calibration, team size, planning time, sensing,
    tracking)."""
    from rmpp.evaluation import plots

    directory = Path(directory)
    out: dict[str, Path] = {}
    missions = [r for r in rows if r["kind"] == "mission"]
    if any(r["loop"] == "open" for r in missions):
        out["calibration"] = directory / "calibration.png"
        plots.plot_calibration(missions, out["calibration"])
        out["success_vs_team"] = directory / "success_vs_team.png"
        plots.plot_success_vs_team(missions, out["success_vs_team"])
        out["planning_time"] = directory / "planning_time.png"
        plots.plot_planning_time(missions, out["planning_time"])
    if any(r["loop"] in ("faults", "faults-off") for r in missions):
        out["success_vs_failure_rate"] = directory / "success_vs_failure_rate.png"
        plots.plot_success_vs_failure_rate(missions, out["success_vs_failure_rate"])
    if any(r.get("detection") is not None for r in missions):
        out["success_vs_sensor"] = directory / "success_vs_sensor.png"
        plots.plot_success_vs_sensor(missions, out["success_vs_sensor"])
        out["posterior_reliability"] = directory / "posterior_reliability.png"
        plots.plot_posterior_reliability(missions, out["posterior_reliability"])
    if any(r["kind"] == "tracking" for r in rows):
        out["tracking"] = directory / "tracking.png"
        plots.plot_tracking(rows, out["tracking"])
    return out
