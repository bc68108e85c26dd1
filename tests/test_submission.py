"""The packager's rules and pieces: rewrites, imports, checks, bundle layout.

Fast tests (no verification runs, apart from the bootstrap exercised in-process).
The bundles of real experiments and their verification runs are in
``test_submission_bundles.py``.
"""

from __future__ import annotations

import ast
import hashlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rmpp.errors import BundleError
from submission import checks
from submission.bundle import hoist_future_imports, string_literal
from submission.cli import main as cli_main
from submission.imports import (
    build_graph,
    check_libraries,
    default_root,
    scan_imports,
    version_test_on_310,
)
from submission.libraries import SERVER_IMPORTS, STDLIB_310, import_names, module_origin
from submission.packager import package
from submission.rewrite import rewrite_experiment, rewrite_generation, rewrite_rps_compat
from submission.verify import actuator_warning, parse_report, parse_verdict, verify_bundle

DATA = Path(__file__).parent / "data" / "submission"
BAD = DATA / "bad"
TINY = DATA / "tiny" / "experiment.py"
#: The team's shared reference folder sits next to the clone (``<parent>/shared``) in
#: /work and in CI's checkout; /work/shared is the team machine's fixed location.
_REFERENCE_NAME = Path("reference") / "robotarium_server_libraries.txt"
REFERENCE_CANDIDATES = (
    Path(__file__).resolve().parents[2] / "shared" / _REFERENCE_NAME,
    Path("/work/shared") / _REFERENCE_NAME,
)


def _tree(src: str) -> ast.Module:
    return ast.parse(src, feature_version=(3, 10))


# --------------------------------------------------------------------------- libraries


def test_library_list_matches_the_reference_copy():
    found = [p for p in REFERENCE_CANDIDATES if p.is_file()]
    if not found:
        pytest.skip(
            "reference server library list not found; looked in "
            + ", ".join(str(p) for p in REFERENCE_CANDIDATES)
        )
    from submission.libraries import SERVER_REQUIREMENTS

    ref = [ln.strip() for ln in found[0].read_text().splitlines() if ln.strip()]
    assert list(SERVER_REQUIREMENTS) == ref


@pytest.mark.parametrize(
    ("dist", "name"),
    [
        ("opencv-python", "cv2"),
        ("PyYAML", "yaml"),
        ("scikit-learn", "sklearn"),
        ("pillow", "PIL"),
        ("python-dateutil", "dateutil"),
        ("nvidia-cublas-cu12", "nvidia"),
        ("typing_extensions", "typing_extensions"),
        ("numpy", "numpy"),
    ],
)
def test_distribution_to_import_name(dist, name):
    assert name in import_names(dist)
    assert module_origin(name) == "server"


def test_classification_of_solvers_and_stdlib():
    for solver in ("highspy", "osqp", "cvxpy", "pandas", "quadprog"):
        assert module_origin(solver) == "missing"
    assert module_origin("tomllib") == "missing"  # 3.11+: absent on the 3.10 server
    assert module_origin("tomli") == "server"
    assert {"json", "math", "distutils", "asyncio"} <= STDLIB_310
    assert module_origin("rps") == "rps" and module_origin("rmpp") == "rmpp"
    assert "cvxopt" in SERVER_IMPORTS and "networkx" in SERVER_IMPORTS


# --------------------------------------------------------------------------- rewrites


def test_rps_compat_rewrite_both_import_forms_keeps_layout():
    src = textwrap.dedent("""\
        # comment kept
        import rps_compat.robotarium as robotarium  # trailing comment kept
        from rps_compat.utilities.misc import *
        from rps_compat.utilities import (barrier_certificates,
                                          controllers)
        import rps_compat.utilities.graph
        L = rps_compat.utilities.graph.completeGL(3)
        text = "rps_compat stays inside strings"
        """)
    out = rewrite_rps_compat(src, _tree(src), api="v2", display="x.py")
    assert out.count("\n") == src.count("\n")
    assert "import rps.robotarium as robotarium  # trailing comment kept" in out
    assert "from rps.utilities.misc import *" in out
    assert "from rps.utilities import (barrier_certificates," in out
    assert "import rps.utilities.graph\nL = rps.utilities.graph.completeGL(3)" in out
    assert '"rps_compat stays inside strings"' in out
    assert "# comment kept" in out
    imported = {r.module for r in scan_imports(_tree(out))}
    assert not any(m.startswith("rps_compat") for m in imported)


