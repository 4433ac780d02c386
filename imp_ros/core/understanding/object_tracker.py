"""Object tracking: the object domain 𝒪(t) of paper III-A from the stream of proximity surface points.

Paper → code: each object O_i (eq. 1's union 𝒪 = ∪ O_i) is a ``Track``: a disc (centre c_i [m],
radius r_i [m]) in the table plane with a stable integer ``id`` and a ``status``: 'unknown' (O_k,
not yet touched), 'operable' (O_m) or 'inoperable' (O_f), set by the caller from the contact
models (``set_status``).

One ``update(stamp, points)`` per skin reading, with its surface points p [m] (k, 2)
(``proximity_points.surface_points``):

1. association: a point belongs to the track whose circle it is nearest to, if
   |‖p − c_i‖ − r_i| < ``gate``, else to the disc it lies in (objects do not overlap: an object
   pushed away from the arm has its near face move into its old disc); the rest are unexplained.
2. refit: a track that got points appends them to its memory (the newest ``memory_points``) and,
   once ``refit_points`` new ones have come, refits its circle (``circle_fit.fit_circle``, from its
   last circle; a fresh consensus if that fails) with weights w_j = exp(−(t − t_j)/τ) / n_j,
   τ = ``memory_decay`` [s], n_j the memory points in p_j's square of side ``spot`` (``spread``:
   the same spot seen again and again is one measurement, its systematic error does not average
   out; without this a short arc seen for long would outweigh the radius prior). An object no
   longer seen keeps its last circle.
   Motion: when the outline is known (radius_std ≤ ``known_radius`` [m], or held) and the new
   points' outline lies more than ``motion_threshold`` [m] off the older points' at the same
   bearings (``outline_shift``: the same face seen again, elsewhere) and a
   circle of the radius held from before (± ``held_radius``: pushing does not change its size)
   explains ≥ ``moved_support`` of them, the object moved: its memory restarts from the new points
   and that circle, and the radius stays held until an outline of ``release_span`` [rad] is seen
   again (a pushed object shows the arm a short arc at the contact). New points at bearings not
   seen before only extend the outline.
   A refit is not taken, and the track keeps its last circle, when its inliers span less than
   ``min_arc`` [rad] of outline, or its radius sits on a bound of the prior or cannot be told from
   one (``on_bound``), or the track is inoperable, its outline known, and the radius off its size
   by more than ``held_radius`` (below). A short arc does not place the centre: a circle of its size through one
   spot can turn about it, and only noise says where (an object seen as one spot for a second,
   its memory all of that spot, had its circle turned 6 cm about it onto its neighbour, which the
   merge then folded into it: the fixed neighbour took the pushed object's status and was pushed
   at 21 N in random_15). A radius on a bound is no object's outline (the probe's own, traced by
   the points near a contact), and one held only by the prior (radius_std near its spread) says
   the points did not determine the circle. A fixed object does not change size, while the
   curvature of the short arc the arm sees going by does: a known one (radius_std ≤ ``known_radius``)
   fitted 3.4–4.3 cm every 0.7 s for its 4.4 cm, its centre 1 cm to and fro, and the passage beside it
   opened and shut (random_59).
   New points that are not inliers of the refit are unexplained again (a neighbour's point that
   fell within the gate); those deeper inside a disc than the gate (its top, noise) are dropped,
   counted in ``inside``.
3. discovery: unexplained points are kept ``pending_time`` [s]; once ``min_points`` new ones have
   come, the clusters (``clusters``: gap ``cluster_gap`` [m]) that received any are fitted (on
   ``discovery_points`` of their points spread evenly over the readings: a surface that is not a
   circle, a wall, costs no more; the newest alone could all come from one reading, as many points
   as a reading near two objects gives, and never have the readings' support), and a
   circle whose radius is inside the prior's bounds (not on one: ``on_bound``) and whose inliers
   number ≥ ``min_points``, two or more from each of ≥ ``min_readings`` readings, and whose disc
   does not overlap the robot's (``keep_out``: the probe, by more than the gate) becomes a new track (a flickering taxel, stray points, a lone reading never do; the
   probe's four side rings see an object's face with several taxels at once). Its inliers leave
   the pending points, the rest stay: two objects close together that fell into one cluster come
   out one after the other, as two circles.
4. merge: two tracks one of whose circles contains the other's centre are one object seen twice
   (objects do not overlap); the older id stays.
5. evict: a track whose disc contains the centre of one of the robot's discs (``keep_out``) is no
   object: the probe stands where it was (a ghost of an object pushed away, a face fitted with a
   wrong circle). It is dropped, counted in ``evicted``.

Objects do not vanish: a track stays, with its ``last_seen`` [s], until ``forget`` is asked.
Bad input: points not of shape (k, 2) raise TrackerError; non-finite points are counted in
``invalid_points`` and dropped; a reading older than the previous one, or with a stamp that is not
finite, is counted in ``out_of_order`` and ignored.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from imp_ros.core.understanding.circle_fit import CircleFit, FitParams, RadiusPrior, fit_circle

STATUSES = ("unknown", "operable", "inoperable")


class TrackerError(ValueError):
    """Points or settings the tracker cannot use; the message says which."""


class UnknownTrackError(KeyError):
    """No track has this id."""


@dataclass(frozen=True)
class TrackerParams:
    """Settings of the ObjectTracker (SI units)."""

    gate: float = 0.008  # m, a point this close to a track's circle belongs to it
    cluster_gap: float = 0.02  # m, unexplained points closer than this are in one cluster
    min_points: int = 12  # inliers a new track needs
    min_readings: int = 3  # readings that gave two or more of them
    pending_time: float = 1.0  # s, unexplained points are kept this long
    pending_points: int = 1000  # and at most this many (the newest)
    discovery_points: int = 150  # a cluster is fitted on this many of its points, spread over its readings
    memory_points: int = 400  # points kept per track (the newest)
    memory_decay: float = 2.0  # s, τ of the point weights
    refit_points: int = 20  # a track is refitted once it has this many new points
    spot: float = 0.003  # m, points in one square of this side weigh as one
    motion_threshold: float = 0.0015  # m, shift of the outline that means the object moved
    known_radius: float = 0.003  # m, radius_std under which the outline is known well enough to see it move
    held_radius: float = 0.002  # m, spread of the radius prior while it moves (its size does not change)
    moved_support: float = 0.8  # share of the fresh points a moved circle must explain
    release_span: float = np.pi / 2  # rad of outline that frees a held radius
    min_arc: float = 0.3  # rad of outline a refit needs to move the circle
    fit: FitParams = FitParams()

    def __post_init__(self) -> None:
        for name in ("gate", "cluster_gap", "pending_time", "memory_decay", "spot", "motion_threshold",
                     "known_radius", "held_radius", "moved_support", "release_span", "min_arc"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise TrackerError(f"{name}: expected a finite value > 0, got {getattr(self, name)!r}")
        for name in ("min_points", "min_readings", "pending_points", "discovery_points", "memory_points",
                     "refit_points"):
            if getattr(self, name) < 1:
                raise TrackerError(f"{name}: expected an integer >= 1, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class Track:
    """One object of 𝒪(t), a snapshot: disc and uncertainty [m], bookkeeping."""

    id: int
    centre: np.ndarray  # (2,) m, world frame
    radius: float  # m
    centre_std: float  # m
    radius_std: float  # m
    arc_span: float  # rad of the outline seen in the last fit
    status: str  # one of STATUSES
    first_seen: float  # s
    last_seen: float  # s, stamp of the newest reading that gave it points
    readings: int  # readings that gave it points
    points: int  # points in its memory


@dataclass
class TrackerCounters:
    """What the tracker received and did with it, since it was made."""

    readings: int = 0
    points: int = 0
    invalid_points: int = 0
    out_of_order: int = 0
    inside: int = 0
    created: int = 0
    merged: int = 0
    evicted: int = 0
    moves: int = 0  # refits that found the object moved


@dataclass
class _TrackState:
    """A track's circle, point memory (world frame, m; stamps s) and bookkeeping."""

    id: int
    fit: CircleFit
    points: np.ndarray  # (m, 2) m
    stamps: np.ndarray  # (m,) s
    first_seen: float
    last_seen: float
    readings: int = 1
    status: str = "unknown"
    unfitted: int = 0  # newest points not yet in a fit
    size: float = np.nan  # m, the radius fitted before it last moved
    holding: bool = False  # the radius is held at ``size`` (it moved, no wide arc seen since)

    def __post_init__(self) -> None:
        self.size = self.fit.radius

    def snapshot(self) -> Track:
        """The caller's copy."""
        fit = self.fit
        return Track(self.id, fit.centre.copy(), fit.radius, fit.centre_std, fit.radius_std, fit.arc_span,
                     self.status, self.first_seen, self.last_seen, self.readings, len(self.points))


