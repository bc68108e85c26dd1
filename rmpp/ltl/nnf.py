"""Negation normal form with language-preserving rewriting.

:func:`to_nnf` pushes negations down to the atoms (``!(a U b) = !a R !b``,
``!X a = X !a``, ...) and removes ``->`` and ``<->``.  While rebuilding, the
smart constructors apply rewrite rules that are valid on infinite words and
shrink the automaton (fewer very-weak-alternating states), for example
``F F a = F a``, ``F a | F b = F(a | b)``, ``G a & G b = G(a & b)``,
``X a & X b = X(a & b)``, ``true U a = F a``, ``false R a = G a``,
``G F G a = F G a``.  The result uses only ``Const``, ``Atom``, ``Not`` (on
atoms), ``And``, ``Or``, ``Next``, ``Finally``, ``Globally``, ``Until`` and
``Release``.
"""

from __future__ import annotations

from collections.abc import Callable

from rmpp.ltl.ast import (
    FALSE,
    LTL,
    TRUE,
    And,
    Atom,
    Binary,
    Const,
    Finally,
    Globally,
    Iff,
    Implies,
    Next,
    Not,
    Or,
    Release,
    Unary,
    Until,
    chain,
    operands,
)

__all__ = [
    "to_nnf",
    "mk_and",
    "mk_or",
    "mk_next",
    "mk_finally",
    "mk_globally",
    "mk_until",
    "mk_release",
]


def _neg_literal(f: LTL) -> LTL | None:
    """The complement of a literal (atom or negated atom), else None."""
    if isinstance(f, Atom):
        return Not(f)
    if isinstance(f, Not) and isinstance(f.arg, Atom):
        return f.arg
    return None


def _operands(f: LTL, node: type[Binary]) -> list[LTL]:
    """The operands of a chain of ``node`` (And or Or), left to right."""
    return operands(f, node)


def _mk_chain(a: LTL, b: LTL, node: type[Binary], unit: Const, zero: Const, merges, again) -> LTL:
    """``a node b`` flattened and simplified: the common body of mk_and and mk_or.

    ``unit`` is the operator's neutral constant and ``zero`` its absorbing one
    (``TRUE``, ``FALSE`` for ``&``); a literal next to its complement gives
    ``zero``.  ``merges`` pairs a kind of operand with its constructor: two
    operands of that kind are merged under one (``G x & G y = G(x & y)``: one
    alternating state, not two); ``again`` is the public constructor, to fold
    the other operands into the merged one (it may simplify further).
    """
    parts: list[LTL] = []
    seen: set[LTL] = set()  # hashes are cached: long chains stay linear
    for p in _operands(a, node) + _operands(b, node):
        if p == zero:
            return zero
        if p == unit or p in seen:
            continue
        neg = _neg_literal(p)
        if neg is not None and neg in seen:
            return zero
        parts.append(p)
        seen.add(p)
    for kind, build in merges:
        group = [p for p in parts if isinstance(p, kind)]
        if len(group) > 1:
            inner = group[0].arg
            for g in group[1:]:
                inner = again(inner, g.arg)
            out = build(inner)
            for p in parts:
                if not isinstance(p, kind):
                    out = again(p, out)
            return out
    if not parts:
        return unit
    return chain(node, parts)  # balanced: a long chain stays shallow


def mk_and(a: LTL, b: LTL) -> LTL:
    """``a & b``, simplified (``G x & G y = G(x & y)``, ``X x & X y = X(x & y)``)."""
    return _mk_chain(a, b, And, TRUE, FALSE, ((Globally, mk_globally), (Next, mk_next)), mk_and)


def mk_or(a: LTL, b: LTL) -> LTL:
    """``a | b``, simplified (``F x | F y = F(x | y)``, ``X x | X y = X(x | y)``)."""
    return _mk_chain(a, b, Or, FALSE, TRUE, ((Finally, mk_finally), (Next, mk_next)), mk_or)


def mk_next(a: LTL) -> LTL:
    return a if isinstance(a, Const) else Next(a)


