"""The PyBullet world's client and its per-step bookkeeping: functions bound once to their own server,
a server left connected freed with its client, the peak contact forces taken and reset, the positions
read alone as in the objects' states."""

from __future__ import annotations

import gc

import numpy as np
import pybullet

from imp_ros import paths
from imp_ros.core.control.inverse_kinematics import home_joint_positions
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.scenario import load_scenario
from imp_ros.sim.world import BoundClient, SimWorld


def test_a_bound_client_binds_each_function_once_to_its_own_server_and_frees_it_when_dropped():
    first, second = BoundClient(pybullet.DIRECT), BoundClient(pybullet.DIRECT)
    assert first.client_id != second.client_id
    assert first.stepSimulation is first.stepSimulation  # bound once, then an attribute
    assert first.GEOM_BOX == pybullet.GEOM_BOX and first.error is pybullet.error  # constants, classes as they are
    first.createMultiBody(1.0, first.createCollisionShape(pybullet.GEOM_SPHERE, radius=0.1))
    assert (first.getNumBodies(), second.getNumBodies()) == (1, 0)
    ids = first.client_id, second.client_id
    second.disconnect()
    del first, second
    gc.collect()
    assert not any(pybullet.isConnected(physicsClientId=i) for i in ids)


def test_peak_forces_are_taken_once_and_positions_read_as_the_objects_states_give_them():
    robot = load_robot_config()
    scenario = load_scenario(paths.scenario_path("fixed_on_line"), robot.reach)
    world = SimWorld(scenario, robot.tool, home_joint_positions(RobotModel(robot.tool), robot, scenario.table.height))
    try:
        world.engage_brakes()
        world.step(20)
        np.testing.assert_array_equal(world.object_positions(), world.object_states().positions)
        world._peak_force[0] = 2.5  # as _record_contacts leaves it after a touch of 2.5 N
        np.testing.assert_array_equal(world.take_peak_forces(), [2.5])
        world.step(5)  # nothing touched meanwhile
        np.testing.assert_array_equal(world.take_peak_forces(), [0.0])
    finally:
        world.close()
