"""Robot defaults from ``config/robot.yaml``: the probe tool, the working plane, reach and home pose."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from imp_ros import paths
from imp_ros.core.robot_description import ToolSpec
from imp_ros.core.scenario import Reach


@dataclass(frozen=True)
class RobotConfig:
    """tool_height: m above the table top; home_xy: m; home_yaw: rad; joint_guess: rad (IK branch)."""

    tool: ToolSpec
    tool_height: float
    reach: Reach
    home_xy: tuple[float, float]
    home_yaw: float
    joint_guess: tuple[float, ...]

    def home_position(self, table_height: float) -> np.ndarray:
        """Tool tip position [m] at home for a table top at ``table_height`` [m]."""
        return np.array([self.home_xy[0], self.home_xy[1], table_height + self.tool_height])


def load_robot_config(path: Path | None = None) -> RobotConfig:
    """Read ``config/robot.yaml`` (or ``path``)."""
    path = path or paths.config_dir() / "robot.yaml"
    data = yaml.safe_load(Path(path).read_text())["robot"]
    return RobotConfig(
        tool=ToolSpec(**data["tool"]),
        tool_height=float(data["tool_height"]),
        reach=Reach(**data["reach"]),
        home_xy=tuple(data["home"]["tool_xy"]),
        home_yaw=float(data["home"]["tool_yaw"]),
        joint_guess=tuple(data["home"]["joint_guess"]),
    )
