"""Replay of a recorded bag: which messages, on which QoS, due when (rosbags only, no rclpy).

The node :mod:`imp_ros.nodes.replay` publishes what :meth:`ReplayPlan.events` yields, each at
its wall-clock offset from the start of the replay. The pacing is a map from bag time to wall
time; with ``t_0`` the first bag time replayed and ``r`` the rate factor:

    w(t) = (t - t_0) / r        [s]; r = 2 plays twice as fast
    t(w) = t_0 + r w            (the bag time that a generated /clock shows at wall offset w)

``t_0`` is the bag's first timestamp plus ``start``; the replay ends at the bag time
``t_0 + duration`` or at the bag's last timestamp, whichever is first (both inclusive).

/clock: when the bag has a ``/clock`` topic and it is selected, the recorded one is replayed like
any other topic and none is generated (the recorder runs on sim time, so its bag times are the
recorded clock's times). Otherwise a ``/clock`` is generated from ``t(w)`` every
``1 / clock_rate`` wall seconds, from ``t_0`` to the end time; ``clock_rate`` 0 generates none.

QoS: each topic is published with the QoS its recorded publishers offered (``offered_qos_profiles``
in ``metadata.yaml``, see :func:`imp_ros.bag.writer.offered_qos`): best effort if any of them
was, transient local if all of them were. The history depth is not recorded (0): the replay
keeps :data:`VOLATILE_DEPTH` messages, or :data:`LATCHED_DEPTH` on a transient local topic, so
that a late subscriber gets the newest value as from a latched publisher.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import ConnectionExtRosbag2, Qos, QosDurability, QosReliability

from imp_ros.bag.reader import open_bag

CLOCK_TOPIC = '/clock'
VOLATILE_DEPTH = 100  # messages kept per publisher when the recorded depth is unknown
LATCHED_DEPTH = 1  # the same on a transient local topic: a late subscriber gets the newest one


class ReplayError(ValueError):
    """The replay cannot be done as asked; the message says why."""


class BagOpenError(ReplayError):
    """The bag is missing, not a rosbag2 folder, unreadable, or holds no message."""


class UnknownTopicError(ReplayError):
    """A topic asked for (``topics`` or ``exclude``) is not in the bag."""


class ReplayOptionError(ReplayError):
    """``rate``, ``start``, ``duration`` or ``clock_rate`` is out of range, or nothing is selected."""


@dataclass(frozen=True)
class ReplayQos:
    """The QoS a topic is replayed with."""

    reliable: bool  # else best effort
    transient_local: bool  # else volatile
    depth: int  # history: keep last ``depth`` messages


@dataclass(frozen=True)
class TopicInfo:
    """A topic of the bag."""

    name: str  # e.g. /joint_states
    msgtype: str  # e.g. sensor_msgs/msg/JointState
    count: int  # messages in the bag
    qos: ReplayQos


@dataclass(frozen=True)
class BagInfo:
    """What a replay needs to know of a bag before reading its messages."""

    path: Path
    start: int  # first timestamp [ns]
    end: int  # last timestamp [ns], inclusive
    topics: dict[str, TopicInfo]  # by name


def replay_qos(profiles: Sequence[Qos]) -> ReplayQos:
    """The replay QoS of a topic from its recorded publishers' offered profiles.

    Best effort if any profile is, transient local if every profile is (and there is at least
    one); reliable and volatile with no profile. Depth: :data:`LATCHED_DEPTH` if transient local,
    else :data:`VOLATILE_DEPTH` (the recorded depth is 0, unknown; a known one is used).
    """
    reliable = not any(p.reliability == QosReliability.BEST_EFFORT for p in profiles)
    transient_local = bool(profiles) and all(
        p.durability == QosDurability.TRANSIENT_LOCAL for p in profiles
    )
    recorded_depth = max((p.depth for p in profiles), default=0)
    default_depth = LATCHED_DEPTH if transient_local else VOLATILE_DEPTH
    return ReplayQos(reliable, transient_local, recorded_depth if recorded_depth > 0 else default_depth)


def open_replay_bag(path: Path | str) -> AnyReader:
    """An opened AnyReader on the rosbag2 folder ``path`` (close it when done).

    Raises:
        BagOpenError: The folder is missing or is not a readable bag.
    """
    try:
        reader = open_bag(Path(path))
        reader.open()
    except (OSError, AnyReaderError) as err:
        msg = f'Cannot open bag {path}: {err}'
        raise BagOpenError(msg) from err
    return reader


def bag_info(reader: AnyReader) -> BagInfo:
    """Time span and topics (type, count, replay QoS) of an open bag.

    Raises:
        BagOpenError: The bag holds no message.
    """
    path = Path(reader.paths[0])
    if not reader.message_count:
        msg = f'Bag {path} holds no message: nothing to replay.'
        raise BagOpenError(msg)
    profiles: dict[str, list[Qos]] = {}
    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    for conn in reader.connections:
        ext = conn.ext
        offered = ext.offered_qos_profiles if isinstance(ext, ConnectionExtRosbag2) else []
        profiles.setdefault(conn.topic, []).extend(offered)
        counts[conn.topic] = counts.get(conn.topic, 0) + conn.msgcount
        types.setdefault(conn.topic, conn.msgtype)
    topics = {
        name: TopicInfo(name, types[name], counts[name], replay_qos(profiles[name])) for name in sorted(types)
    }
    return BagInfo(path, reader.start_time, reader.end_time - 1, topics)


def normalized(topic: str) -> str:
    """``topic`` with a leading slash (``joint_states`` → ``/joint_states``)."""
    return topic if topic.startswith('/') else f'/{topic}'


def select_topics(
    available: Iterable[str], topics: Sequence[str] | None = None, exclude: Sequence[str] = ()
) -> list[str]:
    """The topics to replay, sorted: ``topics`` (all if None) minus ``exclude``.

    Names without a leading slash get one.

    Raises:
        UnknownTopicError: A name in ``topics`` or ``exclude`` is not in ``available``; the
            message lists the bag's topics.
        ReplayOptionError: Nothing is left to replay.
    """
    known = sorted(available)
    wanted = [normalized(t) for t in topics] if topics is not None else known
    unwanted = {normalized(t) for t in exclude}
    unknown = sorted({*wanted, *unwanted} - set(known))
    if unknown:
        msg = f'Not in the bag: {", ".join(unknown)}. The bag has: {", ".join(known) or "no topic"}.'
        raise UnknownTopicError(msg)
    selected = sorted(set(wanted) - unwanted)
    if not selected:
        msg = 'No topic left to replay after the selection.'
        raise ReplayOptionError(msg)
    return selected


def finite_at_least(name: str, value: float, low: float, *, strict: bool) -> float:
    """``value`` if finite and ``> low`` (strict) or ``>= low``.

    Raises:
        ReplayOptionError: Otherwise, naming ``name``.
    """
    if not math.isfinite(value) or value < low or (strict and value == low):
        relation = '>' if strict else '>='
        msg = f'{name} must be finite and {relation} {low}, not {value}.'
        raise ReplayOptionError(msg)
    return value


@dataclass(frozen=True)
class Timeline:
    """The map between bag time and the replay's wall time (see the module docstring)."""

    begin: int  # t_0, first bag time replayed [ns]
    end: int  # last bag time replayed, inclusive [ns]
    rate: float  # r, bag seconds per wall second

    def wall_offset(self, stamp: int) -> float:
        """w(t) = (t - t_0) / r: when the bag time ``stamp`` [ns] is due [s from the replay start]."""
        return (stamp - self.begin) * 1e-9 / self.rate

    def bag_time(self, wall_offset: float) -> int:
        """t(w) = t_0 + r w [ns] at ``wall_offset`` [s], clamped to the replayed span."""
        return min(self.end, max(self.begin, self.begin + round(wall_offset * self.rate * 1e9)))

    @property
    def wall_duration(self) -> float:
        """Wall time [s] from the first to the last replayed bag time."""
        return self.wall_offset(self.end)

    def contains(self, stamp: int) -> bool:
        """Whether the bag time ``stamp`` [ns] is replayed."""
        return self.begin <= stamp <= self.end


