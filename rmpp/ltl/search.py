"""Stage search: from a Buchi automaton to a sequence of Boolean goals.

``docs/method.md`` section 7.  A run of the automaton on the stage trace
``o_1 ... o_n (o_n)^omega`` is a path ``q_0 -e_1-> q_1 ... -e_n-> q_n`` whose
edge ``e_i`` is read by ``o_i``, followed by the self-loop of ``q_n`` read by
``o_n`` forever; ``q_n`` must be accepting.  So the goal of stage ``i`` is the
guard of ``e_i`` and the last goal is ``guard(e_n) & loop(q_n)``.  While the
robots move during stage ``i`` the automaton sits in ``q_{i-1}``, so the
observations they pass through should satisfy its self-loop guard: that is
the stage's ``stay`` guard (``None`` when ``q_{i-1}`` has no self-loop).

Paths are searched with unit edge weights (Dijkstra; Yen's algorithm gives
the next-best ones) after discarding the guard disjuncts this scenario
cannot meet.

Equally short paths that differ only in the accepting state they end in
are one path: the last stage's goal is the union of every end guard from
its source state (grouped by stay guard, which must be kept whichever end is
taken), so the MILP, which weighs moves against success probability, picks
the best way to finish (``G(b -> X c)`` from the start: ``!b | c``, and
robots already off ``b`` stay put) rather than the search picking one by
the order of the automaton's edges.  Earlier stages are not merged (the
next stage's goal depends on the state a stage ends in): equally short
sequences are all yielded, and :func:`rmpp.ltl.plan_ltl_mission` plans each
and keeps the best.

What "cannot meet" means (all are necessary conditions, so a feasible
mission is never discarded; the planner decides the rest).  A conjunction of
zone literals ``pos & !neg`` is impossible when

* a positive zone is not defined in the environment, or cannot reach the
  activation threshold ``tau`` even with every robot on its best cells
  (``1 - prod (1 - P) < tau`` over the ``n_robots`` most likely usable
  cells; in particular a zone with zero probability everywhere);
* every usable cell with positive probability of a positive zone ``k`` also
  activates a negated zone on its own (``P[cell, j] >= tau``);
* the positive zones need more robots than there are.  Robots on the cells
  ``S`` activate zone ``k`` iff ``sum_{i in S} w[i, k] >= T`` with
  ``w = -log(1 - P)`` and ``T = -log(1 - tau)``; capping ``w`` at ``T`` and
  dividing by ``T`` gives ``u[i, k]`` in ``[0, 1]`` (``1`` when cell ``i``
  activates ``k`` alone) and the condition ``sum_{i in S} u[i, k] >= 1``.
  The fewest robots are at least the optimum of the linear relaxation
  ``min sum x_i`` s.t. ``sum_i x_i u[i, k] >= 1`` for every positive ``k``,
  ``0 <= x_i <= 1`` (a cell counts once however many robots stand on it),
  rounded up, and at least the robots each zone needs by itself.  Weak cells
  shared by several zones count for all of them (two cells of 0.3 for
  ``b, c, d`` activate all three with two robots), while three zones on
  disjoint cells still need three robots.

Usable cells are those a robot may stand on: obstacle probability at most
``tau_obs``.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from rmpp import logic
from rmpp.environment import Environment
from rmpp.errors import InfeasibleMission
from rmpp.ltl.automaton import BuchiAutomaton, Cube, cube_holds, cubes_to_formula
from rmpp.ltl.translate import simplify_cubes

__all__ = [
    "GuardFeasibility",
    "Stage",
    "feasible_stages",
    "iter_stage_sequences",
    "stage_goals",
]


@dataclass(frozen=True)
class Stage:
    """One stage of an LTL mission.

    Attributes
    ----------
    goal:
        Boolean goal the final marking of the stage must satisfy.
    stay:
        Self-loop guard of ``from_state`` to keep while moving, or None (see
        :func:`_stay_cubes` for states without a self-loop).
    from_state, to_state:
        Automaton states before and after the stage.  The last stage's goal
        is the union of the ways to finish from ``from_state`` (see
        :func:`iter_stage_sequences`); its ``to_state`` is then the smallest
        of their accepting states until :meth:`reached_state` resolves it.
    end_targets:
        For a last stage, each end guard with the accepting state it reaches.
    """

    goal: logic.Formula
    stay: logic.Formula | None
    from_state: int
    to_state: int
    goal_cubes: tuple[Cube, ...] = field(default=(), compare=False, repr=False)
    stay_cubes: tuple[Cube, ...] = field(default=(), compare=False, repr=False)
    end_targets: tuple[tuple[Cube, int], ...] = field(default=(), compare=False, repr=False)

    def reached_state(self, observation: frozenset[str]) -> int:
        """The automaton state after this stage, given the observation at its end.

        A last stage may end in several accepting states (``end_targets``: each
        end guard with its state); the first whose guard the observation meets,
        else ``to_state``.
        """
        for c, t in self.end_targets:
            if cube_holds(c, observation):
                return t
        return self.to_state


class GuardFeasibility:
    """Decides which guard conjunctions a scenario can possibly meet.

    Parameters
    ----------
    env:
        Zone and obstacle probabilities.
    n_robots:
        Number of robots (each occupies one cell at the end of a stage).
    tau:
        Activation threshold, ``P(y_k) >= tau``.
    tau_obs:
        Cells with obstacle probability above this are not usable.
    """

    def __init__(self, env: Environment, n_robots: int, tau: float = 0.5, tau_obs: float = 0.5):
        if n_robots < 0:
            raise ValueError(f"n_robots must be >= 0, got {n_robots}")
        self.env = env
        self.n_robots = int(n_robots)
        self.tau = float(tau)
        usable = np.asarray(env.obstacle_prob).reshape(-1) <= tau_obs
        self.P = np.asarray(env.zone_prob).reshape(-1, env.n_zones)[usable]  # (cells, zones)
        self.letters = list(env.zone_letters)
        self.col = {z: k for k, z in enumerate(self.letters)}
        self._robots_needed = {z: self._alone(k) for z, k in self.col.items()}
        self._cache: dict[Cube, str | None] = {}

    def _alone(self, k: int) -> int | None:
        """Fewest robots that activate zone ``k`` by themselves (None: impossible)."""
        p = np.sort(self.P[:, k])[::-1][: self.n_robots]
        q = 1.0
        for r, pr in enumerate(p, start=1):
            q *= 1.0 - pr
            if 1.0 - q >= self.tau - 1e-12:
                return r
        return None

    def why_not(self, cube: Cube) -> str | None:
        """None when ``cube`` may be met, else the reason it cannot."""
        if cube in self._cache:
            return self._cache[cube]
        reason = self._why_not(cube)
        self._cache[cube] = reason
        return reason

    def feasible(self, cube: Cube) -> bool:
        return self.why_not(cube) is None

    def _why_not(self, cube: Cube) -> str | None:
        pos = sorted(z for z, v in cube if v)
        neg = sorted(z for z, v in cube if not v and z in self.col)
        alone: list[int] = []  # robots each zone of pos needs by itself
        for z in pos:
            if z not in self.col:
                return f"zone {z!r} is not defined in this scenario"
            needed = self._robots_needed[z]
            if needed is None:
                if not np.any(self.P[:, self.col[z]] > 0):
                    return f"zone {z!r} has zero probability in every usable cell"
                return (
                    f"zone {z!r} cannot reach the activation threshold {self.tau:g} "
                    f"even with all {self.n_robots} robots on its best cells"
                )
            alone.append(needed)
        if not pos:
            return None
        negcols = [self.col[z] for z in neg]
        ok = (
            np.all(self.P[:, negcols] < self.tau, axis=1)
            if negcols
            else np.ones(len(self.P), dtype=bool)
        )
        for z in pos:
            if not np.any(ok & (self.P[:, self.col[z]] > 0)):
                return (
                    f"every cell of zone {z!r} also activates a zone that must stay "
                    f"inactive ({', '.join(neg)})"
                )
        cover = self._min_robots(pos, ok)
        if cover is None:
            where = f" that keep {', '.join(neg)} inactive" if neg else ""
            return (
                f"{' & '.join(pos)} cannot be active at once even with a robot on every "
                f"usable cell{where}"
            )
        need = max([cover, *alone])
        if need > self.n_robots:
            zones = " & ".join(pos)
            return f"{zones} at once needs at least {need} robots, the scenario has {self.n_robots}"
        return None

    def _min_robots(self, pos: list[str], ok: np.ndarray) -> int | None:
        """A lower bound on the robots that activate every zone of ``pos`` at once.

        The rounded-up optimum of the linear relaxation described in the module
        docstring, over the cells in ``ok``; None when even every such cell
        together cannot activate them.  When a greedy placement of at most
        ``n_robots`` cells already activates them the LP is skipped and the
        bound is the trivial 1 (enough to decide against ``n_robots``).
        """
        if self.tau <= 0.0:
            return 0  # every zone is active with no robot at all
        P = self.P[ok][:, [self.col[z] for z in pos]]  # (cells, |pos|)
        if self.tau >= 1.0:
            u = (P >= 1.0).astype(float)
        else:
            with np.errstate(divide="ignore"):
                w = -np.log1p(-np.minimum(P, 1.0))
            u = np.where(P >= self.tau, 1.0, w / -np.log1p(-self.tau))
        u = u[np.any(u > 0, axis=1)]
        if len(pos) == 1 or len(u) == 0:
            return 0  # one zone: _alone is exact; no cell: caught by the caller
        if self._greedy_fits(u):
            return 1  # a placement exists, so no tighter bound is needed (and no LP)
        from scipy.optimize import linprog

        # Slack for rounding: sets built to reach tau exactly keep their count.
        res = linprog(
            np.ones(len(u)),
            A_ub=-u.T,
            b_ub=-np.full(len(pos), 1.0 - 1e-9),
            bounds=(0.0, 1.0),
            method="highs",
        )
        if res.status == 2:
            return None
        if res.status != 0:
            return 0  # solver trouble: no bound rather than a wrong rejection
        return int(np.ceil(res.fun - 1e-6))

    def _greedy_fits(self, u: np.ndarray) -> bool:
        """True when greedily chosen cells, at most ``n_robots``, reach every zone.

        ``u`` is the capped, normalised weight matrix of :meth:`_min_robots`;
        each step takes the cell that covers the most of what is still missing.
        """
        need = np.ones(u.shape[1])
        free = np.ones(len(u), dtype=bool)
        for _ in range(self.n_robots):
            gain = np.where(free, np.minimum(u, need).sum(axis=1), -1.0)
            i = int(np.argmax(gain))
            if gain[i] <= 0:
                return False
            need = need - np.minimum(u[i], need)
            free[i] = False
            if np.all(need <= 1e-9):
                return True
        return False


def _and_cubes(a: tuple[Cube, ...], b: tuple[Cube, ...]) -> list[Cube]:
    out = []
    for x, y in itertools.product(a, b):
        if not any((n, not v) in x for n, v in y):
            out.append(x | y)
    return out


def _search_graph(aut: BuchiAutomaton, feas: GuardFeasibility, start: int):
    g = nx.DiGraph()
    g.add_node(start)
    dropped: list[str] = []
    sink = ("sink",)
    ends: dict[int, list[tuple[Cube, int]]] = {}
    for e in aut.edges.values():
        good = tuple(c for c in e.cubes if feas.feasible(c))
        if not good:
            # no cube is feasible, so each has a reason
            dropped.extend(r for c in e.cubes if (r := feas.why_not(c)) is not None)
        else:
            g.add_edge(e.source, e.target, weight=1, cubes=good)
        loop = aut.self_loop(e.target)
        if e.target in aut.accepting and loop is not None:
            final = [c for c in _and_cubes(e.cubes, loop.cubes) if feas.feasible(c)]
            ends.setdefault(e.source, []).extend((c, e.target) for c in final)
    # The last stage of a run from ``q`` may end in any accepting state: one
    # goal (the union of those end guards) lets one MILP pick the best way to
    # finish instead of an arbitrary one among equally short paths.  End
    # guards are merged only when they keep the same stay guard.
    for q, pairs in ends.items():
        groups: dict[tuple[Cube, ...] | None, list[tuple[Cube, int]]] = {}
        for c, t in pairs:
            stay = _stay_cubes(aut, q, t, (c,))
            key = None if stay is None else tuple(sorted(stay, key=_cube_key))
            groups.setdefault(key, []).append((c, t))
        for i, (stay, group) in enumerate(sorted(groups.items(), key=_group_key)):
            cubes = tuple(sorted(simplify_cubes(c for c, _ in group), key=_cube_key))
            node = ("end", q, i)
            g.add_edge(q, node, weight=1, cubes=cubes, stay=stay, targets=tuple(group))
            g.add_edge(node, sink, weight=0)
    return g, sink, dropped


def _cube_key(c: Cube):
    return (len(c), sorted(c))


def _group_key(item):
    stay, group = item
    return (stay is None, [_cube_key(c) for c in stay or ()], min(t for _, t in group))


def _stay_cubes(
    aut: BuchiAutomaton, q: int, target: int, goal: tuple[Cube, ...]
) -> tuple[Cube, ...] | None:
    """The guard to keep while moving from ``q`` towards ``target``.

    The self-loop guard of ``q`` when it has one.  A state without a
    self-loop (typically the initial state, which only reads the first
    letter) is left at the robots' first step; the run then waits in a
    successor ``s`` that loops and can still take the goal to ``target``, so
    the guard is the disjunction of ``guard(q -> s) & loop(s)`` over such
    ``s`` (other than ``target``).  Without such a state (an ``X`` step) the
    guard is the literals shared by every way out of ``q`` and by the
    target's self-loop (``G c & X b`` keeps ``c``); None when there are none.
    """
    loop = aut.self_loop(q)
    if loop is not None:
        return loop.cubes
    out: list[Cube] = []
    for e in aut.out_edges(q):
        s = e.target
        if s == target:
            continue  # waiting in the target would mean the goal is already met
        sl = aut.self_loop(s)
        onward = aut.edges.get((s, target))
        if sl is None or onward is None or not _and_cubes(onward.cubes, goal):
            continue
        out.extend(_and_cubes(e.cubes, sl.cubes))
    if not out:
        # No stuttering successor (typically an X): keep what every way out
        # of q requires and the target keeps anyway (G c & X b: keep c).
        cubes = [c for e in aut.out_edges(q) for c in e.cubes]
        common = frozenset.intersection(*cubes) if cubes else frozenset()
        tl = aut.self_loop(target)
        if tl is None:
            return None  # nothing persists across this step
        common = common & frozenset.intersection(*tl.cubes)
        return (common,) if common else None
    return tuple(sorted(simplify_cubes(out), key=lambda c: (len(c), sorted(c))))


def iter_stage_sequences(
    automaton: BuchiAutomaton,
    env: Environment,
    n_robots: int,
    *,
    tau: float = 0.5,
    tau_obs: float = 0.5,
    start_state: int | None = None,
) -> Iterator[list[Stage]]:
    """Stage sequences in order of length (shortest first, then next-best).

    Parameters
    ----------
    automaton:
        From :func:`rmpp.ltl.translate`.
    env, n_robots, tau, tau_obs:
        The scenario, for discarding guards it cannot meet (see the module doc).
    start_state:
        Automaton state to start from (default the initial state; a replan
        mid-mission starts from the current stage's state).

    Raises
    ------
    InfeasibleMission
        When no sequence exists; the reason names why.
    """
    feas = GuardFeasibility(env, n_robots, tau, tau_obs)
    start = automaton.initial if start_state is None else start_state
    g, sink, dropped = _search_graph(automaton, feas, start)
    if not automaton.accepting:
        raise InfeasibleMission(f"the formula {automaton.formula} is unsatisfiable")
    if not any(automaton.self_loop(q) is not None for q in automaton.accepting):
        raise InfeasibleMission(
            f"the formula {automaton.formula} has no accepting state with a self-loop: "
            "it cannot hold once the robots stay put"
        )
    if sink not in g or not nx.has_path(g, start, sink):
        reasons = list(dict.fromkeys(dropped))
        detail = "; ".join(reasons[:6]) + ("; ..." if len(reasons) > 6 else "")
        detail = detail or "no accepting state is reachable"
        raise InfeasibleMission(
            f"mission cannot be satisfied in this scenario ({n_robots} robots, tau={tau:g}): "
            f"no accepting run avoids the steps impossible here: {detail}"
        )
    for path in nx.shortest_simple_paths(g, start, sink, weight="weight"):
        nodes = path[:-1]  # drop the sink
        stages = []
        for i in range(len(nodes) - 1):
            a, b = nodes[i], nodes[i + 1]
            edge = g.edges[a, b]
            goal_cubes = edge["cubes"]
            if isinstance(b, tuple):  # a merged end of the run
                targets = edge["targets"]
                to_state = min(t for _, t in targets)
                stay_cubes = edge["stay"]
            else:
                targets = ()
                to_state = b
                stay_cubes = _stay_cubes(automaton, a, to_state, goal_cubes)
            stages.append(
                Stage(
                    goal=cubes_to_formula(goal_cubes),
                    stay=None if stay_cubes is None else cubes_to_formula(stay_cubes),
                    from_state=a,
                    to_state=to_state,
                    goal_cubes=tuple(goal_cubes),
                    stay_cubes=() if stay_cubes is None else tuple(stay_cubes),
                    end_targets=targets,
                )
            )
        yield stages


def stage_goals(
    automaton: BuchiAutomaton,
    env: Environment,
    n_robots: int,
    *,
    tau: float = 0.5,
    tau_obs: float = 0.5,
    start_state: int | None = None,
) -> list[Stage]:
    """The shortest stage sequence (see :func:`iter_stage_sequences`)."""
    return next(
        iter_stage_sequences(
            automaton, env, n_robots, tau=tau, tau_obs=tau_obs, start_state=start_state
        )
    )


def feasible_stages(
    stages: Sequence[Stage],
    env: Environment,
    n_robots: int,
    *,
    tau: float = 0.5,
    tau_obs: float = 0.5,
) -> list[Stage] | None:
    """A stage sequence re-checked against a (changed) environment.

    Each stage's goal keeps the disjuncts this scenario may still meet (the
    filter :func:`iter_stage_sequences` applies to every edge), so a stage
    planned from the result asks the planner what a fresh search along the
    same automaton path would ask.  Stay guards are kept as they are.

    Parameters
    ----------
    stages:
        From :func:`iter_stage_sequences` (their ``goal_cubes`` are read).
    env, n_robots, tau, tau_obs:
        The scenario as it is now (see the module doc).

    Returns
    -------
    list of Stage or None
        The stages with their goals restricted, or None when some stage has no
        disjunct left: the sequence is infeasible here and a new search is due.
    """
    feas = GuardFeasibility(env, n_robots, tau, tau_obs)
    out = []
    for stage in stages:
        good = tuple(c for c in stage.goal_cubes if feas.feasible(c))
        if not good:
            return None
        if len(good) < len(stage.goal_cubes):
            stage = dataclasses.replace(stage, goal=cubes_to_formula(good), goal_cubes=good)
        out.append(stage)
    return out
