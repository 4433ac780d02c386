"""Lock-step on sim time: which inputs a node waits for and uses, from stamps alone (no rclpy).

In lock-step (the fake hardware's ``realtime: false``) a run must not depend on the machine's
load. The loop fake hardware → controller → planner is closed by waiting: each state waits for the
command answering it, and at each planner tick the controller waits for the planner. The planner's
other inputs come from outside that loop, and this module says, from sim time only, which of them a
tick on the state of stamp t [s] needs and takes:

- skin frames: the fake hardware senses frame ``sequence`` s (counted from 0) at sim time
  ``frame_instant(s, T_f)`` = (s + 1) T_f, T_f = 1 / skin_rate, and sends it right after the state
  at or past that instant. So when the state t is out, every frame with k T_f ≤ t is out: a tick
  on t waits for the driver bridge's /skin/contacts of frame ``frames_due(t, T_f)`` (a message's
  frame: ``frame_of`` its stamp) and uses it.
- environment understanding: in lock-step the understanding node publishes after the first reading
  of each period n of its output period T_u (``period_of`` the reading's stamp increases),
  stamped with that reading's stamp, the newest it includes. A tick on t uses the output of
  period ``period_due(t − lag, T_u)``, the lag a fixed sim time that lets the understanding run
  alongside the loop instead of in series with it.

The bridge stamps a frame within a few µs of ``GUARD`` (50 µs) before its sensing instant
(``frame_arrival``): a message's frame is its stamp rounded to the frame grid, and a reading
stamped up to ``SLACK`` before a period's start is in that period.

``InputLog`` keeps the few latest messages of one input by index and answers: has the one a tick
needs arrived (or a later one, which means it never will), and which is it.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import Generic, TypeVar

SLACK = 0.001  # s, a reading stamped this close before a period's start is in it
GRID_TOLERANCE = 1e-6  # of a period: sim times this close below a grid instant are on it (rounding)
GUARD = 5.0e-5  # s, a lock-step frame is stamped this much before its sensing instant (see frame_arrival)

T = TypeVar("T")


def frame_instant(sequence: int, frame_period: float) -> float:
    """Sim time [s] at which the fake hardware sensed the frame ``sequence`` (from 0), frames every
    ``frame_period`` [s]: the first one a period after time 0."""
    return (sequence + 1) * frame_period


def frame_arrival(sequence: int, frame_period: float) -> float:
    """The arrival time [s] the driver bridge gives the clock alignment for frame ``sequence`` in
    lock-step: its sensing instant less ``GUARD``. With no transport latency the alignment then stamps
    the frame GUARD (± a few µs of fit) before the instant, so that the joint state at its stamp is
    interpolated between two states the fake hardware published before it sent the frame (never
    held past the newest one, which would depend on whether the next state had arrived yet)."""
    return frame_instant(sequence, frame_period) - GUARD


def frame_of(stamp: float, frame_period: float) -> int:
    """Index k of the frame a message stamped ``stamp`` [s] carries (sensed at k T_f, stamped GUARD before)."""
    return int(round(stamp / frame_period))


def frames_due(time: float, frame_period: float) -> int:
    """Index k of the newest frame sensed at or before the state of sim time ``time`` [s] (0: none yet)."""
    return int(math.floor(time / frame_period + GRID_TOLERANCE))


def period_of(stamp: float, period: float) -> int:
    """Index n of the output period [n T, (n + 1) T) a reading stamped ``stamp`` [s] falls in (its stamp
    up to SLACK before its sensing instant)."""
    return int(math.floor((stamp + SLACK) / period))


def period_due(time: float, period: float) -> int:
    """Index n of the period that sim time ``time`` [s] falls in (−1 and below: before time 0)."""
    return int(math.floor(time / period + GRID_TOLERANCE))


class InputLog(Generic[T]):
    """The latest ``capacity`` messages of one input, by index (frame or period), in arrival order."""

    def __init__(self, capacity: int = 16) -> None:
        self.capacity = capacity
        self._items: OrderedDict[int, T] = OrderedDict()
        self.newest = -(2**62)  # index of the newest message

    def add(self, index: int, item: T) -> None:
        """Keep ``item`` under ``index`` (a repeated index replaces the earlier message)."""
        self._items[index] = item
        self._items.move_to_end(index)
        self.newest = max(self.newest, index)
        while len(self._items) > self.capacity:
            self._items.popitem(last=False)

    def ready(self, index: int) -> bool:
        """Whether the message of ``index`` has arrived, or a later one (then it never will)."""
        return self.newest >= index

    def take(self, index: int) -> T | None:
        """The message of ``index``, else the newest one before it, else None."""
        best = max((i for i in self._items if i <= index), default=None)
        return None if best is None else self._items[best]
