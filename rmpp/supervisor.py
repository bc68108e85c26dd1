"""Deadlock- and collision-free supervision of robots on cells (``method.md`` section 6).

Resources are cells.  Robot ``i`` follows the cell path ``paths[i]``; it stands on
``paths[i][index[i]]`` (its *current* cell), its *remaining* cells are
``R_i = paths[i][index[i] + 1:]`` and its *final* cell is ``f_i = paths[i][-1]``.

Safety (the Banker's test)
--------------------------
A state is *safe* when the robots can be ordered so that each in turn can run its
whole remaining path while every other robot stands still, robots already done
standing on their final cells.  While robot ``i`` runs, another robot ``j`` stands
on ``c_j`` if it has not run yet and on ``f_j`` if it has.  So the order must put

* ``j`` before ``i`` whenever ``c_j`` lies in ``R_i`` (``j`` must get out of the way), and
* ``i`` before ``j`` whenever ``f_j`` lies in ``R_i`` (``j`` must not park there yet).

These precedences depend on pairs of robots only, so the state is safe exactly when
the *precedence graph* they form is acyclic (the thesis's wait-for graph, with the
final-cell arcs that make "done robots sit on their final cells" exact), and a
topological order is a safe order.  Building the graph costs
``O(sum_i |R_i| + arcs)`` with cell indices; the test is a topological sort.

From a safe state the first robot of a safe order can always advance one cell and
the order stays safe (its remaining path holds no other robot, and its move only
adds arcs that leave it).  Every move shortens a path, so from a safe state the
supervisor never blocks everyone and every robot reaches the end of its path: the
guarantees of ``method.md`` section 6, whatever subset of robots it grants.

Grant selection
---------------
The thesis tries every subset (exponential).  :func:`decide_sync` and
:func:`decide_async` pick greedily: candidates in priority order (longest remaining
path first, because it bounds the makespan; ties by robot number), each kept when
its move is collision-free and keeps the tentative successor state safe.  The
tentative state keeps a topological order of its precedence graph: a one-cell
move of robot ``k`` onto ``c`` only removes arcs, except ``k -> i`` for the robots
``i`` that still need ``c``, so when those all come after ``k`` in the order the
state stays safe at the cost of one pass over them; otherwise a search limited to
the robots ordered between them and ``k`` decides, and the order is repaired
locally (Pearce and Kelly).  A refused robot is retried only when a grant may have
changed its answer (its blocker moved, or anyone moved after a "deadlock"
refusal), with the same grants as retrying everyone in every pass.  So a convoy of
``n`` robots down one corridor, whose graph has ``n^2 / 2`` arcs, costs ``O(n^2)``
per step instead of ``n^3`` (``bench/bench_supervisor.py`` section 5).
:func:`decide_exhaustive` is the thesis's all-subsets reference, kept for tests
and for measuring how often the greedy grants fewer robots.

Joint constraints (LTL stay guards)
-----------------------------------
``admissible(cells, moving)`` (see ``Admissible``) restricts which joint states
the robots may pass through, e.g. "zone d never active" when two robots on two
weak cells of d would activate it together.  With it the grant never makes a
state the predicate rejects: a synchronous round is judged by the cells after it,
an asynchronous grant by the state it starts (robots in motion hold both cells;
the predicate decides how they count).  The state with every robot at the end of
its path is not judged (the stage goal is the planner's business).  Greedy grants
could walk into a state from which every way on breaks the guard, so a grant is
kept only when :func:`find_schedule` (one robot one cell at a time, every state
safe and admissible) still finishes from the state it makes; otherwise the first
move of a schedule from the current state is granted alone.  From a state with
such a schedule the supervisor therefore always has one, never blocks everyone
for good and every robot finishes; the planner
(:func:`rmpp.ltl.plan_stage`) returns only paths that have one.  The search has a
state budget: when it is spent the greedy grant is kept (it still keeps the
guard at that step).

Collisions
----------
* Never two robots in one cell: a robot may enter only a cell that nobody holds
  after the step; two granted robots never target one cell.
* Never two robots swapping cells, and no rotation around a cycle of cells.
* Synchronous rounds (:func:`decide_sync`): with ``allow_follow=True`` (default) a
  robot may enter the cell that a robot *granted in the same round* leaves for
  another cell ("follow the leader"; the thesis's rounds, in which every robot
  advances at once and only the successor state is checked, allow it implicitly).
  A follower is only granted after its leader, so the chain always ends at a robot
  moving into a free cell and never closes into a swap or rotation.
  ``allow_follow=False`` demands that the target be free before the round (use it
  when rounds are executed by continuous robots that do not move in lockstep).
* Asynchronous grants (:func:`decide_async`): a robot mid-move holds both its source
  and its target cell until it reports arrival; a request is granted only when the
  target is held by nobody.  For safety a mid-move robot counts as already standing
  on its target (its move is committed).

Unsafe states
-------------
A start state can be unsafe (e.g. two robots whose final cells lie on each other's
paths).  Every decision carries ``safe`` and, when unsafe, a ``cycle`` of robots
whose precedences contradict each other; the supervisor then grants nothing and the
caller must replan.  :func:`repair_paths` first tries the cheap fix for identical
robots: exchange the tails of two crossing paths at a shared cell (the set of final
cells and the total length stay the same).
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import Literal

from rmpp.environment import Cell

__all__ = [
    "Admissible",
    "Decision",
    "Schedule",
    "Safety",
    "Wait",
    "WaitReason",
    "check_safety",
    "decide_async",
    "decide_exhaustive",
    "decide_sync",
    "find_schedule",
    "repair_paths",
    "validate_paths",
]

WaitReason = Literal["occupied", "claimed", "swap", "deadlock", "guard", "unsafe_state"]
"""Why a robot waits.

