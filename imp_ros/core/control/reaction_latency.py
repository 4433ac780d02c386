"""End-to-end reaction latency: from the sensing instant of a skin frame to the joint command computed
from it, on one clock. Pure Python, no rclpy.

The chain: the skin senses a frame at robot time t_c (its stamp on /skin/contacts, the device clock
mapped onto robot time by the driver bridge); the planner ticks on the joint state of stamp t_p with
the newest contact and puts t_c into that tick's /planner/intent (``contact_stamp``); the controller
computes its first command from the F* (or Δv) of tick t_p on the joint state of stamp t_s ≥ t_p,
at the wall instant w_cmd. The latency is

    L = w_cmd − wall(t_c),    wall(t) = t + o,

with o the offset of the controller's monotonic clock from robot time. Only the first command
computed from a planner tick counts (later ones reuse the same F*); a tick without a contact
(t_c = 0) gives no sample. The latency splits into three segments, each read on its own:

    sensed_to_tick    t_p − t_c            robot time: the contact's age at the planner's tick (the phase of
                                           skin frames against ticks; ~0 when the tick waits for the frame
                                           of its own instant, off by the bridge's stamp error, ± ~0.5 ms)
    tick_to_state     t_s − t_p            robot time: state periods until the controller's state that
                                           first used that tick's F*: the latest state when F* arrives
                                           (the controller's ``react_on_command``), else the first state
                                           after it (the planner's compute and delivery race the next state)
    state_to_command  w_cmd − wall(t_s)    wall: the controller's own delay after its state's instant
                                           (the state's delivery, queueing, the control law)

The offset o (``ClockOffset``) is the lower envelope of w_recv − t over the joint states the
controller receives (w_recv: monotonic clock at receipt, t: the state's stamp), over the last
``window`` seconds. It needs no other channel and reads the same on the fake hardware and on a
robot:

- fake hardware in real time: it paces sim time to the monotonic clock from its epoch E (the state
  of stamp t is computed at E + t), so the sensing instant of a frame stamped t_c is E + t_c. The
  envelope gives o = E + d_min, where d_min is the least delay from a state's instant to its
  receipt by the controller (the physics step, the publish, DDS). L therefore reads d_min too
  LOW; the fake hardware reports E on /diagnostics (``wall_epoch``) so that a benchmark measures
  d_min (``./imp bench --only latency``). Why not E itself: it exists only in the simulator, and
  when the fake hardware falls behind the wall clock (overruns: a loaded machine) a frame stamped
  t_c comes into being later than E + t_c; the envelope follows that lag within its window
  (2 s), E would count it as latency of the chain. In lock-step (``--fast``) sim time is not paced
  to the wall clock and L means nothing: the controller does not measure it there.
- a real robot: stamps are system time (the arm driver's read instant; the bridge maps the TacSuit
  clock onto it), and o = (monotonic − system clock) + d_min, d_min now the least encoder-read →
  controller delay. The same under-reading by d_min; the windowed envelope follows the slow slew of
  the system clock (NTP: ≤ 500 ppm). Read against the system clock directly (L = now − t_c with
  both on CLOCK_REALTIME) the same measurement has no d_min bias but the bridge's stamp error only.

- fake hardware paced slower than the wall clock (its ``realtime_factor`` r < 1, on a machine that
  cannot keep the graph's rates in real time): the state of stamp t is computed at E + t / r. Given
  the same r (robot seconds per wall second), the offset is that of wall(t) = t / r + o, and every
  segment is read on the wall clock (robot-time differences / r): L stays the wall time from the
  sensing instant to the command, now at r times the graph's message rates.

Either way the other error is the bridge's stamp error, the mapped sensing stamp against the true
sensing instant (0.1–0.2 ms max in the graph, docs/BENCHMARKS.md).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

SEGMENTS = ("sensed_to_tick", "tick_to_state", "state_to_command")


def _check_rate(rate: float) -> float:
    if not (math.isfinite(rate) and rate > 0.0):
        raise ValueError(f"need a finite rate > 0 (robot seconds per wall second), got {rate}")
    return rate


class ClockOffset:
    """Offset o [s] of a monotonic clock from robot time running at ``rate`` robot seconds per monotonic
    second (1 but on a paced fake hardware): the least ``received − stamp / rate`` over the last
    ``window`` [s] of the monotonic clock, kept as the minima of ``bucket`` [s] long buckets (so the
    envelope forgets: a clock that slews is followed)."""

    def __init__(self, window: float = 2.0, bucket: float = 0.5, rate: float = 1.0) -> None:
        if not (bucket > 0.0 and window >= bucket):
            raise ValueError(f"need 0 < bucket ≤ window, got bucket {bucket} s, window {window} s")
        self.rate = _check_rate(rate)
        self.bucket = bucket
        self._buckets: deque[tuple[int, float]] = deque(maxlen=int(math.ceil(window / bucket)) + 1)
        self.offset = math.nan

    def update(self, stamp: float, received: float) -> None:
        """One message stamped ``stamp`` [s, robot time] received at ``received`` [s, monotonic]."""
        delay = received - stamp / self.rate
        if not math.isfinite(delay):
            return
        index = int(received // self.bucket)
        if self._buckets and self._buckets[-1][0] == index:
            if delay < self._buckets[-1][1]:
                self._buckets[-1] = (index, delay)
        else:
            self._buckets.append((index, delay))
        self.offset = min(low for _, low in self._buckets)

    def to_robot_time(self, wall: float) -> float:
        """The robot time [s] of monotonic instant ``wall`` [s] (NaN before the first update)."""
        return (wall - self.offset) * self.rate


def latency_segments(contact_stamp: float, tick_stamp: float, state_stamp: float,
                     command_time: float) -> tuple[float, float, float]:
    """The three segments [s] of one reaction (module docstring): sensed_to_tick = t_p − t_c,
    tick_to_state = t_s − t_p, state_to_command = w_cmd − wall(t_s), all from robot-time stamps [s] and
    ``command_time`` = w_cmd − o, the command's instant on robot time [s]. Their sum is L."""
    return tick_stamp - contact_stamp, state_stamp - tick_stamp, command_time - state_stamp


