"""Device clock → ROS time: an online estimate of offset and drift, so a frame is stamped when it was sensed.

Model: a frame sensed at device time d [s] was sensed at ROS time t = d (1 + drift) + offset and
arrives at a = t + L, with latency L ≥ L_0 ≥ 0 (jittery, now and then large). The points
(d, a − d) therefore lie above the line d·drift + offset + L_0, and the ones that had the least
latency lie on it: the estimator fits that lower envelope (the linear-programming clock-skew
estimate of Moon, Skelly and Towsley, 1999). L_0, which no receiver can observe, is the configured
``transport_latency``; with it 0 the stamps are late by the true minimum latency.

Cheap per frame: each update only keeps the ``bin_rank`` least a − d of the current bin
(``bin_width`` s of device time). When a bin closes, its ``bin_rank``-th least point (its "minimum")
joins a sliding window (``window`` s) of bin minima and the line is refit. The rank (5 by default,
not 1) makes the fit robust to up to 4 arrivals per bin that the receiver stamped too early (a
clock read before it was updated, e.g. sim time between two /clock messages): measured in the
graph, one such point every few bins tilted a rank-1 envelope by 100 ppm. Its cost is the rank's
order statistic of the latency jitter: ≈ 5/100 of the jitter's scale at 200 frames/s (50 µs for an
exponential jitter of mean 1 ms). The fit is the lower convex hull of those ~window / bin_width points, and its edge under
their mean device time, which is the line below every point with the least total gap to them
(robust to bins of congested traffic, which only lie higher). A bin whose minimum lies more than
``early_bin`` s below the Theil–Sen line of the window's minima (the median of their pairwise
slopes) is left out of the hull: its arrivals were read too early as a whole. Under sim time the
arrival is estimated from the newest joint state the receiver has handled, and a receiver starved
for a few ms handles its states late, so a whole bin reads a few ms early; the hull went through
such a bin and tilted the drift to −160 and −760 ppm in real-time runs on a loaded machine
(frames stamped up to 8 ms early after 10 s). A bin that lies high costs nothing either way.

Before the window spans ``min_span`` s (``ready`` false) the estimate is drift 0 and the least
a − d seen since the (re)start. A device clock that goes backwards (a restart) or jumps forward by
more than ``max_jump`` s beyond the arrival-time step starts the estimate afresh (counted in
``resets``); non-finite inputs are ignored (counted in ``ignored``).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np


class AlignmentError(ValueError):
    """A bad parameter, or a conversion the estimator cannot make (no sample yet, non-finite time)."""


def lower_envelope(xs: list[float], ys: list[float]) -> tuple[float, float]:
    """(intercept, slope) of the line below all points (xs ascending) with the least summed gap to them.

    Maximises intercept + slope·mean(xs) under y_i ≥ intercept + slope·x_i: the edge of the lower
    convex hull above mean(xs). Needs at least two distinct xs.
    """
    hull: list[tuple[float, float]] = []
    for point in zip(xs, ys):
        while len(hull) >= 2:
            (x0, y0), (x1, y1) = hull[-2], hull[-1]
            if (x1 - x0) * (point[1] - y0) - (y1 - y0) * (point[0] - x0) > 0.0:
                break  # strictly convex turn: hull[-1] stays
            hull.pop()
        hull.append(point)
    mean = sum(xs) / len(xs)
    edge = next((k for k in range(len(hull) - 1) if hull[k + 1][0] >= mean), len(hull) - 2)
    (x0, y0), (x1, y1) = hull[edge], hull[edge + 1]
    slope = (y1 - y0) / (x1 - x0)
    return y0 - slope * x0, slope


def consistent_minima(points: list[tuple[float, float]], early: float) -> tuple[list[float], list[float]]:
    """xs, ys of the points (x ascending) without those more than ``early`` below the Theil–Sen line of
    them all (slope: the median of the pairwise slopes; intercept: the median of y − slope·x). All
    of them when fewer than two would be left."""
    x, y = np.array(points).T
    i, j = np.triu_indices(x.size, k=1)
    slope = float(np.median((y[j] - y[i]) / (x[j] - x[i])))
    keep = y - slope * x - float(np.median(y - slope * x)) >= -early
    if keep.sum() < 2:
        keep[:] = True
    return x[keep].tolist(), y[keep].tolist()


class ClockAlignment:
    """Online map from device time [s] to ROS time [s]: t = d (1 + drift) + offset.

    ``update`` costs a few comparisons; each ``bin_width`` of device time one refit over the
    window's bin minima (tens of points).
    """

    def __init__(
        self,
        window: float = 20.0,
        bin_width: float = 0.5,
        min_span: float = 2.0,
        max_jump: float = 1.0,
        transport_latency: float = 0.0,
        bin_rank: int = 5,
        early_bin: float = 1e-3,
    ) -> None:
        """window, bin_width, min_span, max_jump: s of device time; transport_latency L_0 ≥ 0 [s];
        bin_rank ≥ 1: which least point of a bin stands for it; early_bin [s]: a bin minimum this far
        below the rest is left out of the fit."""
        spans = (("window", window), ("bin_width", bin_width), ("min_span", min_span), ("max_jump", max_jump),
                 ("early_bin", early_bin))
        for name, value in spans:
            if not (math.isfinite(value) and value > 0.0):
                raise AlignmentError(f"{name}: expected a finite time > 0 s, got {value!r}")
        if not (math.isfinite(transport_latency) and transport_latency >= 0.0):
            raise AlignmentError(f"transport_latency: expected a finite time >= 0 s, got {transport_latency!r}")
        if isinstance(bin_rank, bool) or not isinstance(bin_rank, int) or bin_rank < 1:
            raise AlignmentError(f"bin_rank: expected an integer >= 1, got {bin_rank!r}")
        if not bin_width * 2 <= min_span <= window:
            raise AlignmentError(
                f"expected 2 bin_width <= min_span <= window, "
                f"got bin_width {bin_width}, min_span {min_span}, window {window}"
            )
        self.window = window
        self.bin_width = bin_width
        self.min_span = min_span
        self.max_jump = max_jump
        self.transport_latency = transport_latency
        self.bin_rank = bin_rank
        self.early_bin = early_bin
        self.resets = 0
        self.ignored = 0
        self.reset()

    def reset(self) -> None:
        """Forget every sample (the counters stay)."""
        self._origin: tuple[float, float] | None = None  # (d0, a0), the first sample: x = d − d0, y = a − a0 − x
        self._last: tuple[float, float] = (0.0, 0.0)  # (d, a) of the latest sample
        self._bins: deque[tuple[float, float]] = deque()  # (x, y) of each closed bin's least y
        self._bin_start = 0.0  # x where the open bin began
        self._bin_lowest: list[tuple[float, float]] = []  # the open bin's bin_rank least (x, y), by y
        self._least_y = math.inf
        self._line = (0.0, 0.0)  # (intercept, slope) of y against x once ready
        self._ready = False

    def update(self, device_time: float, arrival_time: float) -> None:
        """Add one frame: its device timestamp and its arrival time on the ROS clock [s]."""
        if not (math.isfinite(device_time) and math.isfinite(arrival_time)):
            self.ignored += 1
            return
        if self._origin is not None:
            last_d, last_a = self._last
            if device_time < last_d or (device_time - last_d) - (arrival_time - last_a) > self.max_jump:
                self.resets += 1
                self.reset()
        if self._origin is None:
            self._origin = (device_time, arrival_time)
        self._last = (device_time, arrival_time)
        x = device_time - self._origin[0]
        y = (arrival_time - self._origin[1]) - x
        if x - self._bin_start >= self.bin_width:
            self._close_bin()
            self._bin_start = x
        lowest = self._bin_lowest
        if len(lowest) < self.bin_rank or y < lowest[-1][1]:
            k = len(lowest)
            while k > 0 and lowest[k - 1][1] > y:
                k -= 1
            lowest.insert(k, (x, y))
            del lowest[self.bin_rank:]
        self._least_y = min(self._least_y, y)

    def _close_bin(self) -> None:
        """Move the open bin's minimum (its bin_rank-th least point, or the last it has) into the window
        and refit the envelope when it spans min_span."""
        if self._bin_lowest:
            self._bins.append(self._bin_lowest[-1])
        self._bin_lowest = []
        while self._bins and self._bins[-1][0] - self._bins[0][0] > self.window:
            self._bins.popleft()
        self._ready = len(self._bins) >= 2 and self._bins[-1][0] - self._bins[0][0] >= self.min_span
        if self._ready:
            xs, ys = consistent_minima(list(self._bins), self.early_bin)
            self._line = lower_envelope(xs, ys)

    @property
    def ready(self) -> bool:
        """Whether the bin minima span ``min_span``: offset and drift come from the envelope fit."""
        return self._ready

    def _intercept_slope(self) -> tuple[float, float]:
        return self._line if self._ready else (self._least_y, 0.0)

    @property
    def drift(self) -> float:
        """Relative rate error of the device clock (1e-6 = 1 ppm); 0 until ready, NaN before any sample."""
        return math.nan if self._origin is None else self._intercept_slope()[1]

    @property
    def offset(self) -> float:
        """ROS time [s] at device time 0 of the model t = d (1 + drift) + offset; NaN before any sample."""
        if self._origin is None:
            return math.nan
        intercept, slope = self._intercept_slope()
        d0, a0 = self._origin
        return a0 + intercept - d0 * (1.0 + slope) - self.transport_latency

    def to_ros(self, device_time: float) -> float:
        """ROS time [s] at which a frame stamped ``device_time`` [s] was sensed.

        Raises AlignmentError before the first sample or for a non-finite ``device_time``.
        """
        if self._origin is None:
            raise AlignmentError("to_ros: no sample yet, the device clock is unknown")
        if not math.isfinite(device_time):
            raise AlignmentError(f"to_ros: expected a finite device time, got {device_time!r}")
        intercept, slope = self._intercept_slope()
        x = device_time - self._origin[0]
        return self._origin[1] + x * (1.0 + slope) + intercept - self.transport_latency