@dataclass
class _Pending:
    """Unexplained points [m], their stamps [s] and reading numbers."""

    points: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    stamps: np.ndarray = field(default_factory=lambda: np.empty(0))
    readings: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=int))  # reading number

    def keep(self, mask: np.ndarray) -> None:
        self.points, self.stamps, self.readings = self.points[mask], self.stamps[mask], self.readings[mask]

    def add(self, points: np.ndarray, stamp: float, reading: int) -> None:
        self.points = np.vstack([self.points, points])
        self.stamps = np.append(self.stamps, np.full(len(points), stamp))
        self.readings = np.append(self.readings, np.full(len(points), reading))


class ObjectTracker:
    """The objects seen so far, from successive readings' surface points; ids are stable."""

    def __init__(self, params: TrackerParams = TrackerParams()) -> None:
        self.params = params
        self.counters = TrackerCounters()
        self._tracks: dict[int, _TrackState] = {}
        self._pending = _Pending()
        self._next_id = 1
        self._stamp = -np.inf
        self._unexamined = 0  # unexplained points added since the clusters were last examined
        self._examined = 0  # the reading number they were last examined at

    # --- queries and caller's decisions --------------------------------------------------------
    def tracks(self) -> list[Track]:
        """Every track, by id."""
        return [self._tracks[i].snapshot() for i in sorted(self._tracks)]

    def set_status(self, track_id: int, status: str) -> None:
        """Mark object ``track_id`` 'unknown', 'operable' or 'inoperable' (from its contact model)."""
        if status not in STATUSES:
            raise TrackerError(f"status: expected one of {list(STATUSES)}, got {status!r}")
        self._state(track_id).status = status

    def forget(self, before: float) -> list[int]:
        """Drop the tracks last seen before ``before`` [s]; their ids (never reused)."""
        gone = [i for i, t in self._tracks.items() if t.last_seen < before]
        for i in gone:
            del self._tracks[i]
        return gone

    def move(self, track_id: int, centre: np.ndarray) -> None:
        """Object ``track_id`` is known to be at ``centre`` (2,) [m] now (the caller's contact on its
        outline): its circle moves there with its radius held, as when the points show it moved, and
        its memory keeps only the points on the moved outline. A shift within ``motion_threshold`` is
        the outline's error, not a move: ignored."""
        track = self._state(track_id)
        centre = np.asarray(centre, dtype=float)
        if not (centre.shape == (2,) and np.isfinite(centre).all()):
            raise TrackerError(f"centre: expected a finite (2,) point, got {centre!r}")
        if float(np.hypot(*(centre - track.fit.centre))) <= self.params.motion_threshold:
            return
        track.fit = replace(track.fit, centre=centre.copy(), radius=track.size)
        on_outline = np.abs(np.linalg.norm(track.points - centre, axis=1) - track.size) < self.params.gate
        track.points, track.stamps, track.unfitted = track.points[on_outline], track.stamps[on_outline], 0
        track.holding = True
        self.counters.moves += 1

    def _state(self, track_id: int) -> _TrackState:
        if track_id not in self._tracks:
            raise UnknownTrackError(f"no track with id {track_id!r}; ids: {sorted(self._tracks)}")
        return self._tracks[track_id]

    # --- one reading ---------------------------------------------------------------------------
    def update(self, stamp: float, points: np.ndarray, keep_out: np.ndarray | None = None) -> list[Track]:
        """Take one reading's surface points (k, 2) [m] sensed at ``stamp`` [s], with the discs the robot
        occupied meanwhile (``keep_out`` (m, 3): x, y, radius [m]; no object is found there);
        every track, by id."""
        points = np.asarray(points, dtype=float)
        if points.ndim != 2 or points.shape[1] != 2:
            raise TrackerError(f"points: expected shape (k, 2), got {points.shape}")
        keep_out = np.empty((0, 3)) if keep_out is None else np.asarray(keep_out, dtype=float)
        if keep_out.ndim != 2 or keep_out.shape[1] != 3 or not np.isfinite(keep_out).all():
            raise TrackerError(f"keep_out: expected finite discs (m, 3), got shape {keep_out.shape}")
        if not (np.isfinite(stamp) and stamp >= self._stamp):
            self.counters.out_of_order += 1
            return self.tracks()
        self._stamp = stamp
        finite = np.isfinite(points).all(axis=1)
        self.counters.invalid_points += int(len(points) - finite.sum())
        points = points[finite]
        self.counters.readings += 1
        self.counters.points += len(points)
        owner = self._associate(points)
        unexplained = [points[owner == -1]]
        for track_id in np.unique(owner[owner >= 0]):
            unexplained.append(self._refit(self._tracks[int(track_id)], points[owner == track_id], stamp))
        unexplained = np.vstack(unexplained)
        inside = self._inside(unexplained)
        self.counters.inside += int(inside.sum())
        self._discover(unexplained[~inside], stamp, keep_out)
        self._merge()
        self._evict(keep_out)
        return self.tracks()

    def _discs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every track's id (m,), centre (m, 2) [m] and radius (m,) [m]."""
        states = list(self._tracks.values())
        return (np.array([t.id for t in states], dtype=int), np.array([t.fit.centre for t in states]).reshape(-1, 2),
                np.array([t.fit.radius for t in states]))

    def _associate(self, points: np.ndarray) -> np.ndarray:
        """Track id (k,) of each point: the nearest circle within the gate, else the disc it lies in
        (an object pushed away from the arm: its near face moves into the old disc); −1 unexplained."""
        owner = np.full(len(points), -1)
        if not self._tracks or not len(points):
            return owner
        ids, centres, radii = self._discs()
        distance = np.linalg.norm(points[:, None, :] - centres[None, :, :], axis=2)
        residual = np.abs(distance - radii)
        nearest = np.argmin(residual, axis=1)
        near = residual[np.arange(len(points)), nearest] < self.params.gate
        depth = (radii - distance) / radii  # > 0 inside a disc
        within = ~near & (depth.max(axis=1) > 0.0)
        owner[near] = ids[nearest[near]]
        owner[within] = ids[np.argmax(depth, axis=1)[within]]
        return owner

    def _inside(self, points: np.ndarray) -> np.ndarray:
        """Whether each point (k, 2) [m] lies deeper than the gate inside a track's disc (k,) bool."""
        if not self._tracks or not len(points):
            return np.zeros(len(points), dtype=bool)
        _, centres, radii = self._discs()
        distance = np.linalg.norm(points[:, None, :] - centres[None, :, :], axis=2)
        return (distance < radii - self.params.gate).any(axis=1)

    def _refit(self, track: _TrackState, points: np.ndarray, stamp: float) -> np.ndarray:
        """Append the points to the track's memory and, once it has ``refit_points`` new ones, refit its
        circle; the new points that are not inliers of the refit."""
        keep = self.params.memory_points
        track.points = np.vstack([track.points, points])[-keep:]
        track.stamps = np.append(track.stamps, np.full(len(points), stamp))[-keep:]
        track.last_seen = stamp
        track.readings += 1
        track.unfitted = min(track.unfitted + len(points), len(track.points))
        if track.unfitted < self.params.refit_points:
            return np.empty((0, 2))
        fresh = np.arange(len(track.points)) >= len(track.points) - track.unfitted
        weights = np.exp((track.stamps - stamp) / self.params.memory_decay) * spread(track.points, self.params.spot)
        fit = self._moved_fit(track, fresh, weights)
        if fit is not None:  # pushed: the fresh points alone, the radius held until a wide arc is seen
            track.points, track.stamps, fresh = track.points[fresh], track.stamps[fresh], fresh[fresh]
            track.holding = True
            self.counters.moves += 1
        else:
            params = self._held(track.size) if track.holding else self.params.fit
            fit = fit_circle(track.points, weights, params, start=(track.fit.centre, track.fit.radius))
            if fit is None:  # the last circle was poor: a fresh consensus
                fit = fit_circle(track.points, weights, params)
            if fit is not None and (fit.arc_span < self.params.min_arc or on_bound(fit, params.prior)):
                fit = None  # the centre not placed by the points, or no object's outline: the last circle stays
            if (fit is not None and track.status == "inoperable" and track.fit.radius_std <= self.params.known_radius
                    and abs(fit.radius - track.size) > self.params.held_radius):
                fit = None  # a fixed object known does not change its size: a short arc's curvature is off
            if fit is not None and (not track.holding or fit.arc_span >= self.params.release_span):
                track.size, track.holding = fit.radius, False
        if fit is None:
            return np.empty((0, 2))
        rejected = fresh & ~fit.inliers
        evicted = track.points[rejected]
        track.fit, track.unfitted = fit, 0
        track.points, track.stamps = track.points[~rejected], track.stamps[~rejected]
        return evicted

    def _moved_fit(self, track: _TrackState, fresh: np.ndarray, weights: np.ndarray) -> CircleFit | None:
        """The circle of the fresh points (mask) if they show the object moved: its outline is known
        (radius held, or fitted to ``known_radius``), the fresh points' outline shifted by more than
        ``motion_threshold`` from the older points' at the same bearings, and nearly all of them
        (``moved_support``) lie on one circle of the radius it had before it moved. Points scattered
        inside the disc (hits on its top, noise) fail the last test."""
        if not (track.holding or track.fit.radius_std <= self.params.known_radius):
            return None  # an outline not yet known: a shift is as likely its error
        shift = outline_shift(track.points, fresh, track.fit.centre, track.fit.radius)
        if abs(shift) <= self.params.motion_threshold:
            return None
        points = track.points[fresh]
        start = (track.fit.centre + shift * bearing(points, track.fit.centre), track.size)
        fit = fit_circle(points, weights[fresh], self._held(track.size), start=start)
        return fit if fit is not None and fit.inliers.mean() >= self.params.moved_support else None

    def _held(self, radius: float) -> FitParams:
        """The fit's settings with the radius prior narrowed to ``radius`` ± ``held_radius`` [m]."""
        prior = self.params.fit.prior
        nominal = float(np.clip(radius, prior.minimum, prior.maximum))
        return replace(self.params.fit, prior=replace(prior, nominal=nominal, spread=self.params.held_radius))

    def _discover(self, points: np.ndarray, stamp: float, keep_out: np.ndarray) -> None:
        """Add unexplained points to the pending ones; make tracks of the clusters that now fit a circle."""
        params, pending = self.params, self._pending
        pending.add(points, stamp, self.counters.readings)
        pending.keep(pending.stamps >= stamp - params.pending_time)
        pending.keep(np.arange(len(pending.stamps)) >= len(pending.stamps) - params.pending_points)
        self._unexamined += len(points)
        if self._unexamined < params.min_points:
            return
        self._unexamined = 0
        labels = clusters(pending.points, params.cluster_gap)
        claimed = np.zeros(len(labels), dtype=bool)
        for label in np.unique(labels[pending.readings > self._examined]):
            members = evenly(np.flatnonzero(labels == label), params.discovery_points)
            if not self._supported(pending.readings[members]):
                continue
            fit = fit_circle(pending.points[members], params=params.fit)
            if fit is None or on_bound(fit, params.fit.prior) or self._overlaps(fit, keep_out) or not self._supported(
                    pending.readings[members[fit.inliers]]):
                continue
            support = members[fit.inliers]
            self._tracks[self._next_id] = _TrackState(self._next_id, fit, pending.points[support],
                                                      pending.stamps[support], float(pending.stamps[support].min()),
                                                      stamp, len(np.unique(pending.readings[support])))
            self._next_id += 1
            self.counters.created += 1
            claimed[support] = True
        pending.keep(~claimed)
        self._examined = self.counters.readings

    def _overlaps(self, fit: CircleFit, keep_out: np.ndarray) -> bool:
        """Whether the fitted disc reaches more than the gate into one of the robot's discs (x, y, r) (m, 3) [m]."""
        gaps = np.hypot(keep_out[:, 0] - fit.centre[0], keep_out[:, 1] - fit.centre[1]) - keep_out[:, 2] - fit.radius
        return bool((gaps < -self.params.gate).any())

    def _supported(self, readings: np.ndarray) -> bool:
        """Whether points with these reading numbers can make a track: ≥ ``min_points`` of them, and
        ≥ ``min_readings`` readings that gave two or more (a lone point per reading is a flicker)."""
        _, counts = np.unique(readings, return_counts=True)
        return len(readings) >= self.params.min_points and int((counts >= 2).sum()) >= self.params.min_readings

    def _evict(self, keep_out: np.ndarray) -> None:
        """Drop the tracks whose disc contains the centre of a robot disc (x, y, r) (m, 3) [m]."""
        for track_id, track in list(self._tracks.items()):
            distance = np.hypot(keep_out[:, 0] - track.fit.centre[0], keep_out[:, 1] - track.fit.centre[1])
            if (distance < track.fit.radius).any():
                del self._tracks[track_id]
                self.counters.evicted += 1

    def _merge(self) -> None:
        """Fold every pair of tracks, one of whose circles contains the other's centre, into the older one."""
        while len(self._tracks) > 1:
            ids = np.array(sorted(self._tracks))
            centres = np.array([self._tracks[i].fit.centre for i in ids])
            radii = np.array([self._tracks[i].fit.radius for i in ids])
            distance = np.linalg.norm(centres[:, None, :] - centres[None, :, :], axis=2)
            overlapping = np.triu(distance < np.maximum(radii[:, None], radii[None, :]), k=1)
            if not overlapping.any():
                return
            older, newer = np.argwhere(overlapping)[0]
            self._fold(self._tracks[int(ids[older])], self._tracks.pop(int(ids[newer])))
            self.counters.merged += 1

    def _fold(self, older: _TrackState, newer: _TrackState) -> None:
        """Give the newer track's points and history to the older one and refit it."""
        order = np.argsort(np.append(older.stamps, newer.stamps), kind="stable")[-self.params.memory_points:]
        older.points = np.vstack([older.points, newer.points])[order]
        older.stamps = np.append(older.stamps, newer.stamps)[order]
        fit = fit_circle(older.points, np.exp((older.stamps - older.stamps.max()) / self.params.memory_decay),
                         self.params.fit)
        older.fit, older.unfitted = (fit if fit is not None else older.fit), 0
        older.size, older.holding = older.fit.radius, False
        older.first_seen = min(older.first_seen, newer.first_seen)
        older.last_seen = max(older.last_seen, newer.last_seen)
        older.readings += newer.readings
        older.status = newer.status if older.status == "unknown" else older.status


