"""Routes from the charger slots to a start, in waves the server's drive never blocks.

The Robotarium v2 constructor drives every robot from a random charger slot to
the script's initial conditions (``initialize``, robotarium_api.md B3).  When the
unicycle barrier holds a robot back for 150 steps the drive sends it to a random
escape waypoint, and about one such waypoint in eight parks it forever.  This
module plans the same journey as a few *waves*: in one wave some robots drive one
straight segment each while the others stand still, and every moving robot keeps
enough room that the drive's barrier never has anything to correct.  Then no
robot is ever held back, no escape waypoint is drawn, and the start is reached in
every charger draw.  :mod:`rmpp.staged_start` runs the waves through the server's
own ``initialize``.

The clearances come from the drive's barrier (``create_uni_barrier_certificate()``:
single-integrator radius r = 0.25 m at points 0.05 m ahead of each robot, gain
100; a pair constraint binds only when the points close in faster than
100 (d^2 - r^2)^3 / (2 d)).  Worst cases over both robots' headings, computed from
that inequality with the drive's speeds (at most 0.16 m/s for a driving robot,
0.2 m/s for the points of a robot turning in place):

* :data:`PASS_CLEARANCE` (0.40 m, the worst case): a robot driving past a standing
  one, along the part of its segment where it is getting closer (a robot that only
  moves away, such as one leaving a charger next to another, never triggers the
  barrier);
* :data:`TURN_CLEARANCE` (0.45 m; the worst case is 0.50 m): a robot turning in
  place (the drive's hybrid controller turns at the end of a segment) from every
  other robot;
* :data:`MOVER_CLEARANCE` (0.45 m; the worst case for a straight pass at the
  largest relative speed, 0.32 m/s, is 0.44 m): between the segments of two robots
  moving in the same wave, whatever their timing.

Below a worst case the barrier can bind for a moment in the worst alignment; it
then slows a robot or nudges one by millimetres, never for the 150 steps that
trigger an escape (``bench/bench_init_drive.py`` counts them: none).  The two
smaller clearances are what lets ten robots' starts 0.465 m apart be planned in
about ten waves.  When no plan keeps them, :func:`plan_start` tries
:data:`CLEARANCE_SCALES` (0.9, then 0.8 of each) before giving up.

A segment ends with the heading of the next segment (the robot turns there, in
place) and the last segment ends with the start heading; when the last segment
already points along the start heading the robot does not turn at its start
pose, so a start pose next to standing robots can be approached head first.

Planning is prioritized: robots are planned one after the other on a lattice of
points (spacing :data:`LATTICE_SPACING`) plus each robot's own points (straight
ahead of its charger, its start pose, points behind the start pose along the
start heading), by a breadth-first search over waves in which any lattice point
in clear sight is one wave away.  Robots planned earlier are moving obstacles;
robots not yet planned stand on their chargers.  A robot goes when no robot still
on its charger is in its way; when every remaining robot is blocked (a cycle), one
drives to a holding point by a side wall first and on to its start pose after the
others.  Then moves are pulled into earlier waves while every wave stays clear.
Up to six priority orders are tried (the first two plans found are compared) and
the plan with the fewest waves is kept; the search is deterministic, so a charger
draw always gives the same plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "PASS_CLEARANCE",
    "TURN_CLEARANCE",
    "MOVER_CLEARANCE",
    "ARENA",
    "ARENA_MARGIN",
    "LATTICE_SPACING",
    "Move",
    "StartPlan",
    "StartPlanError",
    "CLEARANCE_SCALES",
    "wave_problems",
    "plan_start",
    "approach_distance",
    "segment_distance",
]

#: m, a driving robot from a standing one while it closes in (see the module docstring).
PASS_CLEARANCE = 0.40
#: m, a robot turning in place from every other robot.
TURN_CLEARANCE = 0.45
#: m, between the segments of two robots moving in the same wave.
MOVER_CLEARANCE = 0.45
#: The arena, m: x_min, x_max, y_min, y_max.
ARENA = (-1.6, 1.6, -1.0, 1.0)
#: Factors on the clearances tried in turn when no plan keeps the previous ones.
CLEARANCE_SCALES = (1.0, 0.9, 0.8)
#: m, the planned points (but the chargers) keep this far inside the arena.
ARENA_MARGIN = 0.15
#: m, spacing of the lattice the routes are made of.
LATTICE_SPACING = 0.2
#: rad, a last segment this close to the start heading needs no turn at the start pose
#: (the drive's controller turns only beyond 0.1 rad).
ALIGNED = 0.05
#: m, below this a robot leaving a point counts as moving straight away from a robot
#: abeam of it (the robots leaving neighbouring chargers, 0.309 m apart).
_AWAY = 0.005
#: m, how far inside the arena a straight exit from a charger may end.
_EXIT_MARGIN = 0.05
#: m, lengths of the straight exits from a charger and of the last legs onto a start pose.
_EXITS = (0.3, 0.45, 0.6, 0.8, 1.0, 1.2, 1.45, 1.7)
_LAST_LEGS = (0.25, 0.4, 0.6)


class StartPlanError(ValueError):
    """No staged route was found (the caller falls back to the plain drive)."""


@dataclass(frozen=True)
class Move:
    """One robot's motion in one wave: a straight segment (or a turn in place).

    Attributes
    ----------
    robot:
        Column of the robot.
    start, end:
        (x, y) in m; equal for a turn in place.
    turns_at_end:
        Whether the robot turns in place at ``end`` (any segment but a last one
        pointing along the start heading).
    """

    robot: int
    start: tuple[float, float]
    end: tuple[float, float]
    turns_at_end: bool

    @property
    def is_turn(self) -> bool:
        return self.start == self.end


@dataclass
class StartPlan:
    """The waves from ``staging`` to ``targets`` (both 3xN poses, m and rad).

    ``waves[k]`` lists the moves of wave k; a robot not listed stands still.
    ``goals[k]`` is the 3xN pose each mover of wave k is sent to (its segment's
    end, with the heading of what follows; a robot's last move ends on its start
    pose exactly) and NaN for the robots standing still.  ``clearance_scale`` is
    the factor on the clearances the plan keeps (1 unless no plan kept them all).
    """

    staging: np.ndarray
    targets: np.ndarray
    waves: list[list[Move]] = field(default_factory=list)
    goals: list[np.ndarray] = field(default_factory=list)
    clearance_scale: float = 1.0

    @property
    def n_robots(self) -> int:
        return int(self.targets.shape[1])

    @property
    def n_waves(self) -> int:
        return len(self.waves)

    def positions(self) -> list[np.ndarray]:
        """The planned 2xN positions at the start of each wave, then at the end."""
        pos = self.staging[:2].copy()
        out = [pos.copy()]
        for wave in self.waves:
            for mv in wave:
                pos[:, mv.robot] = mv.end
            out.append(pos.copy())
        return out

    def wave_targets(self, k: int, poses: np.ndarray) -> np.ndarray:
        """The ``initialize`` targets of wave ``k`` given the robots' current ``poses``.

        Standing robots keep their current pose (already there, so the drive leaves
        them alone); movers get :attr:`goals`.
        """
        goal = self.goals[k]
        return np.where(np.isnan(goal), np.asarray(poses, dtype=float), goal)


# --------------------------------------------------------------------------- geometry

#: Scale on the three clearances while a plan is searched (plan_start lowers it when no
#: plan keeps the full ones; the plan records the scale it used).
_SCALE = [1.0]


def _clear(kind: str) -> float:
    base = {"pass": PASS_CLEARANCE, "turn": TURN_CLEARANCE, "movers": MOVER_CLEARANCE}[kind]
    return base * _SCALE[0]


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def approach_distance(a: np.ndarray, b: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Closest distance to ``q`` while a robot driving ``a -> b`` gets closer to it.

    ``a`` and ``b`` are 2xK segment ends, ``q`` 2xM points; returns KxM, m.  The
    distance along a straight segment decreases up to the closest point and
    increases after it, so this is the distance at the closest point, or infinity
    when the closest point is the start (the robot only moves away).
    """
    a = np.asarray(a, dtype=float).reshape(2, -1)
    b = np.asarray(b, dtype=float).reshape(2, -1)
    q = np.asarray(q, dtype=float).reshape(2, -1)
    d = b - a
    length = np.hypot(d[0], d[1])
    safe = np.where(length > 0, length, 1.0)
    u = d / safe
    rel = q[:, None, :] - a[:, :, None]  # 2 x K x M
    along = np.clip(u[0][:, None] * rel[0] + u[1][:, None] * rel[1], 0.0, length[:, None])
    closest = a[:, :, None] + u[:, :, None] * along[None]
    dist = np.hypot(closest[0] - q[0][None], closest[1] - q[1][None])
    return np.where((along <= _AWAY) | (length[:, None] == 0), np.inf, dist)


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points ``p`` (2xK) to the segments ``a -> b`` (2xK each), m."""
    d = b - a
    l2 = d[0] ** 2 + d[1] ** 2
    t = np.where(l2 > 0, ((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / np.where(l2 > 0, l2, 1), 0)
    t = np.clip(t, 0.0, 1.0)
    return np.hypot(a[0] + t * d[0] - p[0], a[1] + t * d[1] - p[1])


def segment_distance(a1, b1, a2, b2) -> np.ndarray:
    """Distances between segments ``a1 -> b1`` and ``a2 -> b2`` (2xK each, broadcast), m."""
    a1, b1, a2, b2 = np.broadcast_arrays(
        *(np.asarray(v, dtype=float).reshape(2, -1) for v in (a1, b1, a2, b2))
    )
    best = np.minimum(
        np.minimum(_point_segment(a1, a2, b2), _point_segment(b1, a2, b2)),
        np.minimum(_point_segment(a2, a1, b1), _point_segment(b2, a1, b1)),
    )

    def cross(o, p, q):
        return (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])

    d1, d2 = cross(a2, b2, a1), cross(a2, b2, b1)
    d3, d4 = cross(a1, b1, a2), cross(a1, b1, b2)
    crossing = (d1 * d2 < 0) & (d3 * d4 < 0)
    return np.where(crossing, 0.0, best)


# --------------------------------------------------------------------------- one wave


@dataclass
class _Wave:
    """What the other robots do in one wave: standing points and moves."""

    standing: np.ndarray  # 2 x S
    moves: list[Move]


def _standable(nodes: np.ndarray, wave: _Wave) -> np.ndarray:
    """Which ``nodes`` (2xM) a robot may stand on while ``wave``'s movers move."""
    ok = np.ones(nodes.shape[1], dtype=bool)
    for mv in wave.moves:
        a, b = np.array(mv.start).reshape(2, 1), np.array(mv.end).reshape(2, 1)
        if mv.is_turn:
            ok &= np.hypot(*(nodes - a)) >= _clear("turn")
            continue
        ok &= approach_distance(a, b, nodes)[0] >= _clear("pass")
        if mv.turns_at_end:
            ok &= np.hypot(*(nodes - b)) >= _clear("turn")
    return ok


