"""The bringup's own small rclpy node: follows /planner/status to know when a run is over."""

from __future__ import annotations

import math

import rclpy
from imp_msgs.msg import PlannerStatus
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from imp_ros.nodes.conversions import to_seconds


class RunMonitor:
    """Latest planner progress: sim time [s], targets reached so far, whether all are."""

    def __init__(self) -> None:
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node("bringup_monitor")
        self.node.create_subscription(PlannerStatus, "/planner/status", self._on_status, 10)
        self.sim_time = 0.0
        self.reached: list[float] = []
        self.done = False

    def _on_status(self, msg: PlannerStatus) -> None:
        self.sim_time = max(self.sim_time, to_seconds(msg.header.stamp))
        self.reached = [t for t in msg.reached_time if math.isfinite(t)]
        self.done = msg.target_count > 0 and msg.active_target >= msg.target_count

    def spin_for(self, seconds: float) -> None:
        """Handle status messages for up to ``seconds`` of wall time."""
        rclpy.spin_once(self.node, timeout_sec=seconds)

    def close(self) -> None:
        """Leave the graph."""
        self.node.destroy_node()
        rclpy.try_shutdown()