def make_timeline(
    bag_start: int, bag_end: int, rate: float, start: float = 0.0, duration: float | None = None
) -> Timeline:
    """The timeline of a replay of ``[bag_start, bag_end]`` [ns].

    Args:
        bag_start: First timestamp of the bag [ns].
        bag_end: Last timestamp of the bag [ns].
        rate: Speed factor, finite and > 0.
        start: Offset of the first replayed time from ``bag_start`` [s], finite and >= 0.
        duration: Bag time to replay from there [s], finite and > 0; None: to the end.

    Raises:
        ReplayOptionError: An argument is out of range, or ``start`` is past the bag's end.
    """
    finite_at_least('rate', rate, 0.0, strict=True)
    finite_at_least('start', start, 0.0, strict=False)
    begin = bag_start + round(start * 1e9)
    if begin > bag_end:
        msg = f'start {start} s is past the end of the bag ({(bag_end - bag_start) * 1e-9:.3f} s long).'
        raise ReplayOptionError(msg)
    end = bag_end
    if duration is not None:
        finite_at_least('duration', duration, 0.0, strict=True)
        end = min(bag_end, begin + round(duration * 1e9))
    return Timeline(begin, end, rate)


@dataclass(frozen=True)
class Due:
    """One thing to publish: a recorded message, or a generated clock tick (``topic`` None)."""

    wall: float  # when, from the start of the replay [s]
    stamp: int  # bag time [ns]; of a clock tick: the time it shows
    topic: str | None
    data: bytes | None  # recorded CDR; None for a clock tick


