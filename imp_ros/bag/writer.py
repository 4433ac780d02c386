"""A crash-safe rosbag2 (MCAP, version 9) writer built on rosbags.

A run that is killed (SIGINT, SIGTERM, SIGKILL) leaves a bag that ``rosbags`` can open,
missing at most what was written since the last :meth:`RunBagWriter.checkpoint`.

How: the MCAP file on disk always ends with a valid footer.

* :class:`StagedFile` is the file object the rosbags MCAP storage writes to. It keeps the
  bytes written since the last commit in memory; ``tell()`` counts them as if written.
* :meth:`CheckpointMcapWriter.checkpoint` closes the pending chunk (schemas, channels and
  messages) and commits: the staged bytes plus an empty-summary footer
  (``summary_start = 0``, rosbags then scans the data section) go to disk in ONE
  ``os.pwrite`` at the offset where the previous checkpoint's footer began. The next commit
  overwrites that footer.
* ``metadata.yaml`` (topics and counts, which rosbags reads first) is rewritten atomically
  (temporary file, ``os.replace``) after each commit.
* :meth:`RunBagWriter.close` is rosbags' own close: last chunk, summary, indexes, footer,
  ``metadata.yaml``. The result is a regular complete bag.

Limits:

* An unindexed (checkpoint-only) MCAP is read by a scan that requires non-decreasing
  timestamps, so :meth:`RunBagWriter.write` refuses a timestamp older than the newest one.
* One ``pwrite`` is not torn by SIGINT/SIGTERM (Python handles them between bytecodes).
  Linux may cut a multi-page write short on SIGKILL (it checks for a fatal signal between
  pages), which would leave no footer at the end; the window is the duration of that one
  write, measured 0.06-0.16 ms for the ~350 kB of one second at 2,000 messages/s.
* Nothing is fsynced: the bag survives the death of the process, not a power loss.

No rclpy import.
"""

from __future__ import annotations

import os
import struct
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
import yaml
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys.base import TypesysError

from imp_ros.bag.typestore import make_typestore

if TYPE_CHECKING:
    from types import TracebackType
    from typing import Self

MCAP_MAGIC = b'\x89MCAP0\r\n'
"""MCAP start and end magic."""

CHECKPOINT_FOOTER = b'\x02' + struct.pack('<QQQI', 20, 0, 0, 0) + MCAP_MAGIC
"""Footer record (opcode 0x02, length 20) without summary: summary_start = 0,
summary_offset_start = 0, summary_crc = 0, then the end magic. 37 bytes."""

BAG_VERSION: Literal[9] = 9
"""rosbag2 metadata version written."""


class BagWriteError(WriterError):
    """The bag cannot be written as asked (target exists, not open, bad input)."""


class StagedFile:
    """Write-only file whose content on disk changes only in :meth:`commit`.

    Bytes passed to :meth:`write` are kept in memory. :meth:`commit` writes them plus a
    trailer with one ``os.pwrite`` at :attr:`committed`, the offset where the previous
    trailer began; the trailer itself is not counted as committed, so the next commit
    overwrites it. All trailers have the same length, so the file never shrinks and after a
    commit it ends with the new trailer. (rosbags' final summary and footer are longer than
    the checkpoint footer they replace, so the file needs no truncation on close either.)
    """

    def __init__(self, fd: int, committed: int) -> None:
        """Take ownership of an open file descriptor.

        Args:
            fd: File descriptor open for writing; closed by :meth:`close` and
                :meth:`discard`.
            committed: Bytes already in the file that stay there [bytes].
        """
        self.fd = fd
        self.committed = committed
        self.staged = bytearray()
        self.trailer = b''

    def write(self, data: bytes | bytearray | memoryview) -> int:
        """Stage data, return its length [bytes]."""
        self.staged += data
        return len(data)

    def tell(self) -> int:
        """Logical end of file: committed plus staged bytes [bytes]."""
        return self.committed + len(self.staged)

    def commit(self, trailer: bytes) -> None:
        """Write the staged bytes and then ``trailer`` to disk in one write.

        Args:
            trailer: Bytes that end the file until the next commit overwrites them.

        Raises:
            OSError: The write failed (e.g. disk full).
        """
        if not self.staged and trailer == self.trailer:
            return
        self.pwrite_all(self.staged + trailer)
        self.committed += len(self.staged)
        self.staged.clear()
        self.trailer = trailer

    def pwrite_all(self, data: bytes | bytearray) -> None:
        """Write ``data`` at :attr:`committed`; loops only if the kernel writes it short."""
        view = memoryview(data)
        offset = self.committed
        while view:
            written = os.pwrite(self.fd, view, offset)
            view = view[written:]
            offset += written

    def close(self) -> None:
        """Write the staged bytes as the file's final end and close the fd."""
        self.pwrite_all(self.staged)
        self.committed += len(self.staged)
        self.staged.clear()
        os.close(self.fd)

    def discard(self) -> None:
        """Close the fd without writing: the file stays as the last commit left it."""
        self.staged.clear()
        os.close(self.fd)


