"""The planning MILP of ``docs/method.md`` section 3, as sparse arrays.

Formulation (what is built, and why it is smaller than the textbook one):

* ``m`` is substituted away: ``m = m0 + C sigma`` (state equation), so the
  columns are ``sigma`` (one per *kept* transition), ``b``, the zone
  indicators ``x_k`` of the zones in the goal, the CNF's auxiliary variables,
  and two continuous columns per goal zone for ``J_P``.
* Transitions are dropped rather than constrained to zero: those entering a
  cell with obstacle probability above ``tau_obs`` (``eta^T sigma = 0``,
  A.15), entering ``avoid_cells``, entering or leaving ``pinned_cells``, and
  those leaving places no robot can reach.  Rows exist only for places some
  kept transition touches (the others keep ``m = m0``).
* ``0 <= m0_i + (C sigma)_i <= 1`` is one ranged row per place; congestion
  ``(Post sigma)_i <= b`` one row per entered place.  With ``b`` fixed to 1
  (the first, usual, solve) the latter is a plain bound and the model is a
  unit-capacity flow with a few side rows, which HiGHS solves mostly at the
  root.
* Activation (A.12, signs fixed), ``w_k . m = c0_k + a_k sigma``:
  ``x_k = 1 => w_k . m <= tau_P`` with big-M ``-tau_P`` (``w_k . m <= 0``);
  ``x_k = 0 => w_k . m >= tau_P + margin`` with big-M
  ``tau_P + margin - L_k``, where ``L_k`` is the sum of the ``N_r`` most
  negative weights of zone ``k`` over the places a robot can end in: the
  smallest value ``w_k . m`` can take when ``m <= 1`` holds ``N_r`` tokens.
  A zone fixed by a unit clause gets only its own row, with no big-M.
* ``J_P`` follows ``-lambda_p * log P(phi | m)`` (section 4), piece by
  piece (:mod:`rmpp.milp.objective`): the goal's CNF is split into components
  that share no zone, and ``-log P`` is the sum of the components' terms.
  A positive clause over zones ``K`` costs ``f(U)``, ``U = sum_K w_k . m``,
  ``f(u) = -log(1 - e^u)`` convex: one continuous column ``s`` and one row
  per tangent (:func:`jp_tangents`, within ``JP_TANGENT_EPS`` nats); the
  activation rows make some zone of ``K`` active, so ``U <= tau_P`` and the
  tangents from ``P = tau`` up suffice.  A negated zone costs ``-w_k . m``
  (column ``t``, one row).  Any other component (mixed clauses, clauses
  sharing zones) chooses an implicant with binaries ``+z``/``-z`` and pays
  its ``-log P``: a lower bound of ``P`` within a factor ``N`` (the size of
  a DNF cover).  ``jp_cover_nats`` (``B``) and ``jp_tangent_nats`` (``E``) say
  how far the plan can be: ``J*(plan) <= J*(m) + lambda_p (B + E)`` for every
  allowed marking ``m`` (``J*`` with the exact ``-log P``).  For a conjunction
  of literals and for disjunctions of zones ``B = 0``: the MILP trades one
  move against ``1 / lambda_p`` nats of ``P(phi | m)``.  Zones outside the
  goal get no term.  The activation indicators ``x`` keep their role of
  section 3 (feasibility with threshold ``tau``) and are not in ``J_P``.
  ``implicant_splits`` lists one fixing of the implicant binaries per
  combination of prime implicants: :mod:`rmpp.milp.solve` solves one MILP per
  entry (same optimum, much tighter relaxations).
* ``J_sigma + J_obs`` is the per-transition cost
  ``1 + lambda_obs * (-w_obs[dst])``; ``J_col = lambda_b * b``.
* Corridor contraction (``corridors=``, :mod:`rmpp.milp.corridors`, the
  planner's default when it pays): the ``sigma`` columns are arcs along
  one-cell corridors between the places a plan can start or end on and the
  junctions; an arc costs the sum of its transitions, each corridor's
  interior gets one congestion row, and ``MilpModel.expand`` maps the
  arcs back to transitions.  Same optimum (the argument is in that module).

Weights: ``w = max(log(1 - P), weight_floor)``, i.e. ``P`` clipped to
``1 - exp(weight_floor)`` (default floor ``log(1e-9)``).
"""

from __future__ import annotations

import functools
import itertools
import math
import operator
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order

from rmpp.boolean import CNF
from rmpp.environment import Cell, zone_letter
from rmpp.milp.corridors import Contraction, contract, end_places, interior_places
from rmpp.milp.objective import Term, objective_bound, objective_terms
from rmpp.petri import RMPN

__all__ = [
    "MilpModel",
    "ModelStructure",
    "build_model",
    "jp_tangents",
    "log_weights",
    "model_structure_key",
    "structure_key",
]


def log_weights(p: np.ndarray, floor: float) -> np.ndarray:
    """``max(log(1 - p), floor)``, finite for ``p = 1``."""
    with np.errstate(divide="ignore"):
        return np.maximum(np.log1p(-np.clip(p, 0.0, 1.0)), floor)


