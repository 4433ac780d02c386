"""Safety of the low-level controller (imp_ros.core.control.controller, limits, watchdog): bad
commands refused and counted, force clamped, watchdog hold and release, the arm stops when the
planner goes silent, and no command ever leaves the URDF's effort and velocity limits."""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from imp_ros.core.control import limits
from imp_ros.core.control.controller import CONTROL_MODES, ControllerParams, LowLevelController
from imp_ros.core.control.inverse_kinematics import home_joint_positions
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.control.watchdog import CommandWatchdog
from imp_ros.core.planning.fields import cruise_speed
from imp_ros.core.planning.planner import PlannerParams, ReactivePlanner
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.robot_description import JOINT_NAMES, robot_urdf_text
from imp_ros.core.scenario import parse_scenario
from imp_ros.sim.episode import apply_command, send_plan
from imp_ros.sim.world import SimWorld

CONFIG = load_robot_config()
ROBOT = RobotModel(CONFIG.tool)
HOME = home_joint_positions(ROBOT, CONFIG, 0.0)
AT_REST = np.zeros(ROBOT.dof)
TIMEOUT = ControllerParams().watchdog_timeout  # s


def urdf_limits() -> tuple[np.ndarray, np.ndarray]:
    """Effort [N·m] and velocity [rad/s] limits read from the URDF text itself, in JOINT_NAMES order."""
    root = ET.fromstring(robot_urdf_text(CONFIG.tool))
    by_name = {j.get("name"): j.find("limit") for j in root.findall("joint")}  # not <transmission><joint>
    effort = np.array([float(by_name[name].get("effort")) for name in JOINT_NAMES])
    velocity = np.array([float(by_name[name].get("velocity")) for name in JOINT_NAMES])
    return effort, velocity


EFFORT_LIMITS, VELOCITY_LIMITS = urdf_limits()


def controller(mode: str = "impedance", **changes: object) -> LowLevelController:
    return LowLevelController(ROBOT, ControllerParams(mode=mode, **changes), posture=HOME)


def test_controller_uses_the_urdf_limits():
    np.testing.assert_array_equal(ROBOT.effort_limits, EFFORT_LIMITS)
    np.testing.assert_array_equal(ROBOT.velocity_limits, VELOCITY_LIMITS)


def test_unknown_control_mode_is_refused():
    with pytest.raises(ValueError, match="control mode"):
        ControllerParams(mode="position")


# --- refused commands ---------------------------------------------------------------------------

BAD_VECTORS = {
    "nan": [math.nan, 0.0],
    "inf": [math.inf, 0.0],
    "minus_inf": [1.0, -math.inf],
    "three_entries": [1.0, 0.0, 0.0],
    "scalar": 1.0,
}


@pytest.mark.parametrize("bad", sorted(BAD_VECTORS))
def test_bad_planar_force_is_refused_counted_and_the_last_good_one_stays(bad: str):
    good = np.array([4.0, -2.0])
    ctl, reference = controller(), controller()
    assert ctl.set_planar_force(good, 0.0) and reference.set_planar_force(good, 0.0)
    assert ctl.set_planar_force(np.array(BAD_VECTORS[bad]), 0.01) is False
    assert ctl.set_planar_force(np.array(BAD_VECTORS[bad]), 0.02) is False
    assert ctl.rejected_commands == 2 and reference.rejected_commands == 0
    command = ctl.compute(HOME, AT_REST, 0.02)
    assert not command.holding
    np.testing.assert_array_equal(command.effort, reference.compute(HOME, AT_REST, 0.02).effort)


