"""Cheap compute-time statistics of a node's cycle, for /diagnostics and the benchmarks."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable

import numpy as np

REALTIME_FACTOR_RANGE = (0.05, 1.0)  # sim (robot) seconds per wall second a paced fake hardware may run at


class CycleTimer:
    """Context manager timing each cycle on ``clock`` (wall time; ``time.thread_time``: the CPU time of
    the calling thread, which leaves out the time a best-effort thread waits while others run);
    keeps the last ``window`` durations [s]."""

    def __init__(self, window: int = 2000, clock: Callable[[], float] = time.perf_counter) -> None:
        self.durations: deque[float] = deque(maxlen=window)
        self._clock = clock
        self._start = 0.0

    def __enter__(self) -> "CycleTimer":
        self._start = self._clock()
        return self

    def __exit__(self, *_: object) -> None:
        self.durations.append(self._clock() - self._start)

    def summary(self, name: str = "compute") -> dict[str, float]:
        """Median and p99 of the kept durations [ms], as ``<name>_median_ms`` and ``<name>_p99_ms``."""
        if not self.durations:
            return {f"{name}_median_ms": float("nan"), f"{name}_p99_ms": float("nan")}
        values = np.fromiter(self.durations, float) * 1e3
        return {f"{name}_median_ms": round(float(np.median(values)), 4),
                f"{name}_p99_ms": round(float(np.percentile(values, 99)), 4)}
