"""The GTernal robot drawn as matplotlib patches (v2 ``rps.patch_creation.gternal_patch``).

The template is in the robot's body frame with the origin at the axle centre
and the robot pointing along +y; :class:`GTERNALRobotPatch` rotates it by
θ - π/2 so it points along the heading. Sizes are in metres: a tombstone body
0.102 m wide (a 0.044 m tall rectangle under a half-disc of radius 0.051 m),
two 0.008 x 0.032 m wheels and one 0.016 m square LED at the front right.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from matplotlib.patches import Polygon
from matplotlib.transforms import Affine2D

from rps_compat import _star

GT_GOLD = np.array([179, 163, 105]) / 255.0
DARK_GREY = np.array([0.2, 0.2, 0.2])

_BODY_HALF_WIDTH = 0.051
_RECT_HEIGHT = 0.044
_WHEEL_W, _WHEEL_H = 0.008, 0.032
_LED_SIDE = 0.016


@dataclass
class GTERNALPatchData:
    """Template geometry: stacked vertices, one index array per part, one RGB per part.

    Parts: 0 body, 1 left wheel, 2 right wheel, 3 LED (recoloured at run time).
    """

    vertices: np.ndarray
    faces: list[np.ndarray] = field(default_factory=list)
    colors: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


def _rect(cx: float, cy: float, w: float, h: float) -> np.ndarray:
    return np.array(
        [
            [cx - w / 2, cy - h / 2],
            [cx + w / 2, cy - h / 2],
            [cx + w / 2, cy + h / 2],
            [cx - w / 2, cy + h / 2],
        ]
    )


def gternal_patch(n_arc: int = 24) -> GTERNALPatchData:
    """Build the GTernal template (``n_arc`` points on the front arch)."""
    r = _BODY_HALF_WIDTH
    y0 = -_RECT_HEIGHT / 2
    top = y0 + _RECT_HEIGHT
    arc = np.linspace(0.0, np.pi, n_arc)
    body = np.vstack(
        ([[-r, y0], [r, y0]], np.column_stack((r * np.cos(arc), top + r * np.sin(arc))))
    )
    wx = r + _WHEEL_W / 2
    left = _rect(-wx, 0.0, _WHEEL_W, _WHEEL_H)
    right = _rect(wx, 0.0, _WHEEL_W, _WHEEL_H)
    led = _rect(0.5 * r, top + 0.3 * r, _LED_SIDE, _LED_SIDE)
    parts = [body, left, right, led]
    faces, off = [], 0
    for p in parts:
        faces.append(np.arange(off, off + len(p)))
        off += len(p)
    colors = np.vstack((GT_GOLD, DARK_GREY, DARK_GREY, np.zeros(3)))
    return GTERNALPatchData(vertices=np.vstack(parts), faces=faces, colors=colors)


class GTERNALRobotPatch:
    """The patches of one robot on ``axes``; move with :meth:`set_pose`.

    Parameters
    ----------
    axes : matplotlib.axes.Axes
    pose : array-like, shape (3,)
        Initial (x, y, θ) in m, m, rad.
    patch_data : GTERNALPatchData, optional
        Shared template (built when omitted).
    """

    LED_FACE_IDX = 3

    def __init__(self, axes, pose, patch_data: GTERNALPatchData | None = None):
        data = gternal_patch() if patch_data is None else patch_data
        self.axes = axes
        self._tf = Affine2D()
        self._led_raw: tuple[float, float, float] | None = None
        self.patches: list[Polygon] = []
        for k, face in enumerate(data.faces):
            poly = Polygon(
                data.vertices[face],
                closed=True,
                facecolor=data.colors[k],
                edgecolor="none",
                zorder=2 + (k > 0),
            )
            poly.set_transform(self._tf + axes.transData)
            axes.add_patch(poly)
            self.patches.append(poly)
        self.set_pose(pose)

    def set_pose(self, pose) -> None:
        """Move the robot to (x, y, θ) (m, m, rad)."""
        x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
        # rotate(th - pi/2) then translate(x, y), as one matrix: one invalidation
        # instead of three (the v2 simulator moves every robot's patch every step)
        c, s = math.sin(th), -math.cos(th)  # cos(th - pi/2), sin(th - pi/2)
        self._tf.set_matrix(np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]]))

    def set_led(self, rgb) -> None:
        """Colour the LED; ``rgb`` in 0-255 as on the robot."""
        raw = (float(rgb[0]), float(rgb[1]), float(rgb[2]))
        if raw != self._led_raw:  # recolouring every frame costs more than the move
            self._led_raw = raw
            r, g, b = (min(max(v, 0.0), 255.0) / 255.0 for v in raw)
            colour = (r, g, b)
            self.patches[self.LED_FACE_IDX].set_facecolor(colour)

    def remove(self) -> None:
        for p in self.patches:
            p.remove()
        self.patches = []


def __getattr__(name: str):
    # ``__all__`` (what a star import gives) depends on the importing script's
    # generation, and the official module's own imports resolve lazily: see _star.
    return _star.module_getattr(__name__, name)
