"""misc helpers and graph Laplacians of both generations."""

from __future__ import annotations

import re

import networkx as nx
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import rps_compat
import rps_compat.robotarium as robotarium
from rps_compat import api
from rps_compat.utilities import graph as g
from rps_compat.utilities import misc as m


@pytest.fixture(autouse=True)
def _reset():
    yield
    api.set_generation(None)


def pairwise_min(p):
    d = np.linalg.norm(p[:2, :, None] - p[:2, None, :], axis=0)
    return d[np.triu_indices(p.shape[1], 1)].min()


# --------------------------------------------------------------------------- misc v1


@given(st.integers(1, 20), st.integers(0, 10_000))
def test_generate_initial_conditions_spacing_and_box(n, seed):
    rps_compat.seed(seed)
    p = m.generate_initial_conditions(n, spacing=0.3, width=3, height=1.8)
    assert p.shape == (3, n)
    assert np.all(np.abs(p[0]) <= 1.5) and np.all(np.abs(p[1]) <= 0.9)
    assert np.all(np.abs(p[2]) <= np.pi)
    if n > 1:
        assert pairwise_min(p) >= 0.3


def test_generate_initial_conditions_failures():
    with pytest.raises(ValueError, match="Cannot fit"):
        m.generate_initial_conditions(100, spacing=0.3, width=3, height=1.8)
    with pytest.raises(AssertionError, match="must be positive"):
        m.generate_initial_conditions(0)
    with pytest.raises(AssertionError, match="integer"):
        m.generate_initial_conditions(2.0)
    # 60 robots fit in principle (floor(3 * 1.8 / 0.3^2) = 60) but 200 draws cannot place them
    rps_compat.seed(0)
    with pytest.raises(RuntimeError, match="Could not generate"):
        m.generate_initial_conditions(60)


def test_at_pose_returns_nonzero_tuple():
    s = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 3.1]])
    goal = np.array([[0.01, 1.2, 0.0], [0.0, 0.0, 0.0], [0.1, 0.0, -3.1]])
    out = m.at_pose(s, goal)
    assert isinstance(out, tuple) and out[0].tolist() == [0, 2]  # 3.1 vs -3.1 wraps
    assert np.size(m.at_pose(s, goal, rotation_error=100)) == 2
    with pytest.raises(AssertionError, match="same number of columns"):
        m.at_pose(s, goal[:, :2])


def test_at_position_works():
    s = np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
    out = m.at_position(s, np.array([[0.01, 1.5], [0.0, 0.0]]))
    assert isinstance(out, tuple) and out[0].tolist() == [0]
    with pytest.raises(AssertionError, match="2xN"):
        m.at_position(s, s)


def test_v1_marker_and_font_sizes():
    r = robotarium.Robotarium(1, False, False, np.zeros((3, 1)))
    x_px = r.axes.transData.transform((3.2, 2.0))[0]
    assert m.determine_marker_size(r, 0.2) == pytest.approx((x_px * 0.2 / 3.2) ** 2)
    h_px = r.axes.get_window_extent().height
    assert m.determine_font_size(r, 0.1) == pytest.approx(h_px / 3.2 * 0.1)


def test_v2_font_size_needs_a_figure():
    r = robotarium.Robotarium(
        number_of_robots=1,
        skip_initialization=True,
        show_figure=True,
        initial_conditions=np.zeros((3, 1)),
        sim_in_real_time=False,
    )
    assert m.determine_font_size(r, 0.1) == pytest.approx(5.25 * r._fig.dpi * 0.1 / 2.0)
    r = robotarium.Robotarium(
        number_of_robots=1,
        skip_initialization=True,
        initial_conditions=np.zeros((3, 1)),
        sim_in_real_time=False,
    )
    with pytest.raises(AttributeError):
        m.determine_font_size(r, 0.1)


# --------------------------------------------------------------------------- misc v2


