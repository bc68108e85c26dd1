"""True worlds: one realisation of the cells' zone memberships and obstacles.

The planner's probabilities (``method.md`` section 1) describe what is believed; a
:class:`TrueWorld` is what is: for every cell, whether it belongs to each zone and
whether it is an obstacle.  Evaluation draws many (:mod:`rmpp.evaluation.worlds`);
a discovery mission hides one from its robots (the scenario's ``[world]`` table)
and senses it (:mod:`rmpp.discovery`).  Pure numpy: a Robotarium bundle uses it.

A world is drawn as the planner's model assumes: each of these is an independent
Bernoulli draw with the environment's probability.  Start cells are known to be
free (a robot stands there), so they are never obstacles in a drawn world; their
zone membership is drawn like any other cell's.

World ``i`` of seed ``s`` is drawn from its own stream (``SeedSequence([s, i])``
through :func:`rmpp.seeding.make_rng`), so a world does not depend on how many
others are drawn, in which order, or on which worker.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np

from rmpp.environment import Cell, Environment
from rmpp.seeding import make_rng

__all__ = ["TrueWorld", "world_seed", "sample_world", "sample_worlds"]


@dataclass(frozen=True, eq=False)
class TrueWorld:
    """One realisation of the environment.

    Attributes
    ----------
    zone : numpy.ndarray
        ``zone[y, x, k]``: cell ``(x, y)`` belongs to zone ``k`` (bool, H x W x Nz).
    obstacle : numpy.ndarray
        ``obstacle[y, x]``: cell ``(x, y)`` is an obstacle (bool, H x W).
    index, seed : int
        Which world of which seed.
    """

    zone: np.ndarray
    obstacle: np.ndarray
    index: int = 0
    seed: int = 0

    def environment(self, like: Environment) -> Environment:
        """The world as an :class:`Environment` whose probabilities are 0 or 1."""
        return Environment(
            like.width,
            like.height,
            self.zone.astype(float),
            self.obstacle.astype(float),
            zone_names=like.zone_names,
        )

    def active_zones(self, cells: Collection[Cell], letters: Sequence[str]) -> frozenset[str]:
        """Zones that robots standing on ``cells`` really are in."""
        if not cells:
            return frozenset()
        xs = [c[0] for c in cells]
        ys = [c[1] for c in cells]
        hit = self.zone[ys, xs, :].any(axis=0)
        return frozenset(letters[k] for k in np.flatnonzero(hit).tolist())


def world_seed(seed: int, index: int) -> int:
    """The seed of world ``index`` of ``seed`` (independent streams per world)."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0])


def sample_world(
    env: Environment, seed: int, index: int, *, known_free: Collection[Cell] = ()
) -> TrueWorld:
    """Draw world ``index`` of ``seed`` from ``env``'s probabilities.

    Parameters
    ----------
    env:
        Zone and obstacle probabilities (the scenario's environment at the start).
    seed, index:
        Which world (see the module docstring).
    known_free:
        Cells that are free in every world (the robots' start cells).
    """
    rng = make_rng(world_seed(seed, index))
    zone = rng.random(env.zone_prob.shape) < env.zone_prob
    obstacle = rng.random(env.obstacle_prob.shape) < env.obstacle_prob
    for x, y in known_free:
        obstacle[y, x] = False
    return TrueWorld(zone=zone, obstacle=obstacle, index=int(index), seed=int(seed))


def sample_worlds(
    env: Environment, seed: int, n: int, *, start: int = 0, known_free: Collection[Cell] = ()
) -> list[TrueWorld]:
    """Worlds ``start .. start + n - 1`` of ``seed``."""
    return [sample_world(env, seed, i, known_free=known_free) for i in range(start, start + n)]