def _mk_modal(
    a: LTL, node: type[Unary], dual: type[Unary], weak: type[Binary], again: Callable[[LTL], LTL]
) -> LTL:
    """``node(a)`` simplified: the common body of mk_finally and mk_globally.

    For ``F`` (``node``; ``dual`` is ``G``, ``weak`` is ``U``): ``F F x = F x``,
    ``F(x U y) = F y``, ``F G F x = G F x`` and ``F X x = X F x`` (shares states
    with other ``X``'s); ``G`` is the same with ``F``, ``R`` and ``G``.
    ``again`` is the public constructor.
    """
    if isinstance(a, (Const, node)):
        return a
    if isinstance(a, weak):
        return again(a.right)
    if isinstance(a, dual) and isinstance(a.arg, node):
        return a
    if isinstance(a, Next):
        return mk_next(again(a.arg))
    return node(a)


def mk_finally(a: LTL) -> LTL:
    """``F a``, simplified."""
    return _mk_modal(a, Finally, Globally, Until, mk_finally)


def mk_globally(a: LTL) -> LTL:
    """``G a``, simplified."""
    return _mk_modal(a, Globally, Finally, Release, mk_globally)


def _mk_fixpoint(a: LTL, b: LTL, node: type[Binary], unit: Const, zero: Const, modal, again) -> LTL:
    """``a node b`` simplified: the common body of mk_until and mk_release.

    For ``U`` (``unit`` is ``TRUE``, ``zero`` ``FALSE``, ``modal`` mk_finally): ``x U c = c`` for
    a constant ``c``, ``false U y = y``, ``y U y = y``, ``true U y = F y`` and
    ``X x U X y = X(x U y)``; ``R`` is the dual.  ``again`` is the public
    constructor.
    """
    if isinstance(b, Const) or a == zero or a == b:
        return b
    if a == unit:
        return modal(b)
    if isinstance(a, Next) and isinstance(b, Next):
        return mk_next(again(a.arg, b.arg))
    return node(a, b)


def mk_until(a: LTL, b: LTL) -> LTL:
    """``a U b``, simplified."""
    return _mk_fixpoint(a, b, Until, TRUE, FALSE, mk_finally, mk_until)


def mk_release(a: LTL, b: LTL) -> LTL:
    """``a R b``, simplified."""
    return _mk_fixpoint(a, b, Release, FALSE, TRUE, mk_globally, mk_release)


# For each operator kept in NNF: its constructor, and the constructor of its
# dual, which !f's top operator is (!(a U b) = !a R !b, !F a = G !a, !X a = X !a).
_BUILD: dict[type, tuple] = {
    And: (mk_and, mk_or),
    Or: (mk_or, mk_and),
    Until: (mk_until, mk_release),
    Release: (mk_release, mk_until),
    Finally: (mk_finally, mk_globally),
    Globally: (mk_globally, mk_finally),
    Next: (mk_next, mk_next),
}


def to_nnf(f: LTL, negate: bool = False) -> LTL:
    """Negation normal form of ``f`` (of ``!f`` when ``negate``), simplified.

    Memoised on ``(sub-formula, polarity)``: ``<->`` needs both polarities of
    both operands, which would otherwise make a chain of them exponential.
    """
    return _nnf(f, negate, {})


def _nnf(f: LTL, negate: bool, memo: dict) -> LTL:
    key = (f, negate)
    hit = memo.get(key)
    if hit is None:
        hit = memo[key] = _nnf_node(f, negate, memo)
    return hit


def _nnf_node(f: LTL, negate: bool, memo: dict) -> LTL:
    def rec(g: LTL, neg: bool = False) -> LTL:
        return _nnf(g, neg, memo)

    if isinstance(f, Const):
        return Const(f.value != negate)
    if isinstance(f, Atom):
        return Not(f) if negate else f
    if isinstance(f, Not):
        return rec(f.arg, not negate)
    if type(f) in _BUILD:
        build = _BUILD[type(f)][negate]
        if isinstance(f, Unary):
            return build(rec(f.arg, negate))
        if isinstance(f, Binary):
            return build(rec(f.left, negate), rec(f.right, negate))
    if isinstance(f, Implies):
        if negate:
            return mk_and(rec(f.left), rec(f.right, True))
        return mk_or(rec(f.left, True), rec(f.right))
    if isinstance(f, Iff):
        pos_l, neg_l = rec(f.left), rec(f.left, True)
        pos_r, neg_r = rec(f.right), rec(f.right, True)
        if negate:
            return mk_or(mk_and(pos_l, neg_r), mk_and(neg_l, pos_r))
        return mk_or(mk_and(pos_l, pos_r), mk_and(neg_l, neg_r))
    raise TypeError(f"not an LTL formula: {f!r}")