def test_generate_initial_poses_are_charger_slots():
    rps_compat.seed(3)
    p = m.generate_initial_poses(22, width=3.09, height=1.89)
    xs = np.round(np.linspace(-1.545, 1.545, 11), 9)
    assert sorted(np.round(p[0], 9).tolist()) == sorted(np.concatenate((xs, xs)).tolist())
    bottom = p[1] < 0
    assert np.allclose(p[1, bottom], -0.945) and np.allclose(p[2, bottom], np.pi / 2)
    assert np.allclose(p[1, ~bottom], 0.945) and np.allclose(p[2, ~bottom], -np.pi / 2)
    assert bottom.sum() == 11
    with pytest.raises(ValueError, match="Sample larger than population"):
        m.generate_initial_poses(23)


def _server_slots(width, height):
    """The server's charger list (robotarium_api.md B2), written out independently."""
    out = []
    for k in range(11):
        x = -width / 2 + k * width / 10
        out.append((x, -height / 2, np.pi / 2))
        out.append((x, height / 2, -np.pi / 2))
    return out


@given(st.integers(0, 22), st.integers(0, 2**32 - 1))
def test_charger_slots_are_python_random_sample(n, k):
    """The slots are ``random.sample`` of the server's list on Python's global state:
    the same ``random`` state gives the server's draw; numpy's state does not matter."""
    import random

    random.seed(k)
    np.random.seed(k % 1000)
    p = m.generate_initial_poses(n, width=3.09, height=1.89)
    expected = random.Random(k).sample(_server_slots(3.09, 1.89), n)
    assert p.shape == (3, n)
    np.testing.assert_allclose(p.T.reshape(n, 3), np.array(expected).reshape(n, 3), atol=1e-12)
    # reseeding numpy (global or rps_compat's generator) leaves the draw alone
    random.seed(k)
    api.rng().random(7)
    np.random.seed(12345)
    np.testing.assert_array_equal(m.generate_initial_poses(n, width=3.09, height=1.89), p)


def test_rps_compat_seed_and_env_fix_the_charger_slots(monkeypatch):
    import random

    rps_compat.seed(31)
    a = m.generate_initial_poses(10, width=3.09, height=1.89)
    random.seed(999)  # the script's own use of random in between
    rps_compat.seed(31)
    np.testing.assert_array_equal(m.generate_initial_poses(10, width=3.09, height=1.89), a)
    expected = random.Random(31).sample(_server_slots(3.09, 1.89), 10)
    np.testing.assert_allclose(a.T, np.array(expected), atol=1e-12)
    # RPS_COMPAT_SEED seeds the random state on the first draw of either stream
    monkeypatch.setenv("RPS_COMPAT_SEED", "31")
    monkeypatch.setattr(api, "_rng", None)
    random.seed(5)
    np.testing.assert_array_equal(m.generate_initial_poses(10, width=3.09, height=1.89), a)
    monkeypatch.setattr(api, "_rng", None)
    random.seed(5)
    api.rng()  # first use through the numpy stream: the random state is seeded too
    np.testing.assert_array_equal(m.generate_initial_poses(10, width=3.09, height=1.89), a)


@given(st.integers(1, 12), st.integers(0, 10_000))
def test_generate_random_poses(n, seed):
    rps_compat.seed(seed)
    p = m.generate_random_poses(n, spacing=0.5, width=2.75, height=1.75)
    assert p.shape == (3, n)
    assert np.all(np.abs(p[0]) <= 1.375) and np.all(np.abs(p[1]) <= 0.875)
    assert np.all((p[2] >= -np.pi) & (p[2] < np.pi))
    if n > 1:
        assert pairwise_min(p) >= 0.5
    q = m.generate_random_positions(n)
    assert q.shape == (2, n)