@pytest.mark.parametrize("bad", sorted(BAD_VECTORS))
def test_bad_delta_v_is_refused_counted_and_the_last_good_one_stays(bad: str):
    good = np.array([0.002, 0.001])
    ctl, reference = controller("admittance"), controller("admittance")
    assert ctl.set_delta_v(good, 0.0) and reference.set_delta_v(good, 0.0)
    assert ctl.set_delta_v(np.array(BAD_VECTORS[bad]), 0.0) is False  # before the good one was used
    first = ctl.compute(HOME, AT_REST, 0.0)
    np.testing.assert_array_equal(first.velocity, reference.compute(HOME, AT_REST, 0.0).velocity)
    assert ctl.set_delta_v(np.array(BAD_VECTORS[bad]), 0.01) is False  # after it was used
    assert ctl.rejected_commands == 2
    later = ctl.compute(HOME, AT_REST, 0.01)
    assert not later.holding
    np.testing.assert_array_equal(later.velocity, reference.compute(HOME, AT_REST, 0.01).velocity)
    assert np.linalg.norm(later.velocity) > 1e-4, "the good command moves the arm"


@pytest.mark.parametrize("mode", CONTROL_MODES)
def test_refused_commands_do_not_keep_the_watchdog_quiet(mode: str):
    ctl = controller(mode)
    send = ctl.set_planar_force if mode == "impedance" else ctl.set_delta_v
    assert send(np.zeros(2), 0.0)
    for k in range(1, 11):
        assert not send(np.array([math.nan, 0.0]), 0.01 * k)
    assert ctl.compute(HOME, AT_REST, 0.1).holding, "a stream of NaN commands must not count as fresh commands"


# --- force clamp --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "force, clamped",
    [([100.0, 0.0], [30.0, 0.0]), ([60.0, -80.0], [18.0, -24.0]), ([0.0, 30.0], [0.0, 30.0])],
)
def test_force_above_max_force_is_clamped_keeping_direction_and_counted(force, clamped):
    ctl, reference = controller(max_force=30.0), controller(max_force=30.0)
    ctl.set_planar_force(np.array(force), 0.0)
    reference.set_planar_force(np.array(clamped), 0.0)
    np.testing.assert_allclose(ctl.compute(HOME, AT_REST, 0.0).effort, reference.compute(HOME, AT_REST, 0.0).effort)
    assert ctl.clamped_commands == (1 if np.linalg.norm(force) > 30.0 else 0)
    assert ctl.rejected_commands == 0


def test_clamped_force_is_the_force_applied_at_the_tool():
    """τ(F) − τ(0) = J_xyᵀ F: the applied planar force is the clamped one."""
    ctl, zero = controller(max_force=10.0), controller(max_force=10.0)
    ctl.set_planar_force(np.array([0.0, 50.0]), 0.0)
    zero.set_planar_force(np.zeros(2), 0.0)
    difference = ctl.compute(HOME, AT_REST, 0.0).effort - zero.compute(HOME, AT_REST, 0.0).effort
    jacobian_xy = ROBOT.state(HOME, AT_REST).jacobian[:2]
    applied, *_ = np.linalg.lstsq(jacobian_xy.T, difference, rcond=None)
    np.testing.assert_allclose(applied, [0.0, 10.0], atol=1e-6)


# --- watchdog -----------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", CONTROL_MODES)
def test_controller_holds_before_the_first_command(mode: str):
    command = controller(mode).compute(HOME, AT_REST, 0.0)
    assert command.holding


@pytest.mark.parametrize("mode", CONTROL_MODES)
def test_watchdog_holds_after_timeout_counts_holds_and_releases_on_a_fresh_command(mode: str):
    ctl = controller(mode)
    send = ctl.set_planar_force if mode == "impedance" else ctl.set_delta_v
    send(np.array([1.0, 0.0]) if mode == "impedance" else np.array([0.001, 0.0]), 0.0)
    assert not ctl.compute(HOME, AT_REST, TIMEOUT - 0.001).holding
    held = ctl.compute(HOME, AT_REST, TIMEOUT + 0.001)
    assert held.holding and ctl.holding
    assert (held.effort is not None) == (mode == "impedance")
    assert (held.velocity is not None) == (mode == "admittance")
    assert ctl.compute(HOME, AT_REST, TIMEOUT + 0.01).holding
    assert ctl.watchdog.hold_count == 1, "one silence, one hold"
    send(np.zeros(2), 0.2)
    released = ctl.compute(HOME, AT_REST, 0.2)
    assert not released.holding and not ctl.holding
    assert ctl.compute(HOME, AT_REST, 0.2 + TIMEOUT + 0.001).holding
    assert ctl.watchdog.hold_count == 2


