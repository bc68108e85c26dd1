"""Scripts get their API generation from what they show, with no environment variable.

The user-style scripts in ``tests/data/user_scripts`` (one per kind of script the
official examples teach, in each generation's style) run as ``python script.py``
and through ``runpy`` with ``RPS_COMPAT_API`` unset, and must end with their
generation's report and semantics (v1: axle 0.105 m, no initialization drive;
v2: axle 0.11 m, the charger drive). The star-import namespaces are checked
against the tables of ``robotarium_api.md`` (written out here, independently of
``rps_compat._star``).
"""

from __future__ import annotations

import ast
import os
import re
import runpy
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import matplotlib.pyplot
import numpy
import pytest

import rps_compat
from rps_compat import _detect, api, diagnostics
from rps_compat.robotarium import RobotariumV1, RobotariumV2

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS_DIR = Path(__file__).parent / "data" / "user_scripts"
SCRIPTS = sorted(p.stem for p in SCRIPTS_DIR.glob("v[12]_*.py"))

#: Files each script saves (data saving as the examples teach it), with a check.
OUTPUTS = {
    "v1_go_to_point": ("go_to_point_final.npy",),
    "v1_consensus": ("consensus_log.npy",),
    "v1_formation": ("formation_final.npy",),
    "v1_leader_follower": ("leader_follower_spacing.txt",),
    "v1_plotting": ("v1_plotting.png",),
    "v1_barriers": ("closest_distance.npy",),
    "v2_go_to_point": ("go_to_point_final.npy",),
    "v2_consensus": ("consensus_log_*.npy",),
    "v2_formation": ("formation_final.npy",),
    "v2_leader_follower": ("leader_follower_spacing.txt",),
    "v2_plotting": ("v2_plotting.png",),
    "v2_barriers": ("closest_distance.npz",),
}

#: Records every Robotarium created in a process: class, axle length, drive run?
PROBE = textwrap.dedent(
    """
    import atexit, sys
    from rps_compat import robotarium as _rb
    _made = []
    _v1_init, _v2_init, _v2_drive = (_rb.RobotariumV1.__init__, _rb.RobotariumV2.__init__,
                                     _rb.RobotariumV2.initialize)
    def _v1(self, *a, **k):
        _made.append(["RobotariumV1", self, False])
        _v1_init(self, *a, **k)
    def _v2(self, *a, **k):
        _made.append(["RobotariumV2", self, False])
        _v2_init(self, *a, **k)
    def _drive(self, *a, **k):
        _made[-1][2] = True
        _v2_drive(self, *a, **k)
    _rb.RobotariumV1.__init__, _rb.RobotariumV2.__init__ = _v1, _v2
    _rb.RobotariumV2.initialize = _drive
    def _report():
        for name, r, drove in _made:
            axle = r.base_length if name == "RobotariumV1" else r.BASE_LENGTH
            print(f"PROBE {name} axle={axle} drive={drove}", file=sys.stderr)
    atexit.register(_report)
    """
)


@pytest.fixture(autouse=True)
def _no_switches(monkeypatch):
    monkeypatch.delenv("RPS_COMPAT_API", raising=False)
    monkeypatch.delenv("RPS_COMPAT_FAITHFUL_INIT", raising=False)
    api.set_generation(None)
    yield
    api.set_generation(None)
    diagnostics.reset()


def _expected(name: str) -> tuple[str, float, bool]:
    return ("RobotariumV1", 0.105, False) if name.startswith("v1") else ("RobotariumV2", 0.11, True)


def _check_report(name: str, out: str) -> None:
    if name.startswith("v1"):
        assert "##### DEBUG OUTPUT #####" in out
        assert "when deployed on the Robotarium" in out
        assert "collided" not in out and "outside the boundaries" not in out
        assert "Initializing" not in out and "Your simulation took" not in out
    else:
        assert re.search(r"^Initializing \d+ robots to initial conditions\.\.\.$", out, re.M)
        assert "Your simulation took approximately" in out
        assert "your script will run on the robotarium!" in out.lower()
        assert "will NOT run" not in out and "DEBUG OUTPUT" not in out


def _check_outputs(name: str, folder: Path) -> None:
    for pattern in OUTPUTS.get(name, ()):
        found = sorted(folder.glob(pattern))
        assert found, f"{name} did not save {pattern}"
        if found[0].suffix == ".npy":
            data = numpy.load(found[0])
            assert data.size > 0 and numpy.isfinite(data).all()


