"""The place graph of a model's move columns: cheapest cost and column per ordered pair.

Column generation (:mod:`rmpp.milp.colgen`) and the final-marking proof
(:mod:`rmpp.milp.final_marking`) search shortest paths over the moves and
then need the column behind each step of a path.  A contracted model may
have parallel arcs between two places (two corridors); the cheapest one
stands for the pair.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from rmpp.milp.model import MilpModel

__all__ = ["MoveGraph", "move_graph"]


@dataclass(frozen=True)
class MoveGraph:
    """``costs``: places x places CSR of the cheapest move's cost (explicit zeros are moves)."""

    costs: sp.csr_matrix
    _keys: np.ndarray  # sorted src * n_places + dst of each pair
    _cols: np.ndarray  # the cheapest column of each pair, in key order

    def columns(self, tails: np.ndarray, heads: np.ndarray) -> np.ndarray:
        """The cheapest move column from each ``tails[i]`` to ``heads[i]`` (pairs that exist)."""
        n_p = self.costs.shape[0]
        k = np.asarray(tails, dtype=np.int64) * n_p + np.asarray(heads, dtype=np.int64)
        pos = np.searchsorted(self._keys, k)
        if np.any(pos >= self._keys.size) or np.any(
            self._keys[np.minimum(pos, self._keys.size - 1)] != k
        ):
            raise KeyError("a step that is not a move of the model")
        return self._cols[pos]


def move_graph(model: MilpModel) -> MoveGraph:
    """The :class:`MoveGraph` of ``model``'s move columns (needs ``model.structure``)."""
    st = model.structure
    assert st is not None
    n_s, n_p = st.kept.size, st.reach.size
    c = model.c[:n_s]
    order = np.lexsort((c, st.dst, st.src))
    s_o, d_o = st.src[order], st.dst[order]
    first = np.ones(n_s, dtype=bool)
    first[1:] = (s_o[1:] != s_o[:-1]) | (d_o[1:] != d_o[:-1])
    o = order[first]
    costs = sp.csr_matrix((c[o], (st.src[o], st.dst[o])), shape=(n_p, n_p))
    keys = st.src[o].astype(np.int64) * n_p + st.dst[o]  # already sorted (lexsort above)
    return MoveGraph(costs=costs, _keys=keys, _cols=o)
