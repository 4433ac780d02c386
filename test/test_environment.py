"""The environment model's own logic (imp_ros/core/understanding/environment.py): which object a contact
belongs to, and how an object's pairs become its contact model and class."""

from __future__ import annotations

import math
import queue
import threading
import time

import numpy as np
import pytest

from imp_ros.core.understanding.classification import ClassifierParams
from imp_ros.core.understanding.contact_pairs import ContactPair, ContactPairBuilder, PairParams
from imp_ros.core.skin.taxel_stream import STATUS_CONTACT, STATUS_VALID, StreamParams, TaxelReading, TaxelStream
from imp_ros.core.understanding.environment import EnvironmentModel, ObjectBatch, ObjectContactModel, nearest_object
from imp_ros.core.understanding.estimation import RecursiveEstimator
from imp_ros.core.understanding.object_tracker import Track
from imp_ros.sim.environment_benchmark import APPROACH, NEIGHBOURS, PROBED
from imp_ros.sim.probing import ProbeParams, SkinSetup, default_setup, probe_readings


def track(track_id: int, x: float, y: float, radius: float) -> Track:
    return Track(id=track_id, centre=np.array([x, y]), radius=radius, centre_std=0.001, radius_std=0.001,
                 arc_span=1.0, status="unknown", first_seen=0.0, last_seen=0.0, readings=5, points=50)


def pair(t: float, dx: float, v: float, f: float, episode: int = 0) -> ContactPair:
    return ContactPair(stamp=t, displacement=dx, velocity=v, force=f, point=np.zeros(2),
                       direction=np.array([1.0, 0.0]), episode=episode)


class Pairs:
    """Stands in for the pair builder: each reading gives the next of ``readings`` (lists of pairs); every
    episode handed out stays live."""

    def __init__(self, readings) -> None:
        self._readings = iter(readings)
        self.live_episodes: set[int] = set()

    def update_all(self, *_) -> list[ContactPair]:
        pairs = next(self._readings)
        self.live_episodes |= {p.episode for p in pairs}
        return pairs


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