def test_rewrite_handles_non_ascii_before_the_name():
    src = 'x = "é"; import rps_compat.robotarium as r\n'
    out = rewrite_rps_compat(src, _tree(src), api="v2", display="x.py")
    assert out == 'x = "é"; import rps.robotarium as r\n'


@pytest.mark.parametrize(
    ("src", "api", "match"),
    [
        ("from rps_compat.api import set_generation\n", "v2", "rps_compat.api"),
        ("import rps_compat.diagnostics\n", "v2", "no counterpart"),
        ("import rps_compat.utilities.sensors\n", "v1", "rps.utilities.sensors"),
        ("import rps_compat.utilities.barrier_certificates2\n", "v2", "barrier_certificates2"),
        ("from rps_compat import set_generation\n", "v2", "set_generation"),
    ],
)
def test_rps_compat_names_without_server_counterpart_are_rejected(src, api, match):
    with pytest.raises(BundleError, match=match):
        rewrite_rps_compat(src, _tree(src), api=api, display="x.py")


GEN_SRC = textwrap.dedent("""\
    import logging
    import matplotlib.pyplot as plt
    import rps_compat.robotarium as robotarium
    r = robotarium.Robotarium(3, True, False, ic)
    fig, ax = plt.subplots()
    r.axes.plot(fig.axes, ax)
    logging.debug("untouched")
    r.call_at_scripts_end()
    """)


def test_generation_rewrite_to_v2():
    out = rewrite_generation(GEN_SRC, _tree(GEN_SRC), api="v2", display="x.py")
    assert (
        "robotarium.Robotarium(number_of_robots=3, show_figure=True, "
        "sim_in_real_time=False, initial_conditions=ic)"
    ) in out
    assert "r._axes_handle.plot(fig.axes, ax)" in out  # fig.axes is not a Robotarium
    assert 'logging.debug("untouched")' in out
    assert out.rstrip().endswith("r.debug()")


def test_generation_rewrite_to_v1_and_back_is_identity_on_neutral_code():
    v2 = rewrite_generation(GEN_SRC, _tree(GEN_SRC), api="v2", display="x.py")
    v1 = rewrite_generation(v2, _tree(v2), api="v1", display="x.py")
    assert "r.axes.plot(fig.axes, ax)" in v1 and v1.rstrip().endswith("r.call_at_scripts_end()")
    assert rewrite_generation(v1, _tree(v1), api="v1", display="x.py") == v1


def test_v2_only_keyword_is_an_error_for_v1():
    src = (
        "import rps_compat.robotarium as rb\nr = rb.Robotarium(number_of_robots=2,\n"
        "    skip_initialization=True)\n"
    )
    with pytest.raises(BundleError, match=r"line 3: .*skip_initialization.*v2"):
        rewrite_generation(src, _tree(src), api="v1", display="x.py")


def test_combined_rewrite_on_one_line():
    src = "import rps_compat.robotarium\nr = rps_compat.robotarium.Robotarium(2, False)\n"
    out = rewrite_experiment(src, _tree(src), api="v2", display="x.py")
    assert out.splitlines()[1] == (
        "r = rps.robotarium.Robotarium(number_of_robots=2, show_figure=False)"
    )


def test_future_imports_are_hoisted_without_moving_lines():
    src = '"""doc"""\nfrom __future__ import annotations\nx: int = 1\n'
    out, futures = hoist_future_imports(src, _tree(src))
    assert futures == ["from __future__ import annotations"]
    assert out.count("\n") == src.count("\n") and "__future__" not in out.split("\n")[1]


@given(st.text())
def test_string_literal_round_trips(text):
    lit = string_literal(text)
    assert ast.literal_eval(lit) == text
    assert lit.count("\n") == text.count("\n") + text.count("\r") * 0  # one line per line


def test_string_literal_is_verbatim_for_ordinary_source():
    src = 'def f():\n    """Doc with a \\n escape."""\n    return r"\\d+"\n'
    lit = string_literal(src)
    assert lit.startswith("r'''") and src in lit


