"""Device clock → ROS time: the online offset-and-drift estimate stamps each frame when it was sensed
(imp_ros.core.skin.time_alignment), on the simulated 200 Hz stream of imp_ros.core.skin.alignment_benchmark."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from imp_ros.core.skin.alignment_benchmark import ClockStream, alignment_errors, simulated_stream
from imp_ros.core.skin.time_alignment import AlignmentError, ClockAlignment, lower_envelope

RATE = 200.0  # Hz
BASE_LATENCY = 0.5e-3  # s, the stream's minimum latency, configured as the transport latency
WARM_UP = 5.0  # s


def settled(errors: np.ndarray, after: float = WARM_UP) -> np.ndarray:
    """|error| [ms] of the frames after ``after`` s."""
    return np.abs(errors[int(after * RATE):]) * 1e3


def report(errors_ms: np.ndarray) -> str:
    return f"mean {errors_ms.mean():.4f} ms, p99 {np.percentile(errors_ms, 99):.4f} ms, max {errors_ms.max():.4f} ms"


def joined(first: ClockStream, second: ClockStream) -> ClockStream:
    return ClockStream(*(np.concatenate([getattr(first, k), getattr(second, k)])
                         for k in ("device_time", "arrival_time", "sensed_time")))


def test_alignment_recovers_a_known_offset_and_drift_within_1_ms():
    stream = simulated_stream(duration=60.0, offset=1234.5, drift=50e-6)  # latency 0.5 ms + Exp(1 ms) + 20 ms spikes
    alignment = ClockAlignment(transport_latency=BASE_LATENCY)
    errors, _ = alignment_errors(alignment, stream)
    error_ms = settled(errors)
    assert error_ms.max() < 1.0, report(error_ms)
    assert error_ms.mean() < 0.05, report(error_ms)  # the envelope is much tighter than the budget
    assert alignment.ready and alignment.resets == 0
    assert alignment.drift == pytest.approx(50e-6, abs=1e-6)
    assert alignment.offset == pytest.approx(1234.5, abs=1e-4)


def test_without_the_transport_latency_stamps_are_late_by_the_least_latency():
    stream = simulated_stream()
    errors, _ = alignment_errors(ClockAlignment(), stream)
    late = errors[int(WARM_UP * RATE):]
    assert np.all(late > 0.45e-3) and np.all(late < 0.6e-3), f"{late.min()} .. {late.max()} s"


def test_a_device_clock_without_drift_is_estimated_without_drift():
    stream = simulated_stream(duration=30.0, offset=-50.0, drift=0.0, seed=1)
    alignment = ClockAlignment(transport_latency=BASE_LATENCY)
    errors, _ = alignment_errors(alignment, stream)
    assert abs(alignment.drift) < 1e-6
    assert settled(errors).max() < 1.0, report(settled(errors))


def test_before_ready_the_offset_comes_from_the_least_latency_and_drift_is_zero():
    stream = simulated_stream(duration=1.5, seed=2)
    alignment = ClockAlignment(transport_latency=BASE_LATENCY)
    errors, _ = alignment_errors(alignment, stream)
    assert not alignment.ready and alignment.drift == 0.0
    assert np.abs(errors[int(0.5 * RATE):]).max() < 1e-3


def test_congested_seconds_do_not_pull_the_estimate():
    stream = simulated_stream(duration=40.0, seed=3)
    congested = (stream.sensed_time > stream.sensed_time[0] + 15.0) & (stream.sensed_time < stream.sensed_time[0] + 18.0)
    arrival = stream.arrival_time + 0.05 * congested  # 3 s of every frame 50 ms late: whole bins lie high
    errors, _ = alignment_errors(ClockAlignment(transport_latency=BASE_LATENCY),
                                 ClockStream(stream.device_time, arrival, stream.sensed_time))
    assert settled(errors).max() < 0.1, report(settled(errors))


def test_a_device_restart_starts_the_estimate_afresh_and_it_recovers():
    before = simulated_stream(duration=20.0, offset=1234.5, seed=4)
    restart = before.sensed_time[-1] + 1.0 / RATE  # the device clock restarts at 0
    after = simulated_stream(duration=20.0, offset=restart, start=0.0, drift=-30e-6, seed=5)
    alignment = ClockAlignment(transport_latency=BASE_LATENCY)
    errors, _ = alignment_errors(alignment, joined(before, after))
    assert alignment.resets == 1
    assert alignment.offset == pytest.approx(restart, abs=1e-4)
    assert alignment.drift == pytest.approx(-30e-6, abs=2e-6)
    assert settled(errors[before.device_time.size:]).max() < 1.0


def test_a_device_clock_jumping_forward_starts_the_estimate_afresh():
    stream = simulated_stream(duration=30.0, seed=6)
    half = stream.device_time.size // 2
    device = stream.device_time + 10.0 * (np.arange(stream.device_time.size) >= half)  # device clock jumps 10 s
    alignment = ClockAlignment(transport_latency=BASE_LATENCY)
    errors, _ = alignment_errors(alignment, ClockStream(device, stream.arrival_time, stream.sensed_time))
    assert alignment.resets == 1
    assert settled(errors[half:]).max() < 1.0


def test_a_latency_spike_far_beyond_normal_is_not_taken_for_a_clock_jump():
    stream = simulated_stream(duration=10.0, seed=7)
    arrival = stream.arrival_time.copy()
    arrival[1000:1100] = arrival[1100]  # 0.5 s of frames held back, then delivered at once
    alignment = ClockAlignment(transport_latency=BASE_LATENCY)
    errors, _ = alignment_errors(alignment, ClockStream(stream.device_time, arrival, stream.sensed_time))
    assert alignment.resets == 0
    assert settled(errors).max() < 1.0


def test_non_finite_times_are_ignored_and_counted():
    stream = simulated_stream(duration=20.0, seed=8)
    alignment = ClockAlignment(transport_latency=BASE_LATENCY)
    bad = 0
    for i, (d, a, t) in enumerate(zip(stream.device_time, stream.arrival_time, stream.sensed_time)):
        if i % 97 == 0:
            alignment.update(math.nan if i % 2 else d, math.inf if i % 2 == 0 else a)
            bad += 1
        alignment.update(d, a)
        if i > WARM_UP * RATE:
            assert abs(alignment.to_ros(d) - t) < 1e-3
    assert alignment.ignored == bad and alignment.resets == 0


def test_to_ros_refuses_before_the_first_sample_and_for_a_non_finite_time():
    alignment = ClockAlignment()
    assert math.isnan(alignment.offset) and math.isnan(alignment.drift) and not alignment.ready
    with pytest.raises(AlignmentError, match="no sample yet"):
        alignment.to_ros(1.0)
    alignment.update(1.0, 101.0)
    assert alignment.to_ros(2.0) == pytest.approx(102.0)
    with pytest.raises(AlignmentError, match="finite"):
        alignment.to_ros(math.nan)


def test_reset_forgets_the_samples_but_not_the_counters():
    alignment = ClockAlignment()
    stream = simulated_stream(duration=5.0)
    for d, a in zip(stream.device_time, stream.arrival_time):
        alignment.update(d, a)
    alignment.update(math.nan, 0.0)
    assert alignment.ready
    alignment.reset()
    assert not alignment.ready and math.isnan(alignment.offset) and alignment.ignored == 1


def test_a_couple_of_early_arrivals_per_bin_do_not_tilt_the_estimate():
    """As under sim time in the graph: now and then the receiver's clock is read before it was
    updated, so an arrival looks up to 2 ms earlier than it was (a negative latency)."""
    rng = np.random.default_rng(5)
    drift, offset = -20e-6, -999.98
    device = 1000.0 + np.arange(0.0, 30.0, 0.005)
    sensed = device * (1.0 + drift) + offset
    arrival = sensed + 1e-3 * (np.arange(device.size) % 2) + rng.exponential(2e-5, device.size)
    per_bin = 100  # frames in a 0.5 s bin
    early = (np.arange(0, device.size, per_bin)[:, None] + rng.integers(0, per_bin, (device.size // per_bin, 2))).ravel()
    arrival[early] -= rng.uniform(0.5e-3, 2e-3, early.size)  # two early arrivals in every bin
    robust, naive = ClockAlignment(), ClockAlignment(bin_rank=1)
    for d, a in zip(device, arrival):
        robust.update(d, a)
        naive.update(d, a)
    settled = device > device[0] + 5.0
    errors = np.array([robust.to_ros(d) for d in device[settled]]) - sensed[settled]
    assert abs(robust.drift - drift) < 2e-6
    assert np.max(np.abs(errors)) < 0.1e-3
    naive_errors = np.array([naive.to_ros(d) for d in device[settled]]) - sensed[settled]
    assert np.max(np.abs(naive_errors)) > 0.4e-3, "the rank-1 envelope follows the early points (why the rank)"


@pytest.mark.parametrize("starved_at", [12.0, 25.0])
def test_a_bin_of_arrivals_read_too_early_as_a_whole_does_not_tilt_the_estimate(starved_at: float):
    """Under sim time in the graph: a bridge starved for a few ms handles its joint states late, and the
    arrivals it estimates from them read 4 ms early for a whole bin or two. The hull went through them
    (drift −160 and −760 ppm in real-time runs)."""
    rng = np.random.default_rng(6)
    drift, offset = -20e-6, -999.98
    device = 1000.0 + np.arange(0.0, 30.0, 0.005)
    sensed = device * (1.0 + drift) + offset
    arrival = sensed + 0.3e-3 + rng.exponential(2e-4, device.size)
    starved = (device > device[0] + starved_at) & (device < device[0] + starved_at + 0.6)
    arrival[starved] -= 4e-3
    robust, hull_only = ClockAlignment(transport_latency=0.3e-3), ClockAlignment(transport_latency=0.3e-3, early_bin=1.0)
    for d, a in zip(device.tolist(), arrival.tolist()):
        robust.update(d, a)
        hull_only.update(d, a)
    assert abs(robust.drift - drift) < 1e-6
    errors = np.array([robust.to_ros(d) for d in device[-200:]]) - sensed[-200:]
    assert np.max(np.abs(errors)) < 0.05e-3
    assert abs(hull_only.drift - drift) > 100e-6, "the hull alone follows the early bins (why they are left out)"


@pytest.mark.parametrize(
    "options, message",
    [
        ({"window": 0.0}, "window"),
        ({"bin_width": math.nan}, "bin_width"),
        ({"transport_latency": -1e-3}, "transport_latency"),
        ({"min_span": 0.5, "bin_width": 0.5}, "2 bin_width <= min_span"),
        ({"min_span": 30.0, "window": 20.0}, "min_span <= window"),
        ({"bin_rank": 0}, "bin_rank"),
        ({"bin_rank": 2.0}, "bin_rank"),
        ({"early_bin": 0.0}, "early_bin"),
    ],
)
def test_bad_estimator_parameters_are_refused(options: dict, message: str):
    with pytest.raises(AlignmentError, match=message):
        ClockAlignment(**options)


def test_the_lower_envelope_is_the_hull_edge_under_the_mean():
    xs = [0.0, 1.0, 2.0, 3.0, 4.0]
    ys = [1.0, 0.2, 5.0, 0.4, 3.0]  # the low points (1, 0.2) and (3, 0.4) bracket the mean x = 2
    intercept, slope = lower_envelope(xs, ys)
    assert slope == pytest.approx(0.1) and intercept == pytest.approx(0.1)
    assert all(y >= intercept + slope * x - 1e-12 for x, y in zip(xs, ys))


def test_an_update_costs_microseconds():
    stream = simulated_stream(duration=20.0)
    alignment = ClockAlignment()
    pairs = list(zip(stream.device_time.tolist(), stream.arrival_time.tolist()))
    start = time.perf_counter()
    for d, a in pairs:
        alignment.update(d, a)
    per_update = (time.perf_counter() - start) / len(pairs)
    assert per_update < 20e-6, f"{per_update * 1e6:.1f} us per update"
