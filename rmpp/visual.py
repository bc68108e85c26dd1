"""The mission figure (method.md section 9, thesis 4.2) and headless recording.

Everything is drawn in arena coordinates on the Robotarium's own axes (``r.axes``
in v1, ``r._axes_handle`` in v2), so on the testbed the projector puts it on the
floor at scale.  Layers, bottom to top (all below the robot patches):

* the environment: one filled square per zone cell (each zone its own colour)
  and per obstacle cell (black), with alpha = probability, for the cells whose
  probability is above 0 only, all in one collection (zones in order, obstacles
  on top); its squares and colours are replaced in place when probabilities
  change.  Cells at probability 0 cost nothing: the real v2 ``step()`` redraws
  the canvas every 0.033 s step, and one square per cell and layer, drawn even
  at alpha 0, made every draw cost several ms (``bench/bench_mission.py``);
* waiting robots' cells, red;
* the grid (static);
* each robot's planned trajectory, dashed, updated at every replan, and the
  plan's start positions;
* a status line: stage, next goal, success probability.

Artists are created once and updated in place (``set_data``, ``set_verts``,
``set_text``); nothing is cleared or redrawn from scratch.  When the Robotarium
has no figure (v2 with ``show_figure=False``, v1 draws nothing then), a figure of
the same layout is made here and the robots are drawn as discs at frame time.

:class:`Recorder` writes the headless video: an mp4 through matplotlib's ffmpeg
writer when ``ffmpeg`` is on the path, else an animated gif with Pillow; every
``every``-th step is captured, and a gif keeps at most ``max_frames`` frames by
dropping every other one (and doubling ``every``) when it fills up.
"""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rmpp.arena import Arena
from rmpp.environment import Cell, Environment

