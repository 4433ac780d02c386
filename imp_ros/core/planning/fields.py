"""Energy fields of the reactive planner (section III-B) and their forces F = −∇U.

    U_g*(x) = ½ k_g |x* − x|²      attraction to the planned state       (eq. 16)   k_g: attraction_gain [N/m]
    U_f(x)  = ½ k_d (x* − x)·ẋ     viscosity of the free-motion domain    (eq. 17)   k_d: viscous_gain [N·s/m]

The viscous field's force is the damping −k_d ẋ (the power it dissipates is k_d ẋ²). With both,
a tool far from g* cruises at v = k_g r_p / k_d: k_g and k_d set cruising speed and stiffness.
Later issues add the contact fields; each is one function here returning its force [N].
"""

from __future__ import annotations

import numpy as np


def attractive_force(tool: np.ndarray, planned: np.ndarray, attraction_gain: float) -> np.ndarray:
    """−∇U_g* = k_g (x* − x) [N] for tool and planned positions [m]."""
    return attraction_gain * (planned - tool)


def viscous_force(tool_velocity: np.ndarray, viscous_gain: float) -> np.ndarray:
    """Force of the viscous field, −k_d ẋ [N], for the tool velocity [m/s]."""
    return -viscous_gain * tool_velocity


def cruise_speed(attraction_gain: float, viscous_gain: float, energy_radius: float) -> float:
    """Steady speed [m/s] far from the target, where |x* − x| = r_p: k_g r_p / k_d."""
    return attraction_gain * energy_radius / viscous_gain