class CheckpointMcapWriter(McapWriter):
    """rosbags' MCAP storage writer, writing through a :class:`StagedFile`."""

    bio: StagedFile  # type: ignore[assignment]

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        """Create ``<path>/<path.name>.mcap`` with its header, as rosbags does.

        Args:
            path: Bag folder.
            compression: ``CompressionMode.STORAGE`` for zstd chunks, else none.
        """
        super().__init__(path, compression)
        header = self.bio
        header.flush()
        staged = StagedFile(os.dup(header.fileno()), header.tell())
        header.close()
        self.bio = staged

    def checkpoint(self) -> None:
        """Close the pending chunk if it holds anything and commit with an empty footer."""
        if self.chunk.bio.tell():
            self.close_chunk()
        self.bio.commit(CHECKPOINT_FOOTER)

    def abort(self) -> None:
        """Close without writing: the file stays at the last checkpoint."""
        self.bio.discard()


class RunBagWriter(Writer):
    """rosbag2 writer (MCAP, version 9) that survives the death of its process.

    Call :meth:`checkpoint` about every second and after adding topics: what was written
    before the last checkpoint is readable whatever happens next. Use as a context
    manager or call :meth:`open` and :meth:`close`.

    Beyond rosbags' ``Writer`` state (``connections``, ``counts``, ``min_timestamp``,
    ``max_timestamp``): ``checkpoint_count`` checkpoints done, ``checkpoint_time`` duration
    of the last one [s].
    """

    STORAGE_PLUGINS = {StoragePlugin.MCAP: CheckpointMcapWriter}
    storage: CheckpointMcapWriter | None  # type: ignore[assignment]

    def __init__(self, path: Path | str, *, compress: bool = False) -> None:
        """Prepare a new bag folder (created by :meth:`open`).

        Args:
            path: Bag folder to create; must not exist.
            compress: zstd-compress each chunk.

        Raises:
            BagWriteError: ``path`` exists already.
        """
        path = Path(path)
        if path.exists():
            msg = f'Bag folder {path} exists already; refusing to overwrite it.'
            raise BagWriteError(msg)
        super().__init__(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        if compress:
            self.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self.checkpoint_count = 0
        self.checkpoint_time = 0.0

    def set_compression(self, mode: CompressionMode, fmt: CompressionFormat) -> None:
        """Only chunk compression (``CompressionMode.STORAGE``) survives a checkpoint.

        Raises:
            BagWriteError: Another mode than ``NONE`` or ``STORAGE``, or the bag is open.
        """
        if mode not in {CompressionMode.NONE, CompressionMode.STORAGE}:
            msg = f'Bag {self.path}: compression mode {mode.name} is not supported, only STORAGE.'
            raise BagWriteError(msg)
        super().set_compression(mode, fmt)

    def open(self) -> None:
        """Create the bag folder and an empty, readable bag.

        Raises:
            BagWriteError: The folder exists or cannot be created.
        """
        try:
            super().open()
        except (WriterError, OSError) as err:
            msg = f'Cannot create bag folder {self.path}: {err}'
            raise BagWriteError(msg) from err
        self.checkpoint()

    def add_topic(
        self,
        topic: str,
        msgtype: str,
        *,
        reliable: bool = True,
        transient_local: bool = False,
    ) -> Connection:
        """Add a topic; its definition and hash come from :func:`make_typestore`.

        The topic is readable after a crash once :meth:`checkpoint` has run.

        Args:
            topic: Topic name, e.g. ``/joint_states``.
            msgtype: Message type, e.g. ``sensor_msgs/msg/JointState``.
            reliable: The publishers offer reliable (else best effort) delivery.
            transient_local: The publishers offer transient local (else volatile) durability.

        Returns:
            The connection to pass to :meth:`write`.

        Raises:
            BagWriteError: Bag not open, topic added twice, or type unknown to the typestore.
        """
        if self.storage is None:
            msg = f'Cannot add topic {topic}: bag {self.path} is not open.'
            raise BagWriteError(msg)
        try:
            return self.add_connection(
                topic,
                msgtype,
                typestore=make_typestore(),
                offered_qos_profiles=[offered_qos(reliable=reliable, transient_local=transient_local)],
            )
        except TypesysError as err:
            msg = f'Cannot add topic {topic} to {self.path}: type {msgtype} unknown ({err}).'
            raise BagWriteError(msg) from err
        except WriterError as err:
            msg = f'Cannot add topic {topic} to {self.path}: {err}'
            raise BagWriteError(msg) from err

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """Append one serialized message.

        Args:
            connection: A connection returned by :meth:`add_topic`.
            timestamp: Receive time [ns]; not older than any timestamp written before.
            data: CDR-serialized message.

        Raises:
            BagWriteError: Timestamp older than the newest written one.
            WriterError: Bag not open or unknown connection (raised by rosbags).
        """
        if timestamp < self.max_timestamp:
            msg = (
                f'Timestamp {timestamp} ns on {connection.topic} is older than the newest '
                f'one written to {self.path} ({self.max_timestamp} ns).'
            )
            raise BagWriteError(msg)
        super().write(connection, timestamp, data)

    def checkpoint(self) -> None:
        """Make everything written so far readable from disk (MCAP, then metadata.yaml).

        Raises:
            BagWriteError: Bag not open.
        """
        if self.storage is None:
            msg = f'Cannot checkpoint bag {self.path}: it is not open.'
            raise BagWriteError(msg)
        start = time.perf_counter()
        self.storage.checkpoint()
        write_metadata(self.metapath, metadata_dict(self))
        self.checkpoint_count += 1
        self.checkpoint_time = time.perf_counter() - start

    def close(self) -> None:
        """Finish a complete bag (summary, indexes, metadata.yaml), as rosbags does.

        Raises:
            BagWriteError: Bag not open.
        """
        if self.storage is None:
            msg = f'Cannot close bag {self.path}: it is not open.'
            raise BagWriteError(msg)
        super().close()

    def __enter__(self) -> Self:
        """Open the bag."""
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc_val: BaseException | None,
        exc_tb: TracebackType | None,
    ) -> Literal[False]:
        """Close the bag, also on an exception (keeps what was written); never suppresses."""
        if self.storage is not None:
            self.close()
        return False


