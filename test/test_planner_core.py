"""The free-space reactive planner, without a robot: g* mapping (eqs. 21–22), the force
F* = k_g (g* − x) − k_d ẋ bounded by max_force (eq. 27), Δv = F* T / m_a (eqs. 31–32), the target
sequence and the cruise speed k_g r_p / k_d (section III-B)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imp_ros.core.planning.fields import attractive_force, cruise_speed, viscous_force
from imp_ros.core.planning.planner import PlannerParams, ReactivePlanner
from imp_ros.core.world import in_target_domain, local_target

RNG_SEED = 7
R_P = 0.08  # m


# --- g*: the target mapped onto the local energy domain ε ---------------------------------------


def test_target_inside_energy_domain_is_its_own_local_target():
    tool = np.array([0.40, 0.00])
    target = np.array([0.45, 0.03])  # 0.058 m away, inside r_p
    planned = local_target(tool, target, R_P)
    np.testing.assert_array_equal(planned, target)


def test_target_on_the_boundary_is_its_own_local_target():
    tool = np.array([0.40, 0.00])
    target = np.array([0.40 + R_P, 0.00])
    np.testing.assert_allclose(local_target(tool, target, R_P), target)


def test_local_target_is_a_copy_not_the_callers_array():
    tool, target = np.zeros(2), np.array([0.01, 0.0])
    planned = local_target(tool, target, R_P)
    planned[0] = 99.0
    assert target[0] == 0.01


def test_far_target_maps_onto_the_boundary_on_the_segment_toward_it():
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(200):
        tool = rng.uniform(-1.0, 1.0, 2)
        direction = rng.normal(size=2)
        direction /= np.linalg.norm(direction)
        target = tool + direction * rng.uniform(R_P * 1.01, 2.0)
        planned = local_target(tool, target, R_P)
        assert np.linalg.norm(planned - tool) == pytest.approx(R_P, rel=1e-12), "g* lies on the boundary of ε"
        # On the segment tool → target: collinear, and between them.
        along = planned - tool
        cross = along[0] * direction[1] - along[1] * direction[0]
        assert abs(cross) < 1e-12
        assert np.dot(along, direction) > 0
        # Minimum-distance principle: no point of ε is closer to g than g*.
        assert np.linalg.norm(target - planned) == pytest.approx(np.linalg.norm(target - tool) - R_P, rel=1e-9)


def test_target_domain_is_the_closed_disc_of_the_tolerance():
    target = np.array([0.6, 0.1])
    assert in_target_domain(target + [0.004, 0.0], target, 0.005)
    assert in_target_domain(np.array([0.005, 0.0]), np.zeros(2), 0.005)  # exactly on the edge
    assert not in_target_domain(target + [0.0, 0.0051], target, 0.005)


# --- fields and the planner's command --------------------------------------------------------------


def test_attractive_force_is_stiffness_times_offset():
    np.testing.assert_allclose(attractive_force(np.array([0.4, 0.0]), np.array([0.46, 0.02]), 100.0), [6.0, 2.0])


def test_viscous_force_opposes_velocity():
    np.testing.assert_allclose(viscous_force(np.array([0.03, -0.01]), 200.0), [-6.0, 2.0])


def test_planner_force_is_attraction_minus_damping():
    params = PlannerParams()
    planner = ReactivePlanner(params, np.array([[0.70, 0.0]]), 0.005)
    tool, velocity = np.array([0.40, 0.0]), np.array([0.01, 0.005])
    out = planner.tick(tool, velocity, 0.0)
    g_star = np.array([0.40 + params.energy_radius, 0.0])
    np.testing.assert_allclose(out.planned_position, g_star)
    expected = params.attraction_gain * (g_star - tool) - params.viscous_gain * velocity
    np.testing.assert_allclose(out.force, expected, rtol=1e-12)


def test_planner_force_is_bounded_by_max_force_keeping_its_direction():
    params = PlannerParams(max_force=5.0)
    planner = ReactivePlanner(params, np.array([[0.70, 0.0]]), 0.005)
    velocity = np.array([-0.3, 0.2])  # fast, away from the target: k_d |ẋ| ≈ 72 N
    out = planner.tick(np.array([0.40, 0.0]), velocity, 0.0)
    unbounded = params.attraction_gain * (out.planned_position - [0.40, 0.0]) - params.viscous_gain * velocity
    assert np.linalg.norm(out.force) == pytest.approx(params.max_force)
    np.testing.assert_allclose(out.force / np.linalg.norm(out.force), unbounded / np.linalg.norm(unbounded))


def test_planner_force_is_never_above_max_force():
    params = PlannerParams()
    planner = ReactivePlanner(params, np.array([[0.70, 0.0]]), 0.005)
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(500):
        out = planner.tick(rng.uniform(0.3, 0.6, 2), rng.uniform(-1.0, 1.0, 2), 0.0)
        assert np.linalg.norm(out.force) <= params.max_force * (1 + 1e-12)


def test_delta_v_is_force_times_period_over_virtual_mass():
    params = PlannerParams(virtual_mass=2.5, period=0.02)
    planner = ReactivePlanner(params, np.array([[0.70, 0.0]]), 0.005)
    out = planner.tick(np.array([0.50, 0.05]), np.array([0.02, 0.0]), 0.0)
    np.testing.assert_allclose(out.delta_v, out.force * 0.02 / 2.5, rtol=1e-12)


def test_at_the_target_at_rest_the_command_is_zero():
    planner = ReactivePlanner(PlannerParams(), np.array([[0.60, 0.10]]), 0.005)
    out = planner.tick(np.array([0.60, 0.10]), np.zeros(2), 0.0)
    np.testing.assert_allclose(out.force, 0.0, atol=1e-12)
    np.testing.assert_allclose(out.delta_v, 0.0, atol=1e-12)


# --- target sequence -------------------------------------------------------------------------------


TARGETS = np.array([[0.60, 0.15], [0.60, -0.13], [0.40, -0.05]])


def test_targets_are_visited_in_order():
    planner = ReactivePlanner(PlannerParams(), TARGETS, 0.005)
    # Standing on the second target first does not count: the first one is still active.
    out = planner.tick(TARGETS[1], np.zeros(2), 1.0)
    assert out.active_target == 0 and math.isnan(out.reached_times[1])
    np.testing.assert_allclose(out.planned_position - TARGETS[1], [0.0, 0.08], atol=1e-12)  # pulled toward the first
    out = planner.tick(TARGETS[0] + [0.003, 0.0], np.zeros(2), 2.0)
    assert out.active_target == 1 and out.reached_times[0] == 2.0
    out = planner.tick(TARGETS[2], np.zeros(2), 3.0)  # the third is not the active one yet
    assert out.active_target == 1
    out = planner.tick(TARGETS[1], np.zeros(2), 4.0)
    assert out.active_target == 2 and out.reached_times[1] == 4.0
    assert not out.done


def test_reached_times_increase_and_done_after_the_last_target():
    planner = ReactivePlanner(PlannerParams(), TARGETS, 0.005)
    out = None
    for k, target in enumerate(TARGETS):
        out = planner.tick(target, np.zeros(2), 1.5 * (k + 1))
        assert out.done == (k == len(TARGETS) - 1)
    assert out is not None
    assert np.all(np.diff(out.reached_times) > 0)
    assert out.reached_times == (1.5, 3.0, 4.5)


def test_after_the_last_target_the_tool_is_still_held_there():
    planner = ReactivePlanner(PlannerParams(), TARGETS[:1], 0.005)
    assert planner.tick(TARGETS[0], np.zeros(2), 1.0).done
    out = planner.tick(TARGETS[0] + [0.02, 0.0], np.zeros(2), 2.0)
    assert out.done
    assert out.reached_times == (1.0,), "a reached target keeps its first reach time"
    assert out.force[0] < 0 and abs(out.force[1]) < 1e-12, "pulled back to the last target"


def test_reach_time_is_recorded_once_per_target():
    planner = ReactivePlanner(PlannerParams(), TARGETS, 0.005)
    planner.tick(TARGETS[0], np.zeros(2), 1.0)
    out = planner.tick(TARGETS[0], np.zeros(2), 2.0)
    assert out.reached_times[0] == 1.0


def test_planner_refuses_an_empty_target_list():
    with pytest.raises(ValueError):
        ReactivePlanner(PlannerParams(), np.zeros((0, 2)), 0.005)


# --- cruise speed ----------------------------------------------------------------------------------


def test_cruise_speed_is_attraction_times_radius_over_viscosity():
    assert cruise_speed(100.0, 200.0, 0.08) == pytest.approx(0.04)
    assert cruise_speed(50.0, 100.0, 0.1) == pytest.approx(0.05)
    params = PlannerParams()
    assert cruise_speed(params.attraction_gain, params.viscous_gain, params.energy_radius) == pytest.approx(
        params.attraction_gain * params.energy_radius / params.viscous_gain
    )


def test_planner_command_vanishes_at_cruise_speed_far_from_the_target():
    """At v = k_g r_p / k_d toward a far target, attraction and viscosity balance: F* = 0, Δv = 0."""
    params = PlannerParams()
    v = cruise_speed(params.attraction_gain, params.viscous_gain, params.energy_radius)
    direction = np.array([0.6, 0.8])
    tool = np.array([0.40, 0.0])
    planner = ReactivePlanner(params, (tool + 0.3 * direction).reshape(1, 2), 0.005)
    at_cruise = planner.tick(tool, v * direction, 0.0)
    np.testing.assert_allclose(at_cruise.force, 0.0, atol=1e-12)
    slower = planner.tick(tool, 0.5 * v * direction, 0.0)
    faster = planner.tick(tool, 1.5 * v * direction, 0.0)
    assert np.dot(slower.force, direction) > 0, "below cruise speed the planner pushes forward"
    assert np.dot(faster.force, direction) < 0, "above cruise speed the planner brakes"


def test_point_mass_driven_by_the_planner_cruises_then_stops_at_the_target():
    """The closed loop m_a ẍ = F* (Δv per tick) reaches the cruise speed and then the target."""
    params = PlannerParams()
    target = np.array([0.70, 0.0])
    planner = ReactivePlanner(params, target.reshape(1, 2), 0.001)
    x, v = np.array([0.40, 0.0]), np.zeros(2)
    speeds = []
    for k in range(4000):
        out = planner.tick(x, v, k * params.period)
        if out.done:
            break
        v = v + out.delta_v
        x = x + v * params.period
        if np.linalg.norm(target - x) > params.energy_radius + 0.02 and k * params.period > 1.0:
            speeds.append(np.linalg.norm(v))
    assert out.done, "the point mass must reach the target"
    expected = cruise_speed(params.attraction_gain, params.viscous_gain, params.energy_radius)
    assert speeds and max(abs(s - expected) for s in speeds) < 1e-3 * expected
