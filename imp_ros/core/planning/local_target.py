"""g*: the target mapped into the local energy domain ε, round the inoperable objects (paper eqs. 29–30).

Paper → code: the convergence domain 𝒳_con is the part of ε (the disc of radius r_p about the
tool) that the tool can reach in a straight line without entering an inoperable object's
disc grown by the tool's radius and a clearance (``Obstacles``; the planner's ``_clearances``).
g* is its point nearest to the target g (the minimum-distance principle of eq. 30; the paper's
"shortest safe spatial state toward the target"): g itself when it lies in 𝒳_con, else the best of
g's projection on ε and ``CANDIDATES`` points of ε's boundary. With an obstacle, nearly equal
candidates lie on both of its sides; the side of the previous g* wins unless the other is
``SIDE_HYSTERESIS`` nearer the target, so that g* does not flip from side to side tick after tick.

"Nearest the target" is measured along the shortest way round the inoperable objects known so far
(``Roadmap``: the geodesic distance d_O(p, g) outside every obstacle disc), not in a straight line.
With the straight-line distance of eq. 30, a wall of inoperable objects between the tool and the
target is a local minimum of the fields: going round one end, the ring points at the other end
come nearer g, g* flips there, and the tool shuttles along the wall for ever (random layouts 5, 9
and 17: 40 s of ±4 cm/s in front of two fixed objects, or of a fixed and a blocking one). d_O
decreases along the way round one end, so once the tool starts round it, it keeps going; it equals
|p − g| where g can be seen from p, so in open space g* is eq. 30's. Where no way round the known
obstacles reaches g (g shut in by them as far as the planner knows), every point is as far (∞) and
the straight-line distance decides, as before.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from imp_ros.core.world import local_target

CANDIDATES = 72  # points on ε's boundary, every 5°
SIDE_HYSTERESIS = 0.01  # m
_TINY = np.finfo(float).tiny  # m², the least squared move length divided by: the tool's own point gives 0 / it = 0
_RING = np.column_stack([np.cos(a := np.linspace(0.0, 2.0 * np.pi, CANDIDATES, endpoint=False)), np.sin(a)])


@dataclass(frozen=True)
class Obstacles:
    """The discs the tool's centre must stay out of: centres [m] (k, 2), radii [m] (k,) (object + tool +
    clearance)."""

    centres: np.ndarray
    radii: np.ndarray

    def __len__(self) -> int:
        return len(self.radii)


def free_mask(tool: np.ndarray, points: np.ndarray, obstacles: Obstacles) -> np.ndarray:
    """Whether each of ``points`` (m, 2) [m] is out of every obstacle and reachable from the tool in a
    straight line (m,): the move keeps out of each obstacle, or, from inside one, leaves it without
    going deeper (its nearest point to the centre is where it starts)."""
    if not len(obstacles):
        return np.ones(len(points), dtype=bool)
    # (k, m) arrays, the m points along the inner axis: numpy's small broadcasts cost more than the arithmetic
    centres = obstacles.centres
    ox, oy = (centres[:, 0] - tool[0])[:, None], (centres[:, 1] - tool[1])[:, None]  # (k, 1): tool → centre
    radii2 = (obstacles.radii ** 2)[:, None]
    dx, dy = points[:, 0] - tool[0], points[:, 1] - tool[1]  # (m,): the moves
    length2 = np.maximum(dx * dx + dy * dy, _TINY)
    along = np.minimum(np.maximum((dx * ox + dy * oy) / length2, 0.0), 1.0)  # (k, m)
    ex, ey = along * dx - ox, along * dy - oy  # nearest point − centre
    reachable = ex * ex + ey * ey >= radii2  # the move keeps out, and so the point, on it, is out
    tool_inside = ox * ox + oy * oy < radii2  # (k, 1)
    if tool_inside.any():
        px, py = dx - ox, dy - oy  # point − centre
        reachable = np.where(tool_inside, (along == 0.0) & (px * px + py * py >= radii2), reachable)
    return reachable.all(axis=0)


def free(tool: np.ndarray, point: np.ndarray, obstacles: Obstacles) -> bool:
    """``free_mask`` for one point (2,)."""
    return bool(free_mask(tool, point[None, :], obstacles)[0])


def discs_crossed(start: np.ndarray, end: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Whether the segment start → end [m] (2,) passes inside each disc, centres (k, 2) and radii (k,) [m]."""
    return _crossings(start[None, :], end[None, :], centres, radii)[:, 0]


