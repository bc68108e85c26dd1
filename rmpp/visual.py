"""The mission figure (docs/method.md section 9, thesis 4.2) and headless recording.

Everything is drawn in arena coordinates on the Robotarium's own axes (``r.axes``
in v1, ``r._axes_handle`` in v2), so on the testbed the projector puts it on the
floor at scale.  What the floor shows (layers bottom to top):

* the environment: one filled square per zone cell (each zone its own colour,
  alpha = ``ZONE_ALPHA`` x probability) and per obstacle cell (grey, darker with
  probability, :func:`obstacle_rgba`; a certain obstacle is black, so 1.0 and 0.9
  look different), for the cells whose probability is above 0 only, all in one
  collection (zones in order, obstacles on top), replaced in place when
  probabilities change.  Cells at probability 0 cost nothing: the real v2
  ``step()`` redraws the canvas every 0.033 s step (``bench/bench_mission.py``);
* each zone's letter in the top-left corner of its most probable cell (clear of a
  robot standing at the cell's centre);
* waiting robots' cells, red (both supervisor modes);
* the grid (static);
* each robot's planned path for the current stage, dashed in the robot's colour,
  its start cell as a circle, updated at every replan;
* each robot's number (drawn once, beside the robot) and a ring in its colour,
  following the robot;
* a status line above the grid (stage, next goal, success probability) and the
  last applied event below it.

The legend is not on the floor: it is a panel to the right of the arena, outside
the figure's canvas, hidden while the mission runs (no per-step cost, nothing
projected) and shown only when a PNG or a video frame is exported
(:meth:`MissionFigure.save_png`, :meth:`MissionFigure.frame_rgb`).  It names each
zone (letter, name, colour, probability scale), the obstacle shading, the robots
by number and colour, the path styles, the mission clock and every applied event
with the mission time it was applied at (long labels wrap onto further lines).

Artists are created once and updated in place (``set_data``, ``set_verts``,
``set_text``, ``set_offsets``); nothing is cleared or redrawn from scratch.
When the Robotarium has no figure (v2 with ``show_figure=False``), a figure of
the same layout is made here and the robots are drawn as discs.

:class:`Recorder` writes the headless video: an mp4 through an ``ffmpeg`` pipe
when ``ffmpeg`` is on the path, else an animated gif with Pillow; every
``every``-th control step is captured, and each frame lasts the mission time it
covers divided by ``speed``, so the video plays at a stated pace (real time by
default) whatever the sampling; a gif keeps at most ``max_frames`` frames by
dropping every other one (and doubling ``every``) when it fills up.
"""

from __future__ import annotations

import io
import shutil
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rmpp.arena import Arena
from rmpp.environment import Cell, Environment, as_cell, zone_letter

if TYPE_CHECKING:  # matplotlib and Pillow are imported where a figure or a video is made
    from matplotlib.collections import EllipseCollection, LineCollection
    from PIL.Image import Image

__all__ = [
    "ZONE_COLOURS",
    "ZONE_ALPHA",
    "OBSTACLE_COLOUR",
    "WAIT_COLOUR",
    "FAILED_COLOUR",
    "PROBABILITY_TICKS",
    "MissionFigure",
    "Recorder",
    "obstacle_rgba",
    "robot_colours",
    "robotarium_axes",
    "zone_colour",
]

ZONE_COLOURS = (
    "#2ca02c",  # b: green (thesis)
    "#1f77b4",  # c: blue
    "#9467bd",  # d: purple
    "#ff7f0e",
    "#17becf",
    "#bcbd22",
    "#e377c2",
    "#8c564b",
)
#: A certain obstacle (probability 1).
OBSTACLE_COLOUR = "#000000"
#: A zone cell's alpha is this times its probability.
ZONE_ALPHA = 0.85
WAIT_COLOUR = "#d62728"
#: The cross over a robot that failed and left the mission (method.md section 11).
FAILED_COLOUR = "#e7298a"
#: Where a zone's letter sits in its cell, as fractions of the cell (x, y from the
#: bottom-left corner): the top-left corner, clear of a robot standing at the centre.
ZONE_LETTER_AT = (0.22, 0.78)
#: Probabilities shown on the legend's colour scale.
PROBABILITY_TICKS = (0.25, 0.5, 0.75, 0.9, 1.0)
#: Grey level of an obstacle of probability 0+ and just below 1; 1 itself is black.
_OBSTACLE_GREY = (0.85, 0.35)
#: Width of the legend panel to the right of the arena, inches.
PANEL_WIDTH_IN = 3.3
_Z_ENV, _Z_WAIT, _Z_GRID, _Z_PLAN, _Z_START, _Z_LABEL, _Z_TEXT = 0.1, 0.2, 0.3, 0.4, 0.45, 4.0, 5.0
_FONT = 9.0


