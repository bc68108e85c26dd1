"""Shared pieces of the LTL tests: the zones, every observation over them, and a
Hypothesis strategy of random formulas."""

from __future__ import annotations

import itertools

from hypothesis import strategies as st

from rmpp.ltl.ast import BINARY, FALSE, LTL, TRUE, UNARY, And, Atom

ZONES = ("b", "c", "d")
# every observation over ZONES: the 8 subsets, smallest first
LETTERS = [frozenset(s) for r in range(len(ZONES) + 1) for s in itertools.combinations(ZONES, r)]
LEAF = st.sampled_from([Atom(z) for z in ZONES] + [TRUE, FALSE])


def formulas(depth: int):
    """Random LTL formulas over ZONES, every operator, nesting depth at most ``depth``."""
    if depth == 0:
        return LEAF
    sub = formulas(depth - 1)
    return st.one_of(
        LEAF,
        st.builds(lambda op, a: op(a), st.sampled_from(UNARY), sub),
        st.builds(lambda op, a, z: op(a, z), st.sampled_from(BINARY), sub, sub),
    )


def conj(parts: list[LTL]) -> LTL:
    """``parts[0] & parts[1] & ...``, left-nested as the parser reads it."""
    out = parts[0]
    for p in parts[1:]:
        out = And(out, p)
    return out
