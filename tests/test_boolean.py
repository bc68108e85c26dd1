"""Boolean goal parser and CNF: known answers, error columns, and CNF equivalence."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rmpp.boolean import parse_boolean, to_cnf, to_nnf, zone_polarity
from rmpp.errors import FormulaError
from rmpp.logic import FALSE, TRUE, And, Formula, Not, Or, Var, evaluate, to_str, variables

b, c, d = Var("b"), Var("c"), Var("d")


@pytest.mark.parametrize(
    "text, expected",
    [
        ("b", b),
        ("B & !C", And((b, Not(c)))),
        ("b | c & d", Or((b, And((c, d))))),  # & binds tighter than |
        ("!b & c", And((Not(b), c))),  # ! binds tightest
        ("b -> c", Or((Not(b), c))),
        ("b -> c -> d", Or((Not(b), Not(c), d))),  # right-associative
        ("(b | c) & d", And((Or((b, c)), d))),
        ("true & b", b),
        ("false | b", b),
        ("TRUE", TRUE),
        ("b && c || d", Or((And((b, c)), d))),
        ("!!b", b),
    ],
)
def test_parse_known(text, expected):
    assert parse_boolean(text) == expected


def test_iff_truth_table():
    f = parse_boolean("b <-> c")
    for vb, vc in itertools.product([False, True], repeat=2):
        active = {z for z, v in (("b", vb), ("c", vc)) if v}
        assert evaluate(f, active) == (vb == vc)


def test_names_resolve_to_letters():
    f = parse_boolean("green & !blue", {"green": "b", "blue": "c", "b": "b", "c": "c"})
    assert f == And((b, Not(c)))


@pytest.mark.parametrize(
    "text, column, words",
    [
        ("b & & c", 5, "unexpected '&'"),
        ("b & (c | a)", 10, "reserved for obstacles"),
        ("(b | c", 7, "expected ')'"),
        ("b c", 3, "unexpected 'c'"),
        ("b & e", 5, "not defined"),
        ("b $ c", 3, "unexpected character"),
        ("", 1, "empty"),
        ("b &", 4, "formula ends"),
        ("bee", 1, "unknown zone"),
    ],
)
def test_errors_have_columns(text, column, words):
    with pytest.raises(FormulaError) as ei:
        parse_boolean(text, ["b", "c", "d"])
    assert ei.value.column == column
    assert words in str(ei.value)


def test_error_message_points_at_column():
    with pytest.raises(FormulaError) as ei:
        parse_boolean("b & a")
    lines = str(ei.value).splitlines()
    assert lines[-1].index("^") == lines[-2].index("a")


def test_polarity():
    assert zone_polarity(parse_boolean("b & !c & (d | !d)")) == {"b": "pos", "c": "neg"}
    assert zone_polarity(parse_boolean("b <-> c")) == {"b": "both", "c": "both"}
    assert zone_polarity(parse_boolean("b -> c")) == {"b": "neg", "c": "pos"}


# --- random formulas -------------------------------------------------------------

letters = st.sampled_from(["b", "c", "d", "e"])
formulas = st.recursive(
    st.one_of(letters.map(Var), st.sampled_from([TRUE, FALSE])),
    lambda inner: st.one_of(
        inner.map(lambda f: Not(f)),
        st.lists(inner, min_size=2, max_size=3).map(lambda xs: And(tuple(xs))),
        st.lists(inner, min_size=2, max_size=3).map(lambda xs: Or(tuple(xs))),
    ),
    max_leaves=12,
)


def _assignments(zs):
    for bits in itertools.product([False, True], repeat=len(zs)):
        yield {z for z, v in zip(zs, bits) if v}


def _cnf_holds(cnf, active_vars):
    return all(any((v in active_vars) == pos for v, pos in cl) for cl in cnf.clauses)


@given(formulas)
def test_nnf_and_to_str_roundtrip(f: Formula):
    zs = sorted(variables(f))
    g = to_nnf(f)
    h = parse_boolean(to_str(f))
    for a in _assignments(zs):
        assert evaluate(g, a) == evaluate(f, a) == evaluate(h, a)


@given(formulas, st.sampled_from([256, 1]))
def test_cnf_equivalent_on_zones(f: Formula, limit: int):
    """Every zone assignment satisfies f iff some aux assignment satisfies the CNF."""
    cnf = to_cnf(f, max_clauses=limit)
    zs = sorted(variables(f))
    assert set(cnf.zones) <= set(zs)
    for a in _assignments(zs):
        sat = any(_cnf_holds(cnf, a | aux) for aux in _assignments(list(cnf.aux)))
        assert sat == evaluate(f, a)


def test_cnf_is_linear_with_aux():
    # (b1 & c1) | (b2 & c2) | ... distributes into 2^n clauses; the aux form stays linear
    parts = [f"({x} & {y})" for x, y in zip("bcdefghij", "klmnopqrs")]
    f = parse_boolean(" | ".join(parts))
    cnf = to_cnf(f, max_clauses=64)
    assert cnf.aux
    assert len(cnf.clauses) <= 3 * len(parts) + 1
    small = to_cnf(parse_boolean("(b & c) | d"))
    assert not small.aux and set(small.clauses) == {
        (("b", True), ("d", True)),
        (("c", True), ("d", True)),
    }
