"""Getting robots off cells that turned into obstacles under them (method.md section 6).

An event may raise the obstacle probability of a cell a robot stands on above
``tau_obs``.  The planner never lets a robot enter such a cell, so before the stage
is planned again the robots on one are sent to the nearest free cell: a
breadth-first search through cells at most ``tau_obs``, around the other robots.  A
robot boxed in by robots pushes them instead, one cell each, along the shortest
route to a free cell through their cells (a convoy the supervisor orders front
first).  Routes that keep the current stage's stay guard are preferred.

Free functions over plain data (the environment, every robot's cell, the team);
:class:`rmpp.runtime.MissionRuntime` decides when to evacuate and supervises the
paths like any plan.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Collection, Sequence

from rmpp.environment import Cell, Environment
from rmpp.logic import Formula, evaluate
from rmpp.ltl.observation import observe

__all__ = ["evacuation_paths", "route_out", "stay_keeper", "stuck_robots"]


def _blocked(env: Environment, c: Cell, tau_obs: float) -> bool:
    return bool(env.obstacle_prob[c[1], c[0]] > tau_obs)


def stuck_robots(
    env: Environment, cells: Sequence[Cell], team: Sequence[int], tau_obs: float
) -> list[int]:
    """The robots of ``team`` standing on a cell whose obstacle probability exceeds
    ``tau_obs`` (a failed robot, not in the team, is never stuck: its own cells are
    obstacles by design)."""
    return [r for r in team if _blocked(env, cells[r], tau_obs)]


def stay_keeper(
    env: Environment, cells: Sequence[Cell], moving: Cell, stay: Formula | None, tau: float
) -> Callable[[Cell], bool] | None:
    """``ok(cell)``: whether ``stay`` holds with the robot on ``moving`` at ``cell``
    instead and every other robot where it stands (None: no guard to keep, or it does
    not hold now anyway).  ``cells``: every robot's cell, ``moving`` among them."""
    if stay is None:
        return None
    others = list(cells)
    others.remove(moving)
    if not evaluate(stay, observe(env, others + [moving], tau)):
        return None
    return lambda cell: evaluate(stay, observe(env, others + [cell], tau))


def route_out(
    env: Environment,
    start: Cell,
    taken: Collection[Cell],
    through: bool,
    tau_obs: float,
    keeps: Callable[[Cell], bool] | None = None,
    reserved: frozenset[Cell] = frozenset(),
) -> list[Cell] | None:
    """Shortest route from ``start`` to the nearest free usable cell (None: none).

    ``through`` False: other robots' cells (``taken``) are walls; True: the route may
    pass them (they will be pushed along it).  Cells above ``tau_obs`` and
    ``reserved`` ones (where other evacuations end) are never entered.  With
    ``keeps`` (:func:`stay_keeper`), routes whose every cell it accepts are preferred,
    so an evacuation does not break the stay guard when it need not; any route is
    taken otherwise.
    """
    for ok in (keeps, None) if keeps is not None else (None,):
        prev: dict[Cell, Cell | None] = {start: None}
        q = deque([start])
        while q:
            c = q.popleft()
            if c != start and c not in taken:
                path = [c]
                back = prev[c]
                while back is not None:
                    path.append(back)
                    back = prev[back]
                return path[::-1]
            for d in env.neighbours(c):
                if d in prev or _blocked(env, d, tau_obs) or d in reserved:
                    continue
                if d in taken and not through:
                    continue
                if ok is not None and not ok(d):
                    continue
                prev[d] = c
                q.append(d)
    return None


def evacuation_paths(
    env: Environment,
    cells: Sequence[Cell],
    team: Sequence[int],
    *,
    tau_obs: float,
    stay: Formula | None,
    tau: float,
) -> list[list[Cell]] | None:
    """Paths that take robots off cells turned into obstacles (None: nobody can move).

    A stuck robot (:func:`stuck_robots`) goes to the nearest free usable cell around
    the others; one that is boxed in by robots pushes them: along the shortest route
    to a free cell through their cells, each robot on it moves one cell on.  Robots
    no route frees stay (the caller tries again later).

    Parameters
    ----------
    env:
        The environment as known now.
    cells:
        Every robot's cell (failed robots included: they are walls).
    team:
        The robots still in the team.
    tau_obs, tau:
        The obstacle threshold and the zone activation threshold.
    stay:
        The current stage's stay guard (None: none).

    Returns
    -------
    list of list of Cell or None
        One path per robot (a robot that stays: its one cell).
    """
    stuck = stuck_robots(env, cells, team, tau_obs)
    if not stuck:
        return None
    taken = set(cells)
    paths = [[c] for c in cells]
    boxed = []
    for r in stuck:
        keeps = stay_keeper(env, cells, cells[r], stay, tau)
        route = route_out(env, cells[r], taken, False, tau_obs, keeps)
        if route is None:
            boxed.append(r)
            continue
        paths[r] = route
        taken.add(route[-1])
    who = {c: r for r, c in enumerate(cells)}
    for r in boxed:
        reserved = frozenset(taken - set(cells))
        keeps = stay_keeper(env, cells, cells[r], stay, tau)
        route = route_out(env, cells[r], taken, True, tau_obs, keeps, reserved)
        if route is None:
            continue
        chain = [who[c] for c in route[:-1]]  # every cell but the last is held
        if any(len(paths[q]) > 1 for q in chain):
            continue  # those robots already move: try again at a later decision
        for i, q in enumerate(chain):
            paths[q] = [route[i], route[i + 1]]
        taken.add(route[-1])
    if all(len(p) == 1 for p in paths):
        return None
    return paths
