"""imp_msgs/TaxelArray ↔ TaxelReading (imp_ros.core.skin.taxel_stream), without per-element Python loops."""

from __future__ import annotations

import array

import numpy as np
from imp_msgs.msg import TaxelArray

from imp_ros.core.skin.taxel_stream import TaxelReading, joint_index
from imp_ros.nodes.conversions import to_seconds, to_time_msg


def _floats(values: np.ndarray) -> array.array:
    """float32[] field without a per-element check (flat, C order)."""
    return array.array("f", np.ascontiguousarray(values, dtype=np.float32).tobytes())


def to_msg(reading: TaxelReading, joint_names: tuple[str, ...]) -> TaxelArray:
    """A TaxelArray of ``reading`` (positions and normals flattened x, y, z per taxel), frame ``world``,
    with its joint state under ``joint_names`` (the robot's order)."""
    msg = TaxelArray(sequence=reading.sequence, stale=reading.stale)
    msg.header.stamp, msg.header.frame_id = to_time_msg(reading.stamp), "world"
    msg.ids = array.array("I", reading.ids.astype(np.uint32).tobytes())
    msg.positions, msg.normals = _floats(reading.positions), _floats(reading.normals)
    msg.proximity, msg.force = _floats(reading.proximity), _floats(reading.force)
    msg.status = array.array("B", reading.status.astype(np.uint8).tobytes())
    if reading.joint_positions is not None:
        msg.joint_names = list(joint_names)
        msg.joint_positions = array.array("d", reading.joint_positions.astype(float).tobytes())
        if reading.joint_velocities is not None:
            msg.joint_velocities = array.array("d", reading.joint_velocities.astype(float).tobytes())
    return msg


def from_msg(msg: TaxelArray, joint_names: tuple[str, ...]) -> TaxelReading | None:
    """The TaxelReading of ``msg`` with its joint state in the order of ``joint_names`` (None when it has
    none, or not these joints), or None when its arrays disagree in length (a malformed message)."""
    n, joints = len(msg.ids), len(msg.joint_names)
    arrays = (msg.positions, msg.normals, msg.proximity, msg.force, msg.status)
    if [len(a) for a in arrays] != [3 * n, 3 * n, n, n, n] or len(msg.joint_positions) != joints \
            or len(msg.joint_velocities) not in (0, joints):
        return None
    index = joint_index(msg.joint_names, joint_names) if joints else None
    q = None if index is None else np.asarray(msg.joint_positions, dtype=float)[index]
    v = None if index is None or not len(msg.joint_velocities) else np.asarray(msg.joint_velocities, dtype=float)[index]
    return TaxelReading(
        stamp=to_seconds(msg.header.stamp), sequence=int(msg.sequence), ids=np.asarray(msg.ids, dtype=np.uint32),
        positions=np.asarray(msg.positions, dtype=float).reshape(n, 3),
        normals=np.asarray(msg.normals, dtype=float).reshape(n, 3),
        proximity=np.asarray(msg.proximity, dtype=float), force=np.asarray(msg.force, dtype=float),
        status=np.frombuffer(bytes(msg.status), dtype=np.uint8).copy(), stale=bool(msg.stale),
        joint_positions=q, joint_velocities=v)