@dataclass
class MilpModel:
    """A built MILP: ``min c.z`` s.t. ``row_lo <= A z <= row_hi``, bounds, integrality.

    ``z = [sigma (kept transitions) | b | x (goal zones, then CNF aux) | J_P columns]``;
    the ``J_P`` columns are named in ``s_cols`` (convex pieces), ``t_cols`` (linear
    pieces) and ``imp_cols`` (implicant binaries), see :mod:`rmpp.milp.objective`.
    ``precheck`` is a reason when the goal is infeasible before any solve.
    """

    c: np.ndarray
    A: sp.csr_matrix
    row_lo: np.ndarray
    row_hi: np.ndarray
    col_lo: np.ndarray
    col_hi: np.ndarray
    integrality: np.ndarray  # 1 integer, 0 continuous
    kept: np.ndarray  # RMPN transition index of each sigma column (an arc's first one)
    b_col: int
    x_cols: dict[str, int]  # zone letter / aux name -> column
    n_robots: int
    b_max: int
    lambda_b: float
    congestion: str
    build_time_s: float = 0.0
    s_cols: dict[str, int] = field(default_factory=dict)  # J_P convex piece columns
    t_cols: dict[str, int] = field(default_factory=dict)  # J_P linear piece columns
    units: dict[str, bool] = field(default_factory=dict)  # zones fixed by unit clauses
    precheck: str | None = None
    #: the precheck's reason holds for the whole grid, not only for the region the
    #: model was built over (an unsatisfiable goal, a zone with zero probability on
    #: every cell): a larger region cannot make the goal feasible
    precheck_final: bool = False
    notes: list[str] = field(default_factory=list)
    structure: ModelStructure | None = field(default=None, repr=False)
    start_places: np.ndarray | None = field(default=None, repr=False)  # places holding robots
    imp_cols: dict[str, int] = field(default_factory=dict)  # implicant binaries (+z, -z, ~aux)
    jp_terms: list[Term] = field(default_factory=list)  # the pieces of J_P
    jp_cover_nats: float = 0.0  # B: J_P over-states -lambda_p log P by <= lambda_p * B
    jp_tangent_nats: float = 0.0  # E: ... and under-states it by <= lambda_p * E
    b_fixed: int | None = None  # planner.b: the congestion bound is fixed, not minimised
    zone_places: dict[str, np.ndarray] = field(default_factory=dict, repr=False)  # P > 0 cells
    n_pinned: int = 0  # robots on pinned cells (they cannot move), of n_robots
    # one column fixing per combination of prime implicants (rmpp.milp.solve solves one
    # MILP per entry and keeps the best); empty: the MILP chooses the implicant itself
    implicant_splits: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    # a contracted model (rmpp.milp.corridors): (T, n_sigma), RMPN firing vector of the arcs
    expand: sp.csr_matrix | None = field(default=None, repr=False)

    @property
    def n_cols(self) -> int:
        return int(self.c.size)

    @property
    def n_rows(self) -> int:
        return int(self.A.shape[0])

    def with_b(self, lo: float, hi: float, cost: float) -> MilpModel:
        """A copy whose ``b`` column has bounds ``[lo, hi]`` and cost ``cost``."""
        col_lo, col_hi, c = self.col_lo.copy(), self.col_hi.copy(), self.c.copy()
        col_lo[self.b_col], col_hi[self.b_col], c[self.b_col] = lo, hi, cost
        out = MilpModel(**{**self.__dict__, "c": c, "col_lo": col_lo, "col_hi": col_hi})
        return out

    def with_fixed(self, cols: np.ndarray, vals: np.ndarray) -> MilpModel:
        """A copy with columns ``cols`` fixed to ``vals`` (one entry of ``implicant_splits``)."""
        col_lo, col_hi = self.col_lo.copy(), self.col_hi.copy()
        col_lo[cols], col_hi[cols] = vals, vals
        return MilpModel(
            **{**self.__dict__, "col_lo": col_lo, "col_hi": col_hi, "implicant_splits": []}
        )


#: Largest error (nats) of the tangent approximation of ``-log P(y)`` (see :func:`jp_tangents`).
JP_TANGENT_EPS = 0.005
#: Smallest zone probability at which the tangents of implicant pieces are exact to
#: ``JP_TANGENT_EPS`` (:mod:`rmpp.milp.objective`): below it a positive literal is
#: under-priced, which only matters when every implicant is that unlikely.
JP_P_LOW = 0.05


def _tangent(u: float) -> tuple[float, float, float]:
    q = math.exp(u)
    p = 1.0 - q
    return (-math.log(p), q / p, u)


def _pair_error(t1, t2) -> float:
    """Error of ``max(t1, t2)`` against ``f`` at their intersection (the piece's worst point)."""
    (f1, g1, u1), (f2, g2, u2) = t1, t2
    u = (f2 - f1 + g1 * u1 - g2 * u2) / (g1 - g2)
    return -math.log(-math.expm1(u)) - (f1 + g1 * (u - u1))


@functools.lru_cache(maxsize=64)
def _adaptive_tangents(p_from: float, eps: float, q_min: float) -> tuple:
    out = [_tangent(math.log1p(-p_from))]
    lo_end = math.log(q_min)
    while out[-1][2] > lo_end + 1e-12:
        if _pair_error(out[-1], _tangent(lo_end)) <= eps:
            out.append(_tangent(lo_end))
            break
        lo, hi = lo_end, out[-1][2]
        for _ in range(50):  # the farthest next breakpoint whose piece stays within eps
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if _pair_error(out[-1], _tangent(mid)) <= eps else (mid, hi)
        out.append(_tangent(hi))
    return tuple(out)


def jp_tangents(
    tau: float, eps: float = JP_TANGENT_EPS, p_low: float | None = None
) -> list[tuple[float, float, float]]:
    """The tangents that define ``J_P``'s convex pieces ``f(u) = -log(1 - e^u)``.

    Returns ``(f(u_j), f'(u_j), u_j)``, ``u = log(1 - P)``, at breakpoints from
    ``P = tau`` (or ``p_low`` when given: implicant pieces, whose zones need
    not be active) up to ``P = 1 - 1e-6``, each placed as far from the previous
    one as keeps ``f - max_j tangent_j <= eps`` nats (about 10 tangents for
    ``tau = 0.5``).  ``f`` is convex and increasing in ``u``, so the maximum of
    the tangents is a lower approximation an LP handles exactly; ``J_P`` is
    defined with it (the reported success probability is always the exact one
    of section 4).
    """
    return list(_adaptive_tangents(float(p_low if p_low is not None else tau), eps, 1e-6))


def _tangent_rows(wk, src, dst, m0, tangents, tr=None):
    """Sigma coefficients of ``u = w . m`` for every tangent row, with clipped weights.

    The tangent ``f_j + g_j (u - u_j)`` is <= 0 (so ``s >= 0`` already implies
    the row) once ``u <= u0 = u_j - f_j / g_j``.  With ``m`` binary, clipping
    every weight at ``u0`` keeps the row valid (a single cell at or below
    ``u0`` makes it slack either way) and tightens the LP relaxation: a
    fraction of a robot on a near-certain cell no longer buys a large share of
    the reward.  Returns one ``(columns, coefficients, w . m0)`` per tangent,
    all tangents computed in one pass over the transitions ``tr`` (default
    all; :func:`_touching` gives the ones that can have a coefficient).
    """
    u0 = np.array([u_j - f_j / g_j for f_j, g_j, u_j in tangents])
    if tr is None:
        tr = np.arange(src.size)
    # clipped weights are 0 off the zone (u0 < 0): only moves touching it have coefficients
    a = (np.maximum(wk[dst[tr], None], u0) - np.maximum(wk[src[tr], None], u0)).T
    occ = np.flatnonzero(m0)
    c0 = (m0[occ, None].astype(float) * np.maximum(wk[occ, None], u0)).sum(axis=0)
    out = []
    for j in range(u0.size):
        nz = np.flatnonzero(a[j])
        out.append((tr[nz], a[j, nz], float(c0[j])))
    return out