# --------------------------------------------------------------------------- imports


def test_scan_marks_guarded_lazy_and_version_branches():
    src = textwrap.dedent("""\
        import sys
        try:
            import highspy
        except ImportError:
            highspy = None
        if sys.version_info >= (3, 11):
            import tomllib
        else:
            import tomli as tomllib
        def solve():
            import osqp
            from . import sibling
        """)
    recs = {r.module: r for r in scan_imports(_tree(src), package="rmpp.milp")}
    assert recs["highspy"].guarded and not recs["highspy"].in_function
    assert "tomllib" not in recs and "tomli" in recs  # 3.10 takes the else branch
    assert recs["osqp"].in_function and not recs["osqp"].guarded
    assert "rmpp.milp" in recs and recs["rmpp.milp"].names == ("sibling",)


@pytest.mark.parametrize(
    ("test", "value"),
    [
        ("sys.version_info >= (3, 11)", False),
        ("sys.version_info >= (3, 10)", True),
        ("sys.version_info < (3, 11)", True),
        ("sys.version_info[0] == 3", None),
        ("sys.platform == 'linux'", None),
    ],
)
def test_version_tests(test, value):
    assert version_test_on_310(ast.parse(test, mode="eval").body) is value


def _fake_rmpp(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in {"rmpp/__init__.py": "", **files}.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text))
    return tmp_path


def test_graph_takes_only_reachable_modules_with_their_parents(tmp_path):
    root = _fake_rmpp(
        tmp_path,
        {
            "rmpp/a.py": "from rmpp.pkg import b\n",
            "rmpp/pkg/__init__.py": "from .c import C\n",
            "rmpp/pkg/b.py": "def f():\n    from rmpp import d\n",
            "rmpp/pkg/c.py": "C = 1\n",
            "rmpp/d.py": "",
            "rmpp/unused.py": "import pandas\n",
        },
    )
    graph = build_graph(_tree("import rmpp.a\n"), root=root)
    assert set(graph.modules) == {
        "rmpp",
        "rmpp.a",
        "rmpp.pkg",
        "rmpp.pkg.b",
        "rmpp.pkg.c",
        "rmpp.d",
    }
    assert list(graph.modules)[0] == "rmpp"
    assert check_libraries(graph) == []


def test_graph_names_a_missing_rmpp_module(tmp_path):
    root = _fake_rmpp(tmp_path, {"rmpp/a.py": "import rmpp.nothere\n"})
    with pytest.raises(BundleError, match=r"rmpp.a, line 1: imports 'rmpp.nothere'"):
        build_graph(_tree("import rmpp.a\n"), root=root)


def test_library_rules_inside_embedded_modules(tmp_path):
    root = _fake_rmpp(
        tmp_path,
        {
            "rmpp/ok.py": "def solve():\n    import highspy\ntry:\n    import cvxpy\n"
            "except ImportError:\n    cvxpy = None\n",
            "rmpp/lazy_pandas.py": "def table():\n    import pandas\n",
            "rmpp/eager_osqp.py": "import osqp\n",
        },
    )
    notes = check_libraries(build_graph(_tree("import rmpp.ok\n"), root=root))
    assert len(notes) == 2 and any("forces the scipy" in n for n in notes)
    with pytest.raises(BundleError, match=r"rmpp/lazy_pandas.py, line 2: imports 'pandas'"):
        check_libraries(build_graph(_tree("import rmpp.lazy_pandas\n"), root=root))
    with pytest.raises(BundleError, match=r"rmpp/eager_osqp.py, line 1: .*solver"):
        check_libraries(build_graph(_tree("import rmpp.eager_osqp\n"), root=root))


