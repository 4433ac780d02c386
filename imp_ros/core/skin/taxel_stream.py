"""The TacSuit skin stream, ROS-free: the skin controller's bytes → calibrated taxels in the world frame.

Each frame goes through these steps; a failing step drops the frame and counts it (nothing raises
on received bytes):

1. decode (``FrameDecoder``, the layout's taxel count N): every malformed kind → ``DecoderCounters``
2. sequence (``SequenceTracker``): duplicates and late frames dropped; a restart re-bases the clock map
3. time alignment (``ClockAlignment.update(d, a)``): sensed stamp t = d (1 + drift) + offset [s]
4. calibration (``to_si``): proximity d_i [m] (+inf: nothing in range), force f_i [N]; NaN if invalid
5. joint positions q(t) [rad] and velocities q̇(t) [rad/s] (``JointStateHistory``, interpolated, held
   ≤ max_extrapolation after the newest state); none at t → dropped, counted in ``no_joint_state``.
   The reading carries them (``joint_positions``, ``joint_velocities``): what placed its taxels, and
   what a consumer of contacts needs at the sensing instant without a joint-state history of its own
6. spatial mapping (``TaxelKinematics``): W_p_i = W_T_J(q(t)) · J_p_i, W_n_i = W_R_J(q(t)) · J_n_i
7. status bits: VALID (finite reading), NEAR (d_i < the taxel's proximity range), CONTACT
   (f_i > contact_force_threshold), the bits of imp_msgs/TaxelArray

Two clocks, both in seconds: ``arrival_time`` is the ROS clock at arrival (what device times are
mapped onto); ``steady_time`` is monotonic (staleness, tare window, latency), so a stopped
simulation still makes the stream stale. Under sim time the ROS clock only advances at each /clock
message, and a UDP frame usually arrives before the /clock message of its instant: the clock then
lags by up to a period (2 ms at 500 Hz), which a lower-envelope fit takes as a negative latency
(stamps 2 ms early, measured). So the arrival time used is ``arrival_estimate``: the later of the
clock and the newest joint state's stamp advanced by the steady time since that state arrived. On
system time the clock is the later one (a joint state is stamped before it arrives) and the error is
the estimator's (< 0.05 ms in ``alignment_benchmark``); under sim time it is about the DDS delivery
time of a joint state (a few tenths of a ms). Under sim time a frame that arrives when the newest
joint state is older than ``max_clock_age`` (the bridge was descheduled, the simulation stalled)
has no trustworthy arrival time: it is stamped with the current estimate but not fed to the
alignment (counted in ``stale_clock``); on system time ``max_clock_age`` is inf. An estimate ≤ 0 means no clock yet (sim time before
the first /clock and joint state): the frame is dropped, counted in ``no_clock``. On a serial line, ``transport_latency`` should include the
frame's wire time, 10 bits/byte × (22 + 5 N) bytes / baud rate (11.9 ms for 215 taxels at 921,600).

Stale: no reading for longer than ``stale_timeout`` (the device silent, or no joint state for its
frames). ``stale_reading`` then gives the last values, stale=True and status 0: nothing current is
claimed (neither VALID nor NEAR nor CONTACT). The tare re-zeroes the force offsets at once from the
raw frames of the last ``tare_window`` s, or raises TareRefused (``calibration.tare``).

Thread safety: joint states may come from one thread and frames from another; one lock guards the
shared state and is held for the bookkeeping only (forward kinematics runs outside it).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace

import numpy as np

from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.skin.calibration import Calibration, TareRefused, check_matches, tare, to_si
from imp_ros.core.skin.joint_state_history import JointStateHistory
from imp_ros.core.skin.layout import SkinLayout
from imp_ros.core.skin.protocol import REJECT_KINDS, FrameDecoder, SkinFrame
from imp_ros.core.skin.sequence import SequenceTracker, Verdict
from imp_ros.core.skin.taxel_kinematics import TaxelKinematics
from imp_ros.core.skin.time_alignment import ClockAlignment

STATUS_VALID = 1  # imp_msgs/TaxelArray.VALID: the reading is usable
STATUS_NEAR = 2  # imp_msgs/TaxelArray.NEAR: an object within the taxel's proximity range
STATUS_CONTACT = 4  # imp_msgs/TaxelArray.CONTACT: force above the contact threshold
JOINT_CLOCK_JUMP = 1.0  # s: a joint state this much older than the newest one means the clock restarted
MAX_TARE_FRAMES = 4096  # bound on the frames kept for the tare (0.5 s at 8 kHz)


class StreamError(ValueError):
    """A stream setting that cannot be used; the message names it."""


@dataclass(frozen=True)
class StreamParams:
    """Settings of a TaxelStream (SI units)."""

    stale_timeout: float = 0.1  # s of steady time without a reading before the stream is stale
    contact_force_threshold: float = 0.1  # N, CONTACT when f_i exceeds it (10 σ of the force noise)
    transport_latency: float = 0.0002  # s, L_0 of ClockAlignment: the least sensing-to-arrival delay
    max_extrapolation: float = 0.005  # s, longest hold of the newest joint state past its stamp
    tare_window: float = 0.5  # s of steady time of raw frames the tare averages
    history_capacity: int = 1024  # joint states kept (2 s at 500 Hz)
    latency_window: int = 2000  # arrival → publish latencies kept for the statistics
    max_clock_age: float = math.inf  # s: under sim time, frames whose newest joint state is older are
    # stamped but not fed to the clock alignment (their arrival time is a guess); inf on system time

    def __post_init__(self) -> None:
        if not (self.max_clock_age > 0.0):
            raise StreamError(f"max_clock_age: expected a time > 0 s (inf: off), got {self.max_clock_age!r}")
        for name in ("stale_timeout", "tare_window"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise StreamError(f"{name}: expected a finite time > 0 s, got {getattr(self, name)!r}")
        if not (math.isfinite(self.contact_force_threshold) and self.contact_force_threshold >= 0.0):
            raise StreamError(
                f"contact_force_threshold: expected a finite force >= 0 N, got {self.contact_force_threshold!r}")
        if self.latency_window < 1:
            raise StreamError(f"latency_window: expected an integer >= 1, got {self.latency_window!r}")


@dataclass(frozen=True, eq=False)
class TaxelReading:
    """One frame's taxels, in the layout's order: N taxels, world frame, SI units."""

    stamp: float  # s, ROS time at which the frame was sensed
    sequence: int  # the device's frame number
    ids: np.ndarray  # (N,) uint32 taxel ids
    positions: np.ndarray  # (N, 3) m, W_p
    normals: np.ndarray  # (N, 3) unit outward normals, W_n
    proximity: np.ndarray  # (N,) m; +inf nothing within range, NaN invalid
    force: np.ndarray  # (N,) N, ≥ 0; NaN invalid
    status: np.ndarray  # (N,) uint8 STATUS_* bits
    stale: bool = False  # the last values of a stream that stopped (status 0)
    joint_positions: np.ndarray | None = None  # (n,) rad, q(stamp) in the robot's joint order
    joint_velocities: np.ndarray | None = None  # (n,) rad/s, q̇(stamp); None when the joint states had none

    def subset(self, rows: np.ndarray) -> TaxelReading:
        """The reading restricted to the taxels at ``rows`` (indices or a boolean mask)."""
        return replace(self, ids=self.ids[rows], positions=self.positions[rows], normals=self.normals[rows],
                       proximity=self.proximity[rows], force=self.force[rows], status=self.status[rows])

    def contacts(self) -> TaxelReading:
        """The taxels with the CONTACT bit (possibly none)."""
        return self.subset((self.status & STATUS_CONTACT) != 0)

    def sensing(self, max_ray_slope: float) -> TaxelReading:
        """The taxels with the CONTACT bit, and those with the NEAR bit whose ray is within ``max_ray_slope``
        [rad] of horizontal (a steeper one sees the table or an object's top, no side of it): all that
        feel or see something beside the arm (possibly none)."""
        level = np.abs(self.normals[:, 2]) <= math.sin(max_ray_slope)
        return self.subset(((self.status & STATUS_CONTACT) != 0) | (((self.status & STATUS_NEAR) != 0) & level))


@dataclass
class StreamCounters:
    """What the stream did with frames and joint states, beyond the decoder and sequence counters."""

    readings: int = 0  # frames turned into taxel readings
    no_clock: int = 0  # frames dropped: the ROS clock had not started
    no_joint_state: int = 0  # frames dropped: no joint state at their sensed stamp
    stale_clock: int = 0  # frames not fed to the clock alignment: newest joint state older than max_clock_age
    invalid_taxels: int = 0  # taxels of readings without VALID (fault bit, impossible count)
    bad_joint_states: int = 0  # joint states refused: names, sizes or non-finite values
    joint_states_out_of_order: int = 0  # joint states not newer than the newest (re-sent ones too)
    joint_clock_resets: int = 0  # joint-state clock went back by > JOINT_CLOCK_JUMP: history restarted
    tares: int = 0
    tares_refused: int = 0


@dataclass(frozen=True)
class StreamHealth:
    """A summary for diagnostics: staleness, errors and rate since the previous summary, every counter."""

    stale: bool
    new_errors: int  # error counts added since the previous ``health`` call
    frame_rate: float  # Hz, readings per second since the previous ``health`` call
    values: dict[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class TareResult:
    """A tare that succeeded: frames averaged, taxels re-zeroed."""

    frames: int
    taxels: int


@dataclass(frozen=True)
class _RawSample:
    """One accepted frame's raw counts, kept for the tare."""

    steady_time: float
    raw_proximity: np.ndarray
    raw_force: np.ndarray
    valid: np.ndarray


def joint_index(names: Sequence[str], joint_names: Sequence[str]) -> np.ndarray | None:
    """Where each of ``joint_names`` sits in ``names`` (a message's order), or None when one is
    missing or appears twice."""
    where: dict[str, int] = {}
    for i, name in enumerate(names):
        if name in where:
            return None
        where[name] = i
    if any(name not in where for name in joint_names):
        return None
    return np.array([where[name] for name in joint_names])


def arrival_estimate(clock_time: float, state_stamp: float, state_steady: float, steady_now: float) -> float:
    """ROS time [s] at a frame's arrival: max(clock, newest joint-state stamp + steady time since it arrived).

    clock_time: the ROS clock now; state_stamp: the newest joint state's stamp (−inf: none yet);
    state_steady, steady_now: steady times [s] of that state's arrival (−inf: unknown) and of now.
    """
    advanced = state_stamp + (steady_now - state_steady)
    return max(clock_time, advanced) if math.isfinite(advanced) else clock_time


def _percentile_ms(values: deque[float], q: float) -> float:
    return round(float(np.percentile(np.fromiter(values, float), q)) * 1e3, 4) if values else math.nan


_Accepted = tuple[SkinFrame, float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
_ERROR_KEYS = (*REJECT_KINDS, "impossible_counts", "garbage_bytes", "lost", "duplicates", "late",
               "no_clock", "no_joint_state", "bad_joint_states")


class TaxelStream:
    """Frames and joint states in, TaxelReadings out, every drop counted (see the module docstring)."""

    def __init__(self, layout: SkinLayout, calibration: Calibration, robot: RobotModel,
                 params: StreamParams = StreamParams()) -> None:
        """Raises CalibrationError when the calibration does not match the layout, KinematicsError
        when a taxel's link is not in the robot model."""
        check_matches(calibration, layout.ids)
        self.layout = layout
        self.params = params
        self.calibration = calibration
        self.counters = StreamCounters()
        self._kinematics = TaxelKinematics(layout, robot)
        self._joint_names = tuple(robot.joint_names)
        self._decoder = FrameDecoder(layout.count)
        self._sequence = SequenceTracker()
        self._alignment = ClockAlignment(transport_latency=params.transport_latency)
        self._history = JointStateHistory(params.history_capacity, params.max_extrapolation)
        self._newest_joint_stamp = -math.inf
        self._newest_joint_steady = -math.inf  # steady time of its arrival
        self._velocities_known = False  # the newest joint state had velocities
        self._names: tuple[str, ...] = ()
        self._index: np.ndarray | None = None
        self._recent: deque[_RawSample] = deque(maxlen=MAX_TARE_FRAMES)
        self._latencies: deque[float] = deque(maxlen=params.latency_window)
        self._last: TaxelReading | None = None
        self._last_steady = -math.inf  # steady time of the newest reading
        self._previous: tuple[float, dict[str, int]] | None = None  # (steady time, counts) of the last health
        self._lock = threading.Lock()

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The robot's joints, in the order of the readings' joint states."""
        return self._joint_names

    # --- joint states -----------------------------------------------------------------------------
    def _robot_order(self, names: Sequence[str]) -> np.ndarray | None:
        """Index of the robot's joints in ``names``, cached for the last names seen."""
        names = tuple(names)
        if names != self._names:
            self._names, self._index = names, joint_index(names, self._joint_names)
        return self._index

    def add_joint_state(self, stamp: float, names: Sequence[str], positions: Sequence[float],
                        steady_time: float = -math.inf, velocities: Sequence[float] = ()) -> bool:
        """Store the robot's joint positions [rad] and velocities [rad/s] (none: empty) measured at
        ``stamp`` [s] (any joint order, by name), arrived at ``steady_time`` [s] (for
        ``arrival_estimate``; −inf: unknown); False, and counted, when refused."""
        values, rates = np.asarray(positions, dtype=float), np.asarray(velocities, dtype=float)
        with self._lock:
            index = self._robot_order(names)
            if index is None or values.shape != (len(names),) or rates.shape not in ((0,), values.shape) \
                    or not math.isfinite(stamp) or not np.isfinite(values[index]).all() \
                    or not np.isfinite(rates[index] if rates.size else 0.0).all():
                self.counters.bad_joint_states += 1
                return False
            state = np.concatenate([values[index], rates[index] if rates.size else np.zeros(len(index))])
            if stamp < self._newest_joint_stamp - JOINT_CLOCK_JUMP:
                self.counters.joint_clock_resets += 1
                self._history = JointStateHistory(self.params.history_capacity, self.params.max_extrapolation)
            if not self._history.add(stamp, state):
                self.counters.joint_states_out_of_order += 1
                return False
            self._newest_joint_stamp, self._newest_joint_steady = stamp, steady_time
            self._velocities_known = bool(rates.size)
            return True

    # --- frames -----------------------------------------------------------------------------------
    def receive_datagram(self, data: bytes, arrival_time: float, steady_time: float) -> TaxelReading | None:
        """The reading of one UDP datagram, or None (dropped and counted)."""
        with self._lock:
            frame = self._decoder.decode_datagram(data)
            accepted = None if frame is None else self._accept(frame, arrival_time, steady_time)
        return None if accepted is None else self._finish(*accepted)

    def receive_stream(self, data: bytes, arrival_time: float, steady_time: float) -> list[TaxelReading]:
        """The readings of the frames that the next bytes of a serial stream complete, in order."""
        with self._lock:
            accepted = [self._accept(frame, arrival_time, steady_time) for frame in self._decoder.feed(data)]
        return [self._finish(*a) for a in accepted if a is not None]

    def _accept(self, frame: SkinFrame, arrival_time: float, steady_time: float) -> _Accepted | None:
        """Steps 2–5 under the lock: (frame, stamp, [q, q̇], proximity, force, valid), or None (counted)."""
        verdict = self._sequence.observe(frame.sequence)
        if not verdict.accepted:
            return None
        arrival_time = arrival_estimate(arrival_time, self._newest_joint_stamp, self._newest_joint_steady, steady_time)
        if not arrival_time > 0.0:
            self.counters.no_clock += 1
            return None
        if verdict is Verdict.RESTART:
            self._alignment.reset()
        if steady_time - self._newest_joint_steady <= self.params.max_clock_age:
            self._alignment.update(frame.device_time, arrival_time)
        else:
            self.counters.stale_clock += 1
            if math.isnan(self._alignment.offset):  # no estimate to stamp it with yet
                self.counters.no_clock += 1
                return None
        self._keep_for_tare(frame, steady_time)
        stamp = self._alignment.to_ros(frame.device_time)
        state = self._history.at(stamp)  # q, then q̇ (zeros when the joint states have none)
        if state is None:
            self.counters.no_joint_state += 1
            return None
        if not self._velocities_known:
            state = np.concatenate([state[:len(state) // 2], np.full(len(state) // 2, np.nan)])
        proximity, force = to_si(self.calibration, frame.raw_proximity, frame.raw_force, frame.valid)
        valid = np.isfinite(force)
        self.counters.readings += 1
        self.counters.invalid_taxels += int(valid.size - np.count_nonzero(valid))
        self._last_steady = steady_time
        return frame, stamp, state, proximity, force, valid

    def _finish(self, frame: SkinFrame, stamp: float, state: np.ndarray, proximity: np.ndarray, force: np.ndarray,
                valid: np.ndarray) -> TaxelReading:
        """Steps 6–7, outside the lock (the kinematics is this thread's own)."""
        half = len(state) // 2
        q, v = state[:half], state[half:]
        positions, normals = self._kinematics.world_taxels(q)
        near = valid & (proximity < self.layout.proximity_range)
        contact = valid & (force > self.params.contact_force_threshold)
        status = (STATUS_VALID * valid + STATUS_NEAR * near + STATUS_CONTACT * contact).astype(np.uint8)
        reading = TaxelReading(stamp, frame.sequence, self.layout.ids, positions, normals, proximity, force, status,
                               joint_positions=q, joint_velocities=v if np.isfinite(v).all() else None)
        with self._lock:
            self._last = reading
        return reading

    def _keep_for_tare(self, frame: SkinFrame, steady_time: float) -> None:
        self._recent.append(_RawSample(steady_time, frame.raw_proximity, frame.raw_force, frame.valid))
        while self._recent[0].steady_time < steady_time - self.params.tare_window:
            self._recent.popleft()

    # --- staleness, tare, statistics ------------------------------------------------------------
    def stale(self, steady_now: float) -> bool:
        """No reading for longer than ``stale_timeout`` (or none yet)."""
        return steady_now - self._last_steady > self.params.stale_timeout

    def stale_reading(self) -> TaxelReading | None:
        """The last reading flagged stale with status 0, or None before the first reading."""
        with self._lock:
            last = self._last
        if last is None:
            return None
        return replace(last, status=np.zeros_like(last.status), stale=True)

    def tare(self, steady_now: float) -> TareResult:
        """Re-zero every force offset on the raw frames of the last ``tare_window`` s; raises TareRefused
        (its ``reason`` and ``taxel_ids``) when a taxel is near, touched, unsteady or short of samples."""
        with self._lock:
            samples = [s for s in self._recent if s.steady_time >= steady_now - self.params.tare_window]
            calibration = self.calibration
        n = self.layout.count

        def stacked(name: str, dtype: type) -> np.ndarray:
            return np.array([getattr(s, name) for s in samples], dtype=dtype).reshape(len(samples), n)

        try:
            tared = tare(calibration, stacked("raw_force", float), stacked("raw_proximity", float),
                         stacked("valid", bool))
        except TareRefused:
            with self._lock:
                self.counters.tares_refused += 1
            raise
        with self._lock:
            self.calibration = tared
            self.counters.tares += 1
        return TareResult(frames=len(samples), taxels=n)

    def record_latency(self, seconds: float) -> None:
        """One frame's arrival → publish latency [s], for the statistics."""
        with self._lock:
            self._latencies.append(seconds)

    def _counts(self) -> dict[str, int]:
        decoder, sequence = self._decoder.counters, self._sequence.counters
        counts = {f.name: getattr(decoder, f.name) for f in fields(decoder)}
        counts.update({f.name: getattr(sequence, f.name) for f in fields(sequence) if f.name != "accepted"})
        counts.update({f.name: getattr(self.counters, f.name) for f in fields(self.counters)})
        return counts

    def health(self, steady_now: float) -> StreamHealth:
        """Every counter, the clock estimate and the latency statistics; errors and rate since the last call."""
        with self._lock:
            counts = self._counts()
            alignment = self._alignment
            values: dict[str, object] = {
                **counts,
                "alignment_ready": alignment.ready,
                "alignment_offset_s": round(alignment.offset, 6),
                "alignment_drift_ppm": round(alignment.drift * 1e6, 3),
                "alignment_resets": alignment.resets,
                "latency_median_ms": _percentile_ms(self._latencies, 50),
                "latency_p99_ms": _percentile_ms(self._latencies, 99),
                "seconds_since_reading": round(steady_now - self._last_steady, 3),
            }
            previous, self._previous = self._previous, (steady_now, counts)
        errors = sum(counts[key] for key in _ERROR_KEYS)
        if previous is None:
            new_errors, rate = errors, math.nan
        else:
            before, elapsed = previous[1], steady_now - previous[0]
            new_errors = errors - sum(before[key] for key in _ERROR_KEYS)
            rate = (counts["readings"] - before["readings"]) / elapsed if elapsed > 0 else math.nan
        stale = self.stale(steady_now)
        values.update(stale=stale, frame_rate_hz=round(rate, 2))
        return StreamHealth(stale=stale, new_errors=new_errors, frame_rate=rate, values=values)
