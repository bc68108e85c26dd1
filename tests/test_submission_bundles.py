"""Bundles of real experiments, each verified in a clean subprocess.

Every ``experiments/<name>/experiment.py`` is bundled and its verification run
must finish with a clean end-of-script report and (for missions) a satisfied
mission.  The verification run is the whole mission without real-time pacing;
the large mission is marked ``slow``.
"""

from __future__ import annotations

import ast
import hashlib
import json
from pathlib import Path

import pytest

from rmpp.errors import BundleError
from rmpp.scenario import load_scenario
from submission.packager import package
from submission.verify import records_verdict, verify_bundle

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).parent / "data" / "submission"
EXPERIMENTS = sorted(p.parent.name for p in (ROOT / "experiments").glob("*/experiment.py"))


def _bundle_imports(text: str) -> set[str]:
    tree = ast.parse(text, feature_version=(3, 10))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module)
    return out


def _check_written_bundle(res, out_dir: Path, scenario: Path | None) -> dict:
    manifest = json.loads((out_dir / "manifest.json").read_text())
    data = (out_dir / "main.py").read_bytes()
    assert manifest["bundle_sha256"] == hashlib.sha256(data).hexdigest()
    assert manifest["verified"] is True and res.verification.ok
    assert 0 < manifest["estimated_duration_s"]
    if scenario is not None:
        assert manifest["robots"] == load_scenario(scenario).n_robots
    imports = _bundle_imports(data.decode())
    assert not any(m == "rps_compat" or m.startswith("rps_compat.") for m in imports)
    assert any(m.startswith("rps.") for m in imports)
    return manifest


def _params():
    out = []
    for name in EXPERIMENTS:
        marks = [pytest.mark.slow] if "large" in name else []
        out.append(pytest.param(name, marks=marks, id=name))
    return out


#: The verification's charger draws (RPS_COMPAT_SEED=k: the run k, the extra draws k + 1,
#: ...), pinned so the test is reproducible. The server draws at random; the start cells
#: are checked over many draws by bench/bench_init_drive.py (docs/submission.md).
VERIFY_SEED = "1"


@pytest.mark.parametrize("name", _params())
def test_every_experiment_bundles_and_verifies(name, tmp_path, monkeypatch):
    monkeypatch.setenv("RPS_COMPAT_SEED", VERIFY_SEED)
    exp = ROOT / "experiments" / name / "experiment.py"
    # Every experiment records a verdict (the tracking runs of 5.4 / 5.5 too), so the
    # verification requires a satisfied one whatever the packager guesses.
    assert records_verdict(ast.parse(exp.read_text()), exp.read_text())
    # Extra charger draws only for the crowded 10-robot start (each costs a process and a
    # drive); every experiment's start is driven from 500 draws by bench/bench_init_drive.py.
    draws = 2 if name == "large_mission" else 0
    res = package(exp, out_dir=tmp_path, require_verdict=True, init_draws=draws)
    assert res.verification.satisfied is True
    assert [d.reached for d in res.verification.init_draws] == [True] * draws
    assert "rmpp mission verdict: satisfied" in res.verification.stdout
    manifest = _check_written_bundle(res, tmp_path, exp.with_name("scenario.toml"))
    # The run's data come back as files in the working directory.
    assert any(f.endswith((".npz", ".npy")) for f in manifest["data_files"])
    assert "rmpp.scenario" in manifest["rmpp_modules"]


@pytest.fixture(scope="module")
def tiny_bundles(tmp_path_factory):
    out = {}
    for api in ("v2", "v1"):
        d = tmp_path_factory.mktemp(f"tiny_{api}")
        out[api] = (package(DATA / "tiny" / "experiment.py", api=api, out_dir=d, init_draws=1), d)
    return out


@pytest.mark.parametrize("api", ["v2", "v1"])
def test_tiny_experiment_both_generations(api, tiny_bundles):
    res, out_dir = tiny_bundles[api]
    manifest = _check_written_bundle(res, out_dir, DATA / "tiny" / "scenario.toml")
    text = res.text
    if api == "v1":
        assert "r.call_at_scripts_end()" in text and "No errors in your simulation!" in (
            res.verification.stdout
        )
    else:
        assert "r.debug()" in text and "No errors or warnings" in res.verification.stdout
    assert manifest["data_files"] == ["tiny_data.npz"]
    # The embedded scenario pins the planner to scipy.optimize.milp.
    assert '"backend": "scipy"' in text


