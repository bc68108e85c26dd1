"""Independent trace checker: the formula evaluated directly on a trace.

Stay-put semantics (``method.md`` section 7): a finite trace
``o_1 ... o_n`` stands for the infinite word ``o_1 ... o_n o_n o_n ...``.
Every position from ``n`` on sees the same suffix, so every sub-formula has
the same truth value at all of them, and the semantics is decided by the
positions ``1..n`` with the last one its own successor:

* ``X f`` at ``i`` is ``f`` at ``i + 1`` (at ``n``: ``f`` at ``n``);
* ``f U g`` at ``n`` is ``g`` at ``n`` (a least fixpoint on a one-letter
  loop); before, ``g or (f and (f U g) at i + 1)``;
* ``f R g`` at ``n`` is ``g`` at ``n``; before, ``g and (f or (f R g) at i + 1)``;
* ``F``, ``G`` likewise, and ``->``, ``<->`` as written.

This works on the parsed AST directly and shares no code with the
translator, so it can check it.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence

from rmpp.ltl.ast import (
    LTL,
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
from rmpp.ltl.parser import parse_ltl

__all__ = ["check_trace", "evaluate_positions"]


def evaluate_positions(formula: LTL, trace: Sequence[Collection[str]]) -> list[bool]:
    """Truth of ``formula`` at every position of the stay-put word of ``trace``.

    Parameters
    ----------
    formula:
        A parsed LTL formula.
    trace:
        Observations ``o_1 .. o_n`` (each the set of active zone letters), ``n >= 1``.

    Returns
    -------
    list of bool
        Entry ``i`` is the truth at position ``i`` (0-based).
    """
    n = len(trace)
    letters = [frozenset(str(z).lower() for z in o) for o in trace]
    memo: dict[LTL, list[bool]] = {}

    def ev(f: LTL) -> list[bool]:
        hit = memo.get(f)
        if hit is not None:
            return hit
        if isinstance(f, Const):
            out = [f.value] * n
        elif isinstance(f, Atom):
            out = [f.name in o for o in letters]
        elif isinstance(f, Not):
            out = [not v for v in ev(f.arg)]
        elif isinstance(f, And):
            a, b = ev(f.left), ev(f.right)
            out = [x and y for x, y in zip(a, b)]
        elif isinstance(f, Or):
            a, b = ev(f.left), ev(f.right)
            out = [x or y for x, y in zip(a, b)]
        elif isinstance(f, Implies):
            a, b = ev(f.left), ev(f.right)
            out = [(not x) or y for x, y in zip(a, b)]
        elif isinstance(f, Iff):
            a, b = ev(f.left), ev(f.right)
            out = [x == y for x, y in zip(a, b)]
        elif isinstance(f, Next):
            a = ev(f.arg)
            out = a[1:] + a[-1:]
        elif isinstance(f, Finally):
            a = ev(f.arg)
            out = [False] * n
            acc = False
            for i in range(n - 1, -1, -1):
                acc = acc or a[i]
                out[i] = acc
        elif isinstance(f, Globally):
            a = ev(f.arg)
            out = [False] * n
            acc = True
            for i in range(n - 1, -1, -1):
                acc = acc and a[i]
                out[i] = acc
        elif isinstance(f, Until):
            a, b = ev(f.left), ev(f.right)
            out = [False] * n
            out[n - 1] = b[n - 1]
            for i in range(n - 2, -1, -1):
                out[i] = b[i] or (a[i] and out[i + 1])
        elif isinstance(f, Release):
            a, b = ev(f.left), ev(f.right)
            out = [False] * n
            out[n - 1] = b[n - 1]
            for i in range(n - 2, -1, -1):
                out[i] = b[i] and (a[i] or out[i + 1])
        else:
            raise TypeError(f"not an LTL formula: {f!r}")
        memo[f] = out
        return out

    return ev(formula)


def check_trace(
    formula: LTL | str,
    trace: Sequence[Collection[str]],
    zones: Sequence[str] | Mapping[str, str] | None = None,
) -> bool:
    """Whether ``o_1 ... o_n (o_n)^omega`` satisfies ``formula``.

    Parameters
    ----------
    formula:
        LTL text (parsed with ``zones``) or a parsed formula.
    trace:
        The observations, each a collection of active zone letters.

    Raises
    ------
    ValueError
        If the trace is empty (a mission always has at least one observation).
    """
    if len(trace) == 0:
        raise ValueError("check_trace needs at least one observation")
    ast = parse_ltl(formula, zones) if isinstance(formula, str) else formula
    return evaluate_positions(ast, trace)[0]
