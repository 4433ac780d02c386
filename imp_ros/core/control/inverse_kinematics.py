"""Inverse kinematics of the tool-down pose, for the home configuration and scenario checks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import RobotConfig

TOOL_DOWN = np.diag([1.0, -1.0, -1.0])  # tool z axis along −world z, x along world x


class IkError(RuntimeError):
    """The tool-down pose at the asked position was not reached."""


def tool_down_rotation(yaw: float) -> np.ndarray:
    """Rotation of a tool pointing down (−z), turned by ``yaw`` [rad] about world z."""
    c, s = np.cos(yaw), np.sin(yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return rz @ TOOL_DOWN


def solve_tool_down(
    robot: RobotModel,
    position: np.ndarray,
    yaw: float,
    initial_guess: np.ndarray,
    tolerance: float = 1e-5,
    max_iterations: int = 200,
) -> np.ndarray:
    """Joint positions [rad] putting the tool tip at ``position`` [m], pointing down, turned by ``yaw``.

    Damped Gauss–Newton on the SE(3) log error, from ``initial_guess`` (which picks the branch).
    Raises IkError when the error stays above ``tolerance`` [m or rad].
    """
    target = pin.SE3(tool_down_rotation(yaw), np.asarray(position, dtype=float))
    q = np.array(initial_guess, dtype=float)
    damping = 1e-6
    for _ in range(max_iterations):
        pin.framesForwardKinematics(robot.model, robot.data, q)
        current = robot.data.oMf[robot.tool_frame]
        error = pin.log6(current.actInv(target)).vector
        if np.linalg.norm(error) < tolerance:
            return q
        jac = pin.computeFrameJacobian(robot.model, robot.data, q, robot.tool_frame, pin.LOCAL)
        step = jac.T @ np.linalg.solve(jac @ jac.T + damping * np.eye(6), error)
        q = pin.integrate(robot.model, q, step)
    raise IkError(f"no tool-down IK solution at {np.round(position, 4).tolist()} (residual {np.linalg.norm(error):.2e})")


def tool_tilt(rotation: np.ndarray) -> float:
    """Angle [rad] between the tool axis (frame z) and straight down."""
    return float(np.arccos(np.clip(-rotation[2, 2], -1.0, 1.0)))


def home_joint_positions(robot: RobotModel, config: RobotConfig, table_height: float) -> np.ndarray:
    """Joint positions [rad] of the home pose: tool tip over the table at the working height, pointing down."""
    return solve_tool_down(robot, config.home_position(table_height), config.home_yaw, np.array(config.joint_guess))
