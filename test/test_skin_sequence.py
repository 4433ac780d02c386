"""Frame sequence numbers (imp_ros.core.skin.sequence): new frames used and gaps counted as lost,
duplicates and late frames dropped, the uint32 wrap crossed without a hitch, a device restart
recognised (sequence 0, a large jump, or a run of late numbers), and the spec's table matches."""

from __future__ import annotations

import re
from dataclasses import fields

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from imp_ros import paths
from imp_ros.core.skin.protocol import FrameDecoder, SkinFrame, encode_frame
from imp_ros.core.skin.sequence import (
    SEQUENCE_MODULO,
    SequenceCounters,
    SequenceError,
    SequenceTracker,
    Verdict,
    serial_difference,
)

NEW, RESTART, DUPLICATE, LATE = Verdict.NEW, Verdict.RESTART, Verdict.DUPLICATE, Verdict.LATE
TOP = SEQUENCE_MODULO - 1


def verdicts(numbers: list[int], **settings_: int) -> tuple[list[Verdict], SequenceCounters]:
    tracker = SequenceTracker(**settings_)
    return [tracker.observe(n) for n in numbers], tracker.counters


def test_consecutive_frames_are_all_new_and_none_lost():
    seen, counters = verdicts([7, 8, 9, 10])
    assert seen == [NEW] * 4
    assert counters == SequenceCounters(accepted=4)


def test_a_gap_is_counted_as_lost_frames():
    seen, counters = verdicts([0, 1, 5, 6])
    assert seen == [NEW] * 4
    assert counters.lost == 3 and counters.accepted == 4


def test_duplicates_are_dropped():
    seen, counters = verdicts([3, 3, 4, 4, 4])
    assert seen == [NEW, DUPLICATE, NEW, DUPLICATE, DUPLICATE]
    assert counters.duplicates == 3 and counters.accepted == 2


def test_a_reordered_frame_is_dropped_as_late_and_stays_lost():
    seen, counters = verdicts([1, 2, 4, 3, 5])
    assert seen == [NEW, NEW, NEW, LATE, NEW]
    assert counters == SequenceCounters(accepted=4, lost=1, late=1)


def test_the_wrap_from_the_top_to_zero_is_new_even_with_a_gap():
    seen, counters = verdicts([TOP - 1, TOP, 0, 1])
    assert seen == [NEW] * 4 and counters.restarts == 0
    seen, counters = verdicts([TOP - 1, 2])
    assert seen == [NEW, NEW] and counters.lost == 3 and counters.restarts == 0  # TOP, 0 and 1


def test_a_late_frame_across_the_wrap_is_late():
    seen, _ = verdicts([TOP - 1, 2, TOP])
    assert seen == [NEW, NEW, LATE]


def test_sequence_zero_behind_the_last_is_a_device_restart():
    seen, counters = verdicts([500, 501, 0, 1, 2])
    assert seen == [NEW, NEW, RESTART, NEW, NEW]
    assert counters == SequenceCounters(accepted=5, restarts=1)


def test_a_restart_whose_frame_zero_was_lost_is_found_after_a_run_of_late_numbers():
    seen, counters = verdicts([500, 1, 2, 3, 4], restart_run=3)
    assert seen == [NEW, LATE, LATE, RESTART, NEW]
    assert counters == SequenceCounters(accepted=3, late=2, restarts=1)


def test_late_numbers_that_do_not_follow_each_other_never_make_a_restart():
    seen, _ = verdicts([100, 90, 92, 94, 96, 98], restart_run=3)
    assert seen == [NEW] + [LATE] * 5


def test_a_new_frame_ends_a_run_of_late_numbers():
    seen, _ = verdicts([100, 90, 91, 101, 92, 93], restart_run=3)
    assert seen == [NEW, LATE, LATE, NEW, LATE, LATE]


@pytest.mark.parametrize("jump", [1001, -1001, 2**31 - 1, -(2**31)])
def test_a_jump_beyond_max_gap_either_way_is_a_restart(jump):
    start = 2**31
    seen, counters = verdicts([start, (start + jump) % SEQUENCE_MODULO, (start + jump + 1) % SEQUENCE_MODULO],
                              max_gap=1000)
    assert seen == [NEW, RESTART, NEW]
    assert counters.lost == 0 and counters.restarts == 1


