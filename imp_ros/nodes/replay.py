"""Replay node: plays a recorded bag back onto the graph, paced by its timestamps.

    imp_replay BAG [--topics T ...] [--exclude T ...] [--rate R] [--start S] [--duration D]
               [--clock-rate HZ] [--delay S] [--wait-for-subscribers] [--ros-args ...]

Each selected message is published on its topic with its recorded type, as the recorded CDR
bytes (no deserialization), with the QoS its recorded publishers offered; /clock is the bag's own
if it has one and it is selected, else generated from the bag time (nodes with
``use_sim_time:=true`` follow it). Which message is due when: :mod:`imp_ros.bag.replay`.

Exit status 0 when the bag has been played to its end or on SIGINT/SIGTERM; 2 (before any ROS
start-up) for a missing or unreadable bag, a topic not in the bag, or an option out of range.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterator

from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock

from imp_ros.bag.replay import (
    CLOCK_TOPIC,
    Due,
    ReplayError,
    ReplayPlan,
    ReplayQos,
    bag_info,
    open_replay_bag,
    plan_replay,
    read_messages,
)
from imp_ros.nodes.recorder import import_message
from imp_ros.nodes.runner import SPIN_TIMEOUT, run_node, running

NODE_NAME = 'replay'
ACK_TIMEOUT = 1.0  # s, longest wait at the end (all publishers together) for the last messages to be acknowledged
SUBSCRIBER_SETTLE = 0.3  # s after every publisher matched: the first messages after a match are often lost


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The replay options from ``argv`` (without the program name and the ROS arguments)."""
    parser = argparse.ArgumentParser(prog='imp_replay', description='Play a recorded bag back onto the ROS graph.')
    parser.add_argument('bag', help='rosbag2 folder (MCAP), e.g. runs/<time>-<scenario>/bag')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='replay only these topics')
    parser.add_argument('--exclude', nargs='+', metavar='TOPIC', default=[], help='replay all topics but these')
    parser.add_argument('--rate', type=float, default=1.0, help='speed factor, > 0 (2.0 = twice as fast)')
    parser.add_argument('--start', type=float, default=0.0, help='start this far into the bag [s of bag time]')
    parser.add_argument('--duration', type=float, help='replay this much bag time [s] (default: to the end)')
    parser.add_argument('--clock-rate', type=float, default=100.0,
                        help='generated /clock ticks per wall second [Hz], 0 for none (default 100); '
                             "unused when the bag's own /clock is replayed")
    parser.add_argument('--delay', type=float, default=0.5,
                        help='wall time between creating the publishers and the first message [s] (discovery)')
    parser.add_argument('--wait-for-subscribers', action='store_true',
                        help='before the delay, wait until every replayed topic has a subscriber')
    return parser.parse_args(argv)


