"""Sweeps: spec checks, crash rows, resume after an interruption, Dask (local and external
scheduler with two worker processes), and the figures against the table."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

from rmpp.errors import ScenarioError  # noqa: E402
from rmpp.evaluation import plots  # noqa: E402
from rmpp.evaluation.runner import rows_dir, run_sweep  # noqa: E402
from rmpp.evaluation.spec import load_spec, spec_from_dict  # noqa: E402
from rmpp.evaluation.stats import binomial_interval  # noqa: E402
from rmpp.evaluation.store import ResultStore  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
THESIS_51 = ROOT / "experiments" / "thesis_5_1" / "scenario.toml"


def _spec(tmp_path, **over):
    d = {
        "name": "t",
        "out": str(tmp_path / "res"),
        "worlds": 4,
        "seeds": [0, 1],
        "scenarios": [{"path": str(THESIS_51)}],
        "generators": [
            {"name": "g", "width": 7, "height": 6, "zones": 2, "uncertain_obstacles": 3}
        ],
        "grid": {"robots": [2, 3], "tau": [0.5, 1.5]},  # tau = 1.5: a crashing configuration
    }
    d.update(over)
    return spec_from_dict(d)


def _key(rows):
    return sorted((r["run"], r["outcome"], r["success"], r["moves"]) for r in rows)


@pytest.mark.parametrize(
    "over,field",
    [
        ({"wrolds": 3}, "wrolds"),
        ({"loops": ["open", "half"]}, "loops"),
        ({"grid": {"robot": [2]}}, "grid.robot"),
        ({"seeds": [-1]}, "seeds"),
        ({"generators": [{"zones": 2, "seed": 3}]}, "generators[0].seed"),
        ({"scenarios": [], "generators": []}, "scenarios"),
    ],
)
def test_bad_specs_name_the_field(tmp_path, over, field):
    with pytest.raises(ScenarioError) as e:
        _spec(tmp_path, **over)
    assert e.value.field == field


def test_serial_sweep_rows_parameters_and_crash_rows(tmp_path):
    spec = _spec(tmp_path)
    res = run_sweep(spec, serial=True, progress=False, plots=False)
    rows = ResultStore(res.rows_dir).rows()
    assert res.tasks == 2 * 4 * 2 and res.ran == res.tasks
    assert len({r["run"] for r in rows}) == len(rows)  # one row per run
    bad = [r for r in rows if r["tau"] == 1.5 or r["outcome"] == "error"]
    good = [r for r in rows if r not in bad]
    # every crashing configuration is rows (one per loop) with its reason; nothing else failed
    assert all(r["outcome"] == "error" and "tau" in r["reason"] for r in bad)
    assert len(bad) == 2 * 2 * 2 * 2 and res.failed == 8
    assert len(good) == 8 * 4 * 2  # 8 tasks x 4 worlds x 2 loops
    for r in good:
        for k in (
            "n_robots",
            "tau",
            "tau_obs",
            "lambda_p",
            "lambda_obs",
            "lambda_b",
            "supervisor",
            "seed",
            "world",
            "loop",
            "predicted_success",
            "moves",
            "replans",
            "plan_time_s",
            "first_plan_time_s",
            "wall_s",
            "map",
        ):
            assert r[k] is not None, k
        assert r["n_robots"] in (2, 3) and r["outcome"] in ("success", "failure")
        assert r["success"] == (r["outcome"] == "success")
        assert (r["reason"] != "") or r["success"]
    # the team size really changed the scenario
    assert {r["n_robots"] for r in good if r["source"] == "thesis_5_1"} == {2, 3}


def test_interrupted_sweep_resumes_without_losing_or_repeating_a_row(tmp_path):
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text(
        f'name = "r"\nout = "res"\nworlds = 6\nseeds = 4\n'
        f'[[scenarios]]\npath = "{THESIS_51}"\n[grid]\nrobots = [2, 3]\n'
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "rmpp", "sweep", str(spec_file), "--serial", "--no-progress"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    store = ResultStore(rows_dir(tmp_path / "res"))
    deadline = time.monotonic() + 120
    while len(store.done()) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)  # the hardest interruption: no clean-up at all
    proc.wait(30)
    partial = store.done()
    assert 1 <= len(partial) < 8, "the sweep was not interrupted midway"
    res = run_sweep(load_spec(spec_file), serial=True, progress=False, plots=False)
    assert res.skipped == len(partial) and res.ran == 8 - len(partial)
    rows = store.rows()
    assert len(rows) == 8 * 6 * 2 and len({r["run"] for r in rows}) == len(rows)
    fresh = run_sweep(
        load_spec(spec_file), out=tmp_path / "fresh", serial=True, progress=False, plots=False
    )
    assert _key(rows) == _key(ResultStore(fresh.rows_dir).rows())


def test_local_cluster_gives_the_serial_rows(tmp_path):
    spec = _spec(tmp_path, grid={"robots": [2], "tau": [0.5, 1.5]}, seeds=[3])
    serial = run_sweep(spec, out=tmp_path / "serial", serial=True, progress=False, plots=False)
    dask = run_sweep(
        spec, out=tmp_path / "dask", workers=2, batch_size=1, progress=True, plots=False
    )
    assert "local Dask cluster of 2" in dask.where
    a, b = ResultStore(serial.rows_dir).rows(), ResultStore(dask.rows_dir).rows()
    assert _key(a) == _key(b)
    assert {r["worker"] for r in b}.isdisjoint({f"{socket.gethostname()}:{os.getpid()}"})


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_sweep_through_an_external_scheduler_and_two_worker_processes(tmp_path):
    dask_cli = Path(sys.executable).with_name("dask")
    if not dask_cli.exists():
        pytest.skip("the dask command is not installed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    common = dict(env=env, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs = [
        subprocess.Popen(
            [
                str(dask_cli),
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                str(port),
                "--no-dashboard",
            ],
            **common,
        )
    ]
    try:
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        str(dask_cli),
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--no-dashboard",
                        "--host",
                        "127.0.0.1",
                    ],
                    **common,
                )
            )
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:  # the scheduler takes a moment to listen
            try:
                with Client(address, timeout="5s") as c:
                    c.wait_for_workers(2, timeout=60)
                    worker_pids = set(c.run(os.getpid).values())
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        spec = _spec(tmp_path, grid={"robots": [2, 3]}, seeds=[0, 1])
        res = run_sweep(spec, scheduler=address, progress=False, plots=False)
        assert res.where == f"the Dask cluster at {address}" and res.ran == 8
        rows = ResultStore(res.rows_dir).rows()
        assert len(rows) == 8 * 4 * 2 and not [r for r in rows if r["outcome"] == "error"]
        pids = {int(r["worker"].rsplit(":", 1)[1]) for r in rows}
        assert pids <= worker_pids  # run by the worker processes, not here
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)


# ----------------------------------------------------------------------------- figures


def _rows(n=400, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        p = float(rng.uniform())
        for loop in ("open", "closed"):
            out.append(
                {
                    "kind": "mission",
                    "loop": loop,
                    "outcome": "success",
                    "world": i % 7,
                    "predicted_success": p,
                    "success": bool(rng.uniform() < p),
                    "map": f"m{i % 2}",
                    "n_robots": [2, 4, 8][i % 3],
                    "first_plan_time_s": 0.01 * [2, 4, 8][i % 3] * (1 + rng.uniform()),
                }
            )
    return out


def test_calibration_figure_matches_an_independent_binning(tmp_path):
    rows = _rows()
    drawn = plots.plot_calibration(rows, tmp_path / "c.png", bins=5)
    op = [r for r in rows if r["loop"] == "open"]
    p = np.array([r["predicted_success"] for r in op])
    s = np.array([r["success"] for r in op])
    idx = np.minimum((p * 5).astype(int), 4)
    for b, pred, obs, lo, n in zip(
        drawn["bin"], drawn["predicted"], drawn["observed"], drawn["low"], drawn["n"]
    ):
        m = idx == b
        assert n == m.sum() and pred == pytest.approx(p[m].mean())
        assert obs == pytest.approx(s[m].mean())
        assert lo == pytest.approx(binomial_interval(int(s[m].sum()), int(m.sum())).low)
    assert sum(drawn["n"]) == len(op) and (tmp_path / "c.png").stat().st_size > 0


def test_team_and_planning_time_figures_match_the_table(tmp_path):
    rows = _rows()
    team = plots.plot_success_vs_team(rows, tmp_path / "t.png")
    for (m, loop), v in team.items():
        for n, rate in zip(v["n_robots"], v["rate"]):
            sel = [
                r["success"]
                for r in rows
                if r["map"] == m and r["loop"] == loop and r["n_robots"] == n
            ]
            assert rate == pytest.approx(np.mean(sel))
    pt = plots.plot_planning_time(rows, tmp_path / "p.png")
    for m, v in pt.items():
        for n, med in zip(v["n_robots"], v["median_s"]):
            sel = [
                r["first_plan_time_s"]
                for r in rows
                if r["map"] == m and r["n_robots"] == n and r["loop"] == "open" and r["world"] == 0
            ]
            assert med == pytest.approx(np.median(sel))


def test_tracking_rows_and_figure(tmp_path):
    spec = spec_from_dict(
        {
            "name": "tr",
            "out": str(tmp_path / "res"),
            "seeds": [0],
            "tracking": {"tolerance_m": [0.05], "points_per_cell": [2, 3], "grid": [6, 4]},
        }
    )
    res = run_sweep(spec, serial=True, progress=False, plots=True)
    rows = ResultStore(res.rows_dir).rows()
    assert len(rows) == 2 and all(r["kind"] == "tracking" for r in rows)
    assert all(r["outcome"] != "error" for r in rows), [r["reason"] for r in rows]
    assert Counter(r["points_per_cell"] for r in rows) == {2: 1, 3: 1}
    assert all(0 < r["mean_error_m"] < r["max_error_m"] < 0.2 for r in rows)
    drawn = plots.plot_tracking(rows, tmp_path / "tr.png")
    for r in rows:
        j = drawn["points_per_cell"].index(r["points_per_cell"])
        assert drawn["mean_error_cm"][0, j] == pytest.approx(100 * r["mean_error_m"])
        assert drawn["mean_speed_cmps"][0, j] == pytest.approx(100 * r["mean_speed_mps"])
    assert res.figures["tracking"].exists()


# ----------------------------------------------------------------------------- the command's edges


def _rmpp(*args, cwd, **kw):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-m", "rmpp", *args],
        env=env,
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=120,
        **kw,
    )


def _small_spec_file(tmp_path, **extra) -> Path:
    lines = [
        'name = "edge"',
        'out = "res"',
        f"worlds = {extra.pop('worlds', 3)}",
        f"seeds = {extra.pop('seeds', 1)}",
        "[[scenarios]]",
        f'path = "{extra.pop("path", THESIS_51)}"',
    ]
    for k, v in extra.items():
        lines.append(f"{k} = {v}")
    p = tmp_path / "spec.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


@pytest.mark.parametrize("address", ["nobody", "foo", "http://127.0.0.1:8787"])
def test_a_bad_scheduler_is_one_line_status_2_and_leaves_nothing(tmp_path, address):
    if address == "nobody":  # a well-formed address where no scheduler listens
        address = f"tcp://127.0.0.1:{_free_port()}"
    spec = _small_spec_file(tmp_path)
    proc = _rmpp("sweep", str(spec), "--scheduler", address, "--no-progress", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rmpp sweep: --scheduler"), proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    assert not (tmp_path / "res").exists()  # no empty results folder left behind


@pytest.mark.parametrize(
    "address,expected",
    [
        ("tcp://10.0.0.5:8786", "tcp://10.0.0.5:8786"),
        ("head:8786", "tcp://head:8786"),
        ("tls://[::1]:8786/", "tls://[::1]:8786"),
    ],
)
def test_scheduler_addresses_dask_accepts_pass_the_check(address, expected):
    from rmpp.evaluation.runner import check_scheduler_address

    assert check_scheduler_address(address) == expected


def _readers_example() -> str:
    """The Python example of docs/evaluation.md's Results paragraph."""
    text = (ROOT / "docs" / "evaluation.md").read_text()
    blocks = text.split("```python\n")[1:]
    code = [b.split("```", 1)[0] for b in blocks if "read_parquet" in b]
    assert len(code) == 1, "docs/evaluation.md: one python block reads the results"
    return code[0]


