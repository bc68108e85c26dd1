"""Boolean mission goals: parser, negation normal form and CNF.

Syntax (lowest precedence first)::

    iff   := imp ( '<->' imp )*          left-associative
    imp   := or ( '->' imp )?            right-associative
    or    := and ( '|' and )*
    and   := unary ( '&' unary )*
    unary := '!' unary | atom
    atom  := zone | 'true' | 'false' | '(' iff ')'

``&&`` and ``||`` are accepted as spellings of ``&`` and ``|``.

Limits (hostile input gets a :class:`~rmpp.errors.FormulaError` naming the
limit, never a ``RecursionError``): at most :data:`MAX_LENGTH` characters,
parentheses nested at most :data:`MAX_DEPTH` deep, and at most
:data:`MAX_SIZE` operators and zones once ``<->`` is expanded.  Chains of
``!``, ``&``, ``|`` and ``->`` of any length are read in loops.  A zone is a
letter ``b``..``z`` (case-insensitive, ``a`` is reserved for obstacles) or, when
the caller passes zone names, one of those names.  The result is an
:mod:`rmpp.logic` formula over lower-case zone letters.

CNF (:func:`to_cnf`) first tries plain distribution over the negation normal
form and keeps it when it stays small; otherwise it introduces auxiliary
variables Plaisted-Greenbaum style (one implication per sub-formula, which is
enough because every sub-formula of an NNF occurs positively), so the clause
count is linear in the formula size.  Auxiliary variables start with ``_``
and never collide with zone letters.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from rmpp.environment import OBSTACLE_LETTER
from rmpp.errors import FormulaError
from rmpp.logic import FALSE, TRUE, And, Const, Formula, Not, Or, Var, and_, not_, or_

__all__ = [
    "CNF",
    "Literal",
    "parse_boolean",
    "to_nnf",
    "to_cnf",
    "zone_polarity",
]

_TOKEN = re.compile(r"\s*(?:(<->)|(->)|(&&|\|\||[!&|()])|([A-Za-z_][A-Za-z0-9_]*)|(\S))")


def _tokenize(text: str) -> list[tuple[str, str, int]]:
    """Tokens as ``(kind, text, column)``; kind in op/id/end; column 1-based."""
    out: list[tuple[str, str, int]] = []
    pos = 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:  # only trailing whitespace is left
            break
        col = m.start(m.lastindex) + 1 if m.lastindex else pos + 1
        if m.group(1) or m.group(2) or m.group(3):
            tok = m.group(1) or m.group(2) or m.group(3)
            tok = {"&&": "&", "||": "|"}.get(tok, tok)
            out.append(("op", tok, col))
        elif m.group(4):
            out.append(("id", m.group(4), col))
        elif m.group(5):
            raise FormulaError(f"unexpected character {m.group(5)!r}", formula=text, column=col)
        pos = m.end()
    out.append(("end", "", len(text) + 1))
    return out


#: Longest goal text accepted, characters.
MAX_LENGTH = 20_000
#: Deepest nesting of parentheses accepted.
MAX_DEPTH = 64
#: Largest formula accepted once ``<->`` is expanded (each one copies both
#: operands twice), in operators and zones.
MAX_SIZE = 20_000

# Upper-case letters that are temporal operators in LTL: seen where a Boolean
# operator is expected they mean the goal was written for the wrong mission kind.
_TEMPORAL = frozenset("FGXURWM")


class _Parser:
    """Recursive descent with every chain read in a loop.

    Only parentheses recurse (bounded by :data:`MAX_DEPTH`); ``!`` runs,
    ``&``/``|`` chains and ``->`` chains are loops, so a long goal costs
    no stack.  Each method returns ``(formula, size)``, ``size`` the
    formula's size with ``<->`` expanded (checked against :data:`MAX_SIZE`
    before the expansion is built).
    """

    def __init__(self, text: str, resolve):
        self.text = text
        if len(text) > MAX_LENGTH:
            raise FormulaError(
                f"the goal is {len(text):,} characters long; the limit is {MAX_LENGTH:,}"
            )
        self.toks = _tokenize(text)
        self.i = 0
        self.depth = 0
        self.resolve = resolve

    def peek(self) -> tuple[str, str, int]:
        return self.toks[self.i]

    def take(self) -> tuple[str, str, int]:
        t = self.toks[self.i]
        self.i += 1
        return t

    def error(self, msg: str, col: int) -> FormulaError:
        return FormulaError(msg, formula=self.text, column=col)

    def unexpected(self, kind: str, tok: str, col: int, expected: str) -> FormulaError:
        if kind == "id" and tok in _TEMPORAL:
            return self.error(
                f"{tok!r} is a temporal (LTL) operator: a Boolean goal has only "
                "! & | -> <-> (use mission kind 'ltl' for temporal formulas)",
                col,
            )
        return self.error(f"unexpected {tok!r} ({expected})", col)

    def parse(self) -> Formula:
        if self.peek()[0] == "end":
            raise self.error("empty formula", 1)
        f, _ = self.iff()
        kind, tok, col = self.peek()
        if kind != "end":
            raise self.unexpected(kind, tok, col, "expected an operator or the end")
        return f

    def at(self, op: str) -> bool:
        kind, tok, _ = self.peek()
        return kind == "op" and tok == op

    def iff(self) -> tuple[Formula, int]:
        f, n = self.imp()
        while self.at("<->"):
            col = self.take()[2]
            g, m = self.imp()
            size = 2 * (n + m) + 3
            if size > MAX_SIZE:
                raise self.error(
                    f"the goal is too large once '<->' is expanded ({size:,} operators "
                    f"and zones; the limit is {MAX_SIZE:,})",
                    col,
                )
            f, n = or_(and_(f, g), and_(not_(f), not_(g))), size
        return f, n

    def imp(self) -> tuple[Formula, int]:
        parts = [self.or_expr()]
        while self.at("->"):
            self.take()
            parts.append(self.or_expr())
        f, n = parts[-1]
        for g, m in reversed(parts[:-1]):  # right-associative: a -> (b -> c)
            f, n = or_(not_(g), f), n + m + 2
        return f, n

    def or_expr(self) -> tuple[Formula, int]:
        parts = [self.and_expr()]
        while self.at("|"):
            self.take()
            parts.append(self.and_expr())
        return or_(*(f for f, _ in parts)), sum(n for _, n in parts) + len(parts) - 1

    def and_expr(self) -> tuple[Formula, int]:
        parts = [self.unary()]
        while self.at("&"):
            self.take()
            parts.append(self.unary())
        return and_(*(f for f, _ in parts)), sum(n for _, n in parts) + len(parts) - 1

    def unary(self) -> tuple[Formula, int]:
        negations = 0
        while self.at("!"):
            self.take()
            negations += 1
        f, n = self.atom()
        if negations % 2:  # !!x is x
            return not_(f), n + 1
        return f, n

    def atom(self) -> tuple[Formula, int]:
        kind, tok, col = self.take()
        if kind == "op" and tok == "(":
            self.depth += 1
            if self.depth > MAX_DEPTH:
                raise self.error(f"parentheses nested more than {MAX_DEPTH} deep (the limit)", col)
            f = self.iff()
            k2, t2, c2 = self.take()
            if not (k2 == "op" and t2 == ")"):
                if k2 == "id" and t2 in _TEMPORAL:
                    raise self.unexpected(k2, t2, c2, "")
                raise self.error(f"expected ')' to close the '(' at column {col}", c2)
            self.depth -= 1
            return f
        if kind == "id":
            low = tok.lower()
            if low == "true":
                return TRUE, 1
            if low == "false":
                return FALSE, 1
            return Var(self.resolve(tok, col)), 1
        if kind == "end":
            raise self.error("formula ends where a zone, '!' or '(' was expected", col)
        raise self.error(f"unexpected {tok!r} (expected a zone, '!' or '(')", col)


def _make_resolver(text: str, zones):
    """A function identifier -> zone letter, raising FormulaError with a column."""
    letters: set[str] | None = None
    names: dict[str, str] = {}
    if zones is not None:
        if isinstance(zones, Mapping):
            names = {str(k): str(v).lower() for k, v in zones.items()}
            letters = set(names.values())
        else:
            letters = {str(z).lower() for z in zones}

    def resolve(tok: str, col: int) -> str:
        if tok in names and len(tok) > 1:
            return names[tok]
        low = tok.lower()
        if low == OBSTACLE_LETTER:
            raise FormulaError(
                "'a' is reserved for obstacles and cannot appear in a goal; zones are b, c, ...",
                formula=text,
                column=col,
            )
        if len(low) != 1 or not ("b" <= low <= "z"):
            known = f" (known names: {', '.join(sorted(names))})" if names else ""
            raise FormulaError(
                f"unknown zone {tok!r}: zones are single letters b..z{known}",
                formula=text,
                column=col,
            )
        if letters is not None and low not in letters:
            defined = ", ".join(sorted(letters)) or "none"
            raise FormulaError(
                f"zone {low!r} is not defined in this scenario (zones: {defined})",
                formula=text,
                column=col,
            )
        return low

    return resolve


def parse_boolean(text: str, zones: Sequence[str] | Mapping[str, str] | None = None) -> Formula:
    """Parse a Boolean goal into an :mod:`rmpp.logic` formula.

    Parameters
    ----------
    text:
        The goal, e.g. ``"B & !C"`` or ``"(b | c) -> d"``.
    zones:
        ``None`` accepts any letter ``b``..``z``; a sequence of letters restricts
        the goal to them; a mapping ``name -> letter`` also allows names (the
        mapping's letters are the defined zones; include ``letter -> letter``).

    Returns
    -------
    Formula
        Over lower-case zone letters.

    Raises
    ------
    FormulaError
        With the 1-based ``column`` of the offending token.
    """
    if not isinstance(text, str):
        raise FormulaError(f"a Boolean goal must be a string, got {type(text).__name__}")
    return _Parser(text, _make_resolver(text, zones)).parse()


def to_nnf(f: Formula, negate: bool = False) -> Formula:
    """Negation normal form: ``Not`` only directly above ``Var``."""
    if isinstance(f, Const):
        return Const(f.value != negate)
    if isinstance(f, Var):
        return not_(f) if negate else f
    if isinstance(f, Not):
        return to_nnf(f.arg, not negate)
    if isinstance(f, And):
        parts = [to_nnf(a, negate) for a in f.args]
        return or_(*parts) if negate else and_(*parts)
    if isinstance(f, Or):
        parts = [to_nnf(a, negate) for a in f.args]
        return and_(*parts) if negate else or_(*parts)
    raise TypeError(f"not a propositional formula: {f!r}")


Literal = tuple[str, bool]  # (variable, positive)


@dataclass(frozen=True)
class CNF:
    """A conjunction of clauses; each clause is a disjunction of literals.

    ``clauses == ()`` means *true*; a clause ``()`` means *false*.
    ``aux`` lists the auxiliary variables (names starting with ``_``).
    """

    clauses: tuple[tuple[Literal, ...], ...]
    zones: tuple[str, ...]
    aux: tuple[str, ...] = ()

    @property
    def unsatisfiable(self) -> bool:
        return any(len(c) == 0 for c in self.clauses)

    def unit_values(self) -> dict[str, bool]:
        """Variables fixed by unit clauses."""
        return {c[0][0]: c[0][1] for c in self.clauses if len(c) == 1}


def _clause_key(clause: Iterable[Literal]) -> tuple[Literal, ...] | None:
    """Sorted, de-duplicated clause, or None when it is a tautology."""
    s = set(clause)
    if any((v, not p) in s for v, p in s):
        return None
    return tuple(sorted(s))


def _negated_name(g: Not) -> str:
    """Zone under a negation of an NNF, where ``Not`` sits only directly above ``Var``."""
    if not isinstance(g.arg, Var):
        raise TypeError(f"not in negation normal form: {g!r}")
    return g.arg.name


def _distribute(f: Formula, limit: int) -> list[tuple[Literal, ...]] | None:
    """CNF of an NNF by distribution, or None once it exceeds ``limit`` clauses."""
    if isinstance(f, Const):
        return [] if f.value else [()]
    if isinstance(f, Var):
        return [((f.name, True),)]
    if isinstance(f, Not):
        return [((_negated_name(f), False),)]
    if isinstance(f, And):
        out: list[tuple[Literal, ...]] = []
        for a in f.args:
            sub = _distribute(a, limit)
            if sub is None:
                return None
            out.extend(sub)
            if len(out) > limit:
                return None
        return out
    if not isinstance(f, Or):
        raise TypeError(f"not a propositional formula: {f!r}")
    # Or: cross product of the operands' clause sets
    acc: list[tuple[Literal, ...]] = [()]
    for a in f.args:
        sub = _distribute(a, limit)
        if sub is None:
            return None
        new = []
        for c1 in acc:
            for c2 in sub:
                k = _clause_key(c1 + c2)
                if k is not None:
                    new.append(k)
        acc = new
        if len(acc) > limit:
            return None
    return acc


def _tseitin(f: Formula) -> tuple[list[tuple[Literal, ...]], list[str]]:
    """Plaisted-Greenbaum encoding of an NNF (equisatisfiable, linear size)."""
    clauses: list[tuple[Literal, ...]] = []
    aux: list[str] = []
    seen: dict[int, Literal] = {}  # shared sub-formulas (from '<->') get one variable

    def lit(g: Formula) -> Literal:
        if isinstance(g, Var):
            return (g.name, True)
        if isinstance(g, Not):
            return (_negated_name(g), False)
        if id(g) in seen:
            return seen[id(g)]
        # constants are folded away by and_/or_, so only the operators remain
        if not isinstance(g, (And, Or)):
            raise TypeError(f"not a propositional formula in NNF: {g!r}")
        name = f"_t{len(aux)}"
        seen[id(g)] = (name, True)
        aux.append(name)
        kids = [lit(a) for a in g.args]
        if isinstance(g, And):  # t -> each kid
            for k in kids:
                clauses.append(((name, False), k))
        else:  # t -> some kid
            clauses.append(((name, False), *kids))
        return (name, True)

    if isinstance(f, Const):
        return ([] if f.value else [()]), aux
    if isinstance(f, And):
        for a in f.args:
            clauses.append((lit(a),))
        return clauses, aux
    clauses.append((lit(f),))
    return clauses, aux


def to_cnf(f: Formula, *, max_clauses: int = 256) -> CNF:
    """Conjunctive normal form of ``f`` without exponential blow-up.

    Parameters
    ----------
    f:
        A formula over zone letters.
    max_clauses:
        Distribution is kept while it yields at most this many clauses;
        beyond that, auxiliary variables are introduced.

    Returns
    -------
    CNF
        Equivalent to ``f`` over its zones when ``aux`` is empty, otherwise
        equisatisfiable: every model of the CNF restricted to the zones is a
        model of ``f``, and every model of ``f`` extends to one.
    """
    nnf = to_nnf(f)
    zones = tuple(sorted(_vars(nnf)))
    dist = _distribute(nnf, max_clauses)
    if dist is not None:
        seen: dict[tuple[Literal, ...], None] = {}
        for c in dist:
            k = _clause_key(c)
            if k is not None:
                seen.setdefault(k, None)
        return CNF(tuple(seen), zones)
    clauses, aux = _tseitin(nnf)
    return CNF(tuple(tuple(c) for c in clauses), zones, tuple(aux))


def _vars(f: Formula) -> set[str]:
    if isinstance(f, Var):
        return {f.name}
    if isinstance(f, Const):
        return set()
    if isinstance(f, Not):
        return _vars(f.arg)
    if not isinstance(f, (And, Or)):
        raise TypeError(f"not a propositional formula: {f!r}")
    return set().union(*(_vars(a) for a in f.args))


def zone_polarity(f: Formula) -> dict[str, str]:
    """How each zone occurs in the NNF of ``f``: ``"pos"``, ``"neg"`` or ``"both"``.

    A zone that occurs only positively is one the goal can only want active
    (activating it never falsifies ``f``); only negatively, one it can only
    want inactive.
    """
    out: dict[str, str] = {}

    def walk(g: Formula) -> None:
        if isinstance(g, Var):
            out[g.name] = "pos" if out.get(g.name, "pos") == "pos" else "both"
        elif isinstance(g, Not):
            name = _negated_name(g)
            out[name] = "neg" if out.get(name, "neg") == "neg" else "both"
        elif isinstance(g, (And, Or)):
            for a in g.args:
                walk(a)

    walk(to_nnf(f))
    return out
