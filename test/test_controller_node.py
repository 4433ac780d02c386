"""The controller node in real time runs its cycle as soon as a planner command comes (graph tests).

A test node stands in for the fake hardware and the planner: it sends one joint state, then F*
for it, and keeps the joint commands the controller answers with.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest
from conftest import spin_once, Graph, node_spec, ros_participant, wait_until
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from imp_ros.core.control.inverse_kinematics import home_joint_positions
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import load_robot_config
from imp_ros.nodes.conversions import to_seconds, to_time_msg

pytestmark = [pytest.mark.graph, pytest.mark.alone]

STAMP = 1.0  # s, robot time of the one joint state


class Arm:
    """Sends a joint state and F*; keeps the joint commands, in the order they come."""

    def __init__(self) -> None:
        self.node = Node("test_arm")
        config = load_robot_config()
        self.robot = RobotModel(config.tool)
        self.q = home_joint_positions(self.robot, config, 0.0)
        self.state_pub = self.node.create_publisher(JointState, "/joint_states", 10)
        self.force_pub = self.node.create_publisher(WrenchStamped, "/planner/force", 10)
        self.commands: list[tuple[float, np.ndarray]] = []  # (stamp [s], efforts [N·m])
        self.node.create_subscription(JointState, "/joint_command", self._on_command, 10)

    def _on_command(self, msg: JointState) -> None:
        self.commands.append((to_seconds(msg.header.stamp), np.array(msg.effort)))

    def spin(self, seconds: float = 0.0) -> None:
        """Handle what has arrived, for at least ``seconds`` of wall time."""
        deadline = time.monotonic() + seconds
        spin_once(self.node, timeout_sec=0.0)
        while time.monotonic() < deadline:
            spin_once(self.node, timeout_sec=0.005)

    def send_state(self) -> None:
        state = JointState(name=list(self.robot.joint_names), position=self.q.tolist(), velocity=[0.0] * self.robot.dof)
        state.header.stamp = to_time_msg(STAMP)
        self.state_pub.publish(state)

    def send_force(self, fx: float) -> None:
        force = WrenchStamped()
        force.header.stamp = to_time_msg(STAMP)
        force.wrench.force.x = fx
        self.force_pub.publish(force)


@pytest.fixture
def arm() -> Iterator[Arm]:
    with ros_participant(Arm) as arm:
        yield arm


def _answers_to_one_state_and_its_force(graph: Graph, arm: Arm, **overrides: object) -> list[np.ndarray]:
    """Start the controller, send the state (answered by a hold: no command yet), then F*: the efforts sent."""
    graph.start(node_spec("controller", **overrides))
    wait_until(lambda: arm.state_pub.get_subscription_count() > 0 and arm.force_pub.get_subscription_count() > 0
               and arm.node.count_publishers("/joint_command") > 0, 30, arm.spin, "the controller")
    arm.spin(0.5)  # the discovery of the subscriptions completes both ways
    arm.send_state()
    wait_until(lambda: bool(arm.commands), 10, arm.spin, "the controller's answer to the state")
    arm.send_force(10.0)
    arm.spin(0.5)
    graph.alive()
    assert all(stamp == STAMP for stamp, _ in arm.commands), arm.commands
    return [effort for _, effort in arm.commands]


def test_a_fresh_command_is_applied_at_once_on_the_latest_state(graph: Graph, arm: Arm) -> None:
    # the state's age limit is raised: the test's own messages may be slow to come on a loaded machine
    hold, applied = _answers_to_one_state_and_its_force(graph, arm, react_max_state_age=0.1)
    jacobian = arm.robot.state(arm.q, np.zeros(arm.robot.dof)).jacobian[:2]
    expected = jacobian.T @ np.array([10.0, 0.0])
    # at rest at home the hold and the impedance law both only compensate gravity: they differ by Jᵀ F*
    np.testing.assert_allclose(applied - hold, expected, atol=0.05 * np.linalg.norm(expected))


def test_without_react_on_command_a_command_waits_for_the_next_state(graph: Graph, arm: Arm) -> None:
    answers = _answers_to_one_state_and_its_force(graph, arm, react_on_command=False)
    assert len(answers) == 1, answers