def qos_profile(plan_qos: ReplayQos) -> QoSProfile:
    """The rclpy profile of a topic's replay QoS."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=plan_qos.depth,
        reliability=ReliabilityPolicy.RELIABLE if plan_qos.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if plan_qos.transient_local else DurabilityPolicy.VOLATILE,
    )


def clock_message(stamp: int) -> Clock:
    """rosgraph_msgs/Clock showing ``stamp`` [ns]."""
    return Clock(clock=Time(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000))


class ReplayNode(Node):
    """One publisher per replayed topic (and /clock); :meth:`play` publishes the plan's events."""

    def __init__(
        self, plan: ReplayPlan, reader: AnyReader, message_classes: dict[str, type], options: argparse.Namespace
    ) -> None:
        """Create the publishers of ``plan`` (classes by topic name); ``reader`` is the open bag."""
        super().__init__(NODE_NAME)
        self.plan = plan
        self.reader = reader
        self.options = options
        self.publishers_by_topic: dict[str, Publisher] = {
            t.name: self.create_publisher(message_classes[t.name], t.name, qos_profile(t.qos)) for t in plan.topics
        }
        self.clock_publisher = None
        if plan.clock_period is not None:
            self.clock_publisher = self.create_publisher(Clock, CLOCK_TOPIC, 10)
        self.published = 0
        timeline = plan.timeline
        clock = f'generated at {1.0 / plan.clock_period:g} Hz' if plan.clock_period else (
            'replayed from the bag' if CLOCK_TOPIC in plan.names else 'not published')
        self.get_logger().info(
            f'Replaying {", ".join(sorted(plan.names))} from {reader.paths[0]}: bag time '
            f'{timeline.begin * 1e-9:.3f}..{timeline.end * 1e-9:.3f} s at rate {timeline.rate:g} '
            f'({timeline.wall_duration:.2f} s wall); /clock {clock}'
        )

    def all_publishers(self) -> list[Publisher]:
        """Every publisher of the replay, /clock included."""
        extra = [self.clock_publisher] if self.clock_publisher is not None else []
        return [*self.publishers_by_topic.values(), *extra]

    def play(self, executor: Executor) -> None:
        """Wait for discovery, publish every event at its wall time, then let the last ones be acknowledged.

        Returns at the end of the bag or on a stop signal.
        """
        if self.options.wait_for_subscribers:
            self.get_logger().info('Waiting for a subscriber on every replayed topic')
            while running() and not all(p.get_subscription_count() for p in self.all_publishers()):
                executor.spin_once(timeout_sec=SPIN_TIMEOUT)
            wait_until(executor, time.monotonic() + SUBSCRIBER_SETTLE)
        if not wait_until(executor, time.monotonic() + self.options.delay):
            return
        started = time.monotonic()
        if self.publish_all(executor, self.plan.events(read_messages(self.reader, self.plan)), started):
            self.get_logger().info(
                f'Bag played to its end: {self.published} messages in {time.monotonic() - started:.2f} s'
            )
        else:
            self.get_logger().info(f'Stopped after {self.published} messages')
        deadline = time.monotonic() + ACK_TIMEOUT
        for publisher in self.all_publishers():
            publisher.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))

    def publish_all(self, executor: Executor, events: Iterator[Due], started: float) -> bool:
        """Publish each event at ``started + event.wall`` (monotonic clock [s]); False if stopped first."""
        publishers = self.publishers_by_topic
        for event in events:
            if not wait_until(executor, started + event.wall):
                return False
            if event.topic is None:
                self.clock_publisher.publish(clock_message(event.stamp))
            else:
                publishers[event.topic].publish(event.data)
                self.published += 1
        return True

    def close(self) -> None:
        """Close the bag."""
        self.reader.close()


def wait_until(executor: Executor, deadline: float) -> bool:
    """Spin until the monotonic time ``deadline`` [s]; False if a stop signal came first."""
    while running():
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            return True
        executor.spin_once(timeout_sec=min(remaining, SPIN_TIMEOUT))
    return False


def main() -> int:
    """Entry point of ``imp_replay``: check the bag and options, then play (see the module docstring).

    Returns:
        0 after the end of the bag or a stop signal; 2 if the bag, a topic or an option is refused.
    """
    options = parse_args(remove_ros_args(sys.argv)[1:])
    reader = None
    try:
        if not options.delay >= 0.0:
            msg = f'delay must be >= 0, not {options.delay}.'
            raise ReplayError(msg)
        reader = open_replay_bag(options.bag)
        plan = plan_replay(
            bag_info(reader), topics=options.topics, exclude=options.exclude, rate=options.rate,
            start=options.start, duration=options.duration, clock_rate=options.clock_rate,
        )
        classes = {}
        for topic in plan.topics:
            try:
                classes[topic.name] = import_message(topic.msgtype)
            except ImportError as err:
                msg = f'{topic.name}: type {topic.msgtype} cannot be imported ({err}); --exclude it.'
                raise ReplayError(msg) from err
    except ReplayError as err:
        if reader is not None:
            reader.close()
        print(f'[{NODE_NAME}] {err}', file=sys.stderr, flush=True)
        return 2
    run_node(NODE_NAME, lambda: ReplayNode(plan, reader, classes, options), lambda node, executor: node.play(executor))
    return 0


if __name__ == '__main__':
    sys.exit(main())
