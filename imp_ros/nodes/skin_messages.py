"""imp_msgs/TaxelArray ↔ TaxelReading (imp_ros.core.skin.taxel_stream), without per-element Python loops."""

from __future__ import annotations

import array

import numpy as np
from imp_msgs.msg import TaxelArray

from imp_ros.core.skin.taxel_stream import TaxelReading
from imp_ros.nodes.conversions import to_seconds, to_time_msg


def _floats(values: np.ndarray) -> array.array:
    """float32[] field without a per-element check (flat, C order)."""
    return array.array("f", np.ascontiguousarray(values, dtype=np.float32).tobytes())


def to_msg(reading: TaxelReading) -> TaxelArray:
    """A TaxelArray of ``reading`` (positions and normals flattened x, y, z per taxel), frame ``world``."""
    msg = TaxelArray(sequence=reading.sequence, stale=reading.stale)
    msg.header.stamp, msg.header.frame_id = to_time_msg(reading.stamp), "world"
    msg.ids = array.array("I", reading.ids.astype(np.uint32).tobytes())
    msg.positions, msg.normals = _floats(reading.positions), _floats(reading.normals)
    msg.proximity, msg.force = _floats(reading.proximity), _floats(reading.force)
    msg.status = array.array("B", reading.status.astype(np.uint8).tobytes())
    return msg


def from_msg(msg: TaxelArray) -> TaxelReading | None:
    """The TaxelReading of ``msg``, or None when its arrays disagree in length (a malformed message)."""
    n = len(msg.ids)
    arrays = (msg.positions, msg.normals, msg.proximity, msg.force, msg.status)
    if [len(a) for a in arrays] != [3 * n, 3 * n, n, n, n]:
        return None
    return TaxelReading(
        stamp=to_seconds(msg.header.stamp), sequence=int(msg.sequence), ids=np.asarray(msg.ids, dtype=np.uint32),
        positions=np.asarray(msg.positions, dtype=float).reshape(n, 3),
        normals=np.asarray(msg.normals, dtype=float).reshape(n, 3),
        proximity=np.asarray(msg.proximity, dtype=float), force=np.asarray(msg.force, dtype=float),
        status=np.frombuffer(bytes(msg.status), dtype=np.uint8).copy(), stale=bool(msg.stale))