def _touching(Cs: sp.csr_matrix, wk: np.ndarray) -> np.ndarray:
    """Move columns with an end on a cell of nonzero weight (the only nonzero coefficients)."""
    places = np.flatnonzero(wk)
    if places.size == 0:
        return np.zeros(0, dtype=np.int64)
    return np.unique(Cs[places].indices).astype(np.int64)


#: Largest number of prime-implicant combinations solved one MILP each.
MAX_SPLITS = 8


def _implicant_splits(terms, imp_cols) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(columns, values)`` fixing the implicant binaries, one per combination of primes.

    The MILP's joint choice of an implicant has a weak LP relaxation (measured: a
    7,900-cell map, 1,000 robots, ``(b & !c) | (d & e & !g)``, LP gap 7 and no proof
    in 60 s), while each fixed choice is a conjunction-like model solved at the root.
    The best implicant can always be taken prime (dropping a literal never raises
    ``-log P``), so the least cost over the combinations is the MILP's optimum.
    Empty when there is no implicant piece, a piece's primes were not enumerated
    or there are more than ``MAX_SPLITS`` combinations.
    """
    imp = [t for t in terms if t.kind == "implicant"]
    if not imp or any(not t.primes or t.aux for t in imp):
        return []
    n = 1
    for t in imp:
        n *= len(t.primes)
    if n > MAX_SPLITS:
        return []
    out = []
    for combo in itertools.product(*(t.primes for t in imp)):
        cols, vals = [], []
        for t, (pos, neg) in zip(imp, combo):
            for z in t.zones:
                cols += [imp_cols["+" + z], imp_cols["-" + z]]
                vals += [1.0 if z in pos else 0.0, 1.0 if z in neg else 0.0]
        out.append((np.asarray(cols, dtype=np.int64), np.asarray(vals)))
    return out


def _jp_rows(add_row, terms, W, zidx, L, Cs, src, dst, m0, tau, s_cols, t_cols, imp_cols) -> None:
    """The rows of ``J_P`` (:mod:`rmpp.milp.objective`), one group per piece.

    ``u = c0 + a sigma`` is ``w . m`` with ``m = m0 + C sigma``; the convex
    pieces use the clipped weights of :func:`_tangent_rows`.
    """
    t_act = jp_tangents(tau)
    t_imp = jp_tangents(tau, p_low=JP_P_LOW)

    def linear(wk):
        tr = _touching(Cs, wk)
        a = wk[dst[tr]] - wk[src[tr]]
        nz = np.flatnonzero(a)
        return tr[nz], a[nz], float(wk @ m0)

    for term in terms:
        if term.kind == "clause":
            # log P(clause fails) = sum of the zones' weights: one combined weight vector
            # (a clause has at least one zone)
            wk = functools.reduce(operator.add, (W[:, zidx[z]] for z in term.zones))
            sc = s_cols["|".join(term.zones)]
            for (f_j, g_j, u_j), (ci_, cv_, c0_) in zip(
                t_act, _tangent_rows(wk, src, dst, m0, t_act, _touching(Cs, wk))
            ):
                # s >= f_j + g_j (u - u_j)
                add_row(
                    np.append(ci_, sc), np.append(-g_j * cv_, 1.0), f_j + g_j * (c0_ - u_j), np.inf
                )
        elif term.kind == "negation":
            z = term.zones[0]
            nz, av, c0 = linear(W[:, zidx[z]])
            add_row(np.append(nz, t_cols["!" + z]), np.append(av, 1.0), -c0, np.inf)  # t >= -u
        else:
            for z in term.zones:
                wk = W[:, zidx[z]]
                pj, nj = imp_cols["+" + z], imp_cols["-" + z]
                add_row([pj, nj], [1.0, 1.0], -np.inf, 1.0)
                # s >= tangent_j(u) - M_j (1 - pos), M_j = tangent_j(0), the largest
                # value on u <= 0: s = 0 is allowed when the literal is not in the implicant
                for (f_j, g_j, u_j), (ci_, cv_, c0_) in zip(
                    t_imp, _tangent_rows(wk, src, dst, m0, t_imp, _touching(Cs, wk))
                ):
                    big = f_j - g_j * u_j
                    add_row(
                        np.concatenate([ci_, [s_cols["+" + z], pj]]),
                        np.concatenate([-g_j * cv_, [1.0, -big]]),
                        f_j + g_j * (c0_ - u_j) - big,
                        np.inf,
                    )
                # t >= -u + L (1 - neg): t = -u when !z is in the implicant, else 0 is allowed
                nz, av, c0 = linear(wk)
                add_row(
                    np.concatenate([nz, [t_cols["-" + z], nj]]),
                    np.concatenate([av, [1.0, L[z]]]),
                    L[z] - c0,
                    np.inf,
                )
            # the implicant fixes a true literal in every clause of the piece
            for clause in term.clauses:
                cidx, vals, rhs = [], [], 1.0
                for v, pos in clause:
                    if v.startswith("_"):
                        cidx.append(imp_cols["~" + v])
                        vals.append(1.0 if pos else -1.0)
                        rhs -= 0.0 if pos else 1.0
                    else:
                        cidx.append(imp_cols[("+" if pos else "-") + v])
                        vals.append(1.0)
                add_row(cidx, vals, rhs, np.inf)


def _reachable(n_places: int, src: np.ndarray, dst: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Places reachable from any start along the given arcs (virtual super-source)."""
    s = n_places
    rows = np.concatenate([src, np.full(starts.size, s)])
    cols = np.concatenate([dst, starts])
    g = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(n_places + 1, n_places + 1))
    order = breadth_first_order(g, s, directed=True, return_predecessors=False)
    mask = np.zeros(n_places + 1, dtype=bool)
    mask[order] = True
    return mask[:n_places]


def _robot_count(n_r: int, n_pin: int) -> str:
    """``"3 robot(s)"``, or with pinned ones ``"3 robot(s) (1 pinned in place, 2 free)"``."""
    return f"{n_r} robot(s)" + (f" ({n_pin} pinned in place, {n_r - n_pin} free)" if n_pin else "")


