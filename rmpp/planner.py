"""Planning one Boolean goal: environment + robot cells + goal -> :class:`Plan`.

``plan`` builds the RMPN (:mod:`rmpp.petri`), puts the goal in CNF
(:mod:`rmpp.boolean`), builds and solves the MILP (:mod:`rmpp.milp`), and
decomposes the firing vector ``sigma`` into one cell path per robot.

Flow decomposition (``docs/method.md`` section 3, "From counts to paths"): tokens are
moved one transition of the remaining ``sigma`` at a time, from an occupied
cell, preferring transitions into a free cell (so a robot that leaves its
start cell is the one that moves, rather than another robot passing through
it); a robot blocked by another one waits until that one leaves.  Only a
rotation (a cycle of robots each waiting for the next) fires into an occupied
cell.  Whatever ``sigma`` is left when no token can move is a set of cycles
detached from every robot (a spurious part of the firing vector: the state
equation counts it, no robot can fire it).  Those moves, and loops inside a
robot's own path (the robot returns to a cell it has left), are removed and
counted in ``Plan.removed_moves`` and ``Plan.reason``; nothing is dropped
silently.  An optimal MILP solution has neither (every move costs at least 1).

Robots are numbered in the order of ``starts``; each gets the token that
starts in its cell.

Replans: the part of the MILP that depends neither on probabilities nor on
where exactly the robots stand (kept transitions, the marking and congestion
rows: :class:`rmpp.milp.ModelStructure`) is kept in a small process-wide
cache keyed on what it depends on (places, cells above ``tau_obs``, avoided
and pinned cells; the region the robots can reach is checked on use).  A
replan where only probabilities change, or where the robots have moved
within the same region, reuses it and rebuilds only the other rows; the
model is the same, array for array, as one built from scratch, so the plan
is too.  ``clear_model_cache`` empties the cache.
"""

from __future__ import annotations

import threading
from collections import OrderedDict, deque
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from rmpp.boolean import parse_boolean, to_cnf, to_nnf, zone_polarity
from rmpp.environment import Cell, Environment
from rmpp.errors import PlanningError
from rmpp.logic import And, Const, Formula, Not, Or, Var, evaluate, variables
from rmpp.milp import (
    Incumbent,
    MilpResult,
    ModelStructure,
    build_model,
    columns_inside,
    model_structure_key,
    resolve_backend,
    solve_model,
)
from rmpp.milp.final_marking import final_marking_likely
from rmpp.milp.warm_start import LpBasis, carry_basis, model_keys
from rmpp.model_size import check_model_size, estimate_bytes, memory_limit_bytes
from rmpp.move_bound import MoveBound, goal_move_bound
from rmpp.params import PlannerParams
from rmpp.petri import RMPN, build_rmpn
from rmpp.probability import obstacle_free_probability, success_probability, zone_probabilities
from rmpp.reachability import (
    Region,
    budget_region,
    count_transitions,
    zone_distances,
    zone_support,
)
from rmpp.region_floor import RegionFloor, region_floor

__all__ = ["Plan", "plan", "decompose", "goal_formula", "clear_model_cache"]

# Probability-independent model parts of recent plans (see the module docstring).
# A few entries cover a mission's stages; each holds O(transitions) arrays.
_CACHE_SIZE = 8
_structures: OrderedDict[tuple, ModelStructure] = OrderedDict()
_cache_lock = threading.Lock()


def clear_model_cache() -> None:
    """Forget every cached :class:`rmpp.milp.ModelStructure` and search (the next plans
    build and search afresh)."""
    from rmpp import reachability
    from rmpp.milp import colgen

    with _cache_lock:
        _structures.clear()
    colgen.clear_path_columns()
    reachability.clear_searches()


def _cached_structure(key: tuple) -> ModelStructure | None:
    with _cache_lock:
        st = _structures.get(key)
        if st is not None:
            _structures.move_to_end(key)
        return st


def _remember(st: ModelStructure | None) -> None:
    if st is None:
        return
    with _cache_lock:
        _structures[st.key] = st
        _structures.move_to_end(st.key)
        while len(_structures) > _CACHE_SIZE:
            _structures.popitem(last=False)