@dataclass(frozen=True)
class ReplayPlan:
    """What to replay: the selected topics, the timeline, and the generated clock's period."""

    topics: list[TopicInfo]
    timeline: Timeline
    clock_period: float | None  # wall seconds between generated /clock ticks; None: none generated

    @property
    def names(self) -> set[str]:
        """Names of the selected topics."""
        return {t.name for t in self.topics}

    def events(self, messages: Iterable[tuple[str, int, bytes]]) -> Iterator[Due]:
        """Everything to publish, in order of wall time.

        Args:
            messages: ``(topic, timestamp [ns], CDR)`` in non-decreasing timestamp order, e.g.
                from :func:`read_messages`; those not selected or outside the timeline are skipped.

        Yields:
            The recorded messages at ``w(t)`` and, with a generated clock, ticks at
            ``k * clock_period`` showing ``t(w)``, and a last one at the end time. A tick due at
            the same time as a message comes first.
        """
        timeline = self.timeline
        names = self.names
        ticks = self.clock_ticks()
        tick = next(ticks, None)
        for topic, stamp, data in messages:
            if topic not in names or not timeline.contains(stamp):
                continue
            wall = timeline.wall_offset(stamp)
            while tick is not None and tick.wall <= wall:
                yield tick
                tick = next(ticks, None)
            yield Due(wall, stamp, topic, bytes(data))
        while tick is not None:
            yield tick
            tick = next(ticks, None)

    def clock_ticks(self) -> Iterator[Due]:
        """The generated clock ticks (none if :attr:`clock_period` is None)."""
        if self.clock_period is None:
            return
        timeline = self.timeline
        end = timeline.wall_duration
        k = 0
        while k * self.clock_period < end:
            wall = k * self.clock_period
            yield Due(wall, timeline.bag_time(wall), None, None)
            k += 1
        yield Due(end, timeline.end, None, None)


def plan_replay(
    info: BagInfo,
    *,
    topics: Sequence[str] | None = None,
    exclude: Sequence[str] = (),
    rate: float = 1.0,
    start: float = 0.0,
    duration: float | None = None,
    clock_rate: float = 100.0,
) -> ReplayPlan:
    """The plan of a replay of the bag ``info``.

    Args:
        info: The bag, from :func:`bag_info`.
        topics: Only these topics; None: all.
        exclude: Not these topics.
        rate: Speed factor (2.0 = twice as fast), finite and > 0.
        start: Start this far after the bag's first timestamp [s], >= 0.
        duration: Replay this much bag time [s], > 0; None: to the end.
        clock_rate: Generated /clock ticks per wall second [Hz], >= 0; 0: no /clock generated.
            Not used when the bag's own /clock is selected (it is replayed instead).

    Raises:
        UnknownTopicError: A topic named is not in the bag.
        ReplayOptionError: An option is out of range or nothing is selected.
    """
    names = select_topics(info.topics, topics, exclude)
    timeline = make_timeline(info.start, info.end, rate, start, duration)
    finite_at_least('clock_rate', clock_rate, 0.0, strict=False)
    generate = CLOCK_TOPIC not in names and clock_rate > 0
    return ReplayPlan([info.topics[n] for n in names], timeline, 1.0 / clock_rate if generate else None)


def read_messages(reader: AnyReader, plan: ReplayPlan) -> Iterator[tuple[str, int, bytes]]:
    """``(topic, timestamp [ns], CDR)`` of the plan's topics within its timeline, in time order."""
    names = plan.names
    connections = [c for c in reader.connections if c.topic in names]
    timeline = plan.timeline
    for conn, stamp, data in reader.messages(connections, start=timeline.begin, stop=timeline.end + 1):
        yield conn.topic, stamp, data