def _free_robots_needed(W, m0, pinned, final_ok, req, zidx, tau_p) -> int:
    """Free robots the zones ``req`` (pairwise disjoint supports) need besides the pinned.

    A pinned robot keeps its cell, so it adds its weight to its zone and nothing
    else; each free robot ends on one cell (not a pinned one), of one zone at most.
    """
    here = pinned & (m0 > 0)
    usable = final_ok & ~pinned
    total = 0
    for z in req:
        wk = W[:, zidx[z]]
        left = tau_p - float(wk[here].sum())  # w <= 0: what the free robots must add
        if left >= 0.0:
            continue
        k = _min_robots(wk[usable], left, int(usable.sum()))
        total += k if k is not None else int(usable.sum()) + 1
    return total


def _why_robots_needed(need: dict[str, int], names: dict[str, str], tau: float) -> str:
    """Words on where a count of robots comes from: zone by zone, and why they add up."""
    several = [z for z in sorted(need) if need[z] > 1]
    per = ", ".join(f"{names[z]} {need[z]}" for z in sorted(need))
    text = (
        f"each zone must be active with probability >= tau = {tau:g} and no cell lies in "
        f"two of them, so each has robots of its own ({per})"
    )
    if several:
        zs = ", ".join(names[z] for z in several)
        text += f"; {zs}: no single cell reaches tau, only several robots on its cells together"
    return text


def _min_robots(wk: np.ndarray, tau_p: float, n_r: int) -> int | None:
    """Fewest distinct cells whose weights sum to <= tau_P (None if > n_r)."""
    neg = np.sort(wk[wk < 0])[: max(n_r, 0)]
    cum = np.cumsum(neg)
    hit = np.flatnonzero(cum <= tau_p)
    return int(hit[0]) + 1 if hit.size else None


@dataclass(frozen=True, eq=False, repr=False)
class ModelStructure:
    """The part of a planning MILP that does not depend on zone probabilities.

    Which transitions are kept and the marking and congestion rows depend
    only on the places, the cells above ``tau_obs``, the avoided and pinned
    cells (:func:`structure_key`) and the set of places the robots can reach
    (``reach``), not on where exactly the robots stand.  A replan where only
    probabilities change (no cell crossing ``tau_obs``), or where robots have
    moved inside the same reachable region, passes the previous model's
    ``structure`` to :func:`build_model`, which checks the key and ``reach``
    and then rebuilds only the rows that depend on probabilities and robot
    cells; the result is the same model, array for array, as a build from
    scratch.  A contracted structure (``interior`` set, :mod:`rmpp.milp.corridors`)
    also depends on its corridor cells, which follow the robots' cells and
    the goal zones' cells: :func:`build_model` compares them too, so it is
    reused after a probability change that keeps every zone's support, not
    after robots moved.
    The arrays are read-only (one structure serves many models).
    """

    key: tuple
    reach: np.ndarray  # (P,) bool: reachable by some robot that may move
    kept: np.ndarray  # RMPN transition index of each sigma column
    src: np.ndarray
    dst: np.ndarray
    touched: np.ndarray  # places with a marking row, in row order
    row_of: np.ndarray  # (P,) marking row of a place, -1 without one
    Cs: sp.csr_matrix  # C restricted to the kept transitions (P x n_sigma)
    entered: np.ndarray  # places with a congestion row, in row order
    rows: np.ndarray  # COO triplets of the marking + congestion rows;
    cols: np.ndarray  # column -1 stands for the b column
    vals: np.ndarray
    # corridor contraction (rmpp.milp.corridors): the sigma columns are arcs
    interior: np.ndarray | None = None  # (P,) bool corridor interiors, None = not contracted
    expand: sp.csr_matrix | None = None  # (T, n_sigma): RMPN firing vector of the arcs
    n_corridors: int = 0  # congestion rows of corridor interiors, after the entered places

    @property
    def n_congestion(self) -> int:
        return int(self.entered.size) + self.n_corridors


def _places_of(net: RMPN, cells: Collection[Cell]) -> np.ndarray:
    out = []
    for x, y in cells:
        if 0 <= x < net.width and 0 <= y < net.height:
            p = net.place_of[y * net.width + x]
            if p >= 0:
                out.append(p)
    return np.asarray(out, dtype=np.int64)


def _forbidden(net: RMPN, params, avoid_cells, pinned_cells) -> tuple[np.ndarray, np.ndarray]:
    """``(no_enter, pinned)`` place masks: above ``tau_obs`` or avoided; pinned."""
    no_enter = net.obstacle_prob > params.tau_obs
    no_enter[_places_of(net, avoid_cells)] = True
    pinned = np.zeros(net.n_places, dtype=bool)
    pinned[_places_of(net, pinned_cells)] = True
    return no_enter, pinned


def structure_key(net: RMPN, no_enter: np.ndarray, pinned: np.ndarray) -> tuple:
    """What :class:`ModelStructure` depends on apart from ``reach``, as a hashable value."""
    return (
        net.width,
        net.height,
        net.place_cells.tobytes(),
        np.packbits(no_enter).tobytes(),
        np.packbits(pinned).tobytes(),
    )


def model_structure_key(net: RMPN, params, avoid_cells=(), pinned_cells=()) -> tuple:
    """The :func:`structure_key` of the model :func:`build_model` would build."""
    return structure_key(net, *_forbidden(net, params, avoid_cells, pinned_cells))


def _allowed(net: RMPN, no_enter: np.ndarray, pinned: np.ndarray) -> np.ndarray:
    """Transitions not into a forbidden cell and not touching a pinned one."""
    return ~no_enter[net.t_dst] & ~pinned[net.t_dst] & ~pinned[net.t_src]


def _reach(net: RMPN, allowed: np.ndarray, pinned: np.ndarray) -> np.ndarray:
    starts = np.flatnonzero(net.m0 > 0)
    movable = starts[~pinned[starts]]
    return _reachable(net.n_places, net.t_src[allowed], net.t_dst[allowed], movable)