def test_the_documented_readers_take_the_rows_and_only_the_rows(tmp_path, monkeypatch):
    pd = pytest.importorskip("pandas")
    spec = _spec(tmp_path, grid={"robots": [2]}, generators=[], seeds=[0, 1])
    res = run_sweep(spec, out=tmp_path / "out" / "sweep-team-size", serial=True, progress=False)
    assert res.figures and all(p.parent == tmp_path / "out" / "sweep-team-size" / "figures"
                               for p in res.figures.values())  # fmt: skip
    stored = ResultStore(res.rows_dir).rows()
    monkeypatch.chdir(tmp_path)  # the example's paths are relative to the project folder
    scope: dict = {}
    exec(compile(_readers_example(), "docs/evaluation.md", "exec"), scope)
    assert scope["table"].num_rows == len(stored) == 2 * 4 * 2  # seeds x worlds x loops
    df = scope["df"]
    assert isinstance(df, pd.DataFrame) and len(df) == len(stored)
    assert sorted(df["run"]) == sorted(r["run"] for r in stored)
    # the example's per-team rates are the table's
    rates = scope["rates"]
    for (loop, n), rate in rates.items():
        sel = [r["success"] for r in stored if r["loop"] == loop and r["n_robots"] == n]
        assert rate == pytest.approx(np.mean(sel))