def test_watchdog_timeout_must_be_positive():
    for timeout in (0.0, -0.1, math.nan):
        with pytest.raises(ValueError):
            CommandWatchdog(timeout)


def test_watchdog_is_not_rewound_by_a_late_stamp():
    watchdog = CommandWatchdog(0.05)
    watchdog.feed(1.0)
    watchdog.feed(0.5)  # an old command arriving late
    assert not watchdog.check(1.04)
    assert watchdog.check(1.06)


def test_admittance_hold_starts_with_zero_joint_velocity():
    ctl = controller("admittance")
    ctl.set_delta_v(np.array([0.002, 0.0]), 0.0)
    ctl.compute(HOME, AT_REST, 0.0)
    held = ctl.compute(HOME, np.full(ROBOT.dof, 0.1), 1.0)
    assert held.holding
    np.testing.assert_allclose(held.velocity, 0.0, atol=1e-12)


# --- closed loop: the arm stops when the planner goes silent -----------------------------------

CONTROL_PERIOD = 0.002  # s
PHYSICS_STEP = 0.001  # s
SILENCE_AT = 3.0  # s: the planner sends its last command just before
STOP_WITHIN = 0.2  # s
RUN_UNTIL = 3.5  # s


@functools.lru_cache(maxsize=None)
def cruise_then_silence(mode: str) -> dict[str, np.ndarray]:
    """Cruise toward (0.75, 0) for 3 s, then no more planner commands; per control cycle: time [s],
    tool speed [m/s], holding flag, commanded efforts [N·m] or velocities [rad/s]."""
    scenario = parse_scenario({"targets": [[0.75, 0.0]]}, CONFIG.reach)
    params = PlannerParams()
    world = SimWorld(scenario, CONFIG.tool, HOME, time_step=PHYSICS_STEP)
    ctl = controller(mode)
    planner = ReactivePlanner(params, np.array(scenario.targets), scenario.target_tolerance)
    controls_per_plan = round(params.period / CONTROL_PERIOD)
    times, speeds, holding, commands = [], [], [], []
    try:
        for cycle in range(round(RUN_UNTIL / CONTROL_PERIOD)):
            time = cycle * CONTROL_PERIOD
            q, v, _ = world.joint_state()
            if cycle % controls_per_plan == 0 and time < SILENCE_AT - 1e-9:
                state = ROBOT.state(q, v)
                plan = planner.tick(state.tool_position[:2], state.tool_velocity[:2], time)
                send_plan(ctl, plan, time)
            command = ctl.compute(q, v, time)
            apply_command(world, command)
            commands.append(command.effort if command.effort is not None else command.velocity)
            world.step(round(CONTROL_PERIOD / PHYSICS_STEP))
            times.append(time)
            speeds.append(np.linalg.norm(command.state.tool_velocity))
            holding.append(command.holding)
    finally:
        world.close()
    return {
        "times": np.array(times),
        "speeds": np.array(speeds),
        "holding": np.array(holding),
        "commands": np.array(commands),
    }


@pytest.mark.parametrize("mode", CONTROL_MODES)
def test_tool_stops_within_0_2_s_when_commands_stop_at_cruise_speed(mode: str):
    run = cruise_then_silence(mode)
    times, speeds = run["times"], run["speeds"]
    cruise = cruise_speed(PlannerParams().attraction_gain, PlannerParams().viscous_gain, PlannerParams().energy_radius)
    before = speeds[(times > SILENCE_AT - 0.1) & (times < SILENCE_AT)]
    assert np.all(np.abs(before - cruise) < 0.05 * cruise), "the tool must be cruising when the commands stop"
    assert not run["holding"][times < SILENCE_AT].any()
    assert run["holding"][times > SILENCE_AT + TIMEOUT].all(), "the watchdog holds once the commands stop"
    after = speeds[times >= SILENCE_AT + STOP_WITHIN]
    assert after.max() < 0.001, f"tool speed {after.max() * 1e3:.2f} mm/s, {STOP_WITHIN} s after the last command"


