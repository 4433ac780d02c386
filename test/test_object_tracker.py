"""Object tracking from proximity surface points (imp_ros/core/understanding/object_tracker.py), synthetic readings."""

from __future__ import annotations

import numpy as np
import pytest

from imp_ros.core.understanding.circle_fit import CircleFit
from imp_ros.core.understanding.object_tracker import (ObjectTracker, TrackerError, TrackerParams, UnknownTrackError,
                                                       _TrackState, clusters, spread)

NOISE = 0.0005  # m
PERIOD = 0.01  # s between readings


def sighting(rng: np.random.Generator, centre: np.ndarray, radius: float, facing: float, half_arc: float = 1.0,
             count: int = 6) -> np.ndarray:
    """One reading's points on the side of a disc facing bearing ``facing`` [rad] (± half_arc rad)."""
    bearings = facing + rng.uniform(-half_arc, half_arc, count)
    return centre + radius * np.column_stack([np.cos(bearings), np.sin(bearings)]) + rng.normal(0, NOISE, (count, 2))


def run(tracker: ObjectTracker, readings: list[np.ndarray], start: float = 0.0):
    tracks = []
    for i, points in enumerate(readings):
        tracks = tracker.update(start + i * PERIOD, points)
    return tracks


def test_a_disc_seen_from_one_side_is_one_track_with_its_centre_and_radius():
    rng = np.random.default_rng(0)
    centre, radius = np.array([0.55, 0.1]), 0.05
    tracker = ObjectTracker()
    ids = set()
    for i in range(200):
        tracks = tracker.update(i * PERIOD, sighting(rng, centre, radius, np.pi, 0.6))
        ids.update(t.id for t in tracks)
    assert len(tracks) == 1 and ids == {tracks[0].id}
    track = tracks[0]
    assert np.linalg.norm(track.centre - centre) < 0.01 and abs(track.radius - radius) < 0.01
    assert track.status == "unknown" and track.last_seen == pytest.approx(199 * PERIOD)
    assert track.readings == 200 and track.points <= TrackerParams().memory_points


@pytest.mark.parametrize("gap", [0.01, 0.02, 0.03])
def test_two_objects_close_together_stay_two_circles(gap):
    rng = np.random.default_rng(int(gap * 1000))
    a, ra = np.array([0.50, 0.0]), 0.04
    b, rb = a + np.array([ra + gap + 0.05, 0.0]), 0.05
    readings = [np.vstack([sighting(rng, a, ra, -np.pi / 2, 1.2), sighting(rng, b, rb, -np.pi / 2, 1.2)])
                for _ in range(300)]  # both seen from the same side, their facing arcs a gap apart
    tracks = run(ObjectTracker(), readings)
    assert len(tracks) == 2
    first, second = sorted(tracks, key=lambda t: t.centre[0])
    for track, centre, radius in ((first, a, ra), (second, b, rb)):
        assert np.linalg.norm(track.centre - centre) < 0.01, (track, centre)
        assert abs(track.radius - radius) < 0.01, (track, radius)


def test_an_object_seen_by_many_taxels_at_once_is_found():
    """A batch of readings handed over as one update can hold more points than a cluster is fitted on:
    its sample must still span the readings that support it (the newest alone were one reading)."""
    rng = np.random.default_rng(4)
    centre, radius = np.array([0.42, 0.08]), 0.035
    params = TrackerParams()
    count = params.discovery_points + 20
    tracks = run(ObjectTracker(params), [sighting(rng, centre, radius, np.pi, 0.8, count) for _ in range(6)])
    assert len(tracks) == 1
    assert np.linalg.norm(tracks[0].centre - centre) < 0.01 and abs(tracks[0].radius - radius) < 0.01


def test_a_flickering_taxel_and_scattered_noise_never_make_an_object():
    rng = np.random.default_rng(1)
    tracker = ObjectTracker()
    taxel, ray = np.array([0.4, 0.0]), np.array([1.0, 0.0])
    for i in range(500):
        points = [rng.uniform([0.3, -0.3], [0.8, 0.3], (2, 2))]  # stray points all over the table
        if rng.random() < 0.3:  # a taxel flickering along its ray at random distances
            points.append(taxel + rng.uniform(0.0, 0.1) * ray)
        if i % 150 == 0:  # a burst of one reading, not again within the pending time
            points.append(sighting(rng, np.array([0.6, 0.2]), 0.05, np.pi, count=20))
        assert tracker.update(i * PERIOD, np.vstack(points)) == []
    assert tracker.counters.created == 0


