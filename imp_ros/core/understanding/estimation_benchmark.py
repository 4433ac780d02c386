"""Synthetic probing pairs, and the benchmark of contact-model estimation and classification on them.

A probe: over ``duration`` s the contact point advances ``travel`` m along the push direction with a
wavering speed, Δx(t) = travel (t/T + w sin(ωt)), ẋ its exact derivative; the force is
F = K Δx + D ẋ + C. Each is measured with independent Gaussian noise (the regressors come from
independent measurements, as on the robot: contact-point positions and joint velocities). Random
objects: elastic (K ∈ [50, 2000] N/m, D ∈ [1, 30] N·s/m, pushed to 5–20 N), movable (K = 0,
D ∈ [0, 2] N·s/m, C ∈ [0.5, 20] N, 2–10 cm of sliding) and fixed (K = 10⁵ N/m, pushed to 5–20 N).
"""

from __future__ import annotations

import time

import numpy as np

from imp_ros.core.understanding.classification import classify
from imp_ros.core.understanding.estimation import RecursiveEstimator, batch_estimate


def probe_pairs(
    theta: np.ndarray,
    travel: float,
    n: int = 300,
    duration: float = 3.0,
    wobble: float = 0.05,
    displacement_noise: float = 1e-4,
    velocity_noise: float = 1e-3,
    force_noise: float = 0.1,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Measured (Δx [m], ẋ [m/s], F [N]) of ``n`` pairs of a probe of θ = [K, D, C] over ``travel`` m;
    wobble: relative amplitude of the sinusoid (ω = 4 rad/s); noises: standard deviations [m, m/s, N]."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, duration, n)
    dx = travel * (t / duration + wobble * np.sin(4.0 * t))
    v = travel * (1.0 / duration + 4.0 * wobble * np.cos(4.0 * t))
    force = theta[0] * dx + theta[1] * v + theta[2]
    return (dx + rng.normal(0.0, displacement_noise, n), v + rng.normal(0.0, velocity_noise, n),
            force + rng.normal(0.0, force_noise, n))


def random_object(rng: np.random.Generator) -> tuple[str, np.ndarray, float]:
    """(class, θ = [K, D, C], travel [m]) of a random fixed, movable or elastic object."""
    kind = str(rng.choice(["fixed", "movable", "elastic"]))
    if kind == "movable":
        return kind, np.array([0.0, rng.uniform(0.0, 2.0), rng.uniform(0.5, 20.0)]), float(rng.uniform(0.02, 0.1))
    stiffness = 1e5 if kind == "fixed" else float(np.exp(rng.uniform(np.log(50.0), np.log(2000.0))))
    damping = 0.0 if kind == "fixed" else float(rng.uniform(1.0, 30.0))
    return kind, np.array([stiffness, damping, 0.0]), float(rng.uniform(5.0, 20.0) / stiffness)


def bench_estimation(objects: int = 300, seed: int = 0) -> dict[str, float]:
    """RecursiveEstimator.update and estimate (after every update, as a node would), batch_estimate
    (300 pairs) costs [µs], and classification
    of ``objects`` random probes (300 pairs each, recursive estimate): accuracy, unknown fraction and
    the elastic objects' stiffness error [%]."""
    rng = np.random.default_rng(seed)
    updates, estimates, batches, errors = [], [], [], []
    correct = unknown = 0
    for index in range(objects):
        kind, theta, travel = random_object(rng)
        dx, v, force = probe_pairs(theta, travel, seed=seed + index)
        estimator = RecursiveEstimator()
        for a, b, c in zip(dx.tolist(), v.tolist(), force.tolist()):
            begin = time.perf_counter()
            estimator.update(a, b, c)
            middle = time.perf_counter()
            est = estimator.estimate()
            estimates.append(time.perf_counter() - middle)
            updates.append(middle - begin)
        begin = time.perf_counter()
        batch_estimate(dx, v, force)
        batches.append(time.perf_counter() - begin)
        label = classify(est, float(force.max()), float(np.ptp(dx)))
        correct += label == kind
        unknown += label == "unknown"
        if kind == "elastic":
            errors.append(abs(est.stiffness / theta[0] - 1.0) * 100.0)
    micros = {name: np.array(values) * 1e6 for name, values in
              (("update", updates), ("estimate", estimates), ("batch", batches))}
    result = {f"{name}_us_{stat}": float(fn(values)) for name, values in micros.items()
              for stat, fn in (("mean", np.mean), ("p99", lambda x: np.percentile(x, 99)))}
    result.update(classification_accuracy=correct / objects, unknown_fraction=unknown / objects,
                  stiffness_error_pct_p99=float(np.percentile(errors, 99)),
                  stiffness_error_pct_max=float(np.max(errors)))
    return result