def _moves_ok(u: np.ndarray, ends: np.ndarray, turns: np.ndarray, wave: _Wave) -> np.ndarray:
    """Which segments ``u -> ends[:, k]`` (turning at the end where ``turns``) fit ``wave``."""
    return _many_moves_ok(u.reshape(2, 1), ends, turns.reshape(1, -1), wave)[0]


def _many_moves_ok(
    starts: np.ndarray, ends: np.ndarray, turns: np.ndarray, wave: _Wave
) -> np.ndarray:
    """Which segments ``starts[:, i] -> ends[:, k]`` fit ``wave``: U x C booleans.

    ``starts`` is 2xU, ``ends`` 2xC and ``turns`` U x C (whether the segment ends
    in a turn in place).  Every pair is judged as :func:`_moves_ok` judges one
    segment, all at once (the search offers every node every node of a wave).
    """
    n_u, n_c = starts.shape[1], ends.shape[1]
    a = np.repeat(starts, n_c, axis=1)  # segment (i, k) at column i * C + k
    b = np.tile(ends, (1, n_u))
    ok = np.ones(n_u * n_c, dtype=bool)
    if wave.standing.shape[1]:
        ok &= np.all(approach_distance(a, b, wave.standing) >= _clear("pass"), axis=1)
        near = np.hypot(
            ends[0][:, None] - wave.standing[0][None], ends[1][:, None] - wave.standing[1][None]
        )
        clear_end = np.all(near >= _clear("turn"), axis=1)  # per end point
        ok &= (~turns | clear_end[None, :]).ravel()
    for mv in wave.moves:
        ma, mb = np.array(mv.start).reshape(2, 1), np.array(mv.end).reshape(2, 1)
        ok &= segment_distance(a, b, ma, mb) >= _clear("movers")
    return ok.reshape(n_u, n_c)