``occupied``: its next cell is held by ``blocker`` (standing, or mid-move).
``claimed``: ``blocker`` was granted that cell this step.
``swap``: ``blocker`` is moving into this robot's cell from the one it wants.
``deadlock``: moving now would make the state unsafe; ``blocker`` is the next robot
on the cycle of precedences the move would close.
``guard``: the move would break the caller's admissibility predicate (an LTL
stay guard), or lead where no schedule keeps it.
``unsafe_state``: the state itself is unsafe; nothing is granted (replan).
"""

Admissible = Callable[[Sequence[Cell], Mapping[int, Cell]], bool]
"""``admissible(cells, moving) -> bool``: may the robots be in this joint state?

``cells[r]`` is the cell robot ``r`` stands on (a robot in motion: the cell it
leaves), ``moving`` maps each robot in motion to its target (it holds both).
"""


@dataclass(frozen=True)
class Wait:
    """A robot that asked for its next cell and did not get it."""

    robot: int
    cell: Cell  # the cell it wanted
    blocker: int | None  # the robot in its way (None: no single robot)
    reason: WaitReason

    def to_dict(self) -> dict:
        return {
            "robot": self.robot,
            "cell": list(self.cell),
            "blocker": self.blocker,
            "reason": self.reason,
        }


@dataclass(frozen=True)
class Safety:
    """Result of the Banker's test on one state.

    ``order`` is a safe execution order (all robots) when ``safe``; otherwise
    ``cycle`` lists robots whose precedences form a cycle (``cycle[i]`` must run
    before ``cycle[i + 1]``, and the last before the first).
    """

    safe: bool
    order: tuple[int, ...] = ()
    cycle: tuple[int, ...] = ()


@dataclass(frozen=True)
class Decision:
    """What the supervisor allows in one step.

    Attributes
    ----------
    granted:
        Robots that may advance to their next cell now, in grant order.
    targets:
        ``targets[robot]`` is the cell a granted robot moves into.
    waits:
        One :class:`Wait` per robot that wanted to move and may not.
    safe:
        Whether the state the decision was taken in is safe.  ``False`` means
        nothing is granted and the caller must replan (see ``cycle``).
    cycle:
        When unsafe: robots whose precedences contradict each other.
    """

    granted: tuple[int, ...]
    targets: dict[int, Cell] = field(default_factory=dict)
    waits: tuple[Wait, ...] = ()
    safe: bool = True
    cycle: tuple[int, ...] = ()

    @property
    def waiting(self) -> tuple[int, ...]:
        return tuple(w.robot for w in self.waits)

    def blockers(self) -> dict[int, int | None]:
        """``{waiting robot: robot blocking it}``."""
        return {w.robot: w.blocker for w in self.waits}

    def to_dict(self) -> dict:
        return {
            "granted": list(self.granted),
            "targets": {str(r): list(c) for r, c in self.targets.items()},
            "waits": [w.to_dict() for w in self.waits],
            "safe": self.safe,
            "cycle": list(self.cycle),
        }


# --------------------------------------------------------------------------- input


def validate_paths(
    paths: Sequence[Sequence[Cell]],
    index: Sequence[int] | None = None,
    moving: Collection[int] = (),
) -> None:
    """Check a supervisor input once, at the boundary; raise ``ValueError`` if bad.

    Paths must be non-empty, consecutive cells 4-adjacent (a repeated cell, i.e. a
    wait, is not allowed: waits are the supervisor's business), indices inside their
    paths, mid-move robots not at their path end, and no two robots holding one cell.
    """
    n = len(paths)
    if index is None:
        index = [0] * n
    if len(index) != n:
        raise ValueError(f"index has {len(index)} entries for {n} paths")
    held: dict[Cell, int] = {}
    for r, path in enumerate(paths):
        if len(path) == 0:
            raise ValueError(f"path of robot {r} is empty")
        for a, b in zip(path, path[1:]):
            if abs(a[0] - b[0]) + abs(a[1] - b[1]) != 1:
                raise ValueError(f"path of robot {r}: {a} -> {b} is not a move to a 4-neighbour")
        k = index[r]
        if not 0 <= k < len(path):
            raise ValueError(f"index {k} of robot {r} outside its path of {len(path)} cells")
        cells = [path[k]]
        if r in moving:
            if k + 1 >= len(path):
                raise ValueError(f"robot {r} is mid-move but at the end of its path")
            cells.append(path[k + 1])
        for c in cells:
            if c in held:
                raise ValueError(f"robots {held[c]} and {r} both hold cell {c}")
            held[c] = r


# --------------------------------------------------------------------------- graph


class _Graph:
    """Precedence graph of one (tentative) state, updated one robot at a time.

    ``succ[a]`` holds ``b`` when ``a`` must finish before ``b``.  Every arc depends
    only on the data of its two end robots, so moving robot ``k`` changes only the
    arcs incident to ``k``: :meth:`arcs_of` recomputes them from the cell indices.
    """

    def __init__(self, paths: Sequence[Sequence[Cell]], pos: list[int]):
        self.paths = paths
        self.pos = pos  # index of each robot's (virtual) current cell
        n = len(paths)
        self.need: dict[Cell, dict[int, int]] = {}  # cell -> {robot: times in R_robot}
        self.cur: dict[Cell, int] = {}
        self.final: dict[Cell, list[int]] = {}
        for r, path in enumerate(paths):
            self.cur[path[pos[r]]] = r
            self.final.setdefault(path[-1], []).append(r)
            for c in path[pos[r] + 1 :]:
                d = self.need.setdefault(c, {})
                d[r] = d.get(r, 0) + 1
        self.succ: list[set[int]] = [set() for _ in range(n)]
        self.pred: list[set[int]] = [set() for _ in range(n)]
        for j, path in enumerate(paths):
            for i in self.need.get(path[pos[j]], ()):
                if i != j:  # c_j in R_i: j before i
                    self.succ[j].add(i)
                    self.pred[i].add(j)
            for i in self.need.get(path[-1], ()):
                if i != j:  # f_j in R_i: i before j
                    self.succ[i].add(j)
                    self.pred[j].add(i)

    def arcs_of(self, k: int, kpos: int) -> tuple[set[int], set[int]]:
        """(successors, predecessors) of ``k`` if it stood at ``paths[k][kpos]``."""
        path = self.paths[k]
        c_k, f_k = path[kpos], path[-1]
        out: set[int] = set()
        inn: set[int] = set()
        for i in self.need.get(c_k, ()):
            if i != k:
                out.add(i)
        for i in self.need.get(f_k, ()):
            if i != k:
                inn.add(i)
        cur, final = self.cur, self.final
        for c in path[kpos + 1 :]:
            j = cur.get(c)
            if j is not None and j != k:
                inn.add(j)
            for j in final.get(c, ()):
                if j != k:
                    out.add(j)
        return out, inn

    def closes_cycle(self, k: int, out: set[int], inn: set[int]) -> int | None:
        """If ``k`` with these arcs lies on a cycle, the successor that starts it.

        The rest of the graph is acyclic, so any cycle runs through ``k``: search
        from ``k``'s new successors for one of its new predecessors.
        """
        if not out or not inn:
            return None
        if out & inn:
            return min(out & inn)
        # one search from all new successors at once; each node remembers which
        # successor reached it first, so the blocker can still be named
        succ = self.succ
        origin: dict[int, int] = {k: k}
        stack: list[int] = []
        for start in sorted(out, reverse=True):
            origin[start] = start
            stack.append(start)
        while stack:
            a = stack.pop()
            for b in succ[a]:
                if b in inn:
                    return origin[a]
                if b not in origin:
                    origin[b] = origin[a]
                    stack.append(b)
        return None

    def move(self, k: int, kpos: int, out: set[int], inn: set[int]) -> None:
        """Commit robot ``k`` to ``paths[k][kpos]`` with its new arcs."""
        path = self.paths[k]
        old = self.pos[k]
        if self.cur.get(path[old]) == k:
            del self.cur[path[old]]
        self.cur[path[kpos]] = k
        for c in path[old + 1 : kpos + 1]:
            d = self.need[c]
            d[k] -= 1
            if d[k] == 0:
                del d[k]
        self.pos[k] = kpos
        for b in self.succ[k]:
            self.pred[b].discard(k)
        for a in self.pred[k]:
            self.succ[a].discard(k)
        self.succ[k] = set(out)
        self.pred[k] = set(inn)
        for b in out:
            self.pred[b].add(k)
        for a in inn:
            self.succ[a].add(k)

    def topological(self) -> Safety:
        n = len(self.paths)
        indeg = [len(p) for p in self.pred]
        ready = sorted(r for r in range(n) if indeg[r] == 0)
        order: list[int] = []
        # a heap keeps the order deterministic (smallest ready robot first)
        heapq.heapify(ready)
        while ready:
            a = heapq.heappop(ready)
            order.append(a)
            for b in self.succ[a]:
                indeg[b] -= 1
                if indeg[b] == 0:
                    heapq.heappush(ready, b)
        if len(order) == n:
            return Safety(True, order=tuple(order))
        return Safety(False, cycle=self._find_cycle({r for r in range(n) if indeg[r] > 0}))

    def _find_cycle(self, left: set[int]) -> tuple[int, ...]:
        # every robot left after Kahn's algorithm has a predecessor left: walk back
        a = min(left)
        seen: dict[int, int] = {}
        walk: list[int] = []
        while a not in seen:
            seen[a] = len(walk)
            walk.append(a)
            a = min(p for p in self.pred[a] if p in left)
        cyc = walk[seen[a] :]
        return tuple(reversed(cyc))


class _Tentative:
    """The precedence graph of the tentative successor state, for the grant loop.

    The arcs are not stored: ``succ(a)`` is read off ``need``, which for every
    cell a robot stands on, steps into next or ends on says which robots still
    have it on their remaining paths (and the last index where they do).  A
    topological order ``rank`` is kept instead.  A one-cell move of robot ``k``
    onto ``c`` only removes arcs, except ``k -> i`` for the robots ``i`` that
    still need ``c``: when they all come after ``k`` in ``rank`` the order stays
    topological and no cycle can close, at the cost of one pass over
    ``need[c]``.  Otherwise a search from those ``i`` restricted to robots
    ranked before ``k`` decides whether one of them reaches ``k`` (a cycle), and
    a granted move reorders the robots between them and ``k``.  So a convoy of ``n`` robots down one
    corridor costs ``O(n)`` per grant instead of a search over its ``O(n^2)``
    arcs.
    """

    def __init__(self, paths: Sequence[Sequence[Cell]], pos: list[int]):
        self.paths = paths
        self.pos = pos
        n = len(paths)
        self.cur: dict[Cell, int] = {paths[r][pos[r]]: r for r in range(n)}
        final: dict[Cell, list[int]] = {}
        for r, path in enumerate(paths):
            final.setdefault(path[-1], []).append(r)
        # cells whose needers are asked for: where robots stand and step next
        asked = set(self.cur)
        asked.update(p[k + 1] for p, k in zip(paths, pos) if k + 1 < len(p))
        need: dict[Cell, dict[int, int]] = {c: {} for c in asked}
        # fin_on[r]: the robots j whose final cell lies on r's remaining path
        # (r before j)
        self.final = final
        marks = asked | set(final)
        self.fin_on: list[list[int]] = [[] for _ in range(n)]
        for r, path in enumerate(paths):
            k = pos[r]
            if k + 1 >= len(path):
                continue
            last = dict(zip(path[k + 1 :], range(k + 1, len(path))))  # last visits
            fin = self.fin_on[r]
            for c in marks.intersection(last):
                d = need.get(c)
                if d is not None:
                    d[r] = last[c]
                js = final.get(c)
                if js is not None:
                    fin.extend(js)
            fin.remove(r)  # its own final cell ends its remaining path
        self.need = need
        self.rank: list[int] = []
        self.at: list[int] = []

    def succ(self, a: int) -> list[int]:
        """Robots that must finish after ``a``."""
        out = list(self.need[self.paths[a][self.pos[a]]])
        if a in self.need[self.paths[a][self.pos[a]]]:
            out.remove(a)
        out.extend(self.fin_on[a])
        return out

    def order(self) -> bool:
        """Compute ``rank`` (a topological order, Kahn); False when there is a cycle."""
        n = len(self.paths)
        succs = [self.succ(a) for a in range(n)]
        indeg = [0] * n
        for out in succs:
            for b in out:
                indeg[b] += 1
        ready = [a for a in range(n) if indeg[a] == 0]
        at: list[int] = []
        while ready:
            a = ready.pop()
            at.append(a)
            for b in succs[a]:
                indeg[b] -= 1
                if indeg[b] == 0:
                    ready.append(b)
        if len(at) < n:
            return False
        rank = [0] * n
        for i, a in enumerate(at):
            rank[a] = i
        self.rank = rank
        self.at = at  # at[i]: the robot ranked i
        return True

    def advance(self, k: int) -> int | None:
        """Move ``k`` one cell on if that keeps the graph acyclic.

        Returns None when it moved, else the robot that starts the cycle the move
        would close (``k`` must finish before it, and it before ``k``).
        """
        path = self.paths[k]
        old = self.pos[k]
        src, c = path[old], path[old + 1]
        d = self.need[c]
        rank = self.rank
        rk = rank[k]
        late = [i for i in d if rank[i] < rk and i != k]
        # the move: k stands on c, and c leaves R_k if this was its last visit
        last = d.get(k)
        if self.cur.get(src) == k:
            del self.cur[src]
        self.cur[c] = k
        self.pos[k] = old + 1
        if last == old + 1:
            del d[k]
            gone = self.final.get(c)
            if gone:  # f_j no longer on k's remaining path: no arc k -> j
                fin = self.fin_on[k]
                for j in gone:
                    if j != k:
                        fin.remove(j)
        if not late:
            return None
        # a cycle needs a path from some i in ``late`` back to k; the order is
        # topological apart from the arcs k -> late, so it runs below rank[k]
        origin: dict[int, int] = {}
        stack: list[int] = []
        for i in sorted(late, reverse=True):
            origin[i] = i
            stack.append(i)
        while stack:
            a = stack.pop()
            for b in self.succ(a):
                if b == k:  # undo the move
                    self.pos[k] = old
                    del self.cur[c]
                    self.cur[src] = k
                    if last == old + 1:
                        d[k] = last
                        self.fin_on[k].extend(j for j in self.final.get(c, ()) if j != k)
                    return origin[a]
                if b not in origin and rank[b] < rk:
                    origin[b] = origin[a]
                    stack.append(b)
        # No cycle.  Robots reached from ``late`` (all ranked between the first
        # of them and k) move after the others of that window, k included, in
        # their own order: an arc from a reached robot leads to a reached one
        # or beyond k, so the order stays topological (Pearce and Kelly's
        # local reordering).
        lb = min(rank[i] for i in late)
        window = self.at[lb : rk + 1]
        new = [a for a in window if a not in origin] + [a for a in window if a in origin]
        self.at[lb : rk + 1] = new
        for i, a in enumerate(new, lb):
            rank[a] = i
        return None


def _virtual_positions(
    paths: Sequence[Sequence[Cell]], index: Sequence[int], moving: Collection[int]
) -> list[int]:
    return [index[r] + (1 if r in moving else 0) for r in range(len(paths))]


def check_safety(
    paths: Sequence[Sequence[Cell]],
    index: Sequence[int] | None = None,
    moving: Collection[int] = (),
) -> Safety:
    """Banker's test of a state.

    Parameters
    ----------
    paths:
        One cell path per robot (start first).
    index:
        Position of each robot on its path (default: all at their first cell).
    moving:
        Robots mid-move from ``paths[r][index[r]]`` to the next cell; they count as
        standing on the next cell (their move is committed).

    Returns
    -------
    Safety
        ``safe`` with a safe ``order``, or unsafe with a precedence ``cycle``.
    """
    if index is None:
        index = [0] * len(paths)
    g = _Graph(paths, _virtual_positions(paths, index, set(moving)))
    return g.topological()


# --------------------------------------------------------------------------- grants


def _priority(paths: Sequence[Sequence[Cell]], pos: Sequence[int], robots: Iterable[int]):
    # longest remaining path first: the robot with the most to do bounds the makespan
    return sorted(robots, key=lambda r: (-(len(paths[r]) - 1 - pos[r]), r))


def _greedy(
    paths: Sequence[Sequence[Cell]],
    index: Sequence[int],
    moving: Collection[int],
    candidates: Iterable[int],
    *,
    allow_follow: bool,
    admissible: Admissible | None = None,
    transit: bool = False,
) -> Decision:
    n = len(paths)
    moving = set(moving)
    vpos = _virtual_positions(paths, index, moving)
    g = _Tentative(paths, list(vpos))
    cands = [r for r in candidates if r not in moving and index[r] + 1 < len(paths[r])]
    if not g.order():
        base = _Graph(paths, list(vpos)).topological()  # names the cycle
        waits = tuple(Wait(r, paths[r][index[r] + 1], None, "unsafe_state") for r in sorted(cands))
        return Decision((), {}, waits, safe=False, cycle=base.cycle)

    # physical holders: everyone's current cell, plus the target of a mid-move robot
    holder: dict[Cell, int] = {}
    for r in range(n):
        holder[paths[r][index[r]]] = r
        if r in moving:
            holder[paths[r][index[r] + 1]] = r
    claimed: dict[Cell, int] = {}
    granted: list[int] = []
    targets: dict[int, Cell] = {}
    last: dict[int, Wait] = {}
    admits = None if admissible is None else _Admits(paths, index, moving, admissible, transit)
    # Passes in priority order until one grants nobody.  A refusal that a later
    # grant cannot lift ("claimed", "swap", "occupied" by a robot that stays) is
    # not retried: a robot waiting for the cell robot j holds is retried once j
    # has been granted (in the same pass when j came first), "deadlock" and
    # "guard" refusals after every pass that granted someone.  The grants are
    # those of retrying every waiting robot in every pass, without its
    # quadratic cost in a convoy.
    rank = {r: i for i, r in enumerate(_priority(paths, index, cands))}
    behind: dict[int, list[int]] = {}  # j -> robots waiting for the cell j holds
    queue = [(rank[r], r) for r in rank]
    heapq.heapify(queue)
    while queue:
        retry: set[int] = set()  # refused for a reason a grant may lift
        later: set[int] = set()  # freed by a grant after them in this pass
        progress = False
        while queue:
            pk, k = heapq.heappop(queue)
            src = paths[k][index[k]]
            tgt = paths[k][index[k] + 1]
            w = None
            if tgt in claimed:
                w = Wait(k, tgt, claimed[tgt], "claimed")
            elif tgt in holder:
                j = holder[tgt]
                if j not in targets:
                    w = Wait(k, tgt, j, "occupied")
                    if allow_follow:
                        behind.setdefault(j, []).append(k)
                elif targets[j] == src:
                    w = Wait(k, tgt, j, "swap")
                elif not allow_follow:
                    w = Wait(k, tgt, j, "occupied")
            if w is None and admits is not None and not admits.test(k):
                w = Wait(k, tgt, None, "guard")
                retry.add(k)
            if w is None:
                blocker = g.advance(k)
                if blocker is not None:
                    w = Wait(k, tgt, blocker, "deadlock")
                    retry.add(k)
                else:
                    granted.append(k)
                    targets[k] = tgt
                    claimed[tgt] = k
                    last.pop(k, None)
                    progress = True
                    if admits is not None:
                        admits.grant(k)
                    for f in behind.pop(k, ()):
                        if rank[f] > pk:
                            heapq.heappush(queue, (rank[f], f))
                        else:
                            later.add(f)
            if w is not None:
                last[k] = w
        if not progress:
            break
        queue = [(rank[r], r) for r in retry | later]
        heapq.heapify(queue)
    waits = tuple(last[k] for k in sorted(last))
    return Decision(tuple(granted), targets, waits, safe=True)


class _Admits:
    """The admissibility test of a grant: the joint cells it leads to (see ``Admissible``).

    Synchronous rounds: the cells after the round.  Asynchronous grants: the cells
    robots stand on (a moving robot: its source) with every robot in motion, old
    and new, and its target.  The state where every robot has reached the end of
    its path is the goal's business, not the guard's, and is not tested: a round
    that ends there, or the one grant whose arrival ends there.
    """

    def __init__(self, paths, index, moving: set[int], admissible: Admissible, transit: bool):
        self.paths = paths
        self.index = index
        self.admissible = admissible
        self.cells = [p[k] for p, k in zip(paths, index)]
        self.moving = {r: paths[r][index[r] + 1] for r in moving}
        self.transit = transit
        self.granted: list[int] = []
        self.left = sum(1 for p, k in zip(paths, index) if k + 1 < len(p))  # not at the end

    def test(self, k: int) -> bool:
        tgt = self.paths[k][self.index[k] + 1]
        ends = tgt == self.paths[k][-1] and self.index[k] + 2 == len(self.paths[k])
        if self.transit:
            if ends and not self.moving and self.left == 1:
                return True  # its arrival is the end of every path
            return bool(self.admissible(self.cells, {**self.moving, k: tgt}))
        if ends and self.left == 1:
            return True
        cells = list(self.cells)
        cells[k] = tgt
        return bool(self.admissible(cells, {}))

    def grant(self, k: int) -> None:
        tgt = self.paths[k][self.index[k] + 1]
        if self.transit:
            self.moving[k] = tgt
        else:
            self.cells[k] = tgt
        if self.index[k] + 2 == len(self.paths[k]):
            self.left -= 1


def decide_sync(
    paths: Sequence[Sequence[Cell]],
    index: Sequence[int],
    *,
    allow_follow: bool = True,
    admissible: Admissible | None = None,
    max_states: int = 20000,
) -> Decision:
    """Grant one synchronous round: every granted robot advances one cell.

    Parameters
    ----------
    paths, index:
        The robots' paths and positions on them (see :func:`check_safety`).
    allow_follow:
        Whether a robot may enter a cell that a robot granted in the same round
        leaves (never a swap).  See the module docstring.
    admissible:
        ``admissible(cells, moving) -> bool`` on the cells after the round
        (``moving`` empty), e.g. an LTL stay guard; a round it rejects is never
        granted (the module docstring says what else changes).
    max_states:
        Budget of the schedule search behind ``admissible`` (:func:`find_schedule`).

    Returns
    -------
    Decision
        Granted robots keep the successor state safe; robots at the end of their
        paths neither move nor wait.
    """
    return _decide(
        paths,
        index,
        (),
        range(len(paths)),
        allow_follow=allow_follow,
        admissible=admissible,
        transit=False,
        max_states=max_states,
    )


def decide_async(
    paths: Sequence[Sequence[Cell]],
    index: Sequence[int],
    moving: Collection[int],
    requests: Iterable[int],
    *,
    admissible: Admissible | None = None,
    max_states: int = 20000,
) -> Decision:
    """Grant asynchronous requests.

    Parameters
    ----------
    paths, index:
        The robots' paths and positions; a mid-move robot's index is its source.
    moving:
        Robots travelling from ``paths[r][index[r]]`` to ``paths[r][index[r] + 1]``:
        they hold both cells until they arrive.
    requests:
        Idle robots asking for their next cell.
    admissible:
        ``admissible(cells, moving) -> bool`` on the state the grants make:
        ``cells`` where robots stand (a robot in motion: its source), ``moving``
        every robot in motion, old and new, with its target.  A grant it rejects
        is never made.
    max_states:
        Budget of the schedule search behind ``admissible`` (:func:`find_schedule`).

    Returns
    -------
    Decision
        The granted requests start moving (the caller adds them to ``moving``).
    """
    return _decide(
        paths,
        index,
        moving,
        requests,
        allow_follow=False,
        admissible=admissible,
        transit=True,
        max_states=max_states,
    )


# --------------------------------------------------------------------------- guards


@dataclass(frozen=True)
class Schedule:
    """Result of :func:`find_schedule`.

    ``found`` is True with ``moves`` (the robot that advances one cell at each
    step, in order), False when no such schedule exists, None when the search
    gave up after ``states`` states without deciding.
    """

    found: bool | None
    moves: tuple[int, ...] = ()
    states: int = 0


def find_schedule(
    paths: Sequence[Sequence[Cell]],
    index: Sequence[int] | None = None,
    admissible: Admissible | None = None,
    *,
    transit: bool = False,
    max_states: int = 20000,
) -> Schedule:
    """A schedule that moves one robot one cell at a time to the end of every path.

    Every state it passes through is safe (Banker's test), no robot enters a cell
    another one stands on, and every state but the last (every robot at the end
    of its path) is ``admissible``: with ``transit=False`` the cells after each
    move; with ``transit=True`` the cells during it (the mover holding its source
    and its target, as an asynchronous robot does), which the caller's predicate
    judges conservatively.  A depth-first search over the index vectors, the
    robot that moved last tried first (one robot at a time crossing a zone),
    then the longest remaining path; states found to lead nowhere are not
    visited twice.

    Parameters
    ----------
    paths, index:
        As for :func:`check_safety` (default: every robot at its first cell).
    admissible:
        ``admissible(cells, moving) -> bool`` (see ``Admissible``); None: every
        state is admissible (then a schedule exists iff the state is safe).
    transit:
        Test the state during each move (True) or after it (False).
    max_states:
        Give up (``found=None``) after expanding this many states.
    """
    n = len(paths)
    start = tuple(index) if index is not None else (0,) * n
    ends = tuple(len(p) - 1 for p in paths)
    if not check_safety(paths, start).safe:
        return Schedule(False)
    dead: set[tuple[int, ...]] = set()
    moves: list[int] = []
    stack: list[tuple[tuple[int, ...], list[int]]] = [(start, _order_tried(paths, start, None))]
    expanded = 1
    while stack:
        state, todo = stack[-1]
        if state == ends:
            return Schedule(True, tuple(moves), expanded)
        nxt = None
        while todo:
            r = todo.pop(0)
            cand = state[:r] + (state[r] + 1,) + state[r + 1 :]
            if cand in dead or not _move_ok(paths, state, r, cand, ends, admissible, transit):
                continue
            nxt = (r, cand)
            break
        if nxt is None:
            dead.add(state)
            stack.pop()
            if moves:
                moves.pop()
            continue
        expanded += 1
        if expanded > max_states:
            return Schedule(None, (), expanded)
        r, cand = nxt
        moves.append(r)
        stack.append((cand, _order_tried(paths, cand, r)))
    return Schedule(False, (), expanded)


def _order_tried(paths, state, last_moved: int | None) -> list[int]:
    rest = [r for r in range(len(paths)) if state[r] + 1 < len(paths[r])]
    order = _priority(paths, state, rest)
    if last_moved in rest:
        order.remove(last_moved)
        order.insert(0, last_moved)
    return order


def _move_ok(paths, state, r, cand, ends, admissible, transit) -> bool:
    tgt = paths[r][cand[r]]
    cells = [p[k] for p, k in zip(paths, state)]
    if tgt in cells:
        return False
    if not check_safety(paths, cand).safe:
        return False
    if admissible is None or cand == ends:
        return True
    if transit:
        return bool(admissible(cells, {r: tgt}))
    cells[r] = tgt
    return bool(admissible(cells, {}))


def _decide(
    paths: Sequence[Sequence[Cell]],
    index: Sequence[int],
    moving: Collection[int],
    candidates: Iterable[int],
    *,
    allow_follow: bool,
    admissible: Admissible | None,
    transit: bool,
    max_states: int,
) -> Decision:
    """The greedy grant, kept on a path that can still finish when there is a guard.

    With ``admissible`` the greedy grant is kept when a schedule of
    :func:`find_schedule` leads from the state it makes to the end of every path
    (or the search cannot tell); otherwise the first move of a schedule from the
    current state is granted alone, or nothing when that robot cannot move yet
    (async: a robot in motion still holds the cell).  So from a state with such a
    schedule the supervisor always keeps one, and every robot finishes.
    """
    cands = list(candidates)
    d = _greedy(
        paths,
        index,
        moving,
        cands,
        allow_follow=allow_follow,
        admissible=admissible,
        transit=transit,
    )
    if admissible is None or not d.safe or not d.granted:
        return d
    moving = set(moving)
    vpos = _virtual_positions(paths, index, moving)
    after = list(vpos)
    for r in d.granted:
        after[r] += 1
    if (
        find_schedule(paths, after, admissible, transit=transit, max_states=max_states).found
        is not False
    ):
        return d
    here = find_schedule(paths, vpos, admissible, transit=transit, max_states=max_states)
    if not here.found:
        return d  # no schedule from here either: the greedy grant still keeps the guard now
    r = here.moves[0]
    asked = {k for k in cands if k not in moving and index[k] + 1 < len(paths[k])}
    held = {paths[j][index[j]] for j in range(len(paths))}
    held |= {paths[j][index[j] + 1] for j in moving}
    tgt = paths[r][index[r] + 1] if r in asked else None
    grant: dict[int, Cell] = {} if tgt is None or tgt in held else {r: tgt}
    if grant and transit and moving:
        cells = [p[k] for p, k in zip(paths, index)]
        if not admissible(cells, {**{j: paths[j][index[j] + 1] for j in moving}, **grant}):
            grant = {}
    granted = tuple(grant)
    waits = tuple(
        Wait(k, paths[k][index[k] + 1], None, "guard")
        if k in d.targets
        else next(w for w in d.waits if w.robot == k)
        for k in sorted(asked)
        if k not in granted
    )
    return Decision(granted, grant, waits, safe=True)


def _round_valid(
    paths: Sequence[Sequence[Cell]],
    index: Sequence[int],
    movers: Collection[int],
    allow_follow: bool,
) -> bool:
    """Collision rules of a synchronous round with exactly ``movers`` moving."""
    n = len(paths)
    src = {r: paths[r][index[r]] for r in range(n)}
    tgt = {r: paths[r][index[r] + 1] for r in movers}
    if len(set(tgt.values())) != len(tgt):
        return False
    at = {c: r for r, c in src.items()}
    for t in tgt.values():
        j = at.get(t)
        if j is None:
            continue
        if j not in tgt or not allow_follow:
            return False
    # following chains must end at a free cell: no swap, no rotation
    for r in tgt:
        seen = {r}
        a = r
        while True:
            j = at.get(tgt[a])
            if j is None:
                break
            if j in seen:
                return False
            seen.add(j)
            a = j
    return True


def decide_exhaustive(
    paths: Sequence[Sequence[Cell]],
    index: Sequence[int],
    *,
    allow_follow: bool = True,
) -> Decision:
    """The thesis's reference: the largest safe, collision-free round (all subsets).

    Exponential in the number of robots; for tests and statistics on small teams.
    Among the largest rounds it returns the first in lexicographic order.  Waits
    carry no blocker (``reason="deadlock"`` stands for "not in the best subset").
    """
    n = len(paths)
    base = check_safety(paths, index)
    cands = [r for r in range(n) if index[r] + 1 < len(paths[r])]
    if not base.safe:
        waits = tuple(Wait(r, paths[r][index[r] + 1], None, "unsafe_state") for r in cands)
        return Decision((), {}, waits, safe=False, cycle=base.cycle)
    for size in range(len(cands), 0, -1):
        for movers in combinations(cands, size):
            if not _round_valid(paths, index, movers, allow_follow):
                continue
            nxt = list(index)
            for r in movers:
                nxt[r] += 1
            if check_safety(paths, nxt).safe:
                chosen = set(movers)
                waits = tuple(
                    Wait(r, paths[r][index[r] + 1], None, "deadlock")
                    for r in cands
                    if r not in chosen
                )
                return Decision(tuple(movers), {r: paths[r][index[r] + 1] for r in movers}, waits)
    return Decision((), {}, tuple(Wait(r, paths[r][index[r] + 1], None, "deadlock") for r in cands))


# --------------------------------------------------------------------------- repair


def repair_paths(
    paths: Sequence[Sequence[Cell]],
    index: Sequence[int] | None = None,
    *,
    max_swaps: int = 32,
    max_trials: int = 2000,
) -> tuple[list[list[Cell]], Safety]:
    """Try to make an unsafe state safe by exchanging tails of crossing paths.

    Robots are identical, so when the remaining paths of robots ``i`` and ``j``
    share a cell, ``i`` may finish ``j``'s path from there and ``j`` ``i``'s: the
    two final cells stay reached, and the total length does not grow (loops a
    exchange creates are cut).  Local search: among the robots left on cycles, every
    pair joined by a precedence arc and every shared cell of their paths is tried,
    and the exchange that most reduces (robots on cycles, arcs, total length) is
    kept; at most ``max_swaps`` exchanges and ``max_trials`` evaluated candidates
    (each costs one graph construction, ``O(n L)``).  A heuristic: it may fail, and
    then the caller replans.

    Returns
    -------
    (paths, safety)
        The (possibly) repaired paths, from each robot's current position on (the
        cells already travelled are dropped), and their :class:`Safety`.
    """
    if index is None:
        index = [0] * len(paths)
    rest = [list(p[k:]) for p, k in zip(paths, index)]
    score, left, g = _score(rest)
    swaps = trials = 0
    while left and swaps < max_swaps and trials < max_trials:
        best = None
        for a in sorted(left):
            for b in sorted(g.succ[a] & left):
                for cand in _exchanges(rest[a], rest[b]):
                    trials += 1
                    if trials > max_trials:
                        break
                    trial = list(rest)
                    trial[a], trial[b] = cand
                    sc, tleft, tg = _score(trial)
                    if sc < score and (best is None or sc < best[0]):
                        best = (sc, trial, tleft, tg)
        if best is None:
            break
        score, rest, left, g = best
        swaps += 1
    return rest, g.topological()


def _score(paths: list[list[Cell]]) -> tuple[tuple[int, int, int], set[int], _Graph]:
    g = _Graph(paths, [0] * len(paths))
    indeg = [len(p) for p in g.pred]
    ready = [r for r in range(len(paths)) if indeg[r] == 0]
    seen = 0
    while ready:
        a = ready.pop()
        seen += 1
        for b in g.succ[a]:
            indeg[b] -= 1
            if indeg[b] == 0:
                ready.append(b)
    left = {r for r in range(len(paths)) if indeg[r] > 0}
    arcs = sum(len(s) for s in g.succ)
    return (len(left), arcs, sum(len(p) for p in paths)), left, g


def _exchanges(p: list[Cell], q: list[Cell]):
    """Every tail exchange of two paths at a shared cell, loops cut."""
    where: dict[Cell, list[int]] = {}
    for t, c in enumerate(q):
        where.setdefault(c, []).append(t)
    for s, c in enumerate(p):
        for t in where.get(c, ()):
            if s == 0 and t == 0:
                continue
            # p stops where q's tail goes and q carries on along p's: both still
            # start where they stand and end on the same two final cells
            yield _drop_loops(p[:s] + q[t:]), _drop_loops(q[:t] + p[s:])


def _drop_loops(path: list[Cell]) -> list[Cell]:
    """Cut every revisit out of a path (keeps start and end, uses a subset of cells)."""
    out: list[Cell] = []
    where: dict[Cell, int] = {}
    for c in path:
        if c in where:
            for d in out[where[c] + 1 :]:
                del where[d]
            del out[where[c] + 1 :]
        else:
            where[c] = len(out)
            out.append(c)
    return out