@pytest.mark.parametrize("mode", CONTROL_MODES)
def test_commands_stay_within_urdf_limits_while_cruising_and_stopping(mode: str):
    commands = np.abs(cruise_then_silence(mode)["commands"])
    bound = EFFORT_LIMITS if mode == "impedance" else VELOCITY_LIMITS
    assert np.all(commands <= bound), f"worst ratio {np.max(commands / bound):.3f}"


@pytest.mark.parametrize("mode", CONTROL_MODES)
def test_commands_stay_within_urdf_limits_from_any_state(mode: str):
    """Random configurations, fast joint velocities and huge planner commands, holding or not."""
    rng = np.random.default_rng(11)
    bound = EFFORT_LIMITS if mode == "impedance" else VELOCITY_LIMITS
    ratios = []
    for k in range(200):
        ctl = controller(mode)
        q = rng.uniform(np.maximum(ROBOT.lower_limits, -np.pi), np.minimum(ROBOT.upper_limits, np.pi))
        v = rng.uniform(-6.0, 6.0, ROBOT.dof)  # up to twice the velocity limits
        if k % 4 != 0:  # one in four cycles is a watchdog hold
            if mode == "impedance":
                ctl.set_planar_force(rng.uniform(-1e3, 1e3, 2), 0.0)
            else:
                ctl.set_delta_v(rng.uniform(-10.0, 10.0, 2), 0.0)
        command = ctl.compute(q, v, 0.0)
        values = command.effort if mode == "impedance" else command.velocity
        assert np.all(np.isfinite(values))
        ratios.append(np.max(np.abs(values) / bound))
    assert max(ratios) <= 1.0 + 1e-12, f"worst ratio {max(ratios):.6f}"
    assert max(ratios) > 0.999, "the random states must drive some command to its limit"


WRIST_3 = 5  # turns the probe about its own axis only: a joint limit test there saturates nothing else


def test_impedance_pushes_a_joint_out_of_its_limit_band():
    margin = ControllerParams().joint_limit_margin
    q = HOME.copy()
    q[WRIST_3] = ROBOT.upper_limits[WRIST_3] - margin / 2.0  # inside the band at the upper limit
    with_spring = controller(joint_limit_stiffness=200.0)
    without = controller(joint_limit_stiffness=0.0)
    for ctl in (with_spring, without):
        ctl.set_planar_force(np.zeros(2), 0.0)
    spring, free = with_spring.compute(q, AT_REST, 0.0).effort, without.compute(q, AT_REST, 0.0).effort
    assert np.all(np.abs(free) < EFFORT_LIMITS), "nothing saturates in this configuration"
    expected = np.zeros(ROBOT.dof)
    expected[WRIST_3] = -200.0 * margin / 2.0
    np.testing.assert_allclose(spring - free, expected, atol=1e-9)


@pytest.mark.parametrize("side", ["lower", "upper"])
def test_admittance_never_drives_a_joint_further_into_its_limit_band(side: str):
    """A posture beyond the limit pulls the joint into it: the band cuts that motion, outside it is kept."""
    margin = ControllerParams().joint_limit_margin
    sign = 1.0 if side == "upper" else -1.0
    limit = ROBOT.upper_limits[WRIST_3] if side == "upper" else ROBOT.lower_limits[WRIST_3]
    posture = HOME.copy()
    posture[WRIST_3] = limit + sign * 1.0
    in_band, outside = HOME.copy(), HOME.copy()
    in_band[WRIST_3] = limit - sign * margin / 2.0
    outside[WRIST_3] = limit - sign * margin * 2.0
    for q, cut in ((in_band, True), (outside, False)):
        ctl = LowLevelController(ROBOT, ControllerParams(mode="admittance"), posture=posture)
        ctl.set_delta_v(np.zeros(2), 0.0)
        toward_limit = sign * ctl.compute(q, AT_REST, 0.0).velocity[WRIST_3]
        if cut:
            assert toward_limit <= 0.0, f"joint driven {toward_limit:.3f} rad/s into its limit band"
        else:
            assert toward_limit > 0.1, "outside the band the posture motion is kept"


