"""Impedance mode (paper eqs. 35, 38–39): τ* = J₅ᵀ F₅ + Nᵀ τ_posture + C(q, q̇)q̇ + G(q).

    F₅ = [F*_x, F*_y, 0, 0, 0] + Λ₅ a_hold      force of the planner plus the height/tilt hold
    a_hold = ω_h² e − 2 ω_h ė                   critically damped hold, e from tool_task.hold_error
    Λ₅ = (J₅ M⁻¹ J₅ᵀ)⁻¹                          task-space inertia (where M applies)
    Nᵀ = I − J₅ᵀ (M⁻¹ J₅ᵀ Λ₅)ᵀ                   dynamically consistent null-space projector
    τ_posture = M (ω_p² (q₀ − q) − 2 ω_p q̇)     posture in the remaining direction (tool yaw)

F*_x, F*_y [N] are the planar force the planner asks for (eq. 34, F* = −∇U).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from imp_ros.core.control.robot_model import RobotState
from imp_ros.core.control.tool_task import hold_error, task_jacobian


@dataclass(frozen=True)
class ImpedanceGains:
    """hold_frequency ω_h [rad/s] of the height/tilt hold; posture_frequency ω_p [rad/s]; hold_stop_frequency [rad/s] of the joint hold."""

    hold_frequency: float = 30.0
    posture_frequency: float = 4.0
    hold_stop_frequency: float = 60.0


@functools.cache
def _identity(size: int) -> np.ndarray:
    """The (size, size) identity, read-only (made once: the control cycle is short)."""
    identity = np.eye(size)
    identity.flags.writeable = False
    return identity


def impedance_torques(
    state: RobotState,
    planar_force: np.ndarray,
    height: float,
    posture: np.ndarray,
    gains: ImpedanceGains,
) -> np.ndarray:
    """τ* [N·m] that applies ``planar_force`` [N] (x, y) at the tool, holding ``height`` [m] and tilt."""
    mass = state.mass_matrix
    jac = task_jacobian(state)
    mass_inv_jt = np.linalg.solve(mass, jac.T)
    task_inertia = np.linalg.inv(jac @ mass_inv_jt)
    error, rate = hold_error(state, height)
    w = gains.hold_frequency
    accel = np.zeros(5)
    accel[2:] = w * w * error - 2.0 * w * rate
    force = task_inertia @ accel
    force[:2] += planar_force
    wp = gains.posture_frequency
    posture_torque = mass @ (wp * wp * (posture - state.joint_positions) - 2.0 * wp * state.joint_velocities)
    null_projector_t = _identity(state.joint_positions.size) - jac.T @ (mass_inv_jt @ task_inertia).T
    return jac.T @ force + null_projector_t @ posture_torque + state.nonlinear_effects


def joint_hold_torques(state: RobotState, hold_position: np.ndarray, gains: ImpedanceGains) -> np.ndarray:
    """τ [N·m] that stops the arm at ``hold_position`` [rad]: M (ω² (q_h − q) − 2 ω q̇) + C q̇ + G."""
    w = gains.hold_stop_frequency
    accel = w * w * (hold_position - state.joint_positions) - 2.0 * w * state.joint_velocities
    return state.mass_matrix @ accel + state.nonlinear_effects
