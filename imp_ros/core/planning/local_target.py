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


@dataclass(frozen=True)
class Obstacle:
    """A disc the tool's centre must stay out of: centre [m] (2,), radius [m] (object + tool + clearance)."""

    centre: np.ndarray
    radius: float


def inside(point: np.ndarray, obstacle: Obstacle) -> bool:
    return float(np.linalg.norm(point - obstacle.centre)) < obstacle.radius


def reachable(tool: np.ndarray, point: np.ndarray, obstacle: Obstacle) -> bool:
    """Whether the straight move tool → point keeps out of the obstacle; from inside it, whether it
    leaves without going deeper (its nearest point to the centre is where it starts)."""
    segment = point - tool
    length2 = float(segment @ segment)
    along = 0.0 if length2 == 0.0 else float(np.clip((obstacle.centre - tool) @ segment / length2, 0.0, 1.0))
    if inside(tool, obstacle):
        return along == 0.0
    return float(np.linalg.norm(tool + along * segment - obstacle.centre)) >= obstacle.radius


def free(tool: np.ndarray, point: np.ndarray, obstacles: list[Obstacle]) -> bool:
    return all(not inside(point, o) and reachable(tool, point, o) for o in obstacles)


def side(tool: np.ndarray, goal: np.ndarray, point: np.ndarray) -> float:
    """Sign of the cross product (g − x) × (p − x): which side of the line tool → goal the point is on."""
    a, b = goal - tool, point - tool
    return float(np.sign(a[0] * b[1] - a[1] * b[0]))


def free_local_target(tool: np.ndarray, goal: np.ndarray, energy_radius: float, obstacles: list[Obstacle],
                      previous: np.ndarray | None = None) -> np.ndarray:
    """g* [m] (module docstring); the tool itself when no point of ε is reachable."""
    direct = local_target(tool, goal, energy_radius)
    if free(tool, direct, obstacles):
        return direct
    angles = np.linspace(0.0, 2.0 * np.pi, CANDIDATES, endpoint=False)
    ring = tool + energy_radius * np.column_stack([np.cos(angles), np.sin(angles)])
    candidates = [p for p in ring if free(tool, p, obstacles)]
    if not candidates:
        return tool.copy()
    cost = np.array([np.linalg.norm(goal - p) for p in candidates])
    if previous is not None and side(tool, goal, previous) != 0.0:
        preferred = side(tool, goal, previous)
        cost = cost + SIDE_HYSTERESIS * np.array([side(tool, goal, p) != preferred for p in candidates])
    return candidates[int(np.argmin(cost))]
