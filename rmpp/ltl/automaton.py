"""The Buchi automaton data type and its lasso-acceptance check.

States are integers ``0..n-1``; acceptance is state-based (a run is accepting
when it visits an accepting state infinitely often).  Edges carry a guard, the
set of letters (observations: sets of active zones) that may take them, kept
both as an :mod:`rmpp.logic` formula (for planning and printing) and as a
disjunction of cubes (conjunctions of zone literals, for fast evaluation).
There is at most one edge per ordered pair of states.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import networkx as nx

from rmpp import logic

Literal = tuple[str, bool]  # (zone letter, required truth value)
Cube = frozenset  # frozenset[Literal]: a conjunction of literals; empty = true

__all__ = ["BuchiAutomaton", "Cube", "Edge", "Literal", "cube_holds", "cubes_to_formula"]


def cube_holds(cube: Iterable[Literal], letter: Collection[str]) -> bool:
    """True when the observation ``letter`` (active zones) satisfies ``cube``."""
    return all((name in letter) == value for name, value in cube)


def cubes_to_formula(cubes: Iterable[Iterable[Literal]]) -> logic.Formula:
    """The DNF formula of a set of cubes (sorted, so the text is deterministic).

    Built with the plain node constructors: cubes are consistent and free of
    duplicates already, so the smart constructors' checks are not needed (and
    they dominate the translation time on large automata).
    """
    terms: list[logic.Formula] = []
    for cube in sorted((sorted(c) for c in cubes), key=lambda c: (len(c), c)):
        if not cube:
            return logic.TRUE
        lits = tuple(logic.Var(n) if v else logic.Not(logic.Var(n)) for n, v in cube)
        terms.append(lits[0] if len(lits) == 1 else logic.And(lits))
    if not terms:
        return logic.FALSE
    return terms[0] if len(terms) == 1 else logic.Or(tuple(terms))


@lru_cache(maxsize=65536)
def _guard_of(cubes: tuple) -> logic.Formula:
    return cubes_to_formula(cubes)


@dataclass(frozen=True)
class Edge:
    """An edge ``source -> target`` taken by the letters satisfying ``guard``."""

    source: int
    target: int
    cubes: tuple[Cube, ...]

    @property
    def guard(self) -> logic.Formula:
        """The guard as an :mod:`rmpp.logic` formula (built on first use)."""
        return _guard_of(self.cubes)

    def holds(self, letter: Collection[str]) -> bool:
        return any(cube_holds(c, letter) for c in self.cubes)


@dataclass
class BuchiAutomaton:
    """A state-based Buchi automaton over observations (sets of zone letters).

    Attributes
    ----------
    n_states:
        States are ``0..n_states-1``.
    initial:
        The initial state.
    accepting:
        The accepting states.
    edges:
        ``(source, target) -> Edge``.
    formula:
        The LTL text or AST it was built from (for messages), if any.
    labels:
        Optional description of each state (e.g. the alternating states it stands for).
    """

    n_states: int
    initial: int
    accepting: frozenset[int]
    edges: dict[tuple[int, int], Edge]
    formula: object = None
    labels: dict[int, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._out: dict[int, list[Edge]] = {q: [] for q in range(self.n_states)}
        for e in self.edges.values():
            self._out[e.source].append(e)
        for q in self._out:
            self._out[q].sort(key=lambda e: e.target)

    @property
    def n_transitions(self) -> int:
        return len(self.edges)

    def out_edges(self, state: int) -> list[Edge]:
        return self._out[state]

    def self_loop(self, state: int) -> Edge | None:
        """The self-loop of ``state``, or None."""
        return self.edges.get((state, state))

    def successors(self, state: int, letter: Collection[str]) -> list[int]:
        """States reached from ``state`` by reading ``letter``."""
        return [e.target for e in self._out[state] if e.holds(letter)]

    def graph(self) -> nx.DiGraph:
        """The automaton as a networkx DiGraph (edge attributes ``guard``, ``edge``)."""
        g = nx.DiGraph()
        for q in range(self.n_states):
            g.add_node(q, accepting=q in self.accepting, initial=q == self.initial)
        for (s, t), e in self.edges.items():
            g.add_edge(s, t, guard=e.guard, edge=e)
        return g

    def accepts_lasso(
        self, prefix: Sequence[Collection[str]], loop: Sequence[Collection[str]]
    ) -> bool:
        """Whether the word ``prefix loop loop loop ...`` has an accepting run.

        Builds the product of the automaton with the lasso's positions and looks
        for a reachable cycle, inside the loop part, through an accepting state.
        """
        if not loop:
            raise ValueError("the loop of a lasso word must not be empty")
        word = list(prefix) + list(loop)
        n, start_loop = len(word), len(prefix)

        def nxt(i: int) -> int:
            return i + 1 if i + 1 < n else start_loop

        g = nx.DiGraph()
        root = (self.initial, 0)
        g.add_node(root)
        stack = [root]
        while stack:
            q, i = stack.pop()
            j = nxt(i)
            for t in self.successors(q, word[i]):
                v = (t, j)
                if v not in g:
                    g.add_node(v)
                    stack.append(v)
                g.add_edge((q, i), v)
        for comp in nx.strongly_connected_components(g):
            if not any(q in self.accepting and i >= start_loop for q, i in comp):
                continue
            if len(comp) > 1:
                return True
            (v,) = comp
            if g.has_edge(v, v):
                return True
        return False

    def accepts_stay_put(self, trace: Sequence[Collection[str]]) -> bool:
        """Whether ``o_1 ... o_n (o_n)^omega`` is accepted (the stage semantics)."""
        if not trace:
            raise ValueError("a trace needs at least one observation")
        return self.accepts_lasso(trace[:-1], trace[-1:])

    def to_dot(self) -> str:
        """Graphviz text of the automaton (for documentation and debugging)."""
        lines = ["digraph buchi {", "  rankdir=LR;", '  init [shape=point, label=""];']
        for q in range(self.n_states):
            shape = "doublecircle" if q in self.accepting else "circle"
            lines.append(f'  {q} [shape={shape}, label="{q}"];')
        lines.append(f"  init -> {self.initial};")
        for (s, t), e in sorted(self.edges.items()):
            lines.append(f'  {s} -> {t} [label="{logic.to_str(e.guard)}"];')
        lines.append("}")
        return "\n".join(lines)

    def __str__(self) -> str:
        rows = [
            f"Buchi automaton: {self.n_states} states, {self.n_transitions} transitions, "
            f"initial {self.initial}, accepting {sorted(self.accepting)}"
        ]
        for (s, t), e in sorted(self.edges.items()):
            rows.append(f"  {s} -> {t}: {logic.to_str(e.guard)}")
        return "\n".join(rows)
