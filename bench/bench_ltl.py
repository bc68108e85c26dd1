"""LTL translation benchmark: time and automaton size.

Families ``F(p1 & F(p2 & ...))``, ``F p1 & ... & F pn``, ``p1 U (p2 U ...)``
and ``GF p1 & ... & GF pn`` for n = 1..8, and 20 specification patterns of
the kind robot missions use.  Prints, per formula, the median translation
time over ``--repeat`` cold runs (the translation cache is cleared before
each), the Buchi states and transitions, and -- when Debian's ``lbt`` is
installed -- the size of lbt's generalised Buchi automaton for comparison
(``lbt`` uses the Gerth-Peled-Vardi construction).  Reference sizes from
LTL2BA: ``n + 1`` states for the nested ``F`` chain and ``2^n`` for the
conjunction of ``F``.

Finally it times ``--random`` random formulas (depth 1-5 over b, c, d).

Usage: ``python bench/bench_ltl.py [--repeat 5] [--max-n 8] [--no-lbt] [--random 1000]``
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import time

from rmpp.ltl import parse_ltl, translate
from rmpp.ltl.ast import (
    BINARY,
    UNARY,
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
    atoms,
    size,
)
from rmpp.ltl.lbt import lbt_available, lbt_translate
from rmpp.ltl.translate import _translate_nnf
from rmpp.seeding import make_rng

LETTERS = "bcdefghi"


def family(name: str, n: int) -> str:
    zs = LETTERS[:n]
    if name == "F-chain":
        text = zs[-1]
        for z in reversed(zs[:-1]):
            text = f"{z} & F({text})"
        return f"F({text})"
    if name == "F-conj":
        return " & ".join(f"F {z}" for z in zs)
    if name == "U-chain":
        text = zs[-1]
        for z in reversed(zs[:-1]):
            text = f"{z} U ({text})"
        return text
    if name == "GF-conj":
        return " & ".join(f"G F {z}" for z in zs)
    raise ValueError(name)


PATTERNS = [
    ("reach", "F b"),
    ("sequence", "F(b & F(c & F d))"),
    ("strict sequence", "F(b & F c) & (!c U b)"),
    ("coverage", "F b & F c & F d & F e"),
    ("reach-avoid", "!e U b"),
    ("reach + global avoid", "F b & G !e"),
    ("response", "G(b -> F c)"),
    ("precedence", "(!c U b) | G !c"),
    ("patrolling", "G F b & G F c & G F d"),
    ("patrol + avoid", "G F b & G F c & G !d"),
    ("persistence", "F G b"),
    ("fairness", "G F b -> G F c"),
    ("sequenced patrol", "G F(b & F(c & F d))"),
    ("next-step response", "G(b -> X c)"),
    ("until chain", "b U (c U d)"),
    ("visit, never together", "F b & F c & G !(b & c)"),
    ("thesis 5.3", "F(d & F(c)) & (!d U c) & !(b & c & d)"),
    ("thesis 5.6", "G(c) & d & X(b)"),
    ("reaction wait-for", "G(b -> (c U d))"),
    ("6-zone ordered tour", "F(b & F(c & F(d & F(e & F(f & F g)))))"),
]


def measure(text: str, repeat: int) -> tuple[float, int, int]:
    f = parse_ltl(text)
    times = []
    aut = None
    for _ in range(repeat):
        _translate_nnf.cache_clear()
        t0 = time.perf_counter()
        aut = translate(f)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3, aut.n_states, aut.n_transitions


def lbt_size(text: str, use: bool) -> str:
    if not use:
        return "-"
    f = parse_ltl(text)
    try:
        a = lbt_translate(f, sorted(atoms(f)), timeout_s=20)
    except subprocess.TimeoutExpired:
        return "timeout"
    return f"{a.n_states}/{a.n_transitions}"


def random_formula(rng, depth: int):
    """A random formula over b, c, d of nesting depth at most ``depth``."""
    if depth == 0 or rng.random() < 0.2:
        return (
            Const(bool(rng.random() < 0.5))
            if rng.random() < 0.08
            else Atom(rng.choice(["b", "c", "d"]))
        )
    ops = [Not, Next, Finally, Globally, And, Or, Implies, Iff, Until, Release]
    op = ops[int(rng.integers(len(ops)))]
    if op in UNARY:
        return op(random_formula(rng, depth - 1))
    assert op in BINARY
    return op(random_formula(rng, depth - 1), random_formula(rng, depth - 1))


def random_summary(count: int, seed: int) -> None:
    rng = make_rng(seed)
    rows = []
    for _ in range(count):
        f = random_formula(rng, int(rng.integers(1, 6)))
        _translate_nnf.cache_clear()
        t0 = time.perf_counter()
        aut = translate(f)
        rows.append(((time.perf_counter() - t0) * 1e3, aut.n_states, size(f)))
    rows.sort()
    ms = [r[0] for r in rows]
    states = sorted(r[1] for r in rows)
    q = lambda xs, p: xs[min(len(xs) - 1, int(p * len(xs)))]  # noqa: E731
    print(
        f"{count} random formulas (depth 1-5, zones b c d, seed {seed}): "
        f"ms median {q(ms, 0.5):.2f}, p95 {q(ms, 0.95):.2f}, p99 {q(ms, 0.99):.2f}, "
        f"max {ms[-1]:.1f} (formula size {rows[-1][2]}); over 50 ms: "
        f"{sum(m > 50 for m in ms)}; states median {q(states, 0.5)}, max {states[-1]}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--max-n", type=int, default=8)
    ap.add_argument("--no-lbt", action="store_true")
    ap.add_argument("--random", type=int, default=1000, help="random formulas to time")
    args = ap.parse_args()
    use_lbt = lbt_available() and not args.no_lbt
    head = f"{'formula':<34} {'n':>2} {'ms':>8} {'states':>7} {'trans':>7} {'lbt st/tr':>12}"
    print("LTL -> Buchi: median of", args.repeat, "cold translations")
    print(head)
    print("-" * len(head))
    worst6 = 0.0
    for name in ("F-chain", "F-conj", "U-chain", "GF-conj"):
        for n in range(1, args.max_n + 1):
            text = family(name, n)
            ms, st, tr = measure(text, args.repeat)
            if n <= 6:
                worst6 = max(worst6, ms)
            lb = lbt_size(text, use_lbt and (n <= 6 or name != "F-conj"))
            print(f"{name:<34} {n:>2} {ms:>8.2f} {st:>7} {tr:>7} {lb:>12}")
    print()
    print(f"{'pattern':<34} {'n':>2} {'ms':>8} {'states':>7} {'trans':>7} {'lbt st/tr':>12}")
    print("-" * len(head))
    for name, text in PATTERNS:
        ms, st, tr = measure(text, args.repeat)
        n = len(atoms(parse_ltl(text)))
        worst6 = max(worst6, ms)
        print(f"{name:<34} {n:>2} {ms:>8.2f} {st:>7} {tr:>7} {lbt_size(text, use_lbt):>12}")
    print()
    print(f"slowest family/pattern formula with <= 6 zones: {worst6:.2f} ms (target < 50 ms)")
    random_summary(args.random, seed=0)


if __name__ == "__main__":
    main()
