"""Estimation accuracy over randomised objects probed on the fake hardware (``imp_ros.sim.probing``).

Each object: kind drawn uniformly from fixed, movable, elastic; radius 3–6 cm, 10 cm tall, placed at
x ∈ [0.42, 0.55] m, y ∈ [−0.15, 0.15] m; elastic: K log-uniform in [50, 2000] N/m, D uniform in
[1, 30] N·s/m, mass 0.1–0.3 kg, friction 0.05–0.2; movable: mass 0.3–1.0 kg, friction 0.3–0.8 (a
sliding force μ m g ≥ 0.9 N, above the skin's 0.2 N contact threshold). Relative errors |K̂ − K| / K
and |D̂ − D| / D over the elastic objects (percentiles 50, 90, 99); classification accuracy over all
(``unknown`` counts as wrong).

D̂ holds the elastic object's table friction as well: Coulomb friction μ m g sign(ẋ) under a
sinusoidal push of amplitude A acts like a damping 4 μ m g / (π ω A), large for stiff springs (small
A); without table friction D̂ is within a few % (test_probing). K̂ is not affected (friction is in
phase with ẋ, not with Δx).
"""

from __future__ import annotations

import time

import numpy as np

from imp_ros.core.scenario import ObjectSpec
from imp_ros.sim.probing import ProbeResult, default_setup, probe_object

KINDS = ("fixed", "movable", "elastic")


def random_object(rng: np.random.Generator, index: int) -> ObjectSpec:
    """One randomised object (see the module docstring)."""
    kind = KINDS[rng.integers(len(KINDS))]
    place = {"name": f"object{index}", "x": rng.uniform(0.42, 0.55), "y": rng.uniform(-0.15, 0.15),
             "radius": rng.uniform(0.03, 0.06), "height": 0.10}
    if kind == "elastic":
        return ObjectSpec(kind=kind, **place, mass=rng.uniform(0.1, 0.3), friction=rng.uniform(0.05, 0.2),
                          stiffness=float(np.exp(rng.uniform(np.log(50.0), np.log(2000.0)))),
                          damping=rng.uniform(1.0, 30.0))
    if kind == "movable":
        return ObjectSpec(kind=kind, **place, mass=rng.uniform(0.3, 1.0), friction=rng.uniform(0.3, 0.8))
    return ObjectSpec(kind=kind, **place)


def accuracy_table(results: list[ProbeResult]) -> dict[str, float]:
    """K and D relative error percentiles [%] over the elastic results, classification accuracy [%] over all."""
    elastic = [r for r in results if r.truth.kind == "elastic"]
    k_error = np.array([abs(r.estimate.stiffness - r.truth.stiffness) / r.truth.stiffness for r in elastic]) * 100
    d_error = np.array([abs(r.estimate.damping - r.truth.damping) / r.truth.damping for r in elastic]) * 100
    table = {"objects": float(len(results)), "elastic": float(len(elastic)),
             "classification_accuracy_pct": 100.0 * np.mean([r.classification == r.truth.kind for r in results]),
             "unknown": float(sum(r.classification == "unknown" for r in results))}
    for q in (50, 90, 99):
        table[f"k_error_p{q}_pct"] = float(np.percentile(k_error, q)) if k_error.size else float("nan")
        table[f"d_error_p{q}_pct"] = float(np.percentile(d_error, q)) if d_error.size else float("nan")
    return table


def bench_probing(objects: int = 100, seed: int = 0, duration: float = 4.0) -> dict[str, float]:
    """Probe ``objects`` randomised objects for ``duration`` [s] each: the accuracy table and the wall time [s]."""
    rng = np.random.default_rng(seed)
    setup = default_setup()
    start = time.perf_counter()
    results = [probe_object(random_object(rng, i), duration, seed + i, setup=setup) for i in range(objects)]
    table = accuracy_table(results)
    table["wall_s"] = time.perf_counter() - start
    return table


if __name__ == "__main__":
    for key, value in bench_probing().items():
        print(f"{key}: {value:.2f}")
