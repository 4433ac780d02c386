"""Command watchdog: with no fresh command for ``timeout`` seconds the controller holds."""

from __future__ import annotations

import math


class CommandWatchdog:
    """Tracks the time [s] of the last accepted command and counts the holds it caused."""

    def __init__(self, timeout: float) -> None:
        if not timeout > 0:
            raise ValueError(f"watchdog timeout must be > 0 s, got {timeout}")
        self.timeout = timeout
        self.last_command_time = -math.inf
        self.hold_count = 0
        self._holding = True

    def feed(self, time: float) -> None:
        """A fresh command arrived at ``time`` [s]."""
        self.last_command_time = max(self.last_command_time, time)

    def check(self, time: float) -> bool:
        """Whether the controller must hold at ``time`` [s]; counts each entry into hold."""
        holding = time - self.last_command_time > self.timeout
        if holding and not self._holding:
            self.hold_count += 1
        self._holding = holding
        return holding
