"""The recorder node as a process: SIGINT closes a complete bag, also after the recorder fell behind
(once its publishers had their acknowledgements), SIGKILL leaves a readable one, an existing output
folder is refused. Needs rclpy and the Fast DDS RMW; each test runs on
its own ROS_DOMAIN_ID, localhost only."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from imp_ros.bag.reader import read_topic
from imp_ros.nodes.history import STREAM_DEPTH
from imp_ros.nodes.runner import wait_for_acknowledgements
from conftest import kill_children

REPO = Path(__file__).resolve().parents[1]
RECORDER = [sys.executable, '-m', 'imp_ros.nodes.recorder', '--ros-args']
JOINT_RATE = 200.0  # Hz
STRING_EVERY = 10  # one String per this many JointStates (20 Hz)
DISCOVERY_ALLOWANCE = 0.5  # s after the first match during which losses are allowed
PROCESS_TIMEOUT = 10.0  # s
pytestmark = pytest.mark.alone  # a 200 Hz stream on the wall clock, and a recorder stalled on purpose


@dataclass
class Graph:
    """The test's ROS environment: a context on a private domain and the env of children."""

    env: dict[str, str]
    context: Context
    node: Node
    children: list[subprocess.Popen[bytes]] = field(default_factory=list)

    def start_recorder(self, tmp_path: Path, *args: str) -> subprocess.Popen[bytes]:
        """Start the recorder with ``args`` after ``--ros-args``; output to tmp files."""
        out = (tmp_path / f'recorder{len(self.children)}.log').open('wb')
        child = subprocess.Popen(
            [*RECORDER, *args], cwd=REPO, env=self.env, stdout=out, stderr=subprocess.STDOUT
        )
        self.children.append(child)
        return child


@pytest.fixture
def graph(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Graph]:
    """A random ROS_DOMAIN_ID (1..100), localhost discovery, for this process and children;
    kills every child still running at the end."""
    domain = random.randint(1, 100)
    settings = {
        'ROS_DOMAIN_ID': str(domain),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
        'ROS_LOG_DIR': os.environ.get('ROS_LOG_DIR', str(tmp_path / 'roslog')),
    }
    for key, value in settings.items():
        monkeypatch.setenv(key, value)
    python_path = [str(REPO), *filter(None, os.environ.get('PYTHONPATH', '').split(os.pathsep))]
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(python_path)}
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('recorder_test_publisher', context=context)
    test_graph = Graph(env, context, node)
    try:
        yield test_graph
    finally:
        kill_children(test_graph.children, PROCESS_TIMEOUT)
        node.destroy_node()
        rclpy.shutdown(context=context)


def log_of(tmp_path: Path) -> str:
    """Everything the recorders of this test printed."""
    return '\n'.join(p.read_text() for p in sorted(tmp_path.glob('recorder*.log')))


@dataclass
class Published:
    """What the test published: wall-clock stamps [ns] of each message and the match time."""

    joint_stamps: list[int] = field(default_factory=list)
    strings: list[tuple[int, str]] = field(default_factory=list)
    matched_at: int = 0  # ns, both topics had a subscriber (the recorder) from here on

    @property
    def settled(self) -> int:
        """ns, from here on every message must be recorded (``DISCOVERY_ALLOWANCE`` after the match)."""
        return self.matched_at + int(DISCOVERY_ALLOWANCE * 1e9)


def publish(graph: Graph, tmp_path: Path, recorder: subprocess.Popen[bytes], seconds: float, depth: int = 10,
            stall_last: float = 0.0) -> Published:
    """Publish JointState at JOINT_RATE and String every STRING_EVERY-th tick until the recorder
    matched both topics and then for ``seconds`` more, the last ``stall_last`` of them with the recorder
    stopped (SIGSTOP: a starved recorder). Publishers keep ``depth`` messages. Messages carry a per-test
    token."""
    token = uuid.uuid4().hex
    joints = graph.node.create_publisher(JointState, '/joint_states', depth)
    chatter = graph.node.create_publisher(String, '/chatter', depth)
    published = Published()
    start = time.monotonic()
    stop_at = start + 15.0  # until matched
    tick = 0
    while time.monotonic() < stop_at:
        if recorder.poll() is not None:
            pytest.fail(f'recorder exited with {recorder.returncode}:\n{log_of(tmp_path)}')
        now = time.time_ns()
        msg = JointState(name=['a', 'b'], position=[float(tick), -float(tick)])
        msg.header.frame_id = token
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 10**9)
        joints.publish(msg)
        published.joint_stamps.append(now)
        if tick % STRING_EVERY == 0:
            text = f'{token} {tick}'
            chatter.publish(String(data=text))
            published.strings.append((now, text))
        if not published.matched_at and joints.get_subscription_count() and chatter.get_subscription_count():
            published.matched_at = now
            stop_at = time.monotonic() + seconds
        if stall_last and published.matched_at and time.monotonic() >= stop_at - stall_last:
            recorder.send_signal(signal.SIGSTOP)
            stall_last = 0.0
        tick += 1
        time.sleep(max(0.0, start + tick / JOINT_RATE - time.monotonic()))
    if not published.matched_at:
        pytest.fail(f'the recorder never subscribed:\n{log_of(tmp_path)}')
    return published


