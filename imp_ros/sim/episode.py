"""One scenario run in-process (no ROS): fake hardware, controller and planner stepped in lock-step.

The same timing as the node graph in lock-step mode: physics at ``physics_step``, the controller
every ``control_period`` from the state at that instant, the planner every ``planner.period`` from
the same state, its command used from that cycle on. Headless and deterministic: campaigns and
tests run on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from imp_ros.core.control.controller import ControllerParams, JointCommand, LowLevelController
from imp_ros.core.control.inverse_kinematics import home_joint_positions, tool_tilt
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.planning.planner import PlannerOutput, PlannerParams, ReactivePlanner
from imp_ros.core.robot_config import RobotConfig
from imp_ros.core.scenario import Scenario
from imp_ros.sim.world import SimWorld


@dataclass(frozen=True)
class EpisodeTrace:
    """Per control cycle: time [s], tool position [m] (N, 3), tool tilt [rad], holding flag; per target: reach time [s] (NaN if not)."""

    times: np.ndarray
    tool_positions: np.ndarray
    tilts: np.ndarray
    holding: np.ndarray
    reached_times: tuple[float, ...]

    @property
    def all_reached(self) -> bool:
        """Whether every target was reached."""
        return bool(np.all(np.isfinite(self.reached_times)))


def send_plan(controller: LowLevelController, plan: PlannerOutput, time: float) -> None:
    """Hand the planner's output to the controller: F* in impedance mode, Δv in admittance mode."""
    if controller.params.mode == "impedance":
        controller.set_planar_force(plan.force, time)
    else:
        controller.set_delta_v(plan.delta_v, time)


def apply_command(world: SimWorld, command: JointCommand) -> None:
    """Send the controller's joint command to the simulated arm (efforts or velocities)."""
    if command.effort is not None:
        world.command_torques(command.effort)
    else:
        world.command_velocities(command.velocity)


def run_episode(
    scenario: Scenario,
    robot_config: RobotConfig,
    controller_params: ControllerParams,
    planner_params: PlannerParams,
    control_period: float = 0.002,
    physics_step: float = 0.001,
    time_limit: float | None = None,
) -> EpisodeTrace:
    """Run ``scenario`` until every target is reached or ``time_limit`` [s] (default: the scenario's)."""
    robot = RobotModel(robot_config.tool)
    home = home_joint_positions(robot, robot_config, scenario.table.height)
    world = SimWorld(scenario, robot_config.tool, home, time_step=physics_step)
    controller = LowLevelController(robot, controller_params, posture=home)
    planner = ReactivePlanner(planner_params, np.array(scenario.targets), scenario.target_tolerance)
    steps_per_control = max(1, round(control_period / physics_step))
    controls_per_plan = max(1, round(planner_params.period / control_period))
    limit = scenario.time_limit if time_limit is None else time_limit
    times, positions, tilts, holding = [], [], [], []

    def record(time: float, state, held: bool) -> None:
        times.append(time)
        positions.append(state.tool_position)
        tilts.append(tool_tilt(state.tool_rotation))
        holding.append(held)

    cycle = 0
    try:
        while world.time < limit:
            time = cycle * control_period
            q, v, _ = world.joint_state()
            if cycle % controls_per_plan == 0:
                position, velocity = robot.tool_motion(q, v)
                plan = planner.tick(position[:2], velocity[:2], time)
                if plan.done:
                    record(time, robot.state(q, v), controller.holding)
                    break
                send_plan(controller, plan, time)
            command = controller.compute(q, v, time)
            apply_command(world, command)
            world.step(steps_per_control)
            record(time, command.state, command.holding)
            cycle += 1
    finally:
        world.close()
    return EpisodeTrace(
        times=np.array(times),
        tool_positions=np.array(positions).reshape(-1, 3),
        tilts=np.array(tilts),
        holding=np.array(holding, dtype=bool),
        reached_times=tuple(planner.reached_times),
    )
