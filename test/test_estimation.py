"""Least-squares contact-model estimation: convergence, covariance, recursive = batch, confidence, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from imp_ros.core.understanding.estimation import (
    ConfidenceParams,
    EstimationError,
    RecursiveEstimator,
    batch_estimate,
    regressors,
)
from imp_ros.core.understanding.estimation_benchmark import bench_estimation, probe_pairs

THETA = np.array([500.0, 10.0, 2.0])  # K [N/m], D [N·s/m], C [N]


def pairs(n: int, seed: int, theta: np.ndarray = THETA, force_noise: float = 0.2, sensor_noise: float = 0.0,
          travel: float = 0.04, wobble: float = 0.1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 4 s probe: Δx a ramp plus a sinusoid, ẋ its exact derivative, both with ``sensor_noise``."""
    return probe_pairs(theta, travel, n=n, duration=4.0, wobble=wobble, displacement_noise=sensor_noise,
                       velocity_noise=sensor_noise, force_noise=force_noise, seed=seed)


def recursive(dx: np.ndarray, v: np.ndarray, force: np.ndarray, forgetting: float = 1.0) -> RecursiveEstimator:
    estimator = RecursiveEstimator(forgetting)
    for a, b, c in zip(dx, v, force):
        estimator.update(float(a), float(b), float(c))
    return estimator


def test_noise_free_pairs_give_the_true_parameters_exactly():
    est = batch_estimate(*pairs(100, 0, force_noise=0.0))
    np.testing.assert_allclose(est.theta, THETA, rtol=1e-9)
    assert est.criterion < 1e-18 and est.confidence == pytest.approx(1.0)


def test_stiffness_error_shrinks_as_pairs_grow():
    medians = [np.median([abs(batch_estimate(*pairs(n, seed, sensor_noise=1e-5)).stiffness - THETA[0])
                          for seed in range(30)]) for n in (50, 200, 1000)]
    assert medians[0] > medians[1] > medians[2]
    assert medians[2] < 0.01 * THETA[0]


def test_covariance_matches_the_spread_over_seeds():
    estimates = [batch_estimate(*pairs(200, seed, force_noise=0.5)) for seed in range(300)]
    spread = np.std([e.theta for e in estimates], axis=0)
    predicted = np.sqrt(np.mean([np.diag(e.covariance) for e in estimates], axis=0))
    assert np.all(spread / predicted < 1.5) and np.all(predicted / spread < 1.5)
    assert np.median([e.noise_std for e in estimates]) == pytest.approx(0.5, rel=0.05)


def test_criterion_is_the_residual_sum_of_squares_of_eq_15():
    dx, v, force = pairs(60, 3)
    h = regressors(dx, v)
    projector = np.eye(60) - h @ np.linalg.inv(h.T @ h) @ h.T
    est = batch_estimate(dx, v, force)
    assert est.criterion == pytest.approx(float(force @ projector @ force), rel=1e-8)
    assert est.noise_std == pytest.approx(math.sqrt(est.criterion / 57))


def test_recursive_estimate_equals_batch_with_forgetting_one():
    dx, v, force = pairs(400, 4)
    batch, online = batch_estimate(dx, v, force), recursive(dx, v, force).estimate()
    np.testing.assert_allclose(online.theta, batch.theta, rtol=1e-6)
    np.testing.assert_allclose(online.covariance, batch.covariance, rtol=1e-6)
    assert online.criterion == pytest.approx(batch.criterion, rel=1e-6)
    assert online.confidence == pytest.approx(batch.confidence, rel=1e-6)
    assert (online.pairs, online.displacement_span, online.force_scale) == pytest.approx(
        (batch.pairs, batch.displacement_span, batch.force_scale))


@given(st.lists(st.tuples(st.floats(-0.1, 0.1), st.floats(-0.5, 0.5), st.floats(-50.0, 50.0)), min_size=0, max_size=30))
def test_recursive_equals_batch_on_any_pairs(rows):
    dx, v, force = (np.array(column, dtype=float) for column in zip(*rows)) if rows else (np.zeros(0),) * 3
    batch, online = batch_estimate(dx, v, force), recursive(dx, v, force).estimate()
    assert online.pairs == batch.pairs and online.confidence == pytest.approx(batch.confidence, abs=1e-6)
    if batch.condition < 1e6:
        np.testing.assert_allclose(online.theta, batch.theta, rtol=1e-6, atol=1e-6 * np.abs(batch.theta).max())


