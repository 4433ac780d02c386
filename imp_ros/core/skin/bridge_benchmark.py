"""Cost of the driver bridge's core (TaxelStream.receive_datagram) per 215-taxel frame, on one core.

One frame: decode, sequence check, clock alignment, calibration, joint state at the sensed stamp,
forward kinematics of every taxel, status bits. The node adds the message fill and two publishes
on top; its own arrival → publish latency is on its /diagnostics (latency_median_ms, latency_p99_ms).
"""

from __future__ import annotations

import time

import numpy as np

from imp_ros import paths
from imp_ros.core.control.inverse_kinematics import home_joint_positions
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.skin.calibration import from_si, load_calibration
from imp_ros.core.skin.layout import default_layout_path, load_layout
from imp_ros.core.skin.protocol import SkinFrame, encode_frame
from imp_ros.core.skin.taxel_stream import TaxelStream

FRAME_RATE = 200.0  # Hz
JOINT_RATE = 500.0  # Hz


def bench_bridge(frames: int = 4000) -> dict[str, float]:
    """µs per frame of receive_datagram (median, p99, max) on a 200 Hz stream with 500 Hz joint states
    of a moving arm; some taxels near or pressed, so that every branch runs."""
    layout = load_layout(default_layout_path())
    calibration = load_calibration(paths.config_dir("skin/calibration.yaml") / "skin" / "calibration.yaml")
    config = load_robot_config()
    robot = RobotModel(config.tool)
    stream = TaxelStream(layout, calibration, robot)
    home = home_joint_positions(robot, config, 0.0)
    rng = np.random.default_rng(0)
    proximity = np.where(rng.random(layout.count) < 0.2, rng.uniform(0.0, 0.09, layout.count), np.inf)
    force = np.where(rng.random(layout.count) < 0.05, rng.uniform(0.5, 10.0, layout.count), 0.0)
    raw_proximity, raw_force = from_si(calibration, proximity, force, layout.proximity_range)
    status = np.zeros(layout.count, np.uint8)
    start = 100.0  # s, ROS time of the first frame
    durations = np.empty(frames)
    next_joint = 0
    for k in range(frames):
        t = start + k / FRAME_RATE
        while next_joint / JOINT_RATE <= k / FRAME_RATE:
            stamp = start + next_joint / JOINT_RATE
            stream.add_joint_state(stamp, robot.joint_names, home + 0.1 * np.sin(stamp))
            next_joint += 1
        data = encode_frame(SkinFrame(k, t - 90.0, raw_proximity, raw_force, status))
        begin = time.perf_counter()
        reading = stream.receive_datagram(data, t + 2e-4, t)
        durations[k] = time.perf_counter() - begin
        if reading is None:
            raise RuntimeError(f"the stream dropped a benchmark frame: {stream.health(t).values}")
    micros = durations * 1e6
    return {"taxels": float(layout.count), "frame_us_median": float(np.median(micros)),
            "frame_us_p99": float(np.percentile(micros, 99)), "frame_us_max": float(micros.max())}