def zone_colour(k: int) -> str:
    """Colour of the 0-based zone ``k`` (letter ``zone_letter(k)``)."""
    return ZONE_COLOURS[k % len(ZONE_COLOURS)]


def obstacle_rgba(p: float | np.ndarray) -> np.ndarray:
    """RGBA of obstacle cells of probability ``p`` (opaque).

    Grey from ``0.85`` (probability near 0) to ``0.35`` (just below 1), linear in
    ``p``; a certain obstacle (``p >= 1``) is black.  The jump at 1 keeps a
    certain obstacle apart from a 0.9 one, which alpha alone did not.
    """
    p = np.clip(np.asarray(p, dtype=float), 0.0, 1.0)
    lo, hi = _OBSTACLE_GREY
    grey = np.where(p >= 1.0, 0.0, lo + (hi - lo) * p)
    out = np.empty(p.shape + (4,))
    out[..., 0] = out[..., 1] = out[..., 2] = grey
    out[..., 3] = 1.0
    return out


def robot_colours(n: int) -> list[tuple[float, float, float, float]]:
    """One colour per robot: tab10 up to 10 robots, tab20 beyond (no two alike up to 20)."""
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab10" if n <= 10 else "tab20")
    return [cmap(i % cmap.N) for i in range(n)]  # an int gives one RGBA tuple


def robotarium_axes(robotarium: object):
    """The matplotlib axes of a ``Robotarium`` (either generation), or ``None``."""
    if not getattr(robotarium, "show_figure", False):
        return None
    for name in ("_axes_handle", "axes"):
        ax = getattr(robotarium, name, None)
        if ax is not None and hasattr(ax, "add_collection"):
            return ax
    return None