@pytest.mark.parametrize(
    "over,field,value",
    [
        (
            {"scenarios": [{"path": "no/such/scenario.toml"}]},
            "scenarios[0].path",
            "no/such/scenario.toml",
        ),
        ({"generators": [{"name": "m", "map": "no/such.map"}]}, "generators[0].map", "no/such.map"),
    ],
)
def test_a_spec_naming_a_missing_file_is_refused_when_read(tmp_path, over, field, value):
    d = {"name": "t", "worlds": 2, **over}
    with pytest.raises(ScenarioError) as e:
        spec_from_dict(d, source=str(tmp_path / "spec.toml"), base_dir=tmp_path)
    assert (e.value.field, e.value.value) == (field, value)
    assert "spec.toml" in str(e.value) and "no such file" in str(e.value)


def test_failed_tasks_run_again_with_retry_failed(tmp_path, monkeypatch):
    import rmpp.evaluation.runner as runner
    from rmpp.evaluation.tasks import error_rows, run_task

    spec = _spec(tmp_path, grid={"robots": [2]}, generators=[], seeds=[0, 1, 2])
    broken = {spec.tasks()[1].task_id}  # this task crashes the first time (a lost worker, say)
    monkeypatch.setattr(
        runner,
        "run_task",
        lambda t: (
            error_rows(t, RuntimeError("worker lost")) if t.task_id in broken else run_task(t)
        ),
    )
    first = run_sweep(spec, serial=True, progress=False, plots=False)
    assert first.failed == 1 and first.stored_failed == 1
    broken.clear()  # the cause is fixed
    again = run_sweep(spec, serial=True, progress=False, plots=False)
    assert again.ran == 0 and again.stored_failed == 1  # stored errors are not rerun by default
    assert "1 with errors; --retry-failed runs them again" in again.report()[0]
    good_parts = {p: p.stat().st_mtime_ns for p in res_parts(first)}
    retry = run_sweep(spec, serial=True, progress=False, plots=False, retry_failed=True)
    assert (retry.retried, retry.ran, retry.stored_failed) == (1, 1, 0)
    line = retry.report()[0]
    assert "1 failed before and run again, 1 run now, 0 with errors)" in line, line
    rows = ResultStore(retry.rows_dir).rows()
    assert len(rows) == 3 * 4 * 2 and not [r for r in rows if r["outcome"] == "error"]
    assert len({r["run"] for r in rows}) == len(rows)
    # the tasks that had succeeded were not run again
    for p, mtime in good_parts.items():
        if p.exists() and spec.tasks()[1].task_id not in p.name:
            assert p.stat().st_mtime_ns == mtime


