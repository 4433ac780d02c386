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

    def summary(self) -> dict[str, float]:
        """Median and p99 of the kept durations [ms]."""
        if not self.durations:
            return {"compute_median_ms": float("nan"), "compute_p99_ms": float("nan")}
        values = np.fromiter(self.durations, float) * 1e3
        return {"compute_median_ms": round(float(np.median(values)), 4),
                "compute_p99_ms": round(float(np.percentile(values, 99)), 4)}
