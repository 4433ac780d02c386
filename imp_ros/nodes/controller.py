"""Low-level controller node: planner command (F* or Δv) + joint states → joint command, each cycle.

Runs on every /joint_states message (the joint-state rate). Impedance mode reads F* from
/planner/force (geometry_msgs/WrenchStamped, force x, y used) and sends efforts; admittance mode
reads Δv from /planner/delta_v (geometry_msgs/TwistStamped, linear x, y used) and sends velocities,
both on /joint_command (sensor_msgs/JointState) stamped with the state they answer. It needs no
clock of its own (no /clock, use_sim_time false): it runs on the joint states' stamps, robot time
in simulation as on hardware, and stamps its /diagnostics with the latest one. With
``lockstep`` it waits, at each planner tick, for the planner's command computed from that same
state (so that a lock-step run is deterministic), unless the planner has gone silent. In real
time, with ``react_on_command``, a fresh planner command also runs the cycle at once on the
latest state (if that state is at most ``react_max_state_age`` old): the command reaches the arm
when it arrives, not at the next state, up to a state period later.

In real time (not ``lockstep``) it measures the end-to-end reaction latency, from the sensing
instant of a skin contact to the first command computed from the planner tick that used it
(imp_ros/core/control/reaction_latency.py, where the clocks and the reading's error are written):
/planner/intent gives each tick's contact stamp (``contact_stamp``, keyed by the tick's header
stamp, the same as its /planner/force), and the joint states' receipt times map robot time onto the
monotonic clock (at ``realtime_factor`` robot seconds per wall second: 1 on a robot, the fake
hardware's own factor when it is paced slower). /diagnostics carries its median, p99, count and
segments (``latency_*``), in wall time.
"""

from __future__ import annotations

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TwistStamped, WrenchStamped
from imp_msgs.msg import MotionIntent
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from imp_ros.core.control.admittance import AdmittanceGains
from imp_ros.core.control.controller import CONTROL_MODES, ControllerParams, LowLevelController
from imp_ros.core.control.impedance import ImpedanceGains
from imp_ros.core.control.inverse_kinematics import home_joint_positions
from imp_ros.core.control.reaction_latency import ClockOffset, ReactionLatency
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import load_robot_config
from imp_ros.nodes.conversions import diagnostics, to_seconds, to_time_msg, vector_or_none
from imp_ros.nodes.history import STREAM_DEPTH
from imp_ros.nodes.params import Param, declare_parameters
from imp_ros.nodes.runner import run_node
from imp_ros.nodes.timing import REALTIME_FACTOR_RANGE, CycleTimer

PARAMS = [
    Param("mode", "impedance", "control mode", choices=CONTROL_MODES),
    Param("table_height", 0.0, "table-top height [m]; the tool works tool_height above it", -1.0, 2.0),
    Param("max_force", 30.0, "Cartesian force limit on F* [N]", 0.0, 200.0),
    Param("watchdog_timeout", 0.05, "hold when no fresh planner command for this long [s]", 0.002, 5.0),
    Param("hold_frequency", 30.0, "impedance: height/tilt hold natural frequency [rad/s]", 1.0, 200.0),
    Param("posture_frequency", 4.0, "impedance: null-space posture natural frequency [rad/s]", 0.0, 100.0),
    Param("hold_stop_frequency", 60.0, "impedance: joint hold natural frequency when holding [rad/s]", 1.0, 200.0),
    Param("hold_rate", 20.0, "admittance: height/tilt hold rate [1/s]", 0.0, 200.0),
    Param("posture_rate", 2.0, "admittance: null-space posture rate [1/s]", 0.0, 100.0),
    Param("pinv_damping", 0.01, "admittance: damping λ of the pseudo-inverse [m]", 0.0, 1.0),
    Param("max_tool_speed", 0.25, "admittance: planar tool speed limit [m/s]", 0.0, 2.0),
    Param("lockstep", False, "wait at each planner tick for the planner's command for the same state"),
    Param("planner_period", 0.01, "planner tick period [s] (lock-step waits on its multiples)", 0.001, 1.0),
    Param("lockstep_timeout", 0.5, "wall time [s] after which a silent planner is no longer waited for", 0.01, 10.0),
    Param("realtime_factor", 1.0, "real time: robot seconds per wall second of the joint states' clock (1 on a "
          "robot; the fake hardware's realtime_factor), for the reaction latency", *REALTIME_FACTOR_RANGE),
    Param("react_on_command", True, "real time: run the cycle on the latest state as soon as a planner command comes"),
    Param("react_max_state_age", 0.003, "real time: the latest state's greatest age [s, wall] for that cycle", 0.0, 0.1),
]


