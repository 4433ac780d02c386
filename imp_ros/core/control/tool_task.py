"""The tool task shared by both control modes: planar motion, stiff height and tilt hold.

The task has five rows, all in the world frame: [x, y, z, ω_x, ω_y]. Rows x, y carry the planner's
command; z holds the working height; ω_x, ω_y hold the tool pointing straight down. The sixth
direction (yaw about the tool axis) is left to a null-space posture.
"""

from __future__ import annotations

import numpy as np

from imp_ros.core.control.robot_model import RobotState

TASK_ROWS = (0, 1, 2, 3, 4)


def task_jacobian(state: RobotState) -> np.ndarray:
    """J₅ (5 × n): the tool Jacobian rows [v_x, v_y, v_z, ω_x, ω_y]."""
    return state.jacobian[TASK_ROWS, :]


def tilt_error(rotation: np.ndarray) -> np.ndarray:
    """Rotation vector [rad] (world ω_x, ω_y) that turns the tool axis toward straight down.

    With a the tool axis (third column), a × (−e_z) = (−a_y, a_x, 0): exact direction, magnitude sin(tilt).
    """
    axis = rotation[:, 2]
    return np.array([-axis[1], axis[0]])


def hold_error(state: RobotState, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Errors of the held rows [z, ω_x, ω_y]: position/angle error [m, rad] and rate [m/s, rad/s]."""
    error = np.array([height - state.tool_position[2], *tilt_error(state.tool_rotation)])
    rate = np.array([state.tool_velocity[2], *state.tool_angular_velocity[:2]])
    return error, rate
