"""The suite's turns on the machine (conftest.machine_turn): tests run side by side on pytest-xdist
workers, one marked ``alone`` waits for the running ones, then runs with none beside it, and one
marked ``background`` runs beside anything, at idle priority."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

from conftest import can_leave_idle, machine_turn

SETTLE = 0.3  # s: long enough for a thread that could take its turn to have taken it


class Holder(threading.Thread):
    """A test on a worker of its own: takes its turn, says so, holds it until released."""

    def __init__(self, folder: Path, turn: str) -> None:
        super().__init__(daemon=True)
        self.folder, self.turn = folder, turn
        self.entered, self.release = threading.Event(), threading.Event()
        self.policies: list[int] = []  # the thread's scheduling policy in its turn, then after it

    def run(self) -> None:
        with machine_turn(self.folder, self.turn):
            self.policies.append(os.sched_getscheduler(0))
            self.entered.set()
            self.release.wait(10.0)
        self.policies.append(os.sched_getscheduler(0))


def started(folder: Path, turn: str) -> Holder:
    holder = Holder(folder, turn)
    holder.start()
    time.sleep(SETTLE)
    return holder


def finish(holder: Holder) -> None:
    holder.release.set()
    holder.join(5.0)
    assert not holder.is_alive()


def test_shared_turns_run_side_by_side(tmp_path: Path) -> None:
    first, second = started(tmp_path, "shared"), started(tmp_path, "shared")
    assert first.entered.is_set() and second.entered.is_set()
    finish(first)
    finish(second)


def test_an_alone_test_waits_for_the_running_one_and_goes_before_a_later_one(tmp_path: Path) -> None:
    running = started(tmp_path, "shared")
    alone = started(tmp_path, "alone")
    assert not alone.entered.is_set(), "it waits for the test already running"
    later = started(tmp_path, "shared")
    assert not later.entered.is_set(), "a test that comes after it does not start"
    finish(running)
    assert alone.entered.wait(5.0)
    time.sleep(SETTLE)
    assert not later.entered.is_set(), "nothing runs beside it"
    finish(alone)
    assert later.entered.wait(5.0)
    finish(later)


def test_a_background_test_runs_beside_an_alone_one_at_idle_priority(tmp_path: Path) -> None:
    alone = started(tmp_path, "alone")
    background = started(tmp_path, "background")
    assert alone.entered.is_set() and background.entered.is_set()
    finish(background)
    finish(alone)
    idle = os.SCHED_IDLE if can_leave_idle() else os.SCHED_OTHER  # else it would stay idle for the next tests
    assert background.policies == [idle, os.SCHED_OTHER], "idle in its turn, as it was after"
    assert alone.policies == [os.SCHED_OTHER] * 2