@dataclass
class Plan:
    """The outcome of planning one Boolean goal.

    Attributes
    ----------
    status:
        ``"optimal"``, ``"feasible"`` (time limit with incumbent), ``"infeasible"``,
        ``"time_limit"`` or ``"error"``.
    reason:
        Words for a user: why infeasible, congestion level used, removed moves.
    paths:
        One cell path per robot (robot order = ``starts``), start first, final
        cell last; ``[start]`` for a robot that does not move (and for every
        robot when there is no plan).
    success_probability:
        ``P(goal | final cells)`` (section 4); at the start cells without a plan.
    obstacle_free_probability:
        Probability that every entered cell is free.
    zone_probabilities:
        ``P(y_k)`` per zone letter at the final cells.
    objective:
        MILP cost (``nan`` without a solution).
    b:
        Largest number of entries into one cell (1 = no two paths share a cell).
    build_time_s, solve_time_s:
        Seconds spent building the model and in the solver.
    backend:
        ``"highs"`` or ``"scipy"``.
    removed_moves:
        Moves of ``sigma`` removed as spurious cycles (0 for optimal plans).
    reused_structure:
        True when the model's structure came from an earlier plan (a replan
        after a probability change or robot moves; see the module docstring).
    model_places, model_transitions:
        Size of the RMPN the final MILP was built over (the move-budget
        region, :mod:`rmpp.reachability`).
    move_budget:
        The move budget that region was built for; ``None`` when it holds
        every cell a plan can use (no restriction was needed or possible).
    model_nodes, model_arcs:
        When the MILP contracted corridors (:mod:`rmpp.milp.corridors`): the
        places it kept rows for and its move columns (arcs); ``None`` when
        it was built over the RMPN's transitions themselves.
    goal:
        The goal formula.
    milp:
        The raw :class:`rmpp.milp.MilpResult`.
    """

    status: str
    reason: str
    paths: list[list[Cell]]
    success_probability: float
    obstacle_free_probability: float
    zone_probabilities: dict[str, float]
    objective: float = float("nan")
    b: int | None = None
    build_time_s: float = 0.0
    solve_time_s: float = 0.0
    backend: str = ""
    removed_moves: int = 0
    goal: Formula | None = None
    reused_structure: bool = False
    milp: MilpResult | None = field(default=None, repr=False)
    model_places: int = 0
    model_transitions: int = 0
    move_budget: int | None = None
    model_nodes: int | None = None
    model_arcs: int | None = None

    @property
    def ok(self) -> bool:
        return self.status in ("optimal", "feasible")

    @property
    def final_cells(self) -> list[Cell]:
        return [p[-1] for p in self.paths]

    @property
    def n_moves(self) -> int:
        return sum(len(p) - 1 for p in self.paths)


def goal_formula(goal: str | Formula, env: Environment) -> Formula:
    """Parse ``goal`` against ``env``'s zones (letters and names); formulas pass through."""
    if isinstance(goal, Formula):
        unknown = sorted(variables(goal) - set(env.zone_letters))
        if unknown:
            from rmpp.errors import FormulaError

            raise FormulaError(
                f"goal names zone(s) {', '.join(unknown)} not defined here "
                f"(zones: {', '.join(env.zone_letters) or 'none'})"
            )
        return goal
    names = {n: lt for n, lt in zip(env.zone_names, env.zone_letters)}
    names.update({lt: lt for lt in env.zone_letters})
    return parse_boolean(goal, names)


def _remove_loops(path: list[int]) -> tuple[list[int], int]:
    """Cut every return to an earlier cell; returns the path and the moves removed."""
    out: list[int] = []
    pos: dict[int, int] = {}
    for p in path:
        if p in pos:
            cut = pos[p]
            for q in out[cut + 1 :]:
                del pos[q]
            out = out[: cut + 1]
        else:
            pos[p] = len(out)
            out.append(p)
    return out, len(path) - len(out)