BOUND_SIGMAS = 3.0  # a radius fewer standard deviations than this from a bound of the prior is on it


def on_bound(fit: CircleFit, prior: RadiusPrior) -> bool:
    """Whether a fitted radius sits on a bound of the prior, within ``BOUND_SIGMAS`` of its standard
    deviation: the points asked for a circle no object has (the probe's own 2 cm outline traced by
    the points near a contact, a wall), or one they cannot tell from it."""
    margin = BOUND_SIGMAS * fit.radius_std
    return fit.radius <= prior.minimum + margin or fit.radius >= prior.maximum - margin


def outline_shift(points: np.ndarray, fresh: np.ndarray, centre: np.ndarray, radius: float) -> float:
    """How far [m] the fresh points (mask) of an object's memory (k, 2) [m] lie outside the circle
    (c [m], r [m]) compared with the older points at the same bearings (≥ 3 of them): the median of
    their signed residuals ‖p − c‖ − r minus that of the older ones (< 0: the face moved into the
    disc, the object was pushed away). 0 when too few older points share their bearings: fresh
    points where none were before only extend the outline."""
    offset = points - centre
    residual = np.linalg.norm(offset, axis=1) - radius
    angle = np.arctan2(offset[:, 1], offset[:, 0])
    middle = np.angle(np.mean(np.exp(1j * angle[fresh])))
    relative = np.angle(np.exp(1j * (angle - middle)))
    overlap = ~fresh & (relative >= relative[fresh].min()) & (relative <= relative[fresh].max())
    if overlap.sum() < 3:
        return 0.0
    return float(np.median(residual[fresh]) - np.median(residual[overlap]))


