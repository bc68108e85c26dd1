"""The mission figure updates its artists in place; headless recording writes files."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from matplotlib.colors import to_rgb
from PIL import Image

from rmpp.arena import Arena
from rmpp.environment import Environment, EnvironmentUpdate
from rmpp.trajectory import build_trajectory
from rmpp.visual import (
    PROBABILITY_TICKS,
    WAIT_COLOUR,
    ZONE_ALPHA,
    ZONE_COLOURS,
    MissionFigure,
    Recorder,
    obstacle_rgba,
)


def _env():
    zp = np.zeros((4, 6, 2))
    zp[0, 5, 0] = 0.9
    zp[3, 5, 1] = 0.4
    op = np.zeros((4, 6))
    op[2, 2] = 1.0
    return Environment(6, 4, zp, op)


def _expected_rgba(k: int, n_zones: int, p: float) -> tuple:
    """The documented colour of layer ``k`` at probability ``p`` (written out here)."""
    if k < n_zones:
        return (*to_rgb(ZONE_COLOURS[k % len(ZONE_COLOURS)]), ZONE_ALPHA * p)
    grey = 0.0 if p >= 1 else 0.85 - 0.5 * p
    return (grey, grey, grey, 1.0)


def _shown(fig) -> dict:
    """``{(layer, cell): rgba}`` of the environment squares, checked square by square."""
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
        shown[(k, cell)] = tuple(float(c) for c in rgba)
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
        (k, (x, y)): _expected_rgba(k, 2, p[k, y, x])
        for k in range(3)
        for y in range(4)
        for x in range(6)
        if p[k, y, x] > 0
    }
    shown = _shown(fig)
    assert shown.keys() == expected.keys()
    assert all(np.allclose(shown[key], c) for key, c in expected.items())


def _artists(ax):
    return list(ax.collections) + list(ax.lines) + list(ax.texts) + list(ax.patches)


def test_updates_change_artists_in_place_and_never_add_any(tmp_path):
    arena = Arena(6, 4, secure_area=0.1)
    env = _env()
    fig = MissionFigure(arena, env, 2)
    before = [id(a) for a in _artists(fig.ax)]
    squares = fig.environment_patches

    # Only cells with a probability above 0 get a square.
    assert set(_shown(fig)) == {(0, (5, 0)), (1, (5, 3)), (2, (2, 2))}
    assert np.isclose(_shown(fig)[(0, (5, 0))][3], 0.9 * ZONE_ALPHA)
    assert _shown(fig)[(2, (2, 2))] == (0.0, 0.0, 0.0, 1.0)  # certain obstacle: black
    env2 = env.apply(EnvironmentUpdate(obstacle_rows=((1, 1, 0.5),)))
    assert fig.update_environment(env2)
    assert fig.environment_patches is squares  # updated in place
    assert np.allclose(_shown(fig)[(2, (1, 1))], (0.6, 0.6, 0.6, 1.0)) and len(_shown(fig)) == 4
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
    assert fig.wait_patches.get_visible() and fig.waiting == {1: (0, 3)}
    assert np.allclose(fig.wait_patches.get_facecolor()[0][:3], to_rgb(WAIT_COLOUR))
    verts = fig.wait_patches.get_paths()[0].vertices
    x0, y0, w, h = arena.cell_rect((0, 3))
    assert np.isclose(verts[:, 0].min(), x0) and np.isclose(verts[:, 1].max(), y0 + h)
    fig.update_waiting({})
    assert not fig.wait_patches.get_visible()
    fig.update_status("stage 1/2 | goal b | P = 0.90")
    assert fig.status.get_text().startswith("stage 1/2")
    fig.update_events([(1.5, "a wall")])
    fig.update_robots(arena.initial_poses([(0, 0), (0, 3)]))
    robots = fig._robots
    fig.update_robots(arena.initial_poses([(1, 0), (0, 3)]))
    assert fig._robots is robots
    fig.save_png(tmp_path / "f.png")  # the legend panel is built (in its own axes)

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
    fig.update_robots(np.zeros((3, 1)))  # the Robotarium draws robots on its own axes
    assert fig._robots is None


def test_recorder_writes_a_gif_sampling_every_kth_step_at_a_stated_pace(tmp_path):
    arena = Arena(6, 4)
    fig = MissionFigure(arena, _env(), 1)
    rec = Recorder(
        fig, tmp_path / "video", every=3, prefer="gif", max_frames=4, time_step=0.05, speed=2.0
    )
    assert rec.pace() == "video plays at 2x real time"
    for k in range(12):
        fig.update_robots(arena.initial_poses([(k % 6, k // 6)]))
        rec.maybe_capture(0.05 * k)
    path = rec.finish()
    assert path.suffix == ".gif" and path.exists()
    with Image.open(path) as img:
        frames = img.n_frames
        durations = []
        for j in range(frames):
            img.seek(j)
            durations.append(img.info["duration"])
    # 12 calls, every 3rd -> 4 frames; the cap of 4 halves them to 2, then every 6th.
    assert frames == 2 and rec.every == 6
    # Each frame lasts the mission time it covers / speed: 6 steps x 0.05 s / 2.
    assert durations == [150, 150]
    # The last frame's clock says the mission time of the last capture and the pace.
    assert fig._clock.startswith("t =   0.5 s") and "2x real time" in fig._clock
    png = fig.save_png(tmp_path / "final.png")
    assert png.exists() and png.stat().st_size > 1000
    with Image.open(png) as img:  # the legend panel is to the right of the arena
        assert img.width > fig.figure.get_size_inches()[0] * 110 + 200


def test_obstacle_shading_tells_certain_from_likely_obstacles():
    grey = obstacle_rgba(np.array(PROBABILITY_TICKS))[:, 0]
    assert np.all(np.diff(grey) < 0)  # darker with probability
    assert grey[-1] == 0.0 and grey[-2] > 0.3  # 1.0 black, 0.9 a clearly lighter grey


@settings(max_examples=15, deadline=None)
@given(
    st.integers(1, 6),
    st.integers(1, 12),
    st.lists(
        st.text("abcdefghijklmnopqrstuvwxyz", min_size=2, max_size=8),
        min_size=6,
        max_size=6,
        unique=True,
    ),
    st.integers(0, 2**16),
)
def test_legend_and_labels_match_the_environment_and_the_team(n_zones, n, names, seed):
    """Legend rows, zone letters and robot numbers against the environment and team."""
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(seed)
    zp = np.where(rng.random((4, 6, n_zones)) < 0.3, rng.uniform(0.05, 1.0, (4, 6, n_zones)), 0)
    env = Environment(6, 4, zp, np.zeros((4, 6)), zone_names=tuple(names[:n_zones]))
    fig = MissionFigure(Arena(6, 4), env, n)
    fig._fill_panel()
    letters = "bcdefg"
    rows = fig.legend_rows
    assert len(rows) == n_zones + 1 and rows[-1][0] == "obstacle"
    for k, (label, colours) in enumerate(rows[:-1]):
        assert label == f"zone {letters[k]}  {names[k]}"
        assert label in fig.legend_labels
        for p, rgba in zip(PROBABILITY_TICKS, colours):
            assert np.allclose(rgba, _expected_rgba(k, n_zones, p))
    for p, rgba in zip(PROBABILITY_TICKS, rows[-1][1]):
        assert np.allclose(rgba, _expected_rgba(n_zones, n_zones, p))
    # Robots: the legend lists 0..n-1, each in the colour of its path, ring and number.
    assert [number for number, _ in fig.legend_robots] == [str(i) for i in range(n)]
    assert all(number in fig.legend_labels for number, _ in fig.legend_robots)
    assert [colour for _, colour in fig.legend_robots] == fig.colours
    assert len(set(fig.colours)) == n
    for i in range(n):
        assert np.allclose(to_rgb(fig.plan_lines[i].get_color()), fig.colours[i][:3])
    assert np.allclose(fig.robot_labels.get_facecolor(), fig.colours)
    assert np.allclose(fig.robot_rings.get_edgecolor(), fig.colours)
    # Zone letters: one per zone with a cell above 0, on a cell of maximal probability.
    present = {k for k in range(n_zones) if (zp[:, :, k] > 0).any()}
    assert set(fig.zone_label_cells) == present
    for k, (x, y) in fig.zone_label_cells.items():
        assert zp[y, x, k] == zp[:, :, k].max()
    offsets = fig.zone_labels.get_offsets()
    for (_k, cell), xy in zip(sorted(fig.zone_label_cells.items()), offsets):
        x0, y0, w, h = fig.arena.cell_rect(cell)
        assert x0 < xy[0] < x0 + w and y0 < xy[1] < y0 + h  # inside its cell ...
        # ... and off a robot standing at the centre (disc 0.11 m and ring 0.16 m across)
        assert np.hypot(xy[0] - (x0 + w / 2), xy[1] - (y0 + h / 2)) > 0.08
    plt.close(fig.figure)


def test_robot_numbers_follow_the_robots_and_are_drawn_once():
    arena = Arena(6, 4)
    fig = MissionFigure(arena, _env(), 2)
    poses = arena.initial_poses([(0, 0), (3, 2)])
    fig.update_robots(poses)
    offsets = fig.robot_labels.get_offsets()
    assert np.all(np.linalg.norm(offsets - poses[:2].T, axis=1) < 0.1)  # beside each robot
    curve = build_trajectory(arena, [(0, 0), (1, 0), (1, 1)], 4).curve.dense()
    fig.update_plans([curve, None])
    # every collection of the axes: each robot's number glyph appears exactly once
    numbers = [id(p) for p in fig._number_glyphs]
    drawn = [id(p) for c in fig.ax.collections for p in c.get_paths() if id(p) in numbers]
    assert sorted(drawn) == sorted(numbers)


def test_event_log_keeps_every_event_and_shows_the_last_on_the_floor():
    fig = MissionFigure(Arena(6, 4), _env(), 1)
    events = [(float(t), f"event {t}") for t in range(40)]
    fig.update_events(events[:1])
    assert fig.last_event.get_text() == "event applied at t = 0.0 s: event 0"
    fig.update_events(events)
    assert fig.events == events and fig.last_event.get_text().endswith("event 39")
    fig._fill_panel()
    lines = [g.get_text() for g in fig._panel[1]["events"] if g.get_text()]
    # More events than lines: the most recent ones, and how many were left out.
    assert lines[-1] == " 39.0 s  event 39"
    assert lines[0].startswith(f"({40 - len(lines) + 1} earlier")


def test_the_floor_never_shows_the_legend_panel():
    """Live draws (what the testbed projects) leave the panel out; exports include it."""
    fig = MissionFigure(Arena(6, 4), _env(), 1)
    fig.figure.canvas.draw()
    assert fig._panel is None or not fig._panel[0].get_visible()
    fig.frame_rgb(40)
    assert not fig._panel[0].get_visible()
    assert fig.figure.canvas.get_width_height()[0] == int(
        fig.figure.get_size_inches()[0] * fig.figure.dpi
    )


def test_recorder_pipes_even_sized_rgb_frames_to_ffmpeg(tmp_path, monkeypatch):
    """With ffmpeg on the path the frames go down a pipe (a stand-in ffmpeg counts them)."""
    import stat
    import sys

    fake = tmp_path / "bin" / "ffmpeg"
    fake.parent.mkdir()
    fake.write_text(
        f"#!{sys.executable}\n"
        "import sys\n"
        "data = sys.stdin.buffer.read()\n"
        "args = sys.argv[1:]\n"
        "size = args[args.index('-s') + 1]\n"
        "rate = args[args.index('-r') + 1]\n"
        "open(args[-1], 'w').write(f'{len(data)} {size} {rate}')\n"
    )
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("PATH", f"{fake.parent}:{__import__('os').environ['PATH']}")
    arena = Arena(6, 4)
    fig = MissionFigure(arena, _env(), 1)
    rec = Recorder(fig, tmp_path / "video", every=2, time_step=0.05, dpi=37)
    assert rec.format == "mp4"
    for k in range(6):
        fig.update_robots(arena.initial_poses([(k, 0)]))
        rec.maybe_capture(0.05 * k)
    path = rec.finish()
    n_bytes, size, rate = path.read_text().split()
    w, h = (int(v) for v in size.split("x"))
    assert w % 2 == 0 and h % 2 == 0
    assert int(n_bytes) == 3 * w * h * 3  # 3 frames of w x h RGB
    assert np.isclose(float(rate), 1 / (2 * 0.05))  # real time: one frame per 0.1 s


def test_long_event_labels_wrap_in_the_legend_instead_of_being_cut():
    fig = MissionFigure(Arena(6, 4), _env(), 1)
    long = "a blocked cell appears in the east corridor, and the west zone moves north"
    fig.update_events([(3.0, "short"), (7.25, long)])
    fig._fill_panel()
    lines = [g.get_text() for g in fig._panel[1]["events"] if g.get_text()]
    assert lines[0] == "  3.0 s  short" and lines[1].startswith("  7.2 s  a blocked")
    assert len(lines) > 2 and all(len(x) <= 44 for x in lines)
    assert " ".join(x.strip() for x in lines[1:]) == f"7.2 s  {long}"  # all of it


def test_every_gif_frame_has_the_same_palette(tmp_path):
    """One palette for the whole video: a pixel that does not change between two frames
    keeps its colour in the gif (per-frame palettes shifted the shades)."""
    from PIL import Image

    fig = MissionFigure(Arena(6, 4), _env(), 2)
    rec = Recorder(fig, tmp_path / "v", every=1, prefer="gif", time_step=0.1)
    arena = fig.arena
    sources = []
    for k, cells in enumerate([[(0, 0), (3, 2)], [(1, 0), (3, 1)], [(5, 3), (4, 1)]]):
        fig.update_robots(arena.initial_poses(cells))
        fig.update_events([(0.1 * j, f"event {j} " * (3 * j)) for j in range(k)])
        sources.append(fig.frame_rgb(rec.dpi))
        rec.capture(None)
    path = rec.finish()
    with Image.open(path) as im:
        frames = []
        for i in range(im.n_frames):
            im.seek(i)
            frames.append(np.asarray(im.convert("RGB")))
    assert len(frames) == 3
    for a in range(3):
        for b in range(a + 1, 3):
            same = np.all(sources[a] == sources[b], axis=2)
            assert same.any() and not same.all()
            assert np.array_equal(frames[a][same], frames[b][same])


@settings(max_examples=25, deadline=None)
@given(
    st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), min_size=1, max_size=30),
    st.sampled_from([("sans-serif", "bold"), ("monospace", "normal")]),
)
def test_glyph_boxes_equal_matplotlibs_exact_extents(text, font):
    """The fast box of a legend line's outline against ``Path.get_extents`` (each
    Bezier segment's extrema): it always holds the outline, and for the shipped fonts
    it is the same box, so the text is placed where matplotlib would place it."""
    from matplotlib.font_manager import FontProperties

    from rmpp.visual import _literal_path, _outline_box

    family, weight = font
    assume(text.strip())  # blank text has no outline; matplotlib 3.11 cannot build one
    tp = _literal_path(text, 9, FontProperties(weight=weight, family=family))
    assume(len(tp.vertices) > 0)
    e = tp.get_extents()
    x0, y0, x1, y1 = _outline_box(tp)
    assert x0 <= e.x0 + 1e-9 and y0 <= e.y0 + 1e-9 and x1 >= e.x1 - 1e-9 and y1 >= e.y1 - 1e-9
    np.testing.assert_allclose([x0, y0, x1, y1], [e.x0, e.y0, e.x1, e.y1], atol=1e-6)


@pytest.mark.parametrize("text", ["", " ", "   "])
def test_blank_legend_text_has_an_empty_outline(text):
    """Empty and blank strings give one point at the origin, no glyph (and no error)."""
    from rmpp.visual import _glyphs

    (path,) = _glyphs([text], 9.0)
    assert np.array_equal(path.vertices, np.zeros((1, 2)))


@pytest.mark.parametrize("text", ["$$", "$x$", "a$b"])
def test_dollar_signs_are_drawn_as_written(text):
    """A ``$`` is a glyph, not mathtext (``$$`` does not parse as math): the outline
    is wider than the text without its dollar signs."""
    from rmpp.visual import _glyphs, _outline_box

    (path,) = _glyphs([text], 9.0)
    (plain,) = _glyphs([text.replace("$", "") or "a"], 9.0)
    x0, _, x1, _ = _outline_box(path)
    p0, _, p1, _ = _outline_box(plain)
    assert len(path.vertices) > 1 and x1 - x0 > p1 - p0
