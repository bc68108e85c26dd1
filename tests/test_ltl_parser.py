"""LTL parser: precedence, spellings, round trips and error columns."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from ltl_helpers import formulas

from rmpp.environment import Environment
from rmpp.errors import FormulaError
from rmpp.ltl import parse_ltl
from rmpp.ltl.ast import (
    FALSE,
    TRUE,
    And,
    Atom,
    Finally,
    Globally,
    Iff,
    Implies,
    Next,
    Not,
    Or,
    Release,
    Until,
    to_str,
)

b, c, d = Atom("b"), Atom("c"), Atom("d")


@pytest.mark.parametrize(
    "text, expected",
    [
        ("b", b),
        ("B", b),
        ("true", TRUE),
        ("FALSE", FALSE),
        ("!b & c", And(Not(b), c)),
        ("b & c | d", Or(And(b, c), d)),
        ("b | c & d", Or(b, And(c, d))),
        ("b -> c -> d", Implies(b, Implies(c, d))),
        ("b -> c <-> d", Iff(Implies(b, c), d)),
        ("b <-> c <-> d", Iff(Iff(b, c), d)),
        ("b U c U d", Until(b, Until(c, d))),
        ("b R c U d", Release(b, Until(c, d))),
        ("!d U c", Until(Not(d), c)),
        ("b & c U d", And(b, Until(c, d))),
        ("F b U c", Until(Finally(b), c)),
        ("X !b", Next(Not(b))),
        ("G F b", Globally(Finally(b))),
        ("GFb", Globally(Finally(b))),
        ("GF b", Globally(Finally(b))),
        ("[]<>b", Globally(Finally(b))),
        ("~b && c || d => b", Implies(Or(And(Not(b), c), d), b)),
        ("F(d & F(c)) & (!d U c)", And(Finally(And(d, Finally(c))), Until(Not(d), c))),
        ("G(c) & d & X(b)", And(And(Globally(c), d), Next(b))),
    ],
)
def test_precedence_and_spellings(text, expected):
    assert parse_ltl(text) == expected


@pytest.mark.parametrize(
    "text, column, words",
    [
        ("F(a)", 3, "reserved for obstacles"),
        ("b &", 4, "operand"),
        ("(b", 3, "expected ')'"),
        ("b)", 2, "unmatched ')'"),
        ("b c", 3, "unexpected 'c'"),
        ("b $ c", 3, "unexpected character"),
        ("", 1, "empty"),
        ("door", 1, "unknown zone 'door'"),
        ("b U", 4, "operand"),
        ("F(b & e)", 7, "not defined in this scenario"),
    ],
)
def test_errors_point_at_the_column(text, column, words):
    with pytest.raises(FormulaError) as info:
        parse_ltl(text, zones="bcd")
    assert info.value.column == column
    assert words in info.value.message
    assert "^" in str(info.value)


def test_zone_names_from_environment():
    env = Environment(2, 1, np.zeros((1, 2, 2)), np.zeros((1, 2)), zone_names=("kitchen", "dock"))
    assert parse_ltl("F kitchen & G !dock", env) == And(Finally(b), Globally(Not(c)))
    assert parse_ltl("F B", env) == Finally(b)
    with pytest.raises(FormulaError, match="not defined"):
        parse_ltl("F d", env)


def test_non_string_is_rejected():
    with pytest.raises(FormulaError):
        parse_ltl(3)  # type: ignore[arg-type]


@settings(max_examples=300)
@given(formulas(4))
def test_printing_round_trips(f):
    assert parse_ltl(to_str(f)) == f