class ControllerNode(Node):
    """Converts messages and calls ``LowLevelController`` once per joint state."""

    def __init__(self) -> None:
        super().__init__("controller")
        p = declare_parameters(self, PARAMS)
        self.p = p
        config = load_robot_config()
        self.robot = RobotModel(config.tool)
        posture = home_joint_positions(self.robot, config, p["table_height"])
        params = ControllerParams(
            mode=p["mode"],
            working_height=p["table_height"] + config.tool_height,
            max_force=p["max_force"],
            watchdog_timeout=p["watchdog_timeout"],
            impedance=ImpedanceGains(p["hold_frequency"], p["posture_frequency"], p["hold_stop_frequency"]),
            admittance=AdmittanceGains(p["hold_rate"], p["posture_rate"], p["pinv_damping"], p["max_tool_speed"]),
        )
        self.controller = LowLevelController(self.robot, params, posture)
        self.command_pub = self.create_publisher(JointState, "/joint_command", STREAM_DEPTH)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(JointState, "/joint_states", self.on_state, 10)
        if p["mode"] == "impedance":
            self.create_subscription(WrenchStamped, "/planner/force", self.on_force, 10)
        else:
            self.create_subscription(TwistStamped, "/planner/delta_v", self.on_delta_v, 10)
        self.measure_latency = not p["lockstep"]  # in lock-step, sim time is not paced to the wall clock
        if self.measure_latency:
            self.create_subscription(MotionIntent, "/planner/intent", self.on_intent, 10)
        self.clock_offset = ClockOffset(rate=p["realtime_factor"])
        self.latency = ReactionLatency(rate=p["realtime_factor"])
        self.command_tick = -math.inf  # s, header stamp of the planner tick of the F* / Δv in use
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self.check_pending, clock=steady)
        self.create_timer(1.0, self.publish_diagnostics, clock=steady)
        self.timer = CycleTimer()
        self.last_planner_stamp = -math.inf
        self.planner_alive = True
        self.joint_names = list(self.robot.joint_names)
        self.pending: JointState | None = None  # lock-step: the state waiting for its planner command
        self.pending_since = 0.0
        self.last_state_stamp = -math.inf
        self.last_state: JointState | None = None  # real time: the state a fresh command is applied on
        self.last_state_received = -math.inf  # s, monotonic
        self.react = p["react_on_command"] and not p["lockstep"]
        self.last_command: JointState | None = None
        self.bad_states = 0

    # --- planner commands ----------------------------------------------------------------------
    def _planner_command(self, stamp: float, accepted: bool) -> None:
        self.last_planner_stamp = max(self.last_planner_stamp, stamp)
        self.planner_alive = True
        if self.pending is not None and self.last_planner_stamp >= to_seconds(self.pending.header.stamp) - 1e-7:
            self.release_pending()
        elif (
            accepted and self.react and self.last_state is not None
            and time.monotonic() - self.last_state_received <= self.p["react_max_state_age"]
        ):
            self.process(self.last_state)

    def on_force(self, msg: WrenchStamped) -> None:
        """F* from the planner (x, y used)."""
        stamp = min(to_seconds(msg.header.stamp), self.last_state_stamp)
        force = np.array([msg.wrench.force.x, msg.wrench.force.y])
        accepted = self.controller.set_planar_force(force, stamp)
        if accepted:
            self.command_tick = to_seconds(msg.header.stamp)
        self._planner_command(stamp, accepted)

    def on_delta_v(self, msg: TwistStamped) -> None:
        """Δv from the planner (x, y used)."""
        stamp = min(to_seconds(msg.header.stamp), self.last_state_stamp)
        delta_v = np.array([msg.twist.linear.x, msg.twist.linear.y])
        accepted = self.controller.set_delta_v(delta_v, stamp)
        if accepted:
            self.command_tick = to_seconds(msg.header.stamp)
        self._planner_command(stamp, accepted)

    def on_intent(self, msg: MotionIntent) -> None:
        """The sensing stamp of the contact behind a planner tick's command (reaction latency only)."""
        self.latency.on_tick(to_seconds(msg.header.stamp), to_seconds(msg.contact_stamp))

    # --- control cycle ------------------------------------------------------------------------
    def _is_planner_tick(self, stamp: float) -> bool:
        ticks = stamp / self.p["planner_period"]
        return abs(ticks - round(ticks)) < 1e-6

    def on_state(self, msg: JointState) -> None:
        """One joint state: compute now, or (lock-step, planner tick) wait for the planner's command."""
        stamp = to_seconds(msg.header.stamp)
        if self.measure_latency:
            self.clock_offset.update(stamp, time.monotonic())
        if stamp <= self.last_state_stamp:
            if stamp == self.last_state_stamp and self.last_command is not None and self.pending is None:
                self.command_pub.publish(self.last_command)  # the state was re-sent: our answer was lost
            return
        self.last_state_stamp = stamp
        self.last_state, self.last_state_received = msg, time.monotonic()
        if (
            self.p["lockstep"]
            and self.planner_alive
            and self._is_planner_tick(stamp)
            and self.last_planner_stamp < stamp - 1e-7
        ):
            self.pending = msg
            self.pending_since = time.monotonic()
            return
        self.process(msg)

    def check_pending(self) -> None:
        """Stop waiting for a planner that has gone silent; the watchdog then holds the arm."""
        if self.pending is not None and time.monotonic() - self.pending_since > self.p["lockstep_timeout"]:
            self.planner_alive = False
            self.get_logger().warning("planner silent: no longer waiting for it in lock-step")
            self.release_pending()

    def release_pending(self) -> None:
        """Run the control cycle of the state that waited for the planner."""
        state, self.pending = self.pending, None
        self.process(state)

    def process(self, msg: JointState) -> None:
        """Run the control law on one state and publish the command."""
        n = self.robot.dof
        q = vector_or_none(msg.position, n)
        v = vector_or_none(msg.velocity, n)
        if q is None or v is None or list(msg.name) != self.joint_names:
            self.bad_states += 1
            return
        with self.timer:
            command = self.controller.compute(q, v, to_seconds(msg.header.stamp))
        if self.measure_latency and not command.holding:
            self.latency.on_command(self.command_tick, to_seconds(msg.header.stamp),
                                    self.clock_offset.to_robot_time(time.monotonic()))
        out = JointState(name=self.joint_names)
        out.header.stamp = msg.header.stamp
        if command.effort is not None:
            out.effort = command.effort.tolist()
        else:
            out.velocity = command.velocity.tolist()
        self.command_pub.publish(out)
        self.last_command = out

    def publish_diagnostics(self) -> None:
        """Mode, hold state and counters on /diagnostics."""
        c = self.controller
        level = DiagnosticStatus.WARN if c.holding else DiagnosticStatus.OK
        message = "holding: no fresh planner command" if c.holding else "tracking planner command"
        values = {
            "mode": c.params.mode,
            "holding": c.holding,
            "watchdog_holds": c.watchdog.hold_count,
            "rejected_commands": c.rejected_commands,
            "clamped_commands": c.clamped_commands,
            "bad_joint_states": self.bad_states,
            **self.timer.summary(),
        }
        if self.measure_latency:
            values.update(self.latency.summary(), clock_offset=round(self.clock_offset.offset, 6))
        self.diag_pub.publish(diagnostics(to_time_msg(max(self.last_state_stamp, 0.0)), "controller", level, message, values))


def main() -> None:
    """Entry point of ``imp_controller``."""
    run_node("controller", ControllerNode)


if __name__ == "__main__":
    main()
