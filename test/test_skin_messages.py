"""imp_msgs/TaxelArray ↔ TaxelReading (imp_ros/nodes/skin_messages.py): values, joint state, malformed messages."""

from __future__ import annotations

import numpy as np
import pytest

from imp_ros.core.robot_description import JOINT_NAMES
from imp_ros.core.skin.taxel_stream import TaxelReading
from imp_ros.nodes.skin_messages import from_msg, to_msg


def reading(joints: bool = True, velocities: bool = True) -> TaxelReading:
    rng = np.random.default_rng(0)
    n = 4
    return TaxelReading(stamp=12.5, sequence=7, ids=np.arange(n, dtype=np.uint32), positions=rng.normal(size=(n, 3)),
                        normals=rng.normal(size=(n, 3)), proximity=np.array([0.01, np.inf, np.nan, 0.05]),
                        force=np.array([0.0, 1.5, np.nan, 0.2]), status=np.array([1, 5, 0, 3], dtype=np.uint8),
                        joint_positions=rng.normal(size=6) if joints else None,
                        joint_velocities=rng.normal(size=6) if joints and velocities else None)


@pytest.mark.parametrize("joints, velocities", [(True, True), (True, False), (False, False)])
def test_a_reading_survives_the_round_trip_as_float32_with_its_joint_state(joints, velocities):
    original = reading(joints, velocities)
    back = from_msg(to_msg(original, JOINT_NAMES), JOINT_NAMES)
    np.testing.assert_allclose(back.positions, original.positions, rtol=1e-6)
    np.testing.assert_array_equal(back.proximity, original.proximity.astype(np.float32))
    np.testing.assert_array_equal(back.status, original.status)
    assert (back.stamp, back.sequence) == (12.5, 7)
    for name in ("joint_positions", "joint_velocities"):
        sent = getattr(original, name)
        assert (getattr(back, name) is None) == (sent is None)
        if sent is not None:
            np.testing.assert_array_equal(getattr(back, name), sent)  # float64: exact


def test_the_joint_state_is_reordered_by_name_and_none_when_a_joint_is_missing():
    original = reading()
    msg = to_msg(original, JOINT_NAMES)
    order = [2, 0, 1, 5, 3, 4]
    msg.joint_names = [JOINT_NAMES[i] for i in order]
    msg.joint_positions = [float(original.joint_positions[i]) for i in order]
    msg.joint_velocities = [float(original.joint_velocities[i]) for i in order]
    np.testing.assert_array_equal(from_msg(msg, JOINT_NAMES).joint_positions, original.joint_positions)
    msg.joint_names = ["elbow"] + msg.joint_names[1:]
    assert from_msg(msg, JOINT_NAMES).joint_positions is None


def test_arrays_that_disagree_in_length_make_no_reading():
    msg = to_msg(reading(), JOINT_NAMES)
    msg.force = msg.force[:-1]
    assert from_msg(msg, JOINT_NAMES) is None
    msg = to_msg(reading(), JOINT_NAMES)
    msg.joint_velocities = msg.joint_velocities[:3]
    assert from_msg(msg, JOINT_NAMES) is None