def test_the_estimate_is_renewed_every_estimate_every_pairs():
    model = ObjectContactModel(2, RecursiveEstimator())
    for k in range(1, 13):
        model.add(pair(k * 0.005, 1e-3 * k, 0.2, 0.4 * k), ClassifierParams(), estimate_every=5)
        assert (model.estimate is None) if k < 5 else (model.estimate.pairs == 5 * (k // 5))


# --- on the simulator's readings: the node's two paths -----------------------------------------------
@pytest.fixture(scope="module")
def robot_setup() -> SkinSetup:
    return default_setup()


@pytest.fixture(scope="module")
def probe_samples(robot_setup):
    """5 s of readings probing an elastic cylinder with three neighbours in view (the node's benchmark)."""
    stream = TaxelStream(robot_setup.layout, robot_setup.calibration, robot_setup.robot,
                         StreamParams(transport_latency=0.0))
    return list(probe_readings(PROBED, 5.0, 0, ProbeParams(gap=APPROACH), robot_setup, stream, NEIGHBOURS))


def run_threaded(model: EnvironmentModel, samples) -> None:
    """As the node does: the contact path here, the tracker on another thread on 50 ms batches, the
    readings at their own pace (fed 25 times faster, the tracker of a slow machine fell so far behind
    that the probed object's track was gone)."""
    inbox: queue.SimpleQueue = queue.SimpleQueue()

    def objects() -> None:
        batches = ObjectBatch(model.params.object_period)
        while (item := inbox.get()) is not None:
            if (batch := batches.add(*item)) is not None:
                model.update_objects(*batch)

    worker = threading.Thread(target=objects)
    worker.start()
    start, first = time.monotonic(), samples[0].reading.stamp
    for s in samples:
        time.sleep(max(0.0, start + s.reading.stamp - first - time.monotonic()))
        inbox.put((s.reading.stamp, *model.surface(s.reading, s.joint_positions)))
        model.update_contact(s.reading, s.joint_positions, s.joint_velocities)
    inbox.put(None)
    worker.join()


@pytest.mark.parametrize("threaded", [False, True])
def test_the_probed_object_and_its_neighbours_are_found_and_the_probed_one_is_elastic(robot_setup, probe_samples,
                                                                                      threaded):
    model = EnvironmentModel(robot_setup.robot, robot_setup.layout)
    if threaded:
        run_threaded(model, probe_samples)
    else:
        for s in probe_samples:
            model.update(s.reading, s.joint_positions, s.joint_velocities)
    tracks = model.tracks()
    for spec in NEIGHBOURS[:2]:  # the third stands behind, in view only now and then
        (found,) = [t for t in tracks if np.hypot(t.centre[0] - spec.x, t.centre[1] - spec.y) < 0.04]
        # a neighbour seen on a short arc from one side: its circle within 1 cm, or uncertain and saying so
        assert abs(found.radius - spec.radius) < 0.01 or found.radius_std > 0.005, (spec, found)
        assert np.hypot(found.centre[0] - spec.x, found.centre[1] - spec.y) < 0.01 or found.centre_std > 0.005
    # the probed one swings ±2 cm under the probe, its front seen all the while: found, its size blurred
    (probed,) = [t for t in tracks if np.hypot(t.centre[0] - PROBED.x, t.centre[1] - PROBED.y) < 0.04]
    assert [(m.object_id, m.label) for m in model.models.values()] == [(probed.id, "elastic")]
    assert probed.status == "operable"
    assert abs(model.models[probed.id].estimate.stiffness - PROBED.stiffness) < 0.1 * PROBED.stiffness


def test_an_episode_stays_with_its_model_and_the_model_follows_its_object_to_a_new_track(robot_setup):
    """A pushed object's circle lags it (the pair lands off its outline) or is dropped and found again
    under a new id: the episode's pairs go on into the model it began with, which moves to the new id."""
    model = EnvironmentModel(robot_setup.robot, robot_setup.layout)
    pairs = iter([ContactPair(0.005 * k, 0.001 * k, 0.01, 2.0, np.array([x, 0.0]), np.array([1.0, 0.0]), 0)
                  for k, x in enumerate([0.46, 0.47, 0.50, 0.52])])
    model.pairs = Pairs([p] for p in pairs)
    model._tracks = [track(4, 0.5, 0.0, 0.04)]
    first = model.update_contact(None, None, None)
    assert first.object_id == 4
    model._tracks = [track(4, 0.5, 0.0, 0.04)]
    assert model.update_contact(None, None, None) is first  # 3 cm off the outline: still the episode's
    model._tracks = [track(9, 0.54, 0.0, 0.04)]  # 4 was dropped, the object found again as 9
    moved = model.update_contact(None, None, None)
    assert moved.object_id == 9 and list(model.models) == [9] and moved.estimator is first.estimator
    assert model.update_contact(None, None, None).estimator.pairs == 4


def test_a_class_once_found_is_not_lost_when_later_pairs_fit_no_model():
    model = ObjectContactModel(3, RecursiveEstimator())
    t = np.linspace(0.0, 3.0, 600)
    dx, v = 0.01 * (t / 3.0 + 0.1 * np.sin(6.0 * t)), 0.01 * (1.0 / 3.0 + 0.6 * np.cos(6.0 * t))
    for ti, d, vi in zip(t, dx, v):
        model.add(pair(ti, d, vi, 400.0 * d + 5.0 * vi), ClassifierParams())
    assert model.label == "elastic"
    slipping = [pair(3.0 + 0.005 * k, 0.02 + 1e-5 * k, 0.02, f)  # a push that slips: forces unrelated to Δx, ẋ
                for k, f in enumerate(np.random.default_rng(1).uniform(0.0, 4.5, 600))]
    alone = ObjectContactModel(4, RecursiveEstimator())
    for p in slipping:
        model.add(p, ClassifierParams())
        alone.add(p, ClassifierParams())
    assert alone.label == "unknown", "these pairs alone give no class"
    assert model.label == "elastic"


def test_a_batch_of_points_and_probe_discs_is_handed_over_once_its_period_has_passed():
    batches = ObjectBatch(0.05)
    disc = np.array([0.4, 0.0, 0.02])
    first = batches.add(0.0, np.zeros((2, 2)), disc)
    assert first is not None and first[1].shape == (2, 2) and first[2].shape == (1, 3), "the first at once"
    assert batches.add(0.02, np.ones((3, 2)), disc) is None and batches.add(0.04, np.ones((1, 2)), disc) is None
    stamp, points, discs = batches.add(0.05, np.ones((2, 2)), disc)
    assert stamp == 0.05 and points.shape == (6, 2) and discs.shape == (3, 3)


def test_the_touched_object_is_moved_to_where_the_contact_says_before_the_next_tracker_update(robot_setup):
    """A pushed object's circle follows the contact: tangent to the probe at the contact point, its
    centre one radius along the push direction from it."""
    model = EnvironmentModel(robot_setup.robot, robot_setup.layout)
    seen = model.tracker
    rng = np.random.default_rng(2)
    for k in range(60):  # a disc of 5 cm at (0.55, 0) seen from the arm's side
        bearings = np.pi + rng.uniform(-0.8, 0.8, 8)
        seen.update(0.01 * (k + 1), np.array([0.55, 0.0]) + 0.05 * np.column_stack([np.cos(bearings), np.sin(bearings)]))
    model._tracks = seen.tracks()
    (before,) = model._tracks
    contact = ContactPair(1.0, 0.02, 0.01, 2.0, before.centre - np.array([before.radius - 0.02, 0.0]),
                          np.array([1.0, 0.0]), 0)  # the object pushed 2 cm along +x
    model.pairs = Pairs([[contact]])
    model.update_contact(None, None, None)
    (after,) = model.update_objects(1.0, np.empty((0, 2)), np.array([[0.45, 0.0, 0.02]]))
    assert after.id == before.id
    np.testing.assert_allclose(after.centre, before.centre + np.array([0.02, 0.0]), atol=1e-9)


def test_an_object_that_gave_way_is_not_fixed_when_it_jams_later():
    model = ObjectContactModel(5, RecursiveEstimator())
    for k in range(400):  # slides 4 cm under 3 N: movable
        model.add(pair(0.005 * k, 1e-4 * k, 0.02, 3.0), ClassifierParams())
    assert model.label == "movable"
    for k in range(200):  # then held against a neighbour, pressed with 6 N in a new episode: no motion
        model.add(pair(3.0 + 0.005 * k, 0.0, 0.0, 6.0, episode=1), ClassifierParams())
    assert model.label == "movable"
    fixed = ObjectContactModel(6, RecursiveEstimator())
    for k in range(200):
        fixed.add(pair(0.005 * k, 0.0, 0.0, 6.0), ClassifierParams())
    assert fixed.label == "fixed"


# --- a contact that turns: the probe sliding round the object -----------------------------------------
def one_taxel_reading(stamp: float, layout, bearing: float, force: float = 3.0) -> TaxelReading:
    """A reading of one probe-side taxel pressed with ``force`` [N], its outward normal at ``bearing`` [rad]
    in the table plane (the object it presses lies that way), 2 cm from the probe's axis at (0.4, 0)."""
    row = int(np.flatnonzero(np.array(layout.links) == "tool")[0])
    normal = np.array([[math.cos(bearing), math.sin(bearing), 0.0]])
    position = np.array([[0.4, 0.0, 0.05]]) + 0.02 * normal
    return TaxelReading(stamp, 0, layout.ids[[row]], position, normal, np.full(1, np.inf), np.array([force]),
                        np.array([STATUS_VALID | STATUS_CONTACT], dtype=np.uint8), False)


def test_a_contact_whose_normal_turns_past_max_turn_marks_the_rest_of_its_episode_turned(robot_setup):
    """The probe sliding round an object: its pairs along the first push direction fit no model. A
    neighbouring taxel's share (within the ring's 22.5° pitch) is no turn; 45° is, to the episode's end."""
    builder = ContactPairBuilder(robot_setup.robot, robot_setup.layout, 0.0, PairParams())
    q = np.zeros(6)
    bearings = [0.0] * 4 + [math.radians(22.5)] * 3 + [math.radians(45.0)] * 3 + [0.0] * 2
    pairs = [builder.update(one_taxel_reading(0.005 * (k + 1), robot_setup.layout, b), q, q)
             for k, b in enumerate(bearings)]
    made = [p for p in pairs if p is not None]
    assert len(made) == len(bearings) - 2 and len({p.episode for p in made}) == 1
    assert [p.turned for p in made] == [False] * 5 + [True] * 5
    np.testing.assert_allclose(made[5].normal, [math.cos(math.radians(45.0)), math.sin(math.radians(45.0))])
    np.testing.assert_allclose(made[5].direction, [1.0, 0.0], atol=1e-12)
    assert builder.counters.turned == 1


def test_a_turned_contact_is_not_folded_into_the_model_but_still_places_its_object(robot_setup):
    """A turned pair keeps its episode's model and moves the track along its own contact normal n_c
    (centre p + r n_c: the probe at the object's side), but the estimator does not take it."""
    model = EnvironmentModel(robot_setup.robot, robot_setup.layout)
    model._tracks = [track(4, 0.5, 0.0, 0.04)]
    side = np.array([0.0, -1.0])  # contact on the object's -y side, pressing +y
    pairs = iter([ContactPair(0.005, 0.0, 0.01, 2.0, np.array([0.46, 0.0]), np.array([1.0, 0.0]), 0),
                  ContactPair(0.010, 0.001, 0.01, 2.0, np.array([0.5, -0.04]), np.array([1.0, 0.0]), 0,
                              -side, turned=True)])
    model.pairs = Pairs([p] for p in pairs)
    first = model.update_contact(None, None, None)
    assert first.object_id == 4 and first.estimator.pairs == 1
    turned = model.update_contact(None, None, None)
    assert turned is first and first.estimator.pairs == 1 and model.counters.turned_pairs == 1
    np.testing.assert_allclose(model._touched[4], [0.5, 0.0], atol=1e-12)  # not 4 cm along +x, over the probe


def test_the_class_compares_the_spring_with_the_force_of_the_same_press():
    """A spring pressed 2.5 cm to 10 N, then pressed again 4 mm: elastic both times (the second press's
    K·span = 1.6 N is its own force, not half of the first press's 10 N)."""
    model = ObjectContactModel(3, RecursiveEstimator())
    for episode, depth in ((0, 0.025), (1, 0.004)):
        t = np.linspace(0.0, 1.0, 200)
        dx = depth * t + 0.0005 * np.sin(20.0 * t)
        v = depth + 0.01 * np.cos(20.0 * t)
        for ti, d, vi in zip(t, dx, v):
            model.add(pair(episode + ti, d, vi, 400.0 * d + 5.0 * vi, episode), ClassifierParams())
        assert model.label == "elastic", f"press {episode}"
    assert model.peak_force > 9.0 and model.episode_peak < 2.5


def test_two_contacts_at_once_feed_the_models_of_their_own_objects(robot_setup):
    """A probe wedged between two objects: each contact's pairs go into its own object's model, and a
    new contact with an object another live episode feeds makes no second series in its model."""
    model = EnvironmentModel(robot_setup.robot, robot_setup.layout)
    model._tracks = [track(1, 0.5, 0.0, 0.04), track(2, 0.4, 0.1, 0.04)]
    on_1 = [ContactPair(0.005 * k, 0.001 * k, 0.01, 3.0, np.array([0.46, 0.0]), np.array([1.0, 0.0]), 1)
            for k in range(4)]
    on_2 = [ContactPair(0.005 * k, 0.0, 0.0, 2.0, np.array([0.4, 0.06]), np.array([0.0, 1.0]), 2)
            for k in range(4)]
    again_1 = ContactPair(0.02, 0.0, 0.0, 1.0, np.array([0.5, -0.04]), np.array([0.0, 1.0]), 3)
    model.pairs = Pairs([[on_1[0]], [on_1[1], on_2[1]], [on_1[2], on_2[2], again_1], [on_1[3], on_2[3]]])
    changed = [model.update_contact(None, None, None) for _ in range(4)]
    assert all(m is model.models[1] for m in changed), "the most loaded contact's model"
    assert model.models[1].estimator.pairs == 4 and model.models[2].estimator.pairs == 3
    assert model.counters.unassigned_pairs == 1 and model.counters.pairs == 8
