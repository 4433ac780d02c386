"""Read recorded bags back for evaluation and tests (rosbags, no rclpy).

Works on complete bags and on bags of a killed run (see :mod:`imp_ros.bag.writer`).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from imp_ros.bag.typestore import make_typestore


class TopicNotInBagError(KeyError):
    """The bag has no such topic."""


def open_bag(bag: Path) -> AnyReader:
    """An unopened AnyReader on ``bag`` (a rosbag2 folder), with the project's typestore."""
    return AnyReader([Path(bag)], default_typestore=make_typestore())


def read_topic(bag: Path, topic: str) -> list[tuple[int, object]]:
    """Every message of one topic, in time order.

    Args:
        bag: rosbag2 folder.
        topic: Topic name, e.g. ``/joint_states``.

    Returns:
        ``(timestamp [ns], message)`` pairs; the timestamp is the bag's (receive) time.

    Raises:
        TopicNotInBagError: The bag has no such topic.
    """
    with open_bag(bag) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        if not connections:
            topics = sorted({c.topic for c in reader.connections})
            msg = f'Topic {topic} is not in bag {bag}; it has: {", ".join(topics) or "none"}.'
            raise TopicNotInBagError(msg)
        return [
            (timestamp, reader.deserialize(raw, conn.msgtype))
            for conn, timestamp, raw in reader.messages(connections=connections)
        ]


def read_topics(bag: Path, topics: tuple[str, ...]) -> dict[str, list[tuple[int, object]]]:
    """Every message of each of ``topics`` (none for a topic the bag lacks), in time order, from one
    opening of the bag and one pass over it (opening the MCAP bag of a 15 s run costs ~0.5 s).

    Returns:
        topic → ``(timestamp [ns], message)`` pairs, as ``read_topic``.
    """
    found: dict[str, list[tuple[int, object]]] = {topic: [] for topic in topics}
    with open_bag(bag) as reader:
        connections = [c for c in reader.connections if c.topic in found]
        if connections:  # none given to messages() would mean all of them
            for conn, timestamp, raw in reader.messages(connections=connections):
                found[conn.topic].append((timestamp, reader.deserialize(raw, conn.msgtype)))
    return found


def status_values(status: object) -> dict[str, str]:
    """The key/value pairs of one diagnostic_msgs/DiagnosticStatus (from a bag or a live message)."""
    return {kv.key: kv.value for kv in status.values}


def diagnostics_history(bag: Path) -> dict[str, list[dict[str, str]]]:
    """Each node's /diagnostics values in the bag, in order, by node (the status name before any ':')."""
    history: dict[str, list[dict[str, str]]] = {}
    for _, msg in read_topic(bag, "/diagnostics"):
        for status in msg.status:
            history.setdefault(status.name.split(":")[0], []).append(status_values(status))
    return history


def topic_counts(bag: Path) -> dict[str, int]:
    """Number of messages per topic, counted in the data (every topic listed, also at 0)."""
    with open_bag(bag) as reader:
        counts = Counter({c.topic: 0 for c in reader.connections})
        counts.update(conn.topic for conn, _, _ in reader.messages())
        return dict(counts)


def joint_states_arrays(
    bag: Path, topic: str = '/joint_states'
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A ``sensor_msgs/JointState`` topic as arrays, one row per message.

    Args:
        bag: rosbag2 folder.
        topic: JointState topic.

    Returns:
        ``stamps`` (N,) header stamps [s]; ``positions`` (N, n) [rad or m]; ``velocities``
        (N, n) [rad/s or m/s]; ``efforts`` (N, n) [N·m or N]. A field a message leaves empty
        is NaN in its row.

    Raises:
        TopicNotInBagError: The bag has no such topic.
        ValueError: The joint names change between messages (row ``i`` in the message).
    """
    return joint_state_rows(read_topic(bag, topic), f'{bag} {topic}')


def joint_state_rows(messages: list[tuple[int, object]], source: str
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``joint_states_arrays`` of JointState messages already read (``source`` names them in errors)."""
    names = list(messages[0][1].name) if messages else []
    n = len(names)
    stamps = np.empty(len(messages))
    fields = np.full((3, len(messages), n), np.nan)
    for i, (_, msg) in enumerate(messages):
        if list(msg.name) != names:
            msg_text = f'{source}: message {i} has joints {list(msg.name)}, not {names}.'
            raise ValueError(msg_text)
        stamps[i] = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        for k, values in enumerate((msg.position, msg.velocity, msg.effort)):
            if len(values):
                fields[k, i] = values
    return stamps, fields[0], fields[1], fields[2]