def test_embedded_modules_cover_what_the_script_really_imports(tmp_path):
    """Independent oracle: run the tiny experiment and list the rmpp modules it loaded.

    Every module loaded must be embedded; every embedded module not loaded must be
    reachable through a function-level import (it runs only when called).
    """
    graph = build_graph(_tree(TINY.read_text()))
    code = (
        "import sys, runpy\n"
        f"runpy.run_path({str(TINY)!r}, run_name='__main__')\n"
        "print(sorted(m for m in sys.modules if m == 'rmpp' or m.startswith('rmpp.')))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=tmp_path,
        env={**os.environ, "MPLBACKEND": "Agg", "RPS_COMPAT_REAL_TIME": "0"},
    )
    loaded = set(ast.literal_eval(out.stdout.strip().splitlines()[-1]))
    assert loaded <= set(graph.modules)
    lazy = {
        t
        for recs in graph.imports.values()
        for r in recs
        if r.in_function
        for t in (r.module, *(f"{r.module}.{n}" for n in r.names))
    }
    # ... and everything those lazily imported modules import in turn
    frontier = list(lazy)
    while frontier:
        for r in graph.imports.get(frontier.pop(), ()):
            for t in (r.module, *(f"{r.module}.{n}" for n in r.names)):
                if t not in lazy:
                    lazy.add(t)
                    frontier.append(t)
    assert set(graph.modules) - loaded <= lazy


# --------------------------------------------------------------------------- crafted bad inputs


@pytest.mark.parametrize(
    ("script", "match"),
    [
        ("forbidden_highspy.py", r"line 3: imports 'highspy'.*solver the server does not have"),
        ("forbidden_pandas.py", r"line 3: imports 'pandas'.*library list"),
        ("except_star_py311.txt", r"line 10: .except\*. needs Python 3.11.*not parse as.*3.10"),
        ("reads_csv.py", r"line 7: reads 'data.csv' at run time"),
        ("typing_self.py", r"line 3: 'typing.Self' does not exist in Python 3.10"),
        ("no_rps_counterpart.py", r"line 4: imports 'rps_compat.api'"),
    ],
)
def test_bad_inputs_are_refused_with_a_clear_message(script, match, tmp_path):
    with pytest.raises(BundleError, match=match):
        package(BAD / script, verify=False, out_dir=tmp_path)
    assert not any(tmp_path.iterdir())  # nothing half-written


def test_21_robots_are_refused(tmp_path):
    with pytest.raises(BundleError, match=r"scenario_21_robots.toml: .*21 robots.*1 to 20"):
        package(TINY, scenario=BAD / "scenario_21_robots.toml", verify=False)


def test_scenario_read_must_be_embedded(tmp_path):
    exp = tmp_path / "exp.py"
    exp.write_text("from rmpp.scenario import load_scenario\ns = load_scenario('other.toml')\n")
    with pytest.raises(BundleError, match=r"line 2: load_scenario\('other.toml'\)"):
        package(exp, scenario=TINY.with_name("scenario.toml"), verify=False)


@pytest.mark.parametrize(
    ("code", "ok"),
    [
        ("open('log.txt', 'w').write('x')", True),
        ("np.save('poses', a)", True),
        ("json.load(fh)", True),
        ("np.load('table.npy')", False),
        ("Path('m.map').read_text()", False),
        ("Path('scenario.toml').read_text()", True),
        # a plain function of that name (it used to crash the check)
        ("read_text('m.map')", False),
        ("read_bytes('scenario.toml')", True),
        ("open(name)", False),
        ("load_scenario('scenario.toml')", True),
    ],
)
def test_file_read_rule(code, ok):
    tree = _tree(code + "\n")
    if ok:
        checks.check_file_reads(tree, "x.py", {"scenario.toml"})
    else:
        with pytest.raises(BundleError, match="x.py, line 1: reads"):
            checks.check_file_reads(tree, "x.py", {"scenario.toml"})


def test_module_level_only_scan_skips_function_bodies():
    tree = _tree("def load(p):\n    return open(p).read()\n")
    checks.check_file_reads(tree, "m.py", set(), module_level_only=True)
    with pytest.raises(BundleError):
        checks.check_file_reads(
            _tree("DATA = open('d.txt').read()\n"), "m.py", set(), module_level_only=True
        )


def test_python_311_syntax_the_parser_lets_through():
    for src in ("def f(*a: *Ts): pass\n", "x = a[*b]\n", "import enum\nenum.StrEnum\n"):
        with pytest.raises(BundleError, match="3.1"):
            checks.check_python_310(_tree(src), "x.py")


