"""Frame sequence numbers: new, duplicate, late or a device restart (spec: docs/tacsuit_protocol.md).

Sequence numbers are uint32 and wrap: they are compared with serial-number arithmetic (RFC 1982),
d = (s − last) mod 2³², read as a signed number in [−2³¹, 2³¹). Each frame's number s is judged
against the last accepted number ``last``, in this order:

    d = 0                         duplicate: dropped
    0 < d ≤ max_gap               new (the wrap 2³² − 1 → 0 included); d − 1 numbers counted as lost
    |d| > max_gap                 restart: a jump too large for loss or reordering
    d < 0 and s = 0               restart: the device counts from 0 after boot
    d < 0 otherwise               late (reordered or stale): dropped, unless it is the
                                  ``restart_run``-th of a run of consecutive numbers, all late:
                                  then a restart whose frame 0 was lost

A restart re-bases the tracker on the frame, which is accepted; nothing is counted as lost across it.
"""

from __future__ import annotations

import enum
import numbers
from dataclasses import dataclass

from imp_ros.core.skin.protocol import SEQUENCE_MODULO

_HALF = SEQUENCE_MODULO // 2


class SequenceError(ValueError):
    """A sequence number or tracker setting out of range; the message names it."""


class Verdict(enum.Enum):
    """What the receiver does with a frame, given its sequence number."""

    NEW = "new"
    RESTART = "restart"
    DUPLICATE = "duplicate"
    LATE = "late"

    @property
    def accepted(self) -> bool:
        """Whether the frame is used (new or first after a restart)."""
        return self in (Verdict.NEW, Verdict.RESTART)


@dataclass
class SequenceCounters:
    """Frames accepted, sequence numbers never seen (lost), frames dropped per kind, restarts."""

    accepted: int = 0
    lost: int = 0
    duplicates: int = 0
    late: int = 0
    restarts: int = 0


def _is_int(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def serial_difference(sequence: int, reference: int) -> int:
    """(sequence − reference) mod 2³² as a signed number in [−2³¹, 2³¹) (RFC 1982)."""
    return (sequence - reference + _HALF) % SEQUENCE_MODULO - _HALF


class SequenceTracker:
    """Verdict on each frame's sequence number, with counters; the first frame seen is new.

    ``max_gap``: frames [count] that may be lost or reordered before a jump reads as a restart.
    ``restart_run``: consecutive late numbers that make a restart (≥ 2).
    """

    def __init__(self, max_gap: int = 1000, restart_run: int = 3) -> None:
        if not _is_int(max_gap) or not 1 <= max_gap < _HALF:
            raise SequenceError(f"max_gap: expected an integer in 1..{_HALF - 1}, got {max_gap!r}")
        if not _is_int(restart_run) or restart_run < 2:
            raise SequenceError(f"restart_run: expected an integer >= 2, got {restart_run!r}")
        self.max_gap = max_gap
        self.restart_run = restart_run
        self.counters = SequenceCounters()
        self._last: int | None = None
        self._late_last: int | None = None  # last number of the current run of late frames
        self._late_run = 0

    def _late(self, sequence: int) -> Verdict:
        """LATE, or RESTART when ``sequence`` completes a run of ``restart_run`` consecutive late numbers."""
        follows = self._late_last is not None and serial_difference(sequence, self._late_last) == 1
        self._late_run = self._late_run + 1 if follows else 1
        self._late_last = sequence
        return Verdict.RESTART if self._late_run >= self.restart_run else Verdict.LATE

    def observe(self, sequence: int) -> Verdict:
        """The verdict on a frame numbered ``sequence`` (0..2³² − 1); counts it."""
        if not _is_int(sequence) or not 0 <= sequence < SEQUENCE_MODULO:
            raise SequenceError(f"sequence: expected an integer in 0..{SEQUENCE_MODULO - 1}, got {sequence!r}")
        sequence = int(sequence)
        if self._last is None:
            verdict, gap = Verdict.NEW, 1
        else:
            gap = serial_difference(sequence, self._last)
            if gap == 0:
                verdict = Verdict.DUPLICATE
            elif 0 < gap <= self.max_gap:
                verdict = Verdict.NEW
            elif gap > 0 or gap < -self.max_gap or sequence == 0:
                verdict = Verdict.RESTART
            else:
                verdict = self._late(sequence)
        if verdict is Verdict.DUPLICATE:
            self.counters.duplicates += 1
        elif verdict is Verdict.LATE:
            self.counters.late += 1
        else:
            self.counters.accepted += 1
            if verdict is Verdict.RESTART:
                self.counters.restarts += 1
            else:
                self.counters.lost += gap - 1
            self._last, self._late_last, self._late_run = sequence, None, 0
        return verdict
