"""The nodes' common runner (imp_ros/nodes/runner.py): the lock-step wait for a first output's subscribers."""

from __future__ import annotations

import time

from imp_ros.nodes.runner import MATCH_SETTLE, wait_for_matched


class CountingPublisher:
    """A publisher whose matched-subscriber count rises to ``final`` at ``matched_at`` [s, monotonic]."""

    def __init__(self, final: int, matched_at: float) -> None:
        self.final, self.matched_at = final, matched_at

    def get_subscription_count(self) -> int:
        return self.final if time.monotonic() >= self.matched_at else 0


def test_the_wait_goes_on_for_the_readers_side_after_the_writers_count_is_reached():
    """The count is the writer's side of the match; the readers' side may follow later, and a volatile
    reader matched after a sample was sent does not get it: MATCH_SETTLE more after the count."""
    begin = time.monotonic()
    publisher = CountingPublisher(2, begin + 0.1)
    assert wait_for_matched([(publisher, 2)], timeout=5.0)
    assert time.monotonic() - begin >= 0.1 + MATCH_SETTLE


def test_the_wait_gives_up_at_its_timeout_or_when_stopped():
    never = CountingPublisher(1, float("inf"))
    begin = time.monotonic()
    assert not wait_for_matched([(never, 1)], timeout=0.2)
    assert time.monotonic() - begin >= 0.2
    matched = CountingPublisher(1, 0.0)
    assert wait_for_matched([(matched, 1)], stopped=lambda: True, timeout=5.0), "matched: the settle ends at a stop"
    assert not wait_for_matched([(never, 1)], stopped=lambda: True, timeout=5.0)
