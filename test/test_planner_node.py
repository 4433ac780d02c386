"""The planner node in real time ticks on the skin frame of its tick's own instant (graph tests).

A test node stands in for the fake hardware and the bridge: joint states every 2 ms and, right after
the state of each 5 ms instant, the skin contacts sensed at that instant with the joint state that
placed them, as the bridge publishes them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import numpy as np
import pytest
from conftest import spin_once, Graph, node_spec, ros_participant, wait_until
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from imp_msgs.msg import MotionIntent, TaxelArray
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray
from rclpy.node import Node
from sensor_msgs.msg import JointState

from imp_ros.bag.reader import status_values
from imp_ros.core.planning.belief import ObjectBelief
from imp_ros.core.planning.planner import PlannerOutput
from imp_ros.core.skin.taxel_stream import STATUS_CONTACT, STATUS_VALID, TaxelReading
from imp_ros.nodes.conversions import to_seconds, to_time_msg
from imp_ros.nodes.planner import FORCE_SCALE, MARKER_COLOURS, planner_markers
from imp_ros.nodes.skin_messages import to_msg

pytestmark = [pytest.mark.graph, pytest.mark.alone]

STATE_PERIOD = 0.002  # s
FRAME_PERIOD = 0.005  # s
RUN_START = 2.0  # s, sim time the measured run starts at; the warm-up ticks before it
JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
          "wrist_3_joint")
Q_HOME = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]  # rad, any pose: the test looks at stamps only


def pressed(stamp: float, joint_state: bool = True) -> TaxelArray:
    """One taxel pressed with 1 N, sensed at ``stamp`` [s], with the arm's joint state then (or without)."""
    reading = TaxelReading(stamp=stamp, sequence=int(round(stamp / FRAME_PERIOD)), ids=np.array([7], np.uint32),
                           positions=np.array([[0.4, 0.1, 0.1]]), normals=np.array([[1.0, 0.0, 0.0]]),
                           proximity=np.array([0.0]), force=np.array([1.0]),
                           status=np.array([STATUS_VALID | STATUS_CONTACT], np.uint8),
                           joint_positions=np.array(Q_HOME) if joint_state else None,
                           joint_velocities=np.zeros(6) if joint_state else None)
    return to_msg(reading, JOINTS)


class Hardware:
    """Publishes states and frames by hand and keeps the planner's intents and diagnostics."""

    def __init__(self) -> None:
        self.node = Node("test_hardware")
        self.state_pub = self.node.create_publisher(JointState, "/joint_states", 100)
        self.contact_pub = self.node.create_publisher(TaxelArray, "/skin/contacts", 100)
        self.intents: dict[float, float] = {}  # tick stamp → contact stamp [s]
        self.forces: dict[float, np.ndarray] = {}  # tick stamp → F* [N] of its intent
        self.outputs: dict[str, dict[float, np.ndarray]] = {"force": {}, "delta_v": {}, "planned_pose": {}}
        self.diagnostics: dict[str, str] = {}
        self.node.create_subscription(MotionIntent, "/planner/intent", self._on_intent, 100)
        for topic, kind, vector in (("force", WrenchStamped, lambda m: m.wrench.force),
                                    ("delta_v", TwistStamped, lambda m: m.twist.linear),
                                    ("planned_pose", PoseStamped, lambda m: m.pose.position)):
            self.node.create_subscription(kind, f"/planner/{topic}", self._keeper(self.outputs[topic], vector), 100)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.markers: dict[float, list[str]] = {}  # stamp → the namespaces of /planner/markers then
        self.node.create_subscription(MarkerArray, "/planner/markers", self._on_markers, 10)

    def _on_markers(self, msg: MarkerArray) -> None:
        self.markers[round(to_seconds(msg.markers[0].header.stamp), 6)] = [m.ns for m in msg.markers]

    def _on_intent(self, msg: MotionIntent) -> None:
        self.intents[round(to_seconds(msg.header.stamp), 6)] = round(to_seconds(msg.contact_stamp), 6)
        self.forces[round(to_seconds(msg.header.stamp), 6)] = np.array(msg.force)

    @staticmethod
    def _keeper(kept: dict[float, np.ndarray], vector):
        def keep(msg) -> None:
            v = vector(msg)
            kept[round(to_seconds(msg.header.stamp), 6)] = np.array([v.x, v.y])
        return keep

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith("planner"):
                self.diagnostics = status_values(status)

    def spin(self, seconds: float = 0.0) -> None:
        """Handle what has arrived, for at least ``seconds`` of wall time."""
        deadline = time.monotonic() + seconds
        spin_once(self.node, timeout_sec=0.0)
        while time.monotonic() < deadline:
            spin_once(self.node, timeout_sec=0.001)

    def run(self, start: float, seconds: float, skip_frames: set[int] = frozenset(),
            no_joint_state: set[int] = frozenset()) -> None:
        """States from ``start`` [s] for ``seconds`` of robot time at about real time; the frame of each 5 ms
        instant 1 ms after the first state at or past it (frames whose index is in ``skip_frames`` never come,
        those in ``no_joint_state`` come without one)."""
        for k in range(int(round(seconds / STATE_PERIOD))):
            stamp = start + k * STATE_PERIOD
            self.publish_state(stamp)
            self.spin(0.001)
            frame = math.floor(stamp / FRAME_PERIOD + 1e-6)
            if stamp - frame * FRAME_PERIOD < STATE_PERIOD - 1e-9 and frame not in skip_frames:
                self.contact_pub.publish(pressed(frame * FRAME_PERIOD, frame not in no_joint_state))
            self.spin(0.001)

    def publish_state(self, stamp: float) -> None:
        """The arm at home, at rest, stamped ``stamp`` [s]."""
        state = JointState(name=list(JOINTS), position=Q_HOME, velocity=[0.0] * 6)
        state.header.stamp = to_time_msg(stamp)
        self.state_pub.publish(state)