def test_explicit_highs_backend_and_data_paths_are_refused():
    with pytest.raises(BundleError, match="backend='highs'"):
        checks.check_backend(_tree("plan(env, s, g, backend='highs')\n"), "x.py")
    with pytest.raises(BundleError, match="'run.npz'"):
        checks.check_data_files(_tree("np.savez('out/run.npz', a=1)\n"), "x.py")
    assert checks.check_data_files(_tree("np.savez('run.npz', a=1)\n"), "x.py") == ["run.npz"]


def test_robot_bounds_and_slot_warning():
    checks.check_robots(1, "s")
    checks.check_robots(20, "s")
    for n in (0, 21):
        with pytest.raises(BundleError):
            checks.check_robots(n, "s")
    assert checks.duration_note(900.0) is None and checks.duration_note(None) is None
    assert "15-minute" in checks.duration_note(900.5)


# --------------------------------------------------------------------------- report parsing

V2_CLEAN = (
    "Your simulation took approximately 34.35 real seconds to execute.\n"
    "No errors or warnings in your simulation!  Your script will run on the Robotarium!\n"
)
V2_ACT = (
    "Your simulation took approximately 28.51 real seconds to execute.\n"
    "No hard errors detected, your script will run on the Robotarium!\n"
    "WARNING: 10 out of 864 (~1%) timesteps had velocity command(s) exceed actuator "
    "limits.\n"
)
V2_ERR = (
    "Your simulation took approximately 5.00 real seconds to execute.\n"
    "Errors detected, your script will NOT run on the Robotarium!\nErrors:\n"
    "Simulation had 3 time steps where robots were too close (potential collision).\n"
)
V1_CLEAN = (
    "##### DEBUG OUTPUT #####\nYour simulation will take approximately 20 real seconds "
    "when deployed on the Robotarium. \n\nNo errors in your simulation! Acceptance of "
    "your experiment is likely!\n"
)
V1_ERR = V1_CLEAN.replace(
    "No errors in your simulation! Acceptance of your experiment is likely!",
    "\t Simulation had 4 iteration(s) where robots collided.",
)


@pytest.mark.parametrize(
    ("text", "api", "clean", "seconds"),
    [
        (V2_CLEAN, "v2", True, 34.35),
        (V2_ACT, "v2", True, 28.51),  # the actuator warning is a warning, not an error
        (V2_ERR, "v2", False, 5.0),
        (V1_CLEAN, "v1", True, 20.0),
        (V1_ERR, "v1", False, 20.0),
        ("nothing", "v2", False, None),
        (V1_CLEAN, "v2", False, None),
    ],
)
def test_parse_report(text, api, clean, seconds):
    ok, secs, problems = parse_report(text, api)
    assert ok is clean and secs == seconds and bool(problems) is not clean
    for problem in problems:  # every problem says something after its colon
        assert not problem.rstrip().endswith(":"), problem


def test_report_problems_quote_the_report_or_say_what_is_missing():
    _, _, problems = parse_report(V2_ERR, "v2")
    assert problems == [
        "the end-of-script report has errors: Errors detected, your script will NOT run on "
        "the Robotarium!; Simulation had 3 time steps where robots were too close "
        "(potential collision)."
    ]
    odd = "Your simulation took approximately 5.00 real seconds to execute.\n"
    _, _, problems = parse_report(odd, "v2")
    assert problems == [
        "the end-of-script report does not say 'No errors or warnings in your "
        "simulation!' or 'No hard errors detected'"
    ]


def test_actuator_warning_is_counted():
    assert actuator_warning(V2_ACT) == (10, 864)
    assert actuator_warning(V2_CLEAN) is None and actuator_warning(V2_ERR) is None


def test_parse_verdict(tmp_path):
    assert parse_verdict("x\nrmpp mission verdict: satisfied\n") is True
    assert (
        parse_verdict("rmpp mission verdict: satisfied\nrmpp mission verdict: not satisfied\n")
        is False
    )
    assert parse_verdict("no verdict", tmp_path) is None
    (tmp_path / "summary.json").write_text(json.dumps({"satisfied": True}))
    assert parse_verdict("no verdict", tmp_path) is True


# --------------------------------------------------------------------------- the bundle file


