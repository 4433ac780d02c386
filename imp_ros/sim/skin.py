"""Simulated TacSuit skin: what each taxel of the layout senses in the PyBullet world, as device frames.

Per frame, at the world's current time t:
- pose: each taxel's position p and outward normal n in the world frame, from PyBullet's own link
  frames (not from Pinocchio, so that the bridge's forward kinematics is checked against the engine);
- proximity d: a ray along n from p + ``RAY_START``·n to p + range·n; d = distance from p to the
  first hit on the table or an object, else nothing within range. The arm is transparent to the
  rays, as the controller of a real skin masks self-detections with the arm's model. A ray whose
  segment meets an object's bounding box goes to PyBullet's ray test (one batch); one that meets
  the table's box only is solved on that box, which is the table's exact shape (static and
  axis-aligned; ``segment_box_entries``). PyBullet's ray test costs ~9 µs a ray here. The two
  differ only within Bullet's 1 mm collision margin of the table: a start in that shell hits at 0
  in PyBullet, at the true surface here, and a start inside the table hits at once here (a taxel
  pressed into it) where PyBullet sees nothing;
- force f: every contact point between the arm and another body gives its normal force to the
  nearest taxel facing it on the link it touches (none if that link carries no taxel);
- noise: d + N(0, σ_d²), f + N(0, σ_f²), both seeded;
- counts: quantised with the device's per-taxel gain and offset (``calibration.from_si``);
- device clock: device_time = offset + t·(1 + drift), the skin controller's own clock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imp_ros.core.skin.calibration import Calibration, check_matches, from_si
from imp_ros.core.skin.layout import SkinLayout
from imp_ros.core.skin.protocol import SEQUENCE_MODULO, SkinFrame
from imp_ros.sim.world import SimWorld

RAY_START = 0.002  # m along the normal: past PyBullet's 1 mm collision margin around the taxel's own link
FACING = 0.5  # cos 60°: a taxel senses a contact whose normal is within 60° of its own


@dataclass(frozen=True)
class SkinNoise:
    """Standard deviations of the sensed values: proximity [m], force [N]."""

    proximity: float = 0.0005
    force: float = 0.01


@dataclass(frozen=True)
class DeviceClock:
    """The skin controller's clock: device_time = offset + t (1 + drift·1e-6) for ROS (sim) time t [s].

    offset: s, device time at t = 0; drift_ppm: rate error in parts per million.
    """

    offset: float = 1000.0
    drift_ppm: float = 20.0

    def device_time(self, ros_time: float) -> float:
        """Device clock reading [s] at ROS time ``ros_time`` [s]."""
        return self.offset + ros_time * (1.0 + self.drift_ppm * 1e-6)


def segment_box_entries(starts: np.ndarray, ends: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Where each segment (k, 3) → (k, 3) enters each axis-aligned box (m, 2, 3), as the fraction
    u ∈ [0, 1] of the way from start to end (0: it starts inside); +inf where it misses: (k, m).

    Slab test: the segment s + u (e − s) is inside box b on axis a for u between
    (b_min,a − s_a)/(e_a − s_a) and (b_max,a − s_a)/(e_a − s_a); it meets the box where the three
    intervals and [0, 1] overlap. A zero direction component is taken as ±1e-300, so that the
    axis's interval is everything or nothing (the box's faces included) without a 0/0.
    The arrays are laid out axis first, (3, m, k), so that every operation runs over the k segments
    at once: numpy's reductions over a short last axis cost ~0.1 µs per row here.
    """
    start, direction = np.ascontiguousarray(starts.T), np.ascontiguousarray((ends - starts).T)  # (3, k)
    inverse = 1.0 / np.where(direction == 0.0, np.copysign(1e-300, direction), direction)
    with np.errstate(over="ignore"):
        low = (boxes[:, 0, :].T[:, :, None] - start[:, None, :]) * inverse[:, None, :]  # (3, m, k)
        high = (boxes[:, 1, :].T[:, :, None] - start[:, None, :]) * inverse[:, None, :]
    near, far = np.minimum(low, high), np.maximum(low, high)
    enter = np.maximum(np.maximum(np.maximum(near[0], near[1]), near[2]), 0.0)  # (m, k)
    leave = np.minimum(np.minimum(np.minimum(far[0], far[1]), far[2]), 1.0)
    return np.where(enter <= leave, enter, np.inf).T


