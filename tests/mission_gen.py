"""Random LTL missions for the one-verdict tests (issue 13 section 2) and
``bench/bench_run_kinds.py``: formulas of every shape (the issue's, the thesis's,
random ones) on small random grids, some robots starting inside zones, zone cells
strong (0.9) and weak (0.3, 0.4: only two robots together activate them), obstacle
events away from the zones (so the step trace stays the robots' doing)."""

from __future__ import annotations

import numpy as np

from rmpp.ltl.ast import BINARY, FALSE, TRUE, UNARY, Atom, Next, to_str
from rmpp.scenario import scenario_from_dict

#: the issue's four, the thesis's shapes, guards of every kind
SHAPES = [
    "G(b) & F(c)",
    "G(b | c) & F d",
    "(b U c) & F e",
    "!c U b",
    "!d U (b & c)",
    "F b & F c",
    "F(b & F(c))",
    "(!b U c) & F b",
    "G(!d) & F(b & c)",
    "F(c) & G(!b)",
    "G(b -> F c) & F b",
    "b R c",
    "G F b",
    "F G (b | c)",
    "G(c) & b & X(d)",
    "F(d & F(c)) & (!d U c) & !(b & c & d)",
]

ZONES = "bcde"


def random_obstacle_event(rng: np.random.Generator, x: int, y: int) -> dict:
    """A scenario event (as in a file) that clears or blocks cell (x, y): INSTANT or
    CHANGE, triggered by time (0-5 s) or by stage progress (stage 1-2, 0-3 cells)."""
    ev = {
        "kind": str(rng.choice(["instant", "change"])),
        "obstacle_rows": [[x, y, float(rng.choice([0.0, 1.0]))]],
    }
    if rng.random() < 0.5:
        ev["time_s"] = float(rng.integers(0, 6))
    else:
        ev["stage"] = int(rng.integers(1, 3))
        ev["cells"] = int(rng.integers(0, 4))
    return ev


def random_formula(rng: np.random.Generator, depth: int, allow_next: bool) -> str:
    """A random LTL formula over b, c, d (every operator; ``X`` only if allowed)."""
    unary = [op for op in UNARY if allow_next or op is not Next]

    def build(d: int):
        if d == 0 or rng.random() < 0.25:  # a leaf: mostly zones, now and then a constant
            leaves = [Atom("b"), Atom("c"), Atom("d"), Atom("b"), Atom("c"), TRUE, FALSE]
            return leaves[int(rng.integers(len(leaves)))]
        if rng.random() < 0.4:
            return unary[int(rng.integers(len(unary)))](build(d - 1))
        return BINARY[int(rng.integers(len(BINARY)))](build(d - 1), build(d - 1))

    return to_str(build(depth))


def random_mission(seed: int, mode: str, formula: str | None = None):
    """A random LTL mission (the formula drawn from :data:`SHAPES` or at random):
    ``(scenario, the dict it was built from)`` (the dict is a JSON scenario file)."""
    rng = np.random.default_rng(seed)
    if formula is None:
        if rng.random() < 0.5:
            formula = SHAPES[int(rng.integers(len(SHAPES)))]
        else:
            formula = random_formula(rng, int(rng.integers(1, 4)), rng.random() < 0.2)
    w, h = int(rng.integers(4, 7)), int(rng.integers(2, 5))
    n = int(rng.integers(1, 5))
    cells = [(x, y) for x in range(w) for y in range(h)]
    order = [cells[i] for i in rng.permutation(len(cells))]
    robots = order[:n]
    # zones: two cells each, drawn from every cell (a robot may start in one)
    rows = []
    used = set()
    pool = order[n // 2 :]  # some robots' cells among them
    for k, z in enumerate(ZONES):
        for x, y in pool[2 * k : 2 * k + 2]:
            # weak cells too: two robots on cells of 0.3 or 0.4 activate a zone together,
            # so stay guards are joint constraints (issue 13 section 1)
            rows.append([x, y, z, float(rng.choice([0.9, 0.9, 0.3, 0.4]))])
            used.add((x, y))
    free = [c for c in order[n:] if c not in used]
    events = []
    for _ in range(int(rng.integers(0, 3))):
        if not free:
            break
        x, y = free[int(rng.integers(len(free)))]
        events.append(random_obstacle_event(rng, x, y))
    data = {
        "name": f"kinds-{seed}",
        "seed": int(seed),
        "robots": [list(c) for c in robots],
        "grid": {"width": w, "height": h},
        "zones": {"names": list(ZONES), "rows": rows},
        "mission": {"kind": "ltl", "formula": formula},
        "planner": {"time_limit_s": 10.0},
        "execution": {"supervisor": mode, "replan_every_cells": 4, "max_time_s": 300.0},
        "events": events,
    }
    return scenario_from_dict(data), data
