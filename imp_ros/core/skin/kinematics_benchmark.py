"""Cost of the skin's spatial mapping (TaxelKinematics.world_taxels) for the default layout, on one core."""

from __future__ import annotations

import time

import numpy as np

from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.skin.layout import default_layout_path, load_layout
from imp_ros.core.skin.taxel_kinematics import TaxelKinematics


def bench_kinematics(calls: int = 20000) -> dict[str, float]:
    """world_taxels calls/s and µs per call (median of 1000-call batches) on random configurations."""
    layout = load_layout(default_layout_path())
    robot = RobotModel(load_robot_config().tool)
    kinematics = TaxelKinematics(layout, robot)
    configurations = np.random.default_rng(0).uniform(-np.pi, np.pi, (1000, robot.dof))
    batches = []
    for _ in range(max(1, calls // len(configurations))):
        start = time.perf_counter()
        for q in configurations:
            kinematics.world_taxels(q)
        batches.append((time.perf_counter() - start) / len(configurations))
    per_call = float(np.median(batches))
    return {"taxels": float(layout.count), "world_taxels_calls_per_s": 1.0 / per_call,
            "world_taxels_us": per_call * 1e6}
