"""Bag replay: the pacing core (order, rate, selection, window, clock, QoS, bad input; no rclpy) and
``imp_replay`` as a process on a private ROS_DOMAIN_ID (marked graph)."""

from __future__ import annotations

import math
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from imp_ros.bag.replay import (
    LATCHED_DEPTH,
    VOLATILE_DEPTH,
    BagInfo,
    BagOpenError,
    ReplayOptionError,
    ReplayQos,
    TopicInfo,
    UnknownTopicError,
    bag_info,
    make_timeline,
    open_replay_bag,
    plan_replay,
    read_messages,
    replay_qos,
    select_topics,
)
from imp_ros.bag.typestore import make_typestore
from imp_ros.bag.writer import RunBagWriter, offered_qos
from test_core_imports_no_rclpy import ROOT, forbidden_imports, loaded_forbidden
from conftest import kill_children

STORE = make_typestore()
T0 = 100 * 10**9  # ns, first timestamp of the test bags (sim time)
MS = 10**6  # ns
VOLATILE = ReplayQos(reliable=True, transient_local=False, depth=VOLATILE_DEPTH)


def info(*names: str, start: int = T0, end: int = T0 + 2000 * MS) -> BagInfo:
    """A bag description with String topics ``names`` spanning ``start``..``end`` [ns]."""
    topics = {n: TopicInfo(n, 'std_msgs/msg/String', 1, VOLATILE) for n in names}
    return BagInfo(Path('bag'), start, end, topics)


def messages(*entries: tuple[str, int]) -> list[tuple[str, int, bytes]]:
    """``(topic, ms after T0)`` → ``(topic, stamp [ns], payload)``, the payload naming both."""
    return [(topic, T0 + ms * MS, f'{topic}@{ms}'.encode()) for topic, ms in entries]


RECORDED = messages(('/a', 0), ('/b', 0), ('/a', 500), ('/b', 750), ('/a', 1000), ('/a', 2000))


# --- the pacing core --------------------------------------------------------------------------


def test_the_core_imports_no_rclpy():
    source = (ROOT / 'imp_ros' / 'bag' / 'replay.py').read_text(encoding='utf-8')
    assert not forbidden_imports(source, 'imp_ros.bag.replay')
    assert not loaded_forbidden(['imp_ros.bag.replay'])


def test_messages_are_due_in_bag_order_at_their_bag_time():
    plan = plan_replay(info('/a', '/b'), clock_rate=0)
    events = list(plan.events(RECORDED))
    assert [(e.topic, e.data) for e in events] == [(t, d) for t, _, d in RECORDED]
    assert [e.wall for e in events] == pytest.approx([0.0, 0.0, 0.5, 0.75, 1.0, 2.0])
    assert [e.stamp for e in events] == [s for _, s, _ in RECORDED]


def test_bag_time_and_wall_offset_are_inverse_and_clamped_to_the_window():
    timeline = make_timeline(T0, T0 + 2000 * MS, rate=4.0, start=0.5)
    assert timeline.begin == T0 + 500 * MS and timeline.wall_duration == pytest.approx(0.375)
    for stamp in (timeline.begin, T0 + 1234 * MS, timeline.end):
        assert timeline.bag_time(timeline.wall_offset(stamp)) == stamp
    assert timeline.bag_time(-1.0) == timeline.begin and timeline.bag_time(10.0) == timeline.end


@pytest.mark.parametrize('rate', [0.5, 2.0, 4.0])
def test_rate_divides_the_wall_offsets(rate: float):
    plan = plan_replay(info('/a', '/b'), rate=rate, clock_rate=0)
    events = list(plan.events(RECORDED))
    assert [e.wall for e in events] == pytest.approx([w / rate for w in (0.0, 0.0, 0.5, 0.75, 1.0, 2.0)])
    assert plan.timeline.wall_duration == pytest.approx(2.0 / rate)


def test_topics_and_exclude_select_what_is_published():
    only_b = plan_replay(info('/a', '/b'), topics=['/b'], clock_rate=0)
    assert [e.topic for e in only_b.events(RECORDED)] == ['/b', '/b']
    but_b = plan_replay(info('/a', '/b'), exclude=['b'], clock_rate=0)  # the leading slash is optional
    assert [e.topic for e in but_b.events(RECORDED)] == ['/a'] * 4


