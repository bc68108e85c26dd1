"""Trace checker: hand-checked answers under the stay-put semantics."""

from __future__ import annotations

import pytest

from rmpp.ltl import check_trace
from rmpp.ltl.trace import evaluate_positions

THESIS_1 = "F(d & F(c)) & (!d U c) & !(b & c & d)"
THESIS_2 = "G(c) & d & X(b)"


@pytest.mark.parametrize(
    "formula, trace, expected",
    [
        ("b", [{"b"}], True),
        ("b", [set(), {"b"}], False),
        ("X b", [set(), {"b"}], True),
        ("X b", [{"b"}], True),  # stay-put: the last observation repeats
        ("X X b", [set(), {"b"}], True),
        ("X !b", [{"b"}], False),
        ("F b", [set(), set(), {"b"}], True),
        ("F b", [{"b"}, set()], True),
        ("G F b", [{"b"}, set()], False),  # after the end b never holds again
        ("F G b", [set(), {"b"}], True),
        ("G b", [{"b"}, {"b", "c"}], True),
        ("G b", [{"b"}, {"c"}], False),
        ("b U c", [{"b"}, {"b"}, {"c"}], True),
        ("b U c", [{"b"}, {"b"}], False),  # c never comes
        ("b U c", [{"c"}], True),
        ("b R c", [{"c"}, {"c"}], True),  # c forever releases nothing needed
        ("b R c", [{"c"}, set()], False),
        ("b R c", [{"c"}, {"b", "c"}, set()], True),
        ("b -> X c", [set(), set()], True),
        ("b <-> c", [{"b", "c"}], True),
        ("b <-> c", [{"b"}], False),
        (THESIS_1, [{"c"}, {"d"}, {"c"}], True),
        (THESIS_1, [{"c", "d"}], True),
        (THESIS_1, [{"d"}, {"c"}], False),
        (THESIS_1, [{"b", "c", "d"}, {"c"}], False),
        (THESIS_1, [{"c"}, {"d"}], False),  # no c after d
        (THESIS_2, [{"c", "d"}, {"b", "c"}], True),
        (THESIS_2, [{"c", "d"}, {"b"}], False),
        (THESIS_2, [{"c", "d"}, {"b", "c"}, {"c"}], True),
        (THESIS_2, [{"c", "d"}], False),
        ("true", [set()], True),
        ("false", [set()], False),
    ],
)
def test_known_answers(formula, trace, expected):
    assert check_trace(formula, trace) is expected


def test_positions_are_suffix_truths():
    from rmpp.ltl import parse_ltl

    f = parse_ltl("F b")
    assert evaluate_positions(f, [set(), {"b"}, set()]) == [True, True, False]


def test_letters_are_case_insensitive_and_empty_trace_rejected():
    assert check_trace("F B", [set(), {"B"}])
    with pytest.raises(ValueError):
        check_trace("b", [])
