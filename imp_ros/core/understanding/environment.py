"""The environment understanding of paper III-A, one skin reading at a time: objects and their contact models.

Per reading (a calibrated ``TaxelReading`` with the joint state q [rad], q̇ [rad/s] at its stamp):

1. objects: the proximity hits' surface points (``proximity_points.surface_points``; the table and
   steep rays left out) update the object domain 𝒪(t) (``object_tracker.ObjectTracker``), the points
   of ``object_period`` s of readings at a time (``ObjectBatch``: a batch of refits costs milliseconds, objects move slowly);
2. contact: the reading's contact taxels give a stimulus–response pair ψ = [Δx, ẋ, F] per contact
   (``contact_pairs.ContactPairBuilder.update_all``, eqs. 5–8: a probe wedged between two objects
   touches each, two contacts, two pairs), each assigned to the object whose circle is
   nearest to its contact point (within ``assign_distance`` of its outline; else counted
   ``unassigned``: a contact with something not seen yet is not folded into any model, nor is
   the turned contact of an episode no model took, nor a second contact with an object whose model
   another live episode feeds);
3. model: the object's recursive least squares (``estimation.RecursiveEstimator``, eqs. 9–15)
   takes every pair but those of a turned contact (below) and, every ``estimate_every`` pairs (a
   solve costs ~15 updates), gives θ = [K, D, C] with its covariance, J1 and confidence σ; with
   the peak force and the contact point's displacement span of its contact episode (both of the
   one press), ``classification.classify`` names it unknown, fixed, movable or elastic, and the
   track is marked inoperable (fixed) or operable.

A class once found stays until another one is: the pairs of a push after the probe (the object
sliding off the tool, a spring pushed past its hold) fit no contact model, and σ falls with them.
An operable object never becomes fixed: one that gave way before and now holds under the probing
force is jammed against a neighbour (the planner's ``blocking`` goes round it), not fixed.
A new contact episode on an object continues its estimate: Δx restarts with the episode, which an
elastic object (back at rest when released) and a movable one (K ≈ 0) both allow. Within an
episode the pairs stay with the model of its first assigned pair: a pushed object's circle lags
it, and may be dropped and found again under a new id (the tracker evicts a track the probe stands
in); the model then moves to the track the contact is on now, if that one has none of its own. Each
live episode has its own model: a probe wedged against a second object while still pressing the
first feeds the second's model with the second contact's pairs, its own n and Δx (before the split,
the builder rejected every such reading; the object the probe stayed wedged against never had a
model, random_28's fixed o6).
A contact that has turned (``ContactPair.turned``: the probe slides round the object, its normal
more than ``PairParams.max_turn`` from the episode's n) still belongs to the episode's model, but
its pairs are not folded in: along n they fit no contact model (an elastic object's spring pushed
past its hold read as movable from them, and a sliding object's as anything).
The contact also says where the touched object is: tangent to the probe at the contact point p, its
centre at p + r n_c (r its radius, n_c the reading's contact normal, which on a round object points
at its centre; not the episode's n: when the probe slides round an object, p + r n put the track
beside it, over the probe, which evicted it, again and again). The objects path moves the track there
(``ObjectTracker.move``) before its next update: a pushed object's proximity points show the arm
only the face it pushes, and a circle refitted from them lags it, or collapses onto the probe and
is evicted, while the planner needs the object it pushes where it is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Protocol, TypeVar

import numpy as np

from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.skin.layout import SkinLayout
from imp_ros.core.skin.taxel_stream import STATUS_VALID, TaxelReading
from imp_ros.core.understanding.classification import ClassifierParams, classify
from imp_ros.core.understanding.contact_pairs import ContactPair, ContactPairBuilder, PairParams
from imp_ros.core.understanding.estimation import ConfidenceParams, ContactModelEstimate, RecursiveEstimator
from imp_ros.core.understanding.object_tracker import ObjectTracker, Track, TrackerParams
from imp_ros.core.understanding.proximity_points import surface_points

class _HasDisc(Protocol):
    centre: np.ndarray  # (2,) m
    radius: float  # m


Disc = TypeVar("Disc", bound=_HasDisc)
TRACK_STATUS = {"unknown": "unknown", "fixed": "inoperable", "movable": "operable", "elastic": "operable"}
OPERABLE = ("movable", "elastic")


@dataclass(frozen=True)
class EnvironmentParams:
    """Settings of the environment model (SI units)."""

    table_height: float = 0.0  # m, the table top's z
    assign_distance: float = 0.02  # m, a contact point this close to an object's outline is on it
    object_period: float = 0.05  # s of readings whose points go to the tracker together
    forgetting: float = 1.0  # λ of the recursive least squares
    estimate_every: int = 5  # pairs between two estimates (θ̂, σ, class) of a model
    tracker: TrackerParams = TrackerParams()
    pairs: PairParams = PairParams()
    confidence: ConfidenceParams = ConfidenceParams()
    classifier: ClassifierParams = ClassifierParams()


@dataclass
class ObjectContactModel:
    """What the contacts with one object have shown: θ estimate, peak force, displacement span, class.

    The class is read from θ̂ (all episodes) with the span and the peak force of the current
    episode, the two of one press: with the peak of an earlier press, a spring pressed 2 mm again
    had K·span far below the old 10 N and was called movable."""

    object_id: int
    estimator: RecursiveEstimator
    peak_force: float = 0.0  # N, the largest F of its pairs
    episode: int = -1  # the contact episode of the span and episode peak below
    episode_peak: float = 0.0  # N, the largest F of the current episode
    displacement_low: float = math.inf  # m, of the current episode
    displacement_high: float = -math.inf
    label: str = "unknown"
    estimate: ContactModelEstimate | None = None

    @property
    def displacement_span(self) -> float:
        """m, how far the contact point moved along the push in the current episode."""
        return max(self.displacement_high - self.displacement_low, 0.0)

    def add(self, pair: ContactPair, classifier: ClassifierParams, estimate_every: int = 1) -> None:
        """Fold one pair in; every ``estimate_every`` pairs, re-estimate and re-classify."""
        if not self.estimator.update(pair.displacement, pair.velocity, pair.force):
            return
        if pair.episode != self.episode:
            self.episode, self.displacement_low, self.displacement_high = pair.episode, math.inf, -math.inf
            self.episode_peak = 0.0
        self.peak_force = max(self.peak_force, pair.force)
        self.episode_peak = max(self.episode_peak, pair.force)
        self.displacement_low = min(self.displacement_low, pair.displacement)
        self.displacement_high = max(self.displacement_high, pair.displacement)
        if self.estimator.pairs % estimate_every:
            return
        self.estimate = self.estimator.estimate()
        label = classify(self.estimate, self.episode_peak, self.displacement_span, classifier)
        if label == "unknown" or (label == "fixed" and self.label in OPERABLE):
            return  # a class once found is not lost; an object seen to give way is jammed now, not fixed
        self.label = label


@dataclass
class EnvironmentCounters:
    """Readings handled, pairs made and those that no object could take."""

    readings: int = 0
    surface_points: int = 0
    pairs: int = 0
    unassigned_pairs: int = 0
    turned_pairs: int = 0  # pairs of a turned contact: they place the object, no model takes them


@dataclass(frozen=True)
class EnvironmentUpdate:
    """The result of one reading: every track, and the model the reading's pair changed (if any)."""

    tracks: list[Track]
    changed: ObjectContactModel | None = None


