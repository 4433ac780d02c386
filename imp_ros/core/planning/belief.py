"""What the planner knows of the environment at a tick: the objects of 𝒪(t) with their contact models,
and the skin's contact now (paper III-A, III-B as the reactive planner consumes them).

Paper → code: O_i with status O_k (unknown), O_m (operable), O_f (inoperable) is an ``ObjectBelief``
(``label``: 'unknown' | 'fixed' | 'movable' | 'elastic'; fixed is inoperable, movable and elastic
operable), θ̂ = [K, D, C] its ``stiffness`` [N/m], ``damping`` [N·s/m], ``constant_force`` [N], σ its
``confidence``. The contact ``Contact``, one per object the skin presses: the point where the
skin is pressed [m], the push direction n (unit, from the tool into the object: the pressed taxels'
outward normal, force-weighted), their contact force [N] and the object they belong to (each
taxel's nearest outline within ``assign_distance``; −1 when none is known there); the strongest
carries the others.

Unexplained surface: the points s = p + d n [m] the reading's proximity sees (``proximity_points.
surface_points``: the table and steep rays left out) that lie farther than ``assign_distance``
outside every known object's disc: something the object list does not have yet (an object just
come into view, one hidden behind another until the arm moved round, one too close to home for the
tracker to have found it before the first move). The planner slows towards them as towards an
unknown object: the skin sees them a reading after they come into range, the tracker's track comes
hundreds of milliseconds later.

Raised surface: the points seen higher above the table than ``wrist_height`` (the flange: the tool's
top). The planner's objects are discs in the tool's plane, gone round by the probe; an object that
rises above the flange is met first by the wrist, which is wider than the probe (``PlannerParams.
wrist_radius``): the planner widens the disc of an object such a point lies on.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from imp_ros.core.skin.taxel_stream import STATUS_VALID, TaxelReading
from imp_ros.core.understanding.environment import nearest_object
from imp_ros.core.understanding.proximity_points import surface_points

LABELS = ("unknown", "fixed", "movable", "elastic")


@dataclass(frozen=True)
class ObjectBelief:
    """One object as the planner sees it: disc [m] and contact model."""

    id: int
    centre: np.ndarray  # (2,) m
    radius: float  # m
    label: str = "unknown"  # one of LABELS
    confidence: float = 0.0  # σ ∈ [0, 1]
    stiffness: float = math.nan  # K̂ N/m
    damping: float = math.nan  # D̂ N·s/m
    constant_force: float = math.nan  # Ĉ N

    @property
    def unknown(self) -> bool:
        return self.label == "unknown"

    @property
    def inoperable(self) -> bool:
        return self.label == "fixed"

    @property
    def operable(self) -> bool:
        return self.label in ("movable", "elastic")


@dataclass(frozen=True)
class Contact:
    """The skin's contact with one object at a tick: point [m] (2,), push direction (2,) unit, force [N],
    object id (−1: none); on the strongest, the contacts with the other objects pressed at that tick."""

    point: np.ndarray
    direction: np.ndarray
    force: float
    object_id: int = -1
    others: tuple[Contact, ...] = ()

    @property
    def total_force(self) -> float:
        """The skin's contact force [N], on every object pressed."""
        return self.force + sum(other.force for other in self.others)


def skin_contact(positions: np.ndarray, normals: np.ndarray, forces: np.ndarray, objects: list[ObjectBelief],
                 assign_distance: float, min_force: float) -> Contact | None:
    """The contact of a reading's pressed taxels (positions (k, 3) [m], outward normals (k, 3), forces
    (k,) [N]; NaN or ≤ 0 ignored), one per object: each taxel goes to the object whose outline is
    nearest its position, within ``assign_distance`` [m] (−1: none), and each object's taxels give
    their force-weighted point and horizontal direction and their total force. The strongest of
    them, with the others; None when the skin's total is below ``min_force`` [N] or the taxels point
    straight up or down. One contact for all the taxels, with a tool between two objects, mixed
    their opposite normals: an elastic object pushed with 1.3 N and an unknown one touched beside
    it at 0.6 N made one contact of 1.85 N, turned 30° off the push, and F* pushed along it with
    6.8 N (random layout 9)."""
    forces = np.asarray(forces, dtype=float)
    pressed = np.isfinite(forces) & (forces > 0.0) & np.isfinite(positions).all(axis=1) & np.isfinite(normals).all(axis=1)
    if float(forces[pressed].sum()) < min_force:
        return None
    positions, normals, forces = positions[pressed, :2], normals[pressed, :2], forces[pressed]
    owners = np.array([_owner(objects, point, assign_distance) for point in positions], dtype=int)
    contacts = [c for c in (_contact_of(positions[owners == i], normals[owners == i], forces[owners == i], int(i))
                            for i in np.unique(owners)) if c is not None]
    if not contacts:
        return None
    contacts.sort(key=lambda c: -c.force)
    return replace(contacts[0], others=tuple(contacts[1:]))


