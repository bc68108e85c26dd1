"""LTL -> Buchi automaton, after Gastin & Oddoux (CAV 2001).

Pipeline (each step a function below):

1. :func:`~rmpp.ltl.nnf.to_nnf`: negation normal form plus language-preserving
   rewriting (fewer alternating states).
2. Very weak alternating automaton (VWAA): its states are the temporal
   sub-formulas; :func:`_delta` gives, for a state, the set of transitions
   ``(cube, conjunction of next states)``; dominated transitions
   (weaker-or-equal guard and more target states) are dropped.
3. Generalised Buchi automaton (GBA) with transition-based acceptance: a state
   is a set of VWAA states; its transitions are the products of its members'
   transitions.  There is one acceptance set per eventuality (``F`` / ``U``
   sub-formula) ``u``: a transition is in it when ``u`` is not in the target or
   when ``u``'s own branch was discharged on this step.  Products are pruned
   of dominated transitions as they are built (sound because acceptance is
   monotone in the dominance order), then equivalent GBA states (same
   outgoing transitions) are merged and states that cannot reach an accepting
   strongly connected component are removed.
4. Degeneralisation to a state-based Buchi automaton with a counter that lives
   per strongly connected component: it only counts the acceptance sets that
   are not already on every internal transition of that component, and it is
   reset on leaving a component.  A component that cannot see every set keeps
   a single copy of its states.  This is why ``F(b & F(c & ...))`` gives
   ``n+1`` states and ``F b & ... & F e`` ``2^n``.
5. Buchi simplification: unreachable and useless states removed (those that
   cannot reach an accepting cycle), bisimilar states merged, parallel edges
   merged into one guard whose cubes are reduced (absorption and
   ``x & l | x & !l = x``).

The result's edges carry :mod:`rmpp.logic` guards over the zone letters.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from functools import lru_cache

import networkx as nx

from rmpp.errors import FormulaError
from rmpp.ltl.ast import (
    LTL,
    And,
    Atom,
    Const,
    Finally,
    Globally,
    Next,
    Not,
    Or,
    Release,
    Until,
)
from rmpp.ltl.automaton import BuchiAutomaton, Cube, Edge
from rmpp.ltl.nnf import to_nnf
from rmpp.ltl.parser import check_depth, parse_ltl

__all__ = ["translate", "simplify_cubes"]

# A VWAA transition: (guard cube, frozenset of next VWAA states, discharged?)
_Trans = tuple[Cube, frozenset, bool]
# A partial GBA transition: (guard cube, target VWAA states, discharged eventualities)
_GTrans = tuple[Cube, frozenset, frozenset]

# A GBA: {state (a set of VWAA states): its transitions}
_Gba = dict[frozenset, list[_GTrans]]
# A state-based Buchi automaton being finished: n_states, initial, accepting,
# {(src, dst): set of cubes}, {state: label (text, or (GBA state, level))}
_Ba = tuple[int, int, set[int], dict[tuple[int, int], set], dict[int, object]]

_EMPTY: Cube = frozenset()


def _is_eventuality(f: LTL) -> bool:
    return isinstance(f, (Finally, Until))


def _cube_and(a: Cube, b: Cube) -> Cube | None:
    """Conjunction of two cubes, None when contradictory."""
    if not a:
        return b
    if not b:
        return a
    c = a | b
    for name, value in b:
        if (name, not value) in a:
            return None
    return c


def _prune(trans: Iterable[tuple]) -> list[tuple]:
    """Drop dominated transitions.

    ``(g2, e2, d2)`` is dominated by ``(g1, e1, d1)`` when ``g1`` is weaker
    (fewer literals: a subset), ``e1`` a subset of ``e2`` and ``d1`` a superset
    of ``d2`` (discharges at least as much).  For VWAA transitions the third
    field is a bool: treat ``True >= False``.
    """
    items = list(dict.fromkeys(trans))
    # A dominator never sorts after what it dominates: fewer literals, fewer
    # targets, then more discharges first.
    items.sort(
        key=lambda t: (len(t[0]), len(t[1]), -(t[2] if isinstance(t[2], bool) else len(t[2])))
    )
    kept: list[tuple] = []
    for t in items:
        g2, e2, d2 = t
        dominated = False
        for g1, e1, d1 in kept:
            if g1 <= g2 and e1 <= e2 and d1 >= d2:  # bool or set inclusion
                dominated = True
                break
        if not dominated:
            kept.append(t)
    return kept


class _Vwaa:
    """The very weak alternating automaton of an NNF formula (memoised)."""

    def __init__(self) -> None:
        self._delta: dict[LTL, list[tuple[Cube, frozenset]]] = {}
        self._state_delta: dict[LTL, list[_Trans]] = {}
        self._succ: dict[LTL, frozenset] = {}
        self._order: dict[LTL, int] = {}

    def bar(self, f: LTL) -> list[frozenset]:
        """The initial configurations of ``f``: a DNF over VWAA states."""
        if isinstance(f, Const):
            return [frozenset()] if f.value else []
        if isinstance(f, And):
            out = []
            for a in self.bar(f.left):
                for b in self.bar(f.right):
                    out.append(a | b)
            return _minimal_sets(out)
        if isinstance(f, Or):
            return _minimal_sets(self.bar(f.left) + self.bar(f.right))
        return [frozenset((f,))]

    def delta(self, f: LTL) -> list[tuple[Cube, frozenset]]:
        """One-step unfolding of ``f``: ``(cube, next states)`` pairs."""
        hit = self._delta.get(f)
        if hit is not None:
            return hit
        out: list[tuple[Cube, frozenset]]
        if isinstance(f, Const):
            out = [(_EMPTY, frozenset())] if f.value else []
        elif isinstance(f, Atom):
            out = [(frozenset(((f.name, True),)), frozenset())]
        elif isinstance(f, Not):
            if not isinstance(f.arg, Atom):  # to_nnf negates atoms only
                raise TypeError(f"not an NNF formula: {f!r}")
            out = [(frozenset(((f.arg.name, False),)), frozenset())]
        elif isinstance(f, And):
            out = _product2(self.delta(f.left), self.delta(f.right))
        elif isinstance(f, Or):
            out = self.delta(f.left) + self.delta(f.right)
        elif isinstance(f, Next):
            out = [(_EMPTY, e) for e in self.bar(f.arg)]
        elif isinstance(f, Finally):
            out = self.delta(f.arg) + [(_EMPTY, frozenset((f,)))]
        elif isinstance(f, Globally):
            out = _product2(self.delta(f.arg), [(_EMPTY, frozenset((f,)))])
        elif isinstance(f, Until):
            out = self.delta(f.right) + _product2(self.delta(f.left), [(_EMPTY, frozenset((f,)))])
        elif isinstance(f, Release):
            loop = self.delta(f.left) + [(_EMPTY, frozenset((f,)))]
            out = _product2(self.delta(f.right), loop)
        else:
            raise TypeError(f"not an NNF formula: {f!r}")
        out = [(g, e) for g, e, _ in _prune((g, e, False) for g, e in out)]
        self._delta[f] = out
        return out

    def order(self, q: LTL) -> int:
        """A deterministic rank of ``q`` (first-seen order), cheaper than its text."""
        return self._order.setdefault(q, len(self._order))

    def successors(self, q: LTL) -> frozenset:
        """VWAA states that ``q`` can put into a target in one step."""
        hit = self._succ.get(q)
        if hit is None:
            hit = frozenset().union(*(e for _, e in self.delta(q)))
            self._succ[q] = hit
        return hit

    def normalise(self, config: frozenset) -> frozenset:
        """Drop states that a ``G y`` of the configuration already carries.

        If ``s`` is a top-level conjunct of ``y`` for some ``G y`` in the
        configuration and nothing else (no other member, no other conjunct of
        ``y``) can put ``s`` into a target, the
        configuration has exactly the transitions (guards, targets and
        acceptance marks) of the configuration without ``s``: each of ``s``'s
        branches taken twice dominates every mixed choice.  E.g.
        ``{G F b, F b} -> {G F b}``, which keeps ``GF`` conjunctions linear.
        """
        cur = set(config)
        changed = True
        while changed:
            changed = False
            for g in [q for q in cur if isinstance(q, Globally)]:
                conjuncts = _top_conjuncts(g.arg)
                for s in conjuncts:
                    if s not in cur or s == g:
                        continue
                    # Nothing else may put s into a target: neither another
                    # member nor another conjunct of y (G(F b & (!b | X F b))).
                    others = [r for r in cur if r != s and r != g]
                    others += [c for c in conjuncts if c != s]
                    if not any(s in self.successors(r) for r in others):
                        cur.discard(s)
                        changed = True
        return frozenset(cur)

    def state_delta(self, q: LTL) -> list[_Trans]:
        """Transitions of VWAA state ``q`` with the 'discharged' flag."""
        hit = self._state_delta.get(q)
        if hit is None:
            ev = _is_eventuality(q)
            hit = [(g, e, ev and q not in e) for g, e in self.delta(q)]
            self._state_delta[q] = hit
        return hit


def _top_conjuncts(f: LTL) -> list[LTL]:
    if isinstance(f, And):
        return _top_conjuncts(f.left) + _top_conjuncts(f.right)
    return [f]


def _minimal_sets(sets: list[frozenset]) -> list[frozenset]:
    out: list[frozenset] = []
    for s in sorted(set(sets), key=len):
        if not any(o <= s for o in out):
            out.append(s)
    return out


#: Largest transition product built while translating (VWAA and GBA steps), and
#: largest GBA: past these the automaton would not fit the planner anyway.
MAX_PRODUCT = 1_000
MAX_GBA_STATES = 1_000


def _too_large(what: str, n: int, limit: int) -> FormulaError:
    return FormulaError(
        f"the formula's automaton is too large to build: {what} {n:,} (the limit is {limit:,}); "
        "simplify the formula (fewer eventualities F/U in conjunction, fewer '<->')"
    )


def _product2(
    a: list[tuple[Cube, frozenset]], b: list[tuple[Cube, frozenset]]
) -> list[tuple[Cube, frozenset]]:
    if len(a) * len(b) > MAX_PRODUCT:
        raise _too_large("a product of", len(a) * len(b), MAX_PRODUCT)
    out = []
    for ga, ea in a:
        for gb, eb in b:
            g = _cube_and(ga, gb)
            if g is not None:
                out.append((g, ea | eb))
    return out


def _gba_transitions(vwaa: _Vwaa, config: frozenset) -> list[_GTrans]:
    """Transitions of a GBA state (a set of VWAA states), pruned as built."""
    partial: list[_GTrans] = [(_EMPTY, frozenset(), frozenset())]
    # Fewest options first keeps the partial products small.
    for q in sorted(config, key=lambda s: (len(vwaa.state_delta(s)), vwaa.order(s))):
        if len(partial) * len(vwaa.state_delta(q)) > MAX_PRODUCT:
            raise _too_large("a product of", len(partial) * len(vwaa.state_delta(q)), MAX_PRODUCT)
        nxt = []
        for g1, e1, d1 in partial:
            for g2, e2, dis in vwaa.state_delta(q):
                g = _cube_and(g1, g2)
                if g is not None:
                    nxt.append((g, e1 | e2, d1 | {q} if dis else d1))
        partial = _prune(nxt)
        if not partial:
            break
    return partial


def _eventualities(f: LTL) -> list[LTL]:
    out: list[LTL] = []

    def walk(g: LTL) -> None:
        if isinstance(g, (Not, Next, Finally, Globally)):
            walk(g.arg)
        elif isinstance(g, (And, Or, Until, Release)):
            walk(g.left)
            walk(g.right)
        if _is_eventuality(g) and g not in out:
            out.append(g)

    walk(f)
    return out


def _build_gba(nnf: LTL):
    """GBA: (states, initial states, transitions {state: [(cube, target, accset)]}, k)."""
    vwaa = _Vwaa()
    evs = _eventualities(nnf)
    index = {u: i for i, u in enumerate(evs)}
    k = len(evs)
    inits = list(dict.fromkeys(vwaa.normalise(c) for c in vwaa.bar(nnf)))
    trans: dict[frozenset, list[tuple[Cube, frozenset, frozenset]]] = {}
    todo = list(inits)
    while todo:
        cfg = todo.pop()
        if cfg in trans:
            continue
        if len(trans) >= MAX_GBA_STATES:
            raise _too_large("more states than", len(trans), MAX_GBA_STATES)
        out = []
        for g, target, discharged in _gba_transitions(vwaa, cfg):
            acc = frozenset(index[u] for u in evs if u not in target or u in discharged)
            # Acceptance is read on the raw target; the state is its normal form.
            out.append((g, vwaa.normalise(target), acc))
        # Final dominance with the real acceptance sets.
        trans[cfg] = _prune(out)
        for _, target, _ in trans[cfg]:
            if target not in trans:
                todo.append(target)
    return inits, trans, k


def _merge_gba(inits: list[frozenset], trans: _Gba) -> tuple[list[frozenset], _Gba]:
    """Merge GBA states with identical outgoing transitions (to a fixpoint)."""
    rep = {s: s for s in trans}
    while True:
        sig: dict[frozenset, frozenset] = {}
        changed = False
        for s in trans:
            if rep[s] != s:
                continue
            key = frozenset((g, rep[t], a) for g, t, a in trans[s])
            if key in sig:
                rep[s] = sig[key]
                changed = True
            else:
                sig[key] = s
        # Follow chains so every state points at a surviving representative.
        for s in rep:
            r = rep[s]
            while rep[r] != r:
                r = rep[r]
            rep[s] = r
        if not changed:
            break
    new_trans = {}
    for s in trans:
        if rep[s] == s:
            new_trans[s] = _prune((g, rep[t], a) for g, t, a in trans[s])
    new_inits = list(dict.fromkeys(rep[i] for i in inits))
    return new_inits, new_trans


def _useful_gba(inits, trans, k):
    """Keep GBA states reachable from an initial state that can reach acceptance."""
    g = nx.DiGraph()
    g.add_nodes_from(trans)
    for s, ts in trans.items():
        for _, t, _ in ts:
            g.add_edge(s, t)
    cond = nx.condensation(g)
    members = cond.graph["mapping"]
    good_comp = set()
    for c in cond.nodes:
        comp = cond.nodes[c]["members"]
        seen = set()
        internal = False
        for s in comp:
            for _, t, acc in trans[s]:
                if t in comp:
                    internal = True
                    seen |= acc
        if internal and len(seen) == k:
            good_comp.add(c)
    alive_comp = set()
    for c in reversed(list(nx.topological_sort(cond))):
        if c in good_comp or any(d in alive_comp for d in cond.successors(c)):
            alive_comp.add(c)
    alive = {s for s in trans if members[s] in alive_comp}
    reach = set()
    stack = [i for i in inits if i in alive]
    while stack:
        s = stack.pop()
        if s in reach:
            continue
        reach.add(s)
        stack.extend(t for _, t, _ in trans[s] if t in alive)
    new_trans = {s: [(c, t, a) for c, t, a in trans[s] if t in reach] for s in reach}
    return [i for i in inits if i in reach], new_trans


def _degeneralise(inits, trans, k, enter_top: bool = True, reverse: bool = False):
    """State-based Buchi automaton with a per-SCC acceptance counter.

    ``enter_top``: a run entering a component starts at the accepting level
    (sound: one extra accepting visit changes nothing) instead of level 0; it
    often saves the level-0 copy of states.  ``reverse`` counts the sets in
    the reverse order.  The caller keeps the smallest variant.

    Returns (n_states, initial, accepting, {(src, dst): set(cubes)}, labels).
    """
    g = nx.DiGraph()
    g.add_nodes_from(trans)
    for s, ts in trans.items():
        for _, t, _ in ts:
            g.add_edge(s, t)
    comp_of: dict[frozenset, int] = {}
    sccs = list(nx.strongly_connected_components(g))
    for ci, comp in enumerate(sccs):
        for s in comp:
            comp_of[s] = ci
    # Per component: which sets still need counting (None = never accepting).
    need: dict[int, tuple[int, ...] | None] = {}
    for ci, comp in enumerate(sccs):
        internal = [acc for s in comp for _, t, acc in trans[s] if t in comp]
        if not internal or len(frozenset().union(*internal)) < k:
            need[ci] = None
        else:
            counted = tuple(i for i in range(k) if not all(i in a for a in internal))
            need[ci] = counted[::-1] if reverse else counted

    ids: dict[tuple, int] = {}
    labels: dict[int, object] = {}
    accepting: set[int] = set()
    edges: dict[tuple[int, int], set] = {}

    def node(s: frozenset, level: int) -> int:
        key = (s, level)
        if key not in ids:
            ids[key] = len(ids)
            n = ids[key]
            labels[n] = (s, level)  # stringified once, for the final states only
            req = need[comp_of[s]]
            if req is not None and level == len(req):
                accepting.add(n)
            todo.append(key)
        return ids[key]

    todo: list[tuple] = []

    def entry(s: frozenset) -> int:
        req = need[comp_of[s]]
        return len(req) if (enter_top and req is not None) else 0

    init_ids = [node(s, entry(s)) for s in inits]
    while todo:
        s, level = todo.pop()
        src = ids[(s, level)]
        req = need[comp_of[s]]
        for cube, t, acc in trans[s]:
            if req is None or comp_of[t] != comp_of[s]:
                new_level = entry(t)
            else:
                i = 0 if level == len(req) else level
                while i < len(req) and req[i] in acc:
                    i += 1
                new_level = i
            dst = node(t, new_level)
            edges.setdefault((src, dst), set()).add(cube)
    return len(ids), init_ids, accepting, edges, labels


_SIMPLIFIED: dict[frozenset, frozenset] = {}


def simplify_cubes(cubes: Iterable[Cube]) -> frozenset:
    """A smaller equivalent set of cubes: absorption and merging ``x&l | x&!l``."""
    key = frozenset(cubes)
    hit = _SIMPLIFIED.get(key)
    if hit is None:
        if len(_SIMPLIFIED) > 100_000:  # bound the memo in long-running processes
            _SIMPLIFIED.clear()
        hit = _SIMPLIFIED[key] = _simplify_cubes(key)
    return hit


def _simplify_cubes(cubes: frozenset) -> frozenset:
    cur = set(cubes)
    changed = True
    while changed:
        changed = False
        if _EMPTY in cur:
            return frozenset((_EMPTY,))
        lst = sorted(cur, key=len)
        kept: list[Cube] = []
        for c in lst:
            if not any(k <= c for k in kept):
                kept.append(c)
        if len(kept) != len(cur):
            changed = True
        cur = set(kept)
        merged = None
        for a, b in itertools.combinations(sorted(cur, key=sorted), 2):
            if len(a) == len(b):
                diff = a ^ b
                if len(diff) == 2:
                    (n1, v1), (n2, v2) = sorted(diff)
                    if n1 == n2 and v1 != v2:
                        merged = (a, b, a & b)
                        break
        if merged is not None:
            a, b, c = merged
            cur.discard(a)
            cur.discard(b)
            cur.add(c)
            changed = True
    return frozenset(cur)


def _simplify_ba(
    n: int,
    initial: int,
    accepting: set[int],
    edges: dict[tuple[int, int], set],
    labels: dict[int, object],
) -> _Ba:
    """Remove useless states and merge bisimilar ones; returns the same tuple."""
    succ: dict[int, set[int]] = {q: set() for q in range(n)}
    for s, t in edges:
        succ[s].add(t)
    # Useful = can reach an accepting state that lies on a cycle.
    g = nx.DiGraph()
    g.add_nodes_from(range(n))
    g.add_edges_from(edges)
    on_cycle = set()
    for comp in nx.strongly_connected_components(g):
        if len(comp) > 1 or any(g.has_edge(q, q) for q in comp):
            on_cycle |= comp
    seeds = [q for q in accepting if q in on_cycle]
    useful = set(seeds)
    rg = g.reverse(copy=False)
    for q in seeds:
        useful |= nx.descendants(rg, q)
    reach = {initial} | nx.descendants(g, initial)
    alive = (useful & reach) | {initial}
    edges = {(s, t): c for (s, t), c in edges.items() if s in alive and t in alive}
    # Bisimulation: refine blocks by (accepting, {block: guard}).
    out_of: dict[int, list[tuple[int, set]]] = {q: [] for q in alive}
    for (s, t), c in edges.items():
        out_of[s].append((t, c))
    # block ids: accepting or not (bools) to start, refined into ints
    block: dict[int, int] = {q: (q in accepting) for q in alive}
    while True:
        sig = {}
        for q in alive:
            out: dict[object, set] = {}
            for t, c in out_of[q]:
                out.setdefault(block[t], set()).update(c)
            sig[q] = (block[q], frozenset((b, simplify_cubes(cs)) for b, cs in out.items()))
        names: dict[object, int] = {}
        new_block = {q: names.setdefault(sig[q], len(names)) for q in sorted(alive)}
        if len(set(new_block.values())) == len(set(block.values())):
            block = new_block
            break
        block = new_block
    # Renumber: initial first, then by first appearance.
    order = sorted(alive, key=lambda q: (q != initial, q))
    num: dict[object, int] = {}
    for q in order:
        num.setdefault(block[q], len(num))
    new_edges: dict[tuple[int, int], set] = {}
    for (s, t), c in edges.items():
        new_edges.setdefault((num[block[s]], num[block[t]]), set()).update(c)
    new_acc = {num[block[q]] for q in alive if q in accepting}
    new_labels: dict[int, object] = {}
    for q in order:
        new_labels.setdefault(num[block[q]], labels.get(q, ""))
    return len(num), 0, new_acc, new_edges, new_labels


@lru_cache(maxsize=4096)
def _translate_nnf(nnf: LTL) -> tuple:
    inits, trans, k = _build_gba(nnf)
    inits, trans = _merge_gba(inits, trans)
    inits, trans = _useful_gba(inits, trans, k)
    if not inits:
        return 1, 0, frozenset(), {}, {0: "false"}
    longest = _longest_requirement(trans, k)
    variants = [(True, False)]
    if longest >= 1:
        variants.append((False, False))
    if longest >= 2:
        variants += [(True, True), (False, True)]
    best = None
    for enter_top, reverse in variants:
        cand = _finish_ba(*_degeneralise(inits, trans, k, enter_top, reverse))
        key = (cand[0], sum(len(c) for c in cand[3].values()))
        if best is None or key < best[0]:
            best = (key, cand)
    assert best is not None  # variants is never empty
    return best[1]


def _longest_requirement(trans, k: int) -> int:
    """Most acceptance sets the counter must track in one component.

    When it is 0 or 1 the degeneralisation variants coincide in part, and the
    caller skips the redundant ones.
    """
    g = nx.DiGraph()
    g.add_nodes_from(trans)
    for s, ts in trans.items():
        for _, t, _ in ts:
            g.add_edge(s, t)
    longest = 0
    for comp in nx.strongly_connected_components(g):
        internal = [acc for s in comp for _, t, acc in trans[s] if t in comp]
        if internal and len(frozenset().union(*internal)) == k:
            longest = max(longest, sum(1 for i in range(k) if not all(i in a for a in internal)))
    return longest


def _finish_ba(n, init_ids, accepting, edges, labels):
    if len(init_ids) == 1:
        initial = init_ids[0]
    else:
        # A fresh initial state with the union of the initial states' edges;
        # it is never re-entered, so its acceptance does not matter.
        initial = n
        labels[initial] = "init"
        n += 1
        for (s, t), c in list(edges.items()):
            if s in init_ids:
                edges.setdefault((initial, t), set()).update(c)
    n, initial, accepting, edges, labels = _simplify_ba(n, initial, accepting, edges, labels)
    frozen = {
        st: tuple(sorted(simplify_cubes(c), key=lambda c: (len(c), sorted(c))))
        for st, c in edges.items()
    }
    return n, initial, frozenset(accepting), frozen, {q: _label(v) for q, v in labels.items()}


def _label(raw) -> str:
    if isinstance(raw, str):
        return raw
    states, level = raw
    text = "{" + ", ".join(sorted(str(q) for q in states)) + "}"
    return f"{text}/{level}" if level else text


def translate(formula: LTL | str, zones=None) -> BuchiAutomaton:
    """Translate an LTL formula into a state-based Buchi automaton.

    Parameters
    ----------
    formula:
        An AST from :func:`rmpp.ltl.parse_ltl` or formula text (parsed with ``zones``).
    zones:
        Passed to :func:`rmpp.ltl.parse_ltl` when ``formula`` is text.

    Returns
    -------
    BuchiAutomaton
        Accepting exactly the infinite words (sequences of sets of active zones)
        that satisfy the formula; edge guards are :mod:`rmpp.logic` formulas.
    """
    if isinstance(formula, str):
        ast = parse_ltl(formula, zones)
    else:
        check_depth(formula)  # formulas built in code meet the parser's limits too
        ast = formula
    n, initial, accepting, edges, labels = _translate_nnf(to_nnf(ast))
    edge_objs = {(s, t): Edge(s, t, cubes) for (s, t), cubes in edges.items()}
    return BuchiAutomaton(
        n_states=n,
        initial=initial,
        accepting=accepting,
        edges=edge_objs,
        formula=formula,
        labels=dict(labels),
    )