def test_a_straight_surface_is_never_a_circle():
    rng = np.random.default_rng(10)
    tracker = ObjectTracker()
    for i in range(300):  # a wall along x at y = 0.2, seen by 20 taxels a reading
        points = np.column_stack([rng.uniform(0.3, 0.5, 20), 0.2 + rng.normal(0, NOISE, 20)])
        assert tracker.update(i * PERIOD, points) == []


def test_ids_are_stable_and_an_object_out_of_sight_keeps_its_circle():
    rng = np.random.default_rng(2)
    a, b = np.array([0.5, 0.2]), np.array([0.5, -0.2])
    tracker = ObjectTracker()
    run(tracker, [sighting(rng, a, 0.05, np.pi) for _ in range(100)])
    (first,) = tracker.tracks()
    run(tracker, [sighting(rng, b, 0.06, np.pi) for _ in range(100)], start=1.0)
    by_id = {t.id: t for t in tracker.tracks()}
    assert len(by_id) == 2 and first.id in by_id
    kept = by_id[first.id]
    np.testing.assert_allclose(kept.centre, first.centre)
    assert kept.last_seen == first.last_seen < 1.0
    (other,) = (t for t in by_id.values() if t.id != first.id)
    assert np.linalg.norm(other.centre - b) < 0.01 and other.last_seen > 1.9


def test_seeing_the_far_side_later_refines_the_same_track():
    rng = np.random.default_rng(3)
    centre, radius = np.array([0.6, 0.0]), 0.07
    tracker = ObjectTracker()
    run(tracker, [sighting(rng, centre, radius, np.pi, 0.3) for _ in range(100)])
    first = tracker.tracks()
    run(tracker, [sighting(rng, centre, radius, 0.0, 0.6) for _ in range(150)], start=1.0)
    tracks = tracker.tracks()
    assert len(first) == 1 and len(tracks) == 1 and tracks[0].id == first[0].id
    assert np.linalg.norm(tracks[0].centre - centre) < 0.005 and abs(tracks[0].radius - radius) < 0.005


def test_a_pushed_object_is_followed_under_the_same_id():
    rng = np.random.default_rng(4)
    start, radius, speed = np.array([0.5, 0.0]), 0.05, np.array([0.02, 0.0])  # m, m/s: pushed along x
    tracker = ObjectTracker()
    readings = [sighting(rng, start + speed * max(0.0, i * PERIOD - 1.0), radius, np.pi, 0.8) for i in range(400)]
    tracks = run(tracker, readings)
    assert len(tracks) == 1
    now = start + speed * (399 * PERIOD - 1.0)
    assert np.linalg.norm(tracks[0].centre - now) < 0.01 and abs(tracks[0].radius - radius) < 0.01


def test_points_inside_a_known_disc_are_dropped_not_made_objects():
    rng = np.random.default_rng(5)
    centre = np.array([0.5, 0.1])
    tracker = ObjectTracker()
    run(tracker, [sighting(rng, centre, 0.06, np.pi) for _ in range(100)])
    inside = centre + rng.uniform(-0.03, 0.03, (200, 2))  # e.g. hits on the object's top
    for i in range(10):
        tracker.update(1.0 + i * PERIOD, inside[20 * i:20 * (i + 1)])
    assert len(tracker.tracks()) == 1 and tracker.counters.inside == 200


def test_status_is_the_callers_and_checked():
    rng = np.random.default_rng(6)
    tracker = ObjectTracker()
    (track,) = run(tracker, [sighting(rng, np.array([0.5, 0.0]), 0.05, np.pi) for _ in range(60)])
    tracker.set_status(track.id, "inoperable")
    assert tracker.tracks()[0].status == "inoperable"
    with pytest.raises(TrackerError, match="status"):
        tracker.set_status(track.id, "squishy")
    with pytest.raises(UnknownTrackError):
        tracker.set_status(track.id + 1, "operable")


def test_forget_drops_only_tracks_unseen_since_and_never_reuses_their_ids():
    rng = np.random.default_rng(7)
    tracker = ObjectTracker()
    run(tracker, [sighting(rng, np.array([0.5, 0.2]), 0.05, np.pi) for _ in range(60)])
    run(tracker, [sighting(rng, np.array([0.5, -0.2]), 0.05, np.pi) for _ in range(60)], start=5.0)
    old, recent = tracker.tracks()
    assert tracker.forget(before=3.0) == [old.id]
    run(tracker, [sighting(rng, np.array([0.5, 0.2]), 0.05, np.pi) for _ in range(60)], start=10.0)
    ids = [t.id for t in tracker.tracks()]
    assert recent.id in ids and old.id not in ids and len(ids) == 2


