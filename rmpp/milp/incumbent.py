"""A smaller model's optimal plan proved optimal for a larger model by its LP alone.

The planner (:func:`rmpp.planner._solve_in_region`) solves a move-budget region
``R1``; when the plan's cost ``C`` allows more moves than the budget, it builds
the larger region ``R2`` (holding every plan that costs at most ``C``) and solves
again.  Most often the second MILP returns the same plan.  This module lets the
second round stop after its LP relaxation when that relaxation already shows
that no plan of ``R2`` beats ``C``.

Why that is exact (the argument relied on)
------------------------------------------
Let ``z_LP`` be the optimum of ``R2``'s LP relaxation and ``d`` the path reduced
costs of its moves (:func:`rmpp.milp.solve._path_reduced_costs`): LP duality
gives ``c.z - z_LP >= d_j`` for every optimal solution ``z`` that fires a
column ``j`` the LP leaves at 0 (a "fixable" column; optimal, so that every
move it fires lies on a robot's path, as the path bound needs).  Suppose some
plan of ``R2`` costs less than ``C``; then so does an optimal one, ``z``, and it
fires only columns that are not fixable or have ``d_j < C - z_LP``: the set
``K`` of :func:`incumbent_proved`.  When every move
column of ``K`` lies inside ``R1`` (each of its RMPN transitions goes between
cells of ``R1``: :func:`columns_inside`), ``z`` moves only inside ``R1`` and is a
plan of ``R1``'s model of the same cost: both models price a plan as the whole
grid's model does (the premise of the move-budget rounds: zones present
anywhere on the grid, the same ``J_P`` pieces; non-move columns mean the same
in both).  ``R1``'s optimum is ``C`` (its MILP was solved to optimality), so no
such ``z`` exists: ``R2``'s optimum is at least ``C``, and ``R1``'s plan, which
is a plan of ``R2`` (``R1`` lies inside ``R2``), is optimal for ``R2``, hence for
the whole grid.  Ties and rounding go the safe way: ``K`` keeps every column
with ``d_j <= C - z_LP`` plus a tolerance, and the MILP tolerance of ``R1``'s
solve (``mip_gap``) is the one the answer carries.

When the test fails (some column of ``K`` leaves ``R1``), the same argument
still narrows the search: an optimal plan ``z`` of ``R2`` cheaper than ``C`` fires
only columns of ``K``, and at least one of them outside ``R1`` (otherwise it is a
plan of ``R1`` cheaper than ``R1``'s optimum).  So ``R2``'s MILP restricted to
``K``, with the row "the columns of ``K`` outside ``R1`` fire at least once" and
the row ``c . z <= C``, has ``z`` among its solutions, and each of its
solutions is a plan of ``R2``.  Its optimum, when below ``C``, is then ``R2``'s
optimum (a cheaper plan of ``R2`` would be a cheaper solution of it); when it is
infeasible or costs ``C`` (a tie), ``R1``'s plan is optimal for ``R2``
(:func:`improving_columns`; :func:`rmpp.milp.solve._raw` solves that MILP).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rmpp.milp.model import MilpModel
from rmpp.petri import RMPN

__all__ = ["Incumbent", "columns_inside", "improving_columns", "incumbent_proved"]


@dataclass(frozen=True)
class Incumbent:
    """An optimal plan of a smaller region, offered to the larger region's solve.

    Attributes
    ----------
    objective:
        Its cost ``C`` (the smaller model's proven optimum, with ``lambda_b * b``).
    b:
        Its congestion bound; only the solve at this ``b`` may use it.
    inside:
        ``(n_cols,)`` bool over the larger model's columns: True where the
        column is a move between cells of the smaller region, or not a move.
    lp_start:
        The smaller model's optimal LP basis read on the larger model
        (:func:`rmpp.milp.warm_start.carry_basis`), where its LP starts;
        ``None``: a cold start.
    """

    objective: float
    b: int
    inside: np.ndarray
    lp_start: tuple[np.ndarray, np.ndarray] | None = None


def columns_inside(net: RMPN, model: MilpModel, cells: np.ndarray) -> np.ndarray:
    """Columns of ``model`` (built over ``net``) that stay inside ``cells``.

    Parameters
    ----------
    net:
        The RMPN ``model`` was built over.
    model:
        The planning model.
    cells:
        ``(W * H,)`` bool mask of flat cell indices ``y * W + x``: the smaller region.

    Returns
    -------
    numpy.ndarray
        ``(n_cols,)`` bool: a move column is True when every RMPN transition
        it fires (an arc of a contracted model fires several) goes between
        cells of ``cells``; every other column is True.
    """
    t_ok = cells[net.place_cells[net.t_src]] & cells[net.place_cells[net.t_dst]]
    n_s = model.kept.size
    out = np.ones(model.n_cols, dtype=bool)
    if model.expand is None:
        out[:n_s] = t_ok[model.kept]
    else:  # an arc is inside when none of its transitions is outside
        outside = np.asarray(model.expand.T @ (~t_ok).astype(float)).ravel()
        out[:n_s] = outside == 0
    return out


def incumbent_proved(
    fixable: np.ndarray, dj: np.ndarray, z_lp: float, incumbent: Incumbent
) -> bool:
    """True when no solution of the model costs less than ``incumbent.objective``.

    Parameters
    ----------
    fixable:
        ``(n_cols,)`` bool: integer columns at their lower bound 0 in the LP optimum.
    dj:
        ``(n_cols,)`` path reduced costs (cost units) of the LP optimum.
    z_lp:
        The LP optimum (cost units).
    incumbent:
        The smaller region's optimal plan (its ``inside`` mask over this model).

    Returns
    -------
    bool
        The test of the module docstring: every column a cheaper plan could
        fire lies inside the smaller region.
    """
    _, outside = improving_columns(fixable, dj, z_lp, incumbent)
    return not outside.any()


def improving_columns(
    fixable: np.ndarray, dj: np.ndarray, z_lp: float, incumbent: Incumbent
) -> tuple[np.ndarray, np.ndarray]:
    """``(K, outside)``: the columns an optimal plan cheaper than the incumbent may fire
    (the set ``K`` of the module docstring), and those of them that leave the smaller
    region.  Such a plan fires at least one column of ``outside`` (firing none, it is a
    plan of the smaller region cheaper than that region's optimum): the MILP over ``K``
    with that row is the larger model's whole search for a cheaper plan
    (:func:`rmpp.milp.solve._raw`)."""
    C = incumbent.objective
    tol = 1e-7 * max(1.0, abs(C))
    can_fire = ~(fixable & (dj > C - z_lp + tol))
    return can_fire, can_fire & ~incumbent.inside