@pytest.fixture
def hardware() -> Iterator[Hardware]:
    with ros_participant(Hardware) as hardware:
        yield hardware


def _ticks_after_start(graph: Graph, hardware: Hardware, frame_period: float = FRAME_PERIOD, mode: str = "impedance",
                       **run: set[int]) -> dict[float, float]:
    """Start the planner, warm it up until it ticks, then 0.4 s of states and frames: its ticks' contact stamps
    (those of the warm-up dropped, from every topic kept)."""
    graph.start(node_spec("planner", frame_period=frame_period, mode=mode))
    wait_until(lambda: hardware.contact_pub.get_subscription_count() > 0
               and hardware.node.count_publishers("/planner/intent") > 0, 30, hardware.spin, "the planner")
    starts = iter(np.arange(0.1, 1.9, 0.02))
    wait_until(lambda: hardware.run(next(starts), 0.02) or bool(hardware.intents), 30, None, "the planner's first tick")
    graph.alive()
    hardware.run(RUN_START, 0.4, **run)
    hardware.spin(0.2)
    # the warm-up's messages may come in late, on one topic and not another (an intent of 0.13 s after a
    # clear, its Δv before it): what was kept of them goes
    for kept in (hardware.intents, hardware.forces, *hardware.outputs.values(), hardware.markers):
        for stamp in [t for t in kept if t < RUN_START]:
            del kept[stamp]
    return dict(hardware.intents)


def test_a_real_time_tick_is_on_the_frame_of_its_own_instant_and_needs_no_joint_states(graph: Graph,
                                                                                       hardware: Hardware) -> None:
    ticks = _ticks_after_start(graph, hardware, skip_frames={round(2.2 / FRAME_PERIOD)},
                               no_joint_state={round(2.3 / FRAME_PERIOD)})
    assert hardware.state_pub.get_subscription_count() == 0, "the planner takes no /joint_states"
    assert all(math.isclose(contact, t, abs_tol=1e-9) for t, contact in ticks.items()), ticks
    # the frame of 2.2 s never comes: the next one, 5 ms later, ticks in its place, and the next tick is on
    # time; the frame of 2.3 s has no joint state to plan from: the next one ticks in its place too
    late = {2.205, 2.305}
    assert late <= set(ticks) and not {2.2, 2.3} & set(ticks), sorted(ticks)
    on_time = sorted(set(ticks) - late)
    assert on_time == [round(RUN_START + 0.01 * k, 6) for k in range(40) if k not in (20, 30)], on_time
    wait_until(lambda: int(hardware.diagnostics.get("bad_joint_states", 0)) >= 1, 5, hardware.spin,
               "the planner's diagnostics to count the frame without a joint state")


def test_without_a_skin_a_tick_is_on_the_joint_states_with_the_newest_frame(graph: Graph, hardware: Hardware) -> None:
    ticks = _ticks_after_start(graph, hardware, frame_period=0.0)
    assert len(ticks) >= 30, ticks
    assert all(math.isclose(t * 100, round(t * 100), abs_tol=1e-6) for t in ticks), "ticks on the 10 ms grid"
    older = [t for t, contact in ticks.items() if math.isclose(contact, t - FRAME_PERIOD, abs_tol=1e-6)]
    assert len(older) >= len(ticks) - 2, f"ticks not on the frame 5 ms older: {ticks}"


