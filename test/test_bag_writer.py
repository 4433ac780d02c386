"""RunBagWriter: complete bags read back exactly, killed runs leave readable bags (no rclpy)."""

from __future__ import annotations

import multiprocessing
import os
import shutil
import signal
import struct
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader

from imp_ros.bag.reader import (diagnostics_history, joint_state_rows, joint_states_arrays, read_topic, read_topics,
                                 topic_counts)
from imp_ros.bag.typestore import make_typestore
from imp_ros.bag.writer import CHECKPOINT_FOOTER, BagWriteError, RunBagWriter

STORE = make_typestore()
JOINTS = ['shoulder', 'elbow', 'wrist']
CHECKPOINT_PERIOD = 0.2  # s, in the child processes
RATE = 1000.0  # messages/s per topic written by the child processes
LATE_TOPIC_AT = 300  # index of the joint state after which the child adds /planner_status


def joint_state_cdr(i: int, stamp_ns: int) -> bytes:
    """Message ``i`` of the deterministic JointState sequence: position = [i, -i, 2i]."""
    types = STORE.types
    stamp = types['builtin_interfaces/msg/Time'](stamp_ns // 10**9, stamp_ns % 10**9)
    msg = types['sensor_msgs/msg/JointState'](
        types['std_msgs/msg/Header'](stamp, 'base_link'),
        JOINTS,
        np.array([i, -i, 2 * i], dtype=np.float64),
        np.array([0.5 * i, 0.0, 1.0]),
        np.array([], dtype=np.float64),
    )
    return STORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState')


def planner_status_cdr(i: int, stamp_ns: int) -> bytes:
    """Message ``i`` of the deterministic PlannerStatus sequence: active_target = i."""
    types = STORE.types
    stamp = types['builtin_interfaces/msg/Time'](stamp_ns // 10**9, stamp_ns % 10**9)
    msg = types['imp_msgs/msg/PlannerStatus'](
        types['std_msgs/msg/Header'](stamp, 'map'), i, 3, np.array([1.5, np.nan, np.nan])
    )
    return STORE.serialize_cdr(msg, 'imp_msgs/msg/PlannerStatus')


def footer_summary_start(bag: Path) -> int:
    """summary_start of the MCAP footer (0: no summary, the file ends at a checkpoint)."""
    (mcap,) = bag.glob('*.mcap')
    data = mcap.read_bytes()
    assert data[-8:] == CHECKPOINT_FOOTER[-8:]
    return struct.unpack_from('<Q', data, len(data) - 37 + 9)[0]


def read_all(bag: Path) -> list[tuple[str, int, bytes]]:
    """(topic, timestamp [ns], raw CDR) of every message, via AnyReader, after checking
    that rosbags' plain Reader opens the bag and agrees on the count."""
    with AnyReader([bag], default_typestore=STORE) as reader:
        messages = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
    with Reader(bag) as plain:
        assert plain.message_count == len(messages)
    return messages


def child_writer(bag: Path, progress: Path) -> None:
    """Write /joint_states at RATE with wall-clock stamps, add /planner_status later,
    checkpoint every CHECKPOINT_PERIOD; append 'checkpoint <last index>' lines to progress.

    SIGINT sets a flag (no KeyboardInterrupt inside a write): the loop ends, the context
    manager closes the bag, then 'closed <last index>' is appended.
    """
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(True))
    last = -1
    with RunBagWriter(bag) as writer, progress.open('a', buffering=1) as log:
        joints = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        writer.checkpoint()
        status = None
        next_checkpoint = time.monotonic() + CHECKPOINT_PERIOD
        start = time.monotonic()
        for i in range(10**9):
            if stop:
                break
            while time.monotonic() < start + i / RATE:
                time.sleep(0.0005)
            stamp = time.time_ns()
            writer.write(joints, stamp, joint_state_cdr(i, stamp))
            if status is not None:
                writer.write(status, stamp, planner_status_cdr(i, stamp))
            if i == LATE_TOPIC_AT:
                status = writer.add_topic('/planner_status', 'imp_msgs/msg/PlannerStatus')
            last = i
            if time.monotonic() >= next_checkpoint:
                writer.checkpoint()
                log.write(f'checkpoint {last}\n')
                next_checkpoint += CHECKPOINT_PERIOD
    with progress.open('a') as log:
        log.write(f'closed {last}\n')


def start_child(tmp_path: Path) -> tuple[multiprocessing.Process, Path, Path]:
    """Start :func:`child_writer` in a forked process and wait for 5 checkpoints."""
    bag, progress = tmp_path / 'bag', tmp_path / 'progress.txt'
    progress.touch()
    child = multiprocessing.get_context('fork').Process(target=child_writer, args=(bag, progress))
    child.start()
    deadline = time.monotonic() + 10.0
    while len(progress.read_text().splitlines()) < 5:
        if time.monotonic() > deadline or not child.is_alive():
            child.kill()
            pytest.fail(f'writer child made no 5 checkpoints (exit code {child.exitcode})')
        time.sleep(0.02)
    return child, bag, progress


def test_closed_bag_reads_back_every_message_exactly(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    written = []
    with RunBagWriter(bag) as writer:
        joints = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        status = writer.add_topic('/planner_status', 'imp_msgs/msg/PlannerStatus')
        for i in range(500):
            stamp = 1_000_000_000 + 2_000_000 * i
            written.append(('/joint_states', stamp, joint_state_cdr(i, stamp)))
            writer.write(joints, stamp, written[-1][2])
            if i % 5 == 0:
                written.append(('/planner_status', stamp, planner_status_cdr(i, stamp)))
                writer.write(status, stamp, written[-1][2])
            if i % 100 == 0:
                writer.checkpoint()
    assert footer_summary_start(bag) > 0
    assert read_all(bag) == written
    assert topic_counts(bag) == {'/joint_states': 500, '/planner_status': 100}

    stamps, positions, velocities, efforts = joint_states_arrays(bag)
    assert stamps == pytest.approx(1.0 + 0.002 * np.arange(500))
    assert positions[:, 1] == pytest.approx(-np.arange(500.0))
    assert velocities[:, 0] == pytest.approx(0.5 * np.arange(500.0))
    assert efforts.shape == (500, 3) and np.isnan(efforts).all()
    status_msgs = read_topic(bag, '/planner_status')
    assert [m.active_target for _, m in status_msgs] == list(range(0, 500, 5))


def diagnostics_cdr(statuses: list[tuple[str, dict[str, str]]]) -> bytes:
    """One DiagnosticArray with a status per ``(name, values)``."""
    types = STORE.types
    header = types['std_msgs/msg/Header'](types['builtin_interfaces/msg/Time'](1, 0), '')
    msg = types['diagnostic_msgs/msg/DiagnosticArray'](header, [
        types['diagnostic_msgs/msg/DiagnosticStatus'](0, name, '', 'imp_ros',
                                                      [types['diagnostic_msgs/msg/KeyValue'](k, v) for k, v in values.items()])
        for name, values in statuses])
    return STORE.serialize_cdr(msg, 'diagnostic_msgs/msg/DiagnosticArray')


def test_diagnostics_history_gives_each_nodes_values_in_order_by_the_name_before_a_colon(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    with RunBagWriter(bag) as writer:
        topic = writer.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
        writer.write(topic, 1, diagnostics_cdr([('controller', {'held': '0'}), ('planner: ticks', {'ticks': '5'})]))
        writer.write(topic, 2, diagnostics_cdr([('controller', {'held': '1', 'latency_count': '3'})]))
    assert diagnostics_history(bag) == {'controller': [{'held': '0'}, {'held': '1', 'latency_count': '3'}],
                                        'planner': [{'ticks': '5'}]}


def test_open_bag_is_readable_up_to_last_checkpoint(tmp_path: Path) -> None:
    """A copy of the folder taken while the writer is open is what a SIGKILL leaves."""
    bag = tmp_path / 'bag'
    with RunBagWriter(bag) as writer:
        shutil.copytree(bag, tmp_path / 'empty')
        joints = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for i in range(100):
            writer.write(joints, i, joint_state_cdr(i, i))
        writer.checkpoint()
        for i in range(100, 150):
            writer.write(joints, i, joint_state_cdr(i, i))
        late = writer.add_topic('/planner_status', 'imp_msgs/msg/PlannerStatus')
        writer.write(late, 150, planner_status_cdr(0, 150))
        shutil.copytree(bag, tmp_path / 'before')
        writer.checkpoint()
        shutil.copytree(bag, tmp_path / 'after')
    assert read_all(tmp_path / 'empty') == []
    before = tmp_path / 'before'
    assert footer_summary_start(before) == 0
    assert [t for _, t, _ in read_all(before)] == list(range(100))
    assert topic_counts(before) == {'/joint_states': 100}
    assert topic_counts(tmp_path / 'after') == {'/joint_states': 150, '/planner_status': 1}


def test_sigkilled_writer_leaves_bag_up_to_last_checkpoint(tmp_path: Path) -> None:
    child, bag, progress = start_child(tmp_path)
    try:
        time.sleep(0.33)
        killed_at = time.time_ns()
        os.kill(child.pid, signal.SIGKILL)
        child.join(5.0)
    finally:
        child.kill()
    assert child.exitcode == -signal.SIGKILL
    messages = read_all(bag)
    joints = [(t, raw) for topic, t, raw in messages if topic == '/joint_states']
    # Exactly the sequence 0..k, each message intact.
    assert [raw for _, raw in joints] == [joint_state_cdr(i, t) for i, (t, _) in enumerate(joints)]
    last_checkpoint = int(progress.read_text().splitlines()[-1].split()[1])
    assert len(joints) - 1 >= last_checkpoint
    lag = (killed_at - joints[-1][0]) * 1e-9
    assert 0.0 <= lag <= CHECKPOINT_PERIOD + 0.05, f'bag ends {lag:.3f} s before the kill'
    status = read_topic(bag, '/planner_status')
    assert len(status) == len(joints) - LATE_TOPIC_AT - 1
    assert status[-1][1].active_target == len(joints) - 1


def test_sigint_writer_closes_a_complete_bag(tmp_path: Path) -> None:
    child, bag, progress = start_child(tmp_path)
    try:
        os.kill(child.pid, signal.SIGINT)
        child.join(5.0)
    finally:
        child.kill()
    assert child.exitcode == 0
    last_line = progress.read_text().splitlines()[-1]
    assert last_line.startswith('closed ')
    assert footer_summary_start(bag) > 0
    counts = topic_counts(bag)
    last = int(last_line.split()[1])
    assert counts == {'/joint_states': last + 1, '/planner_status': last - LATE_TOPIC_AT}


def test_existing_target_is_refused(tmp_path: Path) -> None:
    (tmp_path / 'bag').mkdir()
    with pytest.raises(BagWriteError, match=r'exists already'):
        RunBagWriter(tmp_path / 'bag')


def test_older_timestamp_and_unknown_type_are_refused(tmp_path: Path) -> None:
    with RunBagWriter(tmp_path / 'bag') as writer:
        joints = writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        writer.write(joints, 10, joint_state_cdr(0, 10))
        with pytest.raises(BagWriteError, match=r'older than the newest'):
            writer.write(joints, 9, joint_state_cdr(1, 9))
        with pytest.raises(BagWriteError, match=r'nope_msgs/msg/Foo unknown'):
            writer.add_topic('/foo', 'nope_msgs/msg/Foo')
    assert topic_counts(tmp_path / 'bag') == {'/joint_states': 1}


def test_writer_imports_no_rclpy(tmp_path: Path) -> None:
    code = 'import sys, imp_ros.bag.writer, imp_ros.bag.reader; assert "rclpy" not in sys.modules'
    assert os.system(f'{sys.executable} -c \'{code}\'') == 0


def test_read_topics_gives_each_topic_as_read_topic_does_and_none_for_a_topic_the_bag_lacks() -> None:
    bag = Path(__file__).resolve().parents[1] / 'bags' / 'movable_on_line'
    wanted = ('/planner/intent', '/ground_truth/objects', '/no/such/topic')
    found = read_topics(bag, wanted)
    assert list(found) == list(wanted) and found['/no/such/topic'] == []
    for topic in wanted[:2]:
        alone = read_topic(bag, topic)
        assert alone and [t for t, _ in found[topic]] == [t for t, _ in alone]
        assert repr(found[topic][-1][1]) == repr(alone[-1][1])  # the same message (arrays: no ==)
    assert read_topics(bag, ('/no/such/topic',)) == {'/no/such/topic': []}  # not every topic of the bag
    stamps, positions, _, _ = joint_state_rows(read_topics(bag, ('/joint_states',))['/joint_states'], 'shipped bag')
    assert stamps.shape == (0,) and positions.shape == (0, 0)  # this small bag has no joint states: no rows
