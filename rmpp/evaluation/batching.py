"""How a sweep's tasks are run: in this process alone, or shared with a local cluster.

A local Dask cluster costs seconds to start (worker processes importing Dask and
``rmpp``) and milliseconds to tenths of a second per Dask task (the scheduler runs
in the sweep's own process and competes with the workers for the cores).  A sweep
of a few small tasks never gets that back.  The tasks start at once in this
process (the *probe* is the first of them, timed while nothing else runs) and this
process keeps running tasks whatever is decided: a cluster only adds ``w - 1``
worker processes beside it, which take batches from the same queue once they
are up.  So the start-up no longer stops the work, and the policy, from the
measured cost of one task, is:

* predicted serial time ``W = n * c`` (``n`` tasks left, ``c`` s per task);
* predicted shared time ``S + (W - S) / (w * EFFICIENCY)`` when ``W > S`` (this
  process alone does ``S`` s of the work while the workers start, then ``w``
  processes share the rest), else ``W``; ``S`` the estimated start-up
  (:func:`startup_estimate_s`), ``w`` the processes that get work, at most the
  parallelism the machine gives at the moment (:func:`parallel_gain`: a machine
  shared with other jobs may give two processes no more CPU than one);
* the cluster is started only when its predicted time is at most ``MARGIN`` times
  the serial one, otherwise no cluster is started.  The margin is there because
  both predictions are rough: a wrong "serial" costs the parallel speed-up of a
  small sweep, a wrong "cluster" the workers' start-up CPU, and the promise is
  that the cluster is never much slower than serial.

Shared, the tasks left are taken largest first (:func:`largest_first`, by the
runner's estimate of each task's work, scaled by the seconds per unit measured
so far for its group of tasks, :class:`CostModel`), so that no large one starts
last; alone, they run in the spec's order.  The workers get batches of consecutive tasks (one
Dask task each) of at most about ``BATCH_TARGET_S`` seconds of work, smaller as
the queue empties (a batch is at most the tasks left over ``BATCHES_PER_WORKER``
times the processes), so that no process idles long while another finishes a
batch; this process takes the tasks one at a time.

Everything here is arithmetic on measured figures and estimates: the runner
(:mod:`rmpp.evaluation.runner`) measures, this module decides and words the
decision for the sweep's header.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

__all__ = [
    "BATCHES_PER_WORKER",
    "BATCH_TARGET_S",
    "CostModel",
    "EFFICIENCY",
    "MARGIN",
    "STARTUP_QUIET_S",
    "UNSEEN_FACTOR",
    "parallel_gain",
    "RunPlan",
    "batch_size",
    "cost_from_which_cluster_pays",
    "batches",
    "largest_first",
    "next_batch_size",
    "plan_run",
    "plural",
    "shared_time_s",
    "startup_estimate_s",
]

#: Start-up of a 2-worker local cluster on an idle 2-core machine (s): the
#: scheduler, the worker processes and their imports of Dask and ``rmpp``.
STARTUP_QUIET_S = 4.0
#: Extra start-up per worker beyond the first (s), on an idle machine.
STARTUP_PER_WORKER_S = 1.0
#: Fraction of ``w`` processes' speed-up that a sweep gets (the scheduler and the
#: storing of rows run in this process, beside its own tasks).
EFFICIENCY = 0.8
#: The cluster is chosen when it is predicted to take at most this share of the
#: serial time.
MARGIN = 0.8
#: Work per batch (s): enough that a Dask task's overhead (up to ~0.3 s each on a
#: loaded 2-core machine) is a small part of it, little enough that a killed
#: worker loses little and the progress bar moves.
BATCH_TARGET_S = 2.0
#: Batches per worker at least (when there are tasks enough), so that the last
#: batches finish at about the same time on every worker.
BATCHES_PER_WORKER = 3


def startup_estimate_s(workers: int, load: float | None = None, cores: int | None = None) -> float:
    """Estimated start-up of a local cluster of ``workers`` processes (s).

    The idle-machine figure scaled by how many runnable processes share each core
    (the 1-minute load average over the cores, at least 1): under load the workers'
    imports get the same share of a core as any other process, and so does the
    probe whose cost ``c`` this is compared with.
    """
    if load is None:
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
    if cores is None:
        cores = os.cpu_count() or 1
    crowd = max(1.0, load / max(1, cores))
    return (STARTUP_QUIET_S + STARTUP_PER_WORKER_S * max(0, workers - 2)) * crowd


def parallel_gain(alone: float, together: float, workers: int) -> float:
    """How many processes' worth of CPU a second process adds, in ``[1, workers]``.

    Parameters
    ----------
    alone : float
        CPU share (CPU s per wall s) of one busy process running alone (the probe).
    together : float
        Summed CPU share of that process and a second busy one, over the same
        kind of window.
    workers : int
        Upper bound (there is no more to gain than the workers).

    On idle cores the shares add up (``together / alone`` near 2); on a machine
    whose scheduler gives this job a fixed share the second process takes its CPU
    from the first (near 1).
    """
    if alone <= 0:
        return float(max(1, workers))  # nothing measured: assume the cores are there
    return min(float(max(1, workers)), max(1.0, together / alone))


def shared_time_s(work_s: float, startup_s: float, used: float) -> float:
    """Predicted wall time (s) of ``work_s`` s of serial work shared with a cluster.

    This process works alone while the workers start (``startup_s``), then ``used``
    processes share what is left at :data:`EFFICIENCY`; work that ends before the
    workers are up takes its own time.
    """
    if work_s <= startup_s:
        return work_s
    return startup_s + (work_s - startup_s) / (used * EFFICIENCY)


def cost_from_which_cluster_pays(
    n_tasks: int, workers: int, startup_s: float, parallelism: float | None = None
) -> float | None:
    """The task cost (s) above which :func:`plan_run` chooses the cluster, or None
    when no cost is enough (one task left, or too little parallelism).

    With ``a = 1 / (w EFFICIENCY)``, :func:`shared_time_s` is at most ``MARGIN W``
    exactly when ``W >= S (1 - a) / (MARGIN - a)`` (and ``MARGIN > a``), a
    threshold above ``S``.
    """
    gain = float(workers) if parallelism is None else parallelism
    used = max(1.0, min(float(workers), float(n_tasks), gain))
    a = 1.0 / (used * EFFICIENCY)  # serial seconds each second of shared work costs
    if n_tasks <= 0 or MARGIN - a <= 0:
        return None
    return startup_s * (1.0 - a) / (MARGIN - a) / n_tasks


def batch_size(n_tasks: int, task_s: float, workers: int) -> int:
    """Tasks per batch: about :data:`BATCH_TARGET_S` of work, enough batches to share.

    Parameters
    ----------
    n_tasks : int
        Tasks to run on the cluster.
    task_s : float
        Estimated cost of one task (s); 0 or less means unknown (one task a batch).
    workers : int
        Worker processes.
    """
    if n_tasks <= 0 or task_s <= 0:
        return 1
    by_work = max(1, math.floor(BATCH_TARGET_S / task_s))
    by_share = max(1, n_tasks // (BATCHES_PER_WORKER * max(1, workers)))
    return max(1, min(by_work, by_share))


def batches(n_tasks: int, size: int) -> list[range]:
    """Consecutive index ranges of at most ``size`` covering ``range(n_tasks)``."""
    if size < 1:
        raise ValueError(f"batch size must be >= 1, got {size}")
    return [range(i, min(i + size, n_tasks)) for i in range(0, n_tasks, size)]


def largest_first(estimates: list[float]) -> list[int]:
    """Indices of the tasks from the largest estimated work down, ties in their order.

    A queue shared by several processes ends when its last task does: a large
    task taken last leaves the others idle while it runs, so the large ones go
    first (the longest-processing-time rule) and the small ones fill in at the end.
    """
    return sorted(range(len(estimates)), key=lambda i: -estimates[i])


#: A group of tasks not measured yet is assumed this much costlier per unit of
#: estimate than the costliest group measured, so that it starts early (and gets
#: measured) rather than last.
UNSEEN_FACTOR = 1.5
#: A group's mean rate moving by more than this share reorders the queue.
REORDER_CHANGE = 0.2


class CostModel:
    """Seconds per unit of work estimate, learned per group of tasks as they finish.

    A work estimate (:func:`rmpp.evaluation.tasks.work_estimate`) ranks the tasks
    of one kind of scenario, but two generators of the same size can differ
    several times over in cost per unit (obstacles that make the closed loop
    replan).  The tasks of a group (the same source and grid point, any seed)
    share a rate; a group not measured yet gets :data:`UNSEEN_FACTOR` times the
    costliest measured rate.  Predictions order a shared queue largest first.
    """

    def __init__(self) -> None:
        self._sum: dict[str, float] = {}
        self._n: dict[str, int] = {}

    def rate(self, group: str) -> float | None:
        """Seconds per unit for ``group``; None before any measurement at all."""
        if group in self._n:
            return self._sum[group] / self._n[group]
        if not self._n:
            return None
        return UNSEEN_FACTOR * max(self._sum[g] / self._n[g] for g in self._n)

    def record(self, group: str, size: float, seconds: float) -> bool:
        """Add one finished task; True when the queue's order should be computed again
        (a group's first measurement, or its mean moving by :data:`REORDER_CHANGE`)."""
        if not size > 0 or not seconds >= 0:
            return False
        before = self._sum[group] / self._n[group] if group in self._n else None
        self._sum[group] = self._sum.get(group, 0.0) + seconds / size
        self._n[group] = self._n.get(group, 0) + 1
        after = self._sum[group] / self._n[group]
        return before is None or abs(after - before) > REORDER_CHANGE * max(before, 1e-12)

    def predict(self, group: str, size: float) -> float | None:
        """Predicted seconds of a task of ``size`` in ``group`` (None: nothing measured)."""
        r = self.rate(group)
        return None if r is None else r * size


def next_batch_size(left: int, cap: int, processes: int) -> int:
    """Tasks in the next batch a worker takes from a queue of ``left`` tasks.

    At most ``cap`` (:func:`batch_size`) and at most ``left`` over
    :data:`BATCHES_PER_WORKER` times the ``processes`` sharing the queue (rounded
    up): batches shrink as the queue empties, so the last ones end close together.
    """
    share = math.ceil(max(0, left) / (BATCHES_PER_WORKER * max(1, processes)))
    return max(1, min(cap, share))


@dataclass(frozen=True)
class RunPlan:
    """Where the remaining tasks of a sweep run, and why.

    Attributes
    ----------
    serial : bool
        True: in this process alone, one after the other.
    tasks : int
        Tasks this plan covers (after the probe, if there was one).
    workers : int
        Processes sharing the tasks, this one included (0 when serial).
    batch : int
        Largest batch of tasks a cluster worker takes (1 when serial).
    task_s : float
        Estimated cost of a task (s); 0 when not measured.
    startup_s : float
        Estimated cluster start-up (s); 0 when it did not matter.
    why : str
        The decision in words, for the sweep's header.
    """

    serial: bool
    tasks: int
    workers: int
    batch: int
    task_s: float
    startup_s: float
    why: str

    @property
    def n_batches(self) -> int:
        return 0 if self.serial else math.ceil(self.tasks / self.batch)


def plural(n: int, word: str, many: str | None = None) -> str:
    """``"1 batch"``, ``"3 batches"``: ``n`` and the word, plural ``many`` (default word + s)."""
    return f"{n} {word if n == 1 else (many or word + 's')}"


def _beside(workers: int) -> str:
    """``"this process and 1 worker"``: who shares the tasks with ``workers`` processes."""
    return f"this process and {plural(max(1, workers - 1), 'worker')}"


def plan_run(
    n_tasks: int,
    task_s: float,
    workers: int,
    startup_s: float,
    *,
    lower_bound: bool = False,
    force_cluster: bool = False,
    size: int | None = None,
    parallelism: float | None = None,
) -> RunPlan:
    """Serial or shared with a cluster (and the batches) for ``n_tasks`` tasks of ``task_s`` s.

    Parameters
    ----------
    n_tasks : int
        Tasks still to run (the probe excluded).
    task_s : float
        Measured cost of one task (s).
    workers : int
        Processes that would share the tasks: this one and ``workers - 1`` cluster
        workers (at least one).
    startup_s : float
        Estimated start-up of that cluster (s).
    lower_bound : bool
        ``task_s`` is a lower bound (the probe had not finished when the decision
        was due); the wording says "over".
    force_cluster : bool
        Start the cluster whatever the prediction (``rmpp sweep --cluster``).
    size : int, optional
        Largest batch instead of :func:`batch_size`'s.
    parallelism : float, optional
        Measured :func:`parallel_gain` (default: ``workers``, idle cores).
    """
    over = "over " if lower_bound else "~"
    work = n_tasks * task_s
    gain = float(workers) if parallelism is None else parallelism
    used = max(1.0, min(float(workers), float(n_tasks), gain))
    cluster_s = shared_time_s(work, startup_s, used)
    machine = "" if parallelism is None else f", {gain:.1f}x CPU for parallel processes"
    if n_tasks == 0:
        return RunPlan(True, 0, 0, 1, task_s, 0.0, "serial: no task left")
    if not force_cluster and cluster_s > MARGIN * work:
        why = (
            f"serial: {plural(n_tasks, 'task')} of {over}{task_s:.2g} s "
            f"(~{work:.0f} s of work) do not pay for sharing with a cluster "
            f"({_beside(workers)}, ~{startup_s:.0f} s to start{machine}: predicted "
            f"{cluster_s:.0f} s)"
        )
        return RunPlan(True, n_tasks, 0, 1, task_s, startup_s, why)
    k = size if size is not None else batch_size(n_tasks, task_s, workers)
    reason = (
        "--cluster"
        if force_cluster
        else f"~{startup_s:.0f} s to start{machine}: predicted {cluster_s:.0f} s against "
        f"{work:.0f} s"
    )
    why = (
        f"cluster: {plural(n_tasks, 'task')} of {over}{task_s:.2g} s shared by "
        f"{_beside(workers)}, worker batches of up to {k} ({reason})"
    )
    return RunPlan(False, n_tasks, workers, k, task_s, startup_s, why)
