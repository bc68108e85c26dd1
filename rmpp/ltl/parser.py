"""LTL parser over zone letters.

Grammar (lowest precedence first)::

    iff     := imp ( '<->' imp )*            left-associative
    imp     := or ( '->' imp )?              right-associative
    or      := and ( '|' and )*
    and     := until ( '&' until )*
    until   := unary ( ('U' | 'R') until )?  right-associative
    unary   := ('!' | 'X' | 'F' | 'G') unary | primary
    primary := zone | 'true' | 'false' | '(' iff ')'

So unary operators bind tightest, ``U``/``R`` bind tighter than ``&``:
``!d U c & F b`` is ``((!d) U c) & (F b)`` and ``a U b U c`` is ``a U (b U c)``.
Spellings also accepted: ``~`` for ``!``, ``&&``, ``||``, ``=>``, ``<=>``,
``[]`` for ``G`` and ``<>`` for ``F``.

Letters.  The upper-case letters ``F G X U R`` are always operators; every
other letter, in either case, is a zone (so ``B`` and ``b`` are the same zone,
and the zones ``f g r u x`` must be written in lower case).  A word made of
unary operators optionally followed by one letter is split, so ``GFb`` reads
``G F b`` and ``GF b`` reads ``G F b``.  ``a`` is reserved for obstacles and rejected.  Optional
multi-letter zone names are accepted when the caller passes them.  ``W``, ``M``
and ``V`` (weak until, strong release and another spelling of release in other
tools) are not operators: where an operator is expected they are an error that
says so, elsewhere the zones w, m, v.

Limits (hostile input gets a :class:`~rmpp.errors.FormulaError` naming the
limit, never a ``RecursionError``): at most :data:`MAX_LENGTH` characters and
a nesting depth (parentheses, and operators in the tree) of at most
:data:`MAX_DEPTH`.  ``&`` and ``|`` chains are balanced trees
(:func:`rmpp.ltl.ast.chain`), so a chain of any length is shallow.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

from rmpp.environment import OBSTACLE_LETTER, Environment
from rmpp.errors import FormulaError
from rmpp.ltl.ast import (
    BINARY,
    FALSE,
    LTL,
    TRUE,
    UNARY,
    And,
    Atom,
    Finally,
    Globally,
    Iff,
    Implies,
    Next,
    Not,
    Or,
    Release,
    Until,
    chain,
)

__all__ = ["parse_ltl", "check_depth", "MAX_DEPTH", "MAX_LENGTH", "MAX_SIZE"]

_TOKEN = re.compile(
    r"\s*(?:(<->|<=>|->|=>|&&|\|\||\[\]|<>|[!~&|()])|([A-Za-z_][A-Za-z0-9_]*)|(\S))"
)
_SPELLING = {"<=>": "<->", "=>": "->", "&&": "&", "||": "|", "~": "!", "[]": "G", "<>": "F"}
_OPERATOR_LETTERS = frozenset("FGXUR")
_SPLITTABLE = re.compile(r"[FGX]+[A-Za-z]?")

ZonesLike = Sequence[str] | Mapping[str, str] | Environment | None


def _zone_table(zones: ZonesLike) -> tuple[set[str] | None, dict[str, str]]:
    """(allowed letters or None for any, name -> letter)."""
    if zones is None:
        return None, {}
    if isinstance(zones, Environment):
        letters = list(zones.zone_letters)
        names = {n: ltr for n, ltr in zip(zones.zone_names, letters) if n != ltr}
        return set(letters), names
    if isinstance(zones, Mapping):
        names = {str(k): str(v).lower() for k, v in zones.items()}
        return set(names.values()), names
    return {str(z).lower() for z in zones}, {}


#: Longest formula text accepted, characters.
MAX_LENGTH = 20_000
#: Deepest nesting accepted: of parentheses, and of operators in the tree
#: (:func:`check_depth`).
MAX_DEPTH = 64
#: Largest formula accepted once ``<->`` is expanded, operators and zones.
MAX_SIZE = 20_000


class _Parser:
    def __init__(self, text: str, zones: ZonesLike):
        self.text = text
        if len(text) > MAX_LENGTH:
            raise FormulaError(
                f"the formula is {len(text):,} characters long; the limit is {MAX_LENGTH:,}"
            )
        self.letters, self.names = _zone_table(zones)
        self.toks = self._tokenize()
        self.i = 0
        self.depth = 0

    def error(self, message: str, column: int) -> FormulaError:
        return FormulaError(message, formula=self.text, column=column)

    # -- lexing ---------------------------------------------------------------
    def _tokenize(self) -> list[tuple[str, str, int]]:
        """Tokens ``(kind, value, column)``, kind in op/zone/const/end."""
        out: list[tuple[str, str, int]] = []
        pos = 0
        text = self.text
        while True:
            m = _TOKEN.match(text, pos)
            if m is None:
                break
            # every match goes through exactly one of the three groups
            assert m.lastindex is not None
            col = m.start(m.lastindex) + 1
            if m.group(1):
                out.append(("op", _SPELLING.get(m.group(1), m.group(1)), col))
            elif m.group(2):
                out.extend(self._word(m.group(2), col))
            else:
                raise self.error(f"unexpected character {m.group(3)!r}", col)
            pos = m.end()
        out.append(("end", "", len(text) + 1))
        return out

    def _word(self, word: str, col: int) -> list[tuple[str, str, int]]:
        if word in self.names:
            return [("zone", self.names[word], col)]
        if word.lower() in ("true", "false"):
            return [("const", word.lower(), col)]
        if len(word) == 1:
            if word in _OPERATOR_LETTERS:
                return [("op", word, col)]
            if word in _UNSUPPORTED and (
                self.letters is not None and word.lower() not in self.letters
            ):
                # not a zone here: an operator of another dialect, or an error
                # about the zone once the parser knows which (see unexpected)
                return [("foreign", word, col)]
            return [("zone", self._letter(word, col), col)]
        if _SPLITTABLE.fullmatch(word):
            toks = []
            for i, ch in enumerate(word):
                if ch in "FGX":
                    toks.append(("op", ch, col + i))
                else:
                    toks.append(("zone", self._letter(ch, col + i), col + i))
            return toks
        known = f" (known names: {', '.join(sorted(self.names))})" if self.names else ""
        raise self.error(f"unknown zone {word!r}: zones are single letters b..z{known}", col)

    def _letter(self, ch: str, col: int) -> str:
        low = ch.lower()
        if low == OBSTACLE_LETTER:
            raise self.error(
                "'a' is reserved for obstacles and cannot appear in a formula; zones are b, c, ...",
                col,
            )
        if not ("b" <= low <= "z"):
            raise self.error(f"unknown zone {ch!r}: zones are single letters b..z", col)
        if self.letters is not None and low not in self.letters:
            defined = ", ".join(sorted(self.letters)) or "none"
            raise self.error(
                f"zone {low!r} is not defined in this scenario (zones: {defined})", col
            )
        return low

    # -- parsing ----------------------------------------------------------------
    # Only parentheses recurse (at most MAX_DEPTH deep); runs of unary
    # operators and chains of binary ones are loops, so the parser itself
    # never runs out of stack.  '&' and '|' chains become balanced trees
    # (rmpp.ltl.ast.chain), so a long conjunction is shallow; the depth of the
    # finished tree is checked once (check_depth).
    def peek(self) -> tuple[str, str, int]:
        return self.toks[self.i]

    def take(self) -> tuple[str, str, int]:
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def at_op(self, *ops: str) -> bool:
        kind, value, _ = self.peek()
        return kind == "op" and value in ops

    def unexpected(self, kind: str, value: str, col: int, expected: str) -> FormulaError:
        """The error for a token where an operator or ')' was expected."""
        source = self.text[col - 1 : col]
        if kind in ("zone", "foreign") and source in _UNSUPPORTED:
            if not self.text[col : col + 1].isalnum():
                return self.error(_UNSUPPORTED[source], col)
        if value == ")":
            return self.error("unmatched ')'", col)
        return self.error(f"unexpected {value!r} ({expected})", col)

    def parse(self) -> LTL:
        if self.peek()[0] == "end":
            raise self.error("empty formula", 1)
        f = self.iff()
        kind, value, col = self.peek()
        if kind != "end":
            raise self.unexpected(kind, value, col, "expected an operator or the end")
        check_depth(f, self.text)
        return f

    def iff(self) -> LTL:
        f = self.imp()
        while self.at_op("<->"):
            self.take()
            f = Iff(f, self.imp())
        return f

    def imp(self) -> LTL:
        parts = [self.disj()]
        while self.at_op("->"):
            self.take()
            parts.append(self.disj())
        f = parts[-1]
        for g in reversed(parts[:-1]):  # right-associative
            f = Implies(g, f)
        return f

    def disj(self) -> LTL:
        parts = [self.conj()]
        while self.at_op("|"):
            self.take()
            parts.append(self.conj())
        return chain(Or, parts)

    def conj(self) -> LTL:
        parts = [self.until()]
        while self.at_op("&"):
            self.take()
            parts.append(self.until())
        return chain(And, parts)

    def until(self) -> LTL:
        parts = [self.unary()]
        ops: list[str] = []
        while self.at_op("U", "R"):
            ops.append(self.take()[1])
            parts.append(self.unary())
        f = parts[-1]
        for op, g in zip(reversed(ops), reversed(parts[:-1])):  # right-associative
            f = Until(g, f) if op == "U" else Release(g, f)
        return f

    def unary(self) -> LTL:
        ops: list[str] = []
        while self.at_op("!", "X", "F", "G"):
            ops.append(self.take()[1])
        f = self.primary()
        for op in reversed(ops):
            f = _UNARY_NODE[op](f)
        return f

    def primary(self) -> LTL:
        kind, value, col = self.take()
        if kind == "zone":
            return Atom(value)
        if kind == "foreign":  # an operand: the zone of that letter, undefined here
            self._letter(value, col)
        if kind == "const":
            return TRUE if value == "true" else FALSE
        if kind == "op" and value == "(":
            self.depth += 1
            if self.depth > MAX_DEPTH:
                raise self.error(f"parentheses nested more than {MAX_DEPTH} deep (the limit)", col)
            f = self.iff()
            k2, v2, c2 = self.take()
            if not (k2 == "op" and v2 == ")"):
                if k2 in ("zone", "foreign") and self.text[c2 - 1 : c2] in _UNSUPPORTED:
                    raise self.unexpected(k2, v2, c2, "")
                what = "the end of the formula" if k2 == "end" else repr(v2)
                raise self.error(f"expected ')' to close the '(' at column {col}, got {what}", c2)
            self.depth -= 1
            return f
        if kind == "end":
            raise self.error("formula ends where an operand was expected", col)
        raise self.error(
            f"unexpected {value!r} (expected a zone, 'true', 'false', a unary operator or '(')",
            col,
        )


_UNARY_NODE = {"!": Not, "X": Next, "F": Finally, "G": Globally}

# Operators of other LTL dialects, named when they stand where an operator is
# expected (elsewhere the letter is a zone, as the convention says).
_UNSUPPORTED = {
    "W": "weak until 'W' is not supported: write 'a W b' as '(a U b) | G a'",
    "M": "strong release 'M' is not supported: write 'a M b' as '(a R b) & F a'",
    "V": "'V' (release in some tools) is not an operator here: write 'a R b'",
}


def check_depth(f: LTL, text: str | None = None) -> int:
    """The nesting depth of ``f`` (an atom has depth 0); FormulaError past the limits.

    Limits: depth :data:`MAX_DEPTH`, and :data:`MAX_SIZE` operators and
    zones once ``<->`` is expanded (the translator needs both polarities of
    both its operands).  Computed without recursion, so it also guards
    formulas built in code before they reach the recursive algorithms
    (NNF, translation, printing).
    """
    shown = text if text is not None and len(text) <= 200 else None
    memo: dict[int, tuple[int, int]] = {}
    stack: list[tuple[LTL, bool]] = [(f, False)]
    while stack:
        g, ready = stack.pop()
        if id(g) in memo:
            continue
        kids = (
            (g.arg,) if isinstance(g, UNARY) else (g.left, g.right) if isinstance(g, BINARY) else ()
        )
        if kids and not ready:
            stack.append((g, True))
            stack.extend((k, False) for k in kids if id(k) not in memo)
            if len(stack) > 2 * MAX_DEPTH + 2 and _path_depth(stack) > MAX_DEPTH:
                raise _depth_error(shown)
            continue
        depth = 1 + max(memo[id(k)][0] for k in kids) if kids else 0
        size = sum(memo[id(k)][1] for k in kids)
        size = 2 * size + 3 if isinstance(g, Iff) else size + 1
        if depth > MAX_DEPTH:
            raise _depth_error(shown)
        if size > MAX_SIZE:
            raise FormulaError(
                f"the formula is too large once '<->' is expanded (more than {MAX_SIZE:,} "
                "operators and zones; the limit)",
                formula=shown,
            )
        memo[id(g)] = (depth, size)
    return memo[id(f)][0]


def _path_depth(stack: list) -> int:
    """Nodes on the current root-to-leaf path of the traversal (the 'ready' entries)."""
    return sum(1 for _, ready in stack if ready)


def _depth_error(shown: str | None) -> FormulaError:
    return FormulaError(
        f"the formula nests operators more than {MAX_DEPTH} deep (the limit; unary "
        "operators such as X, F, G, '!' and chains of U, R, '->', '<->' each add a "
        "level; '&' and '|' chains of n terms add about log2(n))",
        formula=shown,
    )


def parse_ltl(text: str, zones: ZonesLike = None) -> LTL:
    """Parse an LTL formula over zone letters.

    Parameters
    ----------
    text:
        The formula, e.g. ``"F(d & F(c)) & (!d U c) & !(b & c & d)"``.
    zones:
        ``None`` accepts any letter ``b``..``z``; a sequence of letters
        restricts the formula to them; a mapping ``name -> letter`` also allows
        names (its letters are the defined zones); an
        :class:`~rmpp.environment.Environment` gives its letters and names.

    Returns
    -------
    LTL
        The AST (``->``, ``<->``, ``F``, ``G`` kept as written).

    Raises
    ------
    FormulaError
        With the 1-based ``column`` of the offending token.
    """
    if not isinstance(text, str):
        raise FormulaError(f"an LTL formula must be a string, got {type(text).__name__}")
    return _Parser(text, zones).parse()