__all__ = [
    "ZONE_COLOURS",
    "ZONE_ALPHA",
    "MissionFigure",
    "Recorder",
    "robotarium_axes",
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
OBSTACLE_COLOUR = "#000000"
#: A zone cell's alpha is this times its probability (obstacles: the probability).
ZONE_ALPHA = 0.85
WAIT_COLOUR = "#d62728"
_Z_ENV, _Z_WAIT, _Z_GRID, _Z_PLAN, _Z_START, _Z_TEXT = 0.1, 0.2, 0.3, 0.4, 0.45, 5.0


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


class MissionFigure:
    """The mission's artists on one axes, updated in place.

    Parameters
    ----------
    arena:
        The grid over the arena.
    env:
        The environment to show first.
    n_robots:
        Team size (one dashed line and one wait marker per robot).
    ax:
        The Robotarium's axes; ``None`` makes a figure of the same layout here and
        draws the robots too (:meth:`draw_robots`).
    """

    def __init__(self, arena: Arena, env: Environment, n_robots: int, ax=None) -> None:
        import matplotlib.colors as mcolors
        from matplotlib.collections import LineCollection, PolyCollection

        self.arena = arena
        self.n = int(n_robots)
        self.own_figure = ax is None
        if ax is None:
            self.figure, self.ax = _own_axes()
        else:
            self.ax, self.figure = ax, ax.figure
        ax = self.ax
        self.redraws = {"environment": 0, "plans": 0, "waiting": 0, "status": 0}
        # Layer colours in drawing order: zones b, c, ..., then the obstacles on top.
        self._layer_rgb = np.array(
            [mcolors.to_rgb(ZONE_COLOURS[k % len(ZONE_COLOURS)]) for k in range(env.n_zones)]
            + [mcolors.to_rgb(OBSTACLE_COLOUR)]
        )
        # Zones share cells: each is kept translucent enough to see the others.
        self._layer_scale = np.array([ZONE_ALPHA] * env.n_zones + [1.0])
        self._probs = np.full((env.n_zones + 1, arena.height, arena.width), np.nan)
        #: ``(layer, cell)`` of each square of :attr:`environment_patches`, in order.
        self.environment_index: list[tuple[int, Cell]] = []
        self.environment_patches = PolyCollection(
            [], edgecolors="none", linewidths=0.0, zorder=_Z_ENV
        )
        ax.add_collection(self.environment_patches, autolim=False)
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

        gx0, gx1, gy0, gy1 = arena.grid_bounds
        cw, ch = arena.cell_size
        segs = [[(gx0 + i * cw, gy0), (gx0 + i * cw, gy1)] for i in range(arena.width + 1)]
        segs += [[(gx0, gy0 + j * ch), (gx1, gy0 + j * ch)] for j in range(arena.height + 1)]
        self.grid = LineCollection(segs, colors="0.6", linewidths=0.6, zorder=_Z_GRID)
        ax.add_collection(self.grid)

        import matplotlib.pyplot as plt

        # tab10 repeats after 10 robots: larger teams get tab20, so no two share a colour
        # up to 20 (the testbed's limit).
        cmap = plt.get_cmap("tab10" if self.n <= 10 else "tab20")
        self.colours = [cmap(i % cmap.N) for i in range(self.n)]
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
        self.status = ax.text(
            gx0,
            min(gy1 + 0.01, 0.99),
            "",
            fontsize=8,
            va="bottom",
            ha="left",
            zorder=_Z_TEXT,
            family="monospace",
        )
        self._robots = None

    # -- updates --------------------------------------------------------------------------

    @property
    def layer_alphas(self) -> np.ndarray:
        """Alpha of every layer and cell, ``(n_zones + 1, H, W)`` indexed ``[k, y, x]``.

        Layer ``k < n_zones`` is zone ``k`` (``ZONE_ALPHA`` x its probability), the
        last one the obstacles (their probability).
        """
        return np.nan_to_num(self._probs) * self._layer_scale[:, None, None]

    def update_environment(self, env: Environment) -> bool:
        """Show ``env``'s probabilities; the squares are rebuilt only when they changed."""
        probs = np.concatenate(
            [np.moveaxis(env.zone_prob, 2, 0), env.obstacle_prob[None]], axis=0
        ).astype(float)
        probs = np.clip(probs, 0.0, 1.0)
        if probs.shape == self._probs.shape and np.array_equal(probs, self._probs):
            return False
        self._probs = probs
        alphas = self.layer_alphas
        # Layer-major order: zone b's squares first, the obstacles' last (on top).
        layer, ys, xs = np.nonzero(alphas > 0)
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
        colours = np.empty((layer.size, 4))
        colours[:, :3] = self._layer_rgb[layer]
        colours[:, 3] = alphas[layer, ys, xs]
        self.environment_patches.set_verts(list(verts))
        self.environment_patches.set_facecolor(colours)
        self.environment_index = [(int(k), (int(x), int(y))) for k, x, y in zip(layer, xs, ys)]
        self.redraws["environment"] += 1
        return True

    def update_plans(self, curves: Sequence[np.ndarray | None], starts: np.ndarray | None = None):
        """Dashed planned curves (``2 x m`` polylines, ``None`` hides one) and start points."""
        for line, pts in zip(self.plan_lines, curves):
            if pts is None or np.size(pts) == 0:
                line.set_data([], [])
            else:
                line.set_data(pts[0], pts[1])
        if starts is not None:
            self.start_markers.set_offsets(np.asarray(starts, dtype=float)[:2].T)
        self.redraws["plans"] += 1

    def update_waiting(self, waiting: dict[int, Cell]) -> None:
        """Mark the cells of the robots in ``waiting`` (robot -> cell) red."""
        waiting = {int(i): tuple(c) for i, c in waiting.items()}
        if waiting == self._waiting:
            return
        self._waiting = waiting
        polys = []
        for cell in waiting.values():
            x0, y0, w, h = self.arena.cell_rect(cell)
            polys.append(np.array([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]]))
        self.wait_patches.set_verts(polys)
        self.wait_patches.set_visible(bool(polys))
        self.redraws["waiting"] += 1

    def update_status(self, text: str) -> None:
        if text != self.status.get_text():
            self.status.set_text(text)
            self.redraws["status"] += 1

    def draw_robots(self, poses: np.ndarray) -> None:
        """Robots as discs with a heading tick (only on a figure made here)."""
        if not self.own_figure:
            return
        from matplotlib.collections import EllipseCollection, LineCollection

        xy = np.asarray(poses[:2].T, dtype=float)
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
                edgecolors=self.colours,
                linewidths=1.5,
                zorder=2,
            )
            ticks = LineCollection(np.stack([xy, tips], axis=1), colors="k", zorder=2.1)
            self.ax.add_collection(discs)
            self.ax.add_collection(ticks)
            self._robots = (discs, ticks)
        else:
            self._robots[0].set_offsets(xy)
            self._robots[1].set_segments(np.stack([xy, tips], axis=1))

    def save_png(self, path: str | Path, poses: np.ndarray | None = None) -> Path:
        if poses is not None:
            self.draw_robots(poses)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.figure.savefig(path, dpi=110)
        return path