def _corridor_interior(net: RMPN, cnf: CNF, allowed, reach, pinned, force: bool):
    """The corridor interiors of this model (:mod:`rmpp.milp.corridors`), or None."""
    kept = np.flatnonzero(allowed & reach[net.t_src])
    src, dst = net.t_src[kept], net.t_dst[kept]
    n_p = net.n_places
    zidx = {zone_letter(k): k for k in range(net.zone_prob.shape[1])}
    cols = [zidx[z] for z in cnf.zones]
    relevant = np.zeros(n_p, dtype=bool)
    if cols:
        relevant = np.any(net.zone_prob[:, cols] > 0.0, axis=1)
    robots = net.m0 > 0
    # None: the corridor module's own limits
    min_shrink, min_transitions = (0.0, 0) if force else (None, None)
    # the cheap test first: without the N_R band, are there corridors enough?
    cheap = interior_places(
        n_p, src, dst, relevant | robots, min_shrink=min_shrink, min_transitions=min_transitions
    )
    if cheap is None:
        return None
    forced = end_places(n_p, src, dst, relevant, robots, robots & ~pinned)
    return interior_places(
        n_p, src, dst, forced, min_shrink=min_shrink, min_transitions=min_transitions
    )


def _structure(
    net: RMPN, key: tuple, allowed: np.ndarray, reach: np.ndarray, arcs: Contraction | None = None
) -> ModelStructure:
    n_p = net.n_places
    if arcs is None:
        kept = np.flatnonzero(allowed & reach[net.t_src])
        src, dst = net.t_src[kept], net.t_dst[kept]
    else:  # the columns are the arcs of the contracted graph
        kept, src, dst = arcs.first, arcs.src, arcs.dst
    n_s = kept.size
    # sorted distinct places by a mask: np.unique sorts or hashes 2 n_s entries (25 ms
    # at 94,000 moves), a mask is one pass
    on = np.zeros(n_p, dtype=bool)
    on[src] = True
    on[dst] = True
    touched = np.flatnonzero(on)
    row_of = np.full(n_p, -1, dtype=np.int64)
    row_of[touched] = np.arange(touched.size)
    cols = np.arange(n_s)
    Cs = (
        sp.csr_matrix((np.ones(n_s), (dst, cols)), shape=(n_p, n_s))
        - sp.csr_matrix((np.ones(n_s), (src, cols)), shape=(n_p, n_s))
    ).tocsr()
    on[:] = False
    on[dst] = True
    entered = np.flatnonzero(on)
    crow = np.full(n_p, -1, dtype=np.int64)
    crow[entered] = touched.size + np.arange(entered.size)
    rows = [row_of[dst], row_of[src], crow[dst], crow[entered]]
    ccols = [cols, cols, cols, np.full(entered.size, -1)]
    vals = [np.ones(n_s), -np.ones(n_s), np.ones(n_s), -np.ones(entered.size)]
    n_corr = 0
    if arcs is not None:
        # a corridor's interior cells are entered once per use of either of its arcs
        inner = np.flatnonzero(arcs.chain >= 0)
        n_corr = arcs.n_chains
        base = touched.size + entered.size
        rows += [base + arcs.chain[inner], base + np.arange(n_corr)]
        ccols += [inner, np.full(n_corr, -1)]
        vals += [np.ones(inner.size), -np.ones(n_corr)]
    out = ModelStructure(
        key=key,
        reach=reach,
        kept=kept,
        src=src,
        dst=dst,
        touched=touched,
        row_of=row_of,
        Cs=Cs,
        entered=entered,
        rows=np.concatenate(rows),
        cols=np.concatenate(ccols),
        vals=np.concatenate(vals),
        interior=None if arcs is None else arcs.interior,
        expand=None if arcs is None else arcs.expand,
        n_corridors=n_corr,
    )
    for arr in (*(v for v in out.__dict__.values() if isinstance(v, np.ndarray)), Cs.data):
        arr.flags.writeable = False
    if out.expand is not None:
        out.expand.data.flags.writeable = False
    return out


def build_model(
    net: RMPN,
    cnf: CNF,
    params,
    *,
    avoid_cells: Collection[Cell] = (),
    pinned_cells: Collection[Cell] = (),
    zone_names: Sequence[str] = (),
    structure: ModelStructure | None = None,
    corridors: bool | None = False,
    zones_present: Sequence[bool] | None = None,
) -> MilpModel:
    """Build the MILP for goal ``cnf`` on ``net`` (robots at ``net.m0``).

    Parameters
    ----------
    net:
        The RMPN; ``net.m0`` holds the robots.
    cnf:
        The goal in CNF (:func:`rmpp.boolean.to_cnf`); its zone letters must
        be zones of ``net``.
    params:
        A :class:`rmpp.scenario.PlannerParams`.
    avoid_cells:
        No transition may enter these cells.
    pinned_cells:
        No transition may enter or leave these cells (their tokens stay).
    zone_names:
        Names used in pre-check messages (defaults to letters).
    structure:
        The ``structure`` of an earlier model (a replan after a probability
        change); reused when its key matches, ignored otherwise.
    corridors:
        Corridor contraction (:mod:`rmpp.milp.corridors`, same optimum):
        ``False`` never, ``True`` whenever some corridor can be contracted,
        ``None`` when it shrinks the model enough to pay
        (:func:`rmpp.milp.corridors.interior_places`).  A contracted
        model's ``sigma`` columns are arcs, ``expand`` maps them to the
        RMPN's transitions.
    zones_present:
        ``(Nz,)`` whether each zone has a positive probability on some cell
        of the whole grid that gets a place; the planner passes it when
        ``net`` covers a region only, so that a zone outside the region is
        said to be out of reach, not absent (the reason of the whole-grid
        model).  ``None``: decided on ``net``'s places.

    Returns
    -------
    MilpModel
        With ``precheck`` set when the goal is infeasible for a reason found
        without solving (the arrays are still valid).
    """
    import time

    t0 = time.perf_counter()
    n_r = int(net.m0.sum())
    tau_p = math.log1p(-params.tau)
    notes: list[str] = []
    no_enter, pinned = _forbidden(net, params, avoid_cells, pinned_cells)
    st = _model_structure(net, cnf, params, no_enter, pinned, structure, corridors)
    # places a robot can end in: reachable ones and every robot's own place
    final_ok = st.reach.copy()
    final_ok[net.m0 > 0] = True
    zw = _zone_weights(net, cnf, params, zone_names)
    # robots on pinned cells cannot move: messages count them apart from the free ones
    n_pin = int(net.m0[pinned].sum())
    pre = _precheck(net, cnf, params, zw, final_ok, pinned, n_pin, zones_present)
    cols = _columns(net, cnf, params, st, zw, pre, n_r)
    rows = _Rows()
    rows.structure_rows(st, net.m0, cols.b_col)
    for z in zw.letters:
        _zone_rows(rows, z, net, params, st, zw, pre, cols, final_ok, n_r, tau_p, notes)
    _jp_rows(
        rows.add,
        cols.terms,
        zw.W,
        zw.zidx,
        pre.L,
        st.Cs,
        st.src,
        st.dst,
        net.m0,
        params.tau,
        cols.s_cols,
        cols.t_cols,
        cols.imp_cols,
    )
    _clause_rows(rows, cnf, pre, cols)
    A, row_lo, row_hi = rows.matrix(cols.n_col)
    model = MilpModel(
        c=cols.c,
        A=A,
        row_lo=row_lo,
        row_hi=row_hi,
        col_lo=cols.col_lo,
        col_hi=cols.col_hi,
        integrality=cols.integ,
        kept=st.kept,
        b_col=cols.b_col,
        x_cols=cols.x_cols,
        n_robots=n_r,
        n_pinned=n_pin,
        b_max=cols.b_max,
        lambda_b=params.lambda_b,
        congestion=params.congestion,
        s_cols=cols.s_cols,
        t_cols=cols.t_cols,
        units=pre.units,
        precheck=pre.reason,
        precheck_final=pre.final and pre.reason is not None,
        notes=notes,
        structure=st,
        start_places=np.flatnonzero(net.m0 > 0),
        imp_cols=cols.imp_cols,
        jp_terms=cols.terms,
        jp_cover_nats=cols.cover_nats,
        jp_tangent_nats=cols.tangent_nats,
        b_fixed=None if getattr(params, "b", None) is None else int(params.b),
        zone_places={z: np.flatnonzero(zw.W[:, zw.zidx[z]] < 0) for z in zw.letters},
        implicant_splits=cols.splits,
        expand=st.expand,
    )
    model.build_time_s = time.perf_counter() - t0
    return model


