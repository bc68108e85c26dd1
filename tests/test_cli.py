"""The rmpp command line: run (headless outputs), plan, bundle delegation, errors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rmpp import __version__
from rmpp.cli import main
from rmpp.datalog import round_floats

ROOT = Path(__file__).resolve().parents[1]
CROSSING = ROOT / "experiments" / "thesis_5_2" / "scenario.toml"


def test_plan_prints_paths_and_probabilities(capsys):
    assert main(["plan", str(CROSSING)]) == 0
    out = capsys.readouterr().out
    assert "P(success) =" in out and "robot 0: (0,2)" in out and "robot 1: (2,0)" in out


def test_run_writes_every_output_headless(tmp_path, capsys):
    out_dir = tmp_path / "demo"
    out_dir.mkdir()
    (out_dir / "older.txt").write_text("from an earlier run")
    code = main(
        [
            "run",
            str(CROSSING),
            "--out",
            str(out_dir),
            "--skip-init",
            "--seed",
            "5",
            "--video-every",
            "20",
        ]
    )
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert f"rmpp run: note: {out_dir}/ is not empty; files of this run overwrite theirs" in printed
    assert "2 robots" in printed and "1 wait," in printed  # 5.2 makes one robot wait
    names = {p.name for p in out_dir.iterdir()}
    stem = "thesis-5.2"
    for suffix in (".npz", ".csv", ".png", "_summary.json", "_trace.json"):
        assert stem + suffix in names
    assert stem + ".gif" in names or stem + ".mp4" in names
    summary = json.loads((out_dir / f"{stem}_summary.json").read_text())
    assert summary["seed"] == 5 and summary["satisfied"]
    assert summary["report"]["too_close"] == 0 and summary["report"]["boundary"] == 0
    # the simulator's "approximately N real seconds" is explained: its iterations x step
    import re

    said = float(re.search(r"took approximately ([\d.]+) real seconds", printed).group(1))
    note = re.search(r"\(that figure is the testbed's time for this script: (\d+) iterations "
                     r"x ([\d.]+) s", printed)  # fmt: skip
    assert note, printed
    assert int(note.group(1)) * float(note.group(2)) == pytest.approx(said, abs=0.01)


def test_run_with_the_v1_api(tmp_path, capsys):
    code = main(["run", str(CROSSING), "--out", str(tmp_path), "--api", "v1", "--no-video"])
    out = capsys.readouterr().out
    assert code == 0 and "DEBUG OUTPUT" in out and "API v1" in out


def test_bad_scenario_is_a_clear_error(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('robots = [[0, 0]]\n[grid]\nwidth = 3\nheight = 3\n[mission]\nformula = "a"\n')
    assert main(["plan", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "mission.formula" in err


def test_bundle_delegates_to_the_packager(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["bundle", "--help"])
    assert exc.value.code == 0
    assert "rmpp bundle" in capsys.readouterr().out


SYNC_SCENARIO = """name = "t"
robots = [[0, 0], [1, 0]]
[grid]
width = 4
height = 3
[zones]
rows = [[3, 2, "b", 0.9], [3, 0, "c", 0.8]]
[mission]
kind = "boolean"
formula = "b & c"
[execution]
supervisor = "sync"
"""


def test_run_honours_the_scenario_supervisor_unless_mode_is_given(tmp_path, capsys):
    path = tmp_path / "sync.toml"
    path.write_text(SYNC_SCENARIO)
    for extra, expected in (([], "sync"), (["--mode", "async"], "async")):
        out = tmp_path / expected
        code = main(["run", str(path), "--out", str(out), "--skip-init", "--no-video", *extra])
        assert code == 0, capsys.readouterr()
        assert json.loads((out / "t_summary.json").read_text())["mode"] == expected


def test_negative_seed_is_an_argument_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", str(CROSSING), "--seed", "-1"])
    assert exc.value.code == 2
    assert "--seed: must be >= 0, got -1" in capsys.readouterr().err


def _team(n: int) -> str:
    """An 18 x 6 scenario with ``n`` robots two cells apart (up to 27)."""
    cells = [[x, y] for y in range(0, 6, 2) for x in range(0, 18, 2)][:n]
    return (
        f'name = "many"\nrobots = {cells}\n[grid]\nwidth = 18\nheight = 6\n'
        '[zones]\nrows = [[17, 5, "b", 0.9]]\n[mission]\nformula = "b"\n'
    )


def test_too_many_robots_for_the_generation_is_a_clear_error(tmp_path, capsys):
    path = tmp_path / "many.toml"
    path.write_text(_team(23))
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-video"]) == 2
    err = capsys.readouterr().err
    assert "many.toml" in err and "'robots'" in err and "23 robots" in err and "1 to 22" in err
    assert "Traceback" not in err and not (tmp_path / "o").exists()


def test_a_failing_robotarium_constructor_is_one_line(tmp_path, capsys, monkeypatch):
    import rmpp.cli as cli

    def refuse(*args, **kwargs):
        raise RuntimeError("could not reach initial conditions: after 10000 steps ...")

    monkeypatch.setattr(cli, "_make_robotarium", refuse)
    path = tmp_path / "two.toml"
    path.write_text(_team(2))
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-video"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "initialization drive could not bring the robots to their start cells" in err
    assert not (tmp_path / "o").exists()  # the failed start leaves no empty --out folder
    from rmpp.robotarium_setup import arena_of
    from rmpp.scenario import load_scenario

    gap = 2 * arena_of(load_scenario(path)).cell_size[0]  # two cells apart along x
    assert f"closest pair {gap:.2f} m apart" in err and "could not reach initial" in err


def test_plan_verdict_comes_from_the_independent_trace_checker(tmp_path, capsys, monkeypatch):
    import rmpp.mission_check as mission

    assert main(["plan", str(CROSSING)]) == 0
    out = capsys.readouterr().out
    assert "mission holds" in out and "trace checker: stage_trace True" in out
    # Boolean goals with letters that are LTL operators in upper case (zones f and g).
    fg = tmp_path / "fg.toml"
    fg.write_text(
        'name = "fg"\nrobots = [[0, 0], [1, 0]]\n[grid]\nwidth = 4\nheight = 3\n'
        '[zones]\ncount = 6\nrows = [[3, 2, "f", 0.9], [3, 0, "g", 0.8]]\n'
        '[mission]\nkind = "boolean"\nformula = "F & !G"\n'
    )
    assert main(["plan", str(fg)]) == 0
    assert "trace checker: stage_trace True, step_trace -" in capsys.readouterr().out
    # A trace the checker rejects is a failure for the runtime and the exit status alike.
    monkeypatch.setattr(mission, "check_mission", lambda s, t: {"stage_trace": False})
    assert main(["plan", str(CROSSING)]) == 1
    out = capsys.readouterr().out
    assert "mission fails: stage goals held, but the stage trace does not satisfy" in out
    assert main(["plan", str(CROSSING), "--json"]) == 1


# -- command-line conventions (issue 15 §3) ------------------------------------------


ONE_ROBOT = """
name = "solo"
robots = [[0, 0]]
[grid]
width = 4
height = 3
[zones]
rows = [[3, 2, "b", 0.9]]
[mission]
kind = "boolean"
formula = "b"
"""


def _cli(*args, **kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    return subprocess.Popen(
        [sys.executable, "-m", "rmpp", *args],
        cwd=kw.pop("cwd", ROOT),
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"rmpp {__version__}"


def test_ctrl_c_exits_130_with_one_line_and_leaves_no_empty_folder(tmp_path):
    out = tmp_path / "never"
    # A suite started in the background (`make test &`) has SIGINT ignored, and a child
    # inherits that (Python then installs no KeyboardInterrupt handler): restore the
    # default, as in a terminal.
    proc = _cli(
        "run", str(CROSSING), "--out", str(out), "--skip-init", "--realtime", "--no-video",
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    first = proc.stdout.readline()  # the run has started (and created its folder)
    assert first.startswith("rmpp run:"), first
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    assert err.strip().splitlines() == ["rmpp run: interrupted"], err
    assert not out.exists()


def test_a_ctrl_c_after_the_work_is_done_prints_nothing_and_keeps_the_status():
    """A Ctrl-C while the interpreter shuts down (after a sweep's rows are stored and its
    report printed, Dask's threads are joined there) used to print a KeyboardInterrupt
    traceback from ``threading._shutdown`` and exit 0.  Here the signal arrives at exit
    of a command that returned 3."""
    code = (
        "import atexit, os, signal, sys, time\n"
        "import rmpp.cli as cli\n"
        "cli.main = lambda argv=None: print('done') or 3\n"
        "atexit.register(lambda: (os.kill(os.getpid(), signal.SIGINT), time.sleep(0.2)))\n"
        "sys.exit(cli.console())\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert (proc.returncode, proc.stdout, proc.stderr) == (3, "done\n", "")


def test_the_rmpp_program_is_the_console_entry():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib

    with open(ROOT / "pyproject.toml", "rb") as f:
        scripts = tomllib.load(f)["project"]["scripts"]
    assert scripts["rmpp"] == "rmpp.cli:console"
    assert "console()" in (ROOT / "rmpp" / "__main__.py").read_text()


def test_a_closed_pipe_ends_plan_json_quietly():
    proc = _cli("plan", "--json", str(CROSSING))
    proc.stdout.close()  # like `| head` that has gone away
    err = proc.stderr.read()
    proc.wait(timeout=120)
    assert "Traceback" not in err and "BrokenPipe" not in err, err
    assert proc.returncode == 141


def test_out_naming_a_file_is_a_one_line_error(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("x")
    assert main(["run", str(CROSSING), "--out", str(target)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"rmpp run: --out {target}: is a file, not a directory"]


def test_show_without_a_display_says_so(capsys, monkeypatch):
    import matplotlib

    from rmpp import cli

    assert main(["run", str(CROSSING), "--show"]) == 2  # Agg here: no window possible
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--show needs an interactive matplotlib backend" in err[0]
    monkeypatch.setattr(matplotlib, "get_backend", lambda: "TkAgg")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    assert "neither DISPLAY nor WAYLAND_DISPLAY" in cli._display_problem()


def test_counts_agree_in_number_and_json_is_rounded(tmp_path, capsys):
    scenario = tmp_path / "solo.toml"
    scenario.write_text(ONE_ROBOT)
    assert main(["plan", str(scenario)]) == 0
    out = capsys.readouterr().out
    assert "solo: 1 robot," in out and "1 robots" not in out
    assert main(["plan", "--json", str(scenario)]) == 0
    plans = json.loads(capsys.readouterr().out)
    floats = []

    def collect(v):
        if isinstance(v, float):
            floats.append(v)
        elif isinstance(v, dict):
            [collect(x) for x in v.values()]
        elif isinstance(v, list):
            [collect(x) for x in v]

    collect(plans)
    assert floats and all(len(f"{abs(v):.10g}".replace(".", "").strip("0")) <= 4 for v in floats)


@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e9, max_value=1e9))
def test_round_floats_keeps_four_significant_digits(v):
    r = round_floats(v)
    assert abs(r - v) <= 5e-4 * abs(v) + 1e-300
    assert round_floats(r) == r


def test_progress_lines_for_a_long_step(tmp_path, capsys, monkeypatch):
    from rmpp import cli

    monkeypatch.setattr(cli, "PROGRESS_AFTER_S", 0.0)
    monkeypatch.setattr(cli, "PROGRESS_EVERY_S", 0.05)
    with cli.progress("a long step", status=lambda: "3 of 5 done"):
        time.sleep(0.2)
    err = capsys.readouterr().err.splitlines()
    assert len(err) >= 2 and all(e.startswith("  ... a long step: ") for e in err)
    assert err[0].endswith("s; 3 of 5 done")
    # rmpp plan goes through it (stderr, so --json stays clean).
    assert main(["plan", "--json", str(CROSSING)]) == 0
    captured = capsys.readouterr()
    assert "... planning thesis-5.2 (2 robots)" in captured.err
    json.loads(captured.out)


@pytest.mark.parametrize("name", ["thesis_5_4", "thesis_5_5"])
@pytest.mark.parametrize("command", ["run", "plan"])
def test_tracking_scenarios_say_they_belong_to_their_scripts(name, command, capsys):
    path = ROOT / "experiments" / name / "scenario.toml"
    assert main([command, str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "belongs to its experiment script" in err[0]
    assert f"experiments/{name}/experiment.py" in err[0]


#: Zone b lies behind a certain obstacle: no plan exists from the start.
INFEASIBLE = """name = "walled"
robots = [[0, 0]]
[grid]
width = 3
height = 1
obstacles = [[0, 1, 0]]
[zones]
rows = [[2, 0, "b", 0.9]]
[mission]
formula = "b"
"""


def test_a_mission_infeasible_at_t0_fails_before_any_robot_moves(tmp_path, capsys, monkeypatch):
    import rmpp.cli as cli

    def no_robotarium(*args, **kwargs):  # the drive would move robots: never get here
        raise AssertionError("the Robotarium was created for an infeasible mission")

    monkeypatch.setattr(cli, "_make_robotarium", no_robotarium)
    path = tmp_path / "walled.toml"
    path.write_text(INFEASIBLE)
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--no-video"]) == 1
    captured = capsys.readouterr()
    assert f"rmpp run: {path}: the mission cannot start, no robot moved" in captured.err
    assert "Traceback" not in captured.err
    assert "will run on the Robotarium" not in captured.out
    assert "Initializing" not in captured.out and not (tmp_path / "o").exists()


def test_an_infeasible_experiment_script_exits_1_unmoved(tmp_path):
    import os
    import subprocess
    import sys

    script = tmp_path / "experiment.py"
    script.write_text((ROOT / "experiments" / "thesis_5_2" / "experiment.py").read_text())
    (tmp_path / "scenario.toml").write_text(INFEASIBLE)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    run = subprocess.run(
        [sys.executable, str(script), "--fast"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 1, run.stderr
    assert "scenario.toml: the mission cannot start, no robot moved" in run.stderr
    assert "Initializing" not in run.stdout and "will run on the Robotarium" not in run.stdout
    assert "rmpp mission verdict: not satisfied" in run.stdout
    assert "Traceback" not in run.stderr


def test_bundle_takes_a_folder_and_refuses_a_non_python_file_in_one_line(tmp_path, capsys):
    from submission.cli import resolve_experiment

    folder = ROOT / "experiments" / "thesis_5_2"
    assert resolve_experiment(folder) == folder / "experiment.py"
    assert main(["bundle", str(folder / "scenario.toml"), "--no-verify"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is not a Python script" in err
    assert main(["bundle", str(tmp_path), "--no-verify"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "has no experiment.py" in err
    out = tmp_path / "b"
    assert main(["bundle", str(folder), "--no-verify", "-o", str(out)]) == 0
    assert (out / "main.py").is_file()


def test_a_goal_true_scenario_of_its_own_is_an_ordinary_mission(tmp_path, capsys):
    scenario = tmp_path / "trivial.toml"
    scenario.write_text(ONE_ROBOT.replace('formula = "b"', 'formula = "true"'))
    assert main(["plan", str(scenario)]) == 0
    assert "mission holds" in capsys.readouterr().out
