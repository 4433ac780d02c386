"""Cost and accuracy of the object domain from proximity (ObjectTracker, fit_circle), on one core, no simulator.

The skin is modelled analytically here: the probe's side ring (16 level taxels on a 2 cm radius,
``config/skin/patches.yaml: tool_side``, 4 rings at the same x, y) casts rays of 0.10 m along its
normals; a ray meets a cylinder of centre c, radius r at d = −b − √(b² − ‖w‖² + r²), w = p − c,
b = w·n, and reads d + N(0, σ²), σ = 0.5 mm (``sim.skin.SkinNoise``).
"""

from __future__ import annotations

import time

import numpy as np

from imp_ros.core.understanding.object_tracker import ObjectTracker

RING_TAXELS = 16
RINGS = 4
TOOL_RADIUS = 0.02  # m
RANGE = 0.10  # m
NOISE = 0.0005  # m
STEP = 0.004  # m of tool travel between readings
PERIOD = 0.02  # s between readings
STATISTICS = ("median", "mean", "p99")


def ring_hits(tool: np.ndarray, centres: np.ndarray, radii: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Surface points (k, 2) [m] the side rings at ``tool`` (2,) [m] see on discs (m, 2), (m,) [m], noisy."""
    bearings = 2.0 * np.pi * np.arange(RING_TAXELS) / RING_TAXELS
    normals = np.column_stack([np.cos(bearings), np.sin(bearings)])
    starts = tool + TOOL_RADIUS * normals
    w = starts[:, None, :] - centres[None, :, :]
    b = np.einsum("tmk,tk->tm", w, normals)
    disc = b**2 - (np.sum(w * w, axis=2) - radii**2)
    with np.errstate(invalid="ignore"):
        d = np.where(disc >= 0.0, -b - np.sqrt(disc), np.inf)
    d = np.where(d > 0.0, d, np.inf).min(axis=1)
    seen = d <= RANGE
    distance = np.repeat(d[seen], RINGS) + rng.normal(0.0, NOISE, seen.sum() * RINGS)
    return np.repeat(starts[seen], RINGS, axis=0) + distance[:, None] * np.repeat(normals[seen], RINGS, axis=0)


def scene(count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``count`` discs (centres, radii) [m] 4 cm apart or more, radii 3–8 cm, on a 1 m square."""
    centres, radii = [], []
    while len(centres) < count:
        c, r = rng.uniform(0.0, 1.0, 2), rng.uniform(0.03, 0.08)
        if all(np.linalg.norm(c - o) > r + q + 0.04 for o, q in zip(centres, radii)):
            centres.append(c)
            radii.append(r)
    return np.array(centres), np.array(radii)


def update_cost(objects: int, readings: int = 2000, hits: int = 20, seed: int = 0) -> tuple[float, float, float, int]:
    """µs per ``update`` (median, mean, p99) with ``hits`` points a reading on 1–3 of ``objects`` known
    discs, and the number of tracks at the end."""
    rng = np.random.default_rng(seed)
    centres, radii = scene(objects, rng)
    tracker = ObjectTracker()

    def reading() -> np.ndarray:
        seen = rng.choice(objects, rng.integers(1, 4), replace=False)
        disc = rng.choice(seen, hits - 1)
        bearings = rng.uniform(0.0, 2.0 * np.pi, hits - 1)
        points = centres[disc] + radii[disc, None] * np.column_stack([np.cos(bearings), np.sin(bearings)])
        return np.vstack([points + rng.normal(0.0, NOISE, points.shape), rng.uniform(0.0, 1.0, (1, 2))])

    for i in range(40 * objects):  # until every disc is a track
        tracker.update(i * PERIOD, reading())
    durations = []
    for i in range(readings):
        points = reading()
        start = time.perf_counter()
        tracker.update((40 * objects + i) * PERIOD, points)
        durations.append(time.perf_counter() - start)
    micro = np.array(durations) * 1e6
    return float(np.median(micro)), float(micro.mean()), float(np.percentile(micro, 99)), len(tracker.tracks())


def wall_cost(readings: int = 1000, hits: int = 20, seed: int = 0) -> tuple[float, float, float]:
    """µs per ``update`` (median, mean, p99) when every reading's ``hits`` points lie on a straight wall: the
    worst case, nothing is explained and the pending points are fitted over and over."""
    rng = np.random.default_rng(seed)
    tracker = ObjectTracker()
    durations = []
    for i in range(readings):
        points = np.column_stack([rng.uniform(0.0, 0.3, hits), rng.normal(0.0, NOISE, hits)])
        start = time.perf_counter()
        tracker.update(i * PERIOD, points)
        durations.append(time.perf_counter() - start)
    micro = np.array(durations[readings // 5:]) * 1e6  # once the pending points are full
    return float(np.median(micro)), float(micro.mean()), float(np.percentile(micro, 99))


def pass_by_errors(cylinders: int = 120, seed: int = 1) -> tuple[np.ndarray, np.ndarray, int]:
    """Centre and radius errors [m] of the track of each of ``cylinders`` random cylinders (radius
    3–10 cm) that the probe passes in a straight line, 1–6 cm from its side, over ±15 cm; and how many
    cylinders did not give exactly one track."""
    rng = np.random.default_rng(seed)
    centre_errors, radius_errors, missed = [], [], 0
    for _ in range(cylinders):
        radius = rng.uniform(0.03, 0.10)
        centre = np.zeros(2)
        heading = rng.uniform(0.0, 2.0 * np.pi)
        along, across = np.array([np.cos(heading), np.sin(heading)]), np.array([-np.sin(heading), np.cos(heading)])
        offset = radius + TOOL_RADIUS + rng.uniform(0.01, 0.06)
        tracker = ObjectTracker()
        for i, s in enumerate(np.arange(-0.15, 0.15, STEP)):
            tool = centre + offset * across + s * along
            tracker.update(i * PERIOD, ring_hits(tool, centre[None, :], np.array([radius]), rng))
        tracks = tracker.tracks()
        if len(tracks) != 1:
            missed += 1
            continue
        centre_errors.append(np.linalg.norm(tracks[0].centre - centre))
        radius_errors.append(abs(tracks[0].radius - radius))
    return np.array(centre_errors), np.array(radius_errors), missed


def bench_objects() -> dict[str, float]:
    """Tracker update cost [µs] with 3 and 10 tracks, ~20 hits a reading, and with a wall; circle
    accuracy [mm] over 120 cylinders passed by the probe (median, p95, max)."""
    results: dict[str, float] = {}
    for objects in (3, 10):
        *costs, tracks = update_cost(objects)
        results.update({f"update_us_{label}_{objects}_objects": cost for label, cost in zip(STATISTICS, costs)})
        results[f"tracks_{objects}_objects"] = float(tracks)
    results.update({f"update_us_{label}_wall": cost for label, cost in zip(STATISTICS, wall_cost())})
    centre_errors, radius_errors, missed = pass_by_errors()
    for name, errors in (("centre", centre_errors), ("radius", radius_errors)):
        for label, q in (("median", 50), ("p95", 95), ("max", 100)):
            results[f"{name}_error_mm_{label}"] = float(np.percentile(errors, q) * 1e3)
    results["cylinders"] = float(len(centre_errors) + missed)
    results["cylinders_not_one_track"] = float(missed)
    return results


if __name__ == "__main__":
    for key, value in bench_objects().items():
        print(f"{key}: {value:.3f}")