def _own_axes():
    """A figure laid out like the v2 Robotarium's (8.25 x 5.25 in, equal aspect)."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig, ax = plt.subplots(figsize=(8.25, 5.25))
    ax.set_xlim(-1.65, 1.65)
    ax.set_ylim(-1.05, 1.05)
    ax.set_aspect("equal")
    ax.axis("off")
    fig.subplots_adjust(left=0.01, right=0.99, bottom=0.01, top=0.99)
    ax.add_patch(Rectangle((-1.6, -1.0), 3.2, 2.0, fill=False, lw=2, ec="k"))
    return fig, ax


def _square(x0: float, y0: float, w: float, h: float) -> np.ndarray:
    return np.array([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]])


class MissionFigure:
    """The mission's artists on one axes, updated in place.

    Parameters
    ----------
    arena:
        The grid over the arena.
    env:
        The environment to show first (its zone names go into the legend).
    n_robots:
        Team size (one path, number and wait marker per robot).
    ax:
        The Robotarium's axes; ``None`` makes a figure of the same layout here and
        draws the robots too (:meth:`update_robots`).
    title:
        Top of the legend panel: a name, then after a newline the mission.
    """

    def __init__(
        self, arena: Arena, env: Environment, n_robots: int, ax=None, *, title: str = ""
    ) -> None:
        import matplotlib.colors as mcolors
        from matplotlib.collections import EllipseCollection, LineCollection, PolyCollection

        self.arena = arena
        self.n = int(n_robots)
        self.n_zones = env.n_zones
        self.zone_names = tuple(env.zone_names)
        self.title = title
        self.own_figure = ax is None
        if ax is None:
            self.figure, self.ax = _own_axes()
        else:
            self.ax, self.figure = ax, ax.figure
        ax = self.ax
        self.redraws = {
            "environment": 0,
            "plans": 0,
            "waiting": 0,
            "failed": 0,
            "status": 0,
            "events": 0,
        }
        self._zone_rgb = np.array(
            [mcolors.to_rgb(zone_colour(k)) for k in range(env.n_zones)]
        ).reshape(-1, 3)
        self._probs = np.full((env.n_zones + 1, arena.height, arena.width), np.nan)
        #: ``(layer, cell)`` of each square of :attr:`environment_patches`, in order;
        #: layer ``k < n_zones`` is zone ``k``, layer ``n_zones`` the obstacles.
        self.environment_index: list[tuple[int, Cell]] = []
        self.environment_patches = PolyCollection(
            [], edgecolors="none", linewidths=0.0, zorder=_Z_ENV
        )
        ax.add_collection(self.environment_patches, autolim=False)
        cw, ch = arena.cell_size
        # Letters, numbers and legend labels are glyph outlines in one collection each
        # (drawn like markers): a matplotlib Text costs a font layout and glyph
        # rendering at every canvas draw, which the 33 ms step cannot afford.
        self._zone_glyphs = _glyphs([zone_letter(k) for k in range(env.n_zones)], _FONT + 3)
        self._zone_label_rgb = [_darker(zone_colour(k)) for k in range(env.n_zones)]
        self.zone_labels = _label_collection(ax, [], np.zeros((0, 2)), [], _Z_LABEL)
        #: Zone -> the cell its letter is drawn on (zones without a cell above 0: none).
        self.zone_label_cells: dict[int, Cell] = {}
        self.update_environment(env)

        self.wait_patches = PolyCollection(
            [np.zeros((4, 2))] * self.n,
            facecolors=WAIT_COLOUR,
            edgecolors="none",
            alpha=0.6,
            zorder=_Z_WAIT,
        )
        self.wait_patches.set_visible(False)
        ax.add_collection(self.wait_patches)
        self._waiting: dict[int, Cell] = {}
        self.failed_markers = ax.scatter(
            [], [], s=260, marker="x", c=FAILED_COLOUR, linewidths=3.5, zorder=_Z_LABEL
        )
        #: Failed robots: robot -> (mission time of the failure s, where it stopped (x, y) m).
        self.failed: dict[int, tuple[float, tuple[float, float]]] = {}

        gx0, gx1, gy0, gy1 = arena.grid_bounds
        segs = [[(gx0 + i * cw, gy0), (gx0 + i * cw, gy1)] for i in range(arena.width + 1)]
        segs += [[(gx0, gy0 + j * ch), (gx1, gy0 + j * ch)] for j in range(arena.height + 1)]
        self.grid = LineCollection(segs, colors="0.6", linewidths=0.6, zorder=_Z_GRID)
        ax.add_collection(self.grid)

        self.colours = robot_colours(self.n)
        self.plan_lines = [
            ax.plot([], [], ls="--", lw=1.4, color=self.colours[i], zorder=_Z_PLAN)[0]
            for i in range(self.n)
        ]
        self.start_markers = ax.scatter(
            np.full(self.n, np.nan),
            np.full(self.n, np.nan),
            s=60,
            marker="o",
            facecolors="none",
            edgecolors=self.colours,
            linewidths=1.5,
            zorder=_Z_START,
        )
        # Numbers: once each, next to its robot (a second one on the path stood beside it
        # whenever the robot passed there); the path has the robot's colour.
        numbers = _glyphs([str(i) for i in range(self.n)], _FONT + 1, ha="left", va="bottom")
        self._number_glyphs = numbers
        self._label_offset = np.array([0.07, 0.05])
        self.robot_labels = _label_collection(
            ax, numbers, np.full((self.n, 2), np.nan), self.colours, _Z_LABEL
        )
        ring = np.full(self.n, 0.16)
        self.robot_rings = EllipseCollection(
            ring,
            ring,
            np.zeros(self.n),
            units="xy",
            offsets=np.full((self.n, 2), np.nan),
            offset_transform=ax.transData,
            facecolors="none",
            edgecolors=self.colours,
            linewidths=2.0,
            zorder=2.5,
        )
        ax.add_collection(self.robot_rings, autolim=False)
        self.status = _GlyphText(ax, (gx0, min(gy1 + 0.015, 0.99)), _FONT, va="bottom")
        self.last_event = _GlyphText(ax, (gx0, max(gy0 - 0.015, -0.99)), _FONT, va="top")
        #: ``(time_s, label)`` of every applied event, in order (the panel's event log).
        self.events: list[tuple[float, str]] = []
        self._robots: tuple[EllipseCollection, LineCollection] | None = None
        self._panel = None
        self._clock = ""
        #: A line above the probability scale saying what the shading stands for
        #: (discovery missions: the posterior from sensing); set before the first export.
        self.shading_note = ""

    # -- updates --------------------------------------------------------------------------

    def update_environment(self, env: Environment) -> bool:
        """Show ``env``'s probabilities; the squares are rebuilt only when they changed."""
        probs = np.concatenate(
            [np.moveaxis(env.zone_prob, 2, 0), env.obstacle_prob[None]], axis=0
        ).astype(float)
        probs = np.clip(probs, 0.0, 1.0)
        if probs.shape == self._probs.shape and np.array_equal(probs, self._probs):
            return False
        self._probs = probs
        # Layer-major order: zone b's squares first, the obstacles' last (on top).
        layer, ys, xs = np.nonzero(probs > 0)
        x0, x1, y0, y1 = self.arena.grid_bounds
        cw, ch = self.arena.cell_size
        left, bottom = x0 + xs * cw, y0 + ys * ch
        verts = np.stack(
            [
                np.column_stack([left, bottom]),
                np.column_stack([left + cw, bottom]),
                np.column_stack([left + cw, bottom + ch]),
                np.column_stack([left, bottom + ch]),
            ],
            axis=1,
        )
        p = probs[layer, ys, xs]
        colours = obstacle_rgba(p) if layer.size else np.empty((0, 4))
        zone = layer < self.n_zones
        colours[zone, :3] = self._zone_rgb[layer[zone]]
        colours[zone, 3] = ZONE_ALPHA * p[zone]
        self.environment_patches.set_verts(list(verts))
        # an N x 4 RGBA array is a list of colours to matplotlib; its stubs lack arrays
        self.environment_patches.set_facecolor(colours)  # type: ignore[arg-type]
        self.environment_index = [(int(k), (int(x), int(y))) for k, x, y in zip(layer, xs, ys)]
        # Each zone's letter on its most probable cell (the lowest, leftmost of ties), in
        # the cell's top-left corner: a robot standing in the zone covers the centre.
        self.zone_label_cells = {}
        for k in range(self.n_zones):
            zp = probs[k]
            if (zp > 0).any():
                y, x = np.unravel_index(int(np.argmax(zp)), zp.shape)
                self.zone_label_cells[k] = (int(x), int(y))
        shown = sorted(self.zone_label_cells)
        centres = [
            (x0 + (c[0] + ZONE_LETTER_AT[0]) * cw, y0 + (c[1] + ZONE_LETTER_AT[1]) * ch)
            for c in (self.zone_label_cells[k] for k in shown)
        ]
        self.zone_labels.set_paths([self._zone_glyphs[k] for k in shown])
        self.zone_labels.set_offsets(np.array(centres).reshape(-1, 2))
        self.zone_labels.set_sizes(np.ones(len(shown)))
        self.zone_labels.set_facecolor([self._zone_label_rgb[k] for k in shown])
        self.redraws["environment"] += 1
        return True

    def update_plans(self, curves: Sequence[np.ndarray | None], starts: np.ndarray | None = None):
        """Dashed planned curves (``2 x m`` polylines, ``None`` hides one) and start points."""
        for line, pts in zip(self.plan_lines, curves):
            if pts is None or np.size(pts) == 0:
                line.set_data([], [])
                continue
            pts = np.asarray(pts, dtype=float)
            line.set_data(pts[0], pts[1])
        if starts is not None:
            self.start_markers.set_offsets(np.asarray(starts, dtype=float)[:2].T)
        self.redraws["plans"] += 1

    def update_waiting(self, waiting: dict[int, Cell]) -> None:
        """Mark the cells of the robots in ``waiting`` (robot -> cell) red."""
        waiting = {int(i): as_cell(c) for i, c in waiting.items()}
        if waiting == self._waiting:
            return
        self._waiting = waiting
        polys = [_square(*self.arena.cell_rect(cell)) for cell in waiting.values()]
        self.wait_patches.set_verts(polys)
        self.wait_patches.set_visible(bool(polys))
        self.redraws["waiting"] += 1

    def update_failed(self, failed: dict[int, tuple[float, Sequence[float]]]) -> None:
        """Cross out the robots that failed: robot -> (mission time s, its (x, y) m)."""
        shown = {int(r): (float(t), (float(xy[0]), float(xy[1]))) for r, (t, xy) in failed.items()}
        if shown == self.failed:
            return
        self.failed = shown
        xy = np.array([p for _, p in failed.values()], dtype=float).reshape(-1, 2)
        self.failed_markers.set_offsets(xy)
        self.redraws["failed"] += 1

    @property
    def waiting(self) -> dict[int, Cell]:
        """The robots whose cells are drawn red (robot -> cell)."""
        return dict(self._waiting)

    def update_status(self, text: str) -> None:
        if text != self.status.get_text():
            self.status.set_text(text)
            self.redraws["status"] += 1

    def update_events(self, events: Sequence[tuple[float, str]]) -> None:
        """The applied events, ``(mission time s, label)`` in order: the last on the floor,
        all of them in the legend panel."""
        events = [(float(t), str(label)) for t, label in events]
        if events == self.events:
            return
        self.events = events
        if events:
            t, label = events[-1]
            self.last_event.set_text(f"event applied at t = {t:.1f} s: {label}")
        else:
            self.last_event.set_text("")
        self.redraws["events"] += 1

    def set_clock(self, text: str) -> None:
        """The clock line of the legend panel (shown in exported frames only)."""
        self._clock = text

    def update_robots(self, poses: np.ndarray) -> None:
        """Move the robots' numbers and rings (and, on a figure made here, the discs)."""
        xy = np.asarray(poses[:2].T, dtype=float)
        self.robot_rings.set_offsets(xy)
        self.robot_labels.set_offsets(xy + self._label_offset)
        if self.own_figure:
            self._draw_discs(poses, xy)

    def _draw_discs(self, poses: np.ndarray, xy: np.ndarray) -> None:
        from matplotlib.collections import EllipseCollection, LineCollection

        tips = xy + 0.07 * np.column_stack([np.cos(poses[2]), np.sin(poses[2])])
        if self._robots is None:
            d = np.full(self.n, 0.11)
            discs = EllipseCollection(
                d,
                d,
                np.zeros(self.n),
                units="xy",
                offsets=xy,
                offset_transform=self.ax.transData,
                facecolors="#b3a369",
                edgecolors="k",
                linewidths=0.8,
                zorder=2,
            )
            ticks = LineCollection(list(np.stack([xy, tips], axis=1)), colors="k", zorder=2.1)
            self.ax.add_collection(discs)
            self.ax.add_collection(ticks)
            self._robots = (discs, ticks)
        else:
            self._robots[0].set_offsets(xy)
            self._robots[1].set_segments(list(np.stack([xy, tips], axis=1)))

    # -- the legend panel and export ---------------------------------------------------

    def _export_bbox(self):
        from matplotlib.transforms import Bbox

        w, h = self.figure.get_size_inches()
        return Bbox.from_bounds(0.0, 0.0, w + PANEL_WIDTH_IN, h)

    def _build_panel(self):
        """The legend axes, right of the canvas (only drawn while exporting)."""
        from matplotlib.collections import PolyCollection

        fig = self.figure
        w, h = fig.get_size_inches()
        pax = fig.add_axes((1.0, 0.0, PANEL_WIDTH_IN / w, 1.0))
        # Inches from the panel's top-left corner, so rows keep their size on any figure.
        pax.set_xlim(0.0, PANEL_WIDTH_IN)
        pax.set_ylim(-h, 0.0)
        pax.axis("off")
        pax.set_visible(False)
        row = 0.2
        x_text, sw = 0.12, 0.24  # text column, swatch width
        labels: list[tuple] = []  # static labels: (x, y, text, colour, size, weight, ha)

        def put(x, yy, text, colour="k", size=_FONT, weight="normal", ha="left"):
            labels.append((x, yy, text, colour, size, weight, ha))

        y = -0.2
        title = _GlyphText(pax, (x_text, y), _FONT + 1, family="sans-serif", weight="bold")
        texts = {"title": title}
        y -= row
        texts["mission"] = _GlyphText(pax, (x_text, y), _FONT - 1)
        y -= row
        texts["clock"] = _GlyphText(pax, (x_text, y), _FONT)
        y -= 1.5 * row
        if self.shading_note:
            put(x_text, y, self.shading_note)
            y -= row
        x_sw = PANEL_WIDTH_IN - 0.08 - sw * len(PROBABILITY_TICKS)
        put(x_text, y, "probability", weight="bold")
        for j, p in enumerate(PROBABILITY_TICKS):
            put(x_sw + (j + 0.45) * sw, y, f"{p:g}", size=_FONT - 1.5, ha="center")
        y -= row
        swatches, colours = [], []
        #: ``(label, colour of each swatch)`` per row: zones in order, then obstacles.
        self.legend_rows: list[tuple[str, list[tuple]]] = []

        def scale(yy, rgba_of):
            row_colours = []
            for j, p in enumerate(PROBABILITY_TICKS):
                swatches.append(_square(x_sw + j * sw, yy - row * 0.4, sw * 0.9, row * 0.8))
                row_colours.append(tuple(float(v) for v in rgba_of(p)))
            colours.extend(row_colours)
            return row_colours

        for k in range(self.n_zones):
            letter, name = zone_letter(k), self.zone_names[k]
            text = f"zone {letter}" + (f"  {name}" if name != letter else "")
            put(x_text, y, text)
            row_colours = scale(y, lambda p, k=k: (*self._zone_rgb[k], ZONE_ALPHA * p))
            self.legend_rows.append((text, row_colours))
            y -= row
        put(x_text, y, "obstacle (1 = certain)")
        self.legend_rows.append(("obstacle", scale(y, obstacle_rgba)))
        y -= row
        swatches.append(_square(x_text, y - row * 0.4, sw * 0.8, row * 0.8))
        colours.append((*_rgb(WAIT_COLOUR), 0.6))
        put(x_text + 1.3 * sw, y, "cell of a robot waiting for a grant")
        y -= row
        pax.plot([x_text, x_text + sw * 0.8], [y, y], ls="--", lw=1.4, color="0.2")
        put(x_text + 1.3 * sw, y, "planned path, current stage")
        y -= row
        pax.scatter([x_text + sw * 0.4], [y], s=40, facecolors="none", edgecolors="0.2")
        put(x_text + 1.3 * sw, y, "start cell of that plan")
        y -= row
        pax.scatter([x_text + sw * 0.4], [y], s=70, facecolors="none", edgecolors="0.2")
        put(x_text + 1.3 * sw, y, "robot (ring), its number beside it")
        y -= row
        pax.scatter([x_text + sw * 0.4], [y], s=60, marker="x", c=FAILED_COLOUR, linewidths=2.5)
        # one row: the marker's meaning and which robots failed (filled at each export)
        texts["failed"] = _GlyphText(pax, (x_text + 1.3 * sw, y), _FONT, family="sans-serif")
        y -= 1.3 * row
        put(x_text, y, "robots (numbers as in the log)", weight="bold")
        y -= row
        per_line = 10
        #: ``(number, colour)`` of each robot's legend entry.
        self.legend_robots = [(str(i), self.colours[i]) for i in range(self.n)]
        for i in range(self.n):
            xx = x_text + (i % per_line) * 0.3
            put(xx, y, str(i), colour=self.colours[i], weight="bold", size=_FONT + 1)
            if i % per_line == per_line - 1 and i + 1 < self.n:
                y -= row
        y -= 1.5 * row
        put(x_text, y, "events, applied at (mission time)", weight="bold")
        y -= row
        self._event_lines = max(1, int((h + y) / row))
        texts["events"] = [
            _GlyphText(pax, (x_text, y - j * row), _FONT - 0.5) for j in range(self._event_lines)
        ]
        pax.add_collection(
            PolyCollection(swatches, facecolors=colours, edgecolors="0.7", linewidths=0.4)
        )
        paths = []
        for *_xy, text, _colour, size, weight, ha in labels:
            paths += _glyphs([text], size, weight=weight, ha=ha, va="center")
        _label_collection(
            pax,
            paths,
            np.array([(x, yy) for x, yy, *_ in labels]),
            [colour for *_, colour, _s, _w, _h in labels],
            1.0,
        )
        self.legend_labels = [text for _x, _y, text, *_ in labels]
        self._panel = (pax, texts)
        return self._panel

    def _fill_panel(self) -> None:
        pax, texts = self._panel or self._build_panel()
        name, _, mission = self.title.partition("\n")
        texts["title"].set_text(_clip(name, 40))
        texts["mission"].set_text(_clip(mission, 52))
        texts["clock"].set_text(self._clock)
        failed = ", ".join(f"{r} at {t:.1f} s" for r, (t, _) in sorted(self.failed.items()))
        texts["failed"].set_text(
            _clip(f"failed: {failed}; cells = obstacles", 40)
            if failed
            else "failed robot (its cells: obstacles)"
        )
        groups = [_wrap_event(t, label) for t, label in self.events] or [["(none)"]]
        room = self._event_lines
        if sum(map(len, groups)) > room:  # the latest events that fit, whole
            kept: list[list[str]] = []
            for g in reversed(groups):
                if sum(map(len, kept)) + len(g) > room - 1:
                    break
                kept.insert(0, g)
            skipped = len(groups) - len(kept)
            groups = [[f"({skipped} earlier not shown)"]] + kept
        lines = [line for g in groups for line in g][:room]
        lines += [""] * (room - len(lines))
        for glyphs, line in zip(texts["events"], lines):
            glyphs.set_text(line)

    def _exporting(self):
        """Context: the legend panel visible and filled for one export."""
        from contextlib import contextmanager

        @contextmanager
        def ctx():
            self._fill_panel()
            pax = self._panel[0]
            pax.set_visible(True)
            try:
                yield self._export_bbox()
            finally:
                pax.set_visible(False)

        return ctx()

    def frame_rgb(self, dpi: float) -> np.ndarray:
        """The arena and its legend panel as an ``(H, W, 3)`` uint8 image."""
        buf = io.BytesIO()
        with self._exporting() as bbox:
            self.figure.savefig(buf, format="rgba", dpi=dpi, bbox_inches=bbox)
        raw = np.frombuffer(buf.getvalue(), dtype=np.uint8)
        # The raw buffer has no header: its height is the bbox's, truncated or rounded.
        for h in {int(bbox.height * dpi), int(round(bbox.height * dpi))}:
            if h > 0 and raw.size % (4 * h) == 0:
                return raw.reshape(h, -1, 4)[:, :, :3].copy()
        raise RuntimeError(f"unexpected frame buffer of {raw.size} bytes")

    def save_png(self, path: str | Path, poses: np.ndarray | None = None, dpi: float = 110) -> Path:
        """Write the figure with its legend panel."""
        if poses is not None:
            self.update_robots(poses)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with self._exporting() as bbox:
            self.figure.savefig(path, dpi=dpi, bbox_inches=bbox)
        return path


