"""The driver bridge node as a process (graph tests): frames over UDP and through a pty pair become
/skin/taxels and /skin/contacts stamped when sensed, bad frames are counted on /diagnostics, a stopped
stream is published stale, the tare service answers, and bad parameters stop it with status 2. The
arrival → publish latency is reported on /diagnostics; its size is the benchmark's (``./imp bench``).

The node runs with use_sim_time false here: the test is both the arm (joint states stamped with wall
time) and the skin controller (device clock = wall time through an offset and a drift); the graph's
sim-time path differs only in where the node clock's time comes from.
"""

from __future__ import annotations

import os
import signal
import socket
import time
import tty
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import rclpy
from conftest import spin_once, stop_spinning, Graph, node_spec, wait_until
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from imp_msgs.msg import TaxelArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from test_taxel_stream import Device, with_crc

from imp_ros import paths
from imp_ros.bag.reader import status_values
from imp_ros.core.control.inverse_kinematics import home_joint_positions
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.skin import taxel_stream
from imp_ros.core.skin.calibration import load_calibration, nominal_calibration, save_calibration
from imp_ros.core.skin.layout import default_layout_path, load_layout
from imp_ros.core.skin.protocol import encode_frame
from imp_ros.core.skin.taxel_kinematics import TaxelKinematics
from imp_ros.drivers.tacsuit_transport import UdpSender
from imp_ros.nodes.conversions import to_seconds

LOOPBACK = "127.0.0.1"
STAMP_TOLERANCE = 0.002  # s: loopback latency and the clock estimate before its fit (drift × a few s)
PRESSED = 5  # index of the taxel the tests press


def free_udp_port() -> int:
    """A UDP port of the loopback that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((LOOPBACK, 0))
        return probe.getsockname()[1]


class Skin:
    """The test's side: publishes joint states, sends frames, watches the bridge's topics."""

    def __init__(self, send: Callable[[bytes], None]) -> None:
        self.layout = load_layout(default_layout_path())
        self.calibration = load_calibration(paths.repo_root() / "config" / "skin" / "calibration.yaml")
        config = load_robot_config()
        robot = RobotModel(config.tool)
        self.joint_names = list(robot.joint_names)
        self.q = home_joint_positions(robot, config, 0.0)
        self.world_positions, _ = TaxelKinematics(self.layout, robot).world_taxels(self.q)
        self.device = Device(self.layout, self.calibration)
        self.device.offset = time.time() - 100.0  # the controller booted 100 s ago
        self.send = send
        self.sensed: dict[int, float] = {}  # sequence → wall time when sensed [s]
        self.taxels: list[TaxelArray] = []
        self.contacts: list[TaxelArray] = []
        self.diagnostics: dict[str, str] = {}
        self.level = b""
        self.node = Node("test_skin")
        self.joint_pub = self.node.create_publisher(JointState, "/joint_states", 10)
        self.node.create_subscription(TaxelArray, "/skin/taxels", self.taxels.append, 100)
        self.node.create_subscription(TaxelArray, "/skin/contacts", self.contacts.append, 100)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.tare_client = self.node.create_client(Trigger, "/driver_bridge/tare")
        self._last_frame = 0.0

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "driver_bridge":
                self.diagnostics = status_values(status)
                self.level = status.level

    def frame(self) -> bytes:
        """The next frame, sensed now."""
        t = time.time()
        self.sensed[self.device.sequence] = t
        return self.device.frame(t)

    def pump(self, seconds: float, frames: bool = True) -> None:
        """Joint states (stamped now) as fast as the loop goes and, with ``frames``, a frame every 5 ms."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            state = JointState(name=self.joint_names, position=self.q.tolist())
            state.header.stamp = self.node.get_clock().now().to_msg()
            self.joint_pub.publish(state)
            if frames and time.monotonic() - self._last_frame >= 0.005:
                self._last_frame = time.monotonic()
                self.send(self.frame())
            spin_once(self.node, timeout_sec=0.001)

    def tare(self) -> Trigger.Response:
        """Call ~/tare while pumping frames."""
        assert self.tare_client.wait_for_service(timeout_sec=10.0)
        future = self.tare_client.call_async(Trigger.Request())
        wait_until(future.done, 10, lambda: self.pump(0.02), "the tare service to answer")
        return future.result()

    def recent_fresh(self, count: int) -> list[TaxelArray]:
        """The fresh ones of the last ``count`` TaxelArrays (most of them): a gap in a loaded machine's frames
        longer than stale_timeout republishes the last frame stale, with its sequence, by design."""
        fresh = [msg for msg in self.taxels[-count:] if not msg.stale]
        assert len(fresh) > 0.75 * count, f"{count - len(fresh)} of the last {count} TaxelArrays stale"
        return fresh

    def check_fresh(self, msg: TaxelArray) -> None:
        """Stamp, values and positions of one /skin/taxels message against what was sent."""
        assert not msg.stale and msg.header.frame_id == "world"
        assert abs(to_seconds(msg.header.stamp) - self.sensed[msg.sequence]) < STAMP_TOLERANCE
        assert np.array_equal(np.array(msg.ids), self.layout.ids)
        np.testing.assert_allclose(np.array(msg.positions).reshape(-1, 3), self.world_positions, atol=1e-6)
        assert np.allclose(np.array(msg.force), self.device.force, atol=float(self.calibration.force_gain.max()))
        assert np.all(np.isinf(np.array(msg.proximity)))
        status = np.array(msg.status)
        assert np.all(status & TaxelArray.VALID)
        assert np.array_equal((status & TaxelArray.CONTACT) != 0, self.device.force > 0.2)