def test_with_a_skin_and_no_frames_the_planner_is_silent_and_says_why(graph: Graph, hardware: Hardware) -> None:
    planner = graph.start(node_spec("planner", frame_period=FRAME_PERIOD))
    wait_until(lambda: hardware.contact_pub.get_subscription_count() > 0, 30, hardware.spin, "the planner")
    for k in range(1500):  # 3 s of states, no frame
        hardware.publish_state(0.1 + k * STATE_PERIOD)
        hardware.spin(0.002)
    assert not hardware.intents, "a tick without its frame"
    wait_until(lambda: any("no tick for a second" in line for line in planner.tail()), 5, hardware.spin,
               "the planner's warning")
    graph.alive()


@pytest.mark.parametrize("mode, command", [("impedance", "force"), ("admittance", "delta_v")])
def test_the_planner_publishes_the_command_of_the_controllers_mode_only_and_x_star_at_the_status_rate(
        graph: Graph, hardware: Hardware, mode: str, command: str) -> None:
    ticks = _ticks_after_start(graph, hardware, mode=mode)
    other = "delta_v" if command == "force" else "force"
    assert hardware.node.count_publishers(f"/planner/{other}") == 0 and not hardware.outputs[other]
    sent = hardware.outputs[command]
    assert len(ticks) >= 35 and set(sent) == set(ticks), (sorted(sent), sorted(ticks))
    # Δv = F* T / m_a (config/planner.yaml: T = 10 ms, m_a = 4 kg); F* is the intent's
    scale = 1.0 if command == "force" else 0.01 / 4.0
    assert max(np.linalg.norm(f) for f in hardware.forces.values()) > 0.1, "F* pulls to the target"
    for stamp, value in sent.items():
        np.testing.assert_allclose(value, hardware.forces[stamp][:2] * scale, rtol=1e-9, atol=1e-12)
    poses = sorted(hardware.outputs["planned_pose"])
    assert 3 <= len(poses) <= 5 and set(poses) <= set(ticks), poses  # one tick in ten, at status_rate 10 Hz
    assert np.diff(poses) == pytest.approx(0.1, abs=1e-6), poses
    assert set(hardware.markers) == set(poses), "the markers come with x*"
    for namespaces in hardware.markers.values():
        assert namespaces[0] == "" and {"energy_domain", "local_target", "planned_state", "force"} <= set(namespaces)


@pytest.mark.parametrize("wrist_radius, named", [(0.01, "must be at least the tool's radius 0.02 m"),
                                                 (0.5, "wrist_radius")], ids=["narrower_than_the_probe", "range"])
def test_a_wrist_narrower_than_the_probe_or_out_of_range_stops_the_node_with_a_message(graph: Graph, wrist_radius,
                                                                                       named) -> None:
    process = graph.start(node_spec("planner", wrist_radius=wrist_radius))
    code = process.popen.wait(30)
    process.wait_or_kill(5)
    output = "\n".join(process.tail(50))
    assert code == 2 and "wrist_radius" in output and named in output, output


def test_the_markers_draw_the_objects_as_the_planner_took_them_and_f_star_from_the_tool() -> None:
    out = PlannerOutput(force=np.array([4.0, -2.0]), delta_v=np.zeros(2), planned_position=np.array([0.45, 0.01]),
                        active_target=0, reached_times=(math.nan,), local_target=np.array([0.48, 0.02]))
    seen = [(ObjectBelief(3, np.array([0.55, 0.0]), 0.07, "unknown"), False),  # widened for the wrist: 5 + 2 cm
            (ObjectBelief(5, np.array([0.40, 0.12]), 0.04, "elastic"), True)]  # blocking: gone round
    tool = np.array([0.40, 0.0, 0.03])
    markers = planner_markers(Header(frame_id="world"), out, tool, seen, 0.08).markers
    assert markers[0].action == Marker.DELETEALL
    by_ns = {(m.ns, m.id): m for m in markers[1:]}
    assert by_ns[("objects", 3)].scale.x == pytest.approx(0.14) and by_ns[("objects", 5)].scale.x == pytest.approx(0.08)
    assert (by_ns[("objects", 5)].color.r, by_ns[("objects", 5)].color.g) == pytest.approx(MARKER_COLOURS["inoperable"][:2])
    assert by_ns[("energy_domain", 0)].scale.x == pytest.approx(0.16)
    assert by_ns[("local_target", 0)].pose.position.x == pytest.approx(0.48)
    start, end = by_ns[("force", 0)].points
    assert (end.x - start.x, end.y - start.y) == pytest.approx((4.0 * FORCE_SCALE, -2.0 * FORCE_SCALE))
    assert start.z == pytest.approx(0.03) and all(m.header.frame_id == "world" for m in markers)