def res_parts(result):
    return sorted(result.rows_dir.glob("part-*.parquet"))


def test_terminal_ctrl_c_prints_only_the_resume_line(tmp_path):
    """SIGINT to the whole process group (a terminal's Ctrl-C): the workers get it too."""
    # tasks long enough that the signal lands mid-sweep on a quiet machine, not at its exit
    spec = _small_spec_file(tmp_path, worlds=200, seeds=6)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    proc = subprocess.Popen(
        # --batch-size: no probe, the first stored part comes from a worker, so the
        # cluster is up (Ctrl-C is ignored while it starts)
        [sys.executable, "-m", "rmpp", "sweep", str(spec), "--workers", "2", "--no-progress"]
        + ["--batch-size", "1"],
        env=env,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's job
        # a suite started in the background has SIGINT ignored: restore the terminal's default
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    rows = tmp_path / "res" / "rows"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if rows.is_dir() and list(rows.glob("part-*.parquet")):
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep ended before it could be interrupted"
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (out, err)
    assert err == "", err
    header, *lines = out.strip().splitlines()
    assert header.startswith("rmpp sweep: edge: cluster: 6 tasks in 6 batches of up to 1"), out
    assert len(lines) == 1, out
    assert lines[0].startswith("rmpp sweep: interrupted: run the same command again to resume")


@pytest.mark.parametrize(
    "args,says",
    [
        (["--loops", "opne"], "argument --loops: expected open, closed or open,closed, got 'opne'"),
        (["--worlds", "0"], "argument --worlds: must be >= 1, got 0"),
    ],
)
def test_evaluate_bad_options_are_one_usage_line(capsys, args, says):
    from rmpp.cli import main

    with pytest.raises(SystemExit) as e:
        main(["evaluate", str(THESIS_51), *args])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [f"rmpp evaluate: {says} (rmpp evaluate -h for help)"]


def test_success_vs_team_with_one_team_size_shows_points_the_loops_apart(tmp_path, monkeypatch):
    """One team size: no line can be drawn, so each loop's point must be visible and the
    two loops' markers must differ (a short dashed legend line looks solid)."""
    from matplotlib.colors import to_rgba

    kept = []
    save = plots._save
    monkeypatch.setattr(
        plots, "_save", lambda plt, fig, path: (kept.append(fig), save(plt, fig, path))[1]
    )
    rows = [dict(r, n_robots=4) for r in _rows(60)]
    drawn = plots.plot_success_vs_team(rows, tmp_path / "one.png")
    (ax,) = kept[0].axes
    data = {c.get_label(): c.lines[0] for c in ax.containers}
    for m in ("m0", "m1"):
        closed, open_ = data[f"{m}, closed loop"], data[f"{m}, open loop"]
        for line, loop in ((closed, "closed"), (open_, "open")):
            assert list(line.get_xdata()) == [4] and line.get_marker() not in ("", "None")
            assert line.get_ydata()[0] == pytest.approx(drawn[(m, loop)]["rate"][0])
        assert closed.get_marker() != open_.get_marker()
        assert to_rgba(closed.get_markerfacecolor()) != to_rgba(open_.get_markerfacecolor())
    assert "one team size" in ax.get_title()
