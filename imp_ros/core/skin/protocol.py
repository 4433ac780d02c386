"""TacSuit wire protocol, version 1: one skin frame as bytes and back (spec: docs/tacsuit_protocol.md).

A frame is little-endian: an 18-byte header (start bytes A5 5A, version, flags, sequence, device
timestamp [µs], taxel count N), three struct-of-arrays blocks (N × uint16 raw proximity, N × uint16
raw force, N × uint8 status) and a CRC-32 (zlib / ISO-HDLC) over every byte before it, so a frame
is ``frame_size(N) = 22 + 5 N`` bytes. The decoder never trusts the count: the frame length is
computed from it only after it is checked against ``MAX_TAXELS``, and then against the bytes at hand.

Raw counts come from a 12-bit ADC: 0..RAW_MAX are readings, ``PROXIMITY_NONE`` (proximity only)
says nothing is within range, any other value is impossible and makes its taxel invalid. A taxel
whose status has ``STATUS_FAULT`` set is invalid too; a frame with invalid taxels is kept.

Every bad input is dropped and counted in ``DecoderCounters`` (one counter per kind, first failing
check wins, in the order of the spec's receiver-rules table); the decoder never raises on bytes.
"""

from __future__ import annotations

import math
import numbers
import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

PROTOCOL_VERSION = 1
START = b"\xa5\x5a"
HEADER_SIZE = 18  # bytes: start (2), version, flags, sequence (4), device time (8), taxel count (2)
CRC_SIZE = 4  # bytes
MAX_TAXELS = 1024
RAW_MAX = 4095  # largest valid raw count (12-bit ADC)
PROXIMITY_NONE = 0xFFFF  # raw proximity code: nothing within range
SEQUENCE_MODULO = 2**32
DEVICE_TICKS_PER_SECOND = 1_000_000  # device timestamp counts µs
STATUS_FAULT = 0x01  # the controller reports a sensor fault: the taxel is invalid
STATUS_PROXIMITY_SATURATED = 0x02  # proximity reading at the end of its range (still valid)
STATUS_FORCE_SATURATED = 0x04  # force reading at the end of its range (still valid)
STATUS_DEFINED = STATUS_FAULT | STATUS_PROXIMITY_SATURATED | STATUS_FORCE_SATURATED

_HEADER_AFTER_START = struct.Struct("<BBIQH")  # version, flags, sequence, device time [µs], count
_VERSION_AT, _COUNT_AT = 2, 16  # byte offsets in the header
_CRC = struct.Struct("<I")


class ProtocolError(ValueError):
    """A frame that cannot be built or encoded; the message names the field and the offending value."""


def frame_size(taxels: int) -> int:
    """Bytes of a frame with ``taxels`` taxels: header, 5 bytes per taxel, CRC."""
    return HEADER_SIZE + 5 * taxels + CRC_SIZE


MAX_FRAME_SIZE = frame_size(MAX_TAXELS)


def raw_in_range(raw_proximity: np.ndarray, raw_force: np.ndarray) -> np.ndarray:
    """Per taxel: both raw counts possible (proximity ≤ RAW_MAX or PROXIMITY_NONE, force ≤ RAW_MAX)."""
    return ((raw_proximity <= RAW_MAX) | (raw_proximity == PROXIMITY_NONE)) & (raw_force <= RAW_MAX)


def _refuse_any(name: str, values: np.ndarray, bad: np.ndarray, rule: str) -> None:
    """Raise ProtocolError naming the first entry of ``values`` where ``bad`` holds."""
    if bad.any():
        index = int(np.flatnonzero(bad)[0])
        raise ProtocolError(f"{name}[{index}] = {values[index]}: {rule}")


_ARRAYS = ("raw_proximity", "raw_force", "status")


