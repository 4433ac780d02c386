"""The end-to-end reaction latency's stamp mapping and join (imp_ros/core/control/reaction_latency.py)."""

from __future__ import annotations

import math

import pytest

from imp_ros.core.control.reaction_latency import ClockOffset, ReactionLatency, latency_segments

EPOCH = 1234.5  # s, monotonic instant of robot time 0


def test_clock_offset_is_the_least_receipt_delay_of_the_states() -> None:
    offset = ClockOffset()
    assert math.isnan(offset.offset)
    for i, delay in enumerate([0.0009, 0.0003, 0.0021, 0.0004]):
        stamp = i * 0.002
        offset.update(stamp, EPOCH + stamp + delay)
    assert offset.offset == pytest.approx(EPOCH + 0.0003)
    assert offset.to_robot_time(EPOCH + 1.0) == pytest.approx(1.0 - 0.0003)


def test_clock_offset_forgets_after_its_window_so_it_follows_a_slewing_clock() -> None:
    offset = ClockOffset(window=2.0, bucket=1.0)
    offset.update(0.0, EPOCH + 0.0001)  # an early, very short delay
    for i in range(1, 2001):  # 4 s of states 0.5 ms late, on a clock that has moved 1 ms
        stamp = i * 0.002
        offset.update(stamp, EPOCH + 0.001 + stamp + 0.0005)
    assert offset.offset == pytest.approx(EPOCH + 0.0015)


def test_on_a_paced_fake_hardware_the_offset_maps_robot_time_at_its_rate() -> None:
    """Paced at r = 0.4 (realtime_factor), the state of stamp t is computed at EPOCH + t / 0.4."""
    offset = ClockOffset(rate=0.4)
    for i, delay in enumerate([0.0009, 0.0003, 0.0021]):
        stamp = i * 0.002
        offset.update(stamp, EPOCH + stamp / 0.4 + delay)
    assert offset.offset == pytest.approx(EPOCH + 0.0003)  # the least wall delay, as at r = 1
    assert offset.to_robot_time(EPOCH + 1.0003) == pytest.approx(0.4)
    with pytest.raises(ValueError, match="rate"):
        ClockOffset(rate=0.0)


def test_on_a_paced_fake_hardware_the_latency_is_read_on_the_wall_clock() -> None:
    """At r = 0.5 a 2 ms robot-time segment took 4 ms of wall time."""
    latency = ReactionLatency(rate=0.5)
    latency.on_tick(1.0, 0.995)
    latency.on_command(1.0, 1.002, 1.0026)
    summary = latency.summary()
    assert summary["latency_median_ms"] == pytest.approx(15.2)
    assert summary["latency_tick_to_state_median_ms"] == pytest.approx(4.0)
    with pytest.raises(ValueError, match="rate"):
        ReactionLatency(rate=math.nan)


def test_clock_offset_ignores_a_non_finite_stamp() -> None:
    offset = ClockOffset()
    offset.update(1.0, EPOCH + 1.0002)
    offset.update(math.nan, EPOCH + 1.0)
    offset.update(math.inf, EPOCH + 1.0)
    assert offset.offset == pytest.approx(EPOCH + 0.0002)


def test_segments_add_up_to_the_latency() -> None:
    segments = latency_segments(contact_stamp=0.995, tick_stamp=1.0, state_stamp=1.002, command_time=1.0026)
    assert segments == pytest.approx((0.005, 0.002, 0.0006))
    assert sum(segments) == pytest.approx(1.0026 - 0.995)


@pytest.mark.parametrize("intent_first", [True, False])
def test_join_pairs_a_tick_with_its_first_command_whichever_comes_first(intent_first: bool) -> None:
    latency = ReactionLatency()
    if intent_first:
        latency.on_tick(1.0, 0.995)
    latency.on_command(1.0, 1.002, 1.0026)
    latency.on_command(1.0, 1.004, 1.0046)  # the same F* again: not the command computed from it
    if not intent_first:
        latency.on_tick(1.0, 0.995)
    assert latency.count == 1
    summary = latency.summary()
    assert summary["latency_median_ms"] == pytest.approx(7.6)
    assert summary["latency_sensed_to_tick_median_ms"] == pytest.approx(5.0)
    assert summary["latency_tick_to_state_p99_ms"] == pytest.approx(2.0)
    assert summary["latency_state_to_command_median_ms"] == pytest.approx(0.6)


def test_ticks_without_a_contact_or_without_a_command_give_no_sample() -> None:
    latency = ReactionLatency(pending=4)
    latency.on_tick(1.00, 0.0)  # no contact at this tick
    latency.on_command(1.00, 1.002, 1.0025)
    latency.on_command(1.01, 1.012, math.nan)  # before the clock offset is known
    for i in range(10):  # ticks whose F* no command used (the controller held): evicted, not joined later
        latency.on_tick(2.0 + i * 0.01, 1.995 + i * 0.01)
    latency.on_tick(0.99, 0.985)
    latency.on_command(0.99, 1.014, 1.0145)  # an older tick than one already commanded: ignored
    assert latency.count == 0
    summary = latency.summary()
    assert summary["latency_count"] == 0 and math.isnan(summary["latency_p99_ms"])
    assert len(latency._contacts) == 4  # the pending bound


def test_summary_is_over_the_window_and_counts_every_reaction() -> None:
    latency = ReactionLatency(window=100)
    for i in range(300):
        tick = 1.0 + 0.01 * i
        latency.on_tick(tick, tick - 0.005)
        latency.on_command(tick, tick + 0.002, tick + 0.002 + (0.001 if i < 200 else 0.0005))
    summary = latency.summary()
    assert summary["latency_count"] == 300
    assert summary["latency_p99_ms"] == pytest.approx(7.5)