def test_a_jump_of_max_gap_is_still_loss():
    seen, counters = verdicts([10, 1010], max_gap=1000)
    assert seen == [NEW, NEW] and counters.lost == 999


@given(reference=st.integers(0, TOP), difference=st.integers(-(2**31), 2**31 - 1))
@settings(deadline=None, derandomize=True, database=None)
def test_serial_difference_inverts_modular_addition(reference, difference):
    assert serial_difference((reference + difference) % SEQUENCE_MODULO, reference) == difference


@given(start=st.integers(0, TOP) | st.integers(TOP - 200, TOP),  # the second: the wrap within the run
       fates=st.lists(st.sampled_from(["send", "drop", "twice"]), min_size=1, max_size=200))
@settings(max_examples=300, deadline=None, derandomize=True, database=None)
def test_a_lossy_duplicating_link_anywhere_on_the_circle_loses_and_repeats_nothing_else(start, fates):
    """A device counting from ``start`` (possibly across the wrap); the link drops or doubles frames."""
    tracker = SequenceTracker()
    accepted, arrived = [], []
    for offset, fate in enumerate(fates):
        number = (start + offset) % SEQUENCE_MODULO
        for _ in range({"send": 1, "drop": 0, "twice": 2}[fate]):
            arrived.append(number)
            if tracker.observe(number).accepted:
                accepted.append(number)
    assert accepted == list(dict.fromkeys(arrived))  # every distinct frame once, in order
    counters = tracker.counters
    assert counters.restarts == 0 and counters.late == 0
    assert counters.duplicates == len(arrived) - len(accepted)
    if accepted:
        span = serial_difference(accepted[-1], accepted[0]) + 1
        assert counters.accepted + counters.lost == span


@pytest.mark.parametrize("bad", [-1, SEQUENCE_MODULO, 1.0, True, "7", None])
def test_an_impossible_sequence_number_is_refused(bad):
    with pytest.raises(SequenceError, match="sequence"):
        SequenceTracker().observe(bad)


def test_numpy_integers_are_sequence_numbers():
    assert SequenceTracker().observe(np.uint32(TOP)) is NEW


@pytest.mark.parametrize("changes", [{"max_gap": 0}, {"max_gap": 2**31}, {"max_gap": 2.5}, {"restart_run": 1},
                                     {"restart_run": True}])
def test_impossible_tracker_settings_are_refused(changes):
    with pytest.raises(SequenceError, match=next(iter(changes))):
        SequenceTracker(**changes)


def test_decoded_stream_with_repeats_and_reordering_yields_each_frame_once_in_order():
    def frame(number: int) -> bytes:
        return encode_frame(SkinFrame(number, number / 200, np.zeros(3, np.uint16), np.zeros(3, np.uint16),
                                      np.zeros(3, np.uint8)))

    decoder, tracker = FrameDecoder(expected_taxels=3), SequenceTracker()
    frames = decoder.feed(b"".join(frame(n) for n in [0, 1, 1, 3, 2, 4, 0, 1]))
    used = [f.sequence for f in frames if tracker.observe(f.sequence).accepted]
    assert used == [0, 1, 3, 4, 0, 1]
    assert tracker.counters == SequenceCounters(accepted=6, lost=1, duplicates=1, late=1, restarts=1)


def test_spec_sequence_table_names_every_counter_and_the_defaults():
    spec = (paths.repo_root() / "docs" / "tacsuit_protocol.md").read_text()
    section = spec.split("## Sequence rules")[1].split("\n## ")[0]
    rows = [line for line in section.splitlines() if line.startswith("| ") and "---" not in line][1:]
    named = {name for row in rows for name in re.findall(r"`([a-z_]+)`", row.rsplit("|", 2)[-2])}
    assert named == {f.name for f in fields(SequenceCounters)}
    tracker = SequenceTracker()
    assert f"`max_gap` = {tracker.max_gap} frames, `restart_run` = {tracker.restart_run}" in section
