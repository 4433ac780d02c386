"""Robust circle fit of object outlines (imp_ros/core/understanding/circle_fit.py): arcs as the skin sees them."""

from __future__ import annotations

import numpy as np
import pytest

from imp_ros.core.understanding.circle_fit import CircleFitError, FitParams, RadiusPrior, circles_through, fit_circle

NOISE = 0.0005  # m, the simulated skin's proximity noise


def arc(rng: np.random.Generator, centre: np.ndarray, radius: float, span_deg: float, count: int,
        outliers: int = 0) -> np.ndarray:
    """Noisy points on an arc of ``span_deg`` about a random bearing, plus outliers scattered about the disc."""
    bearings = rng.uniform(0.0, 2 * np.pi) + np.radians(span_deg) * rng.uniform(-0.5, 0.5, count)
    points = centre + radius * np.column_stack([np.cos(bearings), np.sin(bearings)]) + rng.normal(0, NOISE, (count, 2))
    stray = centre + rng.uniform(-2 * radius, 2 * radius, (outliers, 2))
    return rng.permutation(np.vstack([points, stray]))


@pytest.mark.parametrize("span_deg, count", [(30, 200), (60, 80), (120, 60), (360, 60)])
def test_arcs_with_outliers_give_centre_and_radius_within_1_cm(span_deg, count):
    rng = np.random.default_rng(span_deg)
    for trial in range(20):
        centre, radius = rng.uniform(0.3, 0.7, 2), rng.uniform(0.03, 0.08)
        points = arc(rng, centre, radius, span_deg, count, outliers=count // 10)
        fit = fit_circle(points)
        assert fit is not None, (trial, radius)
        assert np.linalg.norm(fit.centre - centre) < 0.01, (trial, radius, fit)
        assert abs(fit.radius - radius) < 0.01, (trial, radius, fit)
        assert fit.inliers.sum() >= 0.9 * count


def test_wide_arcs_are_fitted_to_a_millimetre_and_flagged_as_certain():
    rng = np.random.default_rng(7)
    centre, radius = np.array([0.5, -0.2]), 0.06
    short, wide = (fit_circle(arc(rng, centre, radius, span, 100, outliers=10)) for span in (30, 180))
    assert abs(wide.radius - radius) < 0.001 and np.linalg.norm(wide.centre - centre) < 0.001
    assert wide.radius_std < 0.001 < short.radius_std
    assert wide.rms_residual == pytest.approx(NOISE, rel=0.3)


def test_short_arc_radius_leans_on_the_prior_and_stays_in_its_bounds():
    rng = np.random.default_rng(3)
    centre, radius = np.array([0.5, 0.0]), 0.06
    points = arc(rng, centre, radius, 20, 100)
    loose = fit_circle(points, params=FitParams(prior=RadiusPrior(0.02, 0.15, 0.06, 1.0)))
    tight = fit_circle(points, params=FitParams(prior=RadiusPrior(0.02, 0.15, 0.06, 0.002)))
    bounded = fit_circle(points, params=FitParams(prior=RadiusPrior(0.02, 0.05, 0.04, 0.03)))
    assert abs(tight.radius - radius) < abs(loose.radius - radius) or abs(tight.radius - radius) < 1e-3
    assert tight.radius_std < loose.radius_std
    assert bounded.radius <= 0.05


def test_a_stray_point_far_along_the_circle_does_not_decide_a_short_arc():
    rng = np.random.default_rng(11)
    centre, radius = np.array([0.4, 0.1]), 0.05
    points = arc(rng, centre, radius, 40, 100)
    bearing = np.arctan2(*(points.mean(axis=0) - centre)[::-1]) + np.pi  # opposite side, on a circle 2 cm wider
    stray = centre + (radius + 0.02) * np.array([np.cos(bearing), np.sin(bearing)])
    fit = fit_circle(np.vstack([points, stray, stray + 0.0005]))
    assert abs(fit.radius - radius) < 0.01 and not fit.inliers[-2:].any()


def test_arc_span_is_the_bearing_extent_of_the_inliers():
    bearings = np.radians(np.linspace(-40.0, 40.0, 50))
    points = np.array([0.5, 0.1]) + 0.05 * np.column_stack([np.cos(bearings), np.sin(bearings)])
    assert np.degrees(fit_circle(points).arc_span) == pytest.approx(80.0, abs=0.1)


def test_zero_weight_points_do_not_count():
    rng = np.random.default_rng(5)
    centre, radius = np.array([0.5, 0.1]), 0.05
    points = arc(rng, centre, radius, 120, 40)
    wrong = arc(rng, centre + 0.02, 0.07, 120, 40)
    weights = np.r_[np.ones(40), np.zeros(40)]
    fit = fit_circle(np.vstack([points, wrong]), weights)
    assert np.linalg.norm(fit.centre - centre) < 0.001 and not fit.inliers[40:].any()


@pytest.mark.parametrize("points", [
    np.empty((0, 2)),
    np.array([[0.1, 0.2], [0.2, 0.3]]),
    np.tile([[0.4, 0.1]], (20, 1)),  # one taxel reading the same spot: no outline
    np.column_stack([np.linspace(0.3, 0.5, 30), np.full(30, 0.1)]),  # collinear: which side?
    np.column_stack([np.linspace(0.3, 0.5, 30), 0.1 + np.random.default_rng(0).normal(0, NOISE, 30)]),
])
def test_degenerate_point_sets_give_no_circle(points):
    assert fit_circle(points) is None


@pytest.mark.parametrize("points, weights", [
    (np.array([[0.1, 0.2], [np.nan, 0.3], [0.2, 0.1], [0.3, 0.3], [0.0, 0.1]]), None),
    (np.array([[0.1, 0.2], [np.inf, 0.3], [0.2, 0.1], [0.3, 0.3], [0.0, 0.1]]), None),
    (np.zeros((6, 3)), None),
    (np.zeros(6), None),
    (np.zeros((6, 2)), np.ones(5)),
    (np.zeros((6, 2)), -np.ones(6)),
    (np.zeros((6, 2)), np.full(6, np.nan)),
])
def test_bad_input_raises_a_named_error(points, weights):
    with pytest.raises(CircleFitError):
        fit_circle(points, weights)


def test_bad_settings_raise_a_named_error():
    with pytest.raises(CircleFitError, match="radius prior"):
        RadiusPrior(minimum=0.1, maximum=0.05)
    with pytest.raises(CircleFitError, match="min_points"):
        FitParams(min_points=2)
    with pytest.raises(CircleFitError, match="noise_floor"):
        FitParams(noise_floor=np.nan)


def test_circumcircles_of_triangles_and_collinear_triples():
    angles = np.radians([10.0, 100.0, 250.0])
    on = np.array([0.3, -0.1]) + 0.07 * np.column_stack([np.cos(angles), np.sin(angles)])
    centres, radii = circles_through(on[None, 0], on[None, 1], on[None, 2])
    np.testing.assert_allclose(centres[0], [0.3, -0.1], atol=1e-12)
    assert radii[0] == pytest.approx(0.07)
    line = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])
    assert np.isinf(circles_through(line[None, 0], line[None, 1], line[None, 2])[1][0])