def offered_qos(*, reliable: bool, transient_local: bool) -> Qos:
    """The QoS profile recorded for a topic's publishers.

    History and depth are not known from discovery: recorded as unknown and 0, as rosbag2
    does. Deadline, lifespan and lease duration 0 mean the ROS defaults (infinite).
    """
    zero = QosTime(0, 0)
    return Qos(
        history=QosHistory.UNKNOWN,
        depth=0,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=zero,
        lifespan=zero,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=zero,
        avoid_ros_namespace_conventions=False,
    )


def metadata_dict(writer: Writer) -> dict[str, object]:
    """The ``metadata.yaml`` content (rosbag2 version 9) for the writer's current state.

    Args:
        writer: An open rosbags writer without file or per-message compression; reads its
            connections, counts, first and last timestamps [ns] and storage file name.
    """
    assert writer.storage is not None
    count = sum(writer.counts.values())
    start = writer.min_timestamp
    duration = max(0, writer.max_timestamp - writer.min_timestamp)
    file_name = writer.storage.path.name
    topics = [
        {
            'topic_metadata': {
                'name': conn.topic,
                'type': conn.msgtype,
                'serialization_format': conn.ext.serialization_format,
                'offered_qos_profiles': dump_qos_v9(conn.ext.offered_qos_profiles),
                'type_description_hash': conn.digest,
            },
            'message_count': writer.counts[conn.id],
        }
        for conn in writer.connections
        if isinstance(conn.ext, ConnectionExtRosbag2)
    ]
    return {
        'rosbag2_bagfile_information': {
            'version': writer.version,
            'storage_identifier': writer.storage_plugin.name.lower(),
            'relative_file_paths': [file_name],
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': topics,
            'compression_format': '',
            'compression_mode': '',
            'files': [
                {
                    'path': file_name,
                    'starting_time': {'nanoseconds_since_epoch': start},
                    'duration': {'nanoseconds': duration},
                    'message_count': count,
                },
            ],
            'custom_data': writer.custom_data or None,
            'ros_distro': 'rosbags',
        },
    }


