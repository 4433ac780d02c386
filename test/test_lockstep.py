"""Lock-step input choice (imp_ros/core/lockstep.py): frame instants, grid indices and the input log."""

from __future__ import annotations

import pytest

from imp_ros.core.lockstep import GUARD, InputLog, frame_arrival, frame_instant, frame_of, frames_due, period_due, period_of

FRAME = 0.005  # s, 200 Hz skin frames


def test_frame_s_is_sensed_one_period_after_the_previous_from_the_first_period_on():
    assert frame_instant(0, FRAME) == pytest.approx(0.005)
    assert frame_instant(901, FRAME) == pytest.approx(4.51)
    assert frame_arrival(901, FRAME) == pytest.approx(4.51 - GUARD)


def test_a_frame_stamped_just_before_its_instant_keeps_its_index():
    for k in (1, 2, 3, 901, 12_000):
        assert frame_of(frame_arrival(k - 1, FRAME), FRAME) == k
        assert frame_of(k * FRAME, FRAME) == k


def test_a_tick_on_a_state_takes_the_newest_frame_sensed_at_or_before_it():
    assert frames_due(0.0, FRAME) == 0  # none yet
    assert frames_due(0.004, FRAME) == 0
    assert frames_due(0.010, FRAME) == 2
    assert frames_due(0.012, FRAME) == 2
    assert frames_due(0.1 * 3, FRAME) == 60  # 0.30000000000000004 and the like
    assert frames_due(4.51, FRAME) == 902


def test_a_reading_stamped_just_before_a_period_is_in_it_and_a_tick_time_due_in_its_own():
    assert period_of(0.00495, 0.1) == 0
    assert period_of(0.09995, 0.1) == 1  # the first reading of period 1, 50 µs early
    assert period_of(0.15, 0.1) == 1
    assert period_due(0.7 - 0.01, 0.1) == 6
    assert period_due(0.1 * 7, 0.1) == 7
    assert period_due(-0.01, 0.1) == -1  # before time 0: nothing is due


def test_the_log_is_ready_once_the_index_or_a_later_one_came_and_takes_the_newest_not_after_it():
    log: InputLog[str] = InputLog(capacity=3)
    assert not log.ready(0) and log.take(0) is None
    log.add(1, "a")
    log.add(3, "c")  # 2 never came
    assert log.ready(2) and log.take(2) == "a"
    assert log.take(3) == "c" and not log.ready(4)
    log.add(4, "d")
    log.add(5, "e")  # 1 is dropped: capacity 3
    assert log.take(2) is None and log.take(9) == "e"
