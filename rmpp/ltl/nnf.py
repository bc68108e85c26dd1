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


def _conjuncts(f: LTL) -> list[LTL]:
    return _conjuncts(f.left) + _conjuncts(f.right) if isinstance(f, And) else [f]


def _disjuncts(f: LTL) -> list[LTL]:
    return _disjuncts(f.left) + _disjuncts(f.right) if isinstance(f, Or) else [f]


def mk_and(a: LTL, b: LTL) -> LTL:
    parts: list[LTL] = []
    for p in _conjuncts(a) + _conjuncts(b):
        if p == FALSE:
            return FALSE
        if p == TRUE or p in parts:
            continue
        neg = _neg_literal(p)
        if neg is not None and neg in parts:
            return FALSE
        parts.append(p)
    # G x & G y = G(x & y) and X x & X y = X(x & y): one alternating state, not two.
    for kind, build in ((Globally, mk_globally), (Next, mk_next)):
        group = [p for p in parts if isinstance(p, kind)]
        if len(group) > 1:
            inner = group[0].arg
            for g in group[1:]:
                inner = mk_and(inner, g.arg)
            rest = [p for p in parts if not isinstance(p, kind)]
            out = build(inner)
            for p in rest:  # fold again: the merged part may simplify further
                out = mk_and(p, out)
            return out
    if not parts:
        return TRUE
    out = parts[0]
    for p in parts[1:]:
        out = And(out, p)
    return out


def mk_or(a: LTL, b: LTL) -> LTL:
    parts: list[LTL] = []
    for p in _disjuncts(a) + _disjuncts(b):
        if p == TRUE:
            return TRUE
        if p == FALSE or p in parts:
            continue
        neg = _neg_literal(p)
        if neg is not None and neg in parts:
            return TRUE
        parts.append(p)
    for kind, build in ((Finally, mk_finally), (Next, mk_next)):
        group = [p for p in parts if isinstance(p, kind)]
        if len(group) > 1:
            inner = group[0].arg
            for g in group[1:]:
                inner = mk_or(inner, g.arg)
            rest = [p for p in parts if not isinstance(p, kind)]
            out = build(inner)
            for p in rest:
                out = mk_or(p, out)
            return out
    if not parts:
        return FALSE
    out = parts[0]
    for p in parts[1:]:
        out = Or(out, p)
    return out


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


def to_nnf(f: LTL, negate: bool = False) -> LTL:
    """Negation normal form of ``f`` (of ``!f`` when ``negate``), simplified."""
    if isinstance(f, Const):
        return Const(f.value != negate)
    if isinstance(f, Atom):
        return Not(f) if negate else f
    if isinstance(f, Not):
        return to_nnf(f.arg, not negate)
    if isinstance(f, And):
        op = mk_or if negate else mk_and
        return op(to_nnf(f.left, negate), to_nnf(f.right, negate))
    if isinstance(f, Or):
        op = mk_and if negate else mk_or
        return op(to_nnf(f.left, negate), to_nnf(f.right, negate))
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
    if isinstance(f, Next):
        return mk_next(to_nnf(f.arg, negate))
    if isinstance(f, Finally):
        inner = to_nnf(f.arg, negate)
        return mk_globally(inner) if negate else mk_finally(inner)
    if isinstance(f, Globally):
        inner = to_nnf(f.arg, negate)
        return mk_finally(inner) if negate else mk_globally(inner)
    if isinstance(f, Until):
        left, right = to_nnf(f.left, negate), to_nnf(f.right, negate)
        return mk_release(left, right) if negate else mk_until(left, right)
    if isinstance(f, Release):
        left, right = to_nnf(f.left, negate), to_nnf(f.right, negate)
        return mk_until(left, right) if negate else mk_release(left, right)
    raise TypeError(f"not an LTL formula: {f!r}")