def nearest_object(tracks: Sequence[Disc], point: np.ndarray, within: float) -> Disc | None:
    """The track (or any disc with ``centre`` and ``radius``) whose outline is nearest to ``point`` (2,) [m],
    if within ``within`` [m] of it."""
    best, best_gap = None, within
    for track in tracks:
        gap = abs(float(np.linalg.norm(point - track.centre)) - track.radius)
        if gap <= best_gap:
            best, best_gap = track, gap
    return best


class ObjectBatch:
    """The surface points (k, 2) [m] and probe discs (3,) [m] of the readings since the last tracker
    update, handed over once ``period`` [s] has passed since it (the first reading at once)."""

    def __init__(self, period: float) -> None:
        self.period = period
        self._points: list[np.ndarray] = []
        self._probe: list[np.ndarray] = []
        self._since = -math.inf  # s, stamp of the last hand-over

    def add(self, stamp: float, points: np.ndarray, probe: np.ndarray) -> tuple[float, np.ndarray, np.ndarray] | None:
        """One reading's points and probe disc, sensed at ``stamp`` [s]; the batch ``update_objects``
        takes (stamp, points (k, 2), discs (m, 3)) when it is due, else None."""
        self._points.append(points)
        self._probe.append(probe)
        if stamp - self._since < self.period:
            return None
        batch = (stamp, np.concatenate(self._points), np.array(self._probe))
        self._points, self._probe, self._since = [], [], stamp
        return batch