def test_v2_estimate_includes_the_initialization_drive(tiny_bundles):
    """Same mission: v2 adds the drive from the chargers (hundreds of 0.033 s steps)."""
    v1 = tiny_bundles["v1"][0].manifest.estimated_duration_s
    v2 = tiny_bundles["v2"][0].manifest.estimated_duration_s
    assert v2 > v1 + 3.0


def test_rmpp_bundle_command_delegates_here(tmp_path, capsys):
    from rmpp.cli import main as rmpp_main

    status = rmpp_main(
        [
            "bundle",
            str(DATA / "tiny" / "experiment.py"),
            "--no-verify",
            "-o",
            str(tmp_path),
            "--api",
            "v1",
        ]
    )
    assert status == 0
    assert json.loads((tmp_path / "manifest.json").read_text())["api"] == "v1"


def test_verification_hides_local_solvers_and_forces_scipy():
    """Locally highspy/osqp/cvxpy are installed; bundle code must not see them."""
    res = package(DATA / "probe" / "solver_probe.py", verify=False)
    run = verify_bundle(res.text, api="v2", init_draws=0)
    assert run.ok, run.problems
    lines = {ln.split(":")[0]: ln for ln in run.stdout.splitlines() if ln.startswith("probe")}
    for solver in ("highspy", "osqp", "cvxpy"):
        assert "absent" in lines[f"probe {solver}"]
    assert lines["probe backend"].endswith("scipy")
    assert lines["probe api"].endswith("v2")


def test_rmpp_is_not_importable_in_the_verification_run():
    res = package(DATA / "probe" / "dynamic_rmpp.py", verify=False)
    assert "rmpp.supervisor" not in res.manifest.rmpp_modules
    run = verify_bundle(res.text, api="v2", require_verdict=False, init_draws=0)
    assert not run.ok and run.returncode == 1
    assert "rmpp.supervisor is not embedded in this bundle" in run.stderr


def test_a_failing_mission_is_refused(tmp_path):
    src = (DATA / "tiny" / "experiment.py").read_text()
    bad = tmp_path / "experiment.py"
    # Same script, but robot 0 is sent nowhere: the verdict is "not satisfied".
    bad.write_text(src.replace("goals[:, 0] = arena.cell_center(goal_cell)", "pass"))
    (tmp_path / "scenario.toml").write_text((DATA / "tiny" / "scenario.toml").read_text())
    with pytest.raises(BundleError, match="mission was not satisfied"):
        package(bad, out_dir=tmp_path / "out", init_draws=0)  # the verdict, not the drive
    assert not (tmp_path / "out").exists()


@pytest.mark.skipif("thesis_5_2" not in EXPERIMENTS, reason="experiment not present")
def test_a_real_experiment_under_v1(tmp_path):
    exp = ROOT / "experiments" / "thesis_5_2" / "experiment.py"
    res = package(exp, api="v1", out_dir=tmp_path)
    manifest = _check_written_bundle(res, tmp_path, exp.with_name("scenario.toml"))
    assert manifest["api"] == "v1"
    assert "No errors in your simulation!" in res.verification.stdout


def test_a_tracking_run_that_misses_its_lap_is_refused(tmp_path):
    """The tracking verdict is computed: a lap cut short records "not satisfied"."""
    src = (ROOT / "experiments" / "thesis_5_5" / "experiment.py").read_text()
    assert "label=f" in src
    bad = tmp_path / "experiment.py"
    # Same script, but each lap may take only 40 control steps: no lap is completed.
    bad.write_text(src.replace("label=f", "max_steps=40,\n        label=f", 1))
    (tmp_path / "scenario.toml").write_text(
        (ROOT / "experiments" / "thesis_5_5" / "scenario.toml").read_text()
    )
    with pytest.raises(BundleError, match="lap_completed"):
        package(bad, out_dir=tmp_path / "out", init_draws=0)  # the verdict, not the drive
    assert not (tmp_path / "out").exists()


def test_records_verdict_knows_which_scripts_must_report_one():
    def rec(src: str) -> bool:
        return records_verdict(ast.parse(src), src)

    assert rec("from rmpp.robotarium_mission import run_mission\nrun_mission(r, s)\n")
    assert rec("import rmpp.experiment as e\nx = e.start_experiment('n', s)\n")
    assert rec("print('rmpp mission verdict: satisfied')\n")
    assert not rec("import numpy as np\nnp.savez('a.npz', x=np.zeros(2))\n")


