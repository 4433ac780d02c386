"""Pinocchio (the controller's RobotModel) and PyBullet (the fake hardware's SimWorld) describe the
same UR5 with the probe tool: same inertia, gravity, Coriolis and tool-tip kinematics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from imp_ros.core.control.inverse_kinematics import home_joint_positions
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_description import ToolSpec
from imp_ros.core.scenario import parse_scenario
from imp_ros.sim.world import SimWorld

CONFIGURATIONS = 25
SEED = 20240611
RELATIVE_TOLERANCE = 0.01  # 1 % of the norm
POSITION_TOLERANCE = 1e-6  # m


@pytest.fixture(scope="module")
def world(config, robot):
    scenario = parse_scenario({"targets": [[0.7, 0.0]]}, config.reach)
    sim = SimWorld(scenario, config.tool, home_joint_positions(robot, config, 0.0))
    yield sim
    sim.close()


@pytest.fixture(scope="module")
def configurations(robot):
    """Seeded random configurations [rad] within the joint limits (wrapped to one turn)."""
    rng = np.random.default_rng(SEED)
    low = np.maximum(robot.lower_limits, -np.pi)
    high = np.minimum(robot.upper_limits, np.pi)
    return rng.uniform(low, high, size=(CONFIGURATIONS, robot.dof))


def relative_error(a: np.ndarray, b: np.ndarray) -> float:
    """|a − b| / |b| (Frobenius norm for matrices, Euclidean for vectors)."""
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_mass_matrices_agree_within_one_percent(robot, world, configurations):
    errors = [relative_error(robot.mass_matrix(q), world.mass_matrix(q)) for q in configurations]
    assert max(errors) < RELATIVE_TOLERANCE, f"worst relative Frobenius error {max(errors):.3g}"


def test_gravity_torques_agree_within_one_percent(robot, world, configurations):
    errors = [relative_error(robot.gravity_torques(q), world.gravity_torques(q)) for q in configurations]
    assert max(errors) < RELATIVE_TOLERANCE, f"worst relative error {max(errors):.3g}"


def test_coriolis_and_gravity_torques_agree_within_one_percent(robot, world, configurations):
    """C(q, q̇)q̇ + G(q) of RobotModel.state against PyBullet's inverse dynamics at zero acceleration."""
    rng = np.random.default_rng(SEED + 1)
    errors = []
    for q in configurations:
        v = rng.uniform(-1.0, 1.0, robot.dof)
        ours = robot.state(q, v).nonlinear_effects
        theirs = np.array(world.client.calculateInverseDynamics(world.robot, q.tolist(), v.tolist(), [0.0] * robot.dof))
        errors.append(relative_error(ours, theirs))
    assert max(errors) < RELATIVE_TOLERANCE, f"worst relative error {max(errors):.3g}"


def test_tool_tip_poses_agree(robot, world, configurations):
    position_errors, rotation_errors = [], []
    for q in configurations:
        world.reset_robot(q)
        theirs_p, theirs_r = world.tool_pose()
        ours_p, ours_r = robot.tool_pose(q)
        position_errors.append(np.linalg.norm(ours_p - theirs_p))
        rotation_errors.append(np.abs(ours_r - theirs_r).max())
    assert max(position_errors) < POSITION_TOLERANCE, f"worst tool-tip distance {max(position_errors):.3g} m"
    assert max(rotation_errors) < 1e-6


def test_state_and_tool_pose_give_the_same_tool_tip(robot, configurations):
    for q in configurations:
        state = robot.state(q, np.zeros(robot.dof))
        position, rotation = robot.tool_pose(q)
        np.testing.assert_allclose(state.tool_position, position, atol=1e-12)
        np.testing.assert_allclose(state.tool_rotation, rotation, atol=1e-12)


def test_tool_tip_is_tool_length_beyond_the_flange(config, robot, configurations):
    """The probe is appended along tool0's z axis: tip = flange + length · z_flange."""
    flange = robot.model.getFrameId("tool0")
    for q in configurations[:5]:
        tip, rotation = robot.tool_pose(q)
        pin.framesForwardKinematics(robot.model, robot.data, q)
        flange_pose = robot.data.oMf[flange]
        expected = flange_pose.translation + config.tool.length * flange_pose.rotation[:, 2]
        np.testing.assert_allclose(tip, expected, atol=1e-9)


def test_gravity_check_would_notice_a_different_tool_mass(config, world, configurations):
    """The 1 % bound is tight enough to see the probe: a model with a 0.5 kg heavier tool fails it."""
    heavier = RobotModel(ToolSpec(length=config.tool.length, radius=config.tool.radius, mass=config.tool.mass + 0.5))
    errors = [relative_error(heavier.gravity_torques(q), world.gravity_torques(q)) for q in configurations]
    assert max(errors) > RELATIVE_TOLERANCE
