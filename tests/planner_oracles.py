"""Independent oracles for planner tests: plan validity and brute-force feasibility."""

from __future__ import annotations

import itertools
import math
from collections import deque

import numpy as np
from hypothesis import strategies as st

from rmpp.environment import Environment
from rmpp.logic import evaluate
from rmpp.scenario import PlannerParams


def active_zones(env: Environment, cells, tau: float) -> set[str]:
    """Zones with P(y_k) >= tau when robots stand on ``cells`` (section 3 rule)."""
    out = set()
    for k, letter in enumerate(env.zone_letters):
        q = 1.0
        for x, y in set(cells):
            q *= 1.0 - env.zone_prob[y, x, k]
        if 1.0 - q >= tau - 1e-12:
            out.add(letter)
    return out


def check_paths(env: Environment, starts, paths, tau_obs: float, avoid=(), pinned=()):
    """Assert that paths are valid cell paths of the plan contract."""
    assert len(paths) == len(starts)
    for s, p in zip(starts, paths):
        assert p[0] == tuple(s)
        for a, b in zip(p, p[1:]):
            assert abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1, (a, b)
            assert env.obstacle_prob[b[1], b[0]] <= tau_obs, b
            assert b not in avoid and b not in pinned
        if tuple(s) in pinned:
            assert len(p) == 1
    finals = [p[-1] for p in paths]
    assert len(set(finals)) == len(finals), "two robots end in one cell"


def reachable(env: Environment, start, tau_obs: float, avoid=()):
    seen = {tuple(start)}
    q = deque([tuple(start)])
    while q:
        c = q.popleft()
        for n in env.neighbours(c):
            if n not in seen and env.obstacle_prob[n[1], n[0]] <= tau_obs and n not in avoid:
                seen.add(n)
                q.append(n)
    return seen


def brute_force_feasible(
    env: Environment, starts, goal, tau: float, tau_obs: float, margin: float = 1e-6
) -> bool:
    """Some placement of the robots on distinct reachable cells satisfies the goal."""
    tau_p = math.log1p(-tau)
    reach = [sorted(reachable(env, s, tau_obs)) for s in starts]
    for cells in itertools.product(*reach):
        if len(set(cells)) < len(cells):
            continue
        active, ok = set(), True
        for k, letter in enumerate(env.zone_letters):
            u = sum(math.log(max(1.0 - env.zone_prob[y, x, k], 1e-9)) for x, y in cells)
            if u <= tau_p:
                active.add(letter)
            elif u < tau_p + margin:
                ok = False
        if ok and evaluate(goal, active):
            return True
    return False


GOALS = ["b", "c", "b & c", "b & !c", "!b & !c", "b | c", "b <-> c", "!(b & c)", "b -> c"]


def draw_grid(draw, w: int, h: int, obstacles, zones, n_zones: int, max_robots: int):
    """``(obstacle map, zone map, robot cells)`` of a random ``w x h`` grid.

    ``obstacles`` / ``zones``: the values a cell's obstacle / zone probability is
    drawn from; robots stand on distinct cells below obstacle probability 1 (one
    cell is cleared when there is none).
    """
    obst = np.array(
        draw(st.lists(st.sampled_from(obstacles), min_size=w * h, max_size=w * h))
    ).reshape(h, w)
    size = n_zones * w * h
    zp = np.array(draw(st.lists(st.sampled_from(zones), min_size=size, max_size=size)))
    zp = zp.reshape(h, w, n_zones)
    free = [(x, y) for y in range(h) for x in range(w) if obst[y, x] < 1.0]
    if not free:
        obst[0, 0] = 0.0
        free = [(0, 0)]
    n = draw(st.integers(1, min(max_robots, len(free))))
    starts = draw(st.lists(st.sampled_from(free), min_size=n, max_size=n, unique=True))
    return obst, zp, starts


@st.composite
def instances(draw):
    w = draw(st.integers(2, 4))
    h = draw(st.integers(1, 3))
    obst, zp, starts = draw_grid(
        draw, w, h, [0.0, 0.0, 0.0, 0.3, 0.7, 1.0], [0.0, 0.0, 0.0, 0.4, 0.8, 1.0], 2, 3
    )
    goal = draw(st.sampled_from(GOALS))
    tau = draw(st.sampled_from([0.3, 0.5, 0.7]))
    return Environment(w, h, zp, obst), starts, goal, PlannerParams(tau=tau)
