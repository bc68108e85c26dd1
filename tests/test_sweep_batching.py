"""Batched sweeps and the serial-or-cluster decision (rmpp.evaluation.batching).

The policy's arithmetic against an independent restatement of the rule; batched
cluster runs against serial runs (same rows, a crashing task is its own error rows,
a task that kills its worker takes only its own rows with it); an interrupted
batched run resumes without losing or repeating a row."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

from rmpp.evaluation import batching  # noqa: E402
from rmpp.evaluation.runner import rows_dir, run_sweep  # noqa: E402
from rmpp.evaluation.spec import SweepSpec, load_spec, spec_from_dict  # noqa: E402
from rmpp.evaluation.store import ResultStore  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
THESIS_51 = ROOT / "experiments" / "thesis_5_1" / "scenario.toml"


def _key(rows):
    return sorted((r["run"], r["outcome"], r["success"], r["moves"], r["reason"]) for r in rows)


def _spec(tmp_path, **over):
    d = {
        "name": "b",
        "out": str(tmp_path / "res"),
        "worlds": 3,
        "seeds": [0, 1],
        "scenarios": [{"path": str(THESIS_51)}],
        "grid": {"robots": [2, 3], "tau": [0.5, 1.5]},  # tau = 1.5: a crashing configuration
    }
    d.update(over)
    return spec_from_dict(d)


# ----------------------------------------------------------------------------- the policy


@settings(max_examples=300, deadline=None)
@given(
    n=st.integers(0, 500),
    c=st.floats(1e-4, 500.0),
    w=st.integers(1, 16),
    s=st.floats(0.0, 120.0),
    g=st.one_of(st.none(), st.floats(1.0, 16.0)),
)
def test_the_decision_is_the_documented_rule(n, c, w, s, g):
    plan = batching.plan_run(n, c, w, s, parallelism=g)
    if n == 0:
        assert plan.serial and plan.tasks == 0
        return
    serial_s = n * c
    # this process works alone for the start-up s, then min(w, n, g) processes share the rest
    used = max(1.0, min(w, n, w if g is None else g))
    alone = min(serial_s, s)
    cluster_s = alone + (serial_s - alone) / (used * batching.EFFICIENCY)
    assert plan.serial == (cluster_s > batching.MARGIN * serial_s)
    # the waiting bound of the runner: above it the cluster, below it serial
    bound = batching.cost_from_which_cluster_pays(n, w, s, g)
    if bound is None:
        assert plan.serial
    elif c > bound * (1 + 1e-9):
        assert not plan.serial
    elif c < bound * (1 - 1e-9):
        assert plan.serial
    assert plan.why.startswith("serial:" if plan.serial else "cluster:")
    assert f"{n} task" in plan.why
    if not plan.serial:
        assert plan.workers == w and f"batches of up to {plan.batch} " in plan.why
        assert f"this process and {max(1, w - 1)} worker" in plan.why


@given(st.lists(st.floats(0.0, 1e9, allow_nan=False), max_size=60))
def test_largest_first_is_a_stable_descending_order(estimates):
    order = batching.largest_first(estimates)
    assert sorted(order) == list(range(len(estimates)))
    for a, b in zip(order, order[1:]):
        assert estimates[a] > estimates[b] or (estimates[a] == estimates[b] and a < b)


def test_work_estimates_grow_with_runs_robots_and_cells(tmp_path):
    from rmpp.evaluation.tasks import work_estimate

    spec = load_spec(ROOT / "sweeps" / "calibration.toml")
    by = {}
    for t in spec.tasks():
        by.setdefault(t.label.split()[0], set()).add(work_estimate(t))
    # one estimate per generator: 200 worlds x 2 loops x robots x cells of its grid
    assert by == {
        "grid-10x8": {200 * 2 * 2 * 80.0},
        "room-32-32-4": {200 * 2 * 3 * 1024.0},
        "random-32-32-20": {200 * 2 * 3 * 1024.0},
    }
    one = spec.tasks()[0]
    assert work_estimate(dataclasses.replace(one, params={"robots": 4})) == 200 * 2 * 4 * 80.0
    # a scenario path: its robots and grid (thesis 5.1: 2 robots on 7 x 5)
    sc = _spec(tmp_path, grid={}, seeds=[0], worlds=5).tasks()[0]
    assert work_estimate(sc) == 5 * 2 * 2 * 35.0
    # a source that cannot be read counts its runs alone (its run reports the error)
    bad = dataclasses.replace(sc, source={"path": str(tmp_path / "missing.toml")})
    assert work_estimate(bad) == 5 * 2


def test_a_worker_batch_holds_at_most_the_target_of_predicted_work(tmp_path):
    from rmpp.evaluation.runner import _Progress, _Runner, _Sink

    spec = _spec(tmp_path, grid={"robots": [2]}, seeds=list(range(8)), worlds=1)
    tasks = spec.tasks()
    sink = _Sink(ResultStore(rows_dir(tmp_path / "res")), _Progress(8, 0, False))
    runner = _Runner(tasks, sink)  # not started: a queue whose first task is the probe
    probe = runner.take(1)[0]
    size = {t.task_id: (3.0 if t is tasks[1] else 1.0) for t in tasks}
    runner.largest_first(lambda t: size[t.task_id])
    assert runner.queue[0] is tasks[1]  # the largest first, then the others in order
    assert list(runner.queue)[1:] == tasks[2:] and probe is tasks[0]
    assert runner.predicted_s(tasks[2]) is None  # the probe has not finished
    assert len(runner.take(2, 0.1)) == 2  # so no budget holds yet
    runner.queue.extendleft([tasks[2], tasks[1]])
    runner.costs.append(0.5)  # the probe took 0.5 s for 1.0 unit of estimate
    assert runner.predicted_s(tasks[1]) == 1.5
    assert runner.take(8, 1.0) == [tasks[1]]  # 1.5 s: one task at least, whatever the budget
    assert runner.take(8, 1.9) == tasks[2:5]  # 3 x 0.5 s; a fourth would make 2.0 s
    assert runner.take(1, 2.0) == [tasks[5]]  # the size bound first
    assert runner.take(8, 2.0) == tasks[6:8]
    assert runner.take(8, 2.0) == []


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(st.sampled_from("abc"), st.floats(0.1, 100.0), st.floats(0.0, 50.0)),
        max_size=30,
    )
)
def test_the_cost_model_is_each_groups_mean_rate(finished):
    """Per group the mean of seconds / size; a group not seen yet gets UNSEEN_FACTOR times
    the costliest mean; record says "reorder" at a group's first figure and when its mean
    moves by more than REORDER_CHANGE; nothing measured: no prediction."""
    m = batching.CostModel()
    assert m.predict("a", 1.0) is None
    seen: dict[str, list[float]] = {}
    for g, size, sec in finished:
        before = sum(seen[g]) / len(seen[g]) if g in seen else None
        seen.setdefault(g, []).append(sec / size)
        after = sum(seen[g]) / len(seen[g])
        want = before is None or abs(after - before) > batching.REORDER_CHANGE * max(before, 1e-12)
        assert m.record(g, size, sec) == want
    means = {g: sum(v) / len(v) for g, v in seen.items()}
    for g in "abc":
        if g in means:
            assert m.rate(g) == pytest.approx(means[g])
            assert m.predict(g, 3.0) == pytest.approx(3.0 * means[g])
        elif means:
            assert m.rate(g) == pytest.approx(batching.UNSEEN_FACTOR * max(means.values()))
        else:
            assert m.rate(g) is None
    assert not m.record("a", 0.0, 1.0) and not m.record("a", 1.0, float("nan"))


def test_a_costly_group_measured_goes_first(tmp_path):
    """Two generators with the same work estimates: once a task of one proves costlier
    per unit, its waiting tasks move ahead of the other's; a group not measured yet goes
    ahead of the measured ones (it may be the costliest)."""
    from rmpp.evaluation.runner import _Progress, _Runner, _Sink

    g = {"zones": 1, "cells_per_zone": 2, "goal": "all", "robots": 1, "width": 5, "height": 5}
    spec = spec_from_dict(
        {
            "name": "g",
            "out": str(tmp_path / "res"),
            "worlds": 1,
            "seeds": [0, 1, 2],
            "generators": [{**g, "name": "cheap"}, {**g, "name": "dear"}, {**g, "name": "new"}],
        }
    )
    tasks = spec.tasks()  # cheap 0-2, dear 0-2, new 0-2: equal estimates
    sink = _Sink(ResultStore(rows_dir(tmp_path / "res")), _Progress(9, 0, False))
    runner = _Runner(tasks, sink)  # not started: a queue
    first = runner.take(1)[0]
    runner.record(first, 1.0)  # the probe (cheap seed 0): 1 s, kept for largest_first
    runner.largest_first(lambda t: 10.0)
    # cheap measured at 0.1 s / unit; dear and new unseen, so ahead of cheap, in order
    assert [t.label for t in runner.queue][:2] == [tasks[3].label, tasks[4].label]
    assert runner.predicted_s(tasks[1]) == pytest.approx(1.0)
    dear = runner.take(1)[0]
    runner.record(dear, 5.0)  # dear: 0.5 s / unit; new is unseen: 1.5 x 0.5
    order = [t.label.split()[0] for t in runner.queue]
    assert order == ["new"] * 3 + ["dear"] * 2 + ["cheap"] * 2
    assert runner.predicted_s(tasks[6]) == pytest.approx(10.0 * 0.75)


@settings(max_examples=300, deadline=None)
@given(n=st.integers(1, 500), cap=st.integers(1, 50), p=st.integers(2, 16))
def test_worker_batches_shrink_as_the_queue_empties_and_take_every_task(n, cap, p):
    left, sizes = n, []
    while left:
        k = batching.next_batch_size(left, cap, p)
        assert 1 <= k <= min(cap, left)
        # never more than a share of what is left, unless one task is all there is to take
        assert k == 1 or k <= -(-left // (batching.BATCHES_PER_WORKER * p))
        sizes.append(k)
        left -= k
    assert sum(sizes) == n and sizes == sorted(sizes, reverse=True)


@settings(max_examples=300, deadline=None)
@given(n=st.integers(1, 2000), c=st.floats(1e-4, 100.0), w=st.integers(1, 16))
def test_batches_cover_every_task_once_in_order_and_share_the_work(n, c, w):
    k = batching.batch_size(n, c, w)
    parts = batching.batches(n, k)
    assert [i for b in parts for i in b] == list(range(n))
    assert all(1 <= len(b) <= k for b in parts)
    # a batch holds at most the target work, unless one task alone is more
    assert k == 1 or k * c <= batching.BATCH_TARGET_S
    # enough batches that every worker gets several, when there are tasks enough
    if n >= batching.BATCHES_PER_WORKER * w:
        assert len(parts) >= batching.BATCHES_PER_WORKER * w
    # and no smaller than needed: one more task per batch would break a bound
    assert (k + 1) * c > batching.BATCH_TARGET_S or (k + 1) > n // (batching.BATCHES_PER_WORKER * w)


def test_parallel_gain_is_the_share_ratio_within_one_and_the_workers():
    assert batching.parallel_gain(0.5, 1.0, 2) == pytest.approx(2.0)  # two idle cores
    assert batching.parallel_gain(0.12, 0.13, 2) == pytest.approx(0.13 / 0.12)  # fixed share
    assert batching.parallel_gain(0.5, 0.4, 2) == 1.0  # noise below 1: no gain
    assert batching.parallel_gain(0.3, 1.5, 2) == 2.0  # never more than the workers
    assert batching.parallel_gain(0.0, 1.0, 3) == 3.0  # nothing measured


def test_a_machine_without_parallelism_never_gets_a_cluster():
    # a fixed share: two processes get what one gets; however long the tasks
    for n, c in ((10, 1.0), (1000, 60.0)):
        plan = batching.plan_run(n, c, 2, 4.0, parallelism=1.05)
        assert plan.serial and "1.1x CPU for parallel processes" in plan.why
    assert batching.cost_from_which_cluster_pays(1000, 2, 4.0, 1.05) is None


def test_startup_estimate_grows_with_load_and_workers():
    quiet = batching.startup_estimate_s(2, load=0.5, cores=2)
    assert quiet == batching.STARTUP_QUIET_S
    assert batching.startup_estimate_s(2, load=8.0, cores=2) == pytest.approx(4 * quiet)
    assert batching.startup_estimate_s(4, load=0.0, cores=2) > quiet


# ----------------------------------------------------------------------------- runs


def test_a_sweep_too_small_for_a_cluster_runs_here_and_says_why(tmp_path):
    spec = _spec(tmp_path, grid={"robots": [2]}, seeds=[0, 1], worlds=2)
    said: list[str] = []
    res = run_sweep(spec, workers=2, progress=False, plots=False, announce=said.append)
    assert res.where == "this process" and res.ran == 2
    assert len(said) == 1 and said[0].startswith("serial: "), said
    assert said[0] in "\n".join(res.report())
    rows = ResultStore(res.rows_dir).rows()
    assert {r["worker"].rsplit(":", 1)[1] for r in rows} == {str(os.getpid())}
    fresh = run_sweep(spec, out=tmp_path / "serial", serial=True, progress=False, plots=False)
    assert _key(rows) == _key(ResultStore(fresh.rows_dir).rows())


def test_batched_cluster_rows_are_the_serial_rows_and_crashes_stay_their_own(tmp_path):
    spec = _spec(tmp_path)
    serial = run_sweep(spec, out=tmp_path / "serial", serial=True, progress=False, plots=False)
    said: list[str] = []
    batched = run_sweep(
        spec,
        out=tmp_path / "batched",
        workers=2,
        batch_size=3,
        progress=False,
        plots=False,
        announce=said.append,
    )
    assert said == ["cluster: 8 tasks in 3 batches of up to 3 on 2 workers (batch size 3 given)"]
    a, b = ResultStore(serial.rows_dir).rows(), ResultStore(batched.rows_dir).rows()
    assert _key(a) == _key(b)
    assert batched.failed == serial.failed == 4  # the tau = 1.5 tasks, nothing else
    for r in b:
        # a crash is the crashing task's rows only, with its own reason, in any batch
        assert (r["outcome"] == "error") == (r["tau"] == 1.5)
        if r["outcome"] == "error":
            assert "tau" in r["reason"] and r["task_id"] in r["run"]
    assert {r["worker"] for r in b}.isdisjoint({r["worker"] for r in a})  # run by workers


def test_a_task_that_kills_its_worker_loses_only_its_own_rows(tmp_path, monkeypatch):
    dask = pytest.importorskip("dask")
    from worker_killer import DiesInWorker

    spec = _spec(tmp_path, grid={"robots": [2]}, seeds=[0, 1, 2, 3])
    tasks = spec.tasks()
    doomed = tasks[1].task_id
    tasks[1] = dataclasses.replace(tasks[1], params={**tasks[1].params, "boom": DiesInWorker()})
    monkeypatch.setattr(SweepSpec, "tasks", lambda self: list(tasks))
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):  # fail at once
        res = run_sweep(spec, workers=2, batch_size=2, progress=False, plots=False)
    rows = ResultStore(res.rows_dir).rows()
    assert res.ran == 4 and res.failed == 1
    bad = [r for r in rows if r["outcome"] == "error"]
    assert {r["task_id"] for r in bad} == {doomed} and len(bad) == 2  # one per loop
    assert all(r["reason"].startswith("KilledWorker") for r in bad)  # the worker died of it
    # its batch mate ran again on its own and gave its full rows
    good = [r for r in rows if r["task_id"] != doomed]
    assert len(good) == 3 * 3 * 2 and all(r["outcome"] != "error" for r in good)


def _hold_here_until_a_worker_takes_a_batch(monkeypatch, probe_id: str) -> None:
    """Tasks of this process after the probe wait (up to 120 s) until a cluster worker
    has taken a batch from the queue, so that however slowly the worker starts, both
    sides get tasks."""
    import threading

    from rmpp.evaluation import runner

    taken = threading.Event()
    take = runner._Runner.take

    def take_and_tell(self, k, budget_s=None):
        out = take(self, k, budget_s)
        taken.set()
        return out

    def here_after_the_worker_took_some(task):
        if task.task_id != probe_id:
            taken.wait(120)
        return runner.run_task(task)

    monkeypatch.setattr(runner._Runner, "take", take_and_tell)
    monkeypatch.setattr(runner, "_run_task", here_after_the_worker_took_some)


def test_a_worker_killed_while_sharing_loses_only_its_own_task(tmp_path, monkeypatch):
    """The default shared run: the worker dies on a task; its batch mates run again,
    this process goes on, and only the culprit gets error rows."""
    dask = pytest.importorskip("dask")
    from worker_killer import DiesInWorker

    from rmpp.evaluation import runner

    spec = _spec(tmp_path, grid={"robots": [2]}, seeds=list(range(6)), worlds=4)
    tasks = spec.tasks()
    doomed = tasks[3].task_id
    tasks[3] = dataclasses.replace(tasks[3], params={**tasks[3].params, "boom": DiesInWorker()})
    monkeypatch.setattr(SweepSpec, "tasks", lambda self: list(tasks))
    # largest first: task 1, which this process takes after the probe (in spec order or
    # not) and holds until a worker has taken a batch, then the doomed one, which the
    # worker's first batch starts with
    size = {tasks[1].task_id: 20.0, doomed: 10.0}
    monkeypatch.setattr(runner, "work_estimate", lambda t: size.get(t.task_id, 1.0))
    _hold_here_until_a_worker_takes_a_batch(monkeypatch, tasks[0].task_id)
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):  # fail at once
        res = run_sweep(spec, workers=2, cluster=True, progress=False, plots=False)
    assert res.where.startswith("this process and a local Dask cluster")
    rows = ResultStore(res.rows_dir).rows()
    assert res.ran == 6 and res.failed == 1
    bad = [r for r in rows if r["outcome"] == "error"]
    assert {r["task_id"] for r in bad} == {doomed} and len(bad) == 2  # one per loop
    assert all(r["reason"].startswith("KilledWorker") for r in bad)  # the worker died of it
    good = [r for r in rows if r["task_id"] != doomed]
    assert len(good) == 5 * 4 * 2 and all(r["outcome"] != "error" for r in good)


def test_an_interrupted_batched_sweep_resumes_without_losing_or_repeating_a_row(tmp_path):
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text(
        f'name = "r"\nout = "res"\nworlds = 6\nseeds = 6\n'
        f'[[scenarios]]\npath = "{THESIS_51}"\n[grid]\nrobots = [2, 3]\n'
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "rmpp", "sweep", str(spec_file), "--no-progress"]
    proc = subprocess.Popen(
        cmd + ["--workers", "2", "--batch-size", "2"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # its workers in its process group: killed with it
    )
    store = ResultStore(rows_dir(tmp_path / "res"))
    deadline = time.monotonic() + 180
    while len(store.done()) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # sweep and workers, no clean-up at all
    proc.wait(30)
    partial = store.done()
    assert 1 <= len(partial) < 12, "the sweep was not interrupted midway"
    # batches of 2 store their tasks together: the stored parts are whole batches or
    # the task a batch was rerun alone for, never half a task
    res = run_sweep(load_spec(spec_file), workers=2, batch_size=2, progress=False, plots=False)
    assert res.skipped == len(partial) and res.ran == 12 - len(partial)
    rows = store.rows()
    assert len(rows) == 12 * 6 * 2 and len({r["run"] for r in rows}) == len(rows)
    fresh = run_sweep(
        load_spec(spec_file), out=tmp_path / "fresh", serial=True, progress=False, plots=False
    )
    assert _key(rows) == _key(ResultStore(fresh.rows_dir).rows())


def test_the_batch_size_must_be_positive(tmp_path):
    with pytest.raises(ValueError, match="batch_size must be >= 1, got 0"):
        run_sweep(_spec(tmp_path), batch_size=0, progress=False, plots=False)
    assert not (tmp_path / "res").exists()
    with pytest.raises(ValueError, match="batch size must be >= 1, got 0"):
        batching.batches(3, 0)


def test_this_process_and_the_cluster_share_the_tasks(tmp_path, monkeypatch):
    """--cluster without a batch size: tasks start here and go on here while the
    worker starts, then the worker takes batches from the same queue; every task is
    stored once, with the serial rows."""
    spec = _spec(tmp_path, grid={"robots": [2, 3]}, seeds=[0, 1, 2], worlds=12)
    first = spec.tasks()[0]
    _hold_here_until_a_worker_takes_a_batch(monkeypatch, first.task_id)
    said: list[str] = []
    res = run_sweep(
        spec, workers=2, cluster=True, progress=False, plots=False, announce=said.append
    )
    assert len(said) == 1 and said[0].startswith("cluster: ") and "(--cluster)" in said[0]
    assert "shared by this process and 1 worker" in said[0]
    assert (
        res.ran == 6
        and res.where == "this process and a local Dask cluster of 1 worker process(es)"
    )
    assert res.startup_overlapped and "the cluster up after" in "\n".join(res.report())
    rows = ResultStore(res.rows_dir).rows()
    here = {r["task_id"] for r in rows if r["worker"].endswith(f":{os.getpid()}")}
    assert first.task_id in here and 1 <= len(here) < 6  # the others on the worker
    assert len({r["worker"] for r in rows}) == 2
    fresh = run_sweep(spec, out=tmp_path / "serial", serial=True, progress=False, plots=False)
    assert _key(rows) == _key(ResultStore(fresh.rows_dir).rows())


def test_the_measured_parallelism_is_within_one_and_the_workers(tmp_path):
    from rmpp.evaluation.runner import _measure_parallelism, _Progress, _Runner, _Sink

    spec = _spec(tmp_path, grid={"robots": [2]}, seeds=list(range(6)), worlds=40)
    sink = _Sink(ResultStore(rows_dir(tmp_path / "res")), _Progress(6, 0, False))
    runner = _Runner(spec.tasks(), sink)
    runner.start()
    gain = _measure_parallelism(runner, 2)
    runner.wait(None)
    assert gain is None or 1.0 <= gain <= 2.0
    assert len(sink.store.done()) == 6 and runner.costs and len(runner.costs) == 6


@pytest.mark.parametrize(
    ("probe_s", "anyway", "imported"),
    [(0.0, False, False), (1e6, False, True), (0.0, True, True)],
)
def test_the_runner_imports_the_cluster_code_after_its_probe_only_when_it_may_pay(
    tmp_path, monkeypatch, probe_s, anyway, imported
):
    """Between the probe and the next task, once: Distributed is imported when the
    probe's cost reaches the threshold of free cores' parallelism (or a cluster is
    forced), never for a probe too cheap for a cluster to pay there."""
    from rmpp.evaluation import runner as mod

    spec = _spec(tmp_path, grid={"robots": [2]}, seeds=list(range(4)), worlds=8)
    sink = mod._Sink(ResultStore(rows_dir(tmp_path / "res")), mod._Progress(4, 0, False))
    calls: list[int] = []  # tasks finished when the import ran
    monkeypatch.setattr(mod, "_run_task", lambda task: [])
    runner = mod._Runner(spec.tasks(), sink)
    monkeypatch.setattr(mod, "_import_cluster_code", lambda: calls.append(len(runner.costs)))
    monkeypatch.setattr(sink, "put", lambda task, rows: None)
    mod._prepare_if_it_may_pay(runner, 2, startup_s=1.0, cluster_anyway=anyway)
    hook = runner.after_probe
    runner.after_probe = lambda cost: hook(probe_s)  # the probe's cost, as if measured
    runner.start()
    runner.wait(None)
    assert len(runner.costs) == 4
    assert calls == ([1] if imported else [])
    threshold = mod.cost_from_which_cluster_pays(3, 2, 1.0, 2 * mod._FREE_CORES_SHARE)
    assert threshold is not None and 0.0 < threshold < 1e6


def test_a_failing_import_after_the_probe_does_not_stop_the_runner(tmp_path, monkeypatch):
    """The import is a preparation: if it fails, every task still runs here (the main
    thread's own import reports the failure when a cluster is chosen)."""
    from rmpp.evaluation import runner as mod

    def broken() -> None:
        raise RuntimeError("no distributed here")

    spec = _spec(tmp_path, grid={"robots": [2]}, seeds=list(range(3)), worlds=8)
    sink = mod._Sink(ResultStore(rows_dir(tmp_path / "res")), mod._Progress(3, 0, False))
    monkeypatch.setattr(mod, "_run_task", lambda task: [])
    monkeypatch.setattr(mod, "_import_cluster_code", broken)
    monkeypatch.setattr(sink, "put", lambda task, rows: None)
    runner = mod._Runner(spec.tasks(), sink)
    mod._prepare_if_it_may_pay(runner, 2, startup_s=1.0, cluster_anyway=True)
    runner.start()
    runner.wait(None)
    assert len(runner.costs) == 3 and runner.left() == 0


_FIRST_TASK_IMPORTS = """
import json, sys
from rmpp.evaluation.runner import _warm
from rmpp.evaluation.spec import load_spec
from rmpp.evaluation.tasks import run_task
task = load_spec(sys.argv[1]).tasks()[0]
_warm((task.kind,))
before = set(sys.modules)
run_task(task)
ours = ("rmpp", "rps_compat")
print(json.dumps(sorted(m for m in set(sys.modules) - before if m.split(".")[0] in ours)))
"""
_SHIPPED_SPECS = sorted((Path(__file__).resolve().parents[1] / "sweeps").glob("*.toml"))


@pytest.mark.parametrize("spec_path", _SHIPPED_SPECS, ids=lambda p: p.stem)
def test_the_warm_up_imports_what_the_first_task_of_a_shipped_spec_needs(spec_path):
    """The first task is the probe whose cost decides serial or cluster, and the
    imports are charged to the start-up (each worker pays them): a module of ours
    left to the first task would inflate the one and hide from the other.  In a
    fresh interpreter, for every spec in ``sweeps/``."""

    out = subprocess.run(
        [sys.executable, "-c", _FIRST_TASK_IMPORTS, str(spec_path)],
        capture_output=True,
        text=True,
        check=True,
    )
    assert json.loads(out.stdout.splitlines()[-1]) == []
