"""Both control modes, in process (no ROS): the planner's free-space command brings the tool to the
target at the working height, pointing down, cruising at k_g r_p / k_d (imp_ros.sim.episode)."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from imp_ros import paths
from imp_ros.core.control.admittance import AdmittanceGains, admittance_velocities
from imp_ros.core.control.controller import CONTROL_MODES, ControllerParams
from imp_ros.core.control.impedance import ImpedanceGains, impedance_torques
from imp_ros.core.control.inverse_kinematics import home_joint_positions, solve_tool_down
from imp_ros.core.control.tool_task import task_jacobian
from imp_ros.core.planning.fields import cruise_speed
from imp_ros.core.planning.planner import PlannerParams
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.scenario import load_scenario, parse_scenario
from imp_ros.sim.episode import EpisodeTrace, run_episode

pytestmark = pytest.mark.background  # in-process computation only: beside any test, at idle priority

CONFIG = load_robot_config()
PLANNER = PlannerParams()
STRAIGHT = (0.70, 0.0)  # m, 0.30 m ahead of home (0.40, 0)
DIAGONAL = (0.55, 0.26)  # m, 0.30 m from home, at 60° to x
TARGETS = {"straight": STRAIGHT, "diagonal": DIAGONAL}
MAX_FINAL_ERROR = 0.005  # m
MAX_HEIGHT_ERROR = 0.005  # m
MAX_TILT = math.radians(2.0)


@functools.lru_cache(maxsize=None)
def episode(mode: str, target: tuple[float, float], tolerance: float = 0.005, time_limit: float = 40.0) -> EpisodeTrace:
    """One in-process run to ``target`` [m] (cached: several tests read the same trace)."""
    scenario = parse_scenario(
        {"targets": [list(target)], "time_limit": time_limit, "target_tolerance": tolerance}, CONFIG.reach
    )
    return run_episode(scenario, CONFIG, ControllerParams(mode=mode), PLANNER)


def planar_speeds(trace: EpisodeTrace) -> np.ndarray:
    """Tool speed [m/s] in the plane between consecutive control cycles."""
    steps = np.linalg.norm(np.diff(trace.tool_positions[:, :2], axis=0), axis=1)
    return steps / np.diff(trace.times)


@pytest.mark.parametrize("target_name", sorted(TARGETS))
@pytest.mark.parametrize("mode", CONTROL_MODES)
def test_mode_brings_tool_to_target_level_and_pointing_down(mode: str, target_name: str):
    target = np.array(TARGETS[target_name])
    trace = episode(mode, TARGETS[target_name])
    start = trace.tool_positions[0, :2]
    assert np.linalg.norm(start - CONFIG.home_xy) < 1e-4, "the run must start at home"
    assert trace.all_reached, f"{mode}: target {target.tolist()} not reached in 40 s"
    # The trace ends one control cycle before the planner tick that saw the target reached (see
    # test_trace_ends_with_the_state_that_reached_the_target): allow the travel of one planner period.
    final_error = np.linalg.norm(trace.tool_positions[-1, :2] - target)
    final_speed = planar_speeds(trace)[-1]
    assert final_error < MAX_FINAL_ERROR + final_speed * PLANNER.period, f"final error {final_error * 1e3:.3f} mm"
    height_error = np.abs(trace.tool_positions[:, 2] - CONFIG.tool_height).max()
    assert height_error < MAX_HEIGHT_ERROR, f"height error up to {height_error * 1e3:.2f} mm"
    assert trace.tilts.max() < MAX_TILT, f"tilt up to {math.degrees(trace.tilts.max()):.2f} deg"
    assert not trace.holding.any(), "the watchdog must not fire while the planner commands every tick"


@pytest.mark.parametrize("target_name", sorted(TARGETS))
@pytest.mark.parametrize("mode", CONTROL_MODES)
def test_tool_moves_toward_the_target_without_detour(mode: str, target_name: str):
    """Free space, nothing in the way: the path stays within 5 mm of the straight segment."""
    target = np.array(TARGETS[target_name])
    trace = episode(mode, TARGETS[target_name])
    start = np.array(CONFIG.home_xy)
    direction = (target - start) / np.linalg.norm(target - start)
    offsets = trace.tool_positions[:, :2] - start
    lateral = np.abs(offsets[:, 0] * direction[1] - offsets[:, 1] * direction[0])
    assert lateral.max() < 0.005, f"{lateral.max() * 1e3:.2f} mm off the straight line"


@pytest.mark.parametrize("mode", CONTROL_MODES)
def test_tool_cruises_at_attraction_times_radius_over_viscosity(mode: str):
    """Far from the target (|g − x| > r_p), v = k_g r_p / k_d (section III-B), within 5 %."""
    trace = episode(mode, STRAIGHT)
    expected = cruise_speed(PLANNER.attraction_gain, PLANNER.viscous_gain, PLANNER.energy_radius)
    distance = np.linalg.norm(trace.tool_positions[1:, :2] - np.array(STRAIGHT), axis=1)
    cruising = (distance > PLANNER.energy_radius + 0.01) & (trace.times[1:] > 0.5)
    assert cruising.sum() > 1000, "the run must contain a cruise phase"
    speeds = planar_speeds(trace)[cruising]
    assert np.all(np.abs(speeds - expected) < 0.05 * expected), (
        f"cruise speed {speeds.min():.4f}–{speeds.max():.4f} m/s, expected {expected:.4f} m/s"
    )


@pytest.mark.parametrize("mode", CONTROL_MODES)
def test_tool_settles_within_one_millimetre_of_the_target(mode: str):
    """The free-space law has no steady-state error: with a 1 mm target domain the target is still reached."""
    trace = episode(mode, STRAIGHT, tolerance=0.001, time_limit=25.0)
    final_error = np.linalg.norm(trace.tool_positions[-1, :2] - np.array(STRAIGHT))
    assert trace.all_reached, f"{mode}: stalled {final_error * 1e3:.2f} mm from the target after 25 s"


@pytest.mark.parametrize("mode", CONTROL_MODES)
def test_default_scenario_targets_are_reached_in_order(mode: str):
    scenario = load_scenario(paths.repo_root() / "config" / "scenarios" / "default.yaml", CONFIG.reach)
    trace = run_episode(scenario, CONFIG, ControllerParams(mode=mode), PLANNER)
    reached = np.array(trace.reached_times)
    assert trace.all_reached, f"reached times {reached}"
    assert np.all(np.diff(reached) > 0), f"targets not reached one after the other: {reached}"
    assert reached[-1] < scenario.time_limit
    assert np.abs(trace.tool_positions[:, 2] - CONFIG.tool_height).max() < MAX_HEIGHT_ERROR
    assert trace.tilts.max() < MAX_TILT


def test_trace_ends_with_the_state_that_reached_the_target():
    """EpisodeTrace's last sample is the state in which the planner found the last target reached.

    A wide target domain (5 cm) is entered at cruise speed, so a trace that stops one control cycle
    early ends visibly outside it.
    """
    tolerance = 0.05
    trace = episode("impedance", STRAIGHT, tolerance=tolerance, time_limit=20.0)
    assert trace.all_reached
    assert trace.times[-1] == pytest.approx(trace.reached_times[-1], abs=1e-9), (
        f"the trace ends at {trace.times[-1]:.3f} s, before the reach at {trace.reached_times[-1]:.3f} s"
    )
    final_distance = np.linalg.norm(trace.tool_positions[-1, :2] - np.array(STRAIGHT))
    assert final_distance <= tolerance, f"the trace ends {final_distance * 1e3:.3f} mm from the target"


# --- the null-space posture must not move the tool ----------------------------------------------


@pytest.fixture(scope="module")
def away_from_home(robot):
    """Joint positions [rad] with the tool at (0.70, 0.0) pointing down, and a posture [rad] away from them:
    the home posture with the tool turned 0.5 rad about its axis (a pure null-space offset on top)."""
    home = home_joint_positions(robot, CONFIG, 0.0)
    q = solve_tool_down(robot, np.array([0.70, 0.0, CONFIG.tool_height]), CONFIG.home_yaw, home)
    posture = home.copy()
    posture[5] += 0.5  # wrist 3 turns the probe about its own (vertical) axis only
    return q, posture


def test_admittance_posture_term_does_not_move_the_tool(robot, away_from_home):
    """The posture part of q̇* (q̇* with the posture minus q̇* with posture = q) lies in the null space of J₅."""
    q, posture = away_from_home
    state = robot.state(q, np.zeros(robot.dof))
    gains = AdmittanceGains()
    planar = np.array([0.02, -0.01])
    with_posture = admittance_velocities(state, planar, CONFIG.tool_height, posture, gains)
    without = admittance_velocities(state, planar, CONFIG.tool_height, q, gains)
    posture_part = with_posture - without
    assert np.linalg.norm(posture_part) > 1e-2, "the posture term is active (the arm is far from its posture)"
    tool_velocity = task_jacobian(state) @ posture_part
    assert np.linalg.norm(tool_velocity) < 1e-6, f"the posture term moves the tool at {tool_velocity} (m/s, rad/s)"


def test_impedance_posture_torque_does_not_accelerate_the_tool(robot, away_from_home):
    """The posture part of τ* accelerates the arm in the null space only: J₅ M⁻¹ Δτ = 0."""
    q, posture = away_from_home
    state = robot.state(q, np.zeros(robot.dof))
    gains = ImpedanceGains()
    force = np.array([5.0, -3.0])
    with_posture = impedance_torques(state, force, CONFIG.tool_height, posture, gains)
    without = impedance_torques(state, force, CONFIG.tool_height, q, gains)
    joint_acceleration = np.linalg.solve(state.mass_matrix, with_posture - without)
    assert np.linalg.norm(joint_acceleration) > 1e-2, "the posture term is active"
    tool_acceleration = task_jacobian(state) @ joint_acceleration
    assert np.linalg.norm(tool_acceleration) < 1e-6, f"tool acceleration {tool_acceleration} (m/s², rad/s²)"