def test_bad_points_are_counted_or_refused():
    rng = np.random.default_rng(8)
    tracker = ObjectTracker()
    good = [sighting(rng, np.array([0.5, 0.0]), 0.05, np.pi) for _ in range(60)]
    for i, points in enumerate(good):
        points = np.vstack([points, [[np.nan, 0.1], [0.2, np.inf]]])
        tracker.update(i * PERIOD, points)
    assert tracker.counters.invalid_points == 120 and len(tracker.tracks()) == 1
    before = tracker.tracks()[0]
    tracker.update(0.0, good[0] + 0.03)  # older than the last reading
    tracker.update(np.nan, good[0] + 0.03)
    assert tracker.counters.out_of_order == 2 and tracker.tracks()[0].readings == before.readings
    with pytest.raises(TrackerError, match="shape"):
        tracker.update(10.0, np.zeros((4, 3)))
    with pytest.raises(TrackerError, match="gate"):
        TrackerParams(gate=-1.0)


def test_clusters_join_points_closer_than_the_gap_and_keep_far_groups_apart():
    rng = np.random.default_rng(9)
    gap = 0.02
    chain = np.column_stack([np.arange(0.0, 0.2, 0.019), np.zeros(11)]) + [0.3, 0.1]  # links < gap apart
    far = rng.uniform(0.0, 0.03, (30, 2)) + [0.3, 0.2]  # 8 cm from the chain
    labels = clusters(np.vstack([chain, far]), gap)
    assert len(set(labels[:11])) == 1 and len(set(labels[11:])) == 1 and labels[0] != labels[11]
    for _ in range(50):  # any two points closer than the gap share a cluster
        points = rng.uniform(0.0, 0.3, (60, 2))
        labels = clusters(points, gap)
        close = np.linalg.norm(points[:, None] - points[None], axis=2) < gap
        assert np.all(labels[:, None] == labels[None, :], where=close)


def test_points_on_one_spot_weigh_as_one():
    points = np.array([[0.5001, 0.1001], [0.5002, 0.1002], [0.5003, 0.1001], [0.52, 0.1], [-0.3, -0.2]])
    np.testing.assert_allclose(spread(points, 0.003), [1 / 3, 1 / 3, 1 / 3, 1.0, 1.0])


def test_no_object_is_found_where_the_probe_is():
    """Points around the probe (the outline its own contacts trace) never make an object on it; the same
    points with the probe elsewhere do."""
    rng = np.random.default_rng(11)
    centre, radius = np.array([0.5, 0.0]), 0.03
    probe = np.array([[0.5, 0.0, 0.02]])
    readings = [sighting(rng, centre, radius, 0.0, 1.5) for _ in range(60)]
    kept_out = ObjectTracker()
    for i, points in enumerate(readings):
        kept_out.update(i * PERIOD, points, keep_out=probe)
    assert kept_out.tracks() == []
    elsewhere = ObjectTracker()
    for i, points in enumerate(readings):
        elsewhere.update(i * PERIOD, points, keep_out=np.array([[0.3, 0.0, 0.02]]))
    assert len(elsewhere.tracks()) == 1


@pytest.mark.parametrize("keep_out", [np.zeros((2, 2)), np.array([[0.5, np.nan, 0.02]])])
def test_keep_out_discs_of_the_wrong_shape_or_not_finite_are_refused(keep_out):
    with pytest.raises(TrackerError, match="keep_out"):
        ObjectTracker().update(0.0, np.zeros((0, 2)), keep_out=keep_out)


def test_a_track_the_probe_stands_in_is_dropped():
    """An object cannot be where the probe is: its track is a ghost (of an object pushed away)."""
    rng = np.random.default_rng(12)
    tracker = ObjectTracker()
    (track,) = run(tracker, [sighting(rng, np.array([0.5, 0.0]), 0.04, np.pi) for _ in range(60)])
    tracker.update(1.0, np.zeros((0, 2)), keep_out=np.array([[0.45, 0.0, 0.02]]))  # touching it: stays
    assert [t.id for t in tracker.tracks()] == [track.id]
    tracker.update(1.01, np.zeros((0, 2)), keep_out=np.array([[0.47, 0.0, 0.02]]))  # inside it
    assert tracker.tracks() == [] and tracker.counters.evicted == 1