def write_metadata(path: Path, metadata: dict[str, object]) -> None:
    """Replace the file at ``path`` with ``metadata`` as YAML, atomically (tmp, rename).

    PyYAML's libyaml dumper: about 2 ms for 15 topics, against 20 ms with ruamel.yaml.
    """
    dumper = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)
    text = yaml.dump(metadata, Dumper=dumper, default_flow_style=False, width=1000)
    tmp = path.with_suffix('.yaml.tmp')
    tmp.write_text(text, 'utf8')
    os.replace(tmp, path)


BENCHMARK_TOPICS = (
    ('/joint_states', 'sensor_msgs/msg/JointState'),
    ('/clock', 'rosgraph_msgs/msg/Clock'),
    ('/command', 'std_msgs/msg/Float64MultiArray'),
)
"""Topics of :func:`benchmark_write`, written round robin."""


def benchmark_messages(n: int) -> list[bytes]:
    """``n`` CDR messages for :data:`BENCHMARK_TOPICS` round robin: a 6-joint arm moving on
    sine curves sampled at 500 Hz, its clock and a joint command (realistic to compress)."""
    store = make_typestore()
    types = store.types
    names = [f'ur5_joint_{j}' for j in range(6)]
    out: list[bytes] = []
    for i in range(n):
        t = (i // 3) * 0.002
        stamp = types['builtin_interfaces/msg/Time'](int(t), int((t % 1.0) * 1e9))
        q = np.sin(t + np.arange(6))
        topic_index = i % 3
        if topic_index == 0:
            msg = types['sensor_msgs/msg/JointState'](
                types['std_msgs/msg/Header'](stamp, 'base_link'), names, q, np.cos(q), 10 * q
            )
        elif topic_index == 1:
            msg = types['rosgraph_msgs/msg/Clock'](stamp)
        else:
            layout = types['std_msgs/msg/MultiArrayLayout']([], 0)
            msg = types['std_msgs/msg/Float64MultiArray'](layout, q + 0.001)
        out.append(store.serialize_cdr(msg, BENCHMARK_TOPICS[topic_index][1]))
    return out


def benchmark_write(n: int = 20_000) -> dict[str, float]:
    """Time :meth:`RunBagWriter.write` and :meth:`RunBagWriter.checkpoint`; print the numbers.

    Writes :func:`benchmark_messages` with a checkpoint every 2,000 messages (1 s at the
    expected 2 kHz), once without and once with zstd chunk compression.

    Args:
        n: Number of messages.

    Returns:
        Per mode (``raw``, ``zstd``): ``write_us_<mode>`` mean cost of one write [µs],
        ``checkpoint_ms_<mode>`` mean cost of one checkpoint [ms], ``bytes_per_msg_<mode>``
        file size divided by ``n`` [bytes].
    """
    messages = benchmark_messages(n)
    results: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for mode in ('raw', 'zstd'):
            bag = RunBagWriter(Path(tmp) / mode, compress=mode == 'zstd')
            write_s = checkpoint_s = 0.0
            with bag:
                conns = [bag.add_topic(topic, msgtype) for topic, msgtype in BENCHMARK_TOPICS]
                bag.checkpoint()
                for block in range(0, n, 2000):
                    start = time.perf_counter()
                    for i in range(block, min(n, block + 2000)):
                        bag.write(conns[i % 3], 1_000_000 * i, messages[i])
                    write_s += time.perf_counter() - start
                    bag.checkpoint()
                    checkpoint_s += bag.checkpoint_time
                checkpoints = bag.checkpoint_count - 2
            size = (bag.path / f'{bag.path.name}.mcap').stat().st_size
            results[f'write_us_{mode}'] = 1e6 * write_s / n
            results[f'checkpoint_ms_{mode}'] = 1e3 * checkpoint_s / checkpoints
            results[f'bytes_per_msg_{mode}'] = size / n
            print(
                f'{mode}: write {1e6 * write_s / n:.2f} us/msg, '
                f'checkpoint {1e3 * checkpoint_s / checkpoints:.2f} ms, {size / n:.0f} B/msg'
            )
    return results


if __name__ == '__main__':
    benchmark_write()
