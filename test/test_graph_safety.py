"""Safety in the running graph: watchdog hold, NaN commands refused, a killed run's bag (graph tests)."""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from conftest import REALTIME_FACTOR, Graph, node_spec, ros_participant, spin_once, wait_until
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from imp_ros.bag.reader import joint_states_arrays, status_values
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import load_robot_config

pytestmark = [pytest.mark.graph, pytest.mark.alone]


class Probe:
    """The test's own node: watches joint states (tool speed by FK), diagnostics and planner commands."""

    def __init__(self) -> None:
        self.node = Node("test_probe")
        self.robot = RobotModel(load_robot_config().tool)
        self.speeds: list[tuple[float, float]] = []  # (sim time [s], planar tool speed [m/s])
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.diagnostics_stamp: dict[str, float] = {}  # robot time [s] of each node's latest diagnostics
        self.last_force_stamp = -math.inf
        self.node.create_subscription(JointState, "/joint_states", self._on_state, 100)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.node.create_subscription(WrenchStamped, "/planner/force", self._on_force, 10)
        self.force_pub = self.node.create_publisher(WrenchStamped, "/planner/force", 10)
        self.command_pub = self.node.create_publisher(JointState, "/joint_command", 10)

    def _on_state(self, msg: JointState) -> None:
        _, velocity = self.robot.tool_motion(np.array(msg.position), np.array(msg.velocity))
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.speeds.append((stamp, float(np.linalg.norm(velocity[:2]))))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.diagnostics[status.name] = status_values(status)
            self.diagnostics_stamp[status.name] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9

    def _on_force(self, msg: WrenchStamped) -> None:
        self.last_force_stamp = max(self.last_force_stamp, msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)

    def spin(self, seconds: float = 0.05) -> None:
        """Handle what arrived for ``seconds`` of wall time."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            spin_once(self.node, timeout_sec=0.01)

    @property
    def sim_time(self) -> float:
        """Latest joint-state stamp [s]."""
        return self.speeds[-1][0] if self.speeds else -math.inf


@pytest.fixture
def probe() -> Iterator[Probe]:
    """An rclpy context and probe node for one test."""
    with ros_participant(Probe) as probe:
        yield probe


def _start_moving_graph(graph: Graph, probe: Probe, lockstep: bool) -> None:
    paced = {} if lockstep else {"realtime_factor": REALTIME_FACTOR}
    graph.start(node_spec("fake_hardware", realtime=not lockstep, **paced))
    graph.start(node_spec("controller", lockstep=lockstep, **paced))
    graph.start(node_spec("planner", frame_period=0.0))  # no skin here: it ticks on the joint states
    wait_until(lambda: probe.last_force_stamp > 1.0 and bool(probe.speeds) and probe.speeds[-1][1] > 0.03, 60, probe.spin,
               "the tool to cruise under planner commands")
    graph.alive()


@pytest.mark.parametrize("lockstep", [False, True], ids=["realtime", "lockstep"])
def test_watchdog_holds_the_arm_when_the_planner_is_killed(graph: Graph, probe: Probe, lockstep: bool) -> None:
    _start_moving_graph(graph, probe, lockstep)
    planner = next(p for p in graph.processes if p.name == "planner")
    planner.popen.send_signal(signal.SIGKILL)
    planner.popen.wait(5)
    probe.spin(0.3)
    last_command = probe.last_force_stamp
    wait_until(lambda: probe.sim_time > last_command + 0.5, 30, probe.spin, "0.5 s of sim time after the kill")
    after = [s for t, s in probe.speeds if t >= last_command + 0.2]
    assert after and max(after) < 1e-3, f"tool still moving at {max(after) * 1e3:.2f} mm/s 0.2 s after the last command"
    # diagnostics come once a second: the latest may be from before the planner's first command
    wait_until(lambda: probe.diagnostics_stamp.get("controller", -math.inf) > last_command + 0.2, 5, probe.spin,
               "the controller's diagnostics after the kill")
    assert probe.diagnostics["controller"]["holding"] == "True"
    assert int(probe.diagnostics["controller"]["watchdog_holds"]) >= 1


def test_nan_commands_are_refused_and_counted(graph: Graph, probe: Probe) -> None:
    graph.start(node_spec("fake_hardware", realtime_factor=REALTIME_FACTOR))
    graph.start(node_spec("controller", realtime_factor=REALTIME_FACTOR))
    wait_until(lambda: len(probe.speeds) > 100, 60, probe.spin, "joint states")
    wait_until(lambda: "controller" in probe.diagnostics, 10, probe.spin, "controller diagnostics")
    bad = WrenchStamped()
    bad.wrench.force.x = float("nan")
    bad.wrench.force.y = 1.0
    sec = probe.sim_time
    bad.header.stamp.sec, bad.header.stamp.nanosec = int(sec), int((sec % 1) * 1e9)
    wrong = JointState(name=[], effort=[float("inf")] * 6)
    for _ in range(3):
        probe.force_pub.publish(bad)
        probe.command_pub.publish(wrong)
        probe.spin(0.1)
    wait_until(lambda: int(probe.diagnostics["controller"]["rejected_commands"]) >= 3, 10, probe.spin,
               "the controller to count the NaN forces")
    wait_until(lambda: int(probe.diagnostics.get("fake_hardware", {}).get("rejected_commands", 0)) >= 3, 10,
               probe.spin, "the fake hardware to count the inf efforts")
    assert probe.diagnostics["controller"]["holding"] == "True"
    assert max(s for _, s in probe.speeds[-200:]) < 1e-3
    graph.alive()


def test_recorder_killed_midway_leaves_a_readable_bag(graph: Graph, probe: Probe, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    _start_moving_graph(graph, probe, lockstep=True)
    recorder = graph.start(node_spec("recorder", output=str(bag), use_sim_time=True))
    wait_until(lambda: any("Recording /joint_states" in line for line in recorder.tail(50)), 30, probe.spin,
               "the recorder to subscribe to /joint_states")
    start_wall, start_sim = time.monotonic(), probe.sim_time
    probe.spin(4.0)
    sim_per_wall = (probe.sim_time - start_sim) / (time.monotonic() - start_wall)
    recorder.popen.send_signal(signal.SIGKILL)
    recorder.popen.wait(5)
    killed_at = probe.sim_time
    stamps, _, _, _ = joint_states_arrays(bag)
    assert stamps.size > 100
    lost = killed_at - stamps[-1]
    assert lost <= sim_per_wall * 1.0 + 0.3, f"lost {lost:.2f} s of sim time ({sim_per_wall:.2f} sim s per wall s)"


def test_a_recorder_starved_for_five_seconds_loses_no_joint_state(graph: Graph, probe: Probe, tmp_path: Path) -> None:
    """The publishers keep ``history.STREAM_DEPTH`` messages: a stopped recorder gets them all when it goes on
    (one lagged 4.5 s in a loaded real-time run)."""
    bag = tmp_path / "bag"
    graph.start(node_spec("fake_hardware"))
    recorder = graph.start(node_spec("recorder", output=str(bag), use_sim_time=True))
    wait_until(lambda: any("Recording /joint_states" in line for line in recorder.tail(50)), 30, probe.spin,
               "the recorder to subscribe to /joint_states")
    recording = probe.sim_time  # −inf until the probe has its first joint state (discovery can be slow)
    wait_until(lambda: probe.sim_time > max(recording, 0.0) + 1.0, 30, probe.spin, "1 s of joint states")
    recorder.popen.send_signal(signal.SIGSTOP)
    stopped_at = probe.sim_time
    probe.spin(5.0)
    recorder.popen.send_signal(signal.SIGCONT)
    probe.spin(2.0)
    graph.alive()
    recorder.popen.send_signal(signal.SIGINT)
    assert recorder.popen.wait(10) == 0
    stamps, _, _, _ = joint_states_arrays(bag)
    assert stamps[0] < stopped_at - 0.5 and stamps[-1] > stopped_at + 6.0, (stamps[0], stopped_at, stamps[-1])
    gaps = np.diff(np.unique(stamps))
    worst = int(np.argmax(gaps))
    assert gaps[worst] < 0.003, f"{gaps[worst] * 1e3:.0f} ms of joint states missing after {stamps[worst]:.3f} s"
