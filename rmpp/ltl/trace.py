"""Independent trace checker: the formula evaluated directly on a trace.

Stay-put semantics (``docs/method.md`` section 7): a finite trace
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
        elif isinstance(f, Binary) and type(f) in _PROPOSITIONAL:
            op = _PROPOSITIONAL[type(f)]
            out = [op(x, y) for x, y in zip(ev(f.left), ev(f.right))]
        elif isinstance(f, Next):
            a = ev(f.arg)
            out = a[1:] + a[-1:]
        elif isinstance(f, Finally):  # true U a
            out = _scan([True] * n, ev(f.arg), until=True)
        elif isinstance(f, Globally):  # false R a
            out = _scan([False] * n, ev(f.arg), until=False)
        elif isinstance(f, (Until, Release)):
            out = _scan(ev(f.left), ev(f.right), until=isinstance(f, Until))
        else:
            raise TypeError(f"not an LTL formula: {f!r}")
        memo[f] = out
        return out

    return ev(formula)


_PROPOSITIONAL = {
    And: lambda x, y: x and y,
    Or: lambda x, y: x or y,
    Implies: lambda x, y: (not x) or y,
    Iff: lambda x, y: x == y,
}


def _scan(a: list[bool], b: list[bool], *, until: bool) -> list[bool]:
    """``a U b`` (``until``) or ``a R b`` at every position, from the last one back.

    At the last position both are ``b`` (the module doc says why); before it,
    ``b or (a and next)`` for ``U`` and ``b and (a or next)`` for ``R``.
    """
    out = list(b)
    for i in range(len(b) - 2, -1, -1):
        if until:
            out[i] = b[i] or (a[i] and out[i + 1])
        else:
            out[i] = b[i] and (a[i] or out[i + 1])
    return out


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
