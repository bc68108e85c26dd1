"""The sensing rule of closed-loop runs: what the robots discover about the true world.

Rule (documented in ``docs/evaluation.md``):

* Whenever the runtime records a step (at the start, after every synchronous round,
  after every asynchronous arrival), every robot looks once with the scenario's
  sensor model (:mod:`rmpp.sensor_model`; default :data:`~rmpp.sensor_model.PERFECT`):
  - the **obstacle state** of the cells within the obstacle range of its cell
    (default 1: its own cell and its 4-neighbours), and
  - the **zone membership** (every zone) of the cells within the zone range
    (default 0: the cell it stands on).
  A cell a robot is moving into counts once the robot stands on it.
* Each report updates the cell's probability by Bayes' rule (:mod:`rmpp.belief`;
  reports independent given the true world, so repeated looks accumulate).  With
  the perfect sensor every sensed value becomes 0 or 1 at the first look, so every
  cell property is discovered at most once (:func:`sense` is that rule on its own,
  the reference the Bayesian path reproduces exactly).
* All changed posteriors of one step form one :class:`~rmpp.environment.EnvironmentUpdate`.
  It is an **INSTANT CHANGE** (replan now) when it invalidates the installed plan:
  the obstacle probability of a cell on a robot's remaining path rose, or the
  plan's success probability for the current stage goal at its final cells drops;
  otherwise it is a **CHANGE** (buffered until the next replan, which also happens
  when the stage would end with it still buffered).

With the perfect sensor a robot senses a cell before it enters it (it is adjacent
first), so in a closed loop no robot drives into an obstacle; it learns a zone
cell's membership only by standing on it.  A noisy sensor can miss an obstacle
(probability ``1 - d`` per look), and then a robot may drive into it.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np

from rmpp.environment import Cell, Environment, EnvironmentUpdate
from rmpp.evaluation.worlds import TrueWorld
from rmpp.logic import Formula
from rmpp.probability import success_probability

__all__ = ["Discovery", "sense", "discovery_kind"]


@dataclass(frozen=True)
class Discovery:
    """What one step revealed: the update, and the cells it concerns."""

    update: EnvironmentUpdate
    obstacles_found: tuple[Cell, ...]  # cells found to be obstacles
    cells: tuple[Cell, ...]  # every cell with a changed property

    @property
    def label(self) -> str:
        n_obs = len(self.update.obstacle_rows)
        n_zone = len(self.update.zone_rows)
        return f"sensed {n_obs} obstacle state(s), {n_zone} zone membership(s)"


def sense(world: TrueWorld, known: Environment, cells: Sequence[Cell]) -> Discovery | None:
    """What robots standing on ``cells`` discover beyond ``known`` (None: nothing new)."""
    obstacle_rows: list[tuple[int, int, float]] = []
    zone_rows: list[tuple[int, int, int, float]] = []
    found: list[Cell] = []
    seen_obs: set[Cell] = set()
    seen_zone: set[Cell] = set()
    for c in cells:
        here: Cell = (c[0], c[1])
        for d in [here, *known.neighbours(here)]:
            if d in seen_obs:
                continue
            seen_obs.add(d)
            x, y = d
            truth = float(world.obstacle[y, x])
            if known.obstacle_prob[y, x] != truth:
                obstacle_rows.append((x, y, truth))
                if truth:
                    found.append(d)
        x, y = c
        if (x, y) in seen_zone:
            continue
        seen_zone.add((x, y))
        truth_z = world.zone[y, x, :].astype(float)
        for k in np.flatnonzero(known.zone_prob[y, x, :] != truth_z):
            zone_rows.append((x, y, int(k), float(truth_z[k])))
    if not obstacle_rows and not zone_rows:
        return None
    touched = {(x, y) for x, y, _ in obstacle_rows} | {(x, y) for x, y, _, _ in zone_rows}
    return Discovery(
        EnvironmentUpdate(zone_rows=tuple(zone_rows), obstacle_rows=tuple(obstacle_rows)),
        tuple(found),
        tuple(sorted(touched)),
    )


def discovery_kind(
    raised: Collection[Cell],
    known_before: Environment,
    known_after: Environment,
    remaining_paths: Sequence[Sequence[Cell]],
    goal: Formula | None,
    *,
    tolerance: float = 1e-12,
) -> str:
    """``"instant"`` when the discovery invalidates the installed plan, else ``"change"``.

    Stricter than :meth:`rmpp.runtime.MissionRuntime.effect_of` on purpose: what the
    robots sense is the best knowledge there is (ground truth with the perfect
    sensor, the posterior otherwise), so any drop of the plan's success probability
    replans at once (the runtime's ``update_threshold`` is for scripted or external
    updates); the kind is then given to :meth:`MissionRuntime.update`.

    Parameters
    ----------
    raised:
        Cells whose obstacle probability the update raised (perfect sensing: the
        obstacles found, :attr:`Discovery.obstacles_found`).
    remaining_paths:
        Each robot's path from its current cell on (its first cell is where it stands).
    goal:
        The current stage's goal (None before the first plan: then every discovery
        is a CHANGE, applied by the first plan).
    """
    ahead = {c for p in remaining_paths for c in p[1:]}
    if any(tuple(c) in ahead for c in raised):
        return "instant"
    if goal is None:
        return "change"
    finals = [p[-1] for p in remaining_paths]
    before = success_probability(known_before, goal, finals)
    after = success_probability(known_after, goal, finals)
    return "instant" if after < before - tolerance else "change"
