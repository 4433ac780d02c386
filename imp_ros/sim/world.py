"""PyBullet world of the fake hardware: the UR5 with its probe, the table and the cylinders.

No rclpy here: the fake-hardware node and the in-process episodes both drive this class.
Object kinds (scenario ``kind``):
    fixed    static body (mass 0), never moves;
    movable  free rigid cylinder on the table (mass, friction from the scenario);
    elastic  free cylinder held to its start position by a planar spring-damper
             F = −K (p − p₀) − D ṗ   [K in N/m, D in N·s/m], standing in for foam or a balloon.
"""

from __future__ import annotations

import functools
import tempfile
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pybullet

from imp_ros.core.robot_description import JOINT_NAMES, TOOL_TIP_FRAME, ToolSpec, write_robot_urdf
from imp_ros.core.scenario import ObjectSpec, Scenario

TABLE_THICKNESS = 0.04  # m
ARM_COLLISION_GROUP = 0b10  # the arm's links (Bullet's default puts static bodies in 0b10 too: all set here)
ENVIRONMENT_COLLISION_GROUP = 0b01  # the table and the objects
ENVIRONMENT_RAY_MASK = ENVIRONMENT_COLLISION_GROUP  # rays that see the table and objects, not the arm


@dataclass(frozen=True)
class ObjectStates:
    """True object poses (world frame) and the peak robot contact force on each."""

    names: tuple[str, ...]
    kinds: tuple[str, ...]
    positions: np.ndarray  # (k, 3) m
    yaws: np.ndarray  # (k,) rad
    radii: np.ndarray  # (k,) m
    contact_force: np.ndarray  # (k,) N, largest normal force since the previous read


# The e-skin is a compliant layer over the arm: a robot–object contact is a spring of this stiffness
# [N/m] (0.2 mm at the 7 N of a probe) and damper [N·s/m] (a light damping for the ~3 kg the tool's
# motion carries), not PyBullet's rigid contact, which stops the arm within one 1 ms step: a touch
# at 1 mm/s then read a 3 N spike (m Δv / Δt), whatever the planner did. The damper's c v is part of
# a touch's force (1000 N·s/m made a 1.4 mm/s touch read 1.8 N). The skin is in series with what it
# presses: an object of stiffness K reads as K k_s / (K + k_s) (2000 N/m as ~1,900; 1e4 read 1,700).
SKIN_CONTACT_STIFFNESS = 3.0e4
SKIN_CONTACT_DAMPING = 100.0


class BoundClient:
    """PyBullet's functions bound to one physics server: ``client.stepSimulation()``.

    As ``pybullet_utils.bullet_client.BulletClient``, which binds ``physicsClientId`` anew on every
    attribute lookup (~5 µs here, ten lookups a physics step); this binds each function once.
    """

    def __init__(self, connection_mode: int) -> None:
        self.client_id = pybullet.connect(connection_mode)

    def __getattr__(self, name: str) -> Any:
        attribute = getattr(pybullet, name)
        if isinstance(attribute, types.BuiltinFunctionType):
            attribute = functools.partial(attribute, physicsClientId=self.client_id)
        setattr(self, name, attribute)
        return attribute

    def __del__(self) -> None:
        """Disconnect a server still connected (as BulletClient does): a world not closed frees it."""
        client_id = self.__dict__.get("client_id")
        if client_id is not None and pybullet.isConnected(physicsClientId=client_id):
            pybullet.disconnect(physicsClientId=client_id)