@pytest.fixture
def ros() -> Iterator[None]:
    rclpy.init()
    try:
        yield
    finally:
        stop_spinning()
        rclpy.try_shutdown()


def wait_for_taxels(skin: Skin, graph: Graph) -> None:
    wait_until(lambda: len(skin.taxels) > 20, 30, lambda: skin.pump(0.05), "/skin/taxels from the bridge")
    graph.alive()


def test_status_bits_are_the_message_constants():
    assert (taxel_stream.STATUS_VALID, taxel_stream.STATUS_NEAR, taxel_stream.STATUS_CONTACT) == (
        TaxelArray.VALID, TaxelArray.NEAR, TaxelArray.CONTACT)


@pytest.mark.graph
@pytest.mark.alone
def test_udp_frames_become_taxels_bad_ones_are_counted_stale_and_tare(graph: Graph, ros) -> None:
    port = free_udp_port()
    with UdpSender(LOOPBACK, port) as sender:  # drops (counted) until the bridge listens
        skin = Skin(sender.send)
        skin.device.force[PRESSED] = 3.0
        # the test's pump is the joint-state source: on a slow machine it stalls for more than the 5 ms
        # a robot's 500 Hz states allow (no_joint_state, and the diagnostics never OK for a whole period)
        bridge = graph.start(node_spec("driver_bridge", udp_port=port, use_sim_time=False, max_extrapolation=0.05))
        wait_for_taxels(skin, graph)
        skin.pump(0.5)
        for msg in skin.recent_fresh(50):
            skin.check_fresh(msg)
        assert all(list(c.ids) == [skin.layout.ids[PRESSED]] for c in skin.contacts[-50:] if not c.stale)

        refused = skin.tare()
        assert not refused.success and "touched" in refused.message and str(skin.layout.ids[PRESSED]) in refused.message
        skin.device.force[PRESSED] = 0.0
        skin.pump(0.6)  # ~80 untouched frames, of the 20 the tare needs, even beside the idle-priority trials
        tared = skin.tare()
        assert tared.success, tared.message

        good = skin.frame()
        impossible = bytearray(skin.frame())
        impossible[18 + 2 * skin.layout.count : 20 + 2 * skin.layout.count] = (0x1000).to_bytes(2, "little")
        late_pair = (skin.frame(), skin.frame())
        bad = [b"\x00" + good[1:], good[:-1], good + b"\x00", good[:2] + b"\x02" + good[3:],
               good[:16] + (2000).to_bytes(2, "little") + good[18:], good[:30] + bytes([good[30] ^ 1]) + good[31:],
               encode_frame(skin.device.skin_frame(time.time(), count=10)),
               good, good, with_crc(bytes(impossible[:-4])), late_pair[1], late_pair[0]]
        for data in bad:
            sender.send(data)
        counted = ("bad_start", "truncated", "oversized", "bad_version", "too_many_taxels", "bad_crc",
                   "count_mismatch", "duplicates", "late", "impossible_counts")
        wait_until(lambda: all(skin.diagnostics.get(kind) == "1" for kind in counted), 10, lambda: skin.pump(0.05),
                   f"diagnostics counting each bad kind once, got {skin.diagnostics}")
        assert skin.level == DiagnosticStatus.WARN
        received = len(skin.taxels)
        skin.pump(0.5)
        assert len(skin.taxels) > received + 50, "the stream goes on after the bad frames"
        for msg in skin.recent_fresh(20):
            skin.check_fresh(msg)
        wait_until(lambda: skin.level == DiagnosticStatus.OK, 5, lambda: skin.pump(0.05), "diagnostics OK again")
        latency = {stat: float(skin.diagnostics[f"latency_{stat}_ms"]) for stat in ("median", "p99")}

        wait_until(lambda: skin.taxels[-1].stale, 3, lambda: skin.pump(0.05, frames=False), "a stale TaxelArray")
        stale, last = skin.taxels[-1], [msg for msg in skin.taxels if not msg.stale][-1]
        assert stale.header.stamp == last.header.stamp and stale.sequence == last.sequence
        assert not any(stale.status) and np.allclose(np.array(stale.force), np.array(last.force))
        wait_until(lambda: skin.contacts[-1].stale, 3, lambda: skin.pump(0.05, frames=False), "stale contacts")
        assert len(skin.contacts[-1].ids) == 0
        wait_until(lambda: skin.diagnostics.get("stale") == "True", 3, lambda: skin.pump(0.05, frames=False),
                   "diagnostics saying stale")
        assert skin.level == DiagnosticStatus.WARN
        print(f"bridge arrival → publish latency: {latency} ms")  # a time: measured by ./imp bench, not bounded here
        assert 0.0 < latency["median"] <= latency["p99"] < float("inf")
        graph.alive()
        assert bridge.stop(5) == 0, "SIGINT while frames arrive: a clean exit"


