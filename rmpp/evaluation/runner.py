"""Running a sweep: tasks on Dask (or in process), rows into the store, a progress bar.

* Default: the tasks start here, the first one timed; from its cost
  :mod:`rmpp.evaluation.batching` decides whether they go on here alone (a sweep
  too small to pay for a cluster's start-up) or are shared with an embedded
  ``distributed.LocalCluster`` of one fewer single-threaded worker processes than
  the cores (a worker holds one run at a time), which take batches of tasks from
  the same queue once they are up while this process goes on.  The decision is
  the sweep's header line (``announce``) and a line of the report.
* ``batch_size`` given: no probe, every task in batches of that size on a local
  cluster of one worker per core.
* ``scheduler="tcp://host:port"``: the same sweep on an existing Dask cluster;
  its workers must be able to import ``rmpp`` (same code, same environment).
* ``serial=True``: no Dask, tasks one after the other in this process.

Results go to ``OUT/rows/`` (the Parquet dataset, one part per task) and
``OUT/figures/``, apart so that a Parquet reader given ``OUT/rows`` finds only rows.
Tasks already in the store are skipped (resume); ``retry_failed=True`` first
forgets the stored tasks that have error rows, so they run again.  Rows are stored as each task
finishes.  A task that raises on the worker (it should not: :func:`run_task`
turns crashes into rows) or whose worker dies is stored as error rows; the sweep
goes on; the tasks of a batch whose worker dies are run again one at a time, each
alone on the cluster, so only the task that kills its worker gets error rows.  The
progress bar (tqdm) shows completed / failed / remaining and the ETA.
"""

from __future__ import annotations

import dataclasses
import logging
import re
import signal
import threading
import time
import warnings
from collections import deque
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rmpp.errors import ClusterError
from rmpp.evaluation.batching import (
    BATCH_TARGET_S,
    CostModel,
    RunPlan,
    batches,
    cost_from_which_cluster_pays,
    largest_first,
    next_batch_size,
    parallel_gain,
    plan_run,
    plural,
    startup_estimate_s,
)
from rmpp.evaluation.spec import SweepSpec, Task
from rmpp.evaluation.store import ResultStore
from rmpp.evaluation.tasks import error_rows, run_task, work_estimate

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
    seconds: float  # from the first task (or submission) to the last stored result
    startup_s: float  # starting (or connecting to) the cluster
    where: str
    figures: dict[str, Path] = field(default_factory=dict)
    interrupted: bool = False
    stored_failed: int = 0  # tasks of this spec in the store with error rows, after the call
    retried: int = 0  # failed tasks forgotten by retry_failed before running
    plan: str = ""  # where the tasks ran and why (the header line)
    startup_overlapped: bool = False  # tasks ran here while the cluster started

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
        start = f"{self.startup_s:.1f} s cluster start"
        if self.startup_overlapped:
            start = f"the cluster up after {self.startup_s:.1f} s of them"
        lines = [
            f"rmpp sweep: {self.spec.name}: {self.tasks} tasks ({self.skipped} stored before"
            f"{again}, {self.ran} run now, {with_errors}) on {self.where}",
            f"  {len(rows)} rows in {self.rows_dir}/ (Parquet, one part per task); "
            f"{self.seconds:.1f} s for the tasks, {start}",
        ]
        if self.plan:
            lines.insert(1, f"  {self.plan}")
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
    out: list[tuple[str, Interval, bool]] = []
    for tid, rs in sorted(groups.items()):
        iv = binomial_interval(sum(bool(r["success"]) for r in rs), len(rs), level)
        out.append((tid, iv, iv.contains(float(rs[0]["predicted_success"]))))
    return out


#: What a task of each kind imports (the first task pays it; a worker pays it once).
_WARM_MODULES: dict[str, tuple[str, ...]] = {
    "mission": (
        "rmpp.evaluation.loops",
        "rmpp.evaluation.faults",
        "rmpp.planner",
        "rmpp.executor",
        "rmpp.mission_check",
        "rmpp.ltl.guard",  # LTL missions (robot_faults.toml)
        "rmpp.movingai",  # MovingAI maps (team_size.toml)
    ),
    "tracking": (
        "rps_compat",
        "rps_compat.robotarium",
        # the barrier certificates and controllers (with scipy) come in at the first
        # step: left to the first task, they made it cost 0.8-1.4 s against 0.3-0.6 s
        "rps_compat.utilities.barrier_certificates",
        "rps_compat.utilities.controllers",
        "rps_compat.utilities.misc",
        "rps_compat.utilities.transformations",
        "rmpp.boolean",
        "rmpp.metrics",
        "rmpp.robotarium_setup",
        "rmpp.tracking",
    ),
}


