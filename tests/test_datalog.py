"""Run log: round trip through .npz, a CSV a spreadsheet opens, a JSON summary."""

from __future__ import annotations

import csv
import json

import numpy as np

from rmpp.datalog import RunLog, load_run


def _filled_log(n=3, steps=7, seed=0):
    rng = np.random.default_rng(seed)
    log = RunLog(n)
    for k in range(steps):
        log.record(
            t=0.033 * k,
            poses=rng.normal(size=(3, n)),
            commands=rng.normal(size=(2, n)),
            targets=rng.normal(size=(2, n)),
            cells=rng.integers(0, 9, size=(n, 2)),
            moving=rng.random(n) < 0.5,
            waiting=rng.random(n) < 0.3,
            stage=1 + k // 4,
        )
    log.event(0.1, "replan", reason="instant change", stage=1, paths=[[(0, 0), (1, 0)]])
    log.event(0.2, "wait", robot=np.int64(2), blocked_by=1)
    log.summary = {
        "mission": "F(b)",
        "makespan_s": np.float64(1.5),
        "seed": 3,
        "probabilities": [0.9, np.nan],
    }
    return log


def test_npz_round_trip_keeps_every_array_and_event(tmp_path):
    log = _filled_log()
    paths = log.save(tmp_path / "run")
    back = load_run(paths["npz"])
    a, b = log.arrays(), back.arrays()
    assert set(a) == set(b)
    for key in a:
        assert a[key].dtype == b[key].dtype
        np.testing.assert_array_equal(a[key], b[key])
    assert back.events == json.loads(json.dumps(log.events))
    assert back.events[1]["robot"] == 2
    assert back.summary["makespan_s"] == 1.5
    assert back.summary["probabilities"][1] is None  # NaN is not JSON: written as null


def test_csv_has_one_row_per_step_and_robot(tmp_path):
    log = _filled_log(n=2, steps=5)
    paths = log.save(tmp_path / "run")
    with open(paths["csv"], newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 * 5
    arr = log.arrays()
    for row in rows:
        k, i = int(row["step"]), int(row["robot"])
        assert float(row["x_m"]) == np.round(arr["poses"][k, 0, i], 5)
        assert float(row["omega_radps"]) == np.round(arr["commands"][k, 1, i], 5)
        assert int(row["cell_y"]) == arr["cells"][k, i, 1]
        assert int(row["waiting"]) == int(arr["waiting"][k, i])


def test_summary_json_is_standard_json(tmp_path):
    log = _filled_log()
    paths = log.save(tmp_path / "out" / "run")
    data = json.loads(paths["summary"].read_text())
    assert data["seed"] == 3 and data["mission"] == "F(b)"


def test_empty_log_saves_and_loads(tmp_path):
    log = RunLog(4)
    paths = log.save(tmp_path / "empty")
    back = load_run(paths["npz"])
    assert len(back) == 0 and back.arrays()["poses"].shape == (0, 3, 4)


def test_curve_error_is_logged_with_nan_for_robots_not_moving(tmp_path):
    log = RunLog(2)
    z = np.zeros((3, 2))
    log.record(
        0.0,
        z,
        z[:2],
        z[:2],
        [(0, 0), (1, 0)],
        [True, False],
        [False, True],
        1,
        curve_error=[0.012, np.nan],
    )
    paths = log.save(tmp_path / "e")
    back = load_run(paths["npz"]).arrays()["curve_error"]
    assert back[0, 0] == 0.012 and np.isnan(back[0, 1])
    with open(paths["csv"], newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows[0]["curve_error_m"] == "0.01200" and rows[1]["curve_error_m"] == ""
