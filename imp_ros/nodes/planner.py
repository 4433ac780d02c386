"""Reactive planner node: joint states → F* (/planner/force) and Δv (/planner/delta_v) at 100 Hz.

Ticks on the robot's clock: on the first /joint_states message at or past each multiple of the
period, it plans from that state (tool position and velocity by forward kinematics) and stamps
its outputs with that state's stamp. It needs no clock of its own (no /clock, use_sim_time false):
robot time comes with the states, and /diagnostics are stamped with the latest one. Publishes the
planned state x* (/planner/planned_pose, geometry_msgs/PoseStamped) and the progress through the
targets (/planner/status, imp_msgs/PlannerStatus).
"""

from __future__ import annotations

import math
import time
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from imp_msgs.msg import PlannerStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from imp_ros import paths
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.planning.planner import PlannerOutput, PlannerParams, ReactivePlanner
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.scenario import load_scenario
from imp_ros.nodes.conversions import diagnostics, to_seconds, to_time_msg, vector_or_none
from imp_ros.nodes.params import Param, declare_parameters
from imp_ros.nodes.runner import run_node
from imp_ros.nodes.timing import CycleTimer

PARAMS = [
    Param("scenario", "default", "scenario file or name under config/scenarios (targets, tolerance)"),
    Param("rate", 100.0, "planner tick rate [Hz]", 1.0, 1000.0),
    Param("energy_radius", 0.08, "radius r_p of the local energy domain [m]", 0.005, 1.0),
    Param("attraction_gain", 100.0, "k_g of the attractive field [N/m]", 0.0, 10000.0),
    Param("viscous_gain", 200.0, "k_d of the viscous field [N·s/m]", 0.0, 10000.0),
    Param("max_force", 30.0, "bound on |F*| [N]", 0.0, 200.0),
    Param("virtual_mass", 4.0, "virtual mass m_a turning F* into Δv [kg]", 0.01, 1000.0),
    Param("status_rate", 10.0, "rate of /planner/status [Hz]", 0.1, 1000.0),
]


class PlannerNode(Node):
    """Converts messages and calls ``ReactivePlanner.tick`` once per period."""

    def __init__(self) -> None:
        super().__init__("planner")
        p = declare_parameters(self, PARAMS)
        config = load_robot_config()
        scenario = load_scenario(paths.scenario_path(p["scenario"]), config.reach)
        self.robot = RobotModel(config.tool)
        self.period = 1.0 / p["rate"]
        self.planner = ReactivePlanner(
            PlannerParams(p["energy_radius"], p["attraction_gain"], p["viscous_gain"], p["max_force"],
                          p["virtual_mass"], self.period),
            np.array(scenario.targets),
            scenario.target_tolerance,
        )
        self.force_pub = self.create_publisher(WrenchStamped, "/planner/force", 10)
        self.delta_v_pub = self.create_publisher(TwistStamped, "/planner/delta_v", 10)
        self.pose_pub = self.create_publisher(PoseStamped, "/planner/planned_pose", 10)
        self.status_pub = self.create_publisher(PlannerStatus, "/planner/status", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(JointState, "/joint_states", self.on_state, 10)
        self.create_timer(1.0, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.next_tick = 0.0
        self.ticks_per_status = max(1, int(round(p["rate"] / p["status_rate"])))
        self.tick_count = 0
        self.timer = CycleTimer()
        self.tick_walls: deque[float] = deque(maxlen=2000)  # wall time [s] of the latest ticks
        self.bad_states = 0
        self.last_active = -1
        self.last_state_stamp = -math.inf  # s, robot time of the newest joint state

    def on_state(self, msg: JointState) -> None:
        """Tick on the first state at or past the next period boundary."""
        stamp = to_seconds(msg.header.stamp)
        self.last_state_stamp = max(self.last_state_stamp, stamp)
        if stamp < self.next_tick - 1e-7:
            return
        n = self.robot.dof
        q, v = vector_or_none(msg.position, n), vector_or_none(msg.velocity, n)
        if q is None or v is None:
            self.bad_states += 1
            return
        self.next_tick = (math.floor(stamp / self.period + 1e-6) + 1) * self.period
        self.tick_walls.append(time.monotonic())
        with self.timer:
            position, velocity = self.robot.tool_motion(q, v)
            out = self.planner.tick(position[:2], velocity[:2], stamp)
        self.publish(out, msg, position[2])

    def publish(self, out: PlannerOutput, state: JointState, height: float) -> None:
        """F*, Δv, x* and (periodically or on progress) the status, all stamped with the state's stamp."""
        stamp = state.header.stamp
        wrench = WrenchStamped()
        wrench.header.stamp, wrench.header.frame_id = stamp, "world"
        wrench.wrench.force.x, wrench.wrench.force.y = float(out.force[0]), float(out.force[1])
        self.force_pub.publish(wrench)
        twist = TwistStamped()
        twist.header = wrench.header
        twist.twist.linear.x, twist.twist.linear.y = float(out.delta_v[0]), float(out.delta_v[1])
        self.delta_v_pub.publish(twist)
        pose = PoseStamped()
        pose.header = wrench.header
        pose.pose.position.x, pose.pose.position.y = float(out.planned_position[0]), float(out.planned_position[1])
        pose.pose.position.z = float(height)
        pose.pose.orientation.x = 1.0  # tool pointing down: 180° about x
        pose.pose.orientation.w = 0.0
        self.pose_pub.publish(pose)
        if self.tick_count % self.ticks_per_status == 0 or out.active_target != self.last_active:
            status = PlannerStatus(active_target=out.active_target, target_count=len(out.reached_times),
                                   reached_time=list(out.reached_times))
            status.header = wrench.header
            self.status_pub.publish(status)
            self.last_active = out.active_target
        self.tick_count += 1

    def publish_diagnostics(self) -> None:
        """Tick compute time and wall-clock period jitter on /diagnostics."""
        values: dict[str, object] = {"ticks": self.tick_count, "bad_joint_states": self.bad_states,
                                     "active_target": self.planner.active_target, **self.timer.summary()}
        walls = np.fromiter(self.tick_walls, float)
        if walls.size > 2:
            jitter = np.abs(np.diff(walls) - self.period) * 1e3
            values.update(period_jitter_median_ms=round(float(np.median(jitter)), 4),
                          period_jitter_p99_ms=round(float(np.percentile(jitter, 99)), 4))
        self.diag_pub.publish(diagnostics(to_time_msg(max(self.last_state_stamp, 0.0)), "planner", DiagnosticStatus.OK,
                                          "planning", values))


def main() -> None:
    """Entry point of ``imp_planner``."""
    run_node("planner", PlannerNode)


if __name__ == "__main__":
    main()
