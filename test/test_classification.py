"""Classification of contact models: fixed, movable, elastic or unknown."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imp_ros.core.understanding.classification import CLASSES, ClassificationError, ClassifierParams, classify
from imp_ros.core.understanding.estimation import batch_estimate
from imp_ros.core.understanding.estimation_benchmark import probe_pairs


def push(stiffness: float, damping: float, constant: float, travel: float, seed: int = 0, n: int = 300,
         wobble: float = 0.05):
    """The estimate, max F [N] and displacement span [m] of a probe over ``travel`` m."""
    dx, v, force = probe_pairs(np.array([stiffness, damping, constant]), travel, n=n, wobble=wobble, seed=seed)
    return batch_estimate(dx, v, force), float(force.max()), float(np.ptp(dx))


@pytest.mark.parametrize("stiffness,damping", [(50.0, 1.0), (300.0, 10.0), (2000.0, 30.0)])
def test_spring_with_damping_is_elastic(stiffness, damping):
    est, force, span = push(stiffness, damping, 0.0, 10.0 / stiffness + 0.01)
    assert classify(est, force, span) == "elastic"


@pytest.mark.parametrize("friction", [1.0, 8.0, 20.0])
def test_sliding_under_a_constant_force_is_movable(friction):
    est, force, span = push(0.0, 0.5, friction, 0.05)
    assert classify(est, force, span) == "movable"


@pytest.mark.parametrize("stiffness,damping,constant,kind", [(0.0, 1.0, 6.0, "movable"), (400.0, 10.0, 0.0, "elastic")])
def test_a_steady_push_is_classified_though_damping_and_constant_force_are_collinear(stiffness, damping, constant, kind):
    est, force, span = push(stiffness, damping, constant, 0.03, wobble=0.0)
    assert est.condition > 10.0  # ẋ ≈ constant: D and C nearly inseparable, K and their sum are not
    assert classify(est, force, span) == kind


def test_no_displacement_under_the_probing_force_is_fixed_whatever_the_fit():
    est, _, _ = push(0.0, 0.0, 0.0, 0.0)
    assert classify(est, 6.0, 0.001) == "fixed"
    assert classify(est, 4.0, 0.001) == "unknown"  # not pushed hard enough yet


def test_a_moving_object_without_confidence_is_unknown_until_it_has_given_way():
    est, force, span = push(300.0, 10.0, 0.0, 0.02, n=10)
    assert est.confidence == 0.0
    assert classify(est, force, span) == "unknown"
    assert classify(est, force, 0.029) == "unknown"


@pytest.mark.parametrize("stiffness,constant,kind", [(0.0, 3.0, "movable"), (150.0, 0.0, "elastic")])
def test_an_object_that_gave_way_3_cm_is_operable_and_its_kind_read_from_an_unconfident_fit(stiffness, constant, kind):
    est, force, span = push(stiffness, 2.0, constant, 0.035, n=15)  # too few pairs for any confidence
    assert est.confidence < ClassifierParams().confidence_threshold
    assert classify(est, force, span) == kind
    assert classify(est, force, 0.02) == "unknown"


def test_a_weak_spring_under_friction_is_movable():
    est, force, span = push(30.0, 0.0, 10.0, 0.02)  # spring share 0.6 N of 10.6 N
    assert est.stiffness == pytest.approx(30.0, rel=0.2)
    assert classify(est, force, span) == "movable"


def test_stiffness_below_the_elastic_minimum_is_movable():
    est, force, span = push(10.0, 0.0, 0.0, 0.5)
    assert classify(est, force, span, ClassifierParams(elastic_stiffness=20.0)) == "movable"
    assert classify(est, force, span, ClassifierParams(elastic_stiffness=5.0)) == "elastic"


def test_every_result_is_a_class():
    est, force, span = push(100.0, 1.0, 1.0, 0.1)
    assert classify(est, force, span) in CLASSES and CLASSES[0] == "unknown"


@pytest.mark.parametrize("bad", [math.nan, math.inf, -1.0])
def test_bad_force_or_span_is_refused(bad):
    est, _, _ = push(100.0, 1.0, 1.0, 0.1)
    with pytest.raises(ClassificationError, match="max_force"):
        classify(est, bad, 0.1)
    with pytest.raises(ClassificationError, match="displacement_span"):
        classify(est, 5.0, bad)


@pytest.mark.parametrize("field,value", [("fixed_displacement", 0.0), ("min_force", math.nan),
                                         ("confidence_threshold", 1.5), ("spring_share", -0.1)])
def test_bad_parameters_are_refused(field, value):
    with pytest.raises(ClassificationError, match=field):
        ClassifierParams(**{field: value})
