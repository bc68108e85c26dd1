"""Cell paths to smooth curves: continuity, arcs exactly in turn cells, sampling."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rmpp.arena import Arena
from rmpp.environment import as_cell
from rmpp.trajectory import build_trajectory, cell_curve

ARENA = Arena(8, 5, secure_area=0.05)
STEPS = [(1, 0), (-1, 0), (0, 1), (0, -1)]


@st.composite
def walks(draw, arena=ARENA, max_len=12, allow_wait=True):
    """Random 4-adjacent walks on the grid, possibly with waits."""
    x, y = draw(st.integers(0, arena.width - 1)), draw(st.integers(0, arena.height - 1))
    path = [(x, y)]
    for _ in range(draw(st.integers(0, max_len))):
        options = [(x + dx, y + dy) for dx, dy in STEPS if arena.contains((x + dx, y + dy))]
        if allow_wait:
            options.append((x, y))
        x, y = draw(st.sampled_from(options))
        path.append((x, y))
    return path


def _turns(cells):
    """Indices of cells where a collapsed path turns by 90 degrees (independent oracle)."""
    out = []
    for i in range(1, len(cells) - 1):
        a = np.subtract(cells[i], cells[i - 1])
        b = np.subtract(cells[i + 1], cells[i])
        if a[0] * b[1] - a[1] * b[0] != 0:
            out.append(i)
    return out


@given(walks())
def test_curve_is_continuous_and_stays_in_its_cells(path):
    curve = cell_curve(ARENA, path)
    spacing = 0.002
    dense = curve.dense(spacing)
    steps = np.linalg.norm(np.diff(dense, axis=1), axis=0)
    assert steps.max(initial=0.0) <= spacing + 1e-9
    assert np.allclose(dense[:, 0], ARENA.cell_center(curve.cells[0]))
    assert np.allclose(dense[:, -1], ARENA.cell_center(curve.cells[-1]))
    # Every point of the curve lies in (the closure of) one of the path's cells.
    cw, ch = ARENA.cell_size
    for p in dense.T[:: max(1, dense.shape[1] // 200)]:
        inside = False
        for c in curve.cells:
            x0, y0, w, h = ARENA.cell_rect(c)
            if x0 - 1e-9 <= p[0] <= x0 + w + 1e-9 and y0 - 1e-9 <= p[1] <= y0 + h + 1e-9:
                inside = True
                break
        assert inside, p


@given(walks(allow_wait=False))
def test_arcs_exactly_where_the_path_turns(path):
    curve = cell_curve(ARENA, path)
    assert curve.arc_cells == _turns(curve.cells)
    arcs = [s for s in curve.segments if s.kind == "arc"]
    assert len(arcs) == len(curve.arc_cells)
    for seg, i in zip(arcs, curve.arc_cells):
        assert abs(seg.sweep) == pytest.approx(np.pi / 2)
        mid = seg.points(np.array([seg.length / 2]))[:, 0]
        assert ARENA.cell_of(mid) == curve.cells[i]


@given(walks(allow_wait=False))
def test_tangent_is_continuous_except_where_the_path_reverses(path):
    curve = cell_curve(ARENA, path)
    segs = [s for s in curve.segments if s.length > 1e-12]

    def tangent(seg, at_end):
        s = seg.length if at_end else 0.0
        eps = 1e-6
        a = seg.points(np.array([max(0.0, s - eps) if at_end else s]))[:, 0]
        b = seg.points(np.array([s if at_end else min(seg.length, s + eps)]))[:, 0]
        d = b - a
        return d / np.linalg.norm(d)

    for s1, s2 in zip(segs, segs[1:]):
        assert np.allclose(s1.end, s2.start, atol=1e-9)
        dot = float(np.dot(tangent(s1, True), tangent(s2, False)))
        assert dot > 0.999 or dot < -0.999  # smooth, or a doubling-back cusp


def test_quarter_circle_on_square_cells_is_centred_on_the_corner():
    arena = Arena(4, 4, secure_area=0.0, bounds=(0.0, 4.0, 0.0, 4.0))
    curve = cell_curve(arena, [(0, 1), (1, 1), (1, 2)])
    (arc,) = [s for s in curve.segments if s.kind == "arc"]
    assert arc.radius == pytest.approx(0.5)
    assert np.allclose(arc.centre, (1.0, 2.0))  # top-left corner of cell (1, 1)
    assert np.allclose(arc.start, (1.0, 1.5)) and np.allclose(arc.end, (1.5, 2.0))


@given(walks(), st.integers(1, 12))
def test_points_per_cell_and_waiting(path, ppc):
    traj = build_trajectory(ARENA, path, ppc)
    assert len(traj.moves) == len(path) - 1
    curve = traj.curve
    ci = 0
    for k, pts in enumerate(traj.moves):
        if path[k] == path[k + 1]:
            # Waiting: one point, the checkpoint the robot already stands on.
            assert pts.shape == (2, 1)
            assert np.allclose(pts[:, 0], curve.points_at([curve.checkpoints[ci]])[:, 0])
            continue
        assert pts.shape == (2, ppc)
        ci += 1
        assert ARENA.cell_of(pts[:, -1]) == tuple(path[k + 1])
        assert np.allclose(pts[:, -1], curve.points_at([curve.checkpoints[ci]])[:, 0])
    # Straight cells' checkpoints are their centres.
    for i, cell in enumerate(curve.cells):
        if i not in curve.arc_cells:
            p = curve.points_at([curve.checkpoints[i]])[:, 0]
            assert np.allclose(p, ARENA.cell_center(cell))


def test_waypoints_are_equally_spaced_along_a_straight_run():
    traj = build_trajectory(ARENA, [(0, 2), (1, 2), (2, 2), (3, 2)], 5)
    pts = traj.points
    gaps = np.linalg.norm(np.diff(pts, axis=1), axis=0)
    assert np.allclose(gaps, ARENA.cell_size[0] / 5)
    assert np.allclose(pts[1], pts[1, 0])


def test_path_of_length_one_is_a_point():
    traj = build_trajectory(ARENA, [(2, 3)], 6)
    assert traj.moves == []
    assert traj.curve.length == 0.0
    assert np.allclose(traj.points[:, 0], ARENA.cell_center((2, 3)))
    assert np.allclose(traj.goal, ARENA.cell_center((2, 3)))


def test_cells_given_as_lists_or_an_array_become_the_same_tuples():
    cells = [(0, 2), (1, 2), (1, 3)]
    want = build_trajectory(ARENA, cells, 4)
    for given_as in ([list(c) for c in cells], np.array(cells)):
        traj = build_trajectory(ARENA, given_as, 4)
        assert traj.path == cells
        assert all(type(c) is tuple for c in traj.path)
        assert np.array_equal(traj.points, want.points)


def test_as_cell_needs_exactly_two_values():
    assert as_cell([3, 4]) == (3, 4)
    for bad in ([3], (3, 4, 5)):
        with pytest.raises(ValueError):
            as_cell(bad)


@pytest.mark.parametrize(
    "path, ppc", [([], 3), ([(0, 0), (2, 0)], 3), ([(0, 0), (1, 1)], 3), ([(0, 0)], 0)]
)
def test_bad_input_is_rejected(path, ppc):
    with pytest.raises(ValueError):
        build_trajectory(ARENA, path, ppc)


@given(walks(allow_wait=False))
def test_move_polylines_join_the_waypoints(path):
    traj = build_trajectory(ARENA, path, 3)
    for k, pts in enumerate(traj.moves):
        poly = traj.move_polyline(k, 0.002)
        assert np.allclose(poly[:, -1], pts[:, -1])  # ends on the move's last waypoint
        if k:
            assert np.allclose(poly[:, 0], traj.moves[k - 1][:, -1])  # starts on the previous


@given(walks(allow_wait=True), st.sampled_from(["arcs", "spline"]), st.floats(0.0, 0.1))
def test_a_move_polyline_reaching_back_starts_on_the_curve_before_the_move(path, kind, back):
    from scipy.spatial import cKDTree

    traj = build_trajectory(ARENA, path, 3, kind=kind)
    # the nearest of the curve's points 0.5 mm apart: an upper bound of the distance
    # to the curve (within 0.25 mm of it), found in log time
    whole = cKDTree(traj.curve.dense(0.0005).T)
    for k in range(len(traj.moves)):
        s0, s1 = traj.move_spans[k]
        own = traj.move_polyline(k, 0.002)
        reach = traj.move_polyline(k, 0.002, back=back)
        assert np.allclose(reach[:, -1], own[:, -1])  # the same end
        if s1 == s0:  # a wait: its checkpoint alone, whatever back
            assert np.allclose(reach, own)
            continue
        # Every point of it is on the curve, and it is longer by what lies before the
        # move (back, or the whole curve before it near the start).
        assert whole.query(reach.T)[0].max() < 1e-3
        extra = np.linalg.norm(np.diff(reach), axis=0).sum()
        extra -= np.linalg.norm(np.diff(own), axis=0).sum()
        assert extra == pytest.approx(min(back, s0), abs=2e-3)


def test_a_move_polyline_refuses_a_negative_reach():
    traj = build_trajectory(ARENA, [(0, 0), (1, 0)], 3)
    with pytest.raises(ValueError, match="back"):
        traj.move_polyline(0, back=-0.01)
