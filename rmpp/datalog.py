"""The run log: every step's poses, commands, targets, cells, grants and events.

Kept in memory while the robots move (appending is cheap) and written once at
the end (thesis 4.5: "the system stores every position of every robot and saves
the data to a file when the simulation ends"):

* ``<stem>.npz``: the arrays (``t`` (T,), ``poses`` (T, 3, N), ``commands``
  (T, 2, N), ``targets`` (T, 2, N), ``cells`` (T, N, 2), ``moving`` and
  ``waiting`` (T, N) booleans, ``stage`` (T,), ``curve_error`` (T, N): distance
  of each moving robot to its planned curve, NaN when it is not moving) plus
  ``events`` and ``summary`` as JSON text;
* ``<stem>.csv``: one row per step and robot, a table a spreadsheet opens;
* ``<stem>_summary.json``: the mission summary (mission, stages, replans, waits,
  makespan, end-of-script report counts, success probabilities, seed).

Units: seconds, metres, radians, m/s and rad/s.  On the Robotarium the files
land in the working directory and come back as the experiment's data files.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["RunLog", "save_summary", "load_run", "round_floats"]

_CSV_COLUMNS = (
    "step",
    "t_s",
    "robot",
    "x_m",
    "y_m",
    "theta_rad",
    "v_mps",
    "omega_radps",
    "target_x_m",
    "target_y_m",
    "cell_x",
    "cell_y",
    "moving",
    "waiting",
    "stage",
    "curve_error_m",
)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        items = sorted(obj) if isinstance(obj, (set, frozenset)) else obj
        return [_jsonable(v) for v in items]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    return str(obj)


@dataclass
class RunLog:
    """Per-step records of one run of ``n`` robots."""

    n: int
    t: list[float] = field(default_factory=list)
    poses: list[np.ndarray] = field(default_factory=list)
    commands: list[np.ndarray] = field(default_factory=list)
    targets: list[np.ndarray] = field(default_factory=list)
    cells: list[np.ndarray] = field(default_factory=list)
    moving: list[np.ndarray] = field(default_factory=list)
    waiting: list[np.ndarray] = field(default_factory=list)
    stage: list[int] = field(default_factory=list)
    curve_error: list[np.ndarray] = field(default_factory=list)
    events: list[dict] = field(default_factory=list)
    summary: dict = field(default_factory=dict)

    def __bool__(self) -> bool:
        # a log is a log even before its first step: ``log or RunLog(n)`` keeps it
        return True

    def __len__(self) -> int:
        return len(self.t)

    def record(
        self,
        t: float,
        poses: np.ndarray,
        commands: np.ndarray,
        targets: np.ndarray,
        cells,
        moving,
        waiting,
        stage: int,
        curve_error=None,
    ) -> None:
        """Append one control step (arrays are copied; ``curve_error`` in metres, NaN = none)."""
        self.t.append(float(t))
        self.poses.append(np.array(poses[:3, : self.n], dtype=float))
        self.commands.append(np.array(commands[:2, : self.n], dtype=float))
        self.targets.append(np.array(targets[:2, : self.n], dtype=float))
        self.cells.append(np.array(cells, dtype=np.int32).reshape(self.n, 2))
        self.moving.append(np.array(moving, dtype=bool).reshape(self.n))
        self.waiting.append(np.array(waiting, dtype=bool).reshape(self.n))
        self.stage.append(int(stage))
        err = np.full(self.n, np.nan) if curve_error is None else curve_error
        self.curve_error.append(np.array(err, dtype=float).reshape(self.n))

    def event(self, t: float, kind: str, /, **details: Any) -> None:
        """Record a mission event (grant, wait, replan, environment update, stage...).

        ``t`` and ``kind`` are positional, so a detail may be called ``kind`` too (an
        update's INSTANT/CHANGE kind): such a detail is stored as ``detail_kind``
        (likewise ``detail_t_s``), never over the event's own keys.
        """
        rec: dict[str, Any] = {"t_s": float(t), "kind": kind}
        for key, value in _jsonable(details).items():
            rec[f"detail_{key}" if key in ("t_s", "kind") else key] = value
        self.events.append(rec)

    # -- arrays ---------------------------------------------------------------------------

    def arrays(self) -> dict[str, np.ndarray]:
        n = self.n

        def stack(items, shape, dtype):
            return np.stack(items).astype(dtype) if items else np.zeros((0, *shape), dtype=dtype)

        return {
            "t": np.asarray(self.t, dtype=float),
            "poses": stack(self.poses, (3, n), float),
            "commands": stack(self.commands, (2, n), float),
            "targets": stack(self.targets, (2, n), float),
            "cells": stack(self.cells, (n, 2), np.int32),
            "moving": stack(self.moving, (n,), bool),
            "waiting": stack(self.waiting, (n,), bool),
            "stage": np.asarray(self.stage, dtype=np.int32),
            "curve_error": stack(self.curve_error, (n,), float),
        }

    # -- files ----------------------------------------------------------------------------

    def save(self, stem: str | Path) -> dict[str, Path]:
        """Write ``<stem>.npz``, ``<stem>.csv`` and ``<stem>_summary.json``; return the paths."""
        stem = Path(stem)
        stem.parent.mkdir(parents=True, exist_ok=True)
        arrays = self.arrays()
        npz = stem.with_name(stem.name + ".npz")
        # Object arrays would need pickles, which load_run (np.load with
        # allow_pickle=False) refuses; naming the keyword also keeps the arrays
        # below from ever standing for it.
        np.savez_compressed(
            npz,
            allow_pickle=False,
            **arrays,
            events=np.array(json.dumps(self.events)),
            summary=np.array(json.dumps(_jsonable(self.summary))),
        )
        csv_path = stem.with_name(stem.name + ".csv")
        with open(csv_path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(_CSV_COLUMNS)
            for k in range(len(self)):
                p, u, g = arrays["poses"][k], arrays["commands"][k], arrays["targets"][k]
                c, m, w = arrays["cells"][k], arrays["moving"][k], arrays["waiting"][k]
                e = arrays["curve_error"][k]
                for i in range(self.n):
                    writer.writerow(
                        [
                            k,
                            f"{arrays['t'][k]:.4f}",
                            i,
                            f"{p[0, i]:.5f}",
                            f"{p[1, i]:.5f}",
                            f"{p[2, i]:.5f}",
                            f"{u[0, i]:.5f}",
                            f"{u[1, i]:.5f}",
                            f"{g[0, i]:.5f}",
                            f"{g[1, i]:.5f}",
                            int(c[i, 0]),
                            int(c[i, 1]),
                            int(m[i]),
                            int(w[i]),
                            int(arrays["stage"][k]),
                            "" if np.isnan(e[i]) else f"{e[i]:.5f}",
                        ]
                    )
        summary = save_summary(self.summary, stem.with_name(stem.name + "_summary.json"))
        return {"npz": npz, "csv": csv_path, "summary": summary}


def round_floats(obj: Any, digits: int = 4) -> Any:
    """``obj`` (JSON-like) with every float rounded to ``digits`` significant digits."""
    if isinstance(obj, float):
        if not math.isfinite(obj) or obj == 0.0:
            return obj
        return round(obj, digits - 1 - math.floor(math.log10(abs(obj))))
    if isinstance(obj, dict):
        return {k: round_floats(v, digits) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [round_floats(v, digits) for v in obj]
    return obj


def save_summary(summary: dict, path: str | Path, digits: int | None = 4) -> Path:
    """Write ``summary`` as indented JSON (numpy values converted).

    Floats keep ``digits`` significant digits (a summary is read by people; the
    ``.npz`` log keeps full precision); ``digits=None`` keeps them all.
    """
    path = Path(path)
    data = _jsonable(summary)
    if digits is not None:
        data = round_floats(data, digits)
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path


def load_run(npz_path: str | Path) -> RunLog:
    """Read a log written by :meth:`RunLog.save` back into a :class:`RunLog`."""
    with np.load(npz_path, allow_pickle=False) as data:
        poses = data["poses"]
        n = poses.shape[2] if poses.ndim == 3 else 0
        log = RunLog(n)
        log.t = [float(v) for v in data["t"]]
        log.poses = list(poses)
        log.commands = list(data["commands"])
        log.targets = list(data["targets"])
        log.cells = list(data["cells"])
        log.moving = list(data["moving"])
        log.waiting = list(data["waiting"])
        log.stage = [int(v) for v in data["stage"]]
        if "curve_error" in data:
            log.curve_error = list(data["curve_error"])
        else:  # a log written before the field existed
            log.curve_error = [np.full(n, np.nan) for _ in log.t]
        log.events = json.loads(str(data["events"]))
        log.summary = json.loads(str(data["summary"]))
    return log