def test_bundle_layout_and_manifest_without_verification(tmp_path):
    res = package(TINY, verify=False, out_dir=tmp_path)
    text = (tmp_path / "main.py").read_text()
    assert text == res.text
    ast.parse(text, feature_version=(3, 10))
    m = json.loads((tmp_path / "manifest.json").read_text())
    assert m["bundle_sha256"] == hashlib.sha256((tmp_path / "main.py").read_bytes()).hexdigest()
    scen = TINY.with_name("scenario.toml")
    assert m["scenario_sha256"] == hashlib.sha256(scen.read_bytes()).hexdigest()
    assert m["robots"] == 2 and m["api"] == "v2" and m["verified"] is None
    assert m["estimated_duration_s"] is None and "rmpp.scenario" in m["rmpp_modules"]
    # nothing the script cannot reach (scenario validation does reach the LTL parser,
    # and rmpp.ltl's package imports the stage planner with it)
    assert not {"rmpp.robotarium_mission", "rmpp.visual", "rmpp.runtime"} & set(m["rmpp_modules"])
    assert "rps_compat" not in "".join(
        ln for ln in text.splitlines() if ln.lstrip().startswith(("import ", "from "))
    )
    # Every span of the header's line map holds its original file verbatim.
    lines = text.split("\n")
    for first, last, rel in res.spans:
        if rel.startswith("rmpp/"):
            original = default_root() / rel
            assert "\n".join(lines[first - 1 : last]) == original.read_text().rstrip("\n")


def test_traceback_maps_bundle_lines_to_original_files():
    """An error inside an embedded module, run where rmpp is not importable."""
    probe = DATA / "probe" / "raises.py"
    res = package(probe, verify=False)
    run = verify_bundle(res.text, api="v2", init_draws=1)
    assert run.returncode == 1 and not run.ok
    arena_src = (default_root() / "rmpp" / "arena.py").read_text().split("\n")
    raise_line = next(i for i, ln in enumerate(arena_src, 1) if "must be a positive integer" in ln)
    call_line = next(
        i for i, ln in enumerate(probe.read_text().split("\n"), 1) if "return Arena(0, 3)" in ln
    )
    # The exception hook maps each bundle line to the original file and line...
    assert f"rmpp/arena.py line {raise_line}" in run.stderr
    assert f"probe/raises.py line {call_line}" in run.stderr
    # ...and the traceback itself shows the bundle line with its source text.
    assert "return Arena(0, 3)" in run.stderr
    assert "ValueError: Arena.width must be a positive integer" in run.stderr


def test_cli_refuses_with_status_2(capsys, tmp_path):
    assert cli_main([str(BAD / "forbidden_pandas.py"), "-o", str(tmp_path), "--no-verify"]) == 2
    assert "bundle refused" in capsys.readouterr().err
    assert cli_main([str(TINY), "-o", str(tmp_path), "--no-verify", "--api", "v1"]) == 0
    assert "r.call_at_scripts_end()" in (tmp_path / "main.py").read_text()


_RPS_MODULES = [
    "robotarium",
    "utilities.misc",
    "utilities.controllers",
    "utilities.graph",
    "utilities.transformations",
    "utilities.barrier_certificates",
]


@st.composite
def _import_scripts(draw):
    lines, expected = [], set()
    for _ in range(draw(st.integers(1, 6))):
        mod = draw(st.sampled_from(_RPS_MODULES))
        form = draw(st.sampled_from(["import", "import_as", "from_star", "from_paren"]))
        pad = draw(st.sampled_from(["", "  "]))
        if form == "import":
            lines.append(f"import{pad} rps_compat.{mod}")
            lines.append(f"x = rps_compat.{mod}")
        elif form == "import_as":
            lines.append(f"import rps_compat.{mod} as m{len(lines)}  # rps_compat note")
        elif form == "from_star":
            lines.append(f"from{pad} rps_compat.{mod} import *")
        else:
            from submission.rewrite import RPS_NAMES

            names = sorted(RPS_NAMES["v2"][f"rps.{mod}"])
            a, b = names[0], names[-1]
            lines.append(f"from rps_compat.{mod} import (\n    {a},\n    {b})")
        expected.add(f"rps.{mod}")
    return "\n".join(lines) + "\n", expected


