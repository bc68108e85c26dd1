"""A smaller region's LP basis, carried over to the larger region's model.

When the planner's first move budget proves too small, it builds the model
again over a larger region (:func:`rmpp.planner._solve_in_region`), and the
first thing that model's solve does is its LP relaxation, from scratch: on
rnd-192 with 100 robots 2,363 simplex iterations (0.30 s) for a budget only
two moves larger.  The larger model holds the smaller one: the same non-move
columns and, for goals such as a conjunction of zones, the same aggregate
rows (zones, ``J_P``, clauses; with negated zones or disjunctions their
number may change with the region, and then nothing is carried), the moves between the
smaller region's cells, and the marking and congestion rows of its places;
what it adds are moves touching the new cells and their places' rows.  So
the smaller LP's optimal basis, with every new column nonbasic at 0 and
every new row basic, is a basis of the larger LP, and it is primal feasible
there (a new row reads only new columns, which are 0).  The primal simplex
from it only has to price the new columns in: 341 iterations (0.03 s) in
that example.  When the smaller LP was solved by column generation, its
last restricted basis, read on the whole smaller model
(:func:`rmpp.milp.colgen.colgen_lp`'s ``basis_out``), is carried the same
way: primal feasible, though not always optimal there.

Why the answer does not change (the argument relied on)
-------------------------------------------------------
A starting basis only decides where the simplex starts.  Whatever basis it
is given (and HiGHS repairs one that is singular), the simplex ends at an
optimal basis of the same LP: the objective is the LP's optimum and the
reduced costs are those of an optimal basis, dual feasible, which is all
:func:`rmpp.milp.solve._raw` reads from them (its reduced-cost fixing and
the incumbent proof hold for any dual-feasible reduced costs).  Rows and
columns are matched by what they stand for (a move by its two cells, a
place's row by its cell, the rest by their position, which the model's
build fixes for one goal and parameters); a wrong match would only make a
worse start, and a basis with the wrong number of basic entries is not
used at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rmpp.milp.model import MilpModel
from rmpp.petri import RMPN

__all__ = ["BASIC", "NONBASIC_LOWER", "LpBasis", "carry_basis", "model_keys"]

#: HiGHS's basis statuses (``highspy.HighsBasisStatus``), as small integers.
NONBASIC_LOWER = 0
BASIC = 1


@dataclass(frozen=True)
class ModelKeys:
    """What each column and row of a model stands for, comparable across regions.

    ``cols``: a move ``src cell * N + dst cell`` (``N`` cells in the grid),
    the other columns ``-1, -2, ...`` in order; ``rows``: a marking row its
    place's cell, a congestion row ``N +`` its cell, the other rows ``2 N +``
    their position among them.
    """

    cols: np.ndarray
    rows: np.ndarray
    n_cells: int

    @property
    def n_other_rows(self) -> int:
        return int(np.count_nonzero(self.rows >= 2 * self.n_cells))

    @property
    def n_other_cols(self) -> int:
        return int(np.count_nonzero(self.cols < 0))


@dataclass(frozen=True)
class LpBasis:
    """An LP basis (HiGHS statuses per column and row) with the keys of its model."""

    keys: ModelKeys
    col_status: np.ndarray
    row_status: np.ndarray


def model_keys(net: RMPN, model: MilpModel) -> ModelKeys | None:
    """The keys of ``model``'s columns and rows; ``None`` for a contracted model."""
    st = model.structure
    if st is None or model.expand is not None or st.n_corridors:
        return None
    n = net.width * net.height
    cells = net.place_cells.astype(np.int64)
    n_s = st.kept.size
    cols = np.concatenate([cells[st.src] * n + cells[st.dst], -1 - np.arange(model.n_cols - n_s)])
    n_other = model.n_rows - st.touched.size - st.n_congestion
    rows = np.concatenate([cells[st.touched], n + cells[st.entered], 2 * n + np.arange(n_other)])
    return ModelKeys(cols=cols, rows=rows, n_cells=n)


def _carried(keys_from: np.ndarray, status: np.ndarray, keys_to: np.ndarray, new: int):
    """``status`` (over ``keys_from``) read at ``keys_to``; ``new`` where a key is new."""
    order = np.argsort(keys_from, kind="stable")
    ranked = keys_from[order]
    pos = np.minimum(np.searchsorted(ranked, keys_to), ranked.size - 1)
    hit = ranked[pos] == keys_to
    out = np.full(keys_to.size, new, dtype=np.int8)
    out[hit] = status[order[pos[hit]]]
    return out


def carry_basis(basis: LpBasis, keys: ModelKeys) -> tuple[np.ndarray, np.ndarray] | None:
    """``basis`` read on the model with ``keys``: ``(col_status, row_status)``.

    New columns start nonbasic at their lower bound, new rows basic.
    ``None`` when the other columns or rows do not match in number (another
    goal or parameters, or rows whose number depends on the region: a
    negated zone's, a disjunction's), or the result has not one basic entry
    per row.
    """
    old = basis.keys
    if old.n_cells != keys.n_cells:
        return None
    if (old.n_other_cols, old.n_other_rows) != (keys.n_other_cols, keys.n_other_rows):
        return None
    cols = _carried(old.cols, basis.col_status, keys.cols, NONBASIC_LOWER)
    rows = _carried(old.rows, basis.row_status, keys.rows, BASIC)
    if np.count_nonzero(cols == BASIC) + np.count_nonzero(rows == BASIC) != rows.size:
        return None
    return cols, rows
