"""Fake hardware node: the PyBullet arm, table and objects standing in for the real robot.

Publishes /joint_states (position, velocity, effort) at ``state_rate``, /clock at ``clock_rate`` (every
rclpy subscriber costs ~0.2 ms of CPU per message here, and the nodes that run on sim time need
the clock only for their timers and receive stamps), the objects' true
poses on /ground_truth/objects (evaluation only) and /diagnostics. Takes joint effort or velocity
commands on /joint_command (sensor_msgs/JointState, stamped with the state they answer).
Stands in for the TacSuit skin controller too: at ``skin_rate`` it senses the simulated skin
(imp_ros.sim.skin) and sends the frames of the wire protocol (docs/tacsuit_protocol.md) over UDP
to ``skin_host:skin_port``, stamped with the device's own clock, as the real controller would.
Paced to the wall clock by default, or to ``realtime_factor`` sim seconds per wall second below 1, for
a machine that cannot keep the graph's message rates in real time (the controller is then given the
same factor for its latency, imp_ros/core/control/reaction_latency.py); with ``realtime: false`` it
steps in lock-step: each state
waits for the command that answers it, so a run never depends on the machine's load. The nodes
outside that loop rely on two facts of this node (imp_ros/core/lockstep.py): skin frame s (from 0)
is sensed at sim time (s + 1) / skin_rate, and it is sent right after the first state at or past
that instant. ``lockstep_speed_limit`` is not needed for that (the bringup no longer sets it).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from imp_msgs.msg import ObjectStates
from rclpy.executors import Executor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from imp_ros import paths
from imp_ros.core.control.inverse_kinematics import home_joint_positions
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.scenario import load_scenario
from imp_ros.core.skin.calibration import CalibrationError, default_calibration_path, load_calibration
from imp_ros.core.skin.layout import LayoutError, default_layout_path, load_layout
from imp_ros.core.skin.protocol import encode_frame
from imp_ros.drivers.tacsuit_transport import UdpSender
from imp_ros.nodes.conversions import diagnostics, to_seconds, to_time_msg, vector_or_none
from imp_ros.nodes.history import STREAM_DEPTH
from imp_ros.nodes.params import Param, ParameterError, declare_parameters
from imp_ros.nodes.runner import MATCH_SETTLE, ROS_INTERNAL_TOPICS, run_node, running
from imp_ros.nodes.timing import REALTIME_FACTOR_RANGE
from imp_ros.sim.skin import DeviceClock, SimulatedSkin, SkinNoise
from imp_ros.sim.world import SimWorld

PARAMS = [
    Param("scenario", "default", "scenario file or name under config/scenarios"),
    Param("physics_rate", 1000.0, "physics steps per second [Hz]", 100.0, 10000.0),
    Param("state_rate", 500.0, "rate of /joint_states [Hz]; divides physics_rate", 50.0, 2000.0),
    Param("clock_rate", 100.0, "rate of /clock [Hz]; divides state_rate (above it: with every state)", 10.0, 2000.0),
    Param("realtime", True, "pace to the wall clock; false: lock-step with the controller, as fast as it goes"),
    Param("realtime_factor", 1.0, "real time: sim seconds per wall second (below 1: slower than the wall "
          "clock, for a machine that cannot keep the graph's rates)", *REALTIME_FACTOR_RANGE),
    Param("lockstep_timeout", 0.5, "wall time [s] to wait for a command before re-publishing the state", 0.01, 10.0),
    Param("lockstep_speed_limit", 0.0, "lock-step: at most this many times real time (0: no limit)", 0.0, 100.0),
    Param("command_timeout", 0.05, "sim time [s] without a fresh command before the brakes engage", 0.001, 1.0),
    Param("ground_truth_rate", 100.0, "rate of /ground_truth/objects [Hz]", 1.0, 1000.0),
    Param("gui", False, "open a PyBullet window"),
    Param("wait_for_subscribers", 0, "before time starts, wait (up to 30 s wall) until /joint_states has this "
          "many subscribers, so that none misses the run's start (the bringup sets it)", 0, 100),
    Param("wait_for_recorder", "", "before time starts, wait (up to the same 30 s) until the node of this name "
          "subscribes to every topic there is, so that the bag has each from t = 0 (the bringup sets it)"),
    Param("skin", True, "simulate the TacSuit skin and send its frames over UDP"),
    Param("skin_rate", 200.0, "skin frames per second [Hz]; divides physics_rate", 1.0, 1000.0),
    Param("skin_host", "127.0.0.1", "address the skin frames are sent to (the driver bridge)"),
    Param("skin_port", 47000, "UDP port the skin frames are sent to", 1, 65535),
    Param("skin_layout", "", "taxel layout file; empty: config/skin/layout.yaml"),
    Param("skin_calibration", "", "the simulated device's true per-taxel gains and offsets; empty: config/skin/calibration.yaml"),
    Param("skin_proximity_noise", 0.0005, "standard deviation of the sensed proximity [m]", 0.0, 0.05),
    Param("skin_force_noise", 0.01, "standard deviation of the sensed force [N]", 0.0, 10.0),
    Param("skin_clock_offset", 1000.0, "device clock reading at sim time 0 [s]", 0.0, 1.0e6),
    Param("skin_clock_drift", 20.0, "device clock rate error [ppm]", -1000.0, 1000.0),
    Param("skin_seed", 0, "seed of the skin noise", 0, 2**31 - 1),
]


class FakeHardware(Node):
    """Steps the world and exchanges states and commands."""

    def __init__(self) -> None:
        super().__init__("fake_hardware")
        p = declare_parameters(self, PARAMS)
        steps = p["physics_rate"] / p["state_rate"]
        if abs(steps - round(steps)) > 1e-9:
            raise ParameterError(f"state_rate {p['state_rate']} Hz must divide physics_rate {p['physics_rate']} Hz")
        self.p = p
        self.steps_per_state = int(round(steps))
        self.state_period = 1.0 / p["state_rate"]
        self.wall_period = self.state_period / p["realtime_factor"]  # real time: wall seconds per state
        config = load_robot_config()
        scenario = load_scenario(paths.scenario_path(p["scenario"]), config.reach)
        robot = RobotModel(config.tool)
        home = home_joint_positions(robot, config, scenario.table.height)
        self.world = SimWorld(scenario, config.tool, home, time_step=1.0 / p["physics_rate"], gui=p["gui"])
        self.joint_names = list(robot.joint_names)
        self.skin, self.skin_sender, self.steps_per_skin_frame = self._make_skin(p)
        self.physics_index = 0
        self.skin_frames: list[bytes] = []  # encoded frames waiting for the next state
        self.states_per_truth = max(1, int(round(p["state_rate"] / p["ground_truth_rate"])))
        self.states_per_clock = max(1, int(round(p["state_rate"] / p["clock_rate"])))
        self.states_per_diagnostic = int(round(p["state_rate"]))
        self.clock_pub = self.create_publisher(Clock, "/clock", 10)
        self.state_pub = self.create_publisher(JointState, "/joint_states", STREAM_DEPTH)
        self.truth_pub = self.create_publisher(ObjectStates, "/ground_truth/objects", STREAM_DEPTH)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(JointState, "/joint_command", self.on_command, 10)
        self.command: tuple[str, np.ndarray, float] | None = None
        self.answered_stamp = -1.0
        self.rejected = 0
        self.brake_cycles = 0  # stale command (the controller fell silent)
        self.startup_brake_cycles = 0  # no command yet
        self.overruns = 0
        self.wall_start = time.monotonic()
        self.index = 0

    def _make_skin(self, p: dict) -> tuple[SimulatedSkin | None, UdpSender | None, int]:
        """The simulated skin, its UDP sender and the physics steps per frame (None, None, 0 when off)."""
        if not p["skin"]:
            return None, None, 0
        steps = p["physics_rate"] / p["skin_rate"]
        if abs(steps - round(steps)) > 1e-9:
            raise ParameterError(f"skin_rate {p['skin_rate']} Hz must divide physics_rate {p['physics_rate']} Hz")
        try:
            layout = load_layout(Path(p["skin_layout"]) if p["skin_layout"] else default_layout_path())
            calibration = load_calibration(Path(p["skin_calibration"]) if p["skin_calibration"]
                                           else default_calibration_path())
            skin = SimulatedSkin(self.world, layout, calibration,
                                 SkinNoise(p["skin_proximity_noise"], p["skin_force_noise"]),
                                 DeviceClock(p["skin_clock_offset"], p["skin_clock_drift"]), p["skin_seed"])
        except (LayoutError, CalibrationError) as error:
            raise ParameterError(f"skin: {error}") from None
        return skin, UdpSender(p["skin_host"], p["skin_port"]), int(round(steps))

    @property
    def sim_time(self) -> float:
        """Time [s] of the current state."""
        return self.index * self.state_period

    def on_command(self, msg: JointState) -> None:
        """Store a valid effort or velocity command; count and drop a bad one."""
        stamp = to_seconds(msg.header.stamp)
        self.answered_stamp = stamp
        effort = vector_or_none(msg.effort, len(self.joint_names)) if len(msg.effort) else None
        velocity = vector_or_none(msg.velocity, len(self.joint_names)) if len(msg.velocity) else None
        if (effort is None) == (velocity is None) or list(msg.name) not in ([], self.joint_names):
            self.rejected += 1
            return
        self.command = ("effort", effort, stamp) if effort is not None else ("velocity", velocity, stamp)

    def publish_state(self) -> None:
        """Publish /clock and /joint_states for the current instant (and the periodic extras)."""
        stamp = to_time_msg(self.sim_time)
        if self.index % self.states_per_clock == 0:
            self.clock_pub.publish(Clock(clock=stamp))
        q, v, effort = self.world.joint_state()
        msg = JointState(name=self.joint_names, position=q.tolist(), velocity=v.tolist(), effort=effort.tolist())
        msg.header.stamp = stamp
        self.state_pub.publish(msg)
        self.send_skin_frames()
        if self.index % self.states_per_truth == 0:
            self.publish_truth(stamp)
        if self.index % self.states_per_diagnostic == 0:
            self.diag_pub.publish(
                diagnostics(stamp, "fake_hardware", DiagnosticStatus.OK, "running",
                            {"sim_time": round(self.sim_time, 3), "rejected_commands": self.rejected,
                             "brake_cycles": self.brake_cycles, "startup_brake_cycles": self.startup_brake_cycles,
                             "realtime": self.p["realtime"], "realtime_factor": self.p["realtime_factor"],
                             "overruns": self.overruns, "wall_time": round(time.monotonic() - self.wall_start, 3),
                             "wall_epoch": round(self.wall_start, 6),  # monotonic [s] of sim time 0 (real time:
                             # sim time t at wall_epoch + t / realtime_factor)
                             **self.skin_diagnostics()})
            )

    def skin_diagnostics(self) -> dict[str, object]:
        """Frames sent and dropped by the simulated skin, contacts on links without taxels."""
        if self.skin is None:
            return {"skin": False}
        return {"skin_frames_sent": self.skin_sender.sent, "skin_frames_dropped": self.skin_sender.dropped,
                "skin_unsensed_contacts": self.skin.unsensed_contacts}

    def publish_truth(self, stamp) -> None:
        """Publish the objects' true poses and peak contact forces."""
        truth = self.world.object_states()
        msg = ObjectStates(
            names=list(truth.names), kinds=list(truth.kinds),
            x=truth.positions[:, 0].tolist(), y=truth.positions[:, 1].tolist(), z=truth.positions[:, 2].tolist(),
            yaw=truth.yaws.tolist(), radius=truth.radii.tolist(), contact_force=truth.contact_force.tolist(),
        )
        msg.header.stamp = stamp
        self.truth_pub.publish(msg)

    def apply_command(self) -> None:
        """Apply the latest command; the brakes while there is none yet or it is stale."""
        command = self.command
        if command is None:
            self.world.engage_brakes()  # no controller yet
            self.startup_brake_cycles += 1
        elif self.sim_time - command[2] > self.p["command_timeout"]:
            self.world.engage_brakes()
            self.brake_cycles += 1
        elif command[0] == "effort":
            self.world.command_torques(command[1])
        else:
            self.world.command_velocities(command[1])

    def wait_for_answer(self, executor: Executor) -> None:
        """Lock-step: spin until the command answering the current state arrives; re-publish on timeout."""
        deadline = time.monotonic() + self.p["lockstep_timeout"]
        while running() and abs(self.answered_stamp - self.sim_time) > 1e-7:
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                self.publish_state()
                deadline = time.monotonic() + self.p["lockstep_timeout"]

    def hold_speed_limit(self, executor: Executor, start: float) -> None:
        """Lock-step: spin while sim time runs ahead of ``lockstep_speed_limit`` × the wall time since
        ``start`` (0: no limit). The real-time loop answers as fast as it can; the nodes that are not
        in it (the environment understanding, the recorder) must keep up with it on the same cores."""
        if self.p["lockstep_speed_limit"] > 0.0:
            spin_until(executor, start + self.sim_time / self.p["lockstep_speed_limit"])

    def step_physics(self) -> None:
        """One state period of physics, sensing a skin frame at each skin period (sent with the next state)."""
        for _ in range(self.steps_per_state):
            self.world.step()
            self.physics_index += 1
            if self.skin is not None and self.physics_index % self.steps_per_skin_frame == 0:
                self.skin_frames.append(encode_frame(self.skin.sense()))

    def send_skin_frames(self) -> None:
        """Send the frames sensed since the previous state: after that state's /clock, so that a bridge
        on sim time never receives a frame sensed later than its clock reads (modulo DDS delivery)."""
        for frame in self.skin_frames:
            self.skin_sender.send(frame)
        self.skin_frames.clear()

    def close(self) -> None:
        """Close the skin link and disconnect the physics."""
        if self.skin_sender is not None:
            self.skin_sender.close()
        self.world.close()

    def wait_for_subscribers(self, executor: Executor, timeout: float = 30.0) -> None:
        """Hold time at 0 until /joint_states has ``wait_for_subscribers`` subscribers and the node
        ``wait_for_recorder`` subscribes to every topic (or ``timeout`` [s] wall), then ``MATCH_SETTLE``
        more, spinning: the counts are the writers' side of the matches, and a reader matched only after
        the first samples were sent misses them (``runner.wait_for_matched``; a real-time bag's
        /joint_command began 134 ms late once, though the recorder had subscribed)."""
        deadline = time.monotonic() + timeout
        while running() and (self.state_pub.get_subscription_count() < self.p["wait_for_subscribers"]
                             or self.unrecorded_topics()):
            if time.monotonic() > deadline:
                self.get_logger().warning(f"{self.state_pub.get_subscription_count()} of "
                                          f"{self.p['wait_for_subscribers']} subscribers, topics not recorded "
                                          f"{self.unrecorded_topics()} after {timeout:.0f} s: starting")
                return
            executor.spin_once(timeout_sec=0.01)
        settled = time.monotonic() + MATCH_SETTLE
        while running() and time.monotonic() < settled:
            executor.spin_once(timeout_sec=0.01)

    def unrecorded_topics(self) -> list[str]:
        """The published topics the node ``wait_for_recorder`` does not subscribe to yet (none without
        one; a recorder skips /rosout and /parameter_events unless told otherwise, and a topic that
        nobody publishes)."""
        recorder = self.p["wait_for_recorder"]
        if not recorder:
            return []
        return [topic for topic, _ in self.get_topic_names_and_types()
                if topic not in ROS_INTERNAL_TOPICS and self.count_publishers(topic)
                and not any(info.node_name == recorder for info in self.get_subscriptions_info_by_topic(topic))]

    def run(self, executor: Executor) -> None:
        """Main loop: publish, wait (lock-step) or pace (real time), command, step."""
        self.wait_for_subscribers(executor)
        start = self.wall_start = time.monotonic()
        while running():
            self.publish_state()
            if self.p["realtime"]:
                deadline = start + (self.index + 1) * self.wall_period
                if time.monotonic() - deadline > self.wall_period:
                    self.overruns += 1  # more than one period behind the (paced) wall clock
                spin_until(executor, deadline)
            else:
                self.wait_for_answer(executor)
                self.hold_speed_limit(executor, start)
            self.apply_command()
            self.step_physics()
            self.index += 1


def spin_until(executor: Executor, deadline: float) -> None:
    """Serve callbacks until the monotonic clock reaches ``deadline`` [s] (or shutdown is asked)."""
    while running() and (remaining := deadline - time.monotonic()) > 0:
        executor.spin_once(timeout_sec=remaining)


def main() -> None:
    """Entry point of ``imp_fake_hardware``."""
    run_node("fake_hardware", FakeHardware, FakeHardware.run)


if __name__ == "__main__":
    main()