class ReactionLatency:
    """Joins, per planner tick (keyed by its stamp t_p), the sensing stamp behind its F* and the first
    command computed from it; keeps the last ``window`` reactions' segments. Either side may come
    first; at most ``pending`` unmatched ticks of each side are kept (the oldest go). Robot time runs at
    ``rate`` robot seconds per wall second (``ClockOffset``); the segments are kept in wall seconds."""

    def __init__(self, window: int = 10000, pending: int = 64, rate: float = 1.0) -> None:
        self._contacts: dict[float, float] = {}  # t_p → t_c
        self._commands: dict[float, tuple[float, float]] = {}  # t_p → (t_s, w_cmd − o)
        self._pending = pending
        self.rate = _check_rate(rate)
        self._last_commanded_tick = -math.inf
        self.samples: deque[tuple[float, float, float]] = deque(maxlen=window)
        self.count = 0  # reactions measured since the start

    def on_tick(self, tick_stamp: float, contact_stamp: float) -> None:
        """The planner's tick of stamp t_p [s] used the contact sensed at t_c [s] (≤ 0 or NaN: none)."""
        if not contact_stamp > 0.0:
            self._commands.pop(tick_stamp, None)
            return
        command = self._commands.pop(tick_stamp, None)
        if command is None:
            _put(self._contacts, tick_stamp, contact_stamp, self._pending)
        else:
            self._add(contact_stamp, tick_stamp, *command)

    def on_command(self, tick_stamp: float, state_stamp: float, command_time: float) -> None:
        """A command computed on the state of stamp t_s [s], at ``command_time`` (its instant on robot
        time, w_cmd − o [s]), from the planner tick t_p [s]; only the first per tick counts."""
        if not (tick_stamp > self._last_commanded_tick and math.isfinite(command_time)):
            return
        self._last_commanded_tick = tick_stamp
        contact = self._contacts.pop(tick_stamp, None)
        if contact is None:
            _put(self._commands, tick_stamp, (state_stamp, command_time), self._pending)
        else:
            self._add(contact, tick_stamp, state_stamp, command_time)

    def _add(self, contact: float, tick: float, state: float, command_time: float) -> None:
        self.samples.append(tuple(segment / self.rate for segment in latency_segments(contact, tick, state, command_time)))
        self.count += 1

    def summary(self) -> dict[str, float]:
        """``latency_median_ms``, ``latency_p99_ms`` (L over the kept reactions), ``latency_count`` (since
        the start) and each segment's ``latency_<segment>_median_ms`` / ``_p99_ms``; NaN without a sample."""
        out: dict[str, float] = {"latency_count": self.count}
        values = np.array(self.samples, dtype=float).reshape(-1, 3) * 1e3
        columns = [("", values.sum(axis=1))] + [(f"_{name}", values[:, i]) for i, name in enumerate(SEGMENTS)]
        for suffix, column in columns:
            empty = column.size == 0
            out[f"latency{suffix}_median_ms"] = math.nan if empty else round(float(np.median(column)), 4)
            out[f"latency{suffix}_p99_ms"] = math.nan if empty else round(float(np.percentile(column, 99)), 4)
        return out


def _put(table: dict, key: float, value: object, limit: int) -> None:
    """Insert, dropping the oldest entries beyond ``limit``."""
    table[key] = value
    while len(table) > limit:
        del table[next(iter(table))]
