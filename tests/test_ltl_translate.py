"""Translator: languages checked against the independent trace checker, sizes, guards."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from ltl_helpers import LETTERS, ZONES, conj, formulas

from rmpp import logic
from rmpp.ltl import check_trace, parse_ltl, translate
from rmpp.ltl.ast import (
    And,
    Atom,
    Finally,
    Globally,
    Not,
    Until,
)
from rmpp.ltl.nnf import to_nnf
from rmpp.ltl.translate import simplify_cubes

FORMULAS = st.integers(1, 5).flatmap(formulas)
TRACES = st.lists(st.sampled_from(LETTERS), min_size=1, max_size=6)


@settings(max_examples=500)
@given(FORMULAS, st.lists(TRACES, min_size=8, max_size=8))
def test_automaton_agrees_with_trace_checker(f, traces):
    """The stay-put word o1..on (on)^omega is accepted iff the formula holds on it."""
    aut = translate(f)
    for trace in traces:
        assert aut.accepts_stay_put(trace) == check_trace(f, trace), (str(f), trace)


@settings(max_examples=300)
@given(FORMULAS, st.lists(TRACES, min_size=4, max_size=4))
def test_negation_accepts_the_complement(f, traces):
    pos, neg = translate(f), translate(Not(f))
    for trace in traces:
        assert pos.accepts_stay_put(trace) != neg.accepts_stay_put(trace)


@settings(max_examples=300)
@given(FORMULAS)
def test_nnf_preserves_the_semantics(f):
    g = to_nnf(f)
    for trace in itertools.product(LETTERS[:4], repeat=3):
        assert check_trace(g, trace) == check_trace(f, trace)


@settings(max_examples=200)
@given(FORMULAS)
def test_automaton_is_well_formed(f):
    aut = translate(f)
    assert 0 <= aut.initial < aut.n_states
    assert aut.accepting <= set(range(aut.n_states))
    for (s, t), e in aut.edges.items():
        assert (e.source, e.target) == (s, t)
        assert 0 <= s < aut.n_states and 0 <= t < aut.n_states
        # The logic guard and the cubes describe the same letters.
        for letter in LETTERS:
            assert logic.evaluate(e.guard, letter) == e.holds(letter)
        assert logic.variables(e.guard) <= set(ZONES)


def _chain_f(zs):
    out = Atom(zs[-1])
    for z in reversed(zs[:-1]):
        out = And(Atom(z), Finally(out))
    return Finally(out)


def _chain_u(zs):
    out = Atom(zs[-1])
    for z in reversed(zs[:-1]):
        out = Until(Atom(z), out)
    return out


LETTERS8 = "bcdefghi"


@pytest.mark.parametrize("n", range(1, 7))
def test_family_sizes_match_ltl2ba(n):
    zs = list(LETTERS8[:n])
    assert translate(_chain_f(zs)).n_states == n + 1
    assert translate(conj([Finally(Atom(z)) for z in zs])).n_states == 2**n
    assert translate(_chain_u(zs)).n_states == max(n, 2)  # n = 1 is plain "b": init + sink
    assert translate(conj([Globally(Finally(Atom(z))) for z in zs])).n_states == n + 1


def test_thesis_missions_automata():
    a = translate(parse_ltl("G(c) & d & X(b)"))
    assert (a.n_states, a.n_transitions) == (3, 3)
    q1 = a.successors(a.initial, {"c", "d"})
    assert len(q1) == 1 and a.successors(a.initial, {"c"}) == []
    (q2,) = a.successors(q1[0], {"b", "c"})
    assert q2 in a.accepting and a.self_loop(q2).guard == logic.Var("c")
    m = translate(parse_ltl("F(d & F(c)) & (!d U c) & !(b & c & d)"))
    assert m.accepts_stay_put([{"c"}, {"d"}, {"c"}])
    assert m.accepts_stay_put([{"c", "d"}])
    assert not m.accepts_stay_put([{"d"}, {"c"}])  # d before c breaks !d U c
    assert not m.accepts_stay_put([{"b", "c", "d"}])


def test_unsatisfiable_and_valid():
    assert translate(parse_ltl("b & !b")).accepting == frozenset()
    assert translate(parse_ltl("F b & G !b")).accepting == frozenset()
    t = translate(parse_ltl("G(b | !b)"))
    assert t.n_states == 1 and t.self_loop(0).guard == logic.TRUE


def test_simplify_cubes():
    b, nb, c = ("b", True), ("b", False), ("c", True)
    assert simplify_cubes([frozenset({b, c}), frozenset({nb, c})]) == {frozenset({c})}
    assert simplify_cubes([frozenset({b}), frozenset({b, c})]) == {frozenset({b})}
    assert simplify_cubes([frozenset({b}), frozenset({nb})]) == {frozenset()}


def test_lasso_needs_a_loop():
    with pytest.raises(ValueError):
        translate(parse_ltl("F b")).accepts_lasso([{"b"}], [])


def test_automaton_views_and_text_input():
    aut = translate("F(b & F c)", zones="bc")
    g = aut.graph()
    assert g.number_of_nodes() == aut.n_states and g.number_of_edges() == aut.n_transitions
    assert g.nodes[aut.initial]["initial"]
    assert all(g.nodes[q]["accepting"] == (q in aut.accepting) for q in g.nodes)
    dot = aut.to_dot()
    assert dot.startswith("digraph") and "doublecircle" in dot
    assert "Buchi automaton" in str(aut)
    with pytest.raises(Exception, match="not defined"):
        translate("F d", zones="bc")


def test_lbt_output_parser_known_answer():
    """The LBTT text of ``G F p0`` as printed by lbt 1.2.2 (no binary needed)."""
    from rmpp.ltl.lbt import parse_lbt

    text = "3 1\n0 1 -1\n1 p0\n2 t\n-1\n1 0 0 -1\n1 p0\n2 t\n-1\n2 0 -1\n1 p0\n2 t\n-1\n"
    aut = parse_lbt(text)
    assert (aut.n_states, aut.n_sets, aut.initial) == (3, 1, [0])
    assert aut.accepts_lasso([], [{"p0"}, set()])
    assert not aut.accepts_lasso([{"p0"}], [set()])
