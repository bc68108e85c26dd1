"""Hostile formulas: deep, long or foreign input is handled or refused with the limit named."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpp import boolean
from rmpp.boolean import parse_boolean, to_cnf
from rmpp.cli import main
from rmpp.errors import FormulaError, ScenarioError
from rmpp.logic import evaluate, to_str
from rmpp.ltl import parse_ltl, translate
from rmpp.ltl import parser as ltl_parser
from rmpp.ltl.ast import And, Atom, Finally, Globally, Next, Not, Or, Release, Until, chain
from rmpp.ltl.ast import to_str as ltl_str
from rmpp.ltl.trace import check_trace
from rmpp.scenario import scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]
#: An experiment to bundle the hostile scenarios with (``rmpp bundle --scenario``).
EXPERIMENT = ROOT / "experiments" / "thesis_5_1"


def _scenario(kind: str, formula: str) -> dict:
    return {
        "name": "hostile",
        "robots": [[0, 0], [3, 0]],
        "grid": {"width": 4, "height": 2},
        "zones": {"rows": [[1, 1, "b", 0.9], [2, 1, "c", 0.9]]},
        "mission": {"kind": kind, "formula": formula},
    }


def _load_error(kind: str, formula: str) -> str:
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(_scenario(kind, formula), source="hostile.toml")
    msg = str(err.value)
    assert "hostile.toml" in msg and "mission.formula" in msg
    assert len(msg) < 1500  # a window of the formula, not all of it
    return msg


DEEP_BOOLEAN = "(" * 200 + "b" + ")" * 200
DEEP_F = "F(" * 150 + "b" + ")" * 150
CHAINED_X = "X " * 1200 + "b"
LONG_AND = " & ".join("bc"[i % 2] for i in range(1500))


def test_a_boolean_goal_200_parentheses_deep_names_the_limit():
    msg = _load_error("boolean", DEEP_BOOLEAN)
    assert f"parentheses nested more than {boolean.MAX_DEPTH} deep (the limit)" in msg


def test_ltl_with_150_nested_f_names_the_limit():
    msg = _load_error("ltl", DEEP_F)
    assert f"parentheses nested more than {ltl_parser.MAX_DEPTH} deep (the limit)" in msg


def test_ltl_with_1200_chained_x_names_the_limit():
    msg = _load_error("ltl", CHAINED_X)
    assert f"nests operators more than {ltl_parser.MAX_DEPTH} deep (the limit" in msg


def test_right_nested_until_and_implication_chains_name_the_limit():
    for op in (" U ", " R ", " -> ", " <-> "):
        msg = _load_error("ltl", op.join("bc"[i % 2] for i in range(300)))
        assert "deep (the limit" in msg or "too large" in msg, op


@pytest.mark.parametrize("kind", ["boolean", "ltl"])
def test_a_1500_term_conjunction_loads(kind):
    s = scenario_from_dict(_scenario(kind, LONG_AND), source="long.toml")
    assert s.mission.formula == LONG_AND


def test_a_1500_term_ltl_conjunction_is_shallow_and_translates():
    f = parse_ltl(
        " & ".join(f"F {'bcdefg'[i % 6]}" if i % 2 else "bcdefg"[i % 6] for i in range(1500))
    )
    assert ltl_parser.check_depth(f) <= 14
    a = translate(f)
    assert a.n_states >= 1


def test_too_long_formulas_name_the_limit():
    text = " & ".join(["b"] * 6000)
    assert "characters long; the limit is 20,000" in _load_error("ltl", text)
    assert "characters long; the limit is 20,000" in _load_error("boolean", text)


def test_an_iff_chain_is_refused_before_it_explodes():
    text = " <-> ".join("bc"[i % 2] for i in range(40))
    assert "too large once '<->' is expanded" in _load_error("boolean", text)
    assert "too large once '<->' is expanded" in _load_error("ltl", text)


def test_long_negation_and_implication_chains_are_loops():
    assert parse_boolean("!" * 1501 + "b") == parse_boolean("!b")
    f = parse_boolean(" -> ".join(["b"] * 749 + ["c"] * 750 + ["d"]))  # = !b | !c | d
    for bits in itertools.product([False, True], repeat=3):
        active = {z for z, on in zip("bcd", bits) if on}
        assert evaluate(f, active) == (not bits[0] or not bits[1] or bits[2])


@pytest.mark.parametrize(
    ("formula", "words"),
    [
        ("b W c", "weak until 'W' is not supported"),
        ("(b W c) & F d", "weak until 'W' is not supported"),
        ("b M c", "strong release 'M' is not supported"),
        ("b V c", "'V' (release in some tools) is not an operator"),
    ],
)
def test_unsupported_ltl_operators_say_so(formula, words):
    msg = _load_error("ltl", formula.replace("d", "c"))
    assert words in msg


def test_w_and_m_are_still_zones_where_an_operand_is_expected():
    assert parse_ltl("F W & G m") == And(Finally(Atom("w")), Globally(Atom("m")))


def test_temporal_operators_in_a_boolean_goal_say_so():
    msg = _load_error("boolean", "b U c")
    assert "'U' is a temporal (LTL) operator" in msg and "mission kind 'ltl'" in msg


def test_an_automaton_too_large_to_build_names_the_limit():
    f = parse_ltl(" & ".join(f"F {c}" for c in "bcdefghijkl"))  # 2^11 products
    with pytest.raises(FormulaError, match="automaton is too large to build"):
        translate(f)


def test_formulas_built_in_code_meet_the_depth_limit():
    f = Atom("b")
    for _ in range(100):
        f = Next(f)
    with pytest.raises(FormulaError, match="deep"):
        translate(f)


def _write(tmp_path, kind: str, formula: str):
    path = tmp_path / "hostile.toml"
    path.write_text(
        'name = "hostile"\nrobots = [[0, 0], [3, 0]]\n[grid]\nwidth = 4\nheight = 2\n'
        '[zones]\nrows = [[1, 1, "b", 0.9], [2, 1, "c", 0.9]]\n'
        f'[mission]\nkind = "{kind}"\nformula = "{formula}"\n'
    )
    return path


@pytest.mark.parametrize(
    ("kind", "formula", "words"),
    [
        ("boolean", DEEP_BOOLEAN, "parentheses nested more than 64 deep"),
        ("ltl", DEEP_F, "parentheses nested more than 64 deep"),
        ("ltl", CHAINED_X, "nests operators more than 64 deep"),
        ("ltl", "b W c", "weak until 'W' is not supported"),
    ],
)
@pytest.mark.parametrize("command", ["plan", "run", "bundle"])
def test_the_cli_reports_hostile_formulas_in_a_few_lines(
    tmp_path, capsys, kind, formula, words, command
):
    """``rmpp plan``, ``run`` and ``bundle`` refuse it: status 2, one message line naming
    the file, the field and the limit (then at most the formula's window and a caret)."""
    path = _write(tmp_path, kind, formula)
    args = [command, str(path)]
    if command == "run":
        args += ["--out", str(tmp_path / "o"), "--no-video"]
    elif command == "bundle":
        args = [command, str(EXPERIMENT), "--scenario", str(path), "--no-verify"]
        args += ["-o", str(tmp_path / "b")]
    assert main(args) == 2
    captured = capsys.readouterr()
    err = captured.err
    assert "Traceback" not in err + captured.out and "RecursionError" not in err
    lines = err.strip().splitlines()
    assert len(lines) <= 3, err
    assert words in lines[0] and "hostile.toml" in lines[0] and "mission.formula" in lines[0]
    if len(lines) > 1:  # the window of the formula where it goes wrong, and a caret
        assert lines[-1].strip() == "^"
    if command == "bundle":
        assert lines[0].startswith("bundle refused: cannot embed the scenario: ")
        assert not (tmp_path / "b").exists()  # nothing written


def test_bundle_refuses_a_hostile_formula_from_the_shell(tmp_path):
    """The real command line: exit status 2 and no traceback (not only ``main``)."""
    path = _write(tmp_path, "boolean", DEEP_BOOLEAN)
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    cmd = [sys.executable, "-m", "rmpp", "bundle", str(EXPERIMENT), "--scenario", str(path)]
    proc = subprocess.run(
        [*cmd, "--no-verify", "-o", str(tmp_path / "b")],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "parentheses nested more than 64 deep" in proc.stderr


def test_bundle_takes_a_1500_term_conjunction(tmp_path, capsys):
    """Within the limits: a long flat chain is embedded like any formula."""
    folder = tmp_path / "s"
    folder.mkdir()
    path = _write(folder, "boolean", LONG_AND).rename(folder / "scenario.toml")
    out = tmp_path / "b"
    args = ["bundle", str(EXPERIMENT), "--scenario", str(path), "--no-verify", "-o", str(out)]
    assert main(args) == 0, capsys.readouterr().err
    assert LONG_AND in (out / "main.py").read_text()


@pytest.mark.parametrize("kind", ["boolean", "ltl"])
def test_the_cli_plans_a_1500_term_conjunction(tmp_path, capsys, kind):
    path = _write(tmp_path, kind, LONG_AND if kind == "boolean" else f"F({LONG_AND})")
    assert main(["plan", str(path)]) == 0
    out = capsys.readouterr().out
    assert "Traceback" not in out


# -- Hypothesis: deep and long formulas round-trip ---------------------------------

LEAVES = st.sampled_from([Atom(z) for z in "bcde"])


@st.composite
def deep_ltl(draw, depth: int = 60):
    """A spine of ``depth`` operators (every kind), with chains hanging off it."""
    f = draw(LEAVES)
    for _ in range(draw(st.integers(0, depth))):
        kind = draw(st.sampled_from(["unary", "binary", "chain"]))
        if kind == "unary":
            f = draw(st.sampled_from([Not, Next, Finally, Globally]))(f)
        elif kind == "binary":
            op = draw(st.sampled_from([And, Or, Until, Release]))
            g = draw(LEAVES)
            f = op(f, g) if draw(st.booleans()) else op(g, f)
        else:
            node = draw(st.sampled_from([And, Or]))
            parts = draw(st.lists(LEAVES, min_size=1, max_size=6))
            parts.insert(draw(st.integers(0, len(parts))), f)
            f = chain(node, parts)
    return f


@settings(max_examples=30, deadline=None)
@given(deep_ltl())
def test_deep_ltl_formulas_print_and_parse_back(f):
    try:
        ltl_parser.check_depth(f)
    except FormulaError:  # deeper than the limit: the parser would refuse the text too
        with pytest.raises(FormulaError, match="the limit"):
            parse_ltl(ltl_str(f))
        return
    assert parse_ltl(ltl_str(f)) == f


@settings(max_examples=40, deadline=None)
@given(st.lists(LEAVES, min_size=1, max_size=3000), st.sampled_from([And, Or]))
def test_long_chains_print_parse_and_keep_their_meaning(parts, node):
    f = chain(node, parts)
    g = parse_ltl(ltl_str(f))
    assert g == f
    for word in ([frozenset("b")], [frozenset("bcde")], [frozenset()]):
        want = all if node is And else any
        assert check_trace(g, word) == want(p.name in word[0] for p in parts)


@st.composite
def deep_boolean(draw, depth: int = 60):
    """Boolean goal text with ``depth`` nested parentheses and operators."""
    text = draw(st.sampled_from("bcd"))
    for _ in range(draw(st.integers(0, depth))):
        op = draw(st.sampled_from([" & ", " | ", " -> "]))  # '<->' chains: tested above
        other = draw(st.sampled_from(["b", "!c", "d", "(b | c)"]))
        neg = "!" * draw(st.integers(0, 3))
        text = f"{neg}({text}{op}{other})" if draw(st.booleans()) else f"{other}{op}({text})"
    return text


@settings(max_examples=25, deadline=None)
@given(deep_boolean(depth=50))
def test_deep_boolean_goals_parse_print_back_and_keep_their_meaning(text):
    try:
        f = parse_boolean(text)
    except FormulaError as exc:  # only the documented limits may refuse it
        assert "the limit" in str(exc)
        return
    g = parse_boolean(to_str(f))
    cnf = to_cnf(f)
    for bits in itertools.product([False, True], repeat=3):
        active = {z for z, on in zip("bcd", bits) if on}
        assert evaluate(g, active) == evaluate(f, active)
        if not cnf.aux:  # distributed: equivalent on the zones
            holds = all(any((v in active) == pos for v, pos in c) for c in cnf.clauses)
            assert holds == evaluate(f, active)


def test_ltl_chains_are_balanced_trees():
    parts = [Atom(z) for z in "bcdebcd"]
    assert parse_ltl("b & c & d & e & b & c & d") == chain(And, parts)
    assert parse_ltl("b | c | d | e") == Or(Or(parts[0], parts[1]), Or(parts[2], parts[3]))
    assert parse_ltl("b & c & d") == And(And(parts[0], parts[1]), parts[2])  # as before