class EnvironmentModel:
    """Objects from proximity, contact pairs and a contact model per touched object.

    Two paths: ``update_contact`` per reading (pair → model; cheap, the planner waits on it) and
    ``update_objects`` (tracker; its circle refits cost milliseconds, objects move slowly). They
    may run on two threads, one caller each: they share only the published track list (replaced
    whole, never changed in place) and the statuses the models decide (``_statuses``: a dict
    written by the contact path, applied to the tracker by the objects path). ``update`` runs both
    in one thread, the tracker on ``object_period`` s of points at a time."""

    def __init__(self, robot: RobotModel, layout: SkinLayout, params: EnvironmentParams = EnvironmentParams()) -> None:
        self.params, self.robot = params, robot
        self.counters = EnvironmentCounters()
        self.tracker = ObjectTracker(params.tracker)
        self.pairs = ContactPairBuilder(robot, layout, params.table_height, params.pairs)
        self.models: dict[int, ObjectContactModel] = {}
        self._batch = ObjectBatch(params.object_period)  # for ``update``
        self._tracks: list[Track] = []
        self._statuses: dict[int, str] = {}  # track id → status, from the contact models
        self._owners: dict[int, int] = {}  # live contact episode → id of the model it feeds
        self._touched: dict[int, np.ndarray] = {}  # track id → centre [m] its newest contact implies

    def tracks(self) -> list[Track]:
        """The newest object list, with the statuses the contact models decided since."""
        return [replace(t, status=self._statuses.get(t.id, t.status)) for t in self._tracks]

    def surface(self, reading: TaxelReading, joint_positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The reading's object-side surface points (k, 2) [m] (``proximity_points.surface_points``) and
        the probe's disc then, x, y, radius [m] (3,) (the joint positions q [rad] at its stamp)."""
        self.counters.readings += 1
        points = surface_points(reading.positions, reading.normals, reading.proximity, self.params.table_height,
                                valid=(reading.status & STATUS_VALID) != 0)
        self.counters.surface_points += len(points.points)
        tip = self.robot.tool_pose(joint_positions)[0]
        return points.points, np.array([tip[0], tip[1], self.robot.tool.radius])

    def update_objects(self, stamp: float, points: np.ndarray, probe: np.ndarray) -> list[Track]:
        """The tracker on surface points (k, 2) [m] sensed up to ``stamp`` [s], while the probe was on
        the discs ``probe`` (m, 3) (x, y, radius [m]: no object there); the new object list."""
        known = {t.id for t in self._tracks}
        for track_id, status in list(self._statuses.items()):
            if track_id in known:
                self.tracker.set_status(track_id, status)
        touched, self._touched = self._touched, {}
        for track_id, centre in list(touched.items()):
            if track_id in known:
                self.tracker.move(track_id, centre)
        self._tracks = self.tracker.update(stamp, points, probe)
        return self.tracks()

    def update_contact(self, reading: TaxelReading, joint_positions: np.ndarray,
                       joint_velocities: np.ndarray) -> ObjectContactModel | None:
        """The reading's contact pairs (one per contact, ``ContactPairBuilder.update_all``) each into the
        model of the object it touches (the nearest outline of the newest object list); the model of
        the most loaded contact that fed one, or None."""
        pairs = self.pairs.update_all(reading, joint_positions, joint_velocities)
        live = self.pairs.live_episodes
        self._owners = {e: m for e, m in self._owners.items() if e in live}
        changed = None
        for pair in pairs:
            model = self._take(pair)
            changed = model if changed is None else changed
        return changed

    def _take(self, pair: ContactPair) -> ObjectContactModel | None:
        """One pair into its model (module docstring): that of its episode, else that of the nearest
        object if no other live episode feeds it; the model, or None (counted ``unassigned``)."""
        self.counters.pairs += 1
        track = nearest_object(self._tracks, pair.point, self.params.assign_distance)
        owner = self._owners.get(pair.episode)
        if owner is not None:
            if track is not None and track.id != owner and track.id not in self.models \
                    and all(t.id != owner for t in self._tracks):
                self.models[track.id] = replace(self.models.pop(owner), object_id=track.id)  # found again
                self._statuses.pop(owner, None)
                owner = self._owners[pair.episode] = track.id
            model = self.models[owner]
        elif track is None or pair.turned or track.id in self._owners.values():
            self.counters.unassigned_pairs += 1  # nothing seen there, or the object is another contact's
            return None
        else:
            model = self.models.get(track.id)
            if model is None:
                model = self.models[track.id] = ObjectContactModel(
                    track.id, RecursiveEstimator(self.params.forgetting, self.params.confidence))
            self._owners[pair.episode] = model.object_id
        if pair.turned:
            self.counters.turned_pairs += 1
        else:
            model.add(pair, self.params.classifier, self.params.estimate_every)
        self._statuses[model.object_id] = TRACK_STATUS[model.label]
        track = next((t for t in self._tracks if t.id == model.object_id), None)
        if track is not None:
            normal = pair.direction if pair.normal is None else pair.normal
            self._touched[track.id] = pair.point + track.radius * normal
        return model

    def update(self, reading: TaxelReading, joint_positions: np.ndarray, joint_velocities: np.ndarray) -> EnvironmentUpdate:
        """One reading with the joint state at its stamp, both paths in this thread; stale readings
        only feed the pair builder's bookkeeping (it rejects them)."""
        batch = self._batch.add(reading.stamp, *self.surface(reading, joint_positions))
        if batch is not None:
            self.update_objects(*batch)
        changed = self.update_contact(reading, joint_positions, joint_velocities)
        return EnvironmentUpdate(self.tracks(), changed)