_STALLING_SCRIPT = """
import numpy as np
import rps.robotarium as robotarium
import rps.utilities.barrier_certificates as bc


def nudging_barrier(*args, **kwargs):
    # robot 1 slowed; robot 0 pushed 0.08 m off its pose once it has stopped there
    left = [25]

    def barrier(dxu, x):
        dxu = np.array(dxu, dtype=float)
        dxu[:, 1] *= 0.3
        if not dxu[:, 0].any() and left[0] > 0:
            dxu[0, 0] = 0.1
            left[0] -= 1
        return dxu

    return barrier


bc.create_uni_barrier_certificate = nudging_barrier
ic = np.array([[0.0, 0.8], [0.0, 0.0], [0.0, 0.0]])
r = robotarium.Robotarium(number_of_robots=2, sim_in_real_time=False, initial_conditions=ic)
print("interventions", r.initialization_interventions)
r.get_poses()
r.step()
r.debug()
"""


def test_verification_uses_the_faithful_initialization_drive():
    """A start the local drive reaches only through a fix-up fails verification: the
    server's drive would loop forever on it."""
    run = verify_bundle(_STALLING_SCRIPT, api="v2", require_verdict=False)
    assert not run.ok and run.returncode == 1
    assert "initialization drive stalled" in run.stderr
    assert "interventions" not in run.stdout  # never got past the drive
    assert run.problems[0].startswith("the v2 initialization drive would not bring the robots")
    assert "Space the start cells further apart" in run.problems[0]


#: large_mission's 10 start cells (before issue 11) as a bare script: the faithful
#: drive reaches them in charger draw 1 and 2 and stalls in draw 20 (bench/bench_init_drive.py).
_CROWDED_START = """
import numpy as np
import rps.robotarium as robotarium

ic = np.array([[-1.1636, -0.6982, 0.0, 0.6982, 1.1636, -0.9309, -0.4655, 0.0, 0.4655, 0.9309],
               [-0.6857] * 5 + [0.6857] * 5, [0.0] * 10])
r = robotarium.Robotarium(number_of_robots=10, sim_in_real_time=False, initial_conditions=ic)
r.get_poses()
r.step()
r.debug()
"""


def test_verification_refuses_a_start_that_stalls_in_one_charger_draw():
    """The whole run (draw 1) is clean; one of the extra draws stalls: refused, and the
    problem names the failing draw so it can be rerun."""
    run = verify_bundle(
        _CROWDED_START, api="v2", require_verdict=False, init_draws=2, seeds=[1, 2, 20]
    )
    assert run.returncode == 0 and run.report_ok  # the draw of the whole run was fine
    assert [(d.seed, d.reached) for d in run.init_draws] == [(2, True), (20, False)]
    assert not run.ok
    assert run.problems[0].startswith(
        "the v2 initialization drive would not bring the robots to their start poses in "
        "1 of 2 charger draws"
    )
    assert "RPS_COMPAT_SEED=20" in run.problems[0]
    assert "initialization drive stalled" in run.init_draws[1].detail


def test_verification_passes_when_every_draw_reaches_the_start():
    two = _CROWDED_START.replace("number_of_robots=10", "number_of_robots=2").replace(
        "initial_conditions=ic", "initial_conditions=ic[:, [0, 9]]"
    )
    run = verify_bundle(two, api="v2", require_verdict=False, init_draws=3, seeds=[5, 6, 7, 8])
    assert run.ok, run.problems
    assert [d.reached for d in run.init_draws] == [True, True, True]
    assert all(d.steps and d.steps > 0 for d in run.init_draws)


_OVER_THE_LIMITS = """
import numpy as np
import rps_compat.robotarium as robotarium

r = robotarium.Robotarium(number_of_robots=1, sim_in_real_time=False,
                          initial_conditions=np.array([[0.0], [0.0], [0.0]]))
for k in range(30):
    r.get_poses()
    r.set_velocities(np.arange(1), np.array([[0.0], [6.0 if k < 12 else 0.0]]))
    r.step()
r.debug()
"""


def test_the_actuator_warning_is_a_warning_and_the_bundle_builds(tmp_path, capsys):
    from rmpp.cli import main as rmpp_main

    script = tmp_path / "spin.py"
    script.write_text(_OVER_THE_LIMITS)
    out = tmp_path / "out"
    status = rmpp_main(
        ["bundle", str(script), "--no-mission-check", "--init-draws", "1", "-o", str(out)]
    )
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert (out / "main.py").is_file()
    # 12 spinning steps over the wheel limit, out of the drive's steps plus 30
    assert "  12 of " in captured.out and "steps exceeded the actuator limits" in captured.out
    assert "has errors" not in captured.out + captured.err
    assert "actuator limits" in captured.err  # the BundleWarning, printed
    notes = json.loads((out / "manifest.json").read_text())["notes"]
    assert any("12 of" in n and "actuator limits" in n for n in notes)
