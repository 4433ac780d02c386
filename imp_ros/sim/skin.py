"""Simulated TacSuit skin: what each taxel of the layout senses in the PyBullet world, as device frames.

Per frame, at the world's current time t:
- pose: each taxel's position p and outward normal n in the world frame, from PyBullet's own link
  frames (not from Pinocchio, so that the bridge's forward kinematics is checked against the engine);
- proximity d: a ray along n from p + ``RAY_START``·n to p + range·n (one batched ray test for all
  taxels whose ray meets a body's bounding box); d = distance from p to the first hit on the table
  or an object, else nothing within range. The arm is transparent to the rays, as the controller
  of a real skin masks self-detections with the arm's model;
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


def rays_meeting_boxes(starts: np.ndarray, ends: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Whether each segment (k, 3) → (k, 3) meets any axis-aligned box (m, 2, 3): (k,) bool.

    Slab test: the segment s + u (e − s), u ∈ [0, 1], is inside box b on axis a for u between
    (b_min,a − s_a)/(e_a − s_a) and (b_max,a − s_a)/(e_a − s_a); it meets the box when the three
    intervals overlap.
    """
    direction = (ends - starts)[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        low = (boxes[None, :, 0, :] - starts[:, None, :]) / direction
        high = (boxes[None, :, 1, :] - starts[:, None, :]) / direction
    parallel = direction == 0.0  # inside the slab for every u, or for none
    inside = (boxes[None, :, 0, :] <= starts[:, None, :]) & (starts[:, None, :] <= boxes[None, :, 1, :])
    near = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(low, high))
    far = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(low, high))
    enter = np.maximum(near.max(axis=2), 0.0)
    leave = np.minimum(far.min(axis=2), 1.0)
    return (enter <= leave).any(axis=1)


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
        self._taxels_of = {world.link_indices[name]: np.flatnonzero(np.array(layout.links) == name) for name in links}

    def world_taxels(self) -> tuple[np.ndarray, np.ndarray]:
        """Taxel positions [m] and unit normals (N, 3) in the world frame, from PyBullet's link frames."""
        client, layout = self.world.client, self.layout
        states = client.getLinkStates(self.world.robot, self._pybullet_links, computeForwardKinematics=True)
        positions = np.empty((layout.count, 3))
        normals = np.empty((layout.count, 3))
        for link, state in zip(self._pybullet_links, states):
            rotation = np.array(client.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            rows = self._taxels_of[link]
            positions[rows] = layout.positions[rows] @ rotation.T + state[4]
            normals[rows] = layout.normals[rows] @ rotation.T
        return positions, normals

    def proximity(self, positions: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """Distance [m] (N,) along each normal to the table or an object; +inf if none within range.

        Only the rays whose segment meets a body's bounding box are cast (``rays_meeting_boxes``).
        """
        starts = positions + RAY_START * normals
        ends = positions + self.layout.proximity_range[:, None] * normals
        distance = np.full(self.layout.count, np.inf)
        cast = np.flatnonzero(rays_meeting_boxes(starts, ends, self.world.environment_boxes()))
        body, fraction = self.world.cast_rays(starts[cast], ends[cast])
        hit = body >= 0
        span = self.layout.proximity_range[cast] - RAY_START
        distance[cast[hit]] = RAY_START + fraction[hit] * span[hit]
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