def recorded_joint_stamps(bag: Path, token: str) -> list[int]:
    """Header stamps [ns] of the recorded JointStates that this test published."""
    return [
        m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
        for _, m in read_topic(bag, '/joint_states')
        if m.header.frame_id == token
    ]


def test_recorder_sigint_closes_bag_with_all_topics(graph: Graph, tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    recorder = graph.start_recorder(
        tmp_path, '--params-file', str(REPO / 'config' / 'recorder.yaml'), '-p', f'output:={bag}'
    )
    published = publish(graph, tmp_path, recorder, seconds=2.5)
    time.sleep(0.3)  # let the last messages arrive
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(PROCESS_TIMEOUT) == 0, log_of(tmp_path)
    token = published.strings[0][1].split()[0]

    stamps = recorded_joint_stamps(bag, token)
    settled = published.settled
    expected = [s for s in published.joint_stamps if s >= settled]
    assert set(expected) <= set(stamps) <= set(published.joint_stamps)
    assert stamps == sorted(stamps)
    assert stamps[-1] == published.joint_stamps[-1]  # nothing lost at the clean close

    strings = [m.data for _, m in read_topic(bag, '/chatter') if m.data.startswith(token)]
    assert {t for s, t in published.strings if s >= settled} <= set(strings)
    assert strings[-1] == published.strings[-1][1]
    assert 'Closed' in log_of(tmp_path)


def test_a_starved_recorder_stopped_after_its_publishers_had_their_acknowledgements_loses_nothing(
        graph: Graph, tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    recorder = graph.start_recorder(tmp_path, '-p', f'output:={bag}')
    published = publish(graph, tmp_path, recorder, seconds=3.0, depth=STREAM_DEPTH, stall_last=1.5)
    recorder.send_signal(signal.SIGCONT)
    assert wait_for_acknowledgements(graph.node) == []  # as every node does when it stops
    recorder.send_signal(signal.SIGINT)  # the bringup stops the recorder last
    assert recorder.wait(PROCESS_TIMEOUT) == 0, log_of(tmp_path)
    token = published.strings[0][1].split()[0]

    stamps = recorded_joint_stamps(bag, token)
    assert set(s for s in published.joint_stamps if s >= published.settled) <= set(stamps)
    assert stamps[-1] == published.joint_stamps[-1], f'{len(published.joint_stamps)} published, {len(stamps)} recorded'


def test_a_starved_recorder_stopped_with_its_publishers_still_up_records_their_last_messages(
        graph: Graph, tmp_path: Path) -> None:
    """Every node stopped at once (the bringup died: PR_SET_PDEATHSIG): the recorder's backlog is still
    on its way from publishers that wait for their acknowledgements before they go."""
    bag = tmp_path / 'bag'
    recorder = graph.start_recorder(tmp_path, '-p', f'output:={bag}')
    published = publish(graph, tmp_path, recorder, seconds=3.0, depth=STREAM_DEPTH, stall_last=1.5)
    recorder.send_signal(signal.SIGCONT)
    recorder.send_signal(signal.SIGINT)  # with the publishers, not after them
    assert wait_for_acknowledgements(graph.node) == []  # what each node does when it stops
    for publisher in list(graph.node.publishers):
        if publisher.topic_name in ('/joint_states', '/chatter'):
            graph.node.destroy_publisher(publisher)  # the node is gone
    assert recorder.wait(PROCESS_TIMEOUT) == 0, log_of(tmp_path)
    token = published.strings[0][1].split()[0]

    stamps = recorded_joint_stamps(bag, token)
    assert set(s for s in published.joint_stamps if s >= published.settled) <= set(stamps)
    assert stamps[-1] == published.joint_stamps[-1], f'{len(published.joint_stamps)} published, {len(stamps)} recorded'


def test_recorder_sigkill_leaves_bag_up_to_last_checkpoint(graph: Graph, tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    recorder = graph.start_recorder(tmp_path, '-p', f'output:={bag}', '-p', 'checkpoint_period:=1.0')
    published = publish(graph, tmp_path, recorder, seconds=2.5)
    killed_at = time.time_ns()
    recorder.kill()
    assert recorder.wait(PROCESS_TIMEOUT) == -signal.SIGKILL
    token = published.strings[0][1].split()[0]

    stamps = recorded_joint_stamps(bag, token)
    assert len(stamps) > JOINT_RATE  # more than a second of data
    lag = (killed_at - stamps[-1]) * 1e-9
    assert 0.0 <= lag <= 1.0 + 0.3, f'bag ends {lag:.2f} s before the kill'


def test_recorder_refuses_existing_output(graph: Graph, tmp_path: Path) -> None:
    existing = tmp_path / 'old_bag'
    existing.mkdir()
    recorder = graph.start_recorder(tmp_path, '-p', f'output:={existing}')
    assert recorder.wait(PROCESS_TIMEOUT) != 0
    log = log_of(tmp_path)
    assert f'{existing} exists already' in log
    assert list(existing.iterdir()) == []

    recorder = graph.start_recorder(tmp_path)  # no output at all
    assert recorder.wait(PROCESS_TIMEOUT) != 0
    assert 'output' in log_of(tmp_path).split('exists already')[-1]