@pytest.mark.graph
@pytest.mark.alone
def test_serial_frames_through_a_pty_pair_become_taxels(graph: Graph, ros) -> None:
    master, slave = os.openpty()
    try:
        tty.setraw(slave)  # no echo, no line editing, from the first byte
        os.set_blocking(master, False)

        def send(frame: bytes) -> None:
            for part in (frame[:333], frame[333:]):  # frames arrive split
                try:
                    os.write(master, part)
                except BlockingIOError:
                    pass  # the bridge is not reading yet: the pty buffer is full

        skin = Skin(send)
        # the test's pump is the joint-state source, as in the UDP test: it stalls past 5 ms on a slow machine
        bridge = graph.start(node_spec("driver_bridge", transport="serial", serial_device=os.ttyname(slave),
                                       use_sim_time=False, max_extrapolation=0.05))
        wait_for_taxels(skin, graph)
        # the bridge reads: from now on every frame is written whole (a flow-controlled line). The pty
        # holds ~20 kB, 18 frames: a non-blocking write dropped, uncounted, what a bridge stalled for
        # ~90 ms had not read. Where 65 of 105 frames of a fresh-clone CI went is not known; the
        # message now gives the bridge's own count of frames dropped for a late joint state
        os.set_blocking(master, True)
        skin.pump(0.3)
        fresh = skin.recent_fresh(40)
        sequences = [msg.sequence for msg in fresh]
        assert sequences == sorted(set(sequences)), "in order, once each"
        late = skin.diagnostics.get("no_joint_state")
        assert sequences[-1] - sequences[0] < 44, f"(almost) every frame: a joint state > 50 ms late drops one ({late})"
        for msg in fresh:
            skin.check_fresh(msg)
        os.close(master)  # the device goes away: reads fail, the bridge counts it and keeps trying
        master = -1

        def failed() -> bool:
            return int(skin.diagnostics.get("transport_errors", 0)) >= 1 and skin.diagnostics["stale"] == "True"

        wait_until(failed, 10, lambda: skin.pump(0.05, frames=False), "diagnostics counting the transport failure")
        graph.alive()
        bridge.popen.send_signal(signal.SIGTERM)
        assert bridge.wait_or_kill(5) == 0, "SIGTERM: a clean exit"
    finally:
        graph.stop()
        for fd in (master, slave):
            if fd >= 0:
                os.close(fd)


@pytest.mark.graph
@pytest.mark.alone
@pytest.mark.parametrize("overrides, named", [
    ({"transport": "carrier_pigeon"}, "parameter 'transport' must be one of"),
    ({"transport": "serial", "serial_device": "/dev/no_such_tty"}, "serial_device"),
    ({"calibration": "/no/such/calibration.yaml"}, "calibration"),
    ({"udp_port": 70000}, "udp_port"),
    ({"udp_port": "IN_USE"}, "udp_port"),
    ({"calibration": "OF_10_TAXELS"}, "'layout' and 'calibration' disagree"),
], ids=["transport", "serial_device", "calibration", "port_range", "port_in_use", "calibration_of_another_layout"])
def test_bad_parameters_stop_the_node_with_status_2_and_a_message(graph: Graph, tmp_path, overrides, named) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind((LOOPBACK, 0))
        if overrides.get("udp_port") == "IN_USE":
            overrides = {"udp_port": taken.getsockname()[1]}
        if overrides.get("calibration") == "OF_10_TAXELS":
            overrides = {"calibration": str(tmp_path / "calibration.yaml")}
            save_calibration(nominal_calibration(load_layout(default_layout_path()).ids[:10], seed=0),
                             Path(overrides["calibration"]))
        process = graph.start(node_spec("driver_bridge", **overrides))
        code = process.popen.wait(30)
    process.wait_or_kill(5)
    output = "\n".join(process.tail(50))
    assert code == 2, output
    assert "refused to start" in output and named in output, output
