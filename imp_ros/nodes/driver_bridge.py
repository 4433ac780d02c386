"""TacSuit driver bridge node: skin frames (UDP or serial) + /joint_states → calibrated taxels in the world frame.

A reader thread blocks in select() on the transport and, for each frame, calls ``TaxelStream``
(imp_ros/core/skin/taxel_stream.py: decode, sequence check, clock alignment, calibration, joint state
at the sensed stamp, forward kinematics) and publishes from that thread, so the arrival → publish
latency is not bounded by an executor timer:

    /skin/taxels     imp_msgs/TaxelArray, every frame: all taxels, stamped when sensed
    /skin/contacts   imp_msgs/TaxelArray, every frame: the taxels in contact, and those with an
                     object near along a ray the planner uses (NEAR bit, within the surface points'
                     MAX_RAY_SLOPE of horizontal; possibly none, ~10 of 215): the planner's fast
                     path, its contact and the surface no object explains yet

While the device is stale (no reading for ``stale_timeout`` s of steady time) a 10 Hz steady timer
publishes the last values on both topics with stale=True and status 0 (contacts: none).
/diagnostics (1 Hz, name ``driver_bridge``): frame rate, every decoder, sequence and stream counter,
the clock estimate, latency median/p99 (from the reader's wake-up after select() to both publishes
done: the time in the kernel and waiting for the GIL before it are not seen); WARN when stale or
when errors were counted in the last second, ERROR if the reader thread has ended.

Lock-step (``lockstep_frame_period`` > 0, set by the bringup's ``--fast`` to 1 / the fake hardware's
skin_rate; UDP only): the fake hardware senses frame s at sim time (s + 1) T_f and sends it after
the state at or past that instant (imp_ros/core/lockstep.py). Two things would otherwise depend on
the machine's load: the arrival time the clock alignment is fed (the ROS clock when the frame
happens to be read) and the joint state the taxels are placed with (held past the newest one when
the frame is read before the state published ahead of it). So in lock-step the reader thread
waits (at most ``lockstep_timeout`` s wall, then goes on and counts ``lockstep_timeouts``) until
a joint state at or past the frame's instant has arrived, and gives the alignment that instant less
a 50 µs guard as the arrival time (joint states are added without an arrival time, so the
estimate is not advanced by the steady clock, and ``max_clock_age`` is off); the first frame also
waits until the subscribers the bringup counted, ``lockstep_taxel_subscribers`` and
``lockstep_contact_subscribers``, are matched (``runner.wait_for_matched``). Stamps and taxel
positions are then functions of the frames and states alone. The stale timer is off in lock-step
(a pause of the wall clock says nothing about the device then), and /joint_states is received
with a queue of ``LOCKSTEP_DEPTH``. /skin/taxels and /skin/contacts keep ``history.STREAM_DEPTH``
messages for a slow subscriber (the understanding runs up to the planner's lag plus one of its
periods behind in lock-step; the recorder may be starved in real time).

Service ``~/tare`` (std_srvs/Trigger) re-zeroes the force offsets from the last ``tare_window`` s of
frames (in memory, not in the file), or answers failure with the refusal's reason and taxel ids.
Arrival times come from the node clock, or the newest joint state when it is later (under sim time,
see the core's ``arrival_estimate``). A transport that cannot be opened, a layout or a
calibration that cannot be used stop the node at start (status 2) with the reason; a transport that
fails later is counted (transport_errors), closed and reopened every second.
"""

from __future__ import annotations

import math
import select
import struct
import threading
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from imp_msgs.msg import TaxelArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.lockstep import frame_arrival, frame_instant
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.skin.calibration import CalibrationError, TareRefused, default_calibration_path, load_calibration
from imp_ros.core.skin.layout import LayoutError, default_layout_path, load_layout
from imp_ros.core.skin.protocol import START
from imp_ros.core.skin.taxel_kinematics import KinematicsError
from imp_ros.core.skin.taxel_stream import StreamParams, TaxelStream
from imp_ros.core.understanding.proximity_points import MAX_RAY_SLOPE
from imp_ros.drivers.tacsuit_transport import SerialTransport, Transport, TransportError, UdpTransport
from imp_ros.nodes.conversions import diagnostics, to_seconds
from imp_ros.nodes.history import STREAM_DEPTH
from imp_ros.nodes.params import Param, ParameterError, declare_parameters
from imp_ros.nodes.runner import MATCH_TIMEOUT, run_node, wait_for_matched
from imp_ros.nodes.skin_messages import to_msg

