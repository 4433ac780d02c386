"""A simulated skin clock stream, and the benchmark of ClockAlignment on it.

The stream: frames sensed every 1/rate s of ROS time t; the device clock reads
d = (t − offset) / (1 + drift); each frame arrives at a = t + latency, latency = base + Exp(jitter)
+ a rare spike. The benchmark reports the update cost [µs] and the stamping error |to_ros(d) − t|
[ms] after the warm-up.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from imp_ros.core.skin.time_alignment import ClockAlignment


@dataclass(frozen=True)
class ClockStream:
    """Per frame (arrays (M,), s): device timestamp, arrival time and true sensing time on the ROS clock."""

    device_time: np.ndarray
    arrival_time: np.ndarray
    sensed_time: np.ndarray


def simulated_stream(
    duration: float = 60.0,
    rate: float = 200.0,
    offset: float = 1234.5,
    drift: float = 50e-6,
    base_latency: float = 0.5e-3,
    jitter: float = 1e-3,
    spike_rate: float = 0.005,
    spike: float = 20e-3,
    start: float = 10.0,
    seed: int = 0,
) -> ClockStream:
    """A stream of ``duration`` s at ``rate`` Hz: device clock offset [s] and drift, latency base [s]
    + exponential jitter of mean ``jitter`` [s] + a ``spike`` [s] on a fraction ``spike_rate`` of frames;
    sensing starts at ROS time offset + ``start`` [s]."""
    rng = np.random.default_rng(seed)
    sensed = offset + start + np.arange(int(duration * rate)) / rate
    latency = base_latency + rng.exponential(jitter, sensed.size) + spike * (rng.random(sensed.size) < spike_rate)
    return ClockStream(device_time=(sensed - offset) / (1.0 + drift), arrival_time=sensed + latency, sensed_time=sensed)


def alignment_errors(alignment: ClockAlignment, stream: ClockStream) -> tuple[np.ndarray, np.ndarray]:
    """Feed ``stream`` frame by frame; per frame, the stamping error [s] and the update duration [s]."""
    errors = np.empty(stream.device_time.size)
    durations = np.empty(stream.device_time.size)
    for i, (d, a, t) in enumerate(zip(stream.device_time.tolist(), stream.arrival_time.tolist(),
                                      stream.sensed_time.tolist())):
        begin = time.perf_counter()
        alignment.update(d, a)
        durations[i] = time.perf_counter() - begin
        errors[i] = alignment.to_ros(d) - t
    return errors, durations


def bench_time_alignment(warm_up: float = 5.0) -> dict[str, float]:
    """ClockAlignment on the 60 s, 200 Hz stream (offset 1234.5 s, drift 50 ppm, latency 0.5 ms
    + Exp(1 ms) + 0.5 % spikes of 20 ms, transport_latency 0.5 ms configured): update cost [µs],
    stamping error after ``warm_up`` s [ms]."""
    stream = simulated_stream()
    alignment = ClockAlignment(transport_latency=0.5e-3)
    errors, durations = alignment_errors(alignment, stream)
    settled = np.abs(errors[stream.sensed_time - stream.sensed_time[0] >= warm_up]) * 1e3
    micros = durations * 1e6
    return {
        "update_us_mean": float(micros.mean()),
        "update_us_p99": float(np.percentile(micros, 99)),
        "update_us_max": float(micros.max()),
        "error_ms_mean": float(settled.mean()),
        "error_ms_p99": float(np.percentile(settled, 99)),
        "error_ms_max": float(settled.max()),
        "drift_error_ppm": float(abs(alignment.drift - 50e-6) * 1e6),
    }