def _owner(objects: list[ObjectBelief], point: np.ndarray, assign_distance: float) -> int:
    belief = nearest_object(objects, point, assign_distance)
    return -1 if belief is None else belief.id


def _contact_of(positions: np.ndarray, normals: np.ndarray, forces: np.ndarray, object_id: int) -> Contact | None:
    """The contact of one object's taxels (positions (k, 2) [m], normals (k, 2), forces (k,) [N] > 0);
    None when their normals cancel."""
    total = float(forces.sum())
    weights = forces / total
    direction = weights @ normals
    length = float(np.linalg.norm(direction))
    if length < 1e-6:
        return None
    return Contact(weights @ positions, direction / length, total, object_id)


def reading_contact(reading: TaxelReading | None, objects: list[ObjectBelief], assign_distance: float,
                    min_force: float) -> Contact | None:
    """The contact of a reading's taxels with the CONTACT bit (``skin_contact``); None without a reading,
    or for a stale one."""
    if reading is None or reading.stale:
        return None
    pressed = reading.contacts()
    return skin_contact(pressed.positions, pressed.normals, pressed.force, objects, assign_distance, min_force)


@dataclass(frozen=True)
class Surface:
    """A reading's surface points [m] as the planner takes them: those no object explains (k, 2) and
    those seen above the wrist's height (j, 2) (module docstring)."""

    unexplained: np.ndarray
    raised: np.ndarray


NO_SURFACE = Surface(np.empty((0, 2)), np.empty((0, 2)))


def reading_surface(reading: TaxelReading | None, objects: list[ObjectBelief], table_height: float,
                    margin: float, wrist_height: float) -> Surface:
    """The reading's surface points (``proximity_points.surface_points``, the table top at
    ``table_height`` [m]): those farther than ``margin`` [m] outside every object's disc, and those
    higher than ``wrist_height`` [m] above the table; none without a reading, or for a stale one."""
    if reading is None or reading.stale:
        return NO_SURFACE
    seen = surface_points(reading.positions, reading.normals, reading.proximity, table_height,
                          valid=(reading.status & STATUS_VALID) != 0)
    points, raised = seen.points, seen.points[seen.heights > table_height + wrist_height]
    return Surface(points[~on_discs(points, objects, margin).any(axis=1)], raised)


def on_discs(points: np.ndarray, objects: list[ObjectBelief], margin: float) -> np.ndarray:
    """Whether each of ``points`` (k, 2) [m] lies in each object's disc or within ``margin`` [m]
    outside it (k, m)."""
    if not objects or not len(points):
        return np.zeros((len(points), len(objects)), dtype=bool)
    centres = np.array([o.centre for o in objects])
    reach = np.array([o.radius for o in objects]) + margin
    return np.hypot(points[:, None, 0] - centres[None, :, 0], points[:, None, 1] - centres[None, :, 1]) <= reach


def combine(tracks: Iterable[tuple[int, np.ndarray, float]],
            models: Mapping[int, tuple[str, float, tuple[float, float, float]]]) -> list[ObjectBelief]:
    """Beliefs from the object list ((id, centre [m] (2,), radius [m]) each) and the contact models
    (id → (class, σ, θ̂ = (K, D, C))); an object without a model is unknown."""
    out = []
    for track_id, centre, radius in tracks:
        label, confidence, theta = models.get(track_id, ("unknown", 0.0, (math.nan,) * 3))
        out.append(ObjectBelief(int(track_id), np.asarray(centre, dtype=float), float(radius),
                                label if label in LABELS else "unknown", float(confidence), *map(float, theta)))
    return out