@given(_import_scripts())
def test_rewrite_property_every_form(case):
    src, expected = case
    out = rewrite_rps_compat(src, _tree(src), api="v2", display="x.py")
    tree = _tree(out)  # still valid 3.10
    assert out.count("\n") == src.count("\n")
    mods = {r.module for r in scan_imports(tree)}
    assert mods == expected
    names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    assert "rps_compat" not in names
    assert out.count("# rps_compat note") == src.count("# rps_compat note")


def test_bootstrap_is_stdlib_only_python_310():
    from submission import bootstrap

    src = Path(bootstrap.__file__).read_text()
    tree = _tree(src)
    checks.check_python_310(tree, "bootstrap.py")
    assert {module_origin(r.top) for r in scan_imports(tree)} == {"stdlib"}


@pytest.mark.parametrize(
    ("src", "api", "match"),
    [
        ("from rps_compat.utilities.misc import at_pose\n", "v2", "no 'at_pose' .it is the v1"),
        ("from rps_compat.utilities.misc import create_at_pose\n", "v1", "it is the v2 name"),
        ("from rps_compat.utilities.graph import cycleGL, lineGL\n", "v1", "'cycleGL'"),
        ("from rps_compat.utilities.misc import typo_name\n", "v2", "no 'typo_name';"),
    ],
)
def test_names_missing_from_the_generations_rps_are_refused(src, api, match):
    with pytest.raises(BundleError, match=match):
        rewrite_rps_compat(src, _tree(src), api=api, display="x.py")


def test_valid_names_pass():
    src = (
        "from rps_compat.utilities.misc import create_at_pose, generate_initial_poses\n"
        "from rps_compat.utilities.controllers import create_si_to_uni_dynamics\n"
    )
    out = rewrite_rps_compat(src, _tree(src), api="v2", display="x.py")
    assert out == src.replace("rps_compat.", "rps.")  # the names kept, only the package
    compile(out, "x.py", "exec")


def test_rps_name_table_exists_in_the_simulator():
    """Every name the table promises is served by rps_compat (which serves both)."""
    import importlib

    from submission.rewrite import RPS_NAMES

    for gen, modules in RPS_NAMES.items():
        for mod, names in modules.items():
            if mod == "rps.utilities.barrier_certificates2":
                continue  # needs quadprog upstream; rps_compat does not provide it
            sim = importlib.import_module("rps_compat" + mod[3:])
            missing = {n for n in names if not hasattr(sim, n)}
            assert not missing, (gen, mod, missing)


def test_the_packagers_name_table_is_rps_compats():
    """One source: what a script may import is what rps_compat's tables say the server has."""
    from rps_compat import _star
    from submission.rewrite import RPS_MODULES, RPS_NAMES

    for gen in ("v1", "v2"):
        assert set(RPS_NAMES[gen]) <= RPS_MODULES[gen]
        for key, per in _star.PUBLIC.items():
            mod = f"rps.{key}"
            if not per[gen]:
                assert mod not in RPS_NAMES[gen]  # no such module in this generation
                continue
            # a star import's names (own and imported) can all be imported by name
            assert set(_star.star_names(mod, gen)) <= RPS_NAMES[gen][mod], (gen, mod)
            assert set(per[gen]) <= RPS_NAMES[gen][mod]
    # a fact only the appendix of robotarium_api.md holds: v2's barrier module imports
    # the transformation maps, so a script may import them from there
    src = "from rps_compat.utilities.barrier_certificates import create_uni_to_si_mapping\n"
    rewrite_rps_compat(src, _tree(src), api="v2", display="x.py")
    with pytest.raises(BundleError, match="has no 'create_uni_to_si_mapping' .it is the v2 name"):
        rewrite_rps_compat(src, _tree(src), api="v1", display="x.py")


def test_a_refusal_lists_the_modules_own_names_not_its_imports():
    src = "from rps_compat.utilities.misc import typo_name\n"
    with pytest.raises(BundleError) as err:
        rewrite_rps_compat(src, _tree(src), api="v2", display="x.py")
    listed = str(err.value).split("; it has ")[1].split(", ")
    from rps_compat._star import PUBLIC

    assert listed == sorted(PUBLIC["utilities.misc"]["v2"])