class SimulatedSkin:
    """Senses the world's taxel readings and packs them as protocol frames (sequence numbers from 0)."""

    def __init__(
        self,
        world: SimWorld,
        layout: SkinLayout,
        calibration: Calibration,
        noise: SkinNoise = SkinNoise(),
        clock: DeviceClock = DeviceClock(),
        seed: int = 0,
    ) -> None:
        check_matches(calibration, layout.ids)
        self.world, self.layout, self.calibration = world, layout, calibration
        self.noise, self.clock = noise, clock
        self.rng = np.random.default_rng(seed)
        self.sequence = 0
        self.unsensed_contacts = 0  # contact points on links without taxels
        links = sorted(set(layout.links))
        self._pybullet_links = [world.link_indices[name] for name in links]
        self._link_slot = np.array([links.index(name) for name in layout.links])  # taxel → its link's row
        self._taxels_of = {link: np.flatnonzero(self._link_slot == slot)
                           for slot, link in enumerate(self._pybullet_links)}

    def world_taxels(self) -> tuple[np.ndarray, np.ndarray]:
        """Taxel positions [m] and unit normals (N, 3) in the world frame, from PyBullet's link frames."""
        client, layout = self.world.client, self.layout
        states = client.getLinkStates(self.world.robot, self._pybullet_links, computeForwardKinematics=True)
        rotations = np.array([client.getMatrixFromQuaternion(state[5]) for state in states]).reshape(-1, 3, 3)
        origins = np.array([state[4] for state in states])
        per_taxel = rotations[self._link_slot]
        positions = np.einsum("nij,nj->ni", per_taxel, layout.positions) + origins[self._link_slot]
        return positions, np.einsum("nij,nj->ni", per_taxel, layout.normals)

    def proximity(self, positions: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Distance [m] (N,) along each normal to the table or an object; +inf if none within range.

        The rays that meet an object's bounding box are cast in PyBullet, the others solved on the
        table's box (module docstring).
        """
        starts = positions + RAY_START * normals
        ends = positions + self.layout.proximity_range[:, None] * normals
        entries = segment_box_entries(starts, ends, self.world.environment_boxes())  # the table first
        fraction = entries[:, 0]
        cast = np.flatnonzero(np.isfinite(entries[:, 1:]).any(axis=1))
        body, hit_fraction = self.world.cast_rays(starts[cast], ends[cast])
        fraction[cast] = np.where(body >= 0, hit_fraction, np.inf)
        hit = np.isfinite(fraction)
        distance = np.full(self.layout.count, np.inf)
        distance[hit] = RAY_START + fraction[hit] * (self.layout.proximity_range[hit] - RAY_START)
        return distance

    def force(self, positions: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Normal contact force [N] (N,) on each taxel.

        Every contact point gives its force to the nearest taxel of the link it touches among those
        facing the contact (n · n_c > ``FACING``, n_c the contact normal out of the arm), or of all
        the link's taxels when none faces it (a contact on an edge).
        """
        force = np.zeros(self.layout.count)
        for link, point, contact_normal, normal_force in self.world.arm_contacts():
            rows = self._taxels_of.get(link)
            if rows is None:
                self.unsensed_contacts += 1
                continue
            facing = rows[normals[rows] @ contact_normal > FACING]
            candidates = facing if facing.size else rows
            nearest = candidates[np.argmin(np.sum((positions[candidates] - point) ** 2, axis=1))]
            force[nearest] += normal_force
        return force

    def readings(self) -> tuple[np.ndarray, np.ndarray]:
        """Noisy proximity [m] (+inf: nothing within range) and force [N] of every taxel, (N,) each."""
        positions, normals = self.world_taxels()
        distance = self.proximity(positions, normals)
        force = self.force(positions, normals)
        n = self.layout.count
        finite = np.isfinite(distance)
        distance[finite] = np.maximum(distance[finite] + self.rng.normal(0.0, self.noise.proximity, finite.sum()), 0.0)
        return distance, force + self.rng.normal(0.0, self.noise.force, n)

    def frame(self, proximity: np.ndarray, force: np.ndarray) -> SkinFrame:
        """The device frame of these readings at the world's current time (counts clipped to 0..RAW_MAX)."""
        raw_proximity, raw_force = from_si(self.calibration, proximity, force, self.layout.proximity_range)
        frame = SkinFrame(self.sequence, self.clock.device_time(self.world.time), raw_proximity, raw_force,
                          np.zeros(self.layout.count, dtype=np.uint8))
        self.sequence = (self.sequence + 1) % SEQUENCE_MODULO
        return frame

    def sense(self) -> SkinFrame:
        """The frame the skin controller sends for the world's current state."""
        return self.frame(*self.readings())
