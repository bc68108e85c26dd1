"""The LTL abstract syntax tree: immutable, hashable nodes.

The parser (:mod:`rmpp.ltl.parser`) builds these nodes and keeps ``->``,
``<->``, ``F`` and ``G`` as written, so the independent trace checker
(:mod:`rmpp.ltl.trace`) evaluates exactly what the user typed; the translator
first rewrites to negation normal form (:mod:`rmpp.ltl.nnf`).  Atoms are zone
letters in lower case (``"b"``, ``"c"``, ...).
"""

from __future__ import annotations

from dataclasses import Field, dataclass, field, fields
from typing import Any, ClassVar


class LTL:
    """Base class of LTL formulas.

    Nodes cache their hash: the translator keys dictionaries by sub-formulas
    and a recomputed recursive hash dominated its running time.
    """

    __slots__ = ()
    # Declarations only (no class attributes are created): every concrete node
    # is a frozen dataclass that carries the cached hash ``_h``.
    __dataclass_fields__: ClassVar[dict[str, Field[Any]]]
    _h: int

    def __post_init__(self) -> None:
        parts = tuple(getattr(self, f.name) for f in fields(self) if f.name != "_h")
        object.__setattr__(self, "_h", hash((type(self).__name__,) + parts))

    def __hash__(self) -> int:
        # the cached hash; the dataclass decorator replaces this on every
        # node class, so the loop after the classes puts it back
        return self._h

    def __reduce__(self) -> tuple[type[LTL], tuple[Any, ...]]:
        # Rebuild through the constructor: string hashes differ between
        # processes, so a pickled or copied node must recompute its hash.
        return (type(self), tuple(getattr(self, f.name) for f in fields(self) if f.name != "_h"))

    def __str__(self) -> str:
        return to_str(self)


@dataclass(frozen=True, slots=True)
class Const(LTL):
    value: bool
    _h: int = field(init=False, repr=False, compare=False)


@dataclass(frozen=True, slots=True)
class Atom(LTL):
    """A zone letter (lower case)."""

    name: str
    _h: int = field(init=False, repr=False, compare=False)


@dataclass(frozen=True, slots=True)
class Unary(LTL):
    """Base of the operators with one operand ``arg``."""

    arg: LTL
    _h: int = field(init=False, repr=False, compare=False)


@dataclass(frozen=True, slots=True)
class Binary(LTL):
    """Base of the operators with two operands ``left`` and ``right``."""

    left: LTL
    right: LTL
    _h: int = field(init=False, repr=False, compare=False)


# The operators add no field: each is its own class so that equality (which
# compares classes), hashing and printing tell them apart.


@dataclass(frozen=True, slots=True)
class Not(Unary):
    """``!arg``."""


@dataclass(frozen=True, slots=True)
class Next(Unary):
    """``X arg``."""


@dataclass(frozen=True, slots=True)
class Finally(Unary):
    """``F arg``."""


@dataclass(frozen=True, slots=True)
class Globally(Unary):
    """``G arg``."""


@dataclass(frozen=True, slots=True)
class And(Binary):
    """``left & right``."""


@dataclass(frozen=True, slots=True)
class Or(Binary):
    """``left | right``."""


@dataclass(frozen=True, slots=True)
class Implies(Binary):
    """``left -> right``."""


@dataclass(frozen=True, slots=True)
class Iff(Binary):
    """``left <-> right``."""


@dataclass(frozen=True, slots=True)
class Until(Binary):
    """``left U right``."""


@dataclass(frozen=True, slots=True)
class Release(Binary):
    """``left R right``."""


UNARY = (Not, Next, Finally, Globally)
BINARY = (And, Or, Implies, Iff, Until, Release)

for _cls in (Const, Atom, *UNARY, *BINARY):
    # the frozen dataclass decorator installs a recomputing __hash__ on each class
    _cls.__hash__ = LTL.__hash__  # type: ignore[method-assign]

TRUE = Const(True)
FALSE = Const(False)