def decompose(net: RMPN, sigma: np.ndarray, starts: Sequence[Cell]) -> tuple[list[list[Cell]], int]:
    """Decompose a firing vector into one cell path per robot.

    Parameters
    ----------
    net:
        The RMPN (transitions grouped by source place).
    sigma:
        ``(T,)`` non-negative integer firing counts.
    starts:
        Robot start cells (robot order).

    Returns
    -------
    (paths, removed)
        ``paths[r]`` starts at ``starts[r]``; ``removed`` counts moves of
        ``sigma`` not in any path (detached cycles and loops inside paths).
    """
    rem = np.asarray(sigma, dtype=np.int64).copy()
    if np.any(rem < 0):
        raise PlanningError("negative firing count in sigma")
    n_p = net.n_places
    first = np.searchsorted(
        net.t_src, np.arange(n_p + 1)
    )  # out-transitions of p: [first[p], first[p+1])
    pos = [net.place(c) for c in starts]
    # robots per place in arrival order: when a rotation forces a robot into an
    # occupied cell, the robot that was there first is the one that leaves it
    here: dict[int, list[int]] = {}
    for r, p in enumerate(pos):
        here.setdefault(p, []).append(r)
    trace: list[list[int]] = [[p] for p in pos]
    waiting: dict[int, list[int]] = {}
    queue = deque(range(len(pos)))
    queued = [True] * len(pos)

    def push(r: int) -> None:
        if not queued[r]:
            queued[r] = True
            queue.append(r)

    def fire(r: int, t: int) -> None:
        p = pos[r]
        q = int(net.t_dst[t])
        rem[t] -= 1
        here[p].remove(r)
        here.setdefault(q, []).append(r)
        pos[r] = q
        trace[r].append(q)
        for s in waiting.pop(p, []):  # robots waiting for p may go now
            push(s)
        for s in here[p]:
            push(s)
        push(r)

    def out(p: int) -> list[int]:
        return [t for t in range(first[p], first[p + 1]) if rem[t] > 0]

    while True:
        while queue:
            r = queue.popleft()
            queued[r] = False
            p = pos[r]
            ts = out(p)
            if not ts:
                continue
            r = here[p][0]  # the earliest arrival at p moves first
            free = [t for t in ts if not here.get(int(net.t_dst[t]))]
            if free:
                fire(r, free[0])
            else:
                for t in ts:
                    waiting.setdefault(int(net.t_dst[t]), []).append(r)
        # nobody can move into a free cell: a rotation of robots, or done
        stuck = next(
            ((here[p][0], ts[0]) for p in sorted(here) if here[p] and (ts := out(p))), None
        )
        if stuck is None:
            break
        waiting.clear()
        fire(*stuck)
    removed = int(rem.sum())  # detached cycles (a circulation away from every robot)
    paths: list[list[Cell]] = []
    for tr in trace:
        cut, k = _remove_loops(tr)
        removed += k
        paths.append([net.cell(p) for p in cut])
    return paths, removed


#: Words added to a plan's reason when a larger region's LP proved the first region's plan.
INCUMBENT_NOTE = "optimal over the larger region too by its LP bound (no second MILP)"
#: ... and when a MILP over the moves that could beat it found no cheaper plan there.
INCUMBENT_MILP_NOTE = (
    "optimal over the larger region too: no plan there that leaves the first region is cheaper"
)

# First move budget tried; a plan then says how large the budget must be.
_FIRST_BUDGET = 24
#: A region holding at least this share of the grid's free cells is replaced by the
#: complete one (every cell a plan can use): its model costs nearly the grid's, and a
#: second round would pay for it twice.  With 1,000 robots on 64 x 64 random maps the
#: first region held 77-92 % of the free cells and the second 86-99 %.  Small grids
#: keep their region (a round there costs milliseconds).
_WHOLE_REGION_SHARE = 0.75
_WHOLE_REGION_MIN_CELLS = 2000


