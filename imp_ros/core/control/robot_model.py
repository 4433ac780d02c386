"""Rigid-body model of the arm (Pinocchio): kinematics and dynamics of one control cycle.

Symbols of the paper (eqs. 35, 36) and their names here:
    q, q̇        joint_positions [rad], joint_velocities [rad/s]
    M(q)        mass_matrix [kg·m²]
    C(q, q̇)q̇ + G(q)   nonlinear_effects [N·m]  (Coriolis, centrifugal and gravity torques)
    G(q)        gravity_torques [N·m]
    J(q)        jacobian: 6 × n, rows [v_x, v_y, v_z, ω_x, ω_y, ω_z] of the tool tip in the world frame
    x, ẋ        tool_position [m], tool_velocity [m/s] (world frame)
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from imp_ros.core.robot_description import JOINT_NAMES, TOOL_TIP_FRAME, ToolSpec, robot_urdf_text


@functools.cache
def _below_diagonal(size: int) -> np.ndarray:
    """The mask of the entries below the diagonal of a (size, size) matrix."""
    return np.tri(size, k=-1, dtype=bool)


def _symmetric(upper: np.ndarray) -> np.ndarray:
    """Full symmetric matrix from Pinocchio's upper-triangular M (what lies below its diagonal is not M)."""
    return np.where(_below_diagonal(len(upper)), upper.T, upper)


@dataclass(frozen=True)
class RobotState:
    """Everything the control laws need about the arm at one instant (all in the world frame)."""

    joint_positions: np.ndarray  # (n,) rad
    joint_velocities: np.ndarray  # (n,) rad/s
    tool_position: np.ndarray  # (3,) m
    tool_rotation: np.ndarray  # (3, 3) tool_tip frame axes as columns
    tool_velocity: np.ndarray  # (3,) m/s
    tool_angular_velocity: np.ndarray  # (3,) rad/s
    jacobian: np.ndarray  # (6, n)
    mass_matrix: np.ndarray  # (n, n) kg·m²
    nonlinear_effects: np.ndarray  # (n,) N·m, C(q, q̇)q̇ + G(q)


class RobotModel:
    """Pinocchio model of the UR5 with the probe tool, loaded from the generated URDF."""

    def __init__(self, tool: ToolSpec = ToolSpec()) -> None:
        self.tool = tool
        self.model = pin.buildModelFromXML(robot_urdf_text(tool))
        self.data = self.model.createData()
        self.tool_frame = self.model.getFrameId(TOOL_TIP_FRAME)
        names = tuple(self.model.names[1:])
        if names != JOINT_NAMES:
            raise ValueError(f"unexpected joint order in the URDF: {names}")
        self.joint_names = JOINT_NAMES
        self.effort_limits = np.asarray(self.model.effortLimit, dtype=float)
        self.velocity_limits = np.asarray(self.model.velocityLimit, dtype=float)
        self.lower_limits = np.asarray(self.model.lowerPositionLimit, dtype=float)
        self.upper_limits = np.asarray(self.model.upperPositionLimit, dtype=float)

    @property
    def dof(self) -> int:
        """Number of joints n."""
        return self.model.nv

    def state(self, q: np.ndarray, v: np.ndarray) -> RobotState:
        """Compute kinematics and dynamics at (q [rad], q̇ [rad/s]) in one pass."""
        model, data = self.model, self.data
        pin.computeAllTerms(model, data, q, v)
        pin.updateFramePlacement(model, data, self.tool_frame)
        jac = pin.getFrameJacobian(model, data, self.tool_frame, pin.LOCAL_WORLD_ALIGNED)
        placement = data.oMf[self.tool_frame]
        twist = jac @ v
        return RobotState(
            joint_positions=np.array(q, dtype=float),
            joint_velocities=np.array(v, dtype=float),
            tool_position=placement.translation.copy(),
            tool_rotation=placement.rotation.copy(),
            tool_velocity=twist[:3],
            tool_angular_velocity=twist[3:],
            jacobian=jac.copy(),
            mass_matrix=_symmetric(data.M),
            nonlinear_effects=data.nle.copy(),
        )

    def gravity_torques(self, q: np.ndarray) -> np.ndarray:
        """G(q) [N·m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) [kg·m²], full symmetric."""
        return _symmetric(pin.crba(self.model, self.data, q))

    def tool_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics: tool tip position [m] and rotation matrix."""
        pin.framesForwardKinematics(self.model, self.data, q)
        placement = self.data.oMf[self.tool_frame]
        return placement.translation.copy(), placement.rotation.copy()

    def tool_motion(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tool tip position [m] and linear velocity [m/s] in the world frame (kinematics only, cheap)."""
        pin.forwardKinematics(self.model, self.data, q, v)
        placement = pin.updateFramePlacement(self.model, self.data, self.tool_frame)
        velocity = pin.getFrameVelocity(self.model, self.data, self.tool_frame, pin.LOCAL_WORLD_ALIGNED)
        return placement.translation.copy(), velocity.linear.copy()

    def tool_positions(self, joint_positions: np.ndarray) -> np.ndarray:
        """Tool tip positions [m] (N, 3) for a sequence of configurations (N, n)."""
        return np.array([self.tool_pose(q)[0] for q in joint_positions])