def evenly(indices: np.ndarray, count: int) -> np.ndarray:
    """At most ``count`` of the (time-ordered) ``indices``, evenly spaced from the first to the last."""
    if len(indices) <= count:
        return indices
    return indices[np.linspace(0, len(indices) - 1, count).round().astype(int)]


def bearing(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Unit vector (2,) from ``centre`` [m] towards the points (k, 2) [m] on average."""
    mean = np.mean((points - centre) / np.linalg.norm(points - centre, axis=1, keepdims=True), axis=0)
    return mean / max(float(np.linalg.norm(mean)), 1e-12)


def spread(points: np.ndarray, spot: float) -> np.ndarray:
    """Weight (k,) of each point (k, 2) [m]: 1 / the number of points in its square cell of side
    ``spot`` [m]. The same spot seen again and again (an arm that moves straight at an object, one
    that stands still) is one measurement, not many: its error does not average out."""
    cells = np.floor(points / spot).astype(np.int64)
    cells -= cells.min(axis=0)
    _, member, counts = np.unique(cells[:, 0] * (int(cells[:, 1].max()) + 1) + cells[:, 1], return_inverse=True,
                                  return_counts=True)
    return 1.0 / counts[member]


def clusters(points: np.ndarray, gap: float) -> np.ndarray:
    """Cluster label (k,) of each point (k, 2) [m]: the 8-connected groups of occupied square cells of
    side ``gap`` [m]. Two points closer than the gap are always in one cluster (in the same or
    adjacent cells); points up to 2√2 gaps apart may be. Linear in k, unlike pairwise linkage, whose
    cost grows with the square of a dense cluster's size."""
    cells = np.floor(points / gap).astype(np.int64)
    cells -= cells.min(axis=0) - 1
    width = int(cells[:, 1].max()) + 2
    keys = cells[:, 0] * width + cells[:, 1]
    occupied, member = np.unique(keys, return_inverse=True)
    edges = []
    for dx, dy in ((1, -1), (1, 0), (1, 1), (0, 1)):
        neighbour = occupied + dx * width + dy
        where = np.minimum(np.searchsorted(occupied, neighbour), len(occupied) - 1)
        found = occupied[where] == neighbour
        edges.append(np.column_stack([np.flatnonzero(found), where[found]]))
    pairs = np.vstack(edges)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(occupied), len(occupied)))
    return connected_components(graph, directed=False)[1][member.ravel()]