def _glyphs(
    strings: Sequence[str],
    size: float,
    *,
    weight: str = "bold",
    ha: str = "center",
    va: str = "center",
    family: str = "sans-serif",
):
    """Outlines of ``strings`` in points (``size`` pt), aligned on the origin."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.path import Path as MplPath
    from matplotlib.textpath import TextPath

    prop = FontProperties(weight=weight, family=family)
    _, ref_y0, _, ref_y1 = _outline_box(TextPath((0.0, 0.0), "Hgy(|", size=size, prop=prop))
    out = []
    for text in strings:
        # blank text has no outline (and matplotlib 3.11 fails to build its TextPath)
        tp = _literal_path(text, size, prop) if text.strip() else None
        if tp is None or len(tp.vertices) == 0:
            out.append(MplPath(np.zeros((1, 2))))
            continue
        x0, _, x1, _ = _outline_box(tp)
        # "left" keeps the text's origin (leading spaces count), like a Text.
        dx = {"left": 0.0, "center": -(x0 + x1) / 2, "right": -x1}[ha]
        # Vertically on the font's extent, not the string's, so lines do not jump.
        dy = {"bottom": -ref_y0, "center": -(ref_y0 + ref_y1) / 2, "top": -ref_y1}[va]
        out.append(MplPath(tp.vertices + (dx, dy), tp.codes))
    return out


def _literal_path(text: str, size: float, prop):
    """``text``'s outline as written: a ``$`` is a dollar sign, not mathtext (a zone
    named ``$$`` would not parse)."""
    import matplotlib
    from matplotlib.textpath import TextPath

    with matplotlib.rc_context({"text.parse_math": False}):
        return TextPath((0.0, 0.0), text, size=size, prop=prop)


def _outline_box(path) -> tuple[float, float, float, float]:
    """``(x0, y0, x1, y1)`` of a glyph outline: the box of its points, CLOSEPOLY's
    placeholder vertex left out.

    ``Path.get_extents`` finds each Bezier segment's extrema in Python (about 0.1 s
    for one legend line, seconds per exported frame).  A Bezier curve lies inside
    its control points' hull, so this box holds the outline; for the fonts
    matplotlib ships the outlines' extreme points are on-curve points and the two
    boxes are equal (``tests/test_visual.py``).
    """
    from matplotlib.path import Path as MplPath

    v = path.vertices
    if path.codes is not None:
        v = v[(path.codes != MplPath.CLOSEPOLY) & (path.codes != MplPath.STOP)]
    (x0, y0), (x1, y1) = v.min(axis=0), v.max(axis=0)
    return float(x0), float(y0), float(x1), float(y1)


class _GlyphText:
    """One line of text drawn as glyph outlines, rebuilt only when it changes.

    Same ``get_text`` / ``set_text`` as a matplotlib ``Text``, at the cost of a
    path collection per canvas draw instead of a font layout and glyph rendering.
    """

    def __init__(
        self, ax, xy, size, *, va="center", family="monospace", weight="normal", zorder=_Z_TEXT
    ):
        self._text = ""
        self._size, self._va, self._family, self._weight = size, va, family, weight
        self.collection = _label_collection(ax, [], np.zeros((0, 2)), [], zorder)
        self.collection.set_visible(False)
        self._xy = np.array([xy], dtype=float)

    def get_text(self) -> str:
        return self._text

    def set_text(self, text: str) -> None:
        if text == self._text:
            return
        self._text = text
        c = self.collection
        c.set_visible(bool(text))  # an empty collection still costs a draw call
        if not text:
            return
        c.set_paths(
            _glyphs([text], self._size, weight=self._weight, ha="left", va=self._va,
                    family=self._family)
        )  # fmt: skip
        c.set_offsets(self._xy)
        c.set_sizes(np.ones(1))
        c.set_facecolor("k")


def _label_collection(ax, paths, offsets, colours, zorder):
    """Glyph outlines drawn at ``offsets`` (data coordinates), sized in points."""
    from matplotlib.collections import PathCollection
    from matplotlib.transforms import IdentityTransform

    # sizes = 1: a PathCollection scales its paths by sqrt(size) * dpi / 72 at draw
    # time, so outlines made in points keep their size at every dpi.
    coll = PathCollection(
        paths,
        sizes=np.ones(len(paths)),
        offsets=offsets,
        offset_transform=ax.transData,
        facecolors=colours,
        edgecolors="none",
        zorder=zorder,
    )
    coll.set_transform(IdentityTransform())  # paths in pixels after the size scaling
    ax.add_collection(coll, autolim=False)
    return coll


def _rgb(colour) -> tuple[float, float, float]:
    import matplotlib.colors as mcolors

    return mcolors.to_rgb(colour)


def _darker(colour, factor: float = 0.6) -> tuple[float, float, float]:
    r, g, b = _rgb(colour)
    return (r * factor, g * factor, b * factor)


#: Event log lines of the legend panel: characters per line, indent of continuations.
EVENT_LINE_CHARS = 44
_EVENT_INDENT = " " * 9


def _wrap_event(t: float, label: str) -> list[str]:
    """One event of the log as lines: its time, then the label wrapped (never cut)."""
    import textwrap

    return textwrap.wrap(
        f"{t:5.1f} s  {label}",
        EVENT_LINE_CHARS,
        subsequent_indent=_EVENT_INDENT,
        break_on_hyphens=False,
    ) or [f"{t:5.1f} s"]


def _clip(text: str, n: int) -> str:
    return text if len(text) <= n else text[: n - 1] + "…"


class Recorder:
    """Headless video of a :class:`MissionFigure`: mp4 with ffmpeg, else an animated gif.

    Parameters
    ----------
    figure:
        The :class:`MissionFigure` to capture (frames include its legend panel).
    path_stem:
        Output path without suffix; ``.mp4`` or ``.gif`` is added.
    every:
        Capture every ``every``-th call of :meth:`maybe_capture` (control step).
    time_step:
        Mission time between two calls, s (the Robotarium's 0.033 s).
    speed:
        Playback speed: 1 plays the mission in real time, 2 twice as fast.
    dpi:
        Resolution of the captured frames.
    max_frames:
        Frame cap of the gif (memory bound).
    """

    def __init__(
        self,
        figure: MissionFigure,
        path_stem: str | Path,
        *,
        every: int = 10,
        time_step: float = 0.033,
        speed: float = 1.0,
        dpi: int = 100,
        max_frames: int = 300,
        prefer: str = "auto",
    ) -> None:
        if speed <= 0:
            raise ValueError(f"Recorder speed must be > 0, got {speed!r}")
        self.figure = figure
        self.every = max(1, int(every))
        self.time_step = float(time_step)
        self.speed = float(speed)
        self.dpi = int(dpi)
        self.max_frames = int(max_frames)
        self._calls = 0
        self.frames_written = 0
        self._ffmpeg = shutil.which("ffmpeg") if prefer in ("auto", "mp4") else None
        if prefer == "mp4" and self._ffmpeg is None:
            raise RuntimeError("an mp4 video needs ffmpeg on the path")
        use_mp4 = self._ffmpeg is not None
        # Append (not with_suffix): stems such as "thesis-5.2" contain dots.
        stem = Path(path_stem)
        self.path = stem.with_name(stem.name + (".mp4" if use_mp4 else ".gif"))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._pipe: subprocess.Popen[bytes] | None = None
        self._gif: list = []
        self._palette: Image | None = None
        self._durations: list[int] = []

    @property
    def format(self) -> str:
        return self.path.suffix[1:]

    @property
    def frame_interval_s(self) -> float:
        """Mission time between two frames, s."""
        return self.every * self.time_step

    def pace(self) -> str:
        """How the video's time relates to the mission's, for the frame's clock line."""
        if abs(self.speed - 1.0) < 1e-9:
            return "video plays in real time"
        return f"video plays at {self.speed:g}x real time"

    def maybe_capture(self, time_s: float | None = None) -> bool:
        """Capture a frame on every ``every``-th call; returns whether it did."""
        self._calls += 1
        if (self._calls - 1) % self.every:
            return False
        self.capture(time_s)
        return True

    def capture(self, time_s: float | None = None) -> None:
        """One frame; ``time_s`` (mission time) goes on its clock line."""
        if time_s is not None:
            self.figure.set_clock(f"t = {time_s:5.1f} s   ({self.pace()})")
        rgb = self.figure.frame_rgb(self.dpi)
        if self._ffmpeg is not None:
            self._write_mp4(self._ffmpeg, rgb)
        else:
            from PIL import Image

            img = Image.fromarray(rgb)
            if self._palette is None:  # the first frame's palette serves every frame, so a
                self._palette = img.quantize(colors=255)  # colour keeps its shade throughout
            dither = getattr(Image, "Dither", Image).NONE
            self._gif.append(img.quantize(palette=self._palette, dither=dither))
            self._durations.append(self._duration_ms())
            if len(self._gif) >= self.max_frames:
                # Every other frame stays; each now covers twice the mission time.
                self._gif = self._gif[::2]
                self._durations = [2 * d for d in self._durations[::2]]
                self.every *= 2
        self.frames_written += 1

    def _duration_ms(self) -> int:
        return max(20, int(round(1000 * self.frame_interval_s / self.speed)))

    def _write_mp4(self, ffmpeg: str, rgb: np.ndarray) -> None:
        h, w = rgb.shape[:2]
        if self._pipe is None:
            fps = 1.0 / (self.frame_interval_s / self.speed)
            self._size = (w - w % 2, h - h % 2)  # yuv420p needs even sizes
            cmd = [
                ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
                "-s", f"{self._size[0]}x{self._size[1]}", "-r", f"{fps:.6f}", "-i", "-",
                "-pix_fmt", "yuv420p", "-vcodec", "libx264", str(self.path),
            ]  # fmt: skip
            self._pipe = subprocess.Popen(cmd, stdin=subprocess.PIPE)
        sw, sh = self._size
        assert self._pipe.stdin is not None  # opened with stdin=PIPE
        self._pipe.stdin.write(np.ascontiguousarray(rgb[:sh, :sw]).tobytes())

    def finish(self) -> Path:
        """Write the file and return its path."""
        if self._pipe is not None:
            assert self._pipe.stdin is not None  # opened with stdin=PIPE
            self._pipe.stdin.close()
            if self._pipe.wait() != 0:
                raise RuntimeError(f"ffmpeg failed writing {self.path}")
            self._pipe = None
        elif self._gif:
            self._gif[0].save(
                self.path,
                save_all=True,
                append_images=self._gif[1:],
                duration=self._durations,
                loop=0,
            )
        return self.path
