"""The reactive planner (section III-C): one tick maps the measured tool state to F* or Δv.

    x*  = g*                               planned state (free-space part: no contact fields yet)
    F*  = −∇U = k_g (x* − x) − k_d ẋ        eq. 34, bounded by ``max_force``
    Δv  = F* T / m_a                        eqs. 36–37 integrated over the tick T with the virtual mass m_a

The targets of the scenario are visited in order: a target counts as reached when the tool enters
its target domain (distance ≤ tolerance); then the next one becomes active. After the last one the
planner keeps attracting the tool to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from imp_ros.core.control.limits import clamp_norm
from imp_ros.core.planning.fields import attractive_force, viscous_force
from imp_ros.core.world import in_target_domain, local_target


@dataclass(frozen=True)
class PlannerParams:
    """energy_radius r_p [m]; attraction_gain k_g [N/m]; viscous_gain k_d [N·s/m]; max_force [N];
    virtual_mass m_a [kg] for Δv; period T [s]."""

    energy_radius: float = 0.08
    attraction_gain: float = 100.0
    viscous_gain: float = 200.0
    max_force: float = 30.0
    virtual_mass: float = 4.0
    period: float = 0.01


@dataclass(frozen=True)
class PlannerOutput:
    """One tick's result, all in the world plane: force [N], delta_v [m/s], planned/local target [m]."""

    force: np.ndarray
    delta_v: np.ndarray
    planned_position: np.ndarray
    active_target: int
    reached_times: tuple[float, ...]

    @property
    def done(self) -> bool:
        """Whether every target has been reached."""
        return self.active_target >= len(self.reached_times)


class ReactivePlanner:
    """Holds the target sequence and its progress; ``tick`` is otherwise a pure function of the state."""

    def __init__(self, params: PlannerParams, targets: np.ndarray, tolerance: float) -> None:
        targets = np.asarray(targets, dtype=float).reshape(-1, 2)
        if len(targets) == 0:
            raise ValueError("the planner needs at least one target")
        self.params = params
        self.targets = targets
        self.tolerance = tolerance
        self.active_target = 0
        self.reached_times = [math.nan] * len(targets)

    def _advance(self, tool: np.ndarray, time: float) -> None:
        while self.active_target < len(self.targets) and in_target_domain(
            tool, self.targets[self.active_target], self.tolerance
        ):
            self.reached_times[self.active_target] = time
            self.active_target += 1

    def tick(self, tool: np.ndarray, tool_velocity: np.ndarray, time: float) -> PlannerOutput:
        """Plan from the tool position [m] and velocity [m/s] in the plane at ``time`` [s]."""
        self._advance(tool, time)
        p = self.params
        goal = self.targets[min(self.active_target, len(self.targets) - 1)]
        planned = local_target(tool, goal, p.energy_radius)
        force = attractive_force(tool, planned, p.attraction_gain) + viscous_force(tool_velocity, p.viscous_gain)
        force = clamp_norm(force, p.max_force)
        return PlannerOutput(
            force=force,
            delta_v=force * (p.period / p.virtual_mass),
            planned_position=planned,
            active_target=self.active_target,
            reached_times=tuple(self.reached_times),
        )
