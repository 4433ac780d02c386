"""Domains of the paper's 2D world (section III-A) used by the planner.

    ε(x)  local energy domain: the disc of radius r_p (``energy_radius``, m) about the tool x(t)   (eq. 3)
    g*    the target g mapped onto ε by the minimum-distance principle                          (eqs. 29–30)
    𝒢     target domain: the disc of radius r_g (``tolerance``, m) about g                        (eq. 1)
"""

from __future__ import annotations

import math

import numpy as np


def local_target(tool: np.ndarray, target: np.ndarray, energy_radius: float) -> np.ndarray:
    """g* [m]: ``target`` itself if inside ε(tool), else the point of ε's boundary closest to it (eq. 30)."""
    offset = target - tool
    distance = math.sqrt(offset @ offset)  # np.linalg.norm's sum, without its overhead
    if distance <= energy_radius:
        return target.copy()
    return tool + offset * (energy_radius / distance)


def in_target_domain(tool: np.ndarray, target: np.ndarray, tolerance: float) -> bool:
    """Whether the tool [m] is inside the target domain 𝒢 of radius ``tolerance`` [m] (eq. 1)."""
    return float(np.linalg.norm(target - tool)) <= tolerance