def _warm(kinds: tuple[str, ...] = ("mission",)) -> bool:
    """Import what tasks of these kinds need, once per process, before timing starts."""
    import importlib

    for kind in kinds:
        for name in _WARM_MODULES.get(kind, ()):
            importlib.import_module(name)
    return True


class _Progress:
    def __init__(self, total: int, done: int, enabled: bool):
        self.failed = 0
        self.completed = done
        self.total = total
        self.enabled = enabled
        self.bar: Any = None

    def start(self) -> None:
        """Show the bar (once the tasks are about to run, not while a cluster starts)."""
        if self.enabled and self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(
                total=self.total, initial=self.completed, unit="task", dynamic_ncols=True
            )
            self._post()

    def _post(self) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(
                f"completed {self.completed}, failed {self.failed}, "
                f"remaining {self.total - self.completed}"
            )

    def step(self, failed: bool) -> None:
        self.completed += 1
        self.failed += bool(failed)
        if self.bar is not None:
            self.bar.update(1)
            self._post()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class _Sink:
    """Stores a task's rows and counts it, from the main thread or the probe's."""

    def __init__(self, store: ResultStore, progress: _Progress):
        self.store = store
        self.progress = progress
        self.failed = 0
        self._lock = threading.Lock()

    def put(self, task: Task, rows: list[dict]) -> None:
        with self._lock:
            self.store.write(task.task_id, rows)
            failed = any(r.get("outcome") == "error" for r in rows)
            self.failed += failed
            self.progress.step(failed)


