"""Kinesthetic perception: the probing motion k* of the intent s_a (paper eqs. 19–20, 31–33).

The paper plans a position k* at Δd = sin(ωt) Δd_max into the object, Δd_max = F_safe / K_m, so that
an elastic object of stiffness K_m is pressed with at most F_safe. We command the force itself (the
impedance mode's input): it keeps the probing force under F_safe for every object, a fixed one
included (K → ∞ makes the paper's Δd_max → 0, and a position plan would not press it at all):

    F*(t) = s(t) (F₀ + F₁ sin 2π f t) n − k_l e_⊥ − b ẋ − D_max max(0, ẋ·n − v_max) n,    s(t) = min(1, t / ramp)

along the push direction n (fixed when the probe starts), F₀ > F₁ > 0 so that the tool never pulls
away (a flickering contact restarts Δx), F₀ + F₁ = F_safe. k_l e_⊥ holds the tool on the line
through its start (a round tool slides round a small object otherwise) and b ẋ gives the arm a
speed limit (impedance mode has no planar damping of its own); above v_max along n the damping is
D_max's: an object that slides away or slips off would let F/b (12 cm/s) build up, and the tool hit
it, or the next one, at that speed (a 40 N impact measured in the cabinet scenario). The planned
state reported as k* is the tool position plus the command's push, k* = x + F*·n n / k_g: the
point whose attraction would give it. Why f = 0.5 Hz, slow: the skin measures the force on the object, including its
inertia m ẍ = −m ω² Δx, which the regression would read as K − m ω² (2 N/m for 0.2 kg, 4 % of the
softest K); Δx and ẋ are in quadrature, so K and D are separable (``sim/probing.py`` measures it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ProbingParams:
    """Probing force [N], frequency [Hz], damping [N·s/m], lateral stiffness [N/m], soft start [s], time limit [s],
    speed limit [m/s] and the damping above it [N·s/m]."""

    mean_force: float = 4.0  # F₀
    force_amplitude: float = 3.0  # F₁ (F₀ + F₁ = F_safe = 7 N)
    frequency: float = 0.5  # f
    damping: float = 60.0  # b
    lateral_stiffness: float = 300.0  # k_l, holds the tool on the line to the object's centre
    ramp: float = 1.0  # s
    max_time: float = 8.0  # s: an object still unknown after this long is taken as inoperable
    max_speed: float = 0.03  # m/s, v_max along n: an elastic object's probe moves at most ~2 cm/s
    max_damping: float = 250.0  # N·s/m, D_max above it (the planner's: stability at 100 Hz)

    @property
    def safe_force(self) -> float:
        """F_safe [N], the largest probing force."""
        return self.mean_force + self.force_amplitude


def probing_force(params: ProbingParams, start: np.ndarray, direction: np.ndarray, time: float,
                  tool_position: np.ndarray, tool_velocity: np.ndarray) -> np.ndarray:
    """F* [N] (2,) at ``time`` [s] since the probe began (module docstring); ``start`` [m] the tool's
    position then, ``direction`` n (unit), ``tool_position`` [m] and ``tool_velocity`` [m/s], (2,) each."""
    ramp = min(1.0, time / params.ramp)
    magnitude = params.mean_force + params.force_amplitude * np.sin(2.0 * np.pi * params.frequency * time)
    offset = tool_position - start
    across = offset - (offset @ direction) * direction
    overspeed = max(0.0, float(tool_velocity @ direction) - params.max_speed)
    return ((ramp * magnitude - params.max_damping * overspeed) * direction - params.lateral_stiffness * across
            - params.damping * tool_velocity)
