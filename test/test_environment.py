"""The environment model's own logic (imp_ros/core/understanding/environment.py): which object a contact
belongs to, and how an object's pairs become its contact model and class."""

from __future__ import annotations

import numpy as np

from imp_ros.core.understanding.classification import ClassifierParams
from imp_ros.core.understanding.contact_pairs import ContactPair
from imp_ros.core.understanding.environment import ObjectContactModel, nearest_object
from imp_ros.core.understanding.estimation import RecursiveEstimator
from imp_ros.core.understanding.object_tracker import Track


def track(track_id: int, x: float, y: float, radius: float) -> Track:
    return Track(id=track_id, centre=np.array([x, y]), radius=radius, centre_std=0.001, radius_std=0.001,
                 arc_span=1.0, status="unknown", first_seen=0.0, last_seen=0.0, readings=5, points=50)


def pair(t: float, dx: float, v: float, f: float, episode: int = 0) -> ContactPair:
    return ContactPair(stamp=t, displacement=dx, velocity=v, force=f, point=np.zeros(2),
                       direction=np.array([1.0, 0.0]), episode=episode)


def test_a_contact_goes_to_the_object_whose_outline_is_nearest_within_the_distance():
    tracks = [track(1, 0.5, 0.0, 0.04), track(2, 0.5, 0.12, 0.05)]
    assert nearest_object(tracks, np.array([0.46, 0.0]), 0.02).id == 1  # on 1's outline
    assert nearest_object(tracks, np.array([0.5, 0.066]), 0.02).id == 2  # 2 mm from 2's, 26 mm from 1's
    assert nearest_object(tracks, np.array([0.30, 0.0]), 0.02) is None  # nothing seen there


def test_pairs_without_displacement_under_a_rising_force_make_a_fixed_object():
    model = ObjectContactModel(7, RecursiveEstimator())
    rng = np.random.default_rng(0)
    for k in range(100):
        model.add(pair(k * 0.005, rng.normal(0, 2e-4), rng.normal(0, 1e-3), 0.08 * k), ClassifierParams())
    assert model.label == "fixed" and model.peak_force > 5.0 and model.displacement_span < 0.002


def test_an_elastic_object_is_classified_elastic_with_its_stiffness():
    model = ObjectContactModel(3, RecursiveEstimator())
    t = np.linspace(0.0, 3.0, 600)
    dx = 0.01 * (t / 3.0 + 0.1 * np.sin(6.0 * t))
    v = 0.01 * (1.0 / 3.0 + 0.6 * np.cos(6.0 * t))
    for ti, d, vi in zip(t, dx, v):
        model.add(pair(ti, d, vi, 400.0 * d + 5.0 * vi), ClassifierParams())
    assert model.label == "elastic"
    assert abs(model.estimate.stiffness - 400.0) < 4.0


def test_the_displacement_span_restarts_with_each_contact_episode():
    model = ObjectContactModel(1, RecursiveEstimator())
    model.add(pair(0.0, 0.0, 0.0, 1.0, episode=0), ClassifierParams())
    model.add(pair(0.1, 0.03, 0.0, 2.0, episode=0), ClassifierParams())
    assert model.displacement_span == 0.03
    model.add(pair(1.0, 0.001, 0.0, 2.0, episode=1), ClassifierParams())
    assert model.displacement_span == 0.0 and model.peak_force == 2.0