def _budget_needed(model, res: MilpResult, params: PlannerParams) -> int | None:
    """Largest number of moves any plan at least as good as ``res`` can make.

    Every move costs at least 1 (``1 + lambda_obs * (-w_obs)``, ``w_obs <= 0``),
    so a plan costing no more than ``res.objective`` makes at most
    ``res.objective - L`` moves, ``L`` a lower bound of every other term: the
    non-move columns at their cheapest bound (``J_P``, aux and indicator
    columns) and ``lambda_b * b`` with ``b >= 1``.  ``None`` when no finite
    bound exists (a negative weight on an unbounded column, ``lambda_obs < 0``).
    """
    if params.lambda_obs < 0 or not np.isfinite(res.objective):
        return None
    n_s = model.kept.size
    other = np.ones(model.n_cols, dtype=bool)
    other[:n_s] = False
    other[model.b_col] = False
    c, lo, hi = model.c[other], model.col_lo[other], model.col_hi[other]
    with np.errstate(invalid="ignore"):
        low = np.where(c >= 0, c * np.where(c == 0, 0.0, lo), c * hi)
    if not np.all(np.isfinite(low)):
        return None
    lower = float(low.sum()) + model.lambda_b * 1.0
    slack = 1e-6 * max(1.0, abs(res.objective))
    return max(int(np.floor(res.objective - lower + slack)), 0)


def _carried_basis(prev, net, model) -> tuple[np.ndarray, np.ndarray] | None:
    """The last round's LP basis read on this round's model (:mod:`rmpp.milp.warm_start`)."""
    net_1, model_1, res_1 = prev[0], prev[1], prev[2]
    if res_1.lp_basis is None:
        return None
    keys_1, keys = model_keys(net_1, model_1), model_keys(net, model)
    if keys_1 is None or keys is None:
        return None
    cols, rows = res_1.lp_basis()
    return carry_basis(LpBasis(keys_1, cols, rows), keys)


