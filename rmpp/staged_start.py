"""A ``Robotarium`` whose initialization drive goes in waves the server's drive cannot block.

The v2 constructor stores the charger (staging) poses as the internal poses and
only then calls the public ``initialize(initial_conditions)`` (robotarium_api.md
B2 steps 4 and 6).  :func:`staged_start_class` subclasses the running package's
``Robotarium`` (``rps`` on the testbed, ``rps_compat`` here) with an
``initialize`` that reads those poses, plans the waves of
:mod:`rmpp.start_routes` and calls the server's own ``initialize`` once per wave
(``super().initialize(targets)``), so every motion is the server's drive; robots
standing in a wave get their current pose as target, so the drive leaves them
alone.  No robot is ever held back by the barrier, so the drive never draws a
deadlock escape waypoint (the only way it stalls).

Fallback: when the staging poses are missing or not 3xN (another server class),
or no plan is found, a single plain ``super().initialize(initial_conditions)``
runs, exactly as without this class; it never raises on its own account.

Output: one line before the waves ("Initializing N robots to initial conditions in
K waves ..."); the server's own pair of lines, which it prints on every
``initialize`` call, is kept out of the output for the waves.  v1 has
no initialization drive and ``skip_initialization`` skips ``initialize``
altogether, so neither changes.
"""

from __future__ import annotations

import contextlib
import io
import sys

import numpy as np

from rmpp.start_routes import StartPlan, StartPlanError, plan_start

__all__ = ["staged_start_class", "StagedStartInfo"]


class StagedStartInfo:
    """What the staged start did (``r.staged_start``): the plan, or why there was none."""

    def __init__(self, plan: StartPlan | None, reason: str = ""):
        self.plan = plan
        self.reason = reason
        self.wave_steps: list[int] = []

    @property
    def staged(self) -> bool:
        return self.plan is not None

    def __repr__(self) -> str:
        if self.plan is None:
            return f"StagedStartInfo(plain drive: {self.reason})"
        return (
            f"StagedStartInfo({self.plan.n_waves} waves, steps {self.wave_steps}, "
            f"clearance scale {self.plan.clearance_scale})"
        )


def _staging_of(robot: object, targets: np.ndarray) -> np.ndarray | None:
    poses = getattr(robot, "_poses", None)
    if not isinstance(poses, np.ndarray) or poses.ndim != 2 or poses.shape[0] != 3:
        return None
    if poses.shape != targets.shape or not np.all(np.isfinite(poses)):
        return None
    return np.array(poses, dtype=float)


def staged_start_class(base: type) -> type:
    """``base`` (a ``Robotarium`` class) with the staged initialization drive.

    Parameters
    ----------
    base:
        The running package's ``Robotarium``: ``rps.robotarium.Robotarium`` on the
        testbed, ``rps_compat.robotarium.Robotarium`` locally.

    Returns
    -------
    type
        A subclass named ``StagedStartRobotarium``; construct it exactly like ``base``.
        ``r.staged_start`` (:class:`StagedStartInfo`) tells what the start did.
    """

    class StagedStartRobotarium(base):
        __doc__ = f"{base.__name__} with the staged initialization drive (rmpp.staged_start)."

        def initialize(self, initial_conditions):  # noqa: D401 - the server's method name
            targets = np.asarray(initial_conditions, dtype=float)
            staging = _staging_of(self, targets) if targets.ndim == 2 else None
            plan = None
            reason = "no 3xN staging poses"
            if staging is not None:
                try:
                    plan = plan_start(staging, targets)
                except StartPlanError as exc:
                    reason = str(exc)
                except Exception as exc:  # noqa: BLE001 - never worse than the plain drive
                    reason = f"{type(exc).__name__}: {exc}"
            info = StagedStartInfo(plan, reason)
            self.staged_start = info
            if plan is None:
                print(f"staged start unavailable ({reason}); plain drive", file=sys.stderr)
                return super().initialize(initial_conditions)
            n = targets.shape[1]
            print(
                f"Initializing {n} robot{'s' if n != 1 else ''} to initial conditions in "
                f"{plan.n_waves} wave{'s' if plan.n_waves != 1 else ''} (the staged start: "
                "each wave drives the robots whose way is clear, the others wait)..."
            )
            sys.stdout.flush()
            for k in range(plan.n_waves):
                before = int(getattr(self, "_iteration", 0))
                # the server's drive, without its "Initializing ..." / "At initial
                # conditions ..." pair once per wave: the line above says it once
                with contextlib.redirect_stdout(io.StringIO()):
                    super().initialize(plan.wave_targets(k, self._poses))
                info.wave_steps.append(int(getattr(self, "_iteration", 0)) - before)
            return None

    StagedStartRobotarium.__qualname__ = StagedStartRobotarium.__name__
    return StagedStartRobotarium