# The parts of build_model, in the order it calls them.


def _model_structure(net, cnf, params, no_enter, pinned, structure, corridors) -> ModelStructure:
    """The probability-independent part: ``structure`` when it still fits, else a new one."""
    key = structure_key(net, no_enter, pinned)
    allowed = _allowed(net, no_enter, pinned)
    reach = _reach(net, allowed, pinned)
    inner = None
    if corridors is not False and params.lambda_obs >= 0:  # every move must cost > 0
        inner = _corridor_interior(net, cnf, allowed, reach, pinned, force=corridors is True)
    st = structure
    if (
        st is None
        or st.key != key
        or not np.array_equal(st.reach, reach)
        or (st.interior is None) != (inner is None)
        or (inner is not None and not np.array_equal(st.interior, inner))
    ):
        arcs = None
        if inner is not None:
            kept_t = np.flatnonzero(allowed & reach[net.t_src])
            arcs = contract(net.n_places, net.t_src, net.t_dst, kept_t, inner)
        st = _structure(net, key, allowed, reach, arcs)
    return st


@dataclass
class _ZoneWeights:
    """The goal's zones and their log weights (``log(1 - P)``, floored) on the places."""

    letters: list[str]  # zones of the goal
    aux: list[str]  # the CNF's Tseitin variables
    zidx: dict[str, int]  # zone letter -> column of the net's zone probabilities
    W: np.ndarray  # (P, Nz) zone log weights
    w_obs: np.ndarray  # (P,) obstacle log weights
    names: dict[str, str]  # zone letter -> the name messages use


def _zone_weights(net, cnf, params, zone_names) -> _ZoneWeights:
    nz = net.zone_prob.shape[1]
    return _ZoneWeights(
        letters=list(cnf.zones),
        aux=list(cnf.aux),
        zidx={zone_letter(k): k for k in range(nz)},
        W=log_weights(net.zone_prob, params.weight_floor),
        w_obs=log_weights(net.obstacle_prob, params.weight_floor),
        names={
            zone_letter(k): (zone_names[k] if k < len(zone_names) else zone_letter(k))
            for k in range(nz)
        },
    )


@dataclass
class _Precheck:
    """What is known before solving: zones fixed by unit clauses, each zone's bound
    ``L_k`` (the lowest ``w_k . m`` the robots can reach), and why the goal is
    infeasible when that shows without a solve (``final``: for the whole grid)."""

    units: dict[str, bool]
    L: dict[str, float]
    reason: str | None = None
    final: bool = False


def _precheck(net, cnf, params, zw, final_ok, pinned, n_pin, zones_present) -> _Precheck:
    n_r = int(net.m0.sum())
    tau_p = math.log1p(-params.tau)
    robots_txt = _robot_count(n_r, n_pin)
    units = {v: val for v, val in cnf.unit_values().items() if not v.startswith("_")}
    pre = _Precheck(units=units, L={})
    if cnf.unsatisfiable:
        pre.reason = "the goal is unsatisfiable (it is false for every set of active zones)"
        pre.final = True
    names, zidx, W = zw.names, zw.zidx, zw.W
    need: dict[str, int] = {}
    for z in zw.letters:
        wk = W[final_ok, zidx[z]]
        pre.L[z] = float(np.sort(wk)[:n_r].sum()) if n_r else 0.0
        if units.get(z) is True and pre.reason is None:
            anywhere = (
                np.any(net.zone_prob[:, zidx[z]] > 0)
                if zones_present is None
                else bool(zones_present[zidx[z]])
            )
            if not anywhere:
                pre.reason = f"zone {names[z]} has zero probability everywhere"
                pre.final = True  # zones_present describes the whole grid
            else:
                k_need = _min_robots(wk, tau_p, n_r)
                if k_need is None:
                    pre.reason = (
                        f"zone {names[z]} cannot reach probability tau = {params.tau:g} with "
                        f"{robots_txt} in the cells they can reach"
                    )
                else:
                    need[z] = k_need
    if pre.reason is None and need:
        # zones needed active whose supports are pairwise disjoint need separate robots;
        # only the cells a robot can end on count, so that a region holding every
        # such cell gives the whole grid's answer (an overlap nobody reaches is none)
        req = sorted(need)
        supports = {z: set(np.flatnonzero((net.zone_prob[:, zidx[z]] > 0) & final_ok)) for z in req}
        disjoint = all(
            not (supports[a] & supports[b]) for i, a in enumerate(req) for b in req[i + 1 :]
        )
        total = sum(need.values())
        if disjoint and total > n_r:
            pre.reason = (
                f"goal needs {total} robots in distinct zones "
                f"({', '.join(names[z] for z in req)}), scenario has {robots_txt}: "
                + _why_robots_needed(need, names, params.tau)
            )
        elif disjoint and n_pin:
            # pinned robots stay where they are: the free ones must make up the rest
            free_need = _free_robots_needed(W, net.m0, pinned, final_ok, req, zidx, tau_p)
            if free_need > n_r - n_pin:
                where = (
                    f"zone {names[req[0]]} needs {free_need} free robot(s)"
                    if len(req) == 1
                    else f"goal needs {free_need} free robot(s) in distinct zones "
                    f"({', '.join(names[z] for z in req)})"
                )
                pre.reason = f"{where} besides the pinned ones, scenario has {robots_txt}"
    return pre