def test_forgetting_tracks_a_change_of_stiffness():
    first, second = pairs(500, 5), pairs(500, 6, theta=np.array([1500.0, 10.0, 2.0]))
    tracking, remembering = RecursiveEstimator(0.98), RecursiveEstimator(1.0)
    for a, b, c in zip(*(np.concatenate(parts) for parts in zip(first, second))):
        tracking.update(float(a), float(b), float(c))
        remembering.update(float(a), float(b), float(c))
    assert tracking.estimate().stiffness == pytest.approx(1500.0, rel=0.02)
    assert abs(remembering.estimate().stiffness - 1500.0) > 200.0
    assert tracking.estimate().weight == pytest.approx(1.0 / (1.0 - 0.98), rel=1e-3)


@given(st.sampled_from([0.9, 0.97, 0.995]), st.integers(0, 1000))
def test_forgetting_equals_weighted_least_squares(forgetting, seed):
    dx, v, force = pairs(150, seed, force_noise=1.0)
    weights = np.sqrt(forgetting ** np.arange(149, -1, -1))
    expected = np.linalg.lstsq(regressors(dx, v) * weights[:, None], force * weights, rcond=None)[0]
    est = recursive(dx, v, force, forgetting).estimate()
    np.testing.assert_allclose(est.theta, expected, rtol=1e-8)
    assert est.weight == pytest.approx(float(np.sum(weights ** 2)))
    residual = (force - regressors(dx, v) @ expected) * weights
    assert est.criterion == pytest.approx(float(residual @ residual), rel=1e-8)


def test_overflowing_forces_give_no_confidence():
    dx, v, _ = pairs(100, 17)
    with np.errstate(over="ignore"):  # finite forces whose squares overflow: J1 and F_rms are ∞
        assert batch_estimate(dx, v, np.full(100, 1e200) * (1.0 + dx)).confidence == 0.0


def test_confidence_rises_as_pairs_accumulate():
    dx, v, force = pairs(1000, 7, force_noise=1.0)
    estimator, sigmas = RecursiveEstimator(), []
    for k, (a, b, c) in enumerate(zip(dx, v, force), start=1):
        estimator.update(float(a), float(b), float(c))
        if k in (10, 50, 200, 1000):
            sigmas.append(estimator.estimate().confidence)
    assert sigmas[0] == 0.0  # fewer than min_pairs
    assert sigmas[1] < sigmas[2] < sigmas[3] and sigmas[3] > 0.8


def test_velocity_as_a_fixed_multiple_of_displacement_is_detected():
    dx, _, _ = pairs(500, 8)
    degenerate = 3.0 * dx  # the authors' code: ẋ derived from Δx, K and D inseparable
    force = 500.0 * dx + 10.0 * degenerate + 2.0 + np.random.default_rng(8).normal(0.0, 0.2, 500)
    est = batch_estimate(dx, degenerate, force)
    assert est.condition > 1e10 and est.confidence == 0.0 and not np.all(np.isfinite(est.covariance))
    assert recursive(dx, degenerate, force).estimate().confidence == 0.0
    independent = batch_estimate(*pairs(500, 8))
    assert independent.condition < 100.0 and independent.confidence > 0.8


def test_velocity_nearly_a_multiple_of_displacement_keeps_confidence_low():
    dx, _, _ = pairs(500, 9)
    rng = np.random.default_rng(9)
    velocity = 3.0 * dx + rng.normal(0.0, 1e-5, 500)
    force = 500.0 * dx + 10.0 * velocity + 2.0 + rng.normal(0.0, 0.2, 500)
    assert batch_estimate(dx, velocity, force).confidence < 0.1


def test_unexcited_displacement_gives_no_confidence():
    v = np.full(200, 0.0)
    force = np.linspace(0.0, 20.0, 200)
    est = batch_estimate(np.zeros(200), v, force)
    assert est.confidence == 0.0 and est.condition == math.inf


def test_too_few_pairs_give_an_estimate_with_zero_confidence():
    for n in range(5):
        est = batch_estimate(*pairs(n, 10))
        assert est.pairs == n and est.confidence == 0.0
        assert est.noise_std == math.inf or n > 3
    assert RecursiveEstimator().estimate().confidence == 0.0


