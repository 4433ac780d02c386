"""The one ``main`` of every node: init, construct (refusing bad parameters or scenarios), spin, shut down.

Nodes spin on rclpy's EventsExecutor (C++): at the graph's message rates (thousands per second on
two cores) it costs about 2.4× less CPU per message than the SingleThreadedExecutor, which
rebuilds its wait set on every call. Its ``spin()`` does not return on SIGINT (it busy-loops
after the context shuts down), so every loop here is ``spin_once`` with a timeout, checking
``running()``. SIGINT and SIGTERM only set a flag (rclpy's own handlers are not installed): raised
as KeyboardInterrupt inside a callback, the executor would log it as a FATAL callback error; the
flag instead ends the loop between callbacks, within SPIN_TIMEOUT.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence

import rclpy
from rclpy.duration import Duration
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.signals import SignalHandlerOptions

from imp_ros.core.scenario import ScenarioError
from imp_ros.launch.processes import ACKNOWLEDGEMENT_TIMEOUT, READY_MESSAGE
from imp_ros.nodes.params import ParameterError


SPIN_TIMEOUT = 0.1  # s, longest wait of one spin_once: bounds the reaction to a shutdown
MATCH_TIMEOUT = 5.0  # s wall, lock-step: the longest wait of a node's first output for its subscribers
MATCH_POLL = 0.01  # s between two looks at the subscriber counts
MATCH_SETTLE = 0.5  # s wall after the writer's side has them, for the readers' side (``wait_for_matched``)
ROS_INTERNAL_TOPICS = frozenset({"/rosout", "/parameter_events"})  # every rclpy node publishes them, for ROS itself
_stop = threading.Event()  # set by SIGINT or SIGTERM


def running() -> bool:
    """Whether the node should go on: no stop signal yet and the ROS context alive."""
    return not _stop.is_set() and rclpy.ok()


def wait_for_matched(wanted: Sequence[tuple[Publisher, int]], stopped: Callable[[], bool] = lambda: False,
                     timeout: float = MATCH_TIMEOUT) -> bool:
    """Sleep until each publisher has at least its count of matched subscribers, at most ``timeout`` [s]
    wall or until ``stopped()``; whether they all have. For a node's first output in lock-step: DDS
    matches a subscriber some time after its node said it was ready, and a message published before
    would be lost to it (and waited for in vain downstream). Then ``MATCH_SETTLE`` [s] more: the count is
    the writer's side of the match, and a volatile reader that matches the writer only after a sample
    was sent does not get it (Fast DDS issues #2641, #3009): the understanding's first output was lost
    to the planner so, which waited 10 s for it and went on without it. Not on the executor's
    thread: it sleeps."""
    deadline = time.monotonic() + timeout
    while any(publisher.get_subscription_count() < count for publisher, count in wanted):
        if time.monotonic() > deadline or stopped():
            return False
        time.sleep(MATCH_POLL)
    settled = time.monotonic() + MATCH_SETTLE
    while (remaining := settled - time.monotonic()) > 0.0 and not stopped():
        time.sleep(min(MATCH_POLL, remaining))
    return True


def wait_for_acknowledgements(node: Node, timeout: float = ACKNOWLEDGEMENT_TIMEOUT) -> list[str]:
    """Wait until every reliable subscriber acknowledged all that ``node`` published, at most ``timeout``
    [s] wall in all; the topics still unacknowledged then (empty: none). A stopping node calls it
    before it ends: a subscriber that fell behind (the recorder, starved on a loaded machine) gets
    its missing messages only by the reliable protocol's repairs, from a writer that is still alive."""
    deadline = time.monotonic() + timeout
    return [publisher.topic_name for publisher in list(node.publishers)
            if not publisher.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))]


def spin_until_shutdown(node: Node, executor: Executor) -> None:
    """Handle callbacks until a stop signal or the context's shutdown."""
    while running():
        executor.spin_once(timeout_sec=SPIN_TIMEOUT)


def init_ros(args: list[str] | None) -> None:
    """rclpy.init without rclpy's signal handlers: SIGINT and SIGTERM set the stop flag of ``running``."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: _stop.set())
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)


def start_executor(node: Node) -> Executor:
    """An EventsExecutor spinning ``node``; the node then logs READY_MESSAGE for the bringup."""
    executor = EventsExecutor()
    executor.add_node(node)
    node.get_logger().info(READY_MESSAGE)
    return executor


def run_node(name: str, factory: Callable[[], Node], spin: Callable[[Node, Executor], None] = spin_until_shutdown) -> None:
    """Build the node with ``factory`` and run ``spin(node, executor)`` until shutdown.

    A ParameterError or ScenarioError at construction ends the process with status 2 and the
    reason on stderr. Ctrl-C/SIGTERM end it cleanly with status 0, once its reliable subscribers have
    what it published (``wait_for_acknowledgements``); ``close()`` of the node, if any, runs.
    """
    init_ros(sys.argv)
    try:
        node = factory()
    except (ParameterError, ScenarioError) as error:
        print(f"[{name}] refused to start: {error}", file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        raise SystemExit(2) from None
    executor = start_executor(node)
    try:
        spin(node, executor)
    except ExternalShutdownException:  # the context was shut down from outside; signals only set the flag
        pass
    except Exception:
        if rclpy.ok():
            raise  # a real failure; after a SIGINT/SIGTERM shutdown, calls on the dead context just end the loop
    finally:
        unacknowledged = wait_for_acknowledgements(node) if rclpy.ok() else []
        if unacknowledged:
            node.get_logger().warning(f"stopping with messages not acknowledged on {', '.join(unacknowledged)}")
        close = getattr(node, "close", None)
        if close is not None:
            close()
        node.destroy_node()
        rclpy.try_shutdown()
