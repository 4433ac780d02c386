"""The planner node in real time takes the skin frame of its tick's own instant (graph tests).

A test node stands in for the fake hardware: joint states every 2 ms and, right after the state of
each 5 ms instant, the skin contacts sensed at that instant, as the fake hardware sends them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import numpy as np
import pytest
import rclpy
from conftest import Graph, node_spec, ros_participant, wait_until
from diagnostic_msgs.msg import DiagnosticArray
from imp_msgs.msg import MotionIntent, TaxelArray
from rclpy.node import Node
from sensor_msgs.msg import JointState

from imp_ros.core.skin.taxel_stream import STATUS_CONTACT, STATUS_VALID, TaxelReading
from imp_ros.nodes.conversions import to_seconds, to_time_msg
from imp_ros.nodes.skin_messages import to_msg

pytestmark = pytest.mark.graph

STATE_PERIOD = 0.002  # s
FRAME_PERIOD = 0.005  # s
JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
          "wrist_3_joint")
Q_HOME = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]  # rad, any pose: the test looks at stamps only


def pressed(stamp: float) -> TaxelArray:
    """One taxel pressed with 1 N, sensed at ``stamp`` [s]."""
    reading = TaxelReading(stamp=stamp, sequence=int(round(stamp / FRAME_PERIOD)), ids=np.array([7], np.uint32),
                           positions=np.array([[0.4, 0.1, 0.1]]), normals=np.array([[1.0, 0.0, 0.0]]),
                           proximity=np.array([0.0]), force=np.array([1.0]),
                           status=np.array([STATUS_VALID | STATUS_CONTACT], np.uint8),
                           joint_positions=np.array(Q_HOME), joint_velocities=np.zeros(6))
    return to_msg(reading, JOINTS)


class Hardware:
    """Publishes states and frames by hand and keeps the planner's intents and diagnostics."""

    def __init__(self) -> None:
        self.node = Node("test_hardware")
        self.state_pub = self.node.create_publisher(JointState, "/joint_states", 100)
        self.contact_pub = self.node.create_publisher(TaxelArray, "/skin/contacts", 100)
        self.intents: dict[float, float] = {}  # tick stamp → contact stamp [s]
        self.diagnostics: dict[str, str] = {}
        self.node.create_subscription(MotionIntent, "/planner/intent", self._on_intent, 100)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)

    def _on_intent(self, msg: MotionIntent) -> None:
        self.intents[round(to_seconds(msg.header.stamp), 6)] = round(to_seconds(msg.contact_stamp), 6)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith("planner"):
                self.diagnostics = {kv.key: kv.value for kv in status.values}

    def spin(self, seconds: float = 0.0) -> None:
        """Handle what has arrived, for at least ``seconds`` of wall time."""
        deadline = time.monotonic() + seconds
        rclpy.spin_once(self.node, timeout_sec=0.0)
        while time.monotonic() < deadline:
            rclpy.spin_once(self.node, timeout_sec=0.001)

    def run(self, start: float, seconds: float, skip_frames: set[int] = frozenset()) -> None:
        """States from ``start`` [s] for ``seconds`` of robot time at about real time; the frame of each 5 ms
        instant 1 ms after the first state at or past it (frames whose index is in ``skip_frames`` never come)."""
        for k in range(int(round(seconds / STATE_PERIOD))):
            stamp = start + k * STATE_PERIOD
            self.publish_state(stamp)
            self.spin(0.001)
            frame = math.floor(stamp / FRAME_PERIOD + 1e-6)
            if stamp - frame * FRAME_PERIOD < STATE_PERIOD - 1e-9 and frame not in skip_frames:
                self.contact_pub.publish(pressed(frame * FRAME_PERIOD))
            self.spin(0.001)


    def publish_state(self, stamp: float) -> None:
        """The arm at home, at rest, stamped ``stamp`` [s]."""
        state = JointState(name=list(JOINTS), position=Q_HOME, velocity=[0.0] * 6)
        state.header.stamp = to_time_msg(stamp)
        self.state_pub.publish(state)

    def burst(self, start: float, states: int, frame_delay: float) -> None:
        """``states`` states from ``start`` [s] at once, as a fake hardware behind the wall clock sends them,
        then, ``frame_delay`` [s] of wall time later, the frame of ``start``."""
        for k in range(states):
            self.publish_state(start + k * STATE_PERIOD)
        self.spin(frame_delay)
        self.contact_pub.publish(pressed(start))
        self.spin(0.001)


@pytest.fixture
def hardware() -> Iterator[Hardware]:
    with ros_participant(Hardware) as hardware:
        yield hardware


def _ticks_after_start(graph: Graph, hardware: Hardware, **overrides: object) -> dict[float, float]:
    """Start the planner, warm it up until it ticks, then 0.4 s of states and frames: its ticks' contact stamps."""
    graph.start(node_spec("planner", frame_period=FRAME_PERIOD, **overrides))
    wait_until(lambda: hardware.state_pub.get_subscription_count() > 0
               and hardware.node.count_publishers("/planner/intent") > 0, 30, hardware.spin, "the planner")
    starts = iter(np.arange(0.1, 1.9, 0.02))
    wait_until(lambda: hardware.run(next(starts), 0.02) or bool(hardware.intents), 30, None, "the planner's first tick")
    graph.alive()
    hardware.intents.clear()
    hardware.run(2.0, 0.4, skip_frames={round(2.2 / FRAME_PERIOD)})
    hardware.spin(0.2)
    return dict(hardware.intents)


def test_a_real_time_tick_waits_for_the_frame_of_its_own_instant(graph: Graph, hardware: Hardware) -> None:
    ticks = _ticks_after_start(graph, hardware)
    assert len(ticks) >= 30, ticks
    own = [t for t, contact in ticks.items() if math.isclose(contact, t, abs_tol=1e-6)]
    skipped = round(2.2, 6)
    assert len(own) >= len(ticks) - 2, f"ticks on an older frame: {ticks}"
    # the frame of 2.2 s never comes: its tick goes on frame_wait later with the frame 5 ms older
    assert math.isclose(ticks[skipped], skipped - FRAME_PERIOD, abs_tol=1e-6), ticks[skipped]
    # /diagnostics come once a second: the first one heard may be from before the skipped frame
    wait_until(lambda: int(hardware.diagnostics.get("late_frames", 0)) >= 1, 5, hardware.spin,
               "the planner's diagnostics to count the late frame")


def test_a_tick_waits_for_its_frame_in_wall_time_too_when_the_states_come_in_a_burst(graph: Graph,
                                                                                      hardware: Hardware) -> None:
    """Catching up, the fake hardware sent 8 ms of states at once: the tick of the first waits for its frame,
    1 ms of wall time later, rather than go on with the one 5 ms older at the state 4 ms on."""
    _ticks_after_start(graph, hardware)
    hardware.intents.clear()
    hardware.burst(2.5, 5, 0.001)
    hardware.run(2.51, 0.04)
    hardware.spin(0.2)
    assert math.isclose(hardware.intents[2.5], 2.5, abs_tol=1e-6), hardware.intents


def test_without_the_wait_a_tick_takes_the_frame_before_its_instant(graph: Graph, hardware: Hardware) -> None:
    ticks = _ticks_after_start(graph, hardware, frame_wait=0.0)
    assert len(ticks) >= 30, ticks
    older = [t for t, contact in ticks.items() if math.isclose(contact, t - FRAME_PERIOD, abs_tol=1e-6)]
    assert len(older) >= len(ticks) - 2, f"ticks not on the frame 5 ms older: {ticks}"