# --------------------------------------------------------------------------- fault injection


@pytest.mark.parametrize(
    "src",
    [
        "from rps_compat import faults\n",
        "from rps_compat import robotarium, faults\n",
        "import rps_compat.faults\n",
        "import rps_compat.faults as f\n",
        "from rps_compat.faults import attach, profile\n",
        "import rps_compat\nrps_compat.faults.attach(r, p)\n",
    ],
)
def test_fault_injection_never_reaches_a_bundle(src):
    with pytest.raises(BundleError, match=r"x\.py, line \d: uses rps_compat\.faults") as info:
        rewrite_experiment(src, _tree(src), api="v2", display="x.py")
    assert "on the Robotarium the robots are real" in str(info.value)
    assert "RPS_COMPAT_FAULTS" in str(info.value)


def test_packager_refuses_a_script_that_injects_faults(tmp_path):
    script = tmp_path / "experiment.py"
    script.write_text(
        "import rps_compat.robotarium as robotarium\n"
        "from rps_compat import faults\n"
        "r = robotarium.Robotarium(number_of_robots=1, skip_initialization=True)\n"
        "faults.attach(r, faults.profile('testbed'))\n"
        "r.debug()\n"
    )
    with pytest.raises(BundleError, match=r"experiment\.py, line 2: uses rps_compat\.faults"):
        package(script, verify=False)


def test_verification_environment_drops_fault_injection(monkeypatch, tmp_path):
    from submission import verify

    monkeypatch.setenv("RPS_COMPAT_FAULTS", "stop=0@0")
    env = verify._config_env("v1", [], tmp_path / "main.py", 1)
    assert "RPS_COMPAT_FAULTS" not in env and env["RPS_COMPAT_SEED"] == "1"


def test_verification_run_ignores_rps_compat_faults(monkeypatch, tmp_path):
    # With the variable leaking into the run, robot 0 would stop at once and the
    # report would end with an "injected faults" line.
    script = tmp_path / "experiment.py"
    script.write_text(
        "import numpy as np\n"
        "import rps_compat.robotarium as robotarium\n"
        "r = robotarium.Robotarium(1, False, False, np.array([[0.0], [0.0], [0.0]]))\n"
        "for _ in range(30):\n"
        "    r.get_poses()\n"
        "    r.set_velocities(np.arange(1), np.array([[0.1], [0.0]]))\n"
        "    r.step()\n"
        "print('moved', r.poses[0, 0] > 0.05)\n"
        "r.call_at_scripts_end()\n"
    )
    res = package(script, verify=False, api="v1")
    monkeypatch.setenv("RPS_COMPAT_FAULTS", "stop=0@0")
    run = verify_bundle(res.text, api="v1", require_verdict=False, init_draws=0)
    assert run.ok, run.problems
    assert "moved True" in run.stdout
    assert "injected faults" not in run.stdout and "RPS_COMPAT_FAULTS" not in run.stderr


def test_rmpp_bundle_says_what_a_user_needs_and_keeps_details_behind_verbose(tmp_path, capsys):
    from rmpp.cli import main as rmpp_main

    exp = Path(__file__).resolve().parents[1] / "experiments" / "thesis_5_1"
    out = tmp_path / "b"
    assert rmpp_main(["bundle", str(exp), "--no-verify", "-o", str(out)]) == 0
    plain = capsys.readouterr().out.splitlines()
    notes = json.loads((out / "manifest.json").read_text())["notes"]
    assert notes, "the thesis 5.1 bundle records notes (its optional solver imports)"
    assert plain == [
        f"wrote {out / 'main.py'} (upload this file) and {out / 'manifest.json'}",
        "  not verified (API v2, 2 robots): no duration estimate for the upload form",
        f"  {len(notes)} notes for the record in manifest.json (nothing to do; --verbose "
        "prints them)",
    ]
    assert rmpp_main(["bundle", str(exp), "--no-verify", "-o", str(out), "--verbose"]) == 0
    verbose = capsys.readouterr().out
    assert all(f"  note: {n}" in verbose.splitlines() for n in notes)
    assert "embedded modules: rmpp, " in verbose and "sha256 " in verbose