def test_a_track_moved_by_the_caller_keeps_its_radius_and_only_the_points_on_its_new_outline():
    rng = np.random.default_rng(5)
    centre, radius = np.array([0.55, 0.0]), 0.05
    tracker = ObjectTracker()
    (track,) = run(tracker, [sighting(rng, centre, radius, np.pi, 0.6) for _ in range(100)])
    tracker.move(track.id, track.centre + np.array([0.001, 0.0]))  # within the outline's error: no move
    assert np.array_equal(tracker.tracks()[0].centre, track.centre) and tracker.counters.moves == 0
    pushed = centre + np.array([0.03, 0.0])
    tracker.move(track.id, pushed)
    (moved,) = tracker.tracks()
    assert np.array_equal(moved.centre, pushed) and moved.radius == pytest.approx(track.radius)
    assert moved.points < track.points and tracker.counters.moves == 1
    (after,) = run(tracker, [sighting(rng, pushed, radius, np.pi, 0.3) for _ in range(60)], start=1.0)
    assert np.linalg.norm(after.centre - pushed) < 0.005, "the points of the pushed face agree with it"
    with pytest.raises(TrackerError):
        tracker.move(track.id, np.array([np.nan, 0.0]))
    with pytest.raises(UnknownTrackError):
        tracker.move(track.id + 1, pushed)


def spot(rng: np.random.Generator, centre: np.ndarray, radius: float, bearing: float, count: int) -> np.ndarray:
    """Points of one 1.6 mm spot of the outline at ``bearing`` [rad], along a segment tilted 50° from its
    tangent (what the arm saw of a pushed object in random_15), 0.4 mm of noise across it."""
    at = centre + radius * np.array([np.cos(bearing), np.sin(bearing)])
    along = bearing + np.pi / 2 + np.radians(50.0)
    t = rng.uniform(-0.0008, 0.0008, count)
    across = rng.normal(0.0, 0.0004, count)
    return (at + t[:, None] * np.array([np.cos(along), np.sin(along)])
            + across[:, None] * np.array([np.cos(bearing), np.sin(bearing)]))


def test_a_circle_seen_as_one_spot_does_not_turn_about_it():
    """One spot of an outline does not place the centre: a circle of the same size through it may turn
    about it. The track keeps its circle (in random_15 it turned 6 cm onto the fixed neighbour, the
    merge folded that one in, and it was pushed as the movable object it took the status of)."""
    rng = np.random.default_rng(13)
    centre, radius = np.array([0.503, -0.035]), 0.05
    held = CircleFit(centre=centre.copy(), radius=radius, centre_std=0.03, radius_std=0.03, rms_residual=0.0004,
                     arc_span=0.05, inliers=np.ones(400, dtype=bool))  # a spot's circle: held by the radius prior
    tracker = ObjectTracker()
    tracker._tracks[1] = _TrackState(1, held, spot(rng, centre, radius, np.radians(-116.0), 400),
                                     np.linspace(7.4, 8.34, 400), 0.0, 8.34)
    tracker._next_id = 2
    for k in range(10):
        (track,) = tracker.update(8.39 + 0.05 * k, spot(rng, centre, radius, np.radians(-116.0), 22))
    assert np.linalg.norm(track.centre - centre) < 0.002 and track.radius == pytest.approx(radius, abs=0.002)


def test_a_known_fixed_object_keeps_its_size_when_a_short_arc_fits_a_smaller_circle():
    """Random layout 59: the fixed o1 (r 4.4 cm), known, seen from one side as the tool went by, fitted
    3.4–4.3 cm every 0.7 s, its centre 1 cm to and fro; the passage beside it opened and shut with it,
    and g* with it. A refit of a known inoperable object whose radius is off its size by more than
    held_radius is not taken; an unknown object's is."""
    centre, radius = np.array([0.376, -0.19]), 0.043
    circles = {}
    for status in ("unknown", "inoperable"):
        rng = np.random.default_rng(5)
        tracker = ObjectTracker()
        run(tracker, [sighting(rng, centre, radius, facing, 0.6) for facing in np.repeat([np.pi / 2, 0.0, np.pi], 60)])
        (track,) = tracker.tracks()
        assert track.radius == pytest.approx(radius, abs=0.001)
        tracker.set_status(track.id, status)
        # the face towards the tool where it was, on a circle 8 mm smaller: the curvature of a short arc
        run(tracker, [sighting(rng, centre + [0.0, 0.008], radius - 0.008, np.pi / 2, 0.5) for _ in range(150)],
            start=2.0)
        (circles[status],) = tracker.tracks()
    assert circles["unknown"].radius < radius - 0.006, "the test's arc does refit a track not known fixed"
    fixed = circles["inoperable"]
    assert fixed.radius == pytest.approx(radius, abs=TrackerParams().held_radius)
    assert np.linalg.norm(fixed.centre - centre) < 0.002