@dataclass
class _Columns:
    """The columns: ``[sigma | b | x | J_P pieces]``, their costs, bounds and integrality."""

    c: np.ndarray
    col_lo: np.ndarray
    col_hi: np.ndarray
    integ: np.ndarray
    b_col: int
    b_max: int
    n_col: int
    x_cols: dict[str, int]
    s_cols: dict[str, int]
    t_cols: dict[str, int]
    imp_cols: dict[str, int]
    terms: list
    cover_nats: float
    tangent_nats: float
    splits: list


def _columns(net, cnf, params, st, zw, pre, n_r) -> _Columns:
    n_s = st.kept.size
    units = pre.units
    if st.expand is None:
        cost_sigma = 1.0 + params.lambda_obs * (-zw.w_obs[st.dst])
    else:  # an arc costs its moves and every cell it enters
        cost_sigma = st.expand.T @ (1.0 + params.lambda_obs * (-zw.w_obs[net.t_dst]))
    b_col = n_s
    x_cols: dict[str, int] = {}
    nxt = n_s + 1
    free_x = [z for z in zw.letters if z not in units] + zw.aux
    for v in free_x:
        x_cols[v] = nxt
        nxt += 1
    # J_P columns (rmpp.milp.objective): s = a convex piece -log P (tangents),
    # t = a linear piece -w.m, and the implicant binaries (+z, -z, ~aux)
    terms = objective_terms(cnf) or []
    s_cols: dict[str, int] = {}
    t_cols: dict[str, int] = {}
    imp_cols: dict[str, int] = {}
    for term in terms:
        if term.kind == "clause":
            s_cols["|".join(term.zones)] = nxt
            nxt += 1
        elif term.kind == "negation":
            t_cols["!" + term.zones[0]] = nxt
            nxt += 1
        else:
            for z in term.zones:
                s_cols["+" + z], t_cols["-" + z] = nxt, nxt + 1
                imp_cols["+" + z], imp_cols["-" + z] = nxt + 2, nxt + 3
                nxt += 4
            for v in term.aux:
                imp_cols["~" + v] = nxt
                nxt += 1
    n_col = nxt
    cover_nats, tangent_nats = objective_bound(terms, jp_tangents(params.tau))
    splits = _implicant_splits(terms, imp_cols)

    c = np.zeros(n_col)
    c[:n_s] = cost_sigma
    for j in s_cols.values():
        c[j] = params.lambda_p
    for j in t_cols.values():
        c[j] = params.lambda_p
    col_lo = np.zeros(n_col)
    col_hi = np.full(n_col, np.inf)
    col_hi[:n_s] = max(n_r, 1)
    b_max = max(n_r, 1)
    col_lo[b_col], col_hi[b_col] = 1.0, 1.0
    for j in x_cols.values():
        col_hi[j] = 1.0
    for j in s_cols.values():
        col_lo[j] = 0.0
    for name, j in t_cols.items():  # a linear piece -w.m lies in [0, -L]
        col_lo[j], col_hi[j] = 0.0, max(-pre.L[name[1:]], 0.0)
    integ = np.zeros(n_col, dtype=np.int8)
    integ[: n_s + 1] = 1
    for j in (*x_cols.values(), *imp_cols.values()):
        integ[j] = 1
        col_hi[j] = 1.0
        c[j] = 0.0
    return _Columns(
        c=c,
        col_lo=col_lo,
        col_hi=col_hi,
        integ=integ,
        b_col=b_col,
        b_max=b_max,
        n_col=n_col,
        x_cols=x_cols,
        s_cols=s_cols,
        t_cols=t_cols,
        imp_cols=imp_cols,
        terms=terms,
        cover_nats=cover_nats,
        tangent_nats=tangent_nats,
        splits=splits,
    )


class _Rows:
    """The constraint rows, collected as COO triplets; block 0 is the marking rows."""

    def __init__(self) -> None:
        self.ri: list[np.ndarray] = []
        self.ci: list[np.ndarray] = []
        self.vv: list[np.ndarray] = []
        self.lo: list[np.ndarray] = []
        self.hi: list[np.ndarray] = []
        self.n = 0

    def structure_rows(self, st, m0, b_col: int) -> None:
        """Marking: in - out in [-m0, 1 - m0]; congestion: in - b <= 0 (structure only)."""
        self.ri.append(st.rows)
        self.ci.append(np.where(st.cols < 0, b_col, st.cols))
        self.vv.append(st.vals)
        m0t = m0[st.touched].astype(float)
        self.lo.append(-m0t)
        self.hi.append(1.0 - m0t)
        self.lo.append(np.full(st.n_congestion, -np.inf))
        self.hi.append(np.zeros(st.n_congestion))
        self.n += st.touched.size + st.n_congestion

    @property
    def marking_hi(self) -> np.ndarray:
        """Upper bounds of the marking rows (one per touched place), tightened in place."""
        return self.hi[0]

    def add(self, cidx, vals, rlo, rhi) -> None:
        cidx = np.asarray(cidx, dtype=np.int64)
        vals = np.asarray(vals, dtype=float)
        nz = vals != 0
        self.ri.append(np.full(int(nz.sum()), self.n))
        self.ci.append(cidx[nz])
        self.vv.append(vals[nz])
        self.lo.append(np.array([rlo], dtype=float))
        self.hi.append(np.array([rhi], dtype=float))
        self.n += 1

    def add_rows(self, block: sp.csr_matrix, extra_col: int, extra_val: float, rhi) -> None:
        """One row per row of ``block`` (over the model's columns), each with
        ``extra_val`` in column ``extra_col`` too, ``-inf <= row <= rhi[i]``; the same
        rows as one :meth:`add` each, in order."""
        k = block.shape[0]
        counts = np.diff(block.indptr)
        ri = np.repeat(np.arange(k), counts)
        nz = block.data != 0
        self.ri.append(self.n + np.concatenate([ri[nz], np.arange(k)]))
        self.ci.append(np.concatenate([block.indices[nz], np.full(k, extra_col)]).astype(np.int64))
        self.vv.append(np.concatenate([block.data[nz], np.full(k, float(extra_val))]))
        self.lo.append(np.full(k, -np.inf))
        self.hi.append(np.asarray(rhi, dtype=float))
        self.n += k

    def matrix(self, n_col: int):
        A = sp.csr_matrix(
            (np.concatenate(self.vv), (np.concatenate(self.ri), np.concatenate(self.ci))),
            shape=(self.n, n_col),
        )
        A.sum_duplicates()
        return A, np.concatenate(self.lo), np.concatenate(self.hi)


