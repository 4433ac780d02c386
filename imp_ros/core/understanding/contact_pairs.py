"""Stimulus–response pairs of a contact (paper III-A, eqs. 5–8), from calibrated skin readings and joint states.

Paper symbols and their names here (one scalar per pair, along the push direction n):
    ψ(t) = [Δx_m, ẋ_m, F_m]ᵀ  (eq. 5)   ContactPair(displacement, velocity, force)
    p_m   contact point (eq. 6)          ``point``: force-weighted centroid of the contact taxels [m]
    Δx_m  (eq. 6)                        displacement = (p_m(t) − p_m(t₀))·n [m], t₀ the episode's first
                                         reading, p_m(t) the arm's material point that was at p_m(t₀)
    ẋ_m = J(q) q̇  (eq. 7)                velocity = (J_c(q) q̇)·n [m/s], J_c the Jacobian at p_m of the link
                                         of the contact (LOCAL_WORLD_ALIGNED):
                                         v_link + ω × (p_m − o_link), the velocity of the arm's material point
    F_m = R F_z  (eq. 8)                 force = Σ f_i n_i·n [N] over the contact taxels (taxel normals n_i
                                         already rotated to the world frame by the bridge)
    then y = F_m = K Δx_m + D ẋ_m + C, θ = [K, D, C] (estimation.py).

Readings of the paper that are ours:
- Eq. 6 writes Δx_{m,t} = p_{m,t} − p_{m,t−1}, a step; the text after it collects Δx_m(0:t) "from the
  beginning of contact". A spring force needs the displacement since the contact began, so Δx is
  measured from the episode's first reading t₀.
- The skin locates the contact point when the contact begins (the force-weighted centroid of the
  contact taxels, on the link of the most-loaded one); from then on p_m(t) is that material point of
  the link, placed by the link's kinematics at q(t) (eq. 6's ᵂp = ᵂ_J T · ᴶp with ᴶp fixed). The
  taxel centroid itself jumps by a taxel pitch when the force moves to a neighbouring taxel: on the
  probe, up to 1.5 mm along n, which made C = 1.7 N and K 12 % low for one benchmark object.
- The pairs are scalar, along n: the unit table-plane direction in which the arm presses into the
  object, the force-weighted mean outward normal of the contact taxels over the confirming readings,
  fixed for the episode (−n is the direction of the force the object exerts on the arm). F is then
  the force the arm exerts on the object along n, > 0 while pressing, so K > 0 for an elastic object.
- Δx comes from the joint positions q(t), ẋ from the joint velocities q̇ through the Jacobian, never
  from differencing positions: the regressors are separate measurements, so K and D are separable
  (the authors' code made ẋ a fixed multiple of Δx).

Bad data is rejected and counted (``PairCounters``), never folded into a pair:
- non-finite stamp, q, q̇ or contact-taxel value, or an invalid taxel (no VALID bit, non-finite force)
  within ``cluster_separation`` of the contact, whose share of the force is unknown (``nonfinite``);
  a stale reading; a stamp not after the previous one;
- the table: a contact taxel whose normal points down (n_z < −``table_normal_z``) or whose position is
  within ``table_clearance`` of the table top: the reading is rejected whole;
- a contact that may be more than one object: its taxels more than ``cluster_separation`` apart in
  the table plane, or two of them whose horizontal normals are more than ``max_normal_angle`` apart
  (``ambiguous``; only that contact is rejected, not the reading's others, below);
- flicker: pairs start after ``confirm_readings`` consecutive usable contact readings (a miss before
  that ends the episode, counted in ``flickers``); once confirmed, more than ``max_gap`` readings in a
  row without a usable contact end it (the next episode restarts Δx).

Several objects at once. Eqs. 5–8 are per object O_m: F_m is the force of the taxels O_m presses,
Δx_m runs from the start of contact with O_m. A reading's contact taxels are therefore split into
contacts (``split_contacts``): two taxels are linked when within ``cluster_separation`` of each other
in the table plane and their horizontal normals within ``max_normal_angle``; a contact is a connected
group of linked taxels. A reading that is one contact by the rule above stays one (all its taxels are
linked to each other); one that is not is split where it breaks, and a group that is still ambiguous
(a chain of links) is rejected. Each contact continues the live episode whose newest point is within
``cluster_separation`` and newest normal within ``max_normal_angle`` of its own (the smallest angle;
an episode takes one contact a reading), or begins one; an episode that no contact of the reading
continues takes a miss. ``update_all`` gives the pairs of every contact of a reading, most loaded
first; ``update`` the first of them. Before the split such readings were rejected whole: in
random_28 the probe stayed wedged 8 s between the elastic o1 (contact normal −35°) and the fixed o6
(55°), every reading was rejected, and o6 never had a model (read as unknown).

A contact that turns: each pair also carries the reading's own contact normal (``normal``, the
force-weighted horizontal normal of its contact taxels: on a round object it points at the centre).
Once it has turned more than ``max_turn`` from n, the probe is sliding round the object (a spring
pushed past its hold gives way sideways, a pushed object slides off the tool): Δx along n no
longer compresses anything and F·n is a shrinking share of the force (negative past 90°). The
episode's pairs from then on are marked ``turned`` (for the rest of the episode, counted in
``turned``): they still say where the contact is, but they fit no model along n. ``max_turn``
(30°) is above the probe ring's taxel pitch (22.5°), so a contact shared with the next taxel is
not a turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.skin.layout import SkinLayout
from imp_ros.core.skin.taxel_stream import STATUS_CONTACT, STATUS_VALID, TaxelReading

REJECTIONS = ("nonfinite", "stale", "out_of_order", "table", "ambiguous", "unconfirmed")


@dataclass(frozen=True)
class ContactPair:
    """One ψ(t): stamp [s], displacement Δx [m], velocity ẋ [m/s], force F [N] along ``direction``;
    ``point`` (2,) [m] the contact point in the table plane, ``direction`` (2,) the unit push direction n;
    ``episode``: the number of its contact episode (Δx restarts with each); ``normal`` (2,) the unit
    contact normal of this reading (None: take n); ``turned``: the episode's normal has turned more
    than ``max_turn`` from n (module docstring), its pairs fit no model along n."""

    stamp: float
    displacement: float
    velocity: float
    force: float
    point: np.ndarray
    direction: np.ndarray
    episode: int
    normal: np.ndarray | None = None
    turned: bool = False


@dataclass(frozen=True)
class PairParams:
    """Rejection rules (SI units): see the module docstring."""

    confirm_readings: int = 3
    max_gap: int = 10  # readings (50 ms at 200 Hz): a bounce or a stick–slip separation is the same contact
    table_clearance: float = 0.005  # m above the table top
    table_normal_z: float = 0.7  # a normal with n_z < −0.7 (within 45° of straight down) faces the table
    cluster_separation: float = 0.03  # m, largest table-plane spread of one contact
    max_normal_angle: float = math.radians(60.0)  # rad, largest angle between two contact taxels' normals
    max_turn: float = math.radians(30.0)  # rad, the contact normal's turn from n after which pairs are ``turned``

    def __post_init__(self) -> None:
        if self.confirm_readings < 1 or self.max_gap < 0:
            raise ValueError(f"confirm_readings >= 1 and max_gap >= 0 expected, got {self.confirm_readings}, "
                             f"{self.max_gap}")


@dataclass
class PairCounters:
    """What the builder did with each reading: pairs made, readings without contact, rejections by reason."""

    pairs: int = 0
    no_contact: int = 0
    episodes: int = 0  # contact episodes begun
    split: int = 0  # readings whose contact taxels were more than one contact
    flickers: int = 0  # episodes that ended before they were confirmed
    turned: int = 0  # confirmed episodes whose contact normal turned more than max_turn from n
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REJECTIONS, 0))


@dataclass
class _Episode:
    """One contact: its number, its first point (world and link frame), the normals summed while
    confirming, the run and gap lengths, its newest point and normal (to match the next reading's)."""

    number: int  # counts from 1 (``PairCounters.episodes`` when it began)
    origin: np.ndarray  # (3,) m, p_m(t₀) in the world frame
    frame: int  # the contact link's frame id
    local: np.ndarray  # (3,) m, p_m(t₀) in that link's frame
    normal_sum: np.ndarray  # (2,) force-weighted horizontal normals of the confirming readings
    readings: int = 1
    gap: int = 0
    direction: np.ndarray | None = None  # (2,) n, fixed at confirmation
    turned: bool = False  # the contact normal has turned more than max_turn from n since
    last_point: np.ndarray | None = None  # (2,) m, the newest contact point in the table plane
    last_normal: np.ndarray | None = None  # (2,) the newest force-weighted horizontal normal (not normalised)


def horizontal_unit(vectors: np.ndarray) -> np.ndarray:
    """The table-plane parts (k, 2) of vectors (k, 3), normalised (zero where there is none)."""
    planar = vectors[:, :2]
    norms = np.sqrt(vectors[:, 0] * vectors[:, 0] + vectors[:, 1] * vectors[:, 1])[:, None]  # np.linalg.norm's sum
    return np.divide(planar, norms, out=np.zeros_like(planar), where=norms > 1e-9)


def split_contacts(positions: np.ndarray, normals: np.ndarray, forces: np.ndarray, separation: float,
                   max_angle: float) -> list[tuple[np.ndarray, bool]]:
    """The contact taxels (positions [m], unit normals, (k, 3); forces (k,) [N]) as contacts, most
    loaded first: the index arrays of the connected groups of the graph in which two taxels are
    linked when within ``separation`` [m] of each other in the table plane and their horizontal
    normals within ``max_angle`` [rad] (module docstring), each with whether it is ambiguous: two of
    its taxels not linked (table-plane spread above ``separation`` or normals more than
    ``max_angle`` apart, a chain of links: more than one object may be in it)."""
    planar = positions[:, :2]
    directions = horizontal_unit(normals)
    linked = (np.linalg.norm(planar[:, None, :] - planar[None, :, :], axis=2) <= separation) & \
        (directions @ directions.T >= math.cos(max_angle))
    group = np.full(len(forces), -1)  # a depth-first walk: on a handful of taxels ~0.15 ms cheaper than scipy's
    for seed in range(len(forces)):
        if group[seed] >= 0:
            continue
        group[seed], stack = seed, [seed]
        while stack:
            for j in np.flatnonzero(linked[stack.pop()] & (group < 0)):
                group[j] = seed
                stack.append(j)
    contacts = sorted((np.flatnonzero(group == g) for g in np.unique(group)),
                      key=lambda rows: -float(forces[rows].sum()))
    return [(rows, not linked[np.ix_(rows, rows)].all()) for rows in contacts]


def material_point_motion(robot: RobotModel, data: pin.Data, frame: int, q: np.ndarray, v: np.ndarray,
                          local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World position [m] and linear velocity [m/s] (3,) each of the point ``local`` [m] of link frame
    ``frame`` at q [rad], q̇ [rad/s]: p = R ᴶp + o and J_c(q) q̇ = v_o + ω × (p − o), the frame's twist
    (LOCAL_WORLD_ALIGNED)."""
    pin.forwardKinematics(robot.model, data, q, v)
    placement = pin.updateFramePlacement(robot.model, data, frame)
    point = placement.rotation @ local + placement.translation
    twist = pin.getFrameVelocity(robot.model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    return point, twist.linear + cross(twist.angular, point - placement.translation)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors, as ``np.cross`` computes it (the same products and differences), without
    its general-case overhead (~0.25 ms a call in the control loop)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class ContactPairBuilder:
    """Skin readings and joint states in, ContactPairs out (one per usable contact of a reading that
    continues a confirmed episode; several objects at once are several contacts)."""

    def __init__(self, robot: RobotModel, layout: SkinLayout, table_height: float,
                 params: PairParams = PairParams()) -> None:
        """``table_height`` [m]: the table top's z in the world frame."""
        self.robot, self.params, self.table_height = robot, params, table_height
        self.counters = PairCounters()
        self.last_rejection: str | None = None
        self._data = robot.model.createData()  # its own: never disturbs the caller's computations
        self._frame_of_id = {int(i): robot.model.getFrameId(link) for i, link in zip(layout.ids, layout.links)}
        self._episodes: list[_Episode] = []
        self._last_stamp = -math.inf

    @property
    def in_contact(self) -> bool:
        """Whether a confirmed contact episode is going on."""
        return any(e.direction is not None for e in self._episodes)

    @property
    def live_episodes(self) -> set[int]:
        """The numbers of the episodes going on (confirmed or not)."""
        return {e.number for e in self._episodes}

    def update(self, reading: TaxelReading, joint_positions: np.ndarray,
               joint_velocities: np.ndarray) -> ContactPair | None:
        """The first (most loaded contact's) pair of ``update_all``, or None."""
        pairs = self.update_all(reading, joint_positions, joint_velocities)
        return pairs[0] if pairs else None

    def update_all(self, reading: TaxelReading, joint_positions: np.ndarray,
                   joint_velocities: np.ndarray) -> list[ContactPair]:
        """The pairs of one reading with the joint state q [rad], q̇ [rad/s] at its stamp, one per
        contact of a confirmed episode, most loaded first. Without any, ``last_rejection`` names why
        (the reading's, or its most loaded contact's reason; counted in ``counters``)."""
        self.last_rejection = None
        contact = reading.subset((reading.status & STATUS_CONTACT) != 0)
        reason = self._rejection(reading, contact, joint_positions, joint_velocities)
        if reason is not None:
            self.counters.rejected[reason] += 1
            self.last_rejection = reason
            self._miss(self._episodes)
            return []
        self._last_stamp = reading.stamp
        if contact.ids.size == 0:
            self.counters.no_contact += 1
            self._miss(self._episodes)
            return []
        q = np.asarray(joint_positions, dtype=float)
        v = np.asarray(joint_velocities, dtype=float)
        p = self.params
        groups = split_contacts(contact.positions, contact.normals, contact.force, p.cluster_separation,
                                p.max_normal_angle)
        if len(groups) > 1:
            self.counters.split += 1
        pairs, reasons, continued = [], [], []
        for rows, ambiguous in groups:
            if ambiguous:
                reasons.append("ambiguous")
                continue
            pair, episode = self._pair(contact.subset(rows), q, v, continued)
            continued.append(episode)
            if pair is None:
                reasons.append("unconfirmed")
            else:
                pairs.append(pair)
        self._miss([e for e in self._episodes if all(e is not c for c in continued)])
        for reason in reasons:
            self.counters.rejected[reason] += 1
        if not pairs and reasons:
            self.last_rejection = reasons[0]
        return pairs

    def _pair(self, contact: TaxelReading, q: np.ndarray, v: np.ndarray,
              taken: list[_Episode]) -> tuple[ContactPair | None, _Episode]:
        """The pair of one contact (its taxels) at q, q̇, and its episode (one not in ``taken``); None
        while the episode is unconfirmed."""
        weights = contact.force / contact.force.sum()
        centroid = weights @ contact.positions
        normal = weights @ horizontal_unit(contact.normals)
        episode = self._continue(contact, centroid, normal, q, taken)
        if episode.direction is None:
            return None, episode
        n = episode.direction
        length = float(np.linalg.norm(normal))
        normal = normal / length if length > 1e-9 else n.copy()
        if not episode.turned and float(normal @ n) < math.cos(self.params.max_turn):
            episode.turned = True
            self.counters.turned += 1
        point, velocity = material_point_motion(self.robot, self._data, episode.frame, q, v, episode.local)
        force = float(contact.force @ (horizontal_unit(contact.normals) @ n))
        self.counters.pairs += 1
        return ContactPair(contact.stamp, float((point - episode.origin)[:2] @ n), float(velocity[:2] @ n),
                           force, centroid[:2].copy(), n.copy(), episode.number, normal, episode.turned), episode

    def _rejection(self, reading: TaxelReading, contact: TaxelReading, q: np.ndarray, v: np.ndarray) -> str | None:
        """The reason the whole reading is rejected, or None."""
        values = (np.asarray(q, dtype=float), np.asarray(v, dtype=float), contact.positions, contact.normals,
                  contact.force)
        if not math.isfinite(reading.stamp) or not all(np.isfinite(x).all() for x in values):
            return "nonfinite"
        if reading.stale:
            return "stale"
        if reading.stamp <= self._last_stamp:
            return "out_of_order"
        if contact.ids.size == 0:
            return None
        p = self.params
        if self._invalid_near(reading, contact.positions):
            return "nonfinite"
        if (contact.normals[:, 2] < -p.table_normal_z).any() or \
                (contact.positions[:, 2] < self.table_height + p.table_clearance).any():
            return "table"
        return None

    def _invalid_near(self, reading: TaxelReading, contact_positions: np.ndarray) -> bool:
        """Whether a taxel without a valid reading (no VALID bit or a non-finite force) lies within
        ``cluster_separation`` of a contact taxel: that contact's force may be incomplete."""
        invalid = ((reading.status & STATUS_VALID) == 0) | ~np.isfinite(reading.force)
        if not invalid.any():
            return False
        planar = reading.positions[invalid, :2]
        distance = np.linalg.norm(planar[:, None, :] - contact_positions[None, :, :2], axis=2)
        return bool(not np.isfinite(distance).all() or distance.min() <= self.params.cluster_separation)

    def _continue(self, contact: TaxelReading, centroid: np.ndarray, normal: np.ndarray, q: np.ndarray,
                  taken: list[_Episode]) -> _Episode:
        """The episode this contact (its taxels, centroid [m], mean horizontal normal) at joint positions
        q [rad] belongs to, advanced by it: of the live ones not ``taken``, the one whose newest point is
        within ``cluster_separation`` and newest normal within ``max_normal_angle`` of this contact's
        (the smallest angle), else a new one, its point fixed on the link."""
        p = self.params
        best, best_cos = None, math.cos(p.max_normal_angle)
        for candidate in self._episodes:
            if any(candidate is e for e in taken) or \
                    np.linalg.norm(candidate.last_point - centroid[:2]) > p.cluster_separation:
                continue
            cosine = float(_unit(candidate.last_normal) @ _unit(normal))
            if cosine >= best_cos:
                best, best_cos = candidate, cosine
        episode = best
        if episode is None:
            self.counters.episodes += 1
            frame = self._frame_of_id[int(contact.ids[np.argmax(contact.force)])]
            pin.framesForwardKinematics(self.robot.model, self._data, q)
            placement = self._data.oMf[frame]
            local = placement.rotation.T @ (centroid - placement.translation)
            episode = _Episode(number=self.counters.episodes, origin=centroid.copy(), frame=frame, local=local,
                               normal_sum=normal.copy())
            self._episodes.append(episode)
        elif episode.direction is None:
            episode.readings += 1
            episode.normal_sum += normal
        episode.gap = 0
        episode.last_point, episode.last_normal = centroid[:2].copy(), normal.copy()
        if episode.direction is None and episode.readings >= p.confirm_readings:
            episode.direction = episode.normal_sum / np.linalg.norm(episode.normal_sum)
        return episode

    def _miss(self, episodes: list[_Episode]) -> None:
        """A reading without a usable contact for each of ``episodes``: it ends an unconfirmed one (a
        flicker) at once, a confirmed one after more than ``max_gap`` in a row."""
        ended = []
        for episode in episodes:
            episode.gap += 1
            if episode.direction is None:
                self.counters.flickers += 1
                ended.append(episode)
            elif episode.gap > self.params.max_gap:
                ended.append(episode)
        self._episodes = [e for e in self._episodes if all(e is not x for x in ended)]


def _unit(vector: np.ndarray) -> np.ndarray:
    """``vector`` / its norm (zero stays zero)."""
    length = float(np.linalg.norm(vector))
    return vector / length if length > 1e-12 else vector