def test_generate_random_poses_limits():
    with pytest.raises(AssertionError, match="Cannot fit"):
        m.generate_random_poses(20, spacing=0.5, width=2.75, height=1.75)
    with pytest.raises(AssertionError, match="positive integer"):
        m.generate_random_poses(0)


def test_create_at_pose_and_position():
    s = np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
    goal = np.array([[0.04, 1.0], [0.0, 0.0], [0.0, 0.3]])
    done, mask = m.create_at_pose()(s, goal)
    assert done is False and mask.tolist() == [True, False]
    done, mask = m.create_at_pose(rotation_error=0.5)(s, goal)
    assert done is True
    done, mask = m.create_at_position(0.05)(s[:2], goal[:2])
    assert done is True and mask.dtype == bool
    with pytest.raises(AssertionError, match="3xN"):
        m.create_at_pose()(s[:2], goal)


def test_rotation_matrix_and_filename():
    R = m.rotation_matrix(np.array([0.0, np.pi / 2]))
    assert R.shape == (3, 3, 2)
    assert R[:, :, 1] @ np.array([1.0, 0.0, 1.0]) == pytest.approx([0.0, 1.0, 1.0])
    assert m.rotation_matrix(0.3).shape == (3, 3, 1)
    assert re.fullmatch(r"run_\d{4}_\d\d_\d\d_\d\d_\d\d_\d\d\.npy", m.unique_filename("run"))


# --------------------------------------------------------------------------- graph


def laplacian_of(G, n):
    return nx.laplacian_matrix(G, nodelist=range(n)).toarray()


@pytest.mark.parametrize("n", [3, 4, 7])
def test_laplacians_against_networkx(n):
    assert np.array_equal(g.cycle_GL(n), laplacian_of(nx.cycle_graph(n), n))
    assert np.array_equal(g.cycleGL(n), laplacian_of(nx.cycle_graph(n), n))
    assert np.array_equal(g.lineGL(n), laplacian_of(nx.path_graph(n), n))
    assert np.array_equal(g.completeGL(n), laplacian_of(nx.complete_graph(n), n))


def test_degenerate_small_graphs():
    assert g.cycle_GL(1).tolist() == [[-1.0]]
    assert g.cycle_GL(2).tolist() == [[2.0, -1.0], [-1.0, 2.0]]
    with pytest.raises(AssertionError, match=">= 3"):
        g.cycleGL(2)
    api.set_generation("v1")
    assert g.lineGL(1).tolist() == [[1.0]]
    api.set_generation("v2")
    with pytest.raises(AssertionError, match=">= 2"):
        g.lineGL(1)


@given(st.integers(1, 15), st.integers(0, 40), st.integers(0, 1000))
def test_random_connected_graph(v, e, seed):
    rps_compat.seed(seed)
    L = g.random_connectedGL(v, e)
    A = np.diag(np.diag(L)) - L
    G = nx.from_numpy_array(A)
    assert nx.is_connected(G)
    assert G.number_of_edges() == min(v - 1 + e, v * (v - 1) // 2)
    assert np.allclose(L.sum(axis=1), 0)


@given(st.integers(1, 15), st.integers(0, 40), st.integers(0, 1000))
def test_random_graph_edge_count(v, e, seed):
    rps_compat.seed(seed)
    L = g.randomGL(v, e)
    assert int(np.trace(L)) // 2 == min(e, v * (v - 1) // 2)
    assert np.array_equal(L, L.T)


def test_neighbours_do_not_mutate():
    L = g.completeGL(4)
    L0 = L.copy()
    assert g.topological_neighbors(L, 1).tolist() == [0, 2, 3]
    assert np.array_equal(L, L0)
    with pytest.raises(AssertionError, match="agent"):
        g.topological_neighbors(L, 4)
    p = np.array([[0.0, 0.1, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert g.delta_disk_neighbors(p, 0, 0.2).tolist() == [1]
    assert g.delta_disk_neighbors(p[:, :1], 0, 0.2).tolist() == []