@dataclass(eq=False)
class SkinFrame:
    """One skin frame: sequence number, device time [s], per-taxel raw counts and status bits.

    The arrays are made numpy arrays of non-negative integers of one length N (else ProtocolError);
    ``valid`` (N,) bool is computed at construction: raw counts possible and no fault bit.
    """

    sequence: int
    device_time: float  # s, device clock
    raw_proximity: np.ndarray  # (N,) uint16 counts
    raw_force: np.ndarray  # (N,) uint16 counts
    status: np.ndarray  # (N,) uint8 STATUS_* bits
    valid: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        arrays = [np.asarray(getattr(self, name)) for name in _ARRAYS]
        names = ", ".join(_ARRAYS)
        if any(a.dtype.kind not in "ui" for a in arrays):
            raise ProtocolError(f"SkinFrame: {names} must hold integers, got {[str(a.dtype) for a in arrays]}")
        if arrays[0].ndim != 1 or arrays[0].shape != arrays[1].shape or arrays[0].shape != arrays[2].shape:
            raise ProtocolError(f"SkinFrame: {names} must be 1-D of one length, got {[a.shape for a in arrays]}")
        for name, values in zip(_ARRAYS, arrays):
            if values.dtype.kind == "i":
                _refuse_any(name, values, values < 0, "counts and status bits are never negative")
        self.raw_proximity, self.raw_force, self.status = arrays
        self.valid = raw_in_range(self.raw_proximity, self.raw_force) & ((self.status & STATUS_FAULT) == 0)

    @property
    def count(self) -> int:
        """Number of taxels N."""
        return len(self.status)


def encode_frame(frame: SkinFrame) -> bytes:
    """The frame's bytes on the wire; raise ProtocolError for any value the format cannot carry."""
    sequence = frame.sequence
    if isinstance(sequence, bool) or not isinstance(sequence, numbers.Integral) or not 0 <= sequence < SEQUENCE_MODULO:
        raise ProtocolError(f"sequence: expected an integer in 0..{SEQUENCE_MODULO - 1}, got {sequence!r}")
    time = frame.device_time
    real = isinstance(time, numbers.Real) and not isinstance(time, bool) and math.isfinite(time)
    ticks = round(float(time) * DEVICE_TICKS_PER_SECOND) if real else -1
    if not 0 <= ticks < 2**64:
        raise ProtocolError(f"device_time: expected a finite time in [0, 2**64 µs) [s], got {frame.device_time!r}")
    if frame.count > MAX_TAXELS:
        raise ProtocolError(f"taxel count {frame.count} exceeds MAX_TAXELS {MAX_TAXELS}")
    proximity, force, status = frame.raw_proximity, frame.raw_force, frame.status
    _refuse_any("raw_proximity", proximity, (proximity > RAW_MAX) & (proximity != PROXIMITY_NONE),
                f"expected 0..{RAW_MAX} or PROXIMITY_NONE {PROXIMITY_NONE:#x}")
    _refuse_any("raw_force", force, force > RAW_MAX, f"expected 0..{RAW_MAX}")
    _refuse_any("status", status, (status | STATUS_DEFINED) != STATUS_DEFINED,
                f"only the bits {STATUS_DEFINED:#04x} are defined")
    body = b"".join((
        START,
        _HEADER_AFTER_START.pack(PROTOCOL_VERSION, 0, int(sequence), ticks, frame.count),
        proximity.astype("<u2").tobytes(),
        force.astype("<u2").tobytes(),
        status.astype("u1").tobytes(),
    ))
    return body + _CRC.pack(zlib.crc32(body))


REJECT_KINDS = ("bad_start", "truncated", "bad_version", "too_many_taxels", "oversized", "bad_crc", "count_mismatch")
_NEED_MORE = "need_more"


@dataclass
class DecoderCounters:
    """Frames accepted and, per kind, frames dropped (REJECT_KINDS), taxels flagged, bytes skipped."""

    frames_ok: int = 0
    bad_start: int = 0
    truncated: int = 0
    bad_version: int = 0
    too_many_taxels: int = 0
    oversized: int = 0
    bad_crc: int = 0
    count_mismatch: int = 0
    impossible_counts: int = 0  # taxels of accepted frames with an impossible raw count
    garbage_bytes: int = 0  # stream only: bytes skipped while searching for a frame

    @property
    def rejected(self) -> int:
        """Frames dropped, all kinds together."""
        return sum(getattr(self, name) for name in REJECT_KINDS)