class Recorder:
    """Headless video of a figure: mp4 with ffmpeg, else an animated gif.

    Parameters
    ----------
    figure:
        The matplotlib figure to capture.
    path_stem:
        Output path without suffix; ``.mp4`` or ``.gif`` is added.
    every:
        Capture every ``every``-th call of :meth:`maybe_capture`.
    fps:
        Frames per second of the output.
    dpi:
        Resolution of the captured frames.
    max_frames:
        Frame cap of the gif (memory bound).
    """

    def __init__(
        self,
        figure,
        path_stem: str | Path,
        *,
        every: int = 10,
        fps: int = 10,
        dpi: int = 60,
        max_frames: int = 300,
        prefer: str = "auto",
    ) -> None:
        self.figure = figure
        self.every = max(1, int(every))
        self.fps = int(fps)
        self.dpi = int(dpi)
        self.max_frames = int(max_frames)
        self._calls = 0
        self.frames_written = 0
        use_mp4 = prefer == "mp4" or (prefer == "auto" and shutil.which("ffmpeg") is not None)
        # Append (not with_suffix): stems such as "thesis-5.2" contain dots.
        stem = Path(path_stem)
        self.path = stem.with_name(stem.name + (".mp4" if use_mp4 else ".gif"))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = None
        self._gif: list = []
        if use_mp4:
            from matplotlib.animation import FFMpegWriter

            self._writer = FFMpegWriter(fps=self.fps)
            self._writer.setup(figure, str(self.path), dpi=self.dpi)

    @property
    def format(self) -> str:
        return self.path.suffix[1:]

    def maybe_capture(self) -> bool:
        """Capture a frame on every ``every``-th call; returns whether it did."""
        self._calls += 1
        if (self._calls - 1) % self.every:
            return False
        self.capture()
        return True

    def capture(self) -> None:
        if self._writer is not None:
            self._writer.grab_frame()
            self.frames_written += 1
            return
        from PIL import Image

        canvas = self.figure.canvas
        dpi0 = self.figure.dpi
        self.figure.set_dpi(self.dpi)
        canvas.draw()
        rgba = np.asarray(canvas.buffer_rgba())
        self.figure.set_dpi(dpi0)
        img = Image.fromarray(rgba[:, :, :3].copy()).quantize(colors=64)
        self._gif.append(img)
        self.frames_written += 1
        if len(self._gif) >= self.max_frames:
            self._gif = self._gif[::2]
            self.every *= 2

    def finish(self) -> Path:
        """Write the file and return its path."""
        if self._writer is not None:
            self._writer.finish()
        elif self._gif:
            duration = int(1000 / max(1, self.fps))
            self._gif[0].save(
                self.path, save_all=True, append_images=self._gif[1:], duration=duration, loop=0
            )
        return self.path
