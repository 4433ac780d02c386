"""Spatial mapping of the skin: every taxel's position and normal in the world frame.

For taxel i on link J (layout: J_p_i [m], J_n_i), with W_T_J(q) = (R, t) the link's placement in
the world frame W from forward kinematics (Pinocchio) at joint positions q [rad]:

    W_p_i = W_T_J · J_p_i = R J_p_i + t        W_n_i = R J_n_i

W is the URDF root frame, i.e. the robot base at the world origin, as in the simulation. Taxels
are grouped by link once, so a call costs one forward kinematics pass, one placement update per
link and one matrix product per link.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.skin.layout import SkinLayout


class KinematicsError(ValueError):
    """A layout the robot model cannot place, or joint positions it cannot use."""


class TaxelKinematics:
    """World-frame taxel positions and normals of a layout on a robot model."""

    def __init__(self, layout: SkinLayout, robot: RobotModel) -> None:
        self._model = robot.model
        self._data = robot.model.createData()  # its own: never disturbs the caller's computations
        self._count = layout.count
        links = np.array(layout.links)
        self._groups: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []
        for link in dict.fromkeys(layout.links):
            if not self._model.existFrame(link):
                raise KinematicsError(f"taxel link {link!r} is not a frame of the robot model")
            rows = np.flatnonzero(links == link)
            self._groups.append((self._model.getFrameId(link), rows, layout.positions[rows], layout.normals[rows]))

    @property
    def count(self) -> int:
        """Number of taxels N."""
        return self._count

    def world_taxels(self, joint_positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions W_p [m] (N, 3) and unit normals W_n (N, 3) in the world frame at q [rad] (n,)."""
        q = np.asarray(joint_positions, dtype=float)
        if q.shape != (self._model.nq,) or not np.isfinite(q).all():
            raise KinematicsError(f"joint positions: expected {self._model.nq} finite values, got {q.tolist()}")
        pin.forwardKinematics(self._model, self._data, q)
        positions = np.empty((self._count, 3))
        normals = np.empty((self._count, 3))
        for frame, rows, local_positions, local_normals in self._groups:
            placement = pin.updateFramePlacement(self._model, self._data, frame)
            rotation = placement.rotation
            positions[rows] = local_positions @ rotation.T + placement.translation
            normals[rows] = local_normals @ rotation.T
        return positions, normals
