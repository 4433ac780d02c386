"""Cheap compute-time statistics of a node's cycle, for /diagnostics and the benchmarks."""

from __future__ import annotations

import time
from collections import deque

import numpy as np


class CycleTimer:
    """Context manager timing each cycle; keeps the last ``window`` durations [s]."""

    def __init__(self, window: int = 2000) -> None:
        self.durations: deque[float] = deque(maxlen=window)
        self._start = 0.0

    def __enter__(self) -> "CycleTimer":
        self._start = time.perf_counter()
        return self

    def __exit__(self, *_: object) -> None:
        self.durations.append(time.perf_counter() - self._start)

    def summary(self, name: str = "compute") -> dict[str, float]:
        """Median and p99 of the kept durations [ms], as ``<name>_median_ms`` and ``<name>_p99_ms``."""
        if not self.durations:
            return {f"{name}_median_ms": float("nan"), f"{name}_p99_ms": float("nan")}
        values = np.fromiter(self.durations, float) * 1e3
        return {f"{name}_median_ms": round(float(np.median(values)), 4),
                f"{name}_p99_ms": round(float(np.percentile(values, 99)), 4)}