def side(tool: np.ndarray, goal: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Sign of the cross product (g − x) × (p − x) for each of ``points`` (m, 2): which side of the line
    tool → goal each is on."""
    a, b = goal - tool, points - tool
    return np.sign(a[0] * b[:, 1] - a[1] * b[:, 0])


POLYGON_SIDES = 16  # an obstacle disc is gone round on the polygon of this many sides circumscribing it
_CORNERS = np.column_stack([np.cos(a := np.linspace(0.0, 2.0 * np.pi, POLYGON_SIDES, endpoint=False)), np.sin(a)]) \
    / math.cos(math.pi / POLYGON_SIDES)
_TOUCH = 1e-9  # m: a segment along a polygon side touches its disc; it is not blocked by it
_CORNERS_PER_ROUND = 8  # ``Roadmap.distance`` tests each point's corners this many at a time, cheapest first
_POINTS_PER_BATCH = 4  # ``Roadmap.nearest`` looks up this many points at a time
_PAIRS_PER_CHUNK = 16384  # ``_blocked_pairs`` tests this many segment–disc pairs at a time (the arrays it holds)


def _crossings(starts: np.ndarray, ends: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Whether each segment starts[i] → ends[i] (n, 2) [m] passes inside each disc j, centres (k, 2) and
    radii (k,) [m] (k, n: the segments along the inner axis, as in ``free_mask``): its point nearest the
    centre closer than the radius (touching is not)."""
    dx, dy = ends[:, 0] - starts[:, 0], ends[:, 1] - starts[:, 1]  # (n,)
    ox, oy = centres[:, 0, None] - starts[:, 0], centres[:, 1, None] - starts[:, 1]  # (k, n): → centre
    along = np.minimum(np.maximum((dx * ox + dy * oy) / np.maximum(dx * dx + dy * dy, 1e-18), 0.0), 1.0)
    ex, ey = along * dx - ox, along * dy - oy  # nearest point − centre
    return ex * ex + ey * ey < ((radii - _TOUCH) ** 2)[:, None]


def _blocked_pairs(starts: np.ndarray, ends: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Whether each segment starts[i] → ends[i] (n, 2) [m] passes inside one of the discs (k, 2), (k,) [m]
    (n,) (``_crossings``), in chunks of at most ``_PAIRS_PER_CHUNK`` segment–disc pairs."""
    if not len(radii) or not len(starts):
        return np.zeros(len(starts), dtype=bool)
    step = max(1, _PAIRS_PER_CHUNK // len(radii))
    if len(starts) <= step:
        return _crossings(starts, ends, centres, radii).any(axis=0)
    return np.concatenate([_crossings(starts[first:first + step], ends[first:first + step], centres, radii).any(axis=0)
                           for first in range(0, len(starts), step)])


def _blocked(starts: np.ndarray, ends: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """``_blocked_pairs`` for every segment starts[i] → ends[j] (n, m), starts (n, 2), ends (m, 2) [m]."""
    n, m = len(starts), len(ends)
    return _blocked_pairs(np.repeat(starts, m, axis=0), np.tile(ends, (n, 1)), centres, radii).reshape(n, m)


@dataclass(frozen=True)
class Roadmap:
    """The shortest ways to the target ``goal`` [m] (2,) round the obstacle discs: the corners [m] (n, 2)
    of the polygons circumscribing them (those outside every disc) and each corner's geodesic distance
    to the goal [m] (n,) (∞: none), from Dijkstra over the visibility graph (a corner sees another, or
    the goal, when the segment between them enters no disc). Built by ``roadmap``; ``distance`` looks
    points up. Discs holding the goal are left out: the tool has to enter them to reach it."""

    goal: np.ndarray
    centres: np.ndarray
    radii: np.ndarray
    corners: np.ndarray
    corner_distance: np.ndarray

    def distance(self, points: np.ndarray) -> np.ndarray:
        """d_O(p, g) [m] (m,) for points (m, 2) [m] outside the discs: |p − g| when g is seen from p, else
        the least |p − c| + d_O(c, g) over the corners c that p sees; ∞ when none leads to g."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        return self._distance(points, self._via(points), np.hypot(*(self.goal - points).T))

    def nearest(self, points: np.ndarray, penalty: np.ndarray) -> int | None:
        """The index of the point (m, 2) [m] with the least d_O + ``penalty`` [m] (m,) (the first of
        equals), None when none leads to g. Branch and bound: the points are taken ``_POINTS_PER_BATCH``
        at a time, in the order of a lower bound (d_O with every corner in sight), until the bound of
        the next batch is above the best found; the bound is d_O itself where the cheapest way is in
        sight, so one batch is the rule."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        via, direct = self._via(points), np.hypot(*(self.goal - points).T)
        bound = np.minimum(direct, via.min(axis=1, initial=np.inf)) + penalty
        order = np.argsort(bound, kind="stable")
        bounds = bound[order].tolist()
        best, best_cost = None, math.inf
        for first in range(0, len(order), _POINTS_PER_BATCH):
            if bounds[first] > best_cost or not math.isfinite(bounds[first]):
                break
            batch = order[first:first + _POINTS_PER_BATCH]
            cost = self._distance(points[batch], via[batch], direct[batch]) + penalty[batch]
            for index, value in zip(batch.tolist(), cost.tolist()):
                if value < best_cost or (value == best_cost and best is not None and index < best):
                    best, best_cost = index, value
        return best

    def _via(self, points: np.ndarray) -> np.ndarray:
        """|p − c| + d_O(c, g) [m] (m, n) for the points (m, 2) and every corner c, in sight or not (the square
        root of the squares: ``np.hypot``'s care for overflow costs 3× as much, and these are lengths of a metre)."""
        dx, dy = points[:, 0, None] - self.corners[:, 0], points[:, 1, None] - self.corners[:, 1]
        return np.sqrt(dx * dx + dy * dy) + self.corner_distance

    def _distance(self, points: np.ndarray, via: np.ndarray, direct: np.ndarray) -> np.ndarray:
        """``distance`` with the points' ``_via`` and straight-line distances to the goal [m] (m,): each
        point's corners are tested ``_CORNERS_PER_ROUND`` at a time, cheapest first (the goal with the
        first), until one is in sight: that one is the way."""
        if not len(self.radii):
            return direct
        n = len(points)
        goal = np.repeat(self.goal[None, :], n, axis=0)
        if not len(self.corners):
            return np.where(_blocked_pairs(points, goal, self.centres, self.radii), np.inf, direct)
        order = np.argsort(via, axis=1)  # each point's corners, cheapest first
        chunk = order[:, :_CORNERS_PER_ROUND]
        # the goal with the first round: in sight, no corner does better (triangle inequality)
        blocked = _blocked_pairs(np.concatenate([points, np.repeat(points, chunk.shape[1], axis=0)]),
                                 np.concatenate([goal, self.corners[chunk.ravel()]]), self.centres, self.radii)
        costs = np.where(blocked[n:].reshape(chunk.shape), np.inf, via[np.arange(n)[:, None], chunk])
        out = np.minimum(np.where(blocked[:n], np.inf, direct), costs.min(axis=1))  # the cheapest in sight
        rows = (~np.isfinite(out)).nonzero()[0]
        if not len(rows):
            return out
        for start in range(_CORNERS_PER_ROUND, len(self.corners), _CORNERS_PER_ROUND):
            rows = rows[np.isfinite(via[rows, order[rows, start]])]  # corners that lead nowhere are not tried
            if not len(rows):
                break
            chunk = order[rows, start:start + _CORNERS_PER_ROUND]  # (r, c)
            blocked = _blocked_pairs(np.repeat(points[rows], chunk.shape[1], axis=0), self.corners[chunk.ravel()],
                                     self.centres, self.radii)
            costs = np.where(blocked.reshape(chunk.shape), np.inf, via[rows[:, None], chunk])
            out[rows] = np.minimum(out[rows], costs.min(axis=1))
            rows = rows[~np.isfinite(out[rows])]
        return out


def roadmap(goal: np.ndarray, obstacles: Obstacles) -> Roadmap:
    """The ``Roadmap`` to ``goal`` [m] round ``obstacles``: O(n²) for n = 16 corners per obstacle."""
    goal = np.asarray(goal, dtype=float)
    centres, radii = obstacles.centres.reshape(-1, 2), obstacles.radii
    keep = np.hypot(*(centres - goal).T) > radii
    centres, radii = centres[keep], radii[keep]
    corners = (centres[:, None, :] + radii[:, None, None] * _CORNERS[None, :, :]).reshape(-1, 2)
    if len(radii):
        inside = (np.hypot(corners[:, None, 0] - centres[None, :, 0], corners[:, None, 1] - centres[None, :, 1])
                  < radii[None, :] - _TOUCH).any(axis=1)
        corners = corners[~inside]
    nodes = np.vstack([goal[None, :], corners])
    weight = np.linalg.norm(nodes[:, None, :] - nodes[None, :, :], axis=2)
    if len(radii):
        weight = np.where(_blocked(nodes, nodes, centres, radii), np.inf, weight)
    distance = np.full(len(nodes), np.inf)
    distance[0] = 0.0
    done = np.zeros(len(nodes), dtype=bool)
    for _ in range(len(nodes)):
        current = int(np.argmin(np.where(done, np.inf, distance)))
        if done[current] or not math.isfinite(distance[current]):
            break
        done[current] = True
        distance = np.minimum(distance, distance[current] + weight[current])
    return Roadmap(goal, centres, radii, corners, distance[1:])


def free_local_target(tool: np.ndarray, goal: np.ndarray, energy_radius: float, obstacles: Obstacles,
                      previous: np.ndarray | None = None,
                      ways: Callable[[], Roadmap] | None = None) -> np.ndarray:
    """g* [m] (module docstring); the tool itself when no point of ε is reachable. ``ways``: gives the
    roadmap to ``goal`` round ``obstacles`` (``roadmap``; built here when not given), asked for only
    when g is out of sight."""
    direct = local_target(tool, goal, energy_radius)
    if not len(obstacles):
        return direct
    # one sight test for g and them all
    candidates = np.concatenate([goal[None, :], direct[None, :], tool + energy_radius * _RING])
    reachable = free_mask(tool, candidates, obstacles)
    if reachable[:2].all():
        return direct  # g in sight: d_O = |p − g|, least at g's projection on ε
    ways = roadmap(goal, obstacles) if ways is None else ways()
    candidates = candidates[1:][reachable[1:]]
    if not len(candidates):
        return tool.copy()
    penalty = np.zeros(len(candidates))
    if previous is not None:
        sides = side(tool, goal, np.concatenate([previous[None, :], candidates]))
        preferred, sides = sides[0], sides[1:]
        if preferred != 0.0:
            penalty = SIDE_HYSTERESIS * ((sides != preferred) & (sides != 0.0))
    best = ways.nearest(candidates, penalty)
    if best is None:  # no way round the known obstacles: the straight line decides
        best = int(np.argmin(np.linalg.norm(goal - candidates, axis=1) + penalty))
    return candidates[best].copy()