# Binding strength used by the parser and the printer (higher binds tighter).
PRECEDENCE: dict[type, int] = {
    Iff: 1,
    Implies: 2,
    Or: 3,
    And: 4,
    Until: 5,
    Release: 5,
    Not: 6,
    Next: 6,
    Finally: 6,
    Globally: 6,
    Atom: 7,
    Const: 7,
}

_SYMBOL = {
    Not: "!",
    Next: "X",
    Finally: "F",
    Globally: "G",
    And: "&",
    Or: "|",
    Implies: "->",
    Iff: "<->",
    Until: "U",
    Release: "R",
}


def chain(node: type[Binary], parts: list[LTL]) -> LTL:
    """``parts[0] node parts[1] node ...`` as a balanced tree of ``node`` (``And``/``Or``).

    Depth ``ceil(log2(n))`` instead of ``n - 1``: a long conjunction stays
    shallow for every recursive algorithm.  Up to three parts it is the
    left-nested chain (``(a & b) & c``).  The parser builds chains this way
    and :func:`to_str` prints such a tree without parentheses.
    """
    if not parts:
        raise ValueError("chain of no operands")
    if len(parts) == 1:
        return parts[0]
    mid = (len(parts) + 1) // 2
    return node(chain(node, parts[:mid]), chain(node, parts[mid:]))


def operands(f: LTL, node: type[Binary]) -> list[LTL]:
    """The operands of the ``node`` chain at the top of ``f``, left to right (no recursion)."""
    out: list[LTL] = []
    stack = [f]
    while stack:
        g = stack.pop()
        if isinstance(g, node):
            stack.append(g.right)
            stack.append(g.left)
        else:
            out.append(g)
    return out


def to_str(f: LTL) -> str:
    """Fully readable text that :func:`rmpp.ltl.parse_ltl` reads back to ``f``."""
    if isinstance(f, Atom):
        return f.name
    if isinstance(f, Const):
        return "true" if f.value else "false"
    mine = PRECEDENCE[type(f)]
    if isinstance(f, UNARY):
        inner = to_str(f.arg)
        if PRECEDENCE[type(f.arg)] < mine:
            inner = f"({inner})"
        sep = "" if isinstance(f, Not) else " "
        return f"{_SYMBOL[type(f)]}{sep}{inner}"
    if isinstance(f, BINARY):

        def wrap(g: LTL) -> str:
            # every binary operand in parentheses: clearer than relying on the
            # reader knowing the precedence table
            return f"({to_str(g)})" if isinstance(g, BINARY) else to_str(g)

        sym = f" {_SYMBOL[type(f)]} "
        if isinstance(f, (And, Or)):
            parts = operands(f, type(f))
            if chain(type(f), parts) == f:  # the parser's own shape: no parentheses
                return sym.join(wrap(p) for p in parts)
        return f"{wrap(f.left)}{sym}{wrap(f.right)}"
    raise TypeError(f"not an LTL formula: {f!r}")


def atoms(f: LTL) -> frozenset[str]:
    """The zone letters occurring in ``f``."""
    if isinstance(f, Atom):
        return frozenset((f.name,))
    if isinstance(f, Const):
        return frozenset()
    if isinstance(f, UNARY):
        return atoms(f.arg)
    if isinstance(f, BINARY):
        return atoms(f.left) | atoms(f.right)
    raise TypeError(f"not an LTL formula: {f!r}")


def has_next(f: LTL) -> bool:
    """True when ``f`` contains an ``X`` (the step trace is then not checkable)."""
    if isinstance(f, Next):
        return True
    if isinstance(f, UNARY):
        return has_next(f.arg)
    if isinstance(f, BINARY):
        return has_next(f.left) or has_next(f.right)
    return False


def size(f: LTL) -> int:
    """Number of nodes of ``f``."""
    if isinstance(f, UNARY):
        return 1 + size(f.arg)
    if isinstance(f, BINARY):
        return 1 + size(f.left) + size(f.right)
    return 1