def test_unknown_topic_is_refused_with_the_bags_topics():
    for kwargs in ({'topics': ['/a', '/nope']}, {'exclude': ['/nope']}):
        with pytest.raises(UnknownTopicError) as error:
            plan_replay(info('/a', '/b'), **kwargs)
        assert '/nope' in str(error.value)
        assert 'The bag has: /a, /b.' in str(error.value)


def test_selecting_nothing_is_refused():
    with pytest.raises(ReplayOptionError, match='No topic left'):
        select_topics(['/a'], exclude=['/a'])


def test_start_and_duration_cut_a_window_that_starts_at_wall_zero():
    plan = plan_replay(info('/a', '/b'), start=0.5, duration=0.5, clock_rate=0)
    events = list(plan.events(RECORDED))
    assert [(e.topic, e.stamp - T0) for e in events] == [('/a', 500 * MS), ('/b', 750 * MS), ('/a', 1000 * MS)]
    assert [e.wall for e in events] == pytest.approx([0.0, 0.25, 0.5])
    long = plan_replay(info('/a'), start=1.5, duration=60.0)
    assert long.timeline.end == T0 + 2000 * MS  # clipped to the bag's end


@pytest.mark.parametrize(
    ('kwargs', 'name'),
    [
        ({'rate': 0.0}, 'rate'),
        ({'rate': -1.0}, 'rate'),
        ({'rate': math.inf}, 'rate'),
        ({'rate': math.nan}, 'rate'),
        ({'start': -0.1}, 'start'),
        ({'start': math.nan}, 'start'),
        ({'start': 2.5}, 'past the end'),
        ({'duration': 0.0}, 'duration'),
        ({'duration': math.inf}, 'duration'),
        ({'clock_rate': -1.0}, 'clock_rate'),
    ],
)
def test_options_out_of_range_are_refused(kwargs: dict[str, float], name: str):
    with pytest.raises(ReplayOptionError, match=name):
        plan_replay(info('/a'), **kwargs)


def test_generated_clock_shows_bag_time_and_comes_before_messages_due_with_it():
    plan = plan_replay(info('/a', '/b'), rate=2.0, clock_rate=10.0)
    events = list(plan.events(RECORDED))
    ticks = [e for e in events if e.topic is None]
    assert [e.wall for e in events] == sorted(e.wall for e in events)
    assert ticks[0].stamp == T0 and ticks[-1].stamp == T0 + 2000 * MS and ticks[-1].wall == pytest.approx(1.0)
    assert len(ticks) == 11  # every 0.1 s of wall time over 1 s, the end included
    for tick in ticks:  # t(w) = t_0 + r w
        assert tick.stamp - T0 == pytest.approx(2.0 * tick.wall * 1e9, abs=1)
    assert events[0].topic is None  # the clock shows t_0 before the first message
    last_a = max(i for i, e in enumerate(events) if e.topic == '/a')
    assert events[last_a - 1].topic is None and events[last_a - 1].stamp == events[last_a].stamp


def test_a_recorded_clock_is_replayed_not_generated():
    bag = info('/a', '/clock')
    assert plan_replay(bag).clock_period is None
    assert '/clock' in plan_replay(bag).names
    assert plan_replay(bag, exclude=['/clock']).clock_period == pytest.approx(0.01)
    assert plan_replay(info('/a'), clock_rate=0).clock_period is None


def test_qos_follows_the_recorded_offers():
    reliable = offered_qos(reliable=True, transient_local=False)
    latched = offered_qos(reliable=True, transient_local=True)
    best_effort = offered_qos(reliable=False, transient_local=False)
    assert replay_qos([]) == VOLATILE
    assert replay_qos([reliable]) == VOLATILE
    assert replay_qos([latched]) == ReplayQos(True, True, LATCHED_DEPTH)
    assert replay_qos([latched, reliable]) == VOLATILE
    assert replay_qos([reliable, best_effort]) == ReplayQos(False, False, VOLATILE_DEPTH)


