"""External oracles: Debian ``lbt`` (automata languages) and ``flloat`` (finite traces).

* ``lbt`` translates the same formula independently (Gerth-Peled-Vardi
  construction); both automata must agree on random lasso words
  ``u v^omega`` with ``|u| <= 3`` and ``|v| <= 3`` (so not only the stay-put
  words ``|v| = 1``).  Skipped only when the ``lbt`` executable is absent
  (``make test`` installs it).
* ``flloat`` evaluates LTLf (finite traces).  Under the stay-put semantics
  every ``X psi`` is rewritten as ``X psi | (!X(true) & psi)`` (strong X is
  false at the last position; stay-put looks at the last observation again),
  after which the two agree on every finite trace; checked against both our
  trace checker and our automata.
"""

from __future__ import annotations

import subprocess
from functools import cache

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from ltl_helpers import LETTERS, ZONES, conj, formulas

from rmpp.ltl import check_trace, translate
from rmpp.ltl.ast import (
    BINARY,
    LTL,
    UNARY,
    And,
    Atom,
    Const,
    Finally,
    Globally,
    Iff,
    Implies,
    Next,
    Not,
    Or,
    Release,
    Until,
)
from rmpp.ltl.lbt import lbt_available, lbt_translate

WORDS = st.lists(st.sampled_from(LETTERS), min_size=0, max_size=3)
LOOPS = st.lists(st.sampled_from(LETTERS), min_size=1, max_size=3)

needs_lbt = pytest.mark.skipif(
    not lbt_available(),
    reason="Debian 'lbt' is not installed (apt-get install lbt; make test does)",
)


@cache
def _lbt_or_none(f: LTL):
    try:
        return lbt_translate(f, ZONES, timeout_s=10)
    except subprocess.TimeoutExpired:
        return None


def _lbt(f: LTL):
    """lbt's automaton; formulas on which lbt itself blows up are not examples."""
    aut = _lbt_or_none(f)
    assume(aut is not None)
    return aut


def _agree_on_lassos(f: LTL, lassos) -> None:
    """Our automaton and lbt's accept the same lasso words ``prefix loop^omega``."""
    ours, theirs = translate(f), _lbt(f)
    for prefix, loop in lassos:
        assert ours.accepts_lasso(prefix, loop) == theirs.accepts_lasso(prefix, loop), (
            str(f),
            prefix,
            loop,
        )


@needs_lbt
@settings(max_examples=250)
@given(
    st.integers(1, 4).flatmap(formulas), st.lists(st.tuples(WORDS, LOOPS), min_size=6, max_size=6)
)
def test_languages_agree_with_lbt(f, lassos):
    _agree_on_lassos(f, lassos)


@needs_lbt
@pytest.mark.parametrize(
    "text",
    [
        "F(b & F(c & F(d & F e)))",
        "F b & F c & F d & F e",
        "b U (c U (d U e))",
        "G F b & G F c & G F d & G F e",
        "F(d & F(c)) & (!d U c) & !(b & c & d)",
        "G(c) & d & X(b)",
        "G(b -> F c) & G(c -> F d)",
    ],
)
def test_no_larger_than_lbt(text):
    from rmpp.ltl import parse_ltl

    f = parse_ltl(text)
    ours, theirs = translate(f), lbt_translate(f, "bcde")
    assert ours.n_states <= theirs.n_states


def _x_rewrite(f: LTL) -> LTL:
    """``X psi`` -> ``X psi | (!X(true) & psi)``, recursively."""
    if isinstance(f, Next):
        inner = _x_rewrite(f.arg)
        return Or(Next(inner), And(Not(Next(Const(True))), inner))
    if isinstance(f, UNARY):
        return type(f)(_x_rewrite(f.arg))
    if isinstance(f, BINARY):
        return type(f)(_x_rewrite(f.left), _x_rewrite(f.right))
    return f


def _flloat_text(f: LTL) -> str:
    if isinstance(f, Const):
        return "true" if f.value else "false"
    if isinstance(f, Atom):
        return f.name
    sym = {Not: "!", Next: "X", Finally: "F", Globally: "G"}
    if type(f) in sym:
        return f"{sym[type(f)]}({_flloat_text(f.arg)})"
    sym2 = {And: "&", Or: "|", Implies: "->", Iff: "<->", Until: "U", Release: "R"}
    return f"({_flloat_text(f.left)} {sym2[type(f)]} {_flloat_text(f.right)})"


@cache
def _flloat(f: LTL):
    from flloat.parser.ltlf import LTLfParser

    return LTLfParser()(_flloat_text(_x_rewrite(f)))


TRACES = st.lists(st.sampled_from(LETTERS), min_size=1, max_size=5)


@settings(max_examples=250)
@given(st.integers(1, 5).flatmap(formulas), st.lists(TRACES, min_size=6, max_size=6))
def test_trace_checker_and_automata_agree_with_flloat(f, traces):
    pytest.importorskip("flloat")
    ref = _flloat(f)
    aut = translate(f)
    for trace in traces:
        expected = ref.truth([{z: z in o for z in ZONES} for o in trace], 0)
        assert check_trace(f, trace) == expected, (str(f), trace)
        assert aut.accepts_stay_put(trace) == expected, (str(f), trace)


def _patterns(sub):
    """Mission-like building blocks, where the translator's GF rewriting acts."""
    return st.one_of(
        st.builds(lambda a: Globally(Finally(a)), sub),
        st.builds(Finally, sub),
        st.builds(lambda a, z: Globally(Implies(a, Finally(z))), sub, sub),
        st.builds(lambda a: Finally(Globally(a)), sub),
        st.builds(lambda a: Next(Finally(a)), sub),
        st.builds(Until, sub, sub),
        st.builds(Globally, sub),
    )


MISSIONS = st.lists(_patterns(formulas(1)), min_size=1, max_size=4).map(
    lambda parts: parts[0] if len(parts) == 1 else conj(parts)
)


@needs_lbt
@settings(max_examples=150)
@given(MISSIONS, st.lists(st.tuples(WORDS, LOOPS), min_size=6, max_size=6))
def test_mission_patterns_agree_with_lbt(f, lassos):
    _agree_on_lassos(f, lassos)


@settings(max_examples=150)
@given(MISSIONS, st.lists(TRACES, min_size=6, max_size=6))
def test_mission_patterns_agree_with_trace_checker(f, traces):
    aut = translate(f)
    for trace in traces:
        assert aut.accepts_stay_put(trace) == check_trace(f, trace), (str(f), trace)
