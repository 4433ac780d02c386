"""Spatial mapping of the skin (TaxelKinematics, Pinocchio): each taxel's world position and normal,
W_p = W_T_J · J_p, agrees with PyBullet's link frames on random configurations."""

from __future__ import annotations

import numpy as np
import pytest

from imp_ros.core.control.inverse_kinematics import home_joint_positions
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.scenario import parse_scenario
from imp_ros.core.skin.joint_state_history import JointStateHistory
from imp_ros.core.skin.layout import SkinLayout, default_layout_path, load_layout, parse_layout
from imp_ros.core.skin.taxel_kinematics import KinematicsError, TaxelKinematics
from imp_ros.sim.world import SimWorld

CONFIGURATIONS = 30
SEED = 20240612
POSITION_TOLERANCE = 1e-3  # m, asked for; the two models agree to ~1e-9


@pytest.fixture(scope="module")
def layout():
    return load_layout(default_layout_path())


@pytest.fixture(scope="module")
def kinematics(layout, robot):
    return TaxelKinematics(layout, robot)


@pytest.fixture(scope="module")
def world(config, robot):
    sim = SimWorld(parse_scenario({"targets": [[0.5, 0.0]]}, config.reach), config.tool,
                   home_joint_positions(robot, config, 0.0))
    yield sim
    sim.close()


@pytest.fixture(scope="module")
def configurations(robot):
    """Seeded random configurations [rad] within the joint limits."""
    rng = np.random.default_rng(SEED)
    return rng.uniform(robot.lower_limits, robot.upper_limits, size=(CONFIGURATIONS, robot.dof))


def pybullet_taxels(world: SimWorld, layout: SkinLayout, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions and normals from PyBullet's URDF link frames (getLinkState indices 4, 5: the link
    frame, not the centre of mass) applied to the layout's link-frame positions and normals."""
    world.reset_robot(q)
    client = world.client
    index = {client.getJointInfo(world.robot, j)[12].decode(): j for j in range(client.getNumJoints(world.robot))}
    positions, normals = np.empty((layout.count, 3)), np.empty((layout.count, 3))
    for i, link in enumerate(layout.links):
        state = client.getLinkState(world.robot, index[link], computeForwardKinematics=True)
        rotation = np.array(client.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        positions[i] = rotation @ layout.positions[i] + state[4]
        normals[i] = rotation @ layout.normals[i]
    return positions, normals


def test_world_taxels_match_pybullet_link_poses_within_1_mm(world, layout, kinematics, configurations):
    worst_position, worst_normal = 0.0, 0.0
    for q in configurations:
        ours_p, ours_n = kinematics.world_taxels(q)
        theirs_p, theirs_n = pybullet_taxels(world, layout, q)
        worst_position = max(worst_position, float(np.linalg.norm(ours_p - theirs_p, axis=1).max()))
        worst_normal = max(worst_normal, float(np.abs(ours_n - theirs_n).max()))
    assert worst_position < POSITION_TOLERANCE, f"worst taxel distance {worst_position:.3g} m"
    assert worst_position < 1e-6 and worst_normal < 1e-5, (worst_position, worst_normal)  # measured 1e-7, 3e-7


def test_comparison_would_notice_a_wrong_link(world, layout, kinematics, configurations):
    """Taxels mapped through the neighbouring link frame are centimetres off: the 1 mm check is not vacuous."""
    swapped = tuple("wrist_2_link" if link == "wrist_3_link" else link for link in layout.links)
    wrong = TaxelKinematics(SkinLayout(layout.ids, swapped, layout.positions, layout.normals,
                                       layout.proximity_range, layout.force_range), RobotModel(load_robot_config().tool))
    q = configurations[0]
    error = np.linalg.norm(wrong.world_taxels(q)[0] - pybullet_taxels(world, layout, q)[0], axis=1).max()
    assert error > 0.01


def test_world_normals_stay_unit_and_taxels_on_the_tool_follow_the_tool_tip(robot, layout, kinematics, configurations):
    tool = load_robot_config().tool
    tip_disc_centre = np.flatnonzero((np.array(layout.links) == "tool") & np.all(
        np.isclose(layout.positions, [0.0, 0.0, tool.length]), axis=1))
    assert tip_disc_centre.size == 1
    for q in configurations[:5]:
        positions, normals = kinematics.world_taxels(q)
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
        tip, rotation = robot.tool_pose(q)
        np.testing.assert_allclose(positions[tip_disc_centre[0]], tip, atol=1e-12)
        np.testing.assert_allclose(normals[tip_disc_centre[0]], rotation[:, 2], atol=1e-12)


def test_taxels_at_a_frame_stamp_use_the_interpolated_joint_states(kinematics, configurations):
    history = JointStateHistory(capacity=8, max_extrapolation=0.01)
    history.add(1.000, configurations[0])
    history.add(1.002, configurations[1])
    middle = kinematics.world_taxels(history.at(1.001))[0]
    expected = kinematics.world_taxels((configurations[0] + configurations[1]) / 2.0)[0]
    np.testing.assert_allclose(middle, expected, atol=1e-12)


def test_world_taxels_leave_the_robot_models_own_data_alone(robot, kinematics, configurations):
    robot.tool_pose(configurations[0])
    wrist = robot.data.oMi[robot.model.njoints - 1].homogeneous.copy()
    kinematics.world_taxels(configurations[1])
    np.testing.assert_array_equal(robot.data.oMi[robot.model.njoints - 1].homogeneous, wrist)


@pytest.mark.parametrize("q", [np.zeros(5), np.full(6, np.nan), np.zeros((2, 6))], ids=["short", "nan", "2-D"])
def test_unusable_joint_positions_are_refused(kinematics, q):
    with pytest.raises(KinematicsError, match="expected 6 finite values"):
        kinematics.world_taxels(q)


def test_layout_on_a_link_the_model_lacks_is_refused(robot):
    raw = {"taxels": [{"id": 1, "link": "gripper", "position": [0, 0, 0], "normal": [0, 0, 1],
                       "proximity_range": 0.1, "force_range": 20.0}]}
    layout = parse_layout(raw, known_links=frozenset({"gripper"}))
    with pytest.raises(KinematicsError, match="'gripper' is not a frame"):
        TaxelKinematics(layout, robot)