def _turn_ok(p: np.ndarray, wave: _Wave) -> bool:
    """Whether a robot may turn in place at ``p`` during ``wave``."""
    p = p.reshape(2, 1)
    if wave.standing.shape[1] and np.min(np.hypot(*(wave.standing - p))) < _clear("turn"):
        return False
    for mv in wave.moves:
        a, b = np.array(mv.start).reshape(2, 1), np.array(mv.end).reshape(2, 1)
        if segment_distance(p, p, a, b)[0] < _clear("movers"):
            return False
    return True


# --------------------------------------------------------------------------- one robot


def _lattice() -> np.ndarray:
    x0, x1, y0, y1 = ARENA
    m = ARENA_MARGIN
    nx = int(math.floor((x1 - x0 - 2 * m) / LATTICE_SPACING)) + 1
    ny = int(math.floor((y1 - y0 - 2 * m) / LATTICE_SPACING)) + 1
    xs = np.linspace(x0 + m, x1 - m, nx)
    ys = np.linspace(y0 + m, y1 - m, ny)
    gx, gy = np.meshgrid(xs, ys)
    return np.vstack((gx.ravel(), gy.ravel()))


def _inside(p: np.ndarray, margin: float = ARENA_MARGIN) -> np.ndarray:
    x0, x1, y0, y1 = ARENA
    m = margin - 1e-9
    return (p[0] >= x0 + m) & (p[0] <= x1 - m) & (p[1] >= y0 + m) & (p[1] <= y1 - m)


