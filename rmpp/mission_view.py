"""The mission figure and video of a run, as the Robotarium driver uses them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rmpp.robotarium_setup import arena_of

__all__ = ["MissionView", "make_view"]


@dataclass
class MissionView:
    """The figure and (optionally) the video of a run."""

    figure: Any  # rmpp.visual.MissionFigure
    recorder: Any = None  # rmpp.visual.Recorder

    def frame(self, poses: np.ndarray) -> None:
        if self.recorder is not None:
            self.figure.draw_robots(poses)
            self.recorder.maybe_capture()

    def close(self, poses: np.ndarray, png: str | Path | None) -> dict[str, Path]:
        out: dict[str, Path] = {}
        if self.recorder is not None:
            self.figure.draw_robots(poses)
            self.recorder.capture()
            out["video"] = self.recorder.finish()
            self.recorder = None
        if png is not None:
            out["png"] = self.figure.save_png(png, poses)
        return out


def make_view(
    robotarium: object,
    scenario,
    *,
    video: str | Path | None = None,
    every: int = 10,
    fps: int = 10,
) -> MissionView:
    """The mission figure on the Robotarium's axes (or a look-alike figure without one).

    Parameters
    ----------
    video:
        Output path without suffix for a headless video (mp4/gif), or None.
    every:
        Capture every ``every``-th control step.
    """
    from rmpp.visual import MissionFigure, Recorder, robotarium_axes

    fig = MissionFigure(
        arena_of(scenario), scenario.environment, scenario.n_robots, ax=robotarium_axes(robotarium)
    )
    rec = Recorder(fig.figure, video, every=every, fps=fps) if video is not None else None
    return MissionView(fig, rec)