def _zone_rows(rows, z, net, params, st, zw, pre, cols, final_ok, n_r, tau_p, notes) -> None:
    """The activation rows of zone ``z`` (section 5 of docs/method.md, with their cuts)."""
    margin = params.activation_margin
    wk = zw.W[:, zw.zidx[z]]
    src, dst, Cs, row_of = st.src, st.dst, st.Cs, st.row_of
    tr = _touching(Cs, wk)
    a = wk[dst[tr]] - wk[src[tr]]  # w_k^T C on kept transitions
    nzc = tr[np.flatnonzero(a)]
    av = a[np.flatnonzero(a)]
    c0 = float(wk @ net.m0)
    # Coefficient tightening for the "active" row: with m binary,
    # sum w_i m_i <= tau_P holds iff sum max(w_i, tau_P) m_i <= tau_P (one cell
    # at or below tau_P is enough on its own), and the clipped row is a much
    # tighter LP relaxation: no fractional robot can reach the threshold.
    wc = np.maximum(wk, tau_p)
    ac = wc[dst[tr]] - wc[src[tr]]
    nzcc = tr[np.flatnonzero(ac)]
    acv = ac[np.flatnonzero(ac)]
    c0c = float(wc @ net.m0)
    # Cells that alone make the zone active (w_i <= tau_P + margin) must be empty
    # at the end when the zone is inactive: m_i <= x_k.  Implied for binary m by
    # the inactive row, but the LP would otherwise let a fraction of a robot stay.
    strong = np.flatnonzero((wk < tau_p + margin) & final_ok)
    # Clique cuts of the same kind: any k cells with w_i < (tau_P + margin) / k
    # together make the zone active, so an inactive zone has at most k - 1 robots
    # on them.  The LP otherwise spreads fractions of robots over such cells.
    cliques = []
    ks = np.arange(2, 7)
    masks = (wk[:, None] < (tau_p + margin) / ks[None, :]) & final_ok[:, None]  # (P, 5)
    sizes = masks.sum(axis=0)
    if np.any(sizes >= ks):
        # the sum of C's rows over each mask, on the moves touching some mask (a move's
        # column of C is +1 at its head and -1 at its tail, as for ``a`` above)
        near = masks.any(axis=1)
        touch = np.flatnonzero(near[dst] | near[src])
        rows_k = masks[dst[touch]].astype(float) - masks[src[touch]].astype(float)
        m0_k = net.m0.astype(float) @ masks
        for i, k_cells in enumerate(ks):
            if sizes[i] >= k_cells:
                nz = np.flatnonzero(rows_k[:, i])
                cliques.append(
                    (int(k_cells), int(sizes[i]), touch[nz], rows_k[nz, i], float(m0_k[i]))
                )
    u = pre.units.get(z)
    if u is True:
        rows.add(nzcc, acv, -np.inf, tau_p - c0c)
    elif u is False:
        rows.add(nzc, av, tau_p + margin - c0, np.inf)
        for k, _, cidx, cval, m0s in cliques:
            rows.add(cidx, cval, -np.inf, (k - 1) - m0s)
        hi = rows.marking_hi
        for p in strong:
            if row_of[p] >= 0:
                hi[row_of[p]] = min(hi[row_of[p]], -float(net.m0[p]))
            elif net.m0[p] > 0 and pre.reason is None:
                pre.reason = (
                    f"zone {zw.names[z]} must be inactive but a robot that cannot move "
                    f"stands on cell {net.cell(p)} (probability "
                    f"{net.zone_prob[p, zw.zidx[z]]:.3g} >= tau)"
                )
    else:
        xj = cols.x_cols[z]
        held = strong[(row_of[strong] >= 0) | (net.m0[strong] > 0)]
        rows.add_rows(Cs[held], xj, -1.0, -net.m0[held].astype(float))
        for k, size, cidx, cval, m0s in cliques:
            slack = min(size, n_r) - (k - 1)  # no restriction when x = 1
            rows.add(np.append(cidx, xj), np.append(cval, -slack), -np.inf, (k - 1) - m0s)
        m0_big = tau_p + margin - pre.L[z]
        # x = 1 => w.m <= tau_P ; big-M = -tau_P since w.m <= 0
        rows.add(np.append(nzcc, xj), np.append(acv, -tau_p), -np.inf, -c0c)
        if m0_big > 0:
            rows.add(np.append(nzc, xj), np.append(av, m0_big), tau_p + margin - c0, np.inf)
        else:  # the zone can never be active with these robots
            cols.col_hi[xj] = 0.0
            notes.append(f"zone {zw.names[z]} cannot become active; fixed inactive")
            rows.add(nzc, av, tau_p + margin - c0, np.inf)


def _clause_rows(rows, cnf, pre, cols) -> None:
    """CNF clauses: sum_pos x + sum_neg (1 - x) >= 1 (fixed literals folded in)."""
    for clause in cnf.clauses:
        cidx, vals, rhs, sat = [], [], 1.0, False
        for v, pos in clause:
            if v in pre.units:  # zone fixed by a unit clause: its own rows enforce it
                if pre.units[v] == pos:
                    sat = True
                continue
            cidx.append(cols.x_cols[v])
            vals.append(1.0 if pos else -1.0)
            if not pos:
                rhs -= 1.0
        if sat:
            continue
        if not cidx:
            if pre.reason is None:  # the units alone falsify a clause: so on any region
                pre.reason, pre.final = "the goal is unsatisfiable", True
            continue
        rows.add(cidx, vals, rhs, np.inf)