class _Schedule:
    """The waves planned so far: every robot's position and move per wave."""

    def __init__(self, start: np.ndarray):
        self.start = start.copy()  # 2 x N
        self.moves: list[dict[int, Move]] = []

    @property
    def n_waves(self) -> int:
        return len(self.moves)

    def positions(self, k: int) -> np.ndarray:
        pos = self.start.copy()
        for wave in self.moves[:k]:
            for i, mv in wave.items():
                pos[:, i] = mv.end
        return pos

    def wave_for(self, k: int, robot: int) -> _Wave:
        """Wave ``k`` as robot ``robot`` sees it (it is not in it yet)."""
        pos = self.positions(k)
        moves = self.moves[k] if k < self.n_waves else {}
        standing = [j for j in range(pos.shape[1]) if j != robot and j not in moves]
        return _Wave(pos[:, standing], list(moves.values()))

    def add(self, k: int, mv: Move) -> None:
        while len(self.moves) <= k:
            self.moves.append({})
        self.moves[k][mv.robot] = mv


def _plan_robot(
    sched: _Schedule,
    robot: int,
    start: np.ndarray,
    heading: float,
    target: np.ndarray,
    max_waves: int,
    first_wave: int = 0,
    free_start: bool = False,
) -> list[tuple[int, Move]]:
    """Moves of ``robot`` from ``start`` (facing ``heading``) to ``target`` (3,).

    ``target``'s heading NaN: any heading (a holding point; the robot turns there
    to its next segment).  The route starts at wave ``first_wave``; with
    ``free_start`` the robot may leave in any direction (it turned on arrival).

    Breadth-first over waves.  Node 0 is the start before any turn (the robot
    may only drive straight ahead or turn in place there), node 1 the start after
    a turn in place, then the exits straight ahead, the lattice, the last-leg
    points behind the target, the target (last).

    Raises
    ------
    StartPlanError
        No route within ``max_waves`` waves.
    """
    t_xy, t_th = target[:2], float(target[2])
    ahead = np.array([math.cos(heading), math.sin(heading)])
    exits = np.array([start + d * ahead for d in _EXITS]).T
    exits = exits[:, _inside(exits, _EXIT_MARGIN)]  # the corner chargers are 0.055 m in
    back = np.array([math.cos(t_th), math.sin(t_th)])
    legs = np.array([t_xy - d * back for d in _LAST_LEGS]).T
    legs = legs[:, _inside(legs)]
    lattice = _lattice()
    nodes = np.hstack(
        (start.reshape(2, 1), start.reshape(2, 1), exits, lattice, legs, t_xy.reshape(2, 1))
    )
    n_exit = exits.shape[1]
    goal = nodes.shape[1] - 1
    # the last segment into the target turns there unless it points along the start heading
    direction = np.arctan2(t_xy[1] - nodes[1], t_xy[0] - nodes[0])
    aligned_into_goal = np.abs(_wrap(direction - t_th)) <= ALIGNED
    far = np.hypot(*(nodes - t_xy.reshape(2, 1))) > 1e-9
    aligned_into_goal &= far

    n = nodes.shape[1]
    # one wave's moves between any two nodes: lengths, and whether a move into the
    # goal turns there (not when it arrives along the start heading)
    lengths = np.hypot(nodes[0][:, None] - nodes[0][None], nodes[1][:, None] - nodes[1][None])
    turn_into = np.ones((n, n), dtype=bool)
    turn_into[:, goal] = ~aligned_into_goal
    movable = np.ones((n, n), dtype=bool)  # u -> c for u >= 1: any node from 2 on but u
    movable[:, :2] = False
    np.fill_diagonal(movable, False)
    exits_only = np.zeros(n, dtype=bool)  # from node 0 (before any turn): straight ahead
    exits_only[2 : 2 + n_exit] = True
    movable[0] = exits_only

    # Per reached node: cost (moves, length) and its path as a linked list
    # (previous path, (wave, move)), so offering a node does not copy its path.
    first = 1 if free_start else 0
    nodes_in: list[int] = [first]  # the layer's nodes, in the order they were reached
    moves_of = np.array([0.0])
    length_of = np.array([0.0])
    paths: list[tuple | None] = [None]
    for k in range(first_wave, max_waves):
        wave = sched.wave_for(k, robot)
        stand = _standable(nodes, wave)
        us = np.array(nodes_in)
        # Offers to every node from every node of the layer; each node u makes at
        # most one offer to a node c (it stays on c = u, turns from 0 to 1, or drives
        # u -> c), and the cheapest offer wins, ties to the earliest-reached u.
        m_cost = np.full((len(us), n), math.inf)
        l_cost = np.full((len(us), n), math.inf)
        drive = movable[us] & (us != goal)[:, None]
        ok = np.zeros_like(drive)
        rows = np.flatnonzero(drive.any(axis=1))
        if rows.size:
            ok[rows] = drive[rows] & _many_moves_ok(
                nodes[:, us[rows]], nodes, turn_into[us[rows]], wave
            )
        m_cost[ok] = np.broadcast_to(moves_of[:, None] + 1, ok.shape)[ok]
        l_cost[ok] = (length_of[:, None] + lengths[us])[ok]
        if 0 in nodes_in and _turn_ok(nodes[:, 0], wave):
            i0 = nodes_in.index(0)
            m_cost[i0, 1], l_cost[i0, 1] = moves_of[i0] + 1, length_of[i0]
        staying = stand[us]
        m_cost[np.flatnonzero(staying), us[staying]] = moves_of[staying]
        l_cost[np.flatnonzero(staying), us[staying]] = length_of[staying]
        best_m = m_cost.min(axis=0)
        reached = np.flatnonzero(np.isfinite(best_m))
        if not reached.size:
            break
        tied = np.where(m_cost[:, reached] == best_m[reached], l_cost[:, reached], math.inf)
        winner = np.argmin(tied, axis=0)  # the first of equal offers, as a strict "<" keeps
        # The next layer lists the nodes in the order they were first offered: by the
        # first u offering, then within u its stay, its turn, its moves by node.
        first_u = np.argmax(np.isfinite(m_cost[:, reached]), axis=0)
        by_u = us[first_u]
        within = np.where(
            reached == by_u, 0, np.where((reached == 1) & (by_u == 0), 1, 2 + reached)
        )
        order = np.lexsort((within, first_u))
        new_in, new_m, new_l, new_paths = [], [], [], []
        for j in order.tolist():
            c, i = int(reached[j]), int(winner[j])
            u = nodes_in[i]
            if c == u:  # stayed
                path = paths[i]
            else:
                p = nodes[:, u]
                if c == 1:  # the turn in place at the start
                    mv = Move(robot, tuple(p), tuple(p), True)
                else:
                    end = (float(nodes[0, c]), float(nodes[1, c]))
                    mv = Move(robot, (float(p[0]), float(p[1])), end, bool(turn_into[u, c]))
                path = (paths[i], (k, mv))
            new_in.append(c)
            new_m.append(m_cost[i, c])
            new_l.append(l_cost[i, c])
            new_paths.append(path)
        nodes_in, paths = new_in, new_paths
        moves_of, length_of = np.array(new_m), np.array(new_l)
        if goal in nodes_in and _stays(sched, robot, nodes[:, goal], k + 1):
            return _unlink(paths[nodes_in.index(goal)])
    raise StartPlanError(f"no staged route for robot {robot} within {max_waves} waves")