class _Runner:
    """Runs tasks in a thread of this process, in order, until none is left or it is
    told to stop (then it ends after the task in hand).  Its first task is the probe.

    A thread, so that the sweep's main thread can measure the machine and decide
    while the tasks already run: nothing waits for the decision, and whatever it
    says the runner goes on; cluster workers take batches from the front of the
    same queue (:meth:`take`) once they are up.
    """

    def __init__(self, tasks: list[Task], sink: _Sink):
        self.queue = deque(tasks)
        self.first = tasks[0] if tasks else None  # the probe: its cost is costs[0]
        self.sizes: dict[str, float] = {}  # work estimates, by task id (largest_first)
        self.model = CostModel()  # seconds per unit of estimate, by group of tasks
        self.finished: list[tuple[Task, float]] = []  # before largest_first: to learn from
        self._first_size = 0.0
        self.sink = sink
        self.done = threading.Event()
        self.costs: list[float] = []  # wall time of each finished task, s
        self._started = 0.0  # when the task in hand started
        self._stop = False
        # run once between the probe and the next task, with its cost (see _decide)
        self.after_probe: Callable[[float], None] | None = None
        self._lock = threading.RLock()  # take() reads predicted_s() under it
        self._thread = threading.Thread(target=self._run, name="rmpp-serial", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _next(self) -> Task | None:
        with self._lock:
            if self._stop or not self.queue:
                return None
            self._started = time.perf_counter()
            return self.queue.popleft()

    def _run(self) -> None:
        try:
            while (task := self._next()) is not None:
                rows = _run_task(task)
                self.costs.append(time.perf_counter() - self._started)
                self.record(task, self.costs[-1])
                self.sink.put(task, rows)
                if self.after_probe is not None:
                    hook, self.after_probe = self.after_probe, None
                    hook(self.costs[0])
        finally:
            self.done.set()

    def take(self, k: int, budget_s: float | None = None) -> list[Task]:
        """Up to ``k`` tasks from the front of the queue (for a cluster worker); with
        ``budget_s``, no more than their predicted seconds allow (at least one)."""
        with self._lock:
            out: list[Task] = []
            work = 0.0
            while self.queue and len(out) < k:
                more = self.predicted_s(self.queue[0])
                if out and budget_s is not None and more is not None and work + more > budget_s:
                    break
                out.append(self.queue.popleft())
                work += more or 0.0
            return out

    def predicted_s(self, task: Task) -> float | None:
        """A task's predicted seconds: its work estimate at its group's seconds per unit
        of estimate (:class:`CostModel`), or at the first finished task's before any
        group is measured (None before :meth:`largest_first`)."""
        size = self.sizes.get(task.task_id)
        if size is None:
            return None
        with self._lock:
            got = self.model.predict(_group(task), size)
        if got is not None:
            return got
        if not self.costs or self._first_size <= 0:
            return None
        return self.costs[0] * size / self._first_size

    def record(self, task: Task, seconds: float) -> None:
        """A finished task's seconds (here or on a worker): they teach the cost model,
        and a changed rate reorders the waiting tasks."""
        with self._lock:
            if not self.sizes:  # before largest_first: kept for it
                self.finished.append((task, seconds))
                return
            size = self.sizes.get(task.task_id, self._size_of_first(task))
            if self.model.record(_group(task), size, seconds):
                self._reorder()

    def _size_of_first(self, task: Task) -> float:
        return self._first_size if task is self.first else 0.0

    def _reorder(self) -> None:
        """The waiting tasks, largest predicted first (under the lock)."""
        now = list(self.queue)
        keys = []
        for t in now:
            size = self.sizes.get(t.task_id, 0.0)
            got = self.model.predict(_group(t), size)
            keys.append(size if got is None else got)
        self.queue = deque(now[i] for i in largest_first(keys))

    def largest_first(self, estimate: Callable[[Task], float]) -> None:
        """Reorder the tasks not started yet, the largest ``estimate`` first (ties in
        their order), scaled by the seconds per unit learnt from the tasks already
        finished: shared by several processes, a large task taken last would end the
        sweep alone."""
        with self._lock:
            waiting = list(self.queue)
            done = list(self.finished)
        # reads scenario files: outside the lock
        sizes = {t.task_id: estimate(t) for t in waiting}
        self._first_size = estimate(self.first) if self.first is not None else 0.0
        done_sizes = {t.task_id: estimate(t) for t, _ in done}
        with self._lock:
            self.sizes = sizes
            for t, sec in self.finished:  # one finished meanwhile is measured no more
                if t.task_id in done_sizes:
                    self.model.record(_group(t), done_sizes[t.task_id], sec)
            self.finished.clear()
            self._reorder()  # the runner may have taken some meanwhile

    def take_rest(self) -> list[Task]:
        """Stop after the task in hand; the tasks it has not started."""
        with self._lock:
            self._stop = True
            rest = list(self.queue)
            self.queue.clear()
        return rest

    def left(self) -> int:
        with self._lock:
            return len(self.queue)

    def cost(self) -> tuple[float, bool]:
        """(estimated cost of a task in s, whether it is only a lower bound)."""
        if self.costs:
            return sum(self.costs) / len(self.costs), False
        return time.perf_counter() - self._started, True

    def wait(self, timeout: float | None, until_first: bool = False) -> bool:
        """Wait up to ``timeout`` s (None: no limit) for the end of all tasks, or of the
        first one with ``until_first``; whether that happened."""
        # short waits, so that Ctrl-C reaches the main thread at once
        end = None if timeout is None else time.perf_counter() + timeout

        def reached() -> bool:
            return self.done.is_set() or (until_first and bool(self.costs))

        while not reached():
            left = 0.2 if end is None else min(0.2, end - time.perf_counter())
            if left <= 0:
                break
            self.done.wait(left)
        return reached()


#: A second busy process for :func:`_measure_parallelism`: it spins for argv[1] s
#: of wall time and prints its CPU time and wall time.
_SPIN = (
    "import sys, time\n"
    "d = float(sys.argv[1]); t = time.perf_counter(); c = time.process_time(); x = 0\n"
    "while time.perf_counter() - t < d: x += 1\n"
    "print(time.process_time() - c, time.perf_counter() - t)\n"
)
#: Length of each of the two measuring windows (s of wall time).
_WINDOW_S = 1.0


def _measure_parallelism(runner: _Runner, workers: int) -> float | None:
    """CPU gained by a second busy process while the runner's task keeps this one busy.

    Window 1: this process's CPU share (the runner's task) alone.  Window 2: this
    process's share plus that of a spinning child.  None when the tasks ended
    before the windows did (too small a sweep to need the figure).
    """
    import subprocess
    import sys

    c0, t0 = time.process_time(), time.perf_counter()
    if runner.wait(_WINDOW_S):
        return None
    alone = (time.process_time() - c0) / (time.perf_counter() - t0)
    c1, t1 = time.process_time(), time.perf_counter()
    child = subprocess.run(
        [sys.executable, "-c", _SPIN, str(_WINDOW_S)], capture_output=True, text=True
    )
    mine = (time.process_time() - c1) / (time.perf_counter() - t1)
    try:
        cpu, wall = (float(x) for x in child.stdout.split())
    except ValueError:  # the child did not report (killed, no interpreter): assume the cores
        return float(workers)
    if runner.done.is_set():
        return None
    return parallel_gain(alone, mine + cpu / max(wall, 1e-9), workers)


def _import_cluster_code() -> None:
    """Import Distributed (what starting a local cluster needs in this process)."""
    import distributed  # noqa: F401


#: Share of the workers' parallelism assumed before it is measured, for the import
#: after the probe: two free cores measure 1.8-2.05 (the bench's control), and a
#: loaded machine less, where the decision is serial anyway.
_FREE_CORES_SHARE = 0.9


def _prepare_if_it_may_pay(
    runner: _Runner, workers: int, startup_s: float, cluster_anyway: bool
) -> None:
    """Give the runner, for the gap after its probe, the import of Distributed when
    the sweep will have a cluster (``cluster_anyway``) or a probe of that cost leads
    to one on free cores (:data:`_FREE_CORES_SHARE` of the workers' parallelism).

    Why the runner: an import in the main thread while the runner's task holds the
    GIL gets it back only at each switch interval after every file it reads; that
    import took 1.9-2.3 s there, against 0.4 s with the interpreter to itself,
    and delayed the workers by as much.  After a probe too cheap for that, nothing
    is imported: most sweeps that stay serial pay nothing for it.
    """

    def hook(probe_s: float) -> None:
        likely = _FREE_CORES_SHARE * workers
        enough = cost_from_which_cluster_pays(runner.left(), workers, startup_s, likely)
        if cluster_anyway or (enough is not None and probe_s >= enough):
            try:
                _import_cluster_code()
            except Exception:  # noqa: BLE001 - the main thread's own import reports it;
                pass  # here it must not end the runner (and the serial sweep with it)

    runner.after_probe = hook


def _run_task(task: Task) -> list[dict]:
    """:func:`run_task` looked up at call time (the tests replace it)."""
    return run_task(task)


def _group(task: Task) -> str:
    """The tasks whose costs per unit of estimate go together: one source and grid point."""
    import json

    return json.dumps([task.kind, task.source, task.params], sort_keys=True, default=str)


def _run_batch(tasks: list[Task]) -> list[tuple[list[dict], float]]:
    """Several tasks on one worker, as one Dask task: each task's rows and seconds.

    :func:`run_task` turns every crash of a task into that task's error rows, so a
    failing task never spoils the rows of the others in its batch.
    """
    out = []
    for t in tasks:
        t0 = time.perf_counter()
        rows = run_task(t)
        out.append((rows, time.perf_counter() - t0))
    return out


def _feed_cluster(
    client: Any, queue: _Runner, sink: _Sink, cap: int, workers: int | None, sharing: bool
) -> None:
    """Run ``queue``'s tasks on the cluster's workers in batches, storing each batch's rows.

    ``sharing`` (the runner goes on in this process): the workers take batches of
    :func:`rmpp.evaluation.batching.next_batch_size` from the queue's front, no
    more than :data:`rmpp.evaluation.batching.BATCH_TARGET_S` of predicted work
    (:meth:`_Runner.predicted_s`; one task at least), at most two in flight per
    worker (one running, one waiting at the worker, so it never waits for a round
    trip), one when few tasks are left; the loop ends when the queue is empty and
    every batch is back.  Otherwise (the runner is not running) the whole queue
    goes in batches of ``cap`` at once, which an external cluster of any size
    shares out itself.

    A batch that does not come back (its worker died, it could not be sent) makes
    its tasks suspects: no new batch is sent until nothing is in flight, then each
    suspect runs alone on the cluster, one at a time, and only one that fails alone
    gets error rows.  A worker's death takes every task it held with it, the
    culprit's batch mates and whatever batch waited there, so a task is judged
    only when it was the only one on the cluster.
    """
    from distributed import as_completed

    pending = as_completed()
    futures: dict[Any, list[Task]] = {}
    suspects: deque[Task] = deque()
    alone: set[Any] = set()  # futures of a suspect run with nothing else on the cluster

    def submit(group: list[Task], key: str) -> Any:
        fut = client.submit(_run_batch, group, key=key, pure=False, retries=0)
        futures[fut] = group
        pending.add(fut)
        return fut

    def top_up() -> None:
        if suspects:
            if not futures:  # the cluster is empty: the next suspect on its own
                t = suspects.popleft()
                alone.add(submit([t], f"rmpp-{t.task_id}-alone"))
            return
        n = max(1, workers or 1)
        while True:
            left = queue.left()
            if sharing:
                depth = 2 if left > 2 * (n + 1) * cap else 1
                if len(futures) >= depth * n:
                    return
                group = queue.take(next_batch_size(left, cap, n + 1), BATCH_TARGET_S)
            else:
                group = queue.take(cap)
            if not group:
                return
            submit(group, f"rmpp-{group[0].task_id}-{len(group)}")

    top_up()
    for fut in pending:
        group = futures.pop(fut)
        try:
            results = fut.result()
        except Exception as exc:  # noqa: BLE001 - a lost worker, a pickling error...
            fut.release()
            if fut in alone:  # it failed with nothing beside it: its own failure
                alone.discard(fut)
                sink.put(group[0], error_rows(group[0], exc))
            else:
                suspects.extend(group)
            top_up()
            continue
        alone.discard(fut)
        for t, (rows, seconds) in zip(group, results):
            queue.record(t, seconds)
            sink.put(t, rows)
        fut.release()
        top_up()


def _decide(
    todo: list[Task], sink: _Sink, n_workers: int, force: bool, size: int | None
) -> tuple[RunPlan, _Runner | None, list[Task]]:
    """Start running ``todo`` here, measure, decide serial or cluster (see batching).

    Returns the plan, the runner (None with a given ``size``: no probe) and the
    tasks for the cluster alone: all of them with a given ``size``, none otherwise
    (the runner goes on, alone or beside the cluster's workers).
    """
    if size is not None:  # the batch size is given: no probe
        plan = RunPlan(False, len(todo), n_workers, size, 0.0, 0.0, "")
        why = (
            f"cluster: {plural(len(todo), 'task')} in "
            f"{plural(plan.n_batches, 'batch', 'batches')} of up to {size} "
            f"on {plural(n_workers, 'worker')} (batch size {size} given)"
        )
        return dataclasses.replace(plan, why=why), None, list(todo)
    t0 = time.perf_counter()
    _warm(tuple(sorted({t.kind for t in todo})))
    imports = time.perf_counter() - t0  # each worker will pay it too
    startup = startup_estimate_s(n_workers) + imports
    runner = _Runner(todo, sink)
    _prepare_if_it_may_pay(runner, n_workers, startup, force)
    runner.start()
    gain = None if force else _measure_parallelism(runner, n_workers)
    if not force and runner.done.is_set():
        plan = RunPlan(True, 0, 0, 1, runner.cost()[0], startup, "")
        why = (
            f"serial: {plural(len(todo), 'task')} of ~{runner.cost()[0]:.2g} s, done "
            f"before a cluster could have started (~{startup:.0f} s)"
        )
        return dataclasses.replace(plan, why=why), runner, []
    # no need to wait for the first task beyond the cost from which the cluster pays
    enough = (
        startup if force else cost_from_which_cluster_pays(runner.left(), n_workers, startup, gain)
    )
    if enough is not None:
        enough = max(0.0, enough - runner.cost()[0])
    runner.wait(enough, until_first=True)
    cost, bound = runner.cost()
    plan = plan_run(
        runner.left(),
        cost,
        n_workers,
        startup,
        lower_bound=bound,
        force_cluster=force,
        parallelism=gain,
    )
    return plan, runner, []


def run_sweep(
    spec: SweepSpec,
    *,
    out: str | Path | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    serial: bool = False,
    cluster: bool = False,
    batch_size: int | None = None,
    progress: bool = True,
    plots: bool = True,
    max_tasks: int | None = None,
    retry_failed: bool = False,
    connect_timeout_s: float = CONNECT_TIMEOUT_S,
    announce: Callable[[str], None] | None = None,
) -> SweepResult:
    """Run every task of ``spec`` not stored yet; see the module docstring.

    Without ``serial`` or ``scheduler``, the first task runs here and is timed,
    and :func:`rmpp.evaluation.batching.plan_run` decides whether the others
    run here too or on a local cluster, in batches of how many tasks
    (``cluster=True``: the cluster whatever the prediction; ``batch_size``:
    that many tasks a batch, no probe).  ``announce`` receives the decision's
    line (the sweep's header) as soon as it is taken.

    ``max_tasks`` runs at most that many of the remaining tasks (the others stay
    for a later call: resuming works the same way).  ``retry_failed`` runs the
    stored tasks with error rows again (their old rows are replaced).  A
    ``scheduler`` that is malformed or does not answer within
    ``connect_timeout_s`` raises :class:`rmpp.errors.ClusterError` before
    anything is written.
    """
    if batch_size is not None and batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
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
    sink = _Sink(store, bar)
    interrupted = False
    t_start = time.perf_counter()
    t0 = t_start
    startup = 0.0
    overlapped = False  # the tasks ran here while the cluster started
    where = "this process"
    header = ""
    client: Any = None
    local: Any = None
    probe: _Runner | None = None

    def say(line: str) -> None:
        nonlocal header
        header = line
        if announce is not None:
            announce(line)

    try:
        rest = todo
        use_cluster = not serial
        n = workers or _cores()
        if serial:
            say(f"serial: {plural(len(todo), 'task')} in this process (--serial)")
        elif scheduler is None:
            if batch_size is None and not todo:
                use_cluster = False
                say("serial: no task left")
            else:
                plan, probe, rest = _decide(todo, sink, n, cluster, batch_size)
                say(plan.why)
                use_cluster = not plan.serial
                size = plan.batch
        else:
            size = batch_size or 1
        if not use_cluster:
            bar.start()
            if probe is not None:  # the runner does them all, in its thread
                probe.wait(None)
            else:
                for t in rest:
                    sink.put(t, _run_task(t))
        else:
            from distributed import Client, LocalCluster

            sharing = probe is not None  # the runner goes on beside the workers
            n_dask = max(1, n - 1) if sharing else n
            if scheduler:
                client = _connect(scheduler, connect_timeout_s)
                where = f"the Dask cluster at {scheduler}"
                n_batches = len(batches(len(rest), size))
                say(
                    f"cluster: {plural(len(rest), 'task')} in "
                    f"{plural(n_batches, 'batch', 'batches')} of up to {size} on the "
                    f"Dask cluster at {scheduler}"
                )
            else:
                import dask

                if probe is not None:
                    probe.largest_first(work_estimate)
                    bar.start()  # tasks go on here while the workers start
                # the workers' statistical profiler samples every thread each 10 ms: about
                # 10 % of a run's CPU time here, for a profile nobody reads
                with (
                    dask.config.set({"distributed.worker.profile.enabled": False}),
                    _children_ignore_sigint(),
                    warnings.catch_warnings(),
                ):
                    # another Dask on this machine holds port 8787: the scheduler's http
                    # server takes another port, nobody needs to be told
                    warnings.filterwarnings("ignore", "Port .* is already in use", UserWarning)
                    local = LocalCluster(
                        n_workers=n_dask,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                        # CRITICAL, not ERROR: a worker whose heartbeat meets the
                        # scheduler already closed (a Ctrl-C, the end of a sweep) logs
                        # an ERROR traceback (dask/distributed#7105, a shutdown race).
                        # The sweep reports what matters itself: a task's failure is
                        # its error rows, a lost worker its tasks' KilledWorker rows
                        silence_logs=logging.CRITICAL,
                    )
                client = Client(local)
                where = f"a local Dask cluster of {n_dask} worker process(es)"
                if sharing:
                    where = f"this process and {where}"
            kinds = tuple(sorted({t.kind for t in todo}))
            client.run(_warm, kinds)
            startup = time.perf_counter() - t_start
            overlapped = sharing
            if not sharing:
                t0 = time.perf_counter()
            bar.start()
            queue = probe if probe is not None else _Runner(rest, sink)  # not started: a queue
            _feed_cluster(client, queue, sink, size, n_dask if scheduler is None else None, sharing)
            if probe is not None:
                probe.wait(None)  # the runner's last task
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if probe is not None:
            probe.take_rest()  # interrupted: it stops after the task in hand
        bar.close()
        if client is not None:
            client.close()
        if local is not None:
            local.close()
    seconds = time.perf_counter() - t0
    result = SweepResult(
        spec=spec,
        out=out,
        tasks=len(every),
        skipped=len(done & set(every)),
        ran=bar.completed - len(done & set(every)),
        failed=sink.failed,
        seconds=seconds,
        startup_s=startup,
        startup_overlapped=overlapped,
        where=where,
        interrupted=interrupted,
        stored_failed=len(store.failed() & set(every)),
        retried=retried,
        plan=header,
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