PARAMS = [
    Param("transport", "udp", "how the skin controller's frames arrive", choices=("udp", "serial")),
    Param("udp_host", "127.0.0.1", "udp: address to bind (0.0.0.0: every interface)"),
    Param("udp_port", 47000, "udp: port to bind", 1, 65535),
    Param("serial_device", "/dev/ttyUSB0", "serial: device path"),
    Param("serial_baudrate", 921600, "serial: line rate [baud]", 1200, 12_000_000),
    Param("layout", "", "skin layout file ('' = config/skin/layout.yaml)"),
    Param("calibration", "", "calibration file ('' = config/skin/calibration.yaml)"),
    Param("stale_timeout", 0.1, "stale after this long without a reading [s, steady time]", 0.005, 10.0),
    Param("contact_force_threshold", 0.1, "CONTACT when a taxel's force exceeds it [N]", 0.0, 100.0),
    Param("transport_latency", 0.0002, "least sensing-to-arrival delay L_0 of the clock alignment [s]", 0.0, 1.0),
    Param("max_extrapolation", 0.005, "longest hold of the newest joint state past its stamp [s]", 0.0, 0.1),
    Param("max_clock_age", 0.004, "sim time only: a frame is not used for the clock alignment when the newest "
          "joint state arrived longer ago [s, steady time]", 0.0005, 1.0),
    Param("tare_window", 0.5, "frames of this last span the tare averages [s, steady time]", 0.05, 10.0),
    Param("lockstep_frame_period", 0.0, "lock-step with the fake hardware: it senses frame s at (s + 1) times "
          "this [s of sim time] (0: off, real time)", 0.0, 1.0),
    Param("lockstep_timeout", 0.3, "lock-step: wall time [s] a frame waits for the joint state at its instant",
          0.01, 10.0),
    Param("lockstep_taxel_subscribers", 0, "lock-step: the first frame waits (up to runner.MATCH_TIMEOUT s) until "
          "/skin/taxels has this many matched subscribers", 0, 100),
    Param("lockstep_contact_subscribers", 0, "lock-step: ... and /skin/contacts this many", 0, 100),
]
READ_TIMEOUT = 0.1  # s, longest select() wait: bounds the reader's reaction to close()
REOPEN_PERIOD = 1.0  # s between attempts to reopen a transport that failed
STALE_PERIOD = 0.1  # s, the stale timer (10 Hz)
LOCKSTEP_DEPTH = 200  # lock-step: /joint_states queue depth (0.4 s of states)
_SEQUENCE = struct.Struct("<I")  # the frame header's sequence number, at byte 4 (docs/tacsuit_protocol.md)


def _config_file(value: str, default: Path) -> Path:
    return Path(value).expanduser() if value else default


