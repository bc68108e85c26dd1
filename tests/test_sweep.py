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
from rmpp.evaluation.runner import run_sweep  # noqa: E402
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
    rows = ResultStore(res.out).rows()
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
    store = ResultStore(tmp_path / "res")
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
    assert _key(rows) == _key(ResultStore(fresh.out).rows())


def test_local_cluster_gives_the_serial_rows(tmp_path):
    spec = _spec(tmp_path, grid={"robots": [2], "tau": [0.5, 1.5]}, seeds=[3])
    serial = run_sweep(spec, out=tmp_path / "serial", serial=True, progress=False, plots=False)
    dask = run_sweep(spec, out=tmp_path / "dask", workers=2, progress=True, plots=False)
    assert "local Dask cluster of 2" in dask.where
    a, b = ResultStore(serial.out).rows(), ResultStore(dask.out).rows()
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
        rows = ResultStore(res.out).rows()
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
    rows = ResultStore(res.out).rows()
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
