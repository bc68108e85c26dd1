"""Graph Laplacians and neighbour queries of both API generations.

v1 names: ``cycle_GL``, ``lineGL``, ``completeGL``, ``random_connectedGL``,
``randomGL``, ``topological_neighbors``, ``delta_disk_neighbors``.
v2 names: ``completeGL``, ``cycleGL`` (renamed), ``lineGL``, ``random_connectedGL``,
``randomGL``, ``delta_disk_neighbors``, ``topological_neighbors``.

Where v1 and v2 share a name with different checks (``lineGL``: v2 requires
n >= 2), the generation of :func:`rps_compat.api.generation` applies. Random
graphs draw from :func:`rps_compat.api.rng`.

Differences from the originals:

- v1 ``topological_neighbors`` set ``L[agent, agent] = 0`` in the caller's
  matrix; here it never mutates ``L`` (as in v2).
- v1 accepted ``agent == N`` in the neighbour queries and then failed with an
  IndexError; both generations here assert ``0 <= agent < N``.
"""

from __future__ import annotations

import numpy as np

from rps_compat import _star
from rps_compat.api import generation, rng


def _is_int(x: object) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool)


def cycle_GL(N: int) -> np.ndarray:
    """v1 ring Laplacian (N x N): 2 on the diagonal, -1 to both ring neighbours.

    Keeps v1's degenerate small cases: N = 1 gives [[-1]], N = 2 gives
    [[2, -1], [-1, 2]].
    """
    assert _is_int(N) and N > 0, (
        f"In the function cycle_GL, the number of nodes (N) must be a positive integer. "
        f"Received {N!r}."
    )
    L = 2 * np.eye(N) - np.diag(np.ones(N - 1), 1) - np.diag(np.ones(N - 1), -1)
    L[0, N - 1] = -1
    L[N - 1, 0] = -1
    return L


def cycleGL(n: int) -> np.ndarray:
    """v2 ring Laplacian, n >= 3."""
    assert _is_int(n) and n >= 3, "n must be an integer >= 3."
    return cycle_GL(int(n))


def lineGL(n: int) -> np.ndarray:
    """Path Laplacian (n x n); endpoint degrees 1. v2 requires n >= 2, v1 n >= 1."""
    minimum = 1 if generation() == "v1" else 2
    assert _is_int(n) and n >= minimum, f"n must be an integer >= {minimum}."
    L = 2 * np.eye(n) - np.diag(np.ones(n - 1), 1) - np.diag(np.ones(n - 1), -1)
    L[0, 0] = 1
    L[n - 1, n - 1] = 1
    return L


def completeGL(n: int) -> np.ndarray:
    """Complete-graph Laplacian n I - 1 1ᵀ, n > 0."""
    assert _is_int(n) and n > 0, "n must be an integer > 0."
    return n * np.eye(n) - np.ones((n, n))


def _laplacian(v: int, edges: np.ndarray) -> np.ndarray:
    A = np.zeros((v, v))
    if len(edges):
        A[edges[:, 0], edges[:, 1]] = 1
        A[edges[:, 1], edges[:, 0]] = 1
    return np.diag(A.sum(axis=1)) - A


def random_connectedGL(v: int, e: int) -> np.ndarray:
    """Laplacian of a random connected graph: a random tree plus up to ``e`` extra edges.

    Node i (1..v-1) links to a uniform node in [0, i); then min(e, #non-edges)
    further edges are drawn without replacement from the remaining pairs.
    """
    assert _is_int(v) and v > 0, "v must be an integer > 0."
    assert _is_int(e) and e >= 0, "e must be an integer >= 0."
    g = rng()
    tree = [(int(g.integers(0, i)), i) for i in range(1, v)]
    A = np.zeros((v, v), dtype=bool)
    for a, b in tree:
        A[a, b] = A[b, a] = True
    iu, ju = np.triu_indices(v, k=1)
    free = np.flatnonzero(~A[iu, ju])
    extra = g.permutation(free)[: min(e, free.size)]
    edges = np.array(tree + list(zip(iu[extra].tolist(), ju[extra].tolist())), dtype=int)
    return _laplacian(v, edges.reshape(-1, 2))


def randomGL(v: int, e: int) -> np.ndarray:
    """Laplacian of min(e, v(v-1)/2) random distinct edges (may be disconnected)."""
    assert _is_int(v) and v > 0, "v must be an integer > 0."
    assert _is_int(e) and e >= 0, "e must be an integer >= 0."
    iu, ju = np.triu_indices(v, k=1)
    pick = rng().permutation(iu.size)[: min(e, iu.size)]
    return _laplacian(v, np.column_stack((iu[pick], ju[pick])).astype(int))


def topological_neighbors(L: np.ndarray, agent: int) -> np.ndarray:
    """Indices j != agent with L[agent, j] != 0 (L is not modified)."""
    assert isinstance(L, np.ndarray), "L must be a numpy ndarray."
    n = L.shape[0]
    assert _is_int(agent) and 0 <= agent < n, (
        f"agent must be an integer in [0, {n}). Got {agent!r}."
    )
    row = L[agent].copy()
    row[agent] = 0
    return np.flatnonzero(row)


def delta_disk_neighbors(poses: np.ndarray, agent: int, delta: float) -> np.ndarray:
    """Indices of the other agents whose xy-distance to ``agent`` is <= ``delta`` (m)."""
    assert isinstance(poses, np.ndarray) and poses.ndim == 2 and poses.shape[0] >= 2, (
        "poses must be a numpy ndarray with at least 2 rows (x, y)."
    )
    n = poses.shape[1]
    assert _is_int(agent) and 0 <= agent < n, (
        f"agent must be an integer in [0, {n}). Got {agent!r}."
    )
    assert isinstance(delta, (int, float)) and delta >= 0, f"delta must be >= 0. Got {delta!r}."
    d = np.linalg.norm(poses[:2] - poses[:2, [agent]], axis=0)
    close = d <= delta
    close[agent] = False
    return np.flatnonzero(close)


def __getattr__(name: str):
    # ``__all__`` (what a star import gives) depends on the importing script's
    # generation, and the official module's own imports resolve lazily: see _star.
    return _star.module_getattr(__name__, name)
