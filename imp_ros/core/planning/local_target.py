"""g*: the target mapped into the local energy domain ε, round the inoperable objects (paper eqs. 29–30).

Paper → code: the convergence domain 𝒳_con is the part of ε (the disc of radius r_p about the
tool) that the tool can reach in a straight line without entering an inoperable object's
disc grown by the tool's radius and a clearance (``Obstacle``). g* is its point nearest to the
target g (the minimum-distance principle of eq. 30; the paper's "shortest safe spatial state toward
the target"): g itself when it lies in 𝒳_con, else the best of g's projection on ε and
``CANDIDATES`` points of ε's boundary. With an obstacle, nearly equal candidates lie on both of its
sides; the side of the previous g* wins unless the other is ``SIDE_HYSTERESIS`` nearer the target,
so that g* does not flip from side to side tick after tick.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imp_ros.core.world import local_target

CANDIDATES = 72  # points on ε's boundary, every 5°
SIDE_HYSTERESIS = 0.01  # m
_RING = np.column_stack([np.cos(a := np.linspace(0.0, 2.0 * np.pi, CANDIDATES, endpoint=False)), np.sin(a)])


@dataclass(frozen=True)
class Obstacle:
    """A disc the tool's centre must stay out of: centre [m] (2,), radius [m] (object + tool + clearance)."""

    centre: np.ndarray
    radius: float


def free_mask(tool: np.ndarray, points: np.ndarray, obstacles: list[Obstacle]) -> np.ndarray:
    """Whether each of ``points`` (m, 2) [m] is out of every obstacle and reachable from the tool in a
    straight line (m,): the move keeps out of each obstacle, or, from inside one, leaves it without
    going deeper (its nearest point to the centre is where it starts)."""
    if not obstacles:
        return np.ones(len(points), dtype=bool)
    centres = np.array([o.centre for o in obstacles])  # (k, 2)
    radii = np.array([o.radius for o in obstacles])  # (k,)
    segments = points - tool  # (m, 2)
    length2 = np.einsum("ij,ij->i", segments, segments)[:, None]  # (m, 1)
    to_centre = centres - tool  # (k, 2)
    along = np.clip(segments @ to_centre.T / np.where(length2 > 0.0, length2, 1.0), 0.0, 1.0)  # (m, k)
    apart = tool + along[:, :, None] * segments[:, None, :] - centres  # (m, k, 2): nearest point − centre
    clear = np.einsum("mkj,mkj->mk", apart, apart) >= radii**2
    tool_inside = np.einsum("kj,kj->k", to_centre, to_centre) < radii**2  # (k,)
    reachable = np.where(tool_inside, along == 0.0, clear)
    offset = points[:, None, :] - centres
    outside = np.einsum("mkj,mkj->mk", offset, offset) >= radii**2
    return (reachable & outside).all(axis=1)


def free(tool: np.ndarray, point: np.ndarray, obstacles: list[Obstacle]) -> bool:
    """``free_mask`` for one point (2,)."""
    return bool(free_mask(tool, point[None, :], obstacles)[0])


def side(tool: np.ndarray, goal: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Sign of the cross product (g − x) × (p − x) for each of ``points`` (m, 2): which side of the line
    tool → goal each is on."""
    a, b = goal - tool, points - tool
    return np.sign(a[0] * b[:, 1] - a[1] * b[:, 0])


def free_local_target(tool: np.ndarray, goal: np.ndarray, energy_radius: float, obstacles: list[Obstacle],
                      previous: np.ndarray | None = None) -> np.ndarray:
    """g* [m] (module docstring); the tool itself when no point of ε is reachable."""
    direct = local_target(tool, goal, energy_radius)
    if free(tool, direct, obstacles):
        return direct
    ring = tool + energy_radius * _RING
    candidates = ring[free_mask(tool, ring, obstacles)]
    if not len(candidates):
        return tool.copy()
    cost = np.linalg.norm(goal - candidates, axis=1)
    if previous is not None:
        preferred = side(tool, goal, previous[None, :])[0]
        if preferred != 0.0:
            cost = cost + SIDE_HYSTERESIS * (side(tool, goal, candidates) != preferred)
    return candidates[int(np.argmin(cost))].copy()
