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
multi-letter zone names are accepted when the caller passes them.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

from rmpp.environment import OBSTACLE_LETTER, Environment
from rmpp.errors import FormulaError
from rmpp.ltl.ast import (
    FALSE,
    LTL,
    TRUE,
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
)

__all__ = ["parse_ltl"]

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


class _Parser:
    def __init__(self, text: str, zones: ZonesLike):
        self.text = text
        self.letters, self.names = _zone_table(zones)
        self.toks = self._tokenize()
        self.i = 0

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
    def peek(self) -> tuple[str, str, int]:
        return self.toks[self.i]

    def take(self) -> tuple[str, str, int]:
        tok = self.toks[self.i]
        self.i += 1
        return tok

    def at_op(self, *ops: str) -> bool:
        kind, value, _ = self.peek()
        return kind == "op" and value in ops

    def parse(self) -> LTL:
        if self.peek()[0] == "end":
            raise self.error("empty formula", 1)
        f = self.iff()
        kind, value, col = self.peek()
        if kind != "end":
            if value == ")":
                raise self.error("unmatched ')'", col)
            raise self.error(f"unexpected {value!r} (expected an operator or the end)", col)
        return f

    def iff(self) -> LTL:
        f = self.imp()
        while self.at_op("<->"):
            self.take()
            f = Iff(f, self.imp())
        return f

    def imp(self) -> LTL:
        f = self.disj()
        if self.at_op("->"):
            self.take()
            return Implies(f, self.imp())
        return f

    def disj(self) -> LTL:
        f = self.conj()
        while self.at_op("|"):
            self.take()
            f = Or(f, self.conj())
        return f

    def conj(self) -> LTL:
        f = self.until()
        while self.at_op("&"):
            self.take()
            f = And(f, self.until())
        return f

    def until(self) -> LTL:
        f = self.unary()
        if self.at_op("U", "R"):
            op = self.take()[1]
            right = self.until()
            return Until(f, right) if op == "U" else Release(f, right)
        return f

    def unary(self) -> LTL:
        if self.at_op("!", "X", "F", "G"):
            op = self.take()[1]
            arg = self.unary()
            return {"!": Not, "X": Next, "F": Finally, "G": Globally}[op](arg)
        return self.primary()

    def primary(self) -> LTL:
        kind, value, col = self.take()
        if kind == "zone":
            return Atom(value)
        if kind == "const":
            return TRUE if value == "true" else FALSE
        if kind == "op" and value == "(":
            f = self.iff()
            k2, v2, c2 = self.take()
            if not (k2 == "op" and v2 == ")"):
                what = "the end of the formula" if k2 == "end" else repr(v2)
                raise self.error(f"expected ')' to close the '(' at column {col}, got {what}", c2)
            return f
        if kind == "end":
            raise self.error("formula ends where an operand was expected", col)
        raise self.error(
            f"unexpected {value!r} (expected a zone, 'true', 'false', a unary operator or '(')",
            col,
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
