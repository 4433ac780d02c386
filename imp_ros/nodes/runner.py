"""The one ``main`` of every node: init, construct (refusing bad parameters or scenarios), spin, shut down."""

from __future__ import annotations

import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from imp_ros.core.scenario import ScenarioError
from imp_ros.nodes.params import ParameterError


def run_node(name: str, factory: Callable[[], Node], spin: Callable[[Node, SingleThreadedExecutor], None] | None = None) -> None:
    """Build the node with ``factory`` and spin it (or run ``spin(node, executor)``) until shutdown.

    A ParameterError or ScenarioError at construction ends the process with status 2 and the
    reason on stderr. Ctrl-C/SIGTERM end it cleanly with status 0; ``close()`` of the node, if any, runs.
    """
    rclpy.init(args=sys.argv)
    try:
        node = factory()
    except (ParameterError, ScenarioError) as error:
        print(f"[{name}] refused to start: {error}", file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        raise SystemExit(2) from None
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        if spin is None:
            executor.spin()
        else:
            spin(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise  # a real failure; after a SIGINT/SIGTERM shutdown, calls on the dead context just end the loop
    finally:
        close = getattr(node, "close", None)
        if close is not None:
            close()
        node.destroy_node()
        rclpy.try_shutdown()