class FrameDecoder:
    """Bytes to SkinFrames, from UDP datagrams or a serial byte stream, counting every bad input.

    ``expected_taxels``: the layout's taxel count N; frames with another count are dropped
    (count_mismatch). None accepts any count up to MAX_TAXELS.
    """

    def __init__(self, expected_taxels: int | None = None) -> None:
        is_count = isinstance(expected_taxels, int) and not isinstance(expected_taxels, bool)
        if expected_taxels is not None and not (is_count and 0 <= expected_taxels <= MAX_TAXELS):
            raise ProtocolError(f"expected_taxels: expected None or an integer in 0..{MAX_TAXELS}, "
                                f"got {expected_taxels!r}")
        self.expected_taxels = expected_taxels
        self.counters = DecoderCounters()
        self._buffer = bytearray()

    @property
    def buffered(self) -> int:
        """Bytes of the stream held for the next feed (less than MAX_FRAME_SIZE)."""
        return len(self._buffer)

    def _count(self, kind: str) -> None:
        setattr(self.counters, kind, getattr(self.counters, kind) + 1)

    @staticmethod
    def _length(buffer: bytes | bytearray, start: int, end: int) -> tuple[str | None, int]:
        """(None, frame length) for a plausible header at ``start``, else (reject kind or _NEED_MORE, 0).

        The start bytes must have been checked; the count is checked before any length is derived.
        """
        if end - start < HEADER_SIZE:
            return _NEED_MORE, 0
        if buffer[start + _VERSION_AT] != PROTOCOL_VERSION:
            return "bad_version", 0
        taxels = buffer[start + _COUNT_AT] | buffer[start + _COUNT_AT + 1] << 8
        if taxels > MAX_TAXELS:
            return "too_many_taxels", 0
        return None, frame_size(taxels)

    def _finish(self, data: bytes, length: int) -> tuple[str | None, SkinFrame | None]:
        """Check the CRC and the count of the frame of ``length`` bytes that starts ``data``; build it."""
        crc_at = length - CRC_SIZE
        if zlib.crc32(memoryview(data)[:crc_at]) != _CRC.unpack_from(data, crc_at)[0]:
            return "bad_crc", None
        _, _, sequence, ticks, taxels = _HEADER_AFTER_START.unpack_from(data, len(START))
        if self.expected_taxels is not None and taxels != self.expected_taxels:
            return "count_mismatch", None
        proximity = np.frombuffer(data, "<u2", taxels, HEADER_SIZE)
        force = np.frombuffer(data, "<u2", taxels, HEADER_SIZE + 2 * taxels)
        status = np.frombuffer(data, "u1", taxels, HEADER_SIZE + 4 * taxels)
        frame = SkinFrame(sequence, ticks / DEVICE_TICKS_PER_SECOND, proximity, force, status)
        self.counters.frames_ok += 1
        self.counters.impossible_counts += taxels - int(np.count_nonzero(raw_in_range(proximity, force)))
        return None, frame

    def decode_datagram(self, data: bytes) -> SkinFrame | None:
        """The frame that is exactly ``data`` (one UDP datagram), or None with the reason counted."""
        data = bytes(data)  # the frame's arrays are views: never of a buffer the caller may reuse
        frame = None
        if len(data) >= len(START) and data[: len(START)] != START:
            kind = "bad_start"
        else:
            kind, length = self._length(data, 0, len(data))
            if kind == _NEED_MORE:
                kind = "truncated"
            elif kind is None and len(data) != length:
                kind = "truncated" if len(data) < length else "oversized"
            if kind is None:
                kind, frame = self._finish(data, length)
        if kind is not None:
            self._count(kind)
        return frame

    def feed(self, data: bytes) -> list[SkinFrame]:
        """Frames completed by ``data`` (the next bytes of a serial stream), in stream order.

        Resynchronises on the start bytes: bytes outside any frame, and the two start bytes of each
        rejected candidate, are skipped and counted as garbage_bytes, then the search goes on. Between
        calls the buffer holds less than MAX_FRAME_SIZE bytes (an incomplete frame or a lone 0xA5).
        """
        buffer = self._buffer
        buffer += data
        end = len(buffer)
        frames: list[SkinFrame] = []
        position = 0
        while True:
            start = buffer.find(START, position)
            if start < 0:
                keep = 1 if end > position and buffer[end - 1] == START[0] else 0
                self.counters.garbage_bytes += end - keep - position
                position = end - keep
                break
            self.counters.garbage_bytes += start - position
            kind, length = self._length(buffer, start, end)
            if kind is None and end - start < length:
                kind = _NEED_MORE
            if kind == _NEED_MORE:
                position = start
                break
            if kind is None:
                kind, frame = self._finish(bytes(buffer[start : start + length]), length)
            if kind is None:
                frames.append(frame)
                position = start + length
            else:
                self._count(kind)
                if kind == "count_mismatch":  # a whole frame, its CRC good: skip it whole
                    position = start + length
                else:  # skip the start bytes and search again from there
                    self.counters.garbage_bytes += len(START)
                    position = start + len(START)
        del buffer[:position]
        return frames
