"""The RMPN data type: structure, incidence matrices, state equation."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from rmpp.environment import Environment
from rmpp.movingai import read_map
from rmpp.petri import build_rmpn

sys.path.insert(0, str(Path(__file__).parent))
from benchmark_maps import map_path  # noqa: E402


def _env(obst):
    obst = np.asarray(obst, dtype=float)
    h, w = obst.shape
    return Environment(w, h, np.zeros((h, w, 1)), obst)


def test_structure_small_grid():
    # y = 0 row: free, certain obstacle, uncertain obstacle
    env = _env([[0.0, 1.0, 0.4], [0.0, 0.0, 0.0]])
    net = build_rmpn(env, [(0, 0)])
    assert net.n_places == 5  # the certain obstacle has no place
    with pytest.raises(KeyError):
        net.place((1, 0))
    edges = {(net.cell(s), net.cell(d)) for s, d in zip(net.t_src, net.t_dst)}
    for a, b in edges:
        assert abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1  # 4-adjacent
        assert (b, a) in edges  # both directions
    assert ((0, 0), (1, 0)) not in edges
    assert ((2, 1), (2, 0)) in edges  # uncertain obstacles keep their transitions
    assert net.n_transitions == 2 * 4  # 4 adjacent free pairs
    pre, post, C = net.pre.toarray(), net.post.toarray(), net.incidence.toarray()
    assert np.array_equal(C, post - pre)
    assert np.all(pre.sum(axis=0) == 1) and np.all(post.sum(axis=0) == 1)
    assert net.m0.tolist() == [1, 0, 0, 0, 0]


def test_state_equation_matches_firing():
    env = _env(np.zeros((3, 3)))
    net = build_rmpn(env, [(0, 0), (2, 2)])
    rng = np.random.default_rng(0)
    sigma = rng.integers(0, 3, net.n_transitions)
    m = net.fire(sigma)
    assert np.array_equal(m, net.m0 + net.incidence @ sigma)
    assert m.sum() == 2


def test_keep_cells_and_start_on_new_obstacle():
    env = _env([[1.0, 0.0], [0.0, 1.0]])
    net = build_rmpn(env, [(0, 0)], keep_cells=[(1, 1)])
    assert net.n_places == 4 and net.m0[net.place((0, 0))] == 1


def test_labels_from_zone_probabilities():
    zp = np.zeros((2, 2, 2))
    zp[1, 0, 1] = 0.7
    env = Environment(2, 2, zp, np.zeros((2, 2)))
    net = build_rmpn(env)
    assert net.zone_prob[net.place((0, 1))].tolist() == [0.0, 0.7]


@pytest.mark.parametrize(
    "name, places, trans",
    [("room-32-32-4", 682, 1928), ("random-32-32-20", 819, 2540), ("den312d", 2445, 8782)],
)
def test_benchmark_counts(name, places, trans):
    blocked = read_map(map_path(name))
    net = build_rmpn(_env(blocked.astype(float)))
    assert (net.n_places, net.n_transitions) == (places, trans)


def test_a_missing_benchmark_map_skips_and_says_where_it_looked(tmp_path, monkeypatch):
    monkeypatch.setenv("RMPP_MAPS", str(tmp_path))  # a folder without the maps
    with pytest.raises(pytest.skip.Exception, match=f"RMPP_MAPS={tmp_path}"):
        map_path("room-32-32-4")
    monkeypatch.delenv("RMPP_MAPS")
    assert map_path("room-32-32-4").is_file()  # the copy shipped in tests/data/maps
