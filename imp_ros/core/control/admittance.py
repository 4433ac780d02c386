"""Admittance mode (paper eq. 40): q̇* from the planner's velocity change Δv.

The paper writes q̇* = J⁻¹(Δv + J̇ q̇). Read physically: Δv is the change of tool velocity the
planner asks for over its period, relative to the measured tool velocity ẋ, so the commanded
planar velocity is v* = ẋ_xy + Δv (bounded, and free of wind-up when the tool is blocked). Then

    v₅ = [v*_x, v*_y, k_h (z_ref − z), k_h e_tilt]        height and tilt held by velocity feedback
    q̇* = J₅⁺ v₅ + (I − J₅⁺ J₅) k_p (q₀ − q)               J₅⁺ = J₅ᵀ (J₅ J₅ᵀ + λ² I)⁻¹ (damped)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imp_ros.core.control.limits import clamp_norm
from imp_ros.core.control.robot_model import RobotState
from imp_ros.core.control.tool_task import hold_error, task_jacobian


@dataclass(frozen=True)
class AdmittanceGains:
    """hold_rate k_h [1/s]; posture_rate k_p [1/s]; damping λ [m] of the pseudo-inverse; max_tool_speed [m/s]."""

    hold_rate: float = 20.0
    posture_rate: float = 2.0
    damping: float = 0.01
    max_tool_speed: float = 0.25


def damped_pseudo_inverse(jac: np.ndarray, damping: float) -> np.ndarray:
    """J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹."""
    rows = jac.shape[0]
    return jac.T @ np.linalg.inv(jac @ jac.T + damping * damping * np.eye(rows))


def planar_velocity_command(state: RobotState, delta_v: np.ndarray, gains: AdmittanceGains) -> np.ndarray:
    """v*_xy = ẋ_xy + Δv [m/s], bounded by ``max_tool_speed``; formed once per planner command."""
    return clamp_norm(state.tool_velocity[:2] + delta_v, gains.max_tool_speed)


def admittance_velocities(
    state: RobotState,
    planar_velocity: np.ndarray,
    height: float,
    posture: np.ndarray,
    gains: AdmittanceGains,
) -> np.ndarray:
    """q̇* [rad/s] moving the tool at ``planar_velocity`` [m/s] (x, y), holding height and tilt."""
    planar = planar_velocity
    error, _ = hold_error(state, height)
    task_velocity = np.concatenate((planar, gains.hold_rate * error))
    jac = task_jacobian(state)
    pinv = damped_pseudo_inverse(jac, gains.damping)
    null_projector = np.eye(state.joint_positions.size) - np.linalg.pinv(jac) @ jac  # exact projector: no task leak
    posture_velocity = gains.posture_rate * (posture - state.joint_positions)
    return pinv @ task_velocity + null_projector @ posture_velocity


def joint_hold_velocities(state: RobotState, hold_position: np.ndarray, rate: float) -> np.ndarray:
    """q̇ [rad/s] that keeps the arm at ``hold_position`` [rad]: k (q_h − q)."""
    return rate * (hold_position - state.joint_positions)