def test_non_finite_pairs_are_rejected_and_counted():
    estimator = RecursiveEstimator()
    dx, v, force = pairs(100, 11)
    for k, (a, b, c) in enumerate(zip(dx, v, force)):
        estimator.update(float(a), float(b), float(c))
        if k % 10 == 0:
            assert not estimator.update(math.nan, float(b), float(c))
            assert not estimator.update(float(a), math.inf, float(c))
            assert not estimator.update(float(a), float(b), -math.inf)
    assert (estimator.pairs, estimator.rejected) == (100, 30)
    np.testing.assert_allclose(estimator.estimate().theta, batch_estimate(dx, v, force).theta, rtol=1e-6)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_batch_refuses_non_finite_values(bad):
    dx, v, force = pairs(20, 12)
    for column in (dx, v, force):
        column[5] = bad
        with pytest.raises(EstimationError, match="non-finite"):
            batch_estimate(dx, v, force)
        column[5] = 0.0


def test_batch_refuses_mismatched_shapes():
    with pytest.raises(EstimationError, match="shape"):
        batch_estimate(np.zeros(5), np.zeros(4), np.zeros(5))
    with pytest.raises(EstimationError, match="shape"):
        batch_estimate(np.zeros(5), np.zeros(5), np.zeros(6))
    with pytest.raises(EstimationError, match="shape"):
        regressors(np.zeros((5, 1)), np.zeros((5, 1)))


@pytest.mark.parametrize("forgetting", [0.0, -0.5, 1.01, math.nan])
def test_bad_forgetting_factor_is_refused(forgetting):
    with pytest.raises(EstimationError, match="forgetting"):
        RecursiveEstimator(forgetting)


def test_confidence_needs_min_pairs_and_a_bounded_condition():
    dx, v, force = pairs(30, 13)
    assert batch_estimate(dx, v, force, ConfidenceParams(min_pairs=31)).confidence == 0.0
    assert batch_estimate(dx, v, force, ConfidenceParams(max_condition=1.0)).confidence == 0.0
    assert batch_estimate(dx, v, force).confidence > 0.0


def test_confidence_rises_with_excitation():
    narrow, wide = (batch_estimate(*pairs(200, 14, force_noise=1.0, travel=travel)) for travel in (0.01, 0.04))
    assert narrow.confidence < wide.confidence
    still, wobbling = (batch_estimate(*pairs(200, 14, force_noise=1.0, wobble=w)) for w in (0.01, 0.1))
    assert still.confidence < wobbling.confidence


def test_confidence_falls_with_the_residual():
    quiet, noisy = (batch_estimate(*pairs(200, 15, force_noise=noise)) for noise in (0.1, 2.0))
    assert noisy.noise_std > quiet.noise_std and noisy.confidence < quiet.confidence


def test_declared_displacement_noise_counts_the_stiffness_bias():
    stiff = np.array([2000.0, 10.0, 0.0])
    dx, v, force = probe_pairs(stiff, 0.005, n=1000, displacement_noise=5e-4, velocity_noise=1e-3, seed=16)
    est = batch_estimate(dx, v, force)
    assert est.stiffness < 0.9 * stiff[0]  # least squares: noise in Δx biases K towards 0
    assert est.confidence > 0.8  # ... which the residual alone does not show
    declared = batch_estimate(dx, v, force, ConfidenceParams(displacement_noise=5e-4, velocity_noise=1e-3))
    assert declared.confidence < 0.5
    longer = probe_pairs(stiff, 0.02, n=1000, displacement_noise=5e-4, velocity_noise=1e-3, seed=16)
    settled = batch_estimate(*longer, ConfidenceParams(displacement_noise=5e-4, velocity_noise=1e-3))
    assert settled.confidence > 0.8 and settled.stiffness == pytest.approx(stiff[0], rel=0.05)


@pytest.mark.parametrize("field,value", [("min_pairs", 3), ("max_condition", 0.5), ("tolerance", 0.0),
                                         ("displacement_noise", -1e-3), ("velocity_noise", math.nan)])
def test_bad_confidence_parameters_are_refused(field, value):
    with pytest.raises(EstimationError, match=field):
        ConfidenceParams(**{field: value})


def test_benchmark_classifies_random_objects_and_reports_costs():
    result = bench_estimation(objects=40)
    assert result["classification_accuracy"] >= 0.98 and result["stiffness_error_pct_max"] < 10.0
    assert 0.0 < result["update_us_mean"] < 50.0 and 0.0 < result["estimate_us_mean"] < 500.0
