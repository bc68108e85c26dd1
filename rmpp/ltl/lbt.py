"""Driver for Debian's ``lbt`` (LTL to generalised Buchi), the external oracle.

``lbt`` reads one formula in prefix notation over ``p0 p1 ...`` on stdin
(``& F p0 U ! p0 p1``; ``t``/``f`` constants; ``V`` is release, ``i``
implies, ``e`` equivalence) and prints a generalised Buchi automaton in the
LBTT text format::

    <n states> <n acceptance sets>
    <state> <initial 0/1> <acceptance set ids ...> -1
    <target> <guard in prefix notation>
    ...
    -1

Acceptance is state-based and generalised: a run is accepting when it visits
each acceptance set infinitely often.  Guards label the transitions and are
read on leaving the source state.  Used by tests and the benchmark only; the
translator never calls it.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Collection, Sequence
from dataclasses import dataclass

import networkx as nx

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
    Unary,
    Until,
)

__all__ = ["LbtAutomaton", "lbt_available", "lbt_translate", "to_prefix"]


def lbt_available() -> bool:
    return shutil.which("lbt") is not None


def to_prefix(f: LTL, props: dict[str, str]) -> str:
    """``f`` in lbt's prefix syntax; ``props`` maps zone letters to ``pN``."""
    if isinstance(f, Const):
        return "t" if f.value else "f"
    if isinstance(f, Atom):
        return props[f.name]
    unary = {Not: "!", Next: "X", Finally: "F", Globally: "G"}
    if isinstance(f, Unary) and type(f) in unary:
        return f"{unary[type(f)]} {to_prefix(f.arg, props)}"
    binary = {And: "&", Or: "|", Implies: "i", Iff: "e", Until: "U", Release: "V"}
    if isinstance(f, Binary) and type(f) in binary:
        return f"{binary[type(f)]} {to_prefix(f.left, props)} {to_prefix(f.right, props)}"
    raise TypeError(f"not an LTL formula: {f!r}")


def _eval_prefix(tokens: list[str], pos: int, letter: Collection[str]) -> tuple[bool, int]:
    tok = tokens[pos]
    if tok == "t":
        return True, pos + 1
    if tok == "f":
        return False, pos + 1
    if tok == "!":
        v, p = _eval_prefix(tokens, pos + 1, letter)
        return not v, p
    if tok in ("&", "|", "i", "e", "^"):
        a, p = _eval_prefix(tokens, pos + 1, letter)
        b, p = _eval_prefix(tokens, p, letter)
        v = {"&": a and b, "|": a or b, "i": (not a) or b, "e": a == b, "^": a != b}[tok]
        return v, p
    return tok in letter, pos + 1


@dataclass
class LbtAutomaton:
    """A parsed lbt automaton; letters are sets of ``pN`` names."""

    initial: list[int]
    acceptance: dict[int, frozenset[int]]  # state -> acceptance sets it belongs to
    n_sets: int
    edges: dict[int, list[tuple[int, list[str]]]]  # state -> (target, guard tokens)

    @property
    def n_states(self) -> int:
        return len(self.edges)

    @property
    def n_transitions(self) -> int:
        return sum(len(v) for v in self.edges.values())

    def accepts_lasso(
        self, prefix: Sequence[Collection[str]], loop: Sequence[Collection[str]]
    ) -> bool:
        """Whether ``prefix loop^omega`` (letters over ``pN``) is accepted."""
        word = list(prefix) + list(loop)
        n, start = len(word), len(prefix)
        g = nx.DiGraph()
        stack = []
        for q in self.initial:
            g.add_node((q, 0))
            stack.append((q, 0))
        while stack:
            q, i = stack.pop()
            j = i + 1 if i + 1 < n else start
            for t, guard in self.edges[q]:
                if _eval_prefix(guard, 0, word[i])[0]:
                    v = (t, j)
                    if v not in g:
                        g.add_node(v)
                        stack.append(v)
                    g.add_edge((q, i), v)
        for comp in nx.strongly_connected_components(g):
            if len(comp) == 1:
                (v,) = comp
                if not g.has_edge(v, v):
                    continue
            if any(i < start for _, i in comp):
                continue
            seen = frozenset().union(*(self.acceptance[q] for q, _ in comp))
            if len(seen) == self.n_sets:
                return True
        return False


def parse_lbt(text: str) -> LbtAutomaton:
    tokens = text.split()
    n_states, n_sets = int(tokens[0]), int(tokens[1])
    pos = 2
    initial: list[int] = []
    acceptance: dict[int, frozenset[int]] = {}
    edges: dict[int, list[tuple[int, list[str]]]] = {}
    for _ in range(n_states):
        state, init = int(tokens[pos]), int(tokens[pos + 1])
        pos += 2
        sets = []
        while tokens[pos] != "-1":
            sets.append(int(tokens[pos]))
            pos += 1
        pos += 1
        if init:
            initial.append(state)
        acceptance[state] = frozenset(sets)
        out = []
        while tokens[pos] != "-1":
            target = int(tokens[pos])
            pos += 1
            start = pos
            _, pos = _skip(tokens, pos)
            out.append((target, tokens[start:pos]))
        pos += 1
        edges[state] = out
    return LbtAutomaton(initial, acceptance, n_sets, edges)


def _skip(tokens: list[str], pos: int) -> tuple[None, int]:
    tok = tokens[pos]
    if tok == "!":
        return _skip(tokens, pos + 1)
    if tok in ("&", "|", "i", "e", "^"):
        _, p = _skip(tokens, pos + 1)
        return _skip(tokens, p)
    return None, pos + 1


def lbt_translate(f: LTL, zones: Sequence[str], timeout_s: float = 20.0) -> LbtAutomaton:
    """Run ``lbt`` on ``f``; the automaton's letters use the zone letters again.

    Parameters
    ----------
    f:
        The formula.
    zones:
        The zone letters, in the order mapped to ``p0, p1, ...``.
    timeout_s:
        Seconds before the subprocess is abandoned.
    """
    props = {z: f"p{i}" for i, z in enumerate(zones)}
    out = subprocess.run(
        ["lbt"],
        input=to_prefix(f, props) + "\n",
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=True,
    ).stdout
    aut = parse_lbt(out)
    back = {v: k for k, v in props.items()}
    # Rename pN -> zone letter inside guards, so callers use zone letters.
    for q, lst in aut.edges.items():
        aut.edges[q] = [(t, [back.get(tok, tok) for tok in g]) for t, g in lst]
    return aut