class DriverBridgeNode(Node):
    """Owns the transport and the reader thread; converts messages; the stream does the work."""

    def __init__(self) -> None:
        super().__init__("driver_bridge")
        p = declare_parameters(self, PARAMS)
        self.p = p
        self.lockstep = p["lockstep_frame_period"] > 0.0
        if self.lockstep and p["transport"] != "udp":
            raise ParameterError("parameter 'lockstep_frame_period': lock-step is with the fake hardware, over udp")
        self.stream = self._build_stream(p)
        self.transport = self._open_transport()
        self.taxels_pub = self.create_publisher(TaxelArray, "/skin/taxels", STREAM_DEPTH)
        self.contacts_pub = self.create_publisher(TaxelArray, "/skin/contacts", STREAM_DEPTH)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.newest_joint_stamp = -math.inf  # lock-step: s, the newest joint state's stamp
        self.joint_arrived = threading.Condition()
        self.lockstep_timeouts = 0
        self.subscribers_matched = False  # lock-step: the first frame's wait for the subscribers is over
        self.create_subscription(JointState, "/joint_states", self.on_joint_state,
                                 LOCKSTEP_DEPTH if self.lockstep else 10)
        self.create_service(Trigger, "~/tare", self.on_tare)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if not self.lockstep:
            self.create_timer(STALE_PERIOD, self.publish_stale, clock=steady)
        self.create_timer(1.0, self.publish_diagnostics, clock=steady)
        self.transport_errors = 0
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read_loop, name="tacsuit_reader", daemon=True)
        self._reader.start()
        self.get_logger().info(f"{self.stream.layout.count} taxels from {self._where()}")

    # --- set-up ---------------------------------------------------------------------------------------
    def _build_stream(self, p: dict) -> TaxelStream:
        """Layout, calibration and robot model → TaxelStream; ParameterError naming the file when refused."""
        try:
            layout = load_layout(_config_file(p["layout"], default_layout_path()))
        except LayoutError as error:
            raise ParameterError(f"parameter 'layout': {error}") from None
        try:
            calibration = load_calibration(_config_file(p["calibration"], default_calibration_path()))
        except CalibrationError as error:
            raise ParameterError(f"parameter 'calibration': {error}") from None
        params = StreamParams(stale_timeout=p["stale_timeout"], contact_force_threshold=p["contact_force_threshold"],
                              transport_latency=p["transport_latency"], max_extrapolation=p["max_extrapolation"],
                              tare_window=p["tare_window"],
                              max_clock_age=p["max_clock_age"] if self._sim_time() and not self.lockstep
                              else math.inf)
        try:
            return TaxelStream(layout, calibration, RobotModel(load_robot_config().tool), params)
        except (CalibrationError, KinematicsError) as error:  # calibration of another layout, unknown link
            raise ParameterError(f"parameters 'layout' and 'calibration' disagree with each other or the robot: "
                                 f"{error}") from None

    def _sim_time(self) -> bool:
        """Whether the node's ROS clock is sim time (/clock)."""
        return bool(self.get_parameter("use_sim_time").value)

    def _where(self) -> str:
        if self.p["transport"] == "udp":
            return f"udp://{self.p['udp_host']}:{self.p['udp_port']}"
        return f"{self.p['serial_device']} at {self.p['serial_baudrate']} baud"

    def _open_transport(self) -> Transport:
        """The configured transport; ParameterError naming the parameters when it cannot be opened."""
        try:
            if self.p["transport"] == "udp":
                return UdpTransport(self.p["udp_host"], self.p["udp_port"])
            return SerialTransport(self.p["serial_device"], self.p["serial_baudrate"])
        except TransportError as error:
            names = "udp_host/udp_port" if self.p["transport"] == "udp" else "serial_device/serial_baudrate"
            raise ParameterError(f"parameters '{names}': {error}") from None

    # --- the reader thread ----------------------------------------------------------------------------
    def _read_loop(self) -> None:
        """Wait for bytes, turn them into readings, publish; until close()."""
        udp = isinstance(self.transport, UdpTransport)
        while not self._stop.is_set():
            try:
                if not select.select([self.transport], [], [], READ_TIMEOUT)[0]:
                    continue
                chunks = self.transport.receive()
            except (OSError, ValueError) as error:  # TransportError is an OSError; ValueError: a closed descriptor
                self._transport_failed(error)
                continue
            try:
                self._handle(chunks, udp)
            except Exception:
                if not self.context.ok():
                    return  # shutting down: the publishers' context is gone
                raise

    def _handle(self, chunks: list[bytes], udp: bool) -> None:
        """Readings of the received datagrams (udp) or stream chunks, published at once."""
        arrival, steady = self.get_clock().now().nanoseconds * 1e-9, time.monotonic()
        for chunk in chunks:
            if self.lockstep:
                arrival, steady = self._lockstep_arrival(chunk, arrival), time.monotonic()
            readings = ([self.stream.receive_datagram(chunk, arrival, steady)] if udp
                        else self.stream.receive_stream(chunk, arrival, steady))
            for reading in readings:
                if reading is not None:  # the contacts first: the planner's tick waits for them
                    self.contacts_pub.publish(to_msg(reading.sensing(MAX_RAY_SLOPE), self.stream.joint_names))
                    self.taxels_pub.publish(to_msg(reading, self.stream.joint_names))
                    self.stream.record_latency(time.monotonic() - steady)

    def _lockstep_arrival(self, datagram: bytes, clock: float) -> float:
        """Lock-step: wait for the joint state at or past the frame's sensing instant; the arrival time
        for the alignment (``frame_arrival``). A datagram without a frame header keeps ``clock`` (the
        decoder counts it)."""
        if len(datagram) < 8 or datagram[:2] != START:
            return clock
        if not self.subscribers_matched:
            self._wait_for_subscribers()
        sequence = _SEQUENCE.unpack_from(datagram, 4)[0]
        instant = frame_instant(sequence, self.p["lockstep_frame_period"])
        with self.joint_arrived:
            if not self.joint_arrived.wait_for(lambda: self.newest_joint_stamp >= instant - 1e-7 or self._stop.is_set(),
                                               timeout=self.p["lockstep_timeout"]):
                self.lockstep_timeouts += 1
                self.get_logger().warning(f"lock-step: no joint state at frame {sequence}'s instant {instant:.3f} s "
                                          f"after {self.p['lockstep_timeout']} s: going on", throttle_duration_sec=5.0)
        return frame_arrival(sequence, self.p["lockstep_frame_period"])

    def _wait_for_subscribers(self) -> None:
        """Lock-step, the first frame: until /skin/taxels and /skin/contacts have their subscribers
        (``runner.wait_for_matched``)."""
        wanted = [(self.taxels_pub, self.p["lockstep_taxel_subscribers"]),
                  (self.contacts_pub, self.p["lockstep_contact_subscribers"])]
        if not wait_for_matched(wanted, self._stop.is_set):
            self.get_logger().warning(f"lock-step: {self.taxels_pub.get_subscription_count()} /skin/taxels and "
                                      f"{self.contacts_pub.get_subscription_count()} /skin/contacts subscribers "
                                      f"after {MATCH_TIMEOUT} s: going on")
        self.subscribers_matched = True

    def _transport_failed(self, error: Exception) -> None:
        """Count, log (throttled), close, and try to reopen the transport every REOPEN_PERIOD s."""
        if self._stop.is_set():
            return
        self.transport_errors += 1
        self.get_logger().error(f"transport failed, reopening: {error}", throttle_duration_sec=10.0)
        self.transport.close()
        while not self._stop.wait(REOPEN_PERIOD):
            try:
                self.transport = self._open_transport()
                self.get_logger().info(f"reopened {self._where()}", throttle_duration_sec=10.0)
                return
            except ParameterError as reopen:
                self.transport_errors += 1
                self.get_logger().error(str(reopen), throttle_duration_sec=10.0)

    def close(self) -> None:
        """Stop and join the reader thread, then close the transport (run_node calls it at shutdown)."""
        self._stop.set()
        with self.joint_arrived:
            self.joint_arrived.notify_all()
        self._reader.join(timeout=2.0 + REOPEN_PERIOD)
        self.transport.close()

    # --- executor callbacks ---------------------------------------------------------------------------
    def on_joint_state(self, msg: JointState) -> None:
        """Joint positions for the spatial mapping, velocities for the readings (bad ones are counted by the stream)."""
        stamp = to_seconds(msg.header.stamp)
        if not self.lockstep:
            self.stream.add_joint_state(stamp, msg.name, msg.position, time.monotonic(), msg.velocity)
            return
        # lock-step: no arrival time (the alignment gets the frames' instants), and wake a waiting frame
        if self.stream.add_joint_state(stamp, msg.name, msg.position, velocities=msg.velocity):
            with self.joint_arrived:
                self.newest_joint_stamp = max(self.newest_joint_stamp, stamp)
                self.joint_arrived.notify_all()

    def publish_stale(self) -> None:
        """While stale: the last values, stale=True, status 0, and no contacts."""
        if not self.stream.stale(time.monotonic()):
            return
        reading = self.stream.stale_reading()
        if reading is not None:
            self.taxels_pub.publish(to_msg(reading, self.stream.joint_names))
            self.contacts_pub.publish(to_msg(reading.subset(np.zeros(reading.ids.size, bool)), self.stream.joint_names))

    def on_tare(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """Re-zero the force offsets now, or say why not (reason and taxel ids)."""
        try:
            result = self.stream.tare(time.monotonic())
        except TareRefused as refusal:
            response.success, response.message = False, str(refusal)
        else:
            response.success = True
            response.message = f"tared the force offsets of {result.taxels} taxels from {result.frames} frames"
        self.get_logger().info(f"tare: {response.message}")
        return response

    def publish_diagnostics(self) -> None:
        """Stream health on /diagnostics."""
        health = self.stream.health(time.monotonic())
        values = {**health.values, "transport": self._where(), "transport_errors": self.transport_errors,
                  **({"lockstep_timeouts": self.lockstep_timeouts} if self.lockstep else {})}
        if not self._reader.is_alive():
            level, message = DiagnosticStatus.ERROR, "reader thread ended (see the log)"
        elif health.stale:
            since = values["seconds_since_reading"]
            level, message = DiagnosticStatus.WARN, f"stale: no reading for {since} s" if since != math.inf else \
                "stale: no reading yet"
        elif health.new_errors:
            level, message = DiagnosticStatus.WARN, f"{health.new_errors} bad input(s) in the last period"
        else:
            level, message = DiagnosticStatus.OK, f"{health.frame_rate:.0f} frames/s"
        self.diag_pub.publish(diagnostics(self.get_clock().now().to_msg(), "driver_bridge", level, message, values))


def main() -> None:
    """Entry point of ``imp_driver_bridge``."""
    run_node("driver_bridge", DriverBridgeNode)


if __name__ == "__main__":
    main()