class SimWorld:
    """One PyBullet world stepping at ``time_step`` [s]."""

    def __init__(
        self,
        scenario: Scenario,
        tool: ToolSpec,
        initial_joint_positions: np.ndarray,
        time_step: float = 0.001,
        gui: bool = False,
    ) -> None:
        self.client = BoundClient(pybullet.GUI if gui else pybullet.DIRECT)
        self.time_step = time_step
        self.time = 0.0
        client = self.client
        client.setGravity(0.0, 0.0, -9.81)
        client.setTimeStep(time_step)
        self._urdf_dir = tempfile.TemporaryDirectory(prefix="imp_ros_urdf_")
        urdf = write_robot_urdf(tool, Path(self._urdf_dir.name))
        self.robot = client.loadURDF(
            str(urdf), useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE
        )
        self.joint_indices, self.tool_link = self._index_joints()
        self._effort_limits = np.array(
            [client.getJointInfo(self.robot, j)[10] for j in self.joint_indices], dtype=float
        )
        for link in range(-1, client.getNumJoints(self.robot)):
            client.changeDynamics(self.robot, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                                  contactStiffness=SKIN_CONTACT_STIFFNESS, contactDamping=SKIN_CONTACT_DAMPING)
            client.setCollisionFilterGroupMask(self.robot, link, ARM_COLLISION_GROUP, -1)  # still collides with all
        self.reset_robot(np.asarray(initial_joint_positions, dtype=float))
        self.table = self._add_table(scenario)
        # The base is bolted where the table begins (it overlaps the table's edge by a few cm): no contact
        # between them, which would cost the solver 7 resting contacts every step for nothing.
        for link in (-1, self.link_indices["base_link"]):
            client.setCollisionFilterPair(self.robot, self.table, link, -1, enableCollision=0)
        self.specs = scenario.objects
        self.bodies = [self._add_object(obj, scenario.table.height) for obj in scenario.objects]
        self._anchors = [(o.x, o.y) for o in scenario.objects]
        self._elastic = [i for i, o in enumerate(scenario.objects) if o.kind == "elastic"]
        self._peak_force = [0.0] * len(self.bodies)
        self._body_slot = {body: i for i, body in enumerate(self.bodies)}
        self._mode = "torque"
        self._command = np.zeros(len(self.joint_indices))
        self._command_list = self._command.tolist()  # as PyBullet takes them, made once per command
        self._effort_list = self._effort_limits.tolist()

    # --- construction -------------------------------------------------------------------------
    def _index_joints(self) -> tuple[list[int], int]:
        by_name: dict[str, int] = {}
        self.link_indices: dict[str, int] = {}  # URDF link name → PyBullet link index (its parent joint's)
        for j in range(self.client.getNumJoints(self.robot)):
            info = self.client.getJointInfo(self.robot, j)
            by_name[info[1].decode()] = j
            self.link_indices[info[12].decode()] = j
        return [by_name[name] for name in JOINT_NAMES], self.link_indices[TOOL_TIP_FRAME]

    def _add_table(self, scenario: Scenario) -> int:
        table = scenario.table
        half = [table.size[0] / 2.0, table.size[1] / 2.0, TABLE_THICKNESS / 2.0]
        shape = self.client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
        visual = self.client.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[0.7, 0.6, 0.5, 1])
        position = [table.center[0], table.center[1], table.height - TABLE_THICKNESS / 2.0]
        table_body = self.client.createMultiBody(0.0, shape, visual, position)
        self.client.setCollisionFilterGroupMask(table_body, -1, ENVIRONMENT_COLLISION_GROUP, -1)
        return table_body

    def _add_object(self, obj: ObjectSpec, table_height: float) -> int:
        client = self.client
        shape = client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=obj.radius, height=obj.height)
        color = {"fixed": [0.3, 0.3, 0.3, 1], "movable": [0.2, 0.5, 0.9, 1], "elastic": [0.9, 0.5, 0.2, 1]}[obj.kind]
        visual = client.createVisualShape(pybullet.GEOM_CYLINDER, radius=obj.radius, length=obj.height, rgbaColor=color)
        mass = 0.0 if obj.kind == "fixed" else obj.mass
        body = client.createMultiBody(mass, shape, visual, [obj.x, obj.y, table_height + obj.height / 2.0])
        client.changeDynamics(body, -1, lateralFriction=obj.friction)
        client.setCollisionFilterGroupMask(body, -1, ENVIRONMENT_COLLISION_GROUP, -1)
        return body

    # --- robot I/O ----------------------------------------------------------------------------
    @property
    def dof(self) -> int:
        """Number of arm joints."""
        return len(self.joint_indices)

    @property
    def effort_limits(self) -> np.ndarray:
        """URDF joint effort limits [N·m]."""
        return self._effort_limits

    def reset_robot(self, joint_positions: np.ndarray, joint_velocities: np.ndarray | None = None) -> None:
        """Teleport the arm to a configuration [rad] (and velocities [rad/s])."""
        velocities = np.zeros(self.dof) if joint_velocities is None else joint_velocities
        for j, q, v in zip(self.joint_indices, joint_positions, velocities):
            self.client.resetJointState(self.robot, j, float(q), float(v))
        self._release_motors()

    def _release_motors(self) -> None:
        """Disable PyBullet's default velocity motors so that torques act alone."""
        self.client.setJointMotorControlArray(
            self.robot, self.joint_indices, pybullet.VELOCITY_CONTROL, forces=[0.0] * self.dof
        )

    def command_torques(self, torques: np.ndarray) -> None:
        """Joint effort command [N·m], held until the next command."""
        if self._mode != "torque":
            self._release_motors()
            self._mode = "torque"
        self._command = np.clip(torques, -self._effort_limits, self._effort_limits)
        self._command_list = self._command.tolist()

    def command_velocities(self, velocities: np.ndarray) -> None:
        """Joint velocity command [rad/s], tracked by stiff motors within the effort limits."""
        self._mode = "velocity"
        self._command = np.asarray(velocities, dtype=float)
        self._command_list = self._command.tolist()

    def engage_brakes(self) -> None:
        """Hold the joints where they are (the robot's own protective stop)."""
        self.command_velocities(np.zeros(self.dof))

    def step(self, count: int = 1) -> None:
        """Advance the physics by ``count`` steps, applying the held command and the object springs."""
        client = self.client
        for _ in range(count):
            if self._mode == "torque":
                client.setJointMotorControlArray(self.robot, self.joint_indices, pybullet.TORQUE_CONTROL,
                                                 forces=self._command_list)
            else:
                client.setJointMotorControlArray(self.robot, self.joint_indices, pybullet.VELOCITY_CONTROL,
                                                 targetVelocities=self._command_list, forces=self._effort_list)
            self._apply_springs()
            client.stepSimulation()
            self._record_contacts()
            self.time += self.time_step

    def _apply_springs(self) -> None:
        client = self.client
        for i in self._elastic:
            spec, body, anchor = self.specs[i], self.bodies[i], self._anchors[i]
            position, _ = client.getBasePositionAndOrientation(body)
            velocity, _ = client.getBaseVelocity(body)
            force = [-spec.stiffness * (position[a] - anchor[a]) - spec.damping * velocity[a] for a in (0, 1)]
            client.applyExternalForce(body, -1, [force[0], force[1], 0.0], position, pybullet.WORLD_FRAME)

    def _record_contacts(self) -> None:
        if not self.bodies:
            return
        peak, slots = self._peak_force, self._body_slot
        totals = [0.0] * len(self.bodies)
        for contact in self.client.getContactPoints(bodyA=self.robot):
            slot = slots.get(contact[2])
            if slot is not None:
                totals[slot] += contact[9]
        for slot, total in enumerate(totals):
            if total > peak[slot]:
                peak[slot] = total

    def joint_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions [rad], velocities [rad/s] and efforts [N·m] (commanded, or motor torque in velocity mode)."""
        states = self.client.getJointStates(self.robot, self.joint_indices)
        positions = np.array([s[0] for s in states])
        velocities = np.array([s[1] for s in states])
        if self._mode == "torque":
            efforts = self._command.copy()
        else:
            efforts = np.array([s[3] for s in states])
        return positions, velocities, efforts

    def tool_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Tool tip position [m] and rotation matrix, from PyBullet's own kinematics."""
        state = self.client.getLinkState(self.robot, self.tool_link, computeForwardKinematics=True)
        rotation = np.array(self.client.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.array(state[4]), rotation

    def object_positions(self) -> np.ndarray:
        """True object positions (k, 3) [m], world frame."""
        get = self.client.getBasePositionAndOrientation
        return np.array([get(body)[0] for body in self.bodies], dtype=float).reshape(-1, 3)

    def take_peak_forces(self) -> np.ndarray:
        """The largest robot contact normal force [N] (k,) on each object since the previous take."""
        peak, self._peak_force = self._peak_force, [0.0] * len(self.bodies)
        return np.array(peak, dtype=float)

    def object_states(self) -> ObjectStates:
        """True object poses and the peak contact force on each since the previous take."""
        poses = [self.client.getBasePositionAndOrientation(body) for body in self.bodies]
        return ObjectStates(
            names=tuple(o.name for o in self.specs),
            kinds=tuple(o.kind for o in self.specs),
            positions=np.array([p for p, _ in poses], dtype=float).reshape(-1, 3),
            yaws=np.array([self.client.getEulerFromQuaternion(o)[2] for _, o in poses], dtype=float),
            radii=np.array([o.radius for o in self.specs]),
            contact_force=self.take_peak_forces(),
        )

    # --- sensing ------------------------------------------------------------------------------
    def environment_boxes(self) -> np.ndarray:
        """Axis-aligned bounding boxes (k, 2, 3) [m] of the table and the objects: rows min, max corner."""
        return np.array([self.client.getAABB(body) for body in (self.table, *self.bodies)], dtype=float)

    def cast_rays(self, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First hit of each ray (k, 3) → (k, 3) [m] on the table or an object (the arm is transparent).

        One batched PyBullet ray test. Returns the hit body ids (k,) (−1: no hit) and the hit
        fractions (k,) of the way from start to end (1.0: no hit).
        """
        if len(starts) == 0:
            return np.empty(0, dtype=int), np.empty(0)
        hits = self.client.rayTestBatch(np.asarray(starts).tolist(), np.asarray(ends).tolist(),
                                        collisionFilterMask=ENVIRONMENT_RAY_MASK)
        return (np.fromiter((h[0] for h in hits), int, len(hits)),
                np.fromiter((h[2] for h in hits), float, len(hits)))

    def arm_contacts(self) -> list[tuple[int, np.ndarray, np.ndarray, float]]:
        """Contact points of the arm with the table or an object: (PyBullet link index, point on the arm [m],
        unit normal pointing from the arm into the other body, normal force [N] > 0)."""
        return [(c[3], np.array(c[5]), -np.array(c[7]), c[9]) for c in self.client.getContactPoints(bodyA=self.robot)
                if c[2] != self.robot and c[9] > 0.0]

    # --- model queries for validation ---------------------------------------------------------
    def mass_matrix(self, joint_positions: np.ndarray) -> np.ndarray:
        """PyBullet's M(q) [kg·m²]."""
        return np.array(self.client.calculateMassMatrix(self.robot, list(map(float, joint_positions))))

    def gravity_torques(self, joint_positions: np.ndarray) -> np.ndarray:
        """PyBullet's G(q) [N·m] by inverse dynamics at rest."""
        zeros = [0.0] * self.dof
        return np.array(
            self.client.calculateInverseDynamics(self.robot, list(map(float, joint_positions)), zeros, zeros)
        )

    def close(self) -> None:
        """Disconnect from PyBullet and remove the generated URDF."""
        self.client.disconnect()
        self._urdf_dir.cleanup()
