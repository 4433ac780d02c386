"""Recorder node: records every topic of the graph into a crash-safe rosbag2 (MCAP) folder.

Like ``ros2 bag record -a``: every 0.5 s (steady clock) new topics that have a publisher are
subscribed with raw (CDR) delivery; each message is written with its receive time from the
node clock (sim time when ``use_sim_time`` is true). The bag is checkpointed every
``checkpoint_period`` seconds of steady time (see :mod:`imp_ros.bag.writer`), so a SIGKILL
loses at most that much; SIGINT or SIGTERM closes a complete bag, after writing what its
subscriptions still hold and what their publishers still send (``drain``: a recorder that fell behind
has a backlog; the bringup stops it last, once every other node had its messages acknowledged,
``runner.wait_for_acknowledgements``, and a recorder stopped with the others drains until they are gone).

Parameters (``config/recorder.yaml``): ``output``, ``checkpoint_period``, ``include_rosout``.
Publishes ``/diagnostics`` (diagnostic_msgs/DiagnosticArray) at 1 Hz: messages and bytes
written per topic.
"""

from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.topic_endpoint_info import TopicEndpointInfo

from imp_ros.bag.writer import BagWriteError, RunBagWriter
from imp_ros.nodes.history import STREAM_DEPTH
from imp_ros.nodes.runner import ROS_INTERNAL_TOPICS, init_ros, spin_until_shutdown, start_executor

NODE_NAME = 'recorder'
DISCOVERY_PERIOD = 0.5  # s, steady clock
DIAGNOSTICS_PERIOD = 1.0  # s, steady clock
DRAIN_IDLE_LOOKS = 3  # the backlog is written once this many sweeps in a row found no message
DRAIN_LIMIT = 5.0  # s wall, the longest drain (publishers still running add to the backlog)
DRAIN_POLL = 0.01  # s wall between the drain's sweeps while nothing came and other publishers are up
QUEUE_DEPTH = STREAM_DEPTH  # messages kept per subscription: 10 s of joint states if the recorder falls behind


class RecorderConfigError(ValueError):
    """A recorder parameter is missing or invalid."""


def import_message(msgtype: str) -> type:
    """The message class of ``pkg/msg/Name`` (``pkg.msg.Name``).

    Raises:
        ImportError: The package is not installed or has no such message.
    """
    *package, name = msgtype.split('/')
    module = importlib.import_module('.'.join(package))
    try:
        return getattr(module, name)
    except AttributeError as err:
        msg = f'{".".join(package)} has no message {name}'
        raise ImportError(msg) from err


def take_pending(subscription: Subscription) -> int:
    """Pass every message ``subscription`` holds to its (message-only) callback, as an executor
    would, without waiting for the executor's events; how many there were. A drain that spun the
    EventsExecutor instead (``spin_once``, until three looks in a row ran no callback) left up to
    236 of the 300 joint states a recorder got after a 1.5 s stall in the subscription, with no event
    queued for them (whether rmw's new-message events were late or short is not established)."""
    count = 0
    with subscription.handle:
        while (taken := subscription.handle.take_message(subscription.msg_type, subscription.raw)) is not None:
            subscription.callback(taken[0])
            count += 1
    return count