def _unlink(path: tuple | None) -> list[tuple[int, Move]]:
    """The list of a path kept as (previous path, (wave, move)) links."""
    out = []
    while path is not None:
        path, step = path
        out.append(step)
    return out[::-1]


def _stays(sched: _Schedule, robot: int, p: np.ndarray, k0: int) -> bool:
    """Whether ``robot`` can stand at ``p`` through the waves ``k0 ..`` already planned."""
    return all(
        _standable(p.reshape(2, 1), sched.wave_for(k, robot))[0] for k in range(k0, sched.n_waves)
    )


# --------------------------------------------------------------------------- all robots


def _blocks(staging: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """``B[j, i]``: robot j, on its charger or leaving it straight ahead, is in the way of
    robot i's start pose (or of the last leg onto it): j should leave before i arrives."""
    n = staging.shape[1]
    back = targets[:2] - _LAST_LEGS[0] * np.vstack((np.cos(targets[2]), np.sin(targets[2])))
    exit_end = staging[:2] + _EXITS[1] * np.vstack((np.cos(staging[2]), np.sin(staging[2])))
    reach = _clear("turn") + 0.05
    b = np.zeros((n, n), dtype=bool)
    for pts in (targets[:2], back):
        for j in range(n):
            a = np.repeat(staging[:2, j : j + 1], n, axis=1)
            e = np.repeat(exit_end[:, j : j + 1], n, axis=1)
            b[j] |= _point_segment(pts, a, e) < reach
    np.fill_diagonal(b, False)
    return b


def _orders(staging: np.ndarray, targets: np.ndarray, tries: int) -> list[list[tuple[int, bool]]]:
    """Priority orders to try, each a list of (robot, hold first).

    A robot goes when no robot still on its charger is in its way (:func:`_blocks`);
    among those, the one furthest along its start heading first (a row of start poses
    approached head first fills from its far end).  When every remaining robot is
    blocked, the one blocking the most others drives to a holding point first.  The
    first order breaks ties by that rule, the others at random (a fixed stream: the
    same draw gives the same plan).
    """
    n = int(targets.shape[1])
    blocks = _blocks(staging, targets)
    key = targets[0] * np.cos(targets[2]) + targets[1] * np.sin(targets[2])
    g = np.random.default_rng(20261218)
    out = []
    for t in range(max(tries, 1)):
        tie = np.zeros(n) if t == 0 else g.random(n)
        remaining = list(range(n))
        order: list[tuple[int, bool]] = []
        while remaining:
            free = [i for i in remaining if not blocks[remaining, i].any()]
            if free:
                i = min(free, key=lambda i: (-round(float(key[i]), 6) + tie[i], i))
                order.append((i, False))
            else:
                i = max(remaining, key=lambda j: (int(blocks[j, remaining].sum()), tie[j], -j))
                order.append((i, True))
            remaining.remove(i)
        if order not in out:
            out.append(order)
    return out


def plan_start(
    staging: np.ndarray, targets: np.ndarray, *, tries: int = 6, max_extra_waves: int = 8
) -> StartPlan:
    """Plan the waves that bring robots from ``staging`` to ``targets`` (3xN poses each).

    Parameters
    ----------
    staging:
        Where the robots stand and face (the charger slots), m and rad.
    targets:
        The start poses (the script's initial conditions), m and rad.
    tries:
        Priority orders tried; the plan with the fewest waves (then the shortest
        routes) is kept.
    max_extra_waves:
        A robot's route may end at most this many waves after the last wave
        already planned.

    Returns
    -------
    StartPlan

    Raises
    ------
    StartPlanError
        Bad shapes or values, or no order gave a plan.
    """
    staging = np.asarray(staging, dtype=float)
    targets = np.asarray(targets, dtype=float)
    if staging.ndim != 2 or staging.shape[0] != 3 or staging.shape != targets.shape:
        raise StartPlanError(
            f"staging and targets must both be 3xN poses; got {staging.shape} and {targets.shape}"
        )
    if not (np.all(np.isfinite(staging)) and np.all(np.isfinite(targets))):
        raise StartPlanError("staging and targets must be finite")
    n = staging.shape[1]
    for scale in CLEARANCE_SCALES:
        _SCALE[0] = scale
        try:
            sched = _best_schedule(staging, targets, tries, max_extra_waves)
        finally:
            _SCALE[0] = 1.0
        if sched is not None:
            return _finish(staging, targets, sched, scale)
    raise StartPlanError(
        f"no staged start found for {n} robots in {tries} priority orders, clearances scaled "
        f"down to {CLEARANCE_SCALES[-1]}"
    )


def _best_schedule(
    staging: np.ndarray, targets: np.ndarray, tries: int, max_extra_waves: int
) -> _Schedule | None:
    best: tuple[tuple[int, float], _Schedule] | None = None
    found = 0
    for order in _orders(staging, targets, tries):
        if found >= 2:  # planning time matters on the testbed: two plans are enough to pick from
            break
        try:
            sched = _plan_order(staging, targets, order, max_extra_waves)
        except StartPlanError:
            continue
        _compact(sched)
        found += 1
        length = sum(math.dist(mv.start, mv.end) for wave in sched.moves for mv in wave.values())
        score = (sched.n_waves, length)
        if best is None or score < best[0]:
            best = (score, sched)
    return None if best is None else best[1]


def _holding_points(staging: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Lattice points where a robot can wait without blocking a charger or a start pose.

    At least :data:`TURN_CLEARANCE` from every start pose and charger, pairwise at
    least :data:`TURN_CLEARANCE` apart, chosen greedily from the side walls inwards
    (points in the middle of the arena would wall routes off).
    """
    pts = _lattice()
    others = np.hstack((staging[:2], targets[:2]))
    far = np.min(np.hypot(pts[0][:, None] - others[0], pts[1][:, None] - others[1]), axis=1)
    exit_end = staging[:2] + _EXITS[1] * np.vstack((np.cos(staging[2]), np.sin(staging[2])))
    for j in range(staging.shape[1]):  # nor in the way out of a charger
        a = np.repeat(staging[:2, j : j + 1], pts.shape[1], axis=1)
        e = np.repeat(exit_end[:, j : j + 1], pts.shape[1], axis=1)
        far = np.minimum(far, _point_segment(pts, a, e))
    pts = pts[:, far >= _clear("turn")]
    chosen: list[np.ndarray] = []
    for k in np.lexsort((np.abs(pts[1]), -np.round(np.abs(pts[0]), 6))):
        p = pts[:, k]
        if all(math.dist(p, q) >= _clear("turn") + 1e-9 for q in chosen):
            chosen.append(p)
    return np.array(chosen).T.reshape(2, -1)


def _plan_order(
    staging: np.ndarray,
    targets: np.ndarray,
    order: list[tuple[int, bool]],
    max_extra_waves: int,
) -> _Schedule:
    """Prioritized planning in ``order``: each robot drives to its start pose, or, when a
    robot not yet planned is in the way, to a holding point first and on in a second pass."""
    sched = _Schedule(staging[:2])
    holds = _holding_points(staging, targets)
    free = list(range(holds.shape[1]))
    held: list[tuple[int, int]] = []  # (robot, holding point)

    def last_wave(r: int) -> int:
        return max((k + 1 for k, w in enumerate(sched.moves) if r in w), default=0)

    def route(r, start, heading, goal, first, free_start):
        return _plan_robot(
            sched,
            r,
            start,
            heading,
            goal,
            max_waves=sched.n_waves + max_extra_waves,
            first_wave=first,
            free_start=free_start,
        )

    for r, hold in order:
        start, heading = staging[:2, r], float(staging[2, r])
        try:
            if hold:
                raise StartPlanError("held")
            path = route(r, start, heading, targets[:, r], 0, False)
        except StartPlanError:
            path = None
            near = sorted(free, key=lambda h: math.dist(holds[:, h], start))
            for h in near[:3]:
                goal = np.array([holds[0, h], holds[1, h], np.nan])
                try:
                    path = route(r, start, heading, goal, 0, False)
                except StartPlanError:
                    continue
                free.remove(h)
                held.append((r, h))
                break
            if path is None:
                raise
        for k, mv in path:
            sched.add(k, mv)
    for r, h in held:
        path = route(r, holds[:, h], 0.0, targets[:, r], last_wave(r), True)
        for k, mv in path:
            sched.add(k, mv)
    return sched


def _finish(staging: np.ndarray, targets: np.ndarray, sched: _Schedule, scale: float) -> StartPlan:
    """The plan record: non-empty waves, each mover's goal pose with its next heading."""
    waves = [sorted(w.values(), key=lambda m: m.robot) for w in sched.moves if w]
    n = staging.shape[1]
    per_robot: list[list[tuple[int, Move]]] = [[] for _ in range(n)]
    for k, wave in enumerate(waves):
        for mv in wave:
            per_robot[mv.robot].append((k, mv))
    goals = [np.full((3, n), np.nan) for _ in waves]
    for i, moves in enumerate(per_robot):
        for j, (k, mv) in enumerate(moves):
            later = [m for _, m in moves[j + 1 :] if not m.is_turn]
            if not later:
                goals[k][:, i] = targets[:, i]
                continue
            nxt = later[0]
            heading = math.atan2(nxt.end[1] - nxt.start[1], nxt.end[0] - nxt.start[0])
            goals[k][:, i] = (mv.end[0], mv.end[1], heading)
    return StartPlan(
        staging=staging.copy(),
        targets=targets.copy(),
        waves=waves,
        goals=goals,
        clearance_scale=scale,
    )


def wave_problems(positions: np.ndarray, moves: list[Move], scale: float = 1.0) -> list[str]:
    """Every clearance a wave breaks, given the 2xN positions at its start (empty: none).

    The rules of the module docstring, pair by pair: a mover against each robot
    standing still, and each pair of movers.  Used to compact a plan and by the
    tests as its invariant.  ``scale``: the factor on the clearances (a plan's
    ``clearance_scale``; while a plan is searched, the search's own).
    """
    saved = _SCALE[0]
    if scale != 1.0:
        _SCALE[0] = scale
    try:
        return _wave_problems(positions, moves)
    finally:
        _SCALE[0] = saved


def _wave_problems(positions: np.ndarray, moves: list[Move]) -> list[str]:
    out: list[str] = []
    movers = {mv.robot: mv for mv in moves}
    for mv in moves:
        if not np.allclose(positions[:, mv.robot], mv.start, atol=1e-9):
            out.append(f"robot {mv.robot} starts a move away from where it stands")
    standing = [j for j in range(positions.shape[1]) if j not in movers]
    for mv in moves:
        w = _Wave(positions[:, standing], [])
        a, b = np.array(mv.start), np.array(mv.end)
        if mv.is_turn:
            ok = _turn_ok(a, w)
        else:
            ok = bool(_moves_ok(a, b.reshape(2, 1), np.array([mv.turns_at_end]), w)[0])
        if not ok:
            out.append(
                f"robot {mv.robot}'s move {mv.start} -> {mv.end} passes too close to a "
                "robot standing still"
            )
    for x, m1 in enumerate(moves):
        for m2 in moves[x + 1 :]:
            d = segment_distance(
                np.array(m1.start), np.array(m1.end), np.array(m2.start), np.array(m2.end)
            )[0]
            if d < _clear("movers") - 1e-9:
                out.append(f"robots {m1.robot} and {m2.robot} move {d:.3f} m apart")
    return out


def _compact(sched: _Schedule) -> None:
    """Pull moves into earlier waves while every wave stays clear (fewer waves)."""
    changed = True
    while changed:
        changed = False
        sched.moves = [w for w in sched.moves if w]
        for k in range(len(sched.moves) - 1):
            for r, mv in sorted(sched.moves[k + 1].items()):
                if r in sched.moves[k]:
                    continue
                trial_k = {**sched.moves[k], r: mv}
                trial_k1 = {j: m for j, m in sched.moves[k + 1].items() if j != r}
                pos_k = sched.positions(k)
                pos_k1 = pos_k.copy()
                for j, m in trial_k.items():
                    pos_k1[:, j] = m.end
                if _wave_problems(pos_k, list(trial_k.values())) or _wave_problems(
                    pos_k1, list(trial_k1.values())
                ):
                    continue
                sched.moves[k], sched.moves[k + 1] = trial_k, trial_k1
                changed = True