def test_both_styles_are_covered():
    kinds = {s.split("_", 1)[1] for s in SCRIPTS}
    assert kinds >= {"go_to_point", "go_to_pose", "consensus", "formation", "leader_follower"}
    assert {"barriers", "plotting"} <= kinds
    assert {s for s in SCRIPTS if s.startswith("v1")} and {s for s in SCRIPTS if s.startswith("v2")}


@pytest.mark.parametrize("name", SCRIPTS)
def test_script_runs_as_python_script(name, tmp_path):
    probe = tmp_path / "probe"
    probe.mkdir()
    (probe / "sitecustomize.py").write_text(PROBE)
    work = tmp_path / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith("RPS_COMPAT")}
    env.update(MPLBACKEND="Agg", RPS_COMPAT_SEED="5", PYTHONPATH=f"{probe}{os.pathsep}{ROOT}")
    res = subprocess.run(
        [sys.executable, str(SCRIPTS_DIR / f"{name}.py")],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    _check_report(name, res.stdout)
    cls, axle, drive = _expected(name)
    assert f"PROBE {cls} axle={axle} drive={drive}" in res.stderr.splitlines()
    assert sum(line.startswith("PROBE") for line in res.stderr.splitlines()) == 1
    assert "GenerationWarning" not in res.stderr
    _check_outputs(name, work)


@pytest.fixture
def made(monkeypatch):
    """The Robotarium objects created in this process, with whether v2's drive ran."""
    records: list[list] = []
    v1_init, v2_init, drive = RobotariumV1.__init__, RobotariumV2.__init__, RobotariumV2.initialize

    def v1(self, *a, **k):
        records.append([self, False])
        v1_init(self, *a, **k)

    def v2(self, *a, **k):
        records.append([self, False])
        v2_init(self, *a, **k)

    def v2_drive(self, *a, **k):
        records[-1][1] = True
        drive(self, *a, **k)

    monkeypatch.setattr(RobotariumV1, "__init__", v1)
    monkeypatch.setattr(RobotariumV2, "__init__", v2)
    monkeypatch.setattr(RobotariumV2, "initialize", v2_drive)
    return records


def _check_made(name: str, records: list[list]) -> None:
    cls, axle, drive = _expected(name)
    assert len(records) == 1
    r, drove = records[0]
    assert type(r).__name__ == cls
    assert (r.base_length if cls == "RobotariumV1" else r.BASE_LENGTH) == axle
    assert drove is drive


@pytest.mark.parametrize("name", SCRIPTS)
def test_script_runs_through_runpy(name, tmp_path, monkeypatch, capsys, made):
    monkeypatch.chdir(tmp_path)
    rps_compat.seed(5)
    with warnings.catch_warnings():
        warnings.simplefilter("error", api.GenerationWarning)
        ns = runpy.run_path(str(SCRIPTS_DIR / f"{name}.py"), run_name="__main__")
    _check_report(name, capsys.readouterr().out)
    _check_made(name, made)
    _check_outputs(name, tmp_path)
    _check_transformations(name, ns)


#: Module-level maps of the scripts whose two generations differ, and their factories.
MAPS = {
    "leader_follower": ("si_to_uni", "create_si_to_uni_dynamics_with_backwards_motion"),
    "consensus": ("si_to_uni_dyn", "create_si_to_uni_mapping"),
}


def _check_transformations(name: str, ns: dict) -> None:
    """The script's map is its generation's (v1: no backwards motion, ω clipped at π)."""
    from rps_compat.utilities import transformations as tf

    gen, kind = name[:2], name[3:]
    if kind not in MAPS:
        return
    var, factory = MAPS[kind]
    dxi = numpy.array([[-0.1, 0.0], [0.02, 1.0]])  # backwards; a 1 m/s sideways pull
    poses = numpy.array([[0.0, 0.3], [0.0, 0.1], [0.3, 0.0]])

    def made_by(g):
        f = getattr(tf, f"{factory}_{g}")()
        return (f[0] if isinstance(f, tuple) else f)(dxi, poses)

    got = ns[var](dxi, poses)
    other = "v2" if gen == "v1" else "v1"
    assert numpy.allclose(got, made_by(gen))
    assert not numpy.allclose(got, made_by(other))


# --------------------------------------------------------------------------- the rule


def _script(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "user_script.py"
    path.write_text(textwrap.dedent(body))
    return path


V1_KEYWORDS = """
    import numpy as np
    import rps_compat.robotarium as robotarium
    from rps_compat.utilities.transformations import *

    si_to_uni, uni_to_si = create_si_to_uni_mapping(0.05, np.pi / 4)  # v1 signature, first
    r = robotarium.Robotarium(number_of_robots=1, show_figure=False, sim_in_real_time=False,
                              initial_conditions=np.zeros((3, 1)))
    omega = si_to_uni(np.array([[0.0], [1.0]]), np.zeros((3, 1)))[1, 0]
    r.call_at_scripts_end()
"""


def test_factory_before_the_constructor_follows_the_script(tmp_path, made, capsys):
    ns = runpy.run_path(str(_script(tmp_path, V1_KEYWORDS)), run_name="__main__")
    assert ns["omega"] == pytest.approx(numpy.pi / 4)  # v1 clips ω; v2 rejects the argument
    assert isinstance(made[0][0], RobotariumV1) and made[0][0].base_length == 0.105
    assert "DEBUG OUTPUT" in capsys.readouterr().out


def test_exec_without_a_file_falls_back_to_code_objects(made, capsys):
    code = compile(textwrap.dedent(V1_KEYWORDS), "<typed in>", "exec")
    ns = {"__name__": "__main__"}
    exec(code, ns)
    assert isinstance(made[0][0], RobotariumV1) and ns["omega"] == pytest.approx(numpy.pi / 4)


def test_explicit_switches_win_over_the_script(tmp_path, monkeypatch, made):
    src = V1_KEYWORDS.replace("0.05, np.pi / 4", "0.05").replace(
        "r.call_at_scripts_end()", "if False:\n        r.call_at_scripts_end()"
    )
    path = _script(tmp_path, src)
    monkeypatch.setenv("RPS_COMPAT_API", "v2")
    ns = runpy.run_path(str(path), run_name="__main__")
    assert isinstance(made[-1][0], RobotariumV2) and made[-1][1]  # the drive ran
    assert ns["omega"] == pytest.approx(20.0)  # v2: no ω clip (1 m/s sideways / 0.05 m)
    monkeypatch.delenv("RPS_COMPAT_API")
    api.set_generation("v2")
    runpy.run_path(str(path), run_name="__main__")
    assert isinstance(made[-1][0], RobotariumV2)
    api.set_generation(None)
    ns = runpy.run_path(str(path), run_name="__main__")
    assert isinstance(made[-1][0], RobotariumV1) and not made[-1][1]
    assert ns["omega"] == pytest.approx(numpy.pi)  # v1 clips at the default limit π


def test_a_script_that_shows_nothing_gets_v2_and_one_warning(tmp_path, monkeypatch, made):
    monkeypatch.setattr(api, "_warned", False)
    path = _script(
        tmp_path,
        """
        import numpy as np
        import rps_compat.robotarium as robotarium
        r = robotarium.Robotarium(number_of_robots=1, sim_in_real_time=False,
                                  initial_conditions=np.array([[0.0], [0.0], [0.0]]))
        """,
    )
    with pytest.warns(api.GenerationWarning, match="RPS_COMPAT_API=v1") as caught:
        runpy.run_path(str(path), run_name="__main__")
        runpy.run_path(str(path), run_name="__main__")
    assert len([w for w in caught if w.category is api.GenerationWarning]) == 1
    assert caught[0].filename == str(path)
    assert all(isinstance(r, RobotariumV2) for r, _ in made) and len(made) == 2


def test_a_wrong_name_says_how_the_generation_was_chosen(tmp_path):
    path = _script(
        tmp_path,
        """
        import numpy as np
        import rps_compat.robotarium as robotarium
        r = robotarium.Robotarium(number_of_robots=1, sim_in_real_time=False,
                                  initial_conditions=np.zeros((3, 1)))
        r.debug()
        r.call_at_scripts_end()
        """,
    )
    # Both reports: tier 2 is split, nothing else shows; v2 with the warning, then the hint.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", api.GenerationWarning)
        with pytest.raises(AttributeError, match="RPS_COMPAT_API"):
            runpy.run_path(str(path), run_name="__main__")


def _verdict(src: str) -> str | None:
    return _detect.from_source(ast.parse(textwrap.dedent(src)), "<test>").verdict


@pytest.mark.parametrize(
    ("src", "gen"),
    [
        ("r = rb.Robotarium(3, True, False)", "v1"),
        ("r = rb.Robotarium(number_of_robots=3, skip_initialization=True)", "v2"),
        ("r = rb.Robotarium(**kw)\nr.call_at_scripts_end()", "v1"),
        ("r = rb.Robotarium(**kw)\nr.debug()", "v2"),
        ("r = rb.Robotarium(**kw)\nh = r.axes.scatter(0, 0)", "v1"),
        ("r = rb.Robotarium(**kw)\nh = r._axes_handle.plot(0, 0)", "v2"),
        ("def f(robot):\n    robot.figure.savefig('a')", "v1"),
        ("x = create_uni_to_si_dynamics()", "v1"),
        ("x = tf.create_uni_to_si_mapping()", "v2"),
        ("done, _ = create_at_pose()(x, g)", "v2"),
        ("i = at_pose(x, g)", "v1"),
        # not evidence: matplotlib's own figure/axes, a logger, a locally defined helper
        ("import matplotlib.pyplot as plt\nfig = plt.figure()", None),
        ("r = rb.Robotarium(**kw)\nfig = r._fig\nax = fig.axes[0]", "v2"),
        ("r = rb.Robotarium(**kw)\nax.figure.canvas.draw()", None),
        ("import logging\nlogging.debug('x')\nlog.debug('step %d', 3)", None),
        ("def determine_marker_size(r, m):\n    return m\ns = determine_marker_size(r, 1)", None),
        # the report outranks names; the constructor outranks the report
        ("r = rb.Robotarium(**kw)\nr.axes.text(0, 0, 'a')\nr.debug()", "v2"),
        ("r = rb.Robotarium(1, False)\nr.debug()", "v1"),
        ("r.debug()\nr.call_at_scripts_end()", None),
    ],
)
def test_evidence_rules(src, gen):
    assert _verdict(src) == gen


@pytest.mark.parametrize("name", SCRIPTS)
def test_code_objects_agree_with_the_source(name):
    """The fallback for code without source reaches the verdict the source gives."""
    path = SCRIPTS_DIR / f"{name}.py"
    src = path.read_text()
    from_src = _detect.from_source(ast.parse(src), name)
    from_code = _detect.from_code(compile(src, name, "exec"), name)
    assert from_src.verdict == from_code.verdict == name[:2]


# --------------------------------------------------------------------------- star imports

_TF1 = {
    "create_si_to_uni_dynamics",
    "create_si_to_uni_dynamics_with_backwards_motion",
    "create_si_to_uni_mapping",
    "create_uni_to_si_dynamics",
}
_TF2 = (_TF1 - {"create_uni_to_si_dynamics"}) | {"create_uni_to_si_mapping"}
_ABC1 = {"time", "math", "ABC", "abstractmethod", "np", "plt", "patches", "misc"}

#: robotarium_api.md A1/B1 and its appendix "what a star import brings" (cvxopt's
#: names left out: cvxopt is not used here).
STAR = {
    ("robotarium", "v1"): {"Robotarium", "RobotariumABC", *_ABC1},
    ("robotarium_abc", "v1"): {"RobotariumABC", *_ABC1},
    ("utilities.transformations", "v1"): {"np", *_TF1},
    ("utilities.barrier_certificates", "v1"): {
        "create_single_integrator_barrier_certificate",
        "create_single_integrator_barrier_certificate_with_boundary",
        "create_single_integrator_barrier_certificate2",
        "create_unicycle_barrier_certificate",
        "create_unicycle_barrier_certificate_with_boundary",
        "create_unicycle_barrier_certificate2",
        "create_unicycle_differential_drive_barrier_certificate",
        "create_unicycle_differential_drive_barrier_certificate_with_boundary",
        "itertools",
        "np",
        "comb",
        *_TF1,
    },
    ("utilities.controllers", "v1"): {
        "create_si_position_controller",
        "create_clf_unicycle_position_controller",
        "create_clf_unicycle_pose_controller",
        "create_hybrid_unicycle_pose_controller",
        "np",
        *_TF1,
    },
    ("utilities.misc", "v1"): {
        "generate_initial_conditions",
        "at_pose",
        "at_position",
        "determine_marker_size",
        "determine_font_size",
        "np",
        "plt",
    },
    ("utilities.graph", "v1"): {
        "cycle_GL",
        "lineGL",
        "completeGL",
        "random_connectedGL",
        "randomGL",
        "topological_neighbors",
        "delta_disk_neighbors",
        "np",
    },
    ("robotarium", "v2"): {
        "Robotarium",
        "time",
        "np",
        "NDArray",
        "ARobotarium",
        "generate_random_poses",
        "generate_initial_poses",
        "create_at_pose",
        "determine_font_size",
        "create_uni_barrier_certificate",
        "create_pose_controller_hybrid",
    },
    ("robotarium_abc", "v2"): {
        "ARobotarium",
        "math",
        "ABC",
        "abstractmethod",
        "Optional",
        "np",
        "NDArray",
        "plt",
        "patches",
        "Line2D",
        "gternal_patch",
        "GTERNALRobotPatch",
    },
    ("utilities.transformations", "v2"): {"np", *_TF2},
    ("utilities.barrier_certificates", "v2"): {
        "create_si_barrier_certificate",
        "create_si_barrier_certificate_with_boundary",
        "create_uni_barrier_certificate",
        "create_uni_barrier_certificate_with_boundary",
        "warnings",
        "math",
        "np",
        "create_si_to_uni_mapping",
        "create_uni_to_si_mapping",
    },
    ("utilities.controllers", "v2"): {
        "create_si_position_controller",
        "create_uni_position_controller",
        "create_pose_controller_clf",
        "create_pose_controller_hybrid",
        "create_pose_parking_controller_clf",
        "create_pose_parking_controller_hybrid",
        "np",
        *_TF2,
    },
    ("utilities.misc", "v2"): {
        "determine_font_size",
        "generate_initial_poses",
        "generate_random_poses",
        "generate_random_positions",
        "create_at_pose",
        "create_at_position",
        "rotation_matrix",
        "unique_filename",
        "np",
        "NDArray",
        "datetime",
        "random",
        "ARobotarium",
    },
    ("utilities.graph", "v2"): {
        "completeGL",
        "cycleGL",
        "lineGL",
        "random_connectedGL",
        "randomGL",
        "delta_disk_neighbors",
        "topological_neighbors",
        "np",
    },
    ("utilities.sensors", "v2"): {
        "simulate_distance_sensors",
        "simulate_distance_sensors_without_robots",
        "np",
        "NDArray",
    },
}
_REPORT = {"v1": "r.call_at_scripts_end()", "v2": "r.debug()"}


def _star_namespace(tmp_path: Path, module: str, report: str | None) -> dict:
    body = f"from rps_compat.{module} import *\n"
    if report:
        body += f"if False:\n    {report}\n"  # what the script shows; never run
    path = tmp_path / "star.py"
    path.write_text(body)
    ns = runpy.run_path(str(path), run_name="__main__")
    return {k: v for k, v in ns.items() if not k.startswith("__")}


@pytest.mark.parametrize(("module", "gen"), sorted(STAR))
def test_star_import_gives_the_official_names(module, gen, tmp_path):
    ns = _star_namespace(tmp_path, module, _REPORT[gen])
    assert set(ns) == STAR[module, gen]
    assert ns["np"] is numpy
    if "plt" in ns:
        assert ns["plt"] is matplotlib.pyplot
    for name in ("math", "time", "random", "itertools", "warnings", "datetime"):
        if name in ns:
            assert ns[name] is sys.modules[name]
    if "misc" in ns:
        assert ns["misc"] is sys.modules["rps_compat.utilities.misc"]
    if "comb" in ns:
        assert ns["comb"](5, 2) == 10


@pytest.mark.parametrize("module", sorted({m for m, _ in STAR}))
def test_a_script_that_shows_nothing_gets_both_generations_names(module, tmp_path):
    ns = _star_namespace(tmp_path, module, None)
    assert set(ns) == STAR.get((module, "v1"), set()) | STAR.get((module, "v2"), set())


def test_the_formation_script_of_the_issue_needs_no_numpy_import():
    for name in ("v1_formation", "v2_formation"):
        tree = ast.parse((SCRIPTS_DIR / f"{name}.py").read_text())
        imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        assert "numpy" not in imported  # np comes from the star imports
