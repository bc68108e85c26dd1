"""Propositional formulas over zone letters: the one AST every module shares.

Boolean goals (:mod:`rmpp.boolean`), the guards on Buchi-automaton edges
(:mod:`rmpp.ltl`) and the planner's goal all use these immutable, hashable
nodes.  ``->`` and ``<->`` are desugared by the parsers, so only five node
types exist.  The smart constructors :func:`and_`, :func:`or_` and
:func:`not_` fold constants and flatten nesting; build formulas with them.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable
from dataclasses import dataclass


class Formula:
    """Base class of the propositional AST."""

    __slots__ = ()

    def __and__(self, other: Formula) -> Formula:
        return and_(self, other)

    def __or__(self, other: Formula) -> Formula:
        return or_(self, other)

    def __invert__(self) -> Formula:
        return not_(self)

    def __str__(self) -> str:
        return to_str(self)


@dataclass(frozen=True, slots=True)
class Const(Formula):
    value: bool

    def __str__(self) -> str:
        return to_str(self)


@dataclass(frozen=True, slots=True)
class Var(Formula):
    """A zone letter (lower case) such as ``"b"``."""

    name: str

    def __str__(self) -> str:
        return to_str(self)


@dataclass(frozen=True, slots=True)
class Not(Formula):
    arg: Formula

    def __str__(self) -> str:
        return to_str(self)


@dataclass(frozen=True, slots=True)
class And(Formula):
    args: tuple[Formula, ...]

    def __str__(self) -> str:
        return to_str(self)


@dataclass(frozen=True, slots=True)
class Or(Formula):
    args: tuple[Formula, ...]

    def __str__(self) -> str:
        return to_str(self)


TRUE = Const(True)
FALSE = Const(False)


def not_(a: Formula) -> Formula:
    if isinstance(a, Const):
        return FALSE if a.value else TRUE
    if isinstance(a, Not):
        return a.arg
    return Not(a)


def _flatten(kind: type[And] | type[Or], args: Iterable[Formula]) -> list[Formula]:
    out: list[Formula] = []
    seen: set[Formula] = set()
    for a in args:
        parts = a.args if isinstance(a, kind) else (a,)
        for p in parts:
            if p not in seen:
                seen.add(p)
                out.append(p)
    return out


def _complementary(parts: list[Formula]) -> bool:
    """Whether some part's negation is also a part (a set: long chains stay linear)."""
    present = set(parts)
    return any(not_(p) in present for p in parts)


def and_(*args: Formula) -> Formula:
    parts = [a for a in _flatten(And, args) if a != TRUE]
    if FALSE in parts:
        return FALSE
    if _complementary(parts):
        return FALSE
    if not parts:
        return TRUE
    return parts[0] if len(parts) == 1 else And(tuple(parts))


def or_(*args: Formula) -> Formula:
    parts = [a for a in _flatten(Or, args) if a != FALSE]
    if TRUE in parts:
        return TRUE
    if _complementary(parts):
        return TRUE
    if not parts:
        return FALSE
    return parts[0] if len(parts) == 1 else Or(tuple(parts))


def evaluate(f: Formula, active: Collection[str]) -> bool:
    """Truth of ``f`` when exactly the zones in ``active`` are active."""
    if isinstance(f, Var):
        return f.name in active
    if isinstance(f, Const):
        return f.value
    if isinstance(f, Not):
        return not evaluate(f.arg, active)
    if isinstance(f, And):
        return all(evaluate(a, active) for a in f.args)
    if isinstance(f, Or):
        return any(evaluate(a, active) for a in f.args)
    raise TypeError(f"not a propositional formula: {f!r}")


def variables(f: Formula) -> frozenset[str]:
    """The zone letters that occur in ``f``."""
    if isinstance(f, Var):
        return frozenset((f.name,))
    if isinstance(f, Const):
        return frozenset()
    if isinstance(f, Not):
        return variables(f.arg)
    if isinstance(f, (And, Or)):
        return frozenset().union(*(variables(a) for a in f.args))
    raise TypeError(f"not a propositional formula: {f!r}")


_PRECEDENCE = {Or: 1, And: 2, Not: 3, Var: 4, Const: 4}


def to_str(f: Formula) -> str:
    """A canonical text form that the Boolean parser reads back to ``f``."""
    if isinstance(f, Var):
        return f.name
    if isinstance(f, Const):
        return "true" if f.value else "false"
    if isinstance(f, Not):
        inner = to_str(f.arg)
        return "!" + (inner if _PRECEDENCE[type(f.arg)] >= 3 else f"({inner})")
    if isinstance(f, (And, Or)):
        op = " & " if isinstance(f, And) else " | "
        mine = _PRECEDENCE[type(f)]
        return op.join(
            to_str(a) if _PRECEDENCE[type(a)] > mine else f"({to_str(a)})" for a in f.args
        )
    raise TypeError(f"not a propositional formula: {f!r}")
