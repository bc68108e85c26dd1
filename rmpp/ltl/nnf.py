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

from rmpp.ltl.ast import (
    FALSE,
    LTL,
    TRUE,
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
    Unary,
    Until,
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


def _operands(f: LTL, node: type) -> list[LTL]:
    """The operands of a chain of ``node`` (And or Or), left to right."""
    if isinstance(f, node):
        return _operands(f.left, node) + _operands(f.right, node)
    return [f]


def _mk_chain(a: LTL, b: LTL, node: type, unit: Const, zero: Const, merges, again) -> LTL:
    """``a node b`` flattened and simplified: the common body of mk_and and mk_or.

    ``unit`` is the operator's neutral constant and ``zero`` its absorbing one
    (``TRUE``, ``FALSE`` for ``&``); a literal next to its complement gives
    ``zero``.  ``merges`` pairs a kind of operand with its constructor: two
    operands of that kind are merged under one (``G x & G y = G(x & y)``: one
    alternating state, not two); ``again`` is the public constructor, to fold
    the other operands into the merged one (it may simplify further).
    """
    parts: list[LTL] = []
    for p in _operands(a, node) + _operands(b, node):
        if p == zero:
            return zero
        if p == unit or p in parts:
            continue
        neg = _neg_literal(p)
        if neg is not None and neg in parts:
            return zero
        parts.append(p)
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
    out = parts[0]
    for p in parts[1:]:
        out = node(out, p)
    return out


def mk_and(a: LTL, b: LTL) -> LTL:
    """``a & b``, simplified (``G x & G y = G(x & y)``, ``X x & X y = X(x & y)``)."""
    return _mk_chain(a, b, And, TRUE, FALSE, ((Globally, mk_globally), (Next, mk_next)), mk_and)


def mk_or(a: LTL, b: LTL) -> LTL:
    """``a | b``, simplified (``F x | F y = F(x | y)``, ``X x | X y = X(x | y)``)."""
    return _mk_chain(a, b, Or, FALSE, TRUE, ((Finally, mk_finally), (Next, mk_next)), mk_or)


def mk_next(a: LTL) -> LTL:
    return a if isinstance(a, Const) else Next(a)


def mk_finally(a: LTL) -> LTL:
    if isinstance(a, Const) or isinstance(a, Finally):
        return a
    if isinstance(a, Until):  # F(x U y) = F y
        return mk_finally(a.right)
    if isinstance(a, Globally) and isinstance(a.arg, Finally):  # F G F x = G F x
        return a
    if isinstance(a, Next):  # F X x = X F x: shares states with other X's
        return mk_next(mk_finally(a.arg))
    return Finally(a)


def mk_globally(a: LTL) -> LTL:
    if isinstance(a, Const) or isinstance(a, Globally):
        return a
    if isinstance(a, Release):  # G(x R y) = G y
        return mk_globally(a.right)
    if isinstance(a, Finally) and isinstance(a.arg, Globally):  # G F G x = F G x
        return a
    if isinstance(a, Next):
        return mk_next(mk_globally(a.arg))
    return Globally(a)


def mk_until(a: LTL, b: LTL) -> LTL:
    if isinstance(b, Const) or a == FALSE or a == b:
        return b
    if a == TRUE:
        return mk_finally(b)
    if isinstance(a, Next) and isinstance(b, Next):
        return mk_next(mk_until(a.arg, b.arg))
    return Until(a, b)


def mk_release(a: LTL, b: LTL) -> LTL:
    if isinstance(b, Const) or a == TRUE or a == b:
        return b
    if a == FALSE:
        return mk_globally(b)
    if isinstance(a, Next) and isinstance(b, Next):
        return mk_next(mk_release(a.arg, b.arg))
    return Release(a, b)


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
    """Negation normal form of ``f`` (of ``!f`` when ``negate``), simplified."""
    if isinstance(f, Const):
        return Const(f.value != negate)
    if isinstance(f, Atom):
        return Not(f) if negate else f
    if isinstance(f, Not):
        return to_nnf(f.arg, not negate)
    if type(f) in _BUILD:
        build = _BUILD[type(f)][negate]
        if isinstance(f, Unary):
            return build(to_nnf(f.arg, negate))
        return build(to_nnf(f.left, negate), to_nnf(f.right, negate))
    if isinstance(f, Implies):
        if negate:
            return mk_and(to_nnf(f.left), to_nnf(f.right, True))
        return mk_or(to_nnf(f.left, True), to_nnf(f.right))
    if isinstance(f, Iff):
        pos_l, neg_l = to_nnf(f.left), to_nnf(f.left, True)
        pos_r, neg_r = to_nnf(f.right), to_nnf(f.right, True)
        if negate:
            return mk_or(mk_and(pos_l, neg_r), mk_and(neg_l, pos_r))
        return mk_or(mk_and(pos_l, pos_r), mk_and(neg_l, neg_r))
    raise TypeError(f"not an LTL formula: {f!r}")
