"""Recent joint states, to read the arm's configuration at a skin frame's stamp.

A bounded ring buffer of (stamp t_k [s], joint positions q_k [rad]). Between two samples the
configuration is interpolated linearly, q(t) = q_k + (t − t_k)/(t_{k+1} − t_k) · (q_{k+1} − q_k);
after the newest sample it is held for at most ``max_extrapolation`` [s]; earlier than the
oldest sample it is unknown.

Each sample is written twice, at slot k mod C and k mod C + C of a 2C buffer, so the newest C
samples are always one contiguous, sorted slice that ``np.searchsorted`` can search.
"""

from __future__ import annotations

import math

import numpy as np


STAMP_TOLERANCE = 1e-9  # s: a stamp this close past either end counts as that end (float round-off)


class HistoryError(ValueError):
    """A history that cannot be built: bad capacity or extrapolation bound."""


class JointStateHistory:
    """The newest ``capacity`` joint states, readable at any stamp they cover."""

    def __init__(self, capacity: int, max_extrapolation: float) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, int) or capacity < 2:
            raise HistoryError(f"capacity: expected an integer >= 2, got {capacity!r}")
        if not math.isfinite(max_extrapolation) or max_extrapolation < 0.0:
            raise HistoryError(f"max_extrapolation: expected a finite number >= 0 [s], got {max_extrapolation!r}")
        self.capacity = capacity
        self.max_extrapolation = float(max_extrapolation)
        self._stamps = np.empty(2 * capacity)
        self._positions: np.ndarray | None = None  # (2C, n), sized by the first sample
        self._added = 0
        self.non_finite = 0  # samples refused: a NaN or ±inf in the stamp or the positions
        self.out_of_order = 0  # samples refused: stamp not after the newest one
        self.wrong_size = 0  # samples refused: a joint count other than the first sample's

    def __len__(self) -> int:
        """Number of samples held (at most ``capacity``)."""
        return min(self._added, self.capacity)

    def _window(self) -> slice:
        """Slots of the newest samples, oldest first."""
        if self._added <= self.capacity:
            return slice(0, self._added)
        start = self._added % self.capacity
        return slice(start, start + self.capacity)

    def add(self, stamp: float, positions: np.ndarray) -> bool:
        """Store q [rad] (the robot model's joint order) measured at ``stamp`` [s]; False (and counted) when refused."""
        q = np.asarray(positions, dtype=float)
        expected = (q.size,) if self._positions is None else self._positions.shape[1:]
        if q.ndim != 1 or q.size == 0 or q.shape != expected:
            self.wrong_size += 1
            return False
        if not (math.isfinite(stamp) and np.isfinite(q).all()):
            self.non_finite += 1
            return False
        if self._added and stamp <= self._stamps[self._window().stop - 1]:
            self.out_of_order += 1
            return False
        if self._positions is None:
            self._positions = np.empty((2 * self.capacity, q.size))
        slot = self._added % self.capacity
        self._stamps[[slot, slot + self.capacity]] = stamp
        self._positions[[slot, slot + self.capacity]] = q
        self._added += 1
        return True

    def at(self, stamp: float) -> np.ndarray | None:
        """q [rad] at ``stamp`` [s]; None when the stamp is not finite, older than the oldest sample
        or newer than the newest by more than ``max_extrapolation``."""
        if self._positions is None or not math.isfinite(stamp):
            return None
        window = self._window()
        stamps, positions = self._stamps[window], self._positions[window]
        if stamp < stamps[0] - STAMP_TOLERANCE:
            return None
        if stamp >= stamps[-1]:
            return positions[-1].copy() if stamp - stamps[-1] <= self.max_extrapolation + STAMP_TOLERANCE else None
        stamp = max(stamp, float(stamps[0]))
        after = int(np.searchsorted(stamps, stamp, side="right"))
        t0, t1 = stamps[after - 1], stamps[after]
        weight = (stamp - t0) / (t1 - t0)
        return positions[after - 1] + weight * (positions[after] - positions[after - 1])
