"""The low-level controller of one arm: planner command in, joint command out, with every safety check.

One call of ``compute`` is one control cycle. Impedance mode turns the planner's planar force F*
into joint torques (``impedance``); admittance mode turns its velocity change Δv into joint
velocities (``admittance``). Around both: NaN/inf commands refused and counted, the Cartesian force
clamped to ``max_force``, a watchdog that holds the arm when commands stop, joint torque, velocity
and position limits from the URDF.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from imp_ros.core.control import limits
from imp_ros.core.control.admittance import (
    AdmittanceGains,
    admittance_velocities,
    joint_hold_velocities,
    planar_velocity_command,
)
from imp_ros.core.control.impedance import ImpedanceGains, impedance_torques, joint_hold_torques
from imp_ros.core.control.robot_model import RobotModel, RobotState
from imp_ros.core.control.watchdog import CommandWatchdog

CONTROL_MODES = ("impedance", "admittance")


@dataclass(frozen=True)
class ControllerParams:
    """mode: impedance | admittance; working_height [m]; max_force [N]; watchdog_timeout [s];
    joint_limit_margin [rad]; joint_limit_stiffness [N·m/rad]; velocity_limit_rate [1/s]."""

    mode: str = "impedance"
    working_height: float = 0.03
    max_force: float = 30.0
    watchdog_timeout: float = 0.05
    joint_limit_margin: float = 0.05
    joint_limit_stiffness: float = 200.0
    velocity_limit_rate: float = 50.0
    impedance: ImpedanceGains = field(default_factory=ImpedanceGains)
    admittance: AdmittanceGains = field(default_factory=AdmittanceGains)

    def __post_init__(self) -> None:
        if self.mode not in CONTROL_MODES:
            raise ValueError(f"control mode must be one of {CONTROL_MODES}, got {self.mode!r}")


@dataclass(frozen=True)
class JointCommand:
    """effort [N·m] in impedance mode, velocity [rad/s] in admittance mode; ``holding`` when the watchdog holds."""

    effort: np.ndarray | None
    velocity: np.ndarray | None
    holding: bool
    state: RobotState


class LowLevelController:
    """Stateful controller: latest planner command, watchdog, hold pose and counters."""

    def __init__(self, robot: RobotModel, params: ControllerParams, posture: np.ndarray) -> None:
        self.robot = robot
        self.params = params
        self.posture = np.asarray(posture, dtype=float)
        self.watchdog = CommandWatchdog(params.watchdog_timeout)
        self.rejected_commands = 0
        self.clamped_commands = 0
        self._force = np.zeros(2)
        self._pending_delta_v: np.ndarray | None = None
        self._planar_velocity = np.zeros(2)
        self._hold_position: np.ndarray | None = None

    def set_planar_force(self, force: np.ndarray, time: float) -> bool:
        """Accept F*_xy [N] stamped ``time`` [s]; refuse (and count) a non-finite one."""
        force = np.asarray(force, dtype=float)
        if force.shape != (2,) or not limits.is_finite(force):
            self.rejected_commands += 1
            return False
        if np.linalg.norm(force) > self.params.max_force:
            self.clamped_commands += 1
        self._force = limits.clamp_norm(force, self.params.max_force)
        self.watchdog.feed(time)
        return True

    def set_delta_v(self, delta_v: np.ndarray, time: float) -> bool:
        """Accept Δv_xy [m/s] stamped ``time`` [s]; refuse (and count) a non-finite one."""
        delta_v = np.asarray(delta_v, dtype=float)
        if delta_v.shape != (2,) or not limits.is_finite(delta_v):
            self.rejected_commands += 1
            return False
        self._pending_delta_v = delta_v
        self.watchdog.feed(time)
        return True

    @property
    def holding(self) -> bool:
        """Whether the last cycle held the arm."""
        return self._hold_position is not None

    def compute(self, joint_positions: np.ndarray, joint_velocities: np.ndarray, time: float) -> JointCommand:
        """One control cycle at ``time`` [s] from the measured joint state [rad, rad/s]."""
        state = self.robot.state(joint_positions, joint_velocities)
        if self.watchdog.check(time):
            return self._hold(state)
        self._hold_position = None
        if self.params.mode == "impedance":
            return JointCommand(self._torques(state), None, False, state)
        return JointCommand(None, self._velocities(state), False, state)

    def _hold(self, state: RobotState) -> JointCommand:
        if self._hold_position is None:
            self._hold_position = state.joint_positions.copy()
            self._pending_delta_v = None
            self._planar_velocity = np.zeros(2)
        if self.params.mode == "impedance":
            torques = joint_hold_torques(state, self._hold_position, self.params.impedance)
            return JointCommand(limits.clamp_symmetric(torques, self.robot.effort_limits), None, True, state)
        velocities = joint_hold_velocities(state, self._hold_position, self.params.admittance.posture_rate)
        return JointCommand(None, limits.scale_to_limits(velocities, self.robot.velocity_limits), True, state)

    def _torques(self, state: RobotState) -> np.ndarray:
        p, robot = self.params, self.robot
        torques = impedance_torques(state, self._force, p.working_height, self.posture, p.impedance)
        torques += limits.velocity_limit_torques(
            state.joint_velocities, robot.velocity_limits, state.mass_matrix, p.velocity_limit_rate
        )
        torques += limits.joint_limit_torques(
            state.joint_positions, robot.lower_limits, robot.upper_limits, p.joint_limit_margin, p.joint_limit_stiffness
        )
        return limits.clamp_symmetric(torques, robot.effort_limits)

    def _velocities(self, state: RobotState) -> np.ndarray:
        p, robot = self.params, self.robot
        if self._pending_delta_v is not None:
            self._planar_velocity = planar_velocity_command(state, self._pending_delta_v, p.admittance)
            self._pending_delta_v = None
        velocities = admittance_velocities(state, self._planar_velocity, p.working_height, self.posture, p.admittance)
        velocities = limits.joint_limit_velocities(
            velocities, state.joint_positions, robot.lower_limits, robot.upper_limits, p.joint_limit_margin
        )
        return limits.scale_to_limits(velocities, robot.velocity_limits)