# --- limits functions ---------------------------------------------------------------------------


def test_is_finite_spots_nan_and_inf():
    assert limits.is_finite(np.array([0.0, -1e300]))
    assert not limits.is_finite(np.array([0.0, math.nan]))
    assert not limits.is_finite(np.array([math.inf, 0.0]))


def test_clamp_norm_scales_long_vectors_to_the_limit_and_keeps_short_ones():
    np.testing.assert_allclose(limits.clamp_norm(np.array([30.0, 40.0]), 10.0), [6.0, 8.0])
    short = np.array([0.3, -0.4])
    np.testing.assert_array_equal(limits.clamp_norm(short, 10.0), short)
    np.testing.assert_array_equal(limits.clamp_norm(np.zeros(2), 10.0), np.zeros(2))


def test_clamp_symmetric_clips_each_entry():
    np.testing.assert_array_equal(
        limits.clamp_symmetric(np.array([200.0, -200.0, 10.0]), np.array([150.0, 150.0, 28.0])), [150.0, -150.0, 10.0]
    )


def test_scale_to_limits_keeps_direction_and_puts_the_worst_joint_on_its_limit():
    rng = np.random.default_rng(3)
    for _ in range(100):
        velocities = rng.uniform(-10.0, 10.0, 6)
        scaled = limits.scale_to_limits(velocities, VELOCITY_LIMITS)
        assert np.all(np.abs(scaled) <= VELOCITY_LIMITS * (1 + 1e-12))
        ratio = np.max(np.abs(velocities) / VELOCITY_LIMITS)
        if ratio > 1.0:
            np.testing.assert_allclose(scaled * ratio, velocities)  # same direction, one factor
            assert np.max(np.abs(scaled) / VELOCITY_LIMITS) == pytest.approx(1.0)
        else:
            np.testing.assert_array_equal(scaled, velocities)


def test_joint_limit_torques_act_only_inside_the_margin_and_push_away():
    lower, upper = np.array([-1.0, -1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0, 1.0])
    positions = np.array([-0.98, 0.0, 0.94, 0.97])  # in the lower band, free, just outside the band, in the upper band
    torques = limits.joint_limit_torques(positions, lower, upper, margin=0.05, stiffness=200.0)
    np.testing.assert_allclose(torques, [200.0 * 0.03, 0.0, 0.0, -200.0 * 0.02])


def test_joint_limit_velocities_remove_only_motion_into_the_band():
    lower, upper = -np.ones(4), np.ones(4)
    positions = np.array([-0.98, -0.98, 0.98, 0.0])
    velocities = np.array([-0.5, 0.5, 0.5, -0.5])
    out = limits.joint_limit_velocities(velocities, positions, lower, upper, margin=0.05)
    np.testing.assert_array_equal(out, [0.0, 0.5, 0.0, -0.5])
    np.testing.assert_array_equal(velocities, [-0.5, 0.5, 0.5, -0.5])  # the input is not modified


def test_velocity_limit_torques_brake_only_the_excess():
    mass = np.diag([2.0, 1.0, 1.0])
    velocities = np.array([4.0, -1.0, -3.5])
    torques = limits.velocity_limit_torques(velocities, np.array([3.0, 3.0, 3.0]), mass, rate=50.0)
    np.testing.assert_allclose(torques, [-2.0 * 50.0 * 1.0, 0.0, 50.0 * 0.5])
