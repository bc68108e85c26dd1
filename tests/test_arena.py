"""The grid over the Robotarium arena: conversions and the secure-area margin."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rmpp.arena import ARENA_BOUNDS, Arena


@given(
    w=st.integers(1, 40),
    h=st.integers(1, 25),
    margin=st.floats(0.0, 0.3),
    data=st.data(),
)
def test_centre_round_trip_and_inside_margin(w, h, margin, data):
    arena = Arena(w, h, secure_area=margin)
    cell = (data.draw(st.integers(0, w - 1)), data.draw(st.integers(0, h - 1)))
    c = arena.cell_center(cell)
    assert arena.cell_of(c) == cell
    gx0, gx1, gy0, gy1 = arena.grid_bounds
    assert gx0 < c[0] < gx1 and gy0 < c[1] < gy1
    x0, y0, cw, ch = arena.cell_rect(cell)
    assert x0 <= c[0] <= x0 + cw and y0 <= c[1] <= y0 + ch


def test_margin_is_a_fraction_of_each_dimension_per_side():
    arena = Arena(10, 5, secure_area=0.1)
    gx0, gx1, gy0, gy1 = arena.grid_bounds
    assert gx0 == pytest.approx(ARENA_BOUNDS[0] + 0.32)
    assert gx1 == pytest.approx(ARENA_BOUNDS[1] - 0.32)
    assert gy0 == pytest.approx(ARENA_BOUNDS[2] + 0.2)
    assert gy1 == pytest.approx(ARENA_BOUNDS[3] - 0.2)
    cw, ch = arena.cell_size
    assert cw == pytest.approx(2.56 / 10) and ch == pytest.approx(1.6 / 5)


def test_cell_layout_follows_project_convention():
    arena = Arena(4, 3, secure_area=0.0)
    # (0, 0) is bottom-left, x grows to the right, y upwards.
    assert np.allclose(arena.cell_center((0, 0)), [-1.2, -2 / 3])
    assert np.allclose(arena.cell_center((3, 2)), [1.2, 2 / 3])
    assert arena.cells_of(np.array([[-1.5, 1.5], [0.9, -0.9]])) == [(0, 2), (3, 0)]
    poses = arena.initial_poses([(1, 1), (2, 0)], heading=0.5)
    assert poses.shape == (3, 2) and np.allclose(poses[2], 0.5)


def test_points_off_the_grid_go_to_the_nearest_cell():
    arena = Arena(5, 5, secure_area=0.1)
    assert arena.cell_of((-1.59, 0.99)) == (0, 4)
    assert arena.cell_of((5.0, -5.0)) == (4, 0)


@pytest.mark.parametrize(
    "kwargs",
    [dict(width=0, height=3), dict(width=3, height=2, secure_area=0.5), dict(width=2.5, height=3)],
)
def test_bad_arguments_are_rejected(kwargs):
    with pytest.raises(ValueError):
        Arena(**kwargs)


def test_cell_off_grid_is_rejected():
    with pytest.raises(ValueError, match="outside"):
        Arena(3, 3).cell_center((3, 0))
