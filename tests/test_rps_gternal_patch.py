"""The v2 robot patch: where it draws the robot and what colour its LED shows."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.transforms import Affine2D

from rps_compat.patch_creation.gternal_patch import GTERNALRobotPatch, gternal_patch

coord = st.floats(-2.0, 2.0, allow_nan=False)
angle = st.floats(-4 * math.pi, 4 * math.pi, allow_nan=False)
channel = st.floats(-300.0, 600.0, allow_nan=False)


@settings(max_examples=50, deadline=None)
@given(coord, coord, angle, st.lists(st.tuples(channel, channel, channel), min_size=1, max_size=4))
def test_patch_pose_and_led_match_the_body_frame_definition(x, y, th, leds):
    """The body frame points along +y (module docstring): the drawn vertices are the
    template rotated by th - pi/2 about the axle, then moved to (x, y); the LED shows
    the last colour set, each channel clipped to 0-255 and scaled to 0-1."""
    fig, ax = plt.subplots()
    try:
        data = gternal_patch()
        patch = GTERNALRobotPatch(ax, np.zeros(3), data)
        patch.set_pose(np.array([x, y, th]))
        expected = Affine2D().rotate(th - math.pi / 2).translate(x, y)
        for k, face in enumerate(data.faces):
            drawn = patch.patches[k].get_transform() - ax.transData
            np.testing.assert_allclose(
                drawn.transform(data.vertices[face]),
                expected.transform(data.vertices[face]),
                atol=1e-12,
            )
        for rgb in leds:
            patch.set_led(np.array(rgb))
        want = [min(max(v, 0.0), 255.0) / 255.0 for v in leds[-1]]
        got = patch.patches[GTERNALRobotPatch.LED_FACE_IDX].get_facecolor()
        np.testing.assert_allclose(got[:3], want, atol=1e-12)
    finally:
        plt.close(fig)
