"""The mission figure updates its artists in place; headless recording writes files."""

from __future__ import annotations

import functools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.colors import to_rgb
from PIL import Image

from rmpp.arena import Arena
from rmpp.environment import Environment, EnvironmentUpdate
from rmpp.trajectory import build_trajectory
from rmpp.visual import OBSTACLE_COLOUR, ZONE_ALPHA, ZONE_COLOURS, MissionFigure, Recorder


def _env():
    zp = np.zeros((4, 6, 2))
    zp[0, 5, 0] = 0.9
    zp[3, 5, 1] = 0.4
    op = np.zeros((4, 6))
    op[2, 2] = 1.0
    return Environment(6, 4, zp, op)


def _shown(fig) -> dict:
    """``{(layer, cell): alpha}`` of the environment squares, checked square by square."""
    shown = {}
    colours = fig.environment_patches.get_facecolor()
    paths = fig.environment_patches.get_paths()
    assert len(paths) == len(fig.environment_index) == len(colours)
    layers = [k for k, _ in fig.environment_index]
    assert layers == sorted(layers)  # zones in order, obstacles (the last layer) on top
    for (k, cell), path, rgba in zip(fig.environment_index, paths, colours):
        x0, y0, w, h = fig.arena.cell_rect(cell)
        v = path.vertices
        assert np.allclose([v[:, 0].min(), v[:, 1].min()], [x0, y0])
        assert np.allclose([v[:, 0].max(), v[:, 1].max()], [x0 + w, y0 + h])
        colour = OBSTACLE_COLOUR if k == len(fig._layer_rgb) - 1 else ZONE_COLOURS[k]
        assert np.allclose(rgba[:3], to_rgb(colour))
        shown[(k, cell)] = float(rgba[3])
    return shown


@functools.cache
def _shared_figure() -> MissionFigure:
    return MissionFigure(Arena(6, 4), _env(), 1)


@settings(max_examples=25, deadline=None)
@given(
    st.lists(st.sampled_from([0.0, 0.0, 0.3, 1.0]), min_size=3 * 24, max_size=3 * 24),
)
def test_environment_squares_are_exactly_the_cells_with_probability(values):
    """Against the environment itself: one square per (layer, cell) with p > 0, alpha = p."""
    fig = _shared_figure()  # one figure, updated in place example after example
    p = np.array(values).reshape(3, 4, 6)
    env = Environment(6, 4, np.moveaxis(p[:2], 0, 2), p[2])
    fig.update_environment(env)
    expected = {
        (k, (x, y)): p[k, y, x] * (ZONE_ALPHA if k < 2 else 1.0)
        for k in range(3)
        for y in range(4)
        for x in range(6)
        if p[k, y, x] > 0
    }
    assert _shown(fig).keys() == expected.keys()
    assert all(np.isclose(_shown(fig)[key], a) for key, a in expected.items())


def _artists(ax):
    return list(ax.collections) + list(ax.lines) + list(ax.texts) + list(ax.patches)


def test_updates_change_artists_in_place_and_never_add_any():
    arena = Arena(6, 4, secure_area=0.1)
    env = _env()
    fig = MissionFigure(arena, env, 2)
    before = [id(a) for a in _artists(fig.ax)]
    squares = fig.environment_patches

    # Alpha = probability; only cells with a probability above 0 get a square.
    assert _shown(fig) == {
        (0, (5, 0)): 0.9 * ZONE_ALPHA,
        (1, (5, 3)): 0.4 * ZONE_ALPHA,
        (2, (2, 2)): 1.0,
    }
    env2 = env.apply(EnvironmentUpdate(obstacle_rows=((1, 1, 0.5),)))
    assert fig.update_environment(env2)
    assert fig.environment_patches is squares  # updated in place
    assert _shown(fig)[(2, (1, 1))] == 0.5 and len(_shown(fig)) == 4
    assert not fig.update_environment(env2)  # nothing changed: nothing touched
    assert fig.redraws["environment"] == 2  # the first draw and one change

    trajs = [
        build_trajectory(arena, [(0, 0), (1, 0), (1, 1)], 4),
        build_trajectory(arena, [(0, 3)], 4),
    ]
    fig.update_plans([t.curve.dense() for t in trajs], arena.initial_poses([(0, 0), (0, 3)]))
    x, y = fig.plan_lines[0].get_data()
    assert len(x) > 10 and fig.plan_lines[0].get_linestyle() == "--"
    assert len(fig.plan_lines[1].get_data()[0]) >= 1
    fig.update_waiting({1: (0, 3)})
    assert fig.wait_patches.get_visible()
    verts = fig.wait_patches.get_paths()[0].vertices
    x0, y0, w, h = arena.cell_rect((0, 3))
    assert np.isclose(verts[:, 0].min(), x0) and np.isclose(verts[:, 1].max(), y0 + h)
    fig.update_waiting({})
    assert not fig.wait_patches.get_visible()
    fig.update_status("stage 1/2 | goal b | P = 0.90")
    assert fig.status.get_text().startswith("stage 1/2")
    fig.draw_robots(arena.initial_poses([(0, 0), (0, 3)]))
    robots = fig._robots
    fig.draw_robots(arena.initial_poses([(1, 0), (0, 3)]))
    assert fig._robots is robots

    after = [id(a) for a in _artists(fig.ax)]
    # Only the two robot collections were added; everything else is the same objects.
    assert after[: len(before)] == before or set(before) <= set(after)
    assert len(after) == len(before) + 2


def test_draws_on_a_given_axes():
    import matplotlib.pyplot as plt

    f, ax = plt.subplots()
    ax.set_xlim(-1.6, 1.6)
    ax.set_ylim(-1.0, 1.0)
    fig = MissionFigure(Arena(6, 4), _env(), 1, ax=ax)
    assert fig.ax is ax and not fig.own_figure
    assert ax.get_xlim() == (-1.6, 1.6) and ax.get_ylim() == (-1.0, 1.0)  # limits kept
    fig.draw_robots(np.zeros((3, 1)))  # the Robotarium draws robots on its own axes
    assert fig._robots is None


def test_recorder_writes_a_gif_sampling_every_kth_step(tmp_path):
    arena = Arena(6, 4)
    fig = MissionFigure(arena, _env(), 1)
    rec = Recorder(fig.figure, tmp_path / "video", every=3, prefer="gif", max_frames=4)
    for k in range(12):
        fig.draw_robots(arena.initial_poses([(k % 6, k // 6)]))
        rec.maybe_capture()
    path = rec.finish()
    assert path.suffix == ".gif" and path.exists()
    with Image.open(path) as img:
        frames = img.n_frames
    # 12 calls, every 3rd -> 4 frames; the cap of 4 halves them to 2, then every 6th.
    assert frames == 2 and rec.every == 6
    png = fig.save_png(tmp_path / "final.png")
    assert png.exists() and png.stat().st_size > 1000