def _first_budget(far: int) -> int:
    """The first move budget from ``far`` (:func:`_reach_moves`), before the move bound.

    Nondecreasing in ``far``: :mod:`rmpp.region_floor` relies on it, with a
    lower bound of ``far``, to claim cells before any whole-grid search.
    """
    return max(_FIRST_BUDGET, far + _FIRST_BUDGET // 2)


def _floor_needed(free_cells: int, limit_bytes: int | None) -> bool:
    """Whether a model over ``free_cells`` cells might be refused (else no floor is needed).

    A grid's model has at most four transitions per cell.
    """
    return limit_bytes is None or estimate_bytes(free_cells, 4 * free_cells) > limit_bytes


def _refused_at(limit_bytes: int | None):
    """``enough(cells, transitions)`` for :func:`region_floor`: a model that large is refused."""
    if limit_bytes is None:
        return None
    return lambda cells, transitions: estimate_bytes(cells, transitions) > limit_bytes


def _goal_within(nnf: Formula, dist: Mapping[str, int], d: int) -> bool:
    """Whether the NNF goal holds when the zones within ``d`` moves count as active.

    A positive literal ``k`` is true iff ``dist[k] <= d`` (absent: unreachable),
    every negative literal is true (a zone can be left inactive).
    """
    if isinstance(nnf, Const):
        return nnf.value
    if isinstance(nnf, Var):
        return dist.get(nnf.name, d + 1) <= d
    if isinstance(nnf, Not):  # NNF: directly above a Var
        return True
    if isinstance(nnf, And):
        return all(_goal_within(a, dist, d) for a in nnf.args)
    if isinstance(nnf, Or):
        return any(_goal_within(a, dist, d) for a in nnf.args)
    raise TypeError(f"not a propositional formula: {nnf!r}")


def _reach_moves(goal: Formula, dist: Mapping[str, int]) -> int:
    """Fewest moves after which the goal could hold, judging zones by distance alone.

    The least ``d`` for which :func:`_goal_within` holds: for a conjunction
    of positive zones that is the farthest zone's distance; for a
    disjunction, the cheapest disjunct's.  Only the first move budget (any
    budget gives the exact plan: the rounds of :func:`_solve_in_region` grow
    it until the plan proves it).  When no ``d`` makes the goal true this
    way, the farthest reachable zone's distance (the region then holds every
    zone a robot can reach).
    """
    nnf = to_nnf(goal)
    for d in sorted({0, *dist.values()}):
        if _goal_within(nnf, dist, d):
            return d
    return max(dist.values(), default=0)


def _reward_moves(goal: Formula, env: Environment, support, lambda_p: float) -> float:
    """A typical ``J_P`` of a plan for ``goal``, in moves (first budget only).

    ``J_P = -lambda_p log P``: a positive literal counts ``-lambda_p log p``
    with ``p`` the median probability of its zone's cells (a robot seldom ends
    on the zone's best cell), a conjunction the sum, a disjunction its
    cheapest side, a negated zone nothing.  Plans cost their moves plus
    ``J_P``, and the region must hold every plan costing no more than the
    optimum, so a first budget without it is too small by about this much
    and takes a second round.  Any value gives the same plan.
    """
    if lambda_p <= 0.0:
        return 0.0
    probs = env.zone_prob.reshape(-1, env.zone_prob.shape[2])
    cost = {}
    for k in np.unique(support.zones):
        p = probs[support.cells[support.zones == k], k]
        cost[chr(ord("b") + int(k))] = -lambda_p * float(np.log(np.clip(np.median(p), 1e-9, 1.0)))

    def est(f: Formula) -> float:
        if isinstance(f, Var):
            return cost.get(f.name, 0.0)
        if isinstance(f, And):
            return sum(est(a) for a in f.args)
        if isinstance(f, Or):
            return min(est(a) for a in f.args)
        return 0.0  # constants, negated zones (NNF)

    return est(to_nnf(goal))


def _solve_in_region(
    env, starts, goal, cnf, params, backend, avoid_cells, pinned_cells, restrict, corridors
):
    """Build and solve the MILP over the smallest region that gives the exact plan.

    The region (:func:`rmpp.reachability.budget_region`) holds every cell an
    optimal plan with at most ``M`` moves can use.  Starting from a small
    ``M``: a plan on the region costing ``C`` bounds the moves of every plan
    at least as good by ``M' = C - L`` (:func:`_budget_needed`); when
    ``M' <= M`` the region's plan is optimal for the whole grid, otherwise
    the region for ``M'`` is solved, and that plan is (it holds every plan
    costing at most ``C``).  The first round's plan goes to the second solve
    as an incumbent (:mod:`rmpp.milp.incumbent`): when the larger model's LP
    shows that every plan cheaper than ``C`` would move only inside the first
    region, the first plan is kept without a second MILP (it is optimal for
    the larger region, so for the whole grid).  With congestion ``"lexicographic"`` the smallest
    ``b`` comes first, which a move budget does not bound: a region plan with
    ``b > 1`` is followed by the complete region.  No plan on a region
    (infeasible) quadruples ``M`` until the region is complete (holds every
    cell a plan can use), where infeasibility is final.

    Each round's model contracts corridors as ``corridors`` says
    (:mod:`rmpp.milp.corridors`; the optimum is the same).

    Returns ``(net, model, result, reused_structure, region)`` (``region`` is
    None when ``restrict`` is False); build and solve times add up every round.
    Each model's size is checked before it is built (:mod:`rmpp.model_size`).
    """
    import time

    t0 = time.perf_counter()
    zone_ids = sorted(ord(z) - ord("b") for z in cnf.zones)
    # zones a unit clause fixes inactive matter only where robots stand (reachability.py)
    off = [ord(z) - ord("b") for z, v in cnf.unit_values().items() if v is False and z in cnf.zones]
    full_budget = 2 * env.width * env.height + 2  # past every distance: complete
    # zones with a positive probability on some cell of the whole-grid RMPN: a region's
    # model then says a zone outside it is out of reach, as the whole grid's does
    placed = env.obstacle_prob.reshape(-1) < 1.0
    for x, y in list(starts) + list(pinned_cells):
        if env.in_grid((x, y)):
            placed[y * env.width + x] = True
    n_placed = int(np.count_nonzero(placed))
    support = zone_support(env)  # sparse zone cells: no whole-grid pass per step below
    zones_present = (
        np.bincount(support.zones[placed[support.cells]], minlength=env.zone_prob.shape[2]) > 0
    )
    budget = _FIRST_BUDGET
    bound = MoveBound()
    what = f"{len(starts)} robot(s) on a {env.width} x {env.height} grid"
    if restrict:
        nnf = to_nnf(goal)
        polarity = zone_polarity(goal)
        wanted = [ord(z) - ord("b") for z, how in polarity.items() if how != "neg"]

        def named(dist: Mapping[int, int]) -> dict[str, int]:
            return {chr(ord("b") + k): d for k, d in dist.items()}

        # the first budget's moves over the move bound (rmpp.move_bound)
        wanted_cells = np.unique(support.cells[np.isin(support.zones, wanted)]).size
        if final_marking_likely(len(starts), wanted_cells):
            # few robots: a round is mostly the region and the model's build (the
            # final-marking proof is quick), so a second one would double the time.
            # Otherwise the MILP's time grows with the region, which grows fast with
            # the budget: there a second round is the cheaper risk
            reward = _reward_moves(goal, env, support, params.lambda_p)
            over_bound = _FIRST_BUDGET // 4 + int(np.ceil(reward))
        else:
            over_bound = _FIRST_BUDGET // 2

        # cells every region below is sure to hold (rmpp.region_floor): when they alone
        # are too many, the first model would be refused; say so before the searches.
        # Not needed when even the whole grid's model would fit
        limit_bytes = memory_limit_bytes()
        floor = RegionFloor()
        if _floor_needed(int(np.count_nonzero(placed)), limit_bytes):
            floor = region_floor(
                env,
                starts,
                cnf,
                support,
                tau_obs=params.tau_obs,
                avoid_cells=avoid_cells,
                pinned_cells=pinned_cells,
                wanted=wanted,
                first_budget=lambda man: _first_budget(_reach_moves(goal, named(man))),
                # a clause's cells lie within far + FIRST/2 too when the bound is empty
                # (fewer robots than clauses, tau <= 0): the smaller margin holds in both
                clause_slack=min(over_bound, _FIRST_BUDGET // 2),
                enough=_refused_at(limit_bytes),
                bounded=params.tau > 0.0,  # goal_move_bound computes a bound
            )
        if floor.cells:
            zones = ", ".join(floor.zones)
            check_model_size(
                floor.cells,
                floor.transitions,
                what=f"{what}; a lower bound: the cells of the robots' paths to {zones} "
                "that fit the first move budget",
                at_least=True,
            )
        # robots far from the zones the goal needs active: that many moves.  The search
        # stops once the goal could hold (the zones farther out do not change far)
        dist = zone_distances(
            env,
            starts,
            wanted,
            tau_obs=params.tau_obs,
            avoid_cells=avoid_cells,
            pinned_cells=pinned_cells,
            support=support,
            enough=lambda found, d: _goal_within(nnf, named(found), d),
        )
        far = _reach_moves(goal, named(dist))
        budget = _first_budget(far)
        # the other paths' moves (rmpp.move_bound): a path through a cell has the rest
        bound = goal_move_bound(
            env,
            starts,
            cnf,
            tau=params.tau,
            tau_obs=params.tau_obs,
            avoid_cells=avoid_cells,
            pinned_cells=pinned_cells,
            support=support,
        )
        budget = max(budget, bound.total + over_bound)
    build_s = solve_s = 0.0
    prev = None  # the last round's (net, model, res, reused, region) when its plan is optimal

    def region_for(moves: int, bounded: MoveBound | None) -> Region:
        return budget_region(
            env,
            starts,
            zone_ids,
            moves,
            tau_obs=params.tau_obs,
            avoid_cells=avoid_cells,
            pinned_cells=pinned_cells,
            inactive=off,
            bound=bounded,
            support=support,
        )

    while True:
        tb = time.perf_counter()
        region: Region | None = None
        mask = None
        if restrict:
            # no other path bounded: the plain region
            region = region_for(budget, bound if bound.rest > 0 else None)
            if (
                not region.complete
                and region.n_cells >= max(_WHOLE_REGION_SHARE * n_placed, _WHOLE_REGION_MIN_CELLS)
                and not _floor_needed(n_placed, limit_bytes)  # the whole grid's model fits
            ):
                budget = full_budget
                region = region_for(budget, None)
            mask = region.mask
        cells = env.obstacle_prob.reshape(-1) < 1.0
        if mask is not None:
            cells &= mask
        for x, y in list(starts) + list(pinned_cells):
            if env.in_grid((x, y)):
                cells[y * env.width + x] = True
        check_model_size(
            int(np.count_nonzero(cells)), count_transitions(env.width, env.height, cells), what=what
        )
        net = build_rmpn(env, starts, keep_cells=pinned_cells, region=mask)
        cached = _cached_structure(model_structure_key(net, params, avoid_cells, pinned_cells))
        model = build_model(
            net,
            cnf,
            params,
            avoid_cells=avoid_cells,
            pinned_cells=pinned_cells,
            zone_names=env.zone_names,
            structure=cached,
            corridors=corridors,
            zones_present=zones_present,
        )
        reused = cached is not None and model.structure is cached
        if not reused:
            _remember(model.structure)
        build_s += time.perf_counter() - tb
        left = max(params.time_limit_s - (time.perf_counter() - t0), 1e-3)
        offer = None
        if prev is not None:
            cells_1 = np.zeros(env.width * env.height, dtype=bool)
            cells_1[prev[0].place_cells] = True
            offer = Incumbent(
                prev[2].objective,
                int(prev[2].b),
                columns_inside(net, model, cells_1),
                lp_start=_carried_basis(prev, net, model),
            )
        res = solve_model(
            model,
            net,
            backend=backend,
            time_limit_s=left,
            mip_gap=params.mip_gap,
            incumbent=offer,
            # a next round may come: its LP starts from this one's basis, and an
            # infeasible region grows before larger b are searched
            keep_lp_basis=region is not None and not region.complete,
            partial_region=region is not None and not region.complete,
        )
        solve_s += res.solve_time_s
        if res.status == "incumbent" and prev is not None:  # the last round's plan holds
            proof = res
            net, model, res, reused, region = prev
            res.build_time_s, res.solve_time_s = build_s, solve_s
            how = INCUMBENT_MILP_NOTE if proof.incumbent_milp else INCUMBENT_NOTE
            res.reason += f"; {how} for a budget of {budget} moves"
            return net, model, res, reused, region
        res.build_time_s, res.solve_time_s = build_s, solve_s
        if region is None or region.complete or res.status in ("time_limit", "error"):
            return net, model, res, reused, region
        if not res.ok and model.precheck_final:
            # infeasible on the whole grid for a reason the region does not change
            # (a needed zone absent everywhere): growing the region, possibly to a
            # model too large to build, would only say the same
            return net, model, res, reused, region
        if res.ok:
            need = _budget_needed(model, res, params)
            if params.congestion == "lexicographic" and (res.b or 1) > 1:
                need = None
            if need is not None and need <= budget:
                return net, model, res, reused, region
            budget = full_budget if need is None else need
            if need is not None and res.status == "optimal" and res.b is not None:
                prev = (net, model, res, reused, region)
        else:
            budget = min(max(budget * 4, 1), full_budget)


def plan(
    env: Environment,
    starts: Sequence[Cell],
    goal: str | Formula,
    params: PlannerParams | None = None,
    *,
    avoid_cells: Collection[Cell] = (),
    pinned_cells: Collection[Cell] = (),
    backend: str = "auto",
    restrict: bool = True,
    corridors: bool | None = None,
) -> Plan:
    """Plan robot paths whose final cells satisfy ``goal`` with the highest probability.

    Parameters
    ----------
    env:
        Current zone and obstacle probabilities.
    starts:
        Current robot cells, robot order; distinct and inside the grid.
    goal:
        Boolean goal text (``"b & !c"``, zone names allowed) or a formula.
    params:
        Planner parameters (default :class:`PlannerParams`).
    avoid_cells:
        Cells no robot may enter in this plan.
    pinned_cells:
        Cells whose robot must not move; no other robot enters them.
    backend:
        ``"highs"``, ``"scipy"`` or ``"auto"``; ``"auto"`` defers to
        ``params.backend``, then to the environment variable
        ``RMPP_MILP_BACKEND`` (see :func:`rmpp.milp.resolve_backend`), and
        then prefers highspy.
    restrict:
        Build the MILP over the move-budget region only (:func:`_solve_in_region`;
        the plan is the same).  ``False`` builds it over every cell, the
        reference the tests compare against.
    corridors:
        Contract one-cell corridors into arcs (:mod:`rmpp.milp.corridors`;
        the plan's cost is the same): ``None`` (default) when that shrinks
        the model enough to pay, ``True`` whenever a corridor exists,
        ``False`` never (the reference the tests compare against).

    Returns
    -------
    Plan
        Infeasible and time-limited outcomes are statuses with a reason.

    Raises
    ------
    FormulaError
        When the goal does not parse or names an undefined zone.
    PlanningError
        On inconsistent input (robots outside the grid or sharing a cell).
    ModelTooLarge
        When the model needed would not fit in memory (:mod:`rmpp.model_size`),
        before it is built.

    Examples
    --------
    A 4 x 1 corridor, zone b on cell (3, 0) with probability 0.9, one robot at (0, 0):

    >>> import numpy as np
    >>> from rmpp.environment import Environment
    >>> zone = np.zeros((1, 4, 1))
    >>> zone[0, 3, 0] = 0.9
    >>> env = Environment(4, 1, zone, np.zeros((1, 4)))
    >>> p = plan(env, [(0, 0)], "b")
    >>> p.status, p.paths[0], round(p.success_probability, 3)
    ('optimal', [(0, 0), (1, 0), (2, 0), (3, 0)], 0.9)
    >>> plan(env, [(0, 0)], "b & !b").status
    'infeasible'
    """
    params = params or PlannerParams()
    starts = [(int(x), int(y)) for x, y in starts]
    for i, c in enumerate(starts):
        if not env.in_grid(c):
            raise PlanningError(
                f"robot {i} cell {c} is outside the {env.width} x {env.height} grid"
            )
    if len(set(starts)) != len(starts):
        raise PlanningError(f"two robots share a cell: {starts}")
    f = goal_formula(goal, env)
    name = resolve_backend(params.backend if backend == "auto" else backend)

    net, model, res, reused, region = _solve_in_region(
        env, starts, f, to_cnf(f), params, name, avoid_cells, pinned_cells, restrict, corridors
    )
    res.lp_basis = None  # the rounds are over: let the LP's solver instance go
    st = model.structure
    sized = {
        "model_places": net.n_places,
        "model_transitions": net.n_transitions,
        "move_budget": None if region is None or region.complete else region.budget,
        "model_nodes": None if st is None or st.expand is None else int(st.touched.size),
        "model_arcs": None if st is None or st.expand is None else int(st.kept.size),
    }
    if not res.ok:
        zp = zone_probabilities(env, starts)
        return Plan(
            status=res.status,
            reason=res.reason,
            paths=[[c] for c in starts],
            success_probability=success_probability(env, f, starts),
            obstacle_free_probability=1.0,
            zone_probabilities=zp,
            objective=res.objective,
            build_time_s=res.build_time_s,
            solve_time_s=res.solve_time_s,
            backend=name,
            goal=f,
            milp=res,
            reused_structure=reused,
            **sized,
        )
    paths, removed = decompose(net, res.sigma, starts)
    final = [p[-1] for p in paths]
    reason = res.reason
    if removed:
        reason += f"; removed {removed} spurious move(s) (cycles not attached to a robot path)"
    zp = zone_probabilities(env, final)
    if not evaluate(f, {z for z, v in res.x.items() if v}):
        reason += "; warning: the MILP's zone indicators do not satisfy the goal"
    return Plan(
        status=res.status,
        reason=reason,
        paths=paths,
        success_probability=success_probability(env, f, final),
        obstacle_free_probability=obstacle_free_probability(env, paths),
        zone_probabilities=zp,
        objective=res.objective,
        b=res.b,
        build_time_s=res.build_time_s,
        solve_time_s=res.solve_time_s,
        backend=name,
        removed_moves=removed,
        goal=f,
        milp=res,
        reused_structure=reused,
        **sized,
    )