# --- on a bag written by RunBagWriter ---------------------------------------------------------


def string_cdr(text: str) -> bytes:
    return STORE.serialize_cdr(STORE.types['std_msgs/msg/String'](text), 'std_msgs/msg/String')


def joint_state_cdr(i: int, stamp: int) -> bytes:
    types = STORE.types
    header = types['std_msgs/msg/Header'](types['builtin_interfaces/msg/Time'](stamp // 10**9, stamp % 10**9), 'base')
    msg = types['sensor_msgs/msg/JointState'](header, ['j'], np.array([float(i)]), np.array([]), np.array([]))
    return STORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState')


def clock_cdr(stamp: int) -> bytes:
    types = STORE.types
    clock = types['rosgraph_msgs/msg/Clock'](types['builtin_interfaces/msg/Time'](stamp // 10**9, stamp % 10**9))
    return STORE.serialize_cdr(clock, 'rosgraph_msgs/msg/Clock')


CHATTER = '/replay_test/chatter'  # String 'chatter <i>' at 10 Hz
JOINTS = '/replay_test/joints'  # JointState, position [i], at 20 Hz
LATCHED = '/replay_test/latched'  # String 'latched', transient local, once at 0.5 s


def write_test_bag(path: Path, seconds: float = 2.0, with_clock: bool = False) -> None:
    """CHATTER, JOINTS and LATCHED over ``seconds`` from T0 (and a recorded /clock at 20 Hz)."""
    with RunBagWriter(path) as bag:
        chatter = bag.add_topic(CHATTER, 'std_msgs/msg/String')
        joints = bag.add_topic(JOINTS, 'sensor_msgs/msg/JointState')
        latched = bag.add_topic(LATCHED, 'std_msgs/msg/String', transient_local=True)
        clock = bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock') if with_clock else None
        for i in range(round(seconds * 20) + 1):
            stamp = T0 + i * 50 * MS
            if clock is not None:
                bag.write(clock, stamp, clock_cdr(stamp))
            if i % 2 == 0:
                bag.write(chatter, stamp, string_cdr(f'chatter {i // 2}'))
            bag.write(joints, stamp, joint_state_cdr(i, stamp))
            if i == 10:
                bag.write(latched, stamp, string_cdr('latched'))


def test_bag_info_and_messages_of_a_recorded_bag(tmp_path: Path):
    write_test_bag(tmp_path / 'bag')
    reader = open_replay_bag(tmp_path / 'bag')
    try:
        bag = bag_info(reader)
        assert (bag.start, bag.end) == (T0, T0 + 2000 * MS)
        assert sorted(bag.topics) == [CHATTER, JOINTS, LATCHED]
        assert bag.topics[CHATTER].count == 21 and bag.topics[JOINTS].msgtype == 'sensor_msgs/msg/JointState'
        assert bag.topics[CHATTER].qos == VOLATILE
        assert bag.topics[LATCHED].qos == ReplayQos(True, True, LATCHED_DEPTH)
        plan = plan_replay(bag, topics=[CHATTER], start=1.0)
        read = list(read_messages(reader, plan))
        assert [STORE.deserialize_cdr(d, 'std_msgs/msg/String').data for _, _, d in read] == [
            f'chatter {i}' for i in range(10, 21)
        ]
    finally:
        reader.close()


def test_missing_unreadable_or_empty_bag_is_refused(tmp_path: Path):
    (tmp_path / 'not_a_bag').mkdir()
    (tmp_path / 'a_file').write_text('x')
    for path in (tmp_path / 'missing', tmp_path / 'not_a_bag', tmp_path / 'a_file'):
        with pytest.raises(BagOpenError, match='Cannot open bag'):
            open_replay_bag(path)
    with RunBagWriter(tmp_path / 'empty') as empty:
        empty.add_topic(CHATTER, 'std_msgs/msg/String')
    reader = open_replay_bag(tmp_path / 'empty')
    try:
        with pytest.raises(BagOpenError, match='no message'):
            bag_info(reader)
    finally:
        reader.close()


def test_main_refuses_bad_input_with_status_2(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys):
    from imp_ros.nodes import replay

    write_test_bag(tmp_path / 'bag')
    cases = [
        ([str(tmp_path / 'missing')], 'Cannot open bag'),
        ([str(tmp_path / 'bag'), '--topics', '/nope'], f'The bag has: {CHATTER}, {JOINTS}, {LATCHED}.'),
        ([str(tmp_path / 'bag'), '--rate', 'inf'], 'rate must be finite'),
        ([str(tmp_path / 'bag'), '--delay', '-1'], 'delay must be >= 0'),
    ]
    for args, expected in cases:
        monkeypatch.setattr(sys, 'argv', ['imp_replay', *args, '--ros-args', '-p', 'use_sim_time:=false'])
        assert replay.main() == 2
        assert expected in capsys.readouterr().err


# --- imp_replay as a process --------------------------------------------------------------------

PROCESS_TIMEOUT = 20.0  # s


@dataclass
class Received:
    """What the test's subscriptions got: (monotonic receive time [s], message) per topic."""

    by_topic: dict[str, list[tuple[float, object]]] = field(default_factory=dict)

    def messages(self, topic: str) -> list[object]:
        return [m for _, m in self.by_topic.get(topic, [])]

    def span(self, topic: str) -> float:
        """Wall time [s] from the first to the last message received on ``topic``."""
        times = [t for t, _ in self.by_topic[topic]]
        return times[-1] - times[0]


@dataclass
class ReplayGraph:
    """A context on a private domain, a subscribing node, and the replay processes started."""

    env: dict[str, str]
    tmp_path: Path
    children: list[subprocess.Popen[bytes]] = field(default_factory=list)

    def start(self, *args: str) -> subprocess.Popen[bytes]:
        script = Path(sys.executable).with_name('imp_replay')
        assert script.is_file(), f'{script} is missing: reinstall imp_ros (tools/bootstrap.sh)'
        log = (self.tmp_path / f'replay{len(self.children)}.log').open('wb')
        child = subprocess.Popen([str(script), *args], env=self.env, stdout=log, stderr=subprocess.STDOUT)
        self.children.append(child)
        return child

    def log(self) -> str:
        return '\n'.join(p.read_text() for p in sorted(self.tmp_path.glob('replay*.log')))


@pytest.fixture
def ros(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[ReplayGraph, object]]:
    """A random ROS_DOMAIN_ID, localhost discovery, an rclpy node on it; every replay process
    still running at the end is killed."""
    import rclpy
    from rclpy.context import Context

    domain = random.randint(1, 100)
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('replay_test_subscriber', context=context)
    graph = ReplayGraph(dict(os.environ), tmp_path)
    try:
        yield graph, node
    finally:
        kill_children(graph.children, PROCESS_TIMEOUT)
        node.destroy_node()
        rclpy.shutdown(context=context)


def subscribe(node, topics: dict[str, type], latched: set[str] = frozenset()) -> Received:
    """Subscribe to ``topics`` (reliable, deep; transient local for ``latched``)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    received = Received()
    for topic, message_class in topics.items():
        durability = DurabilityPolicy.TRANSIENT_LOCAL if topic in latched else DurabilityPolicy.VOLATILE
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=durability)
        store = received.by_topic.setdefault(topic, [])
        node.create_subscription(message_class, topic, lambda m, s=store: s.append((time.monotonic(), m)), qos)
    return received


def spin_until_exit(node, child: subprocess.Popen[bytes], graph: ReplayGraph, on_spin=None) -> int:
    """Spin ``node`` until ``child`` exits (and 0.3 s more); its exit status."""
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    deadline = time.monotonic() + PROCESS_TIMEOUT
    while child.poll() is None:
        if time.monotonic() > deadline:
            pytest.fail(f'imp_replay did not end within {PROCESS_TIMEOUT} s:\n{graph.log()}')
        executor.spin_once(timeout_sec=0.02)
        if on_spin is not None:
            on_spin()
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)
    executor.remove_node(node)
    return child.returncode


def clock_seconds(received: Received) -> list[float]:
    return [c.clock.sec + 1e-9 * c.clock.nanosec for c in received.messages('/clock')]


@pytest.mark.graph
@pytest.mark.alone
def test_imp_replay_publishes_the_bag_in_order_with_a_clock(ros, tmp_path: Path):
    from rclpy.qos import DurabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    graph, node = ros
    write_test_bag(tmp_path / 'bag')
    received = subscribe(node, {CHATTER: String, JOINTS: JointState, LATCHED: String, '/clock': Clock}, {LATCHED})
    child = graph.start(str(tmp_path / 'bag'), '--wait-for-subscribers', '--delay', '0.2')
    durabilities = set()

    def note_qos() -> None:
        durabilities.update(p.qos_profile.durability for p in node.get_publishers_info_by_topic(LATCHED))

    assert spin_until_exit(node, child, graph, note_qos) == 0, graph.log()

    assert [m.data for m in received.messages(CHATTER)] == [f'chatter {i}' for i in range(21)], graph.log()
    joints = received.messages(JOINTS)
    assert [m.position[0] for m in joints] == [float(i) for i in range(41)]
    assert joints[7].header.stamp.sec == 100 and joints[7].header.stamp.nanosec == 350 * MS  # the recorded bytes
    assert [m.data for m in received.messages(LATCHED)] == ['latched']
    assert durabilities == {DurabilityPolicy.TRANSIENT_LOCAL}
    clock = clock_seconds(received)
    assert clock == sorted(clock) and clock[0] == pytest.approx(100.0, abs=0.05) and clock[-1] == 102.0
    assert len(clock) > 100  # generated at 100 Hz over 2 s
    assert received.span(CHATTER) > 1.8  # rate 1: as long as the bag
    assert 'ready' in graph.log() and 'played to its end: 63 messages' in graph.log()


@pytest.mark.graph
@pytest.mark.alone
def test_imp_replay_rate_4_is_four_times_faster_and_exclude_leaves_a_topic_out(ros, tmp_path: Path):
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    graph, node = ros
    write_test_bag(tmp_path / 'bag')
    received = subscribe(node, {CHATTER: String, JOINTS: JointState, LATCHED: String, '/clock': Clock}, {LATCHED})
    child = graph.start(
        str(tmp_path / 'bag'), '--rate', '4', '--exclude', JOINTS, '--wait-for-subscribers', '--delay', '0.2'
    )
    assert spin_until_exit(node, child, graph) == 0, graph.log()

    assert [m.data for m in received.messages(CHATTER)] == [f'chatter {i}' for i in range(21)], graph.log()
    assert received.messages(JOINTS) == []
    assert 0.3 < received.span(CHATTER) < 1.0  # 2 s of bag at rate 4: 0.5 s
    clock = clock_seconds(received)
    assert clock == sorted(clock) and clock[-1] == 102.0


@pytest.mark.graph
@pytest.mark.alone
def test_imp_replay_replays_the_recorded_clock_and_stops_on_sigint(ros, tmp_path: Path):
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    graph, node = ros
    write_test_bag(tmp_path / 'bag', seconds=60.0, with_clock=True)
    received = subscribe(node, {CHATTER: String, '/clock': Clock})
    child = graph.start(str(tmp_path / 'bag'), '--topics', CHATTER, '/clock', '--delay', '1.0')
    sent = []

    def interrupt_after_a_second_of_chatter() -> None:
        if not sent and len(received.messages(CHATTER)) >= 10:
            assert len(node.get_publishers_info_by_topic('/clock')) == 1  # the recorded one, none generated
            child.send_signal(signal.SIGINT)
            sent.append(time.monotonic())

    assert spin_until_exit(node, child, graph, interrupt_after_a_second_of_chatter) == 0, graph.log()
    assert sent, graph.log()
    assert len(received.messages(CHATTER)) < 40  # stopped long before the bag's 60 s
    clock = clock_seconds(received)
    assert clock and clock == sorted(clock)
    assert all(round((c - 100.0) * 1000) % 50 == 0 for c in clock)  # only the recorded 20 Hz stamps
    assert 'Stopped after' in graph.log()