class RecorderNode(Node):
    """Subscribes to every topic and writes it to a :class:`RunBagWriter`."""

    def __init__(self) -> None:
        """Declare parameters, create the bag, start discovery, checkpoints and diagnostics.

        Raises:
            RecorderConfigError: ``output`` is empty or exists already.
            InvalidParameterValueException: ``checkpoint_period`` outside 0.1..5.0 s.
        """
        super().__init__(NODE_NAME)
        output = self.declare_parameter(
            'output',
            '',
            ParameterDescriptor(
                type=ParameterType.PARAMETER_STRING,
                description='Bag folder to create (rosbag2, MCAP); required, must not exist.',
                read_only=True,
            ),
        ).value
        checkpoint_period = self.declare_parameter(
            'checkpoint_period',
            1.0,
            ParameterDescriptor(
                type=ParameterType.PARAMETER_DOUBLE,
                description='Steady-clock period [s] of the checkpoints: the most a SIGKILL loses.',
                floating_point_range=[FloatingPointRange(from_value=0.1, to_value=5.0)],
                read_only=True,
            ),
        ).value
        self.include_rosout: bool = self.declare_parameter(
            'include_rosout',
            False,
            ParameterDescriptor(
                type=ParameterType.PARAMETER_BOOL,
                description='Also record /rosout and /parameter_events.',
                read_only=True,
            ),
        ).value
        if not output:
            msg = 'Parameter output (bag folder to create) is required, e.g. -p output:=bags/run1'
            raise RecorderConfigError(msg)
        path = Path(output).expanduser()
        try:
            self.bag = RunBagWriter(path)
            self.bag.open()
        except BagWriteError as err:
            raise RecorderConfigError(str(err)) from err

        self.ignored: set[str] = set()  # topics logged once and never recorded
        self.byte_counts: dict[int, int] = {}  # per connection id [bytes]
        self.last_stamp = 0  # ns, receive times are clamped to be non-decreasing
        self.diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(DISCOVERY_PERIOD, self.discover, clock=steady)
        self.create_timer(checkpoint_period, self.bag.checkpoint, clock=steady)
        self.create_timer(DIAGNOSTICS_PERIOD, self.publish_diagnostics, clock=steady)
        self.get_logger().info(f'Recording to {path}, checkpoint every {checkpoint_period} s')
        self.discover()

    def ignore(self, topic: str, reason: str) -> None:
        """Never record ``topic``; log why, once."""
        self.ignored.add(topic)
        self.get_logger().warning(f'Not recording {topic}: {reason}')

    def discover(self) -> None:
        """Subscribe to the topics that appeared since the last call, then checkpoint."""
        recorded = {c.topic for c in self.bag.connections}
        added = False
        for topic, msgtypes in self.get_topic_names_and_types():
            if topic in recorded or topic in self.ignored:
                continue
            if topic in ROS_INTERNAL_TOPICS and not self.include_rosout:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # the publishers' QoS decides ours: wait for one
            if len(msgtypes) > 1:
                self.ignore(topic, f'published with several types {msgtypes}')
                continue
            added |= self.subscribe(topic, msgtypes[0], publishers)
        if added:
            self.bag.checkpoint()

    def subscribe(self, topic: str, msgtype: str, publishers: list[TopicEndpointInfo]) -> bool:
        """Add ``topic`` to the bag and subscribe to it, matching the publishers' QoS.

        Best effort if any publisher is best effort; transient local if all publishers are.

        Returns:
            True if the topic is now recorded, False if it was ignored.
        """
        try:
            message_class = import_message(msgtype)
        except ImportError as err:
            self.ignore(topic, f'type {msgtype} cannot be imported ({err})')
            return False
        best_effort = any(
            p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for p in publishers
        )
        transient_local = all(
            p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers
        )
        try:
            connection = self.bag.add_topic(
                topic, msgtype, reliable=not best_effort, transient_local=transient_local
            )
        except BagWriteError as err:
            self.ignore(topic, str(err))
            return False
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=QUEUE_DEPTH,
            reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
            durability=(
                DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE
            ),
        )
        self.byte_counts[connection.id] = 0
        clock = self.get_clock()
        bag = self.bag
        byte_counts = self.byte_counts

        def write(data: bytes) -> None:
            stamp = max(clock.now().nanoseconds, self.last_stamp)
            self.last_stamp = stamp
            bag.write(connection, stamp, data)
            byte_counts[connection.id] += len(data)

        self.create_subscription(message_class, topic, write, qos, raw=True)
        self.get_logger().info(
            f'Recording {topic} ({msgtype}, {"best effort" if best_effort else "reliable"}'
            f'{", transient local" if transient_local else ""})'
        )
        return True

    def publish_diagnostics(self) -> None:
        """Publish messages and bytes written per topic."""
        counts = self.bag.counts
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK,
            name=f'{NODE_NAME}: {self.bag.path}',
            hardware_id=self.get_fully_qualified_name(),
            message=(
                f'{len(counts)} topics, {sum(counts.values())} messages, '
                f'{sum(self.byte_counts.values())} bytes'
            ),
            values=[
                KeyValue(key=c.topic, value=f'{counts[c.id]} msgs, {self.byte_counts[c.id]} B')
                for c in self.bag.connections
            ],
        )
        status.values.append(
            KeyValue(key='checkpoint_ms', value=f'{1e3 * self.bag.checkpoint_time:.2f}')
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics.publish(array)

    def drain(self, limit: float = DRAIN_LIMIT) -> None:
        """Write what the subscriptions hold and what is still on its way: take from each directly
        (``take_pending``) until ``DRAIN_IDLE_LOOKS`` sweeps in a row find nothing and no other node
        publishes on a recorded topic, at most ``limit`` [s]. Stopped last (the bringup's order), the
        recorder finds its publishers gone; stopped with them (the bringup died, every node got its
        SIGINT at once), it takes their last messages until they go, once their acknowledgements came."""
        deadline = time.monotonic() + limit
        idle = 0
        while time.monotonic() < deadline:
            taken = sum(take_pending(subscription) for subscription in self.subscriptions)
            idle = 0 if taken else idle + 1
            if idle >= DRAIN_IDLE_LOOKS:
                if not self.others_publish():
                    return
                time.sleep(DRAIN_POLL)

    def others_publish(self) -> bool:
        """Whether a node other than this one publishes on a recorded topic (DDS discovery's view)."""
        me = (self.get_name(), self.get_namespace())
        return any((p.node_name, p.node_namespace) != me
                   for c in self.bag.connections for p in self.get_publishers_info_by_topic(c.topic))

    def close(self) -> None:
        """Close the bag (complete: summary and indexes) and log what it holds."""
        self.bag.close()
        self.get_logger().info(
            f'Closed {self.bag.path}: {sum(self.bag.counts.values())} messages on '
            f'{len(self.bag.connections)} topics'
        )


def main(args: list[str] | None = None) -> int:
    """Run the recorder until SIGINT or SIGTERM, then close the bag.

    The signals only set a flag (``imp_ros.nodes.runner.init_ros``), so they never interrupt a
    write; the spin loop notices the flag within ``runner.SPIN_TIMEOUT``.

    Returns:
        0 after a clean close; 2 if the parameters are invalid.
    """
    init_ros(args)
    try:
        try:
            node = RecorderNode()
        except (RecorderConfigError, InvalidParameterValueException) as err:
            rclpy.logging.get_logger(NODE_NAME).error(f'Not starting: {err}')
            return 2
        executor = start_executor(node)
        try:
            spin_until_shutdown(node, executor)
            node.drain()
        finally:
            node.close()
            executor.remove_node(node)
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
