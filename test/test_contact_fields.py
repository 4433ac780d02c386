"""The planner's contact fields and intents (imp_ros/core/planning): unknown objects slowed to V_safe,
probing, pushing operable objects, going round inoperable ones, the Hausdorff point."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from imp_ros.core.planning.belief import Contact, ObjectBelief, reading_surface, skin_contact
from imp_ros.core.planning.fields import (approach_speed_limit, hausdorff_point, holding_off, limit_towards,
                                          nearest_per_sector, project_onto_caps, push_ceiling, pushing_force,
                                          repulsive_force, wall_bounds)
from imp_ros.core.skin.taxel_stream import STATUS_VALID, TaxelReading
from imp_ros.core.planning.local_target import Obstacles, free, free_local_target, roadmap
from imp_ros.core.planning.planner import APPROACH, PERCEIVE, WEDGE_DISTANCE, PlannerParams, ReactivePlanner
from imp_ros.core.planning.probing import ProbingParams, probing_force

P = PlannerParams()
CRUISE = P.attraction_gain * P.energy_radius / P.viscous_gain
X = np.array([1.0, 0.0])


def discs(*layout: tuple[float, float, float]) -> Obstacles:
    """Obstacle discs from (x, y, radius) [m] each."""
    table = np.array(layout, dtype=float).reshape(-1, 3)
    return Obstacles(table[:, :2], table[:, 2])


def post(label: str = "unknown", x: float = 0.56, **model) -> ObjectBelief:
    return ObjectBelief(1, np.array([x, 0.0]), 0.04, label, **model)


def test_the_speed_limit_falls_from_cruise_to_v_safe_at_contact():
    limits = [approach_speed_limit(d, CRUISE, P.safe_speed, P.approach_deceleration, P.creep_gap)
              for d in (0.08, 0.02, 0.01, 0.005, P.creep_gap, 0.0)]
    assert limits[0] == CRUISE and limits[-1] == limits[-2] == P.safe_speed
    assert np.all(np.diff(limits) <= 0.0)


def test_the_critical_damping_makes_the_limit_the_terminal_speed_and_cuts_the_drive_where_it_is_capped():
    drive = np.array([8.0, 1.0])
    for limit in (0.02, P.safe_speed):
        force = limit_towards(drive, limit * X, X, limit, P.viscous_gain, P.max_damping, P.touch_force)
        total = force - P.viscous_gain * limit * X  # the caller's −k_d ẋ
        if 8.0 / limit <= P.max_damping:
            assert total[0] == pytest.approx(0.0, abs=1e-9), "at v_lim the force along n balances"
        else:  # capped: the drive cut to the touch force, the damping at D_max
            cut = max(P.max_damping * limit, P.touch_force)
            assert force[0] == pytest.approx(cut - (P.max_damping - P.viscous_gain) * limit)
        assert force[1] == pytest.approx(1.0), "across n the drive is untouched"
    assert np.array_equal(limit_towards(-drive, X, X, 0.001, 200.0, 250.0, 0.6), -drive), "moving off: nothing slowed"


def test_a_tool_driven_at_an_unknown_object_arrives_at_a_few_mm_per_s_with_a_fraction_of_a_newton():
    """The planner's force on a point mass of 3 kg at 100 Hz (the tool's apparent mass): it slows from
    cruise to the creep before the outline (touch_force / D_max) and, stopped, presses it with the touch force."""
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    tool, velocity, mass = np.array([0.40, 0.0]), np.zeros(2), 3.0
    belief = post()
    contact_at = belief.centre[0] - belief.radius - P.tool_radius
    speeds = []
    for k in range(3000):
        force = planner.tick(tool, velocity, k * P.period, [belief]).force
        for _ in range(10):  # the force held for the tick, 1 ms steps
            velocity = velocity + force / mass * 0.001
            tool = tool + velocity * 0.001
        speeds.append(velocity[0])
        if tool[0] >= contact_at:
            break
    assert tool[0] >= contact_at, "it gets there"
    assert max(speeds) > 0.8 * CRUISE and speeds[-1] < 1.2 * P.touch_force / P.max_damping
    assert planner.tick(tool, np.zeros(2), 99.0, [belief]).force[0] == pytest.approx(P.touch_force)


def test_touching_an_unknown_object_starts_a_probe_that_ends_when_it_is_classified():
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    tool = np.array([0.50, 0.0])
    touch = Contact(np.array([0.52, 0.0]), X, 1.0, object_id=1)
    out = planner.tick(tool, np.zeros(2), 1.0, [post()], touch)
    assert out.intent == PERCEIVE and out.object_id == 1 and out.object_class == "unknown"
    out = planner.tick(tool, np.zeros(2), 2.0, [post()], touch)  # 1 s in: F₀ + F₁ sin(π) along n
    assert out.force[0] == pytest.approx(P.probing.mean_force, rel=1e-6)
    assert planner.tick(tool, np.zeros(2), 2.5, [post("fixed")], touch).intent == APPROACH


def test_an_unknown_object_pressed_beside_a_pushed_one_is_probed_while_the_push_is_held():
    """s_a from every object in contact (III-C): the strongest contact is an understood elastic object,
    pressed at 7 N; beside it the skin presses an unknown one at 1 N. The probe is of the unknown one,
    along the line to it, and F* keeps pressing the elastic one as the skin reads it now."""
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    tool, up = np.array([0.50, 0.0]), np.array([0.0, 1.0])
    elastic = ObjectBelief(2, np.array([0.56, 0.0]), 0.04, "elastic", 0.95, 300.0, 5.0, 0.0)
    unknown = ObjectBelief(3, np.array([0.50, 0.065]), 0.04, "unknown")
    beside = Contact(np.array([0.50, 0.02]), up, 1.0, object_id=3)
    push = Contact(np.array([0.52, 0.0]), X, 7.0, object_id=2, others=(beside,))
    out = planner.tick(tool, np.zeros(2), 1.0, [elastic, unknown], push)
    assert out.intent == PERCEIVE and out.object_id == 3 and out.object_class == "unknown", "the intent names the probed"
    out = planner.tick(tool, np.zeros(2), 2.0, [elastic, unknown], push)  # 1 s in: F₀ + F₁ sin(π) along n
    assert out.force == pytest.approx(7.0 * X + P.probing.mean_force * up, rel=1e-6)
    alone = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    assert alone.tick(tool, np.zeros(2), 1.0, [elastic, unknown], replace(push, others=())).intent == APPROACH
    too_light = replace(push, others=(replace(beside, force=0.5 * P.contact_force),))
    assert alone.tick(tool, np.zeros(2), 1.1, [elastic, unknown], too_light).intent == APPROACH


def test_a_probe_holds_no_push_on_the_probed_object_under_another_id():
    """The tracker's new track of a pushed movable object is probed: the contact on its old track,
    whose disc overlaps it, is the same object and is not pushed on (three_objects)."""
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    tool = np.array([0.50, 0.0])
    old = ObjectBelief(1, np.array([0.565, 0.005]), 0.04, "movable", 0.95, 0.0, 0.0, 1.0)
    new = replace(post(), id=4)
    on_new = Contact(np.array([0.52, 0.0]), X, 1.3, object_id=4, others=(Contact(np.array([0.52, 0.0]), X, 1.2,
                                                                                 object_id=1),))
    planner.tick(tool, np.zeros(2), 1.0, [old, new], on_new)
    out = planner.tick(tool, np.zeros(2), 2.0, [old, new], on_new)
    assert out.intent == PERCEIVE and out.force == pytest.approx(P.probing.mean_force * X, rel=1e-6)


def test_an_object_not_understood_within_the_time_limit_is_taken_as_inoperable():
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    touch = Contact(np.array([0.52, 0.0]), X, 1.0, object_id=1)
    for t in np.arange(0.0, P.probing.max_time + 0.5, 0.1):
        out = planner.tick(np.array([0.50, 0.0]), np.zeros(2), float(t), [post()], touch)
    assert out.intent == APPROACH and planner.not_understood == {1}
    assert abs(out.local_target[1]) > 0.02, "g* now leads round it"


def test_a_lost_contact_ends_the_probe():
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    touch = Contact(np.array([0.52, 0.0]), X, 1.0, object_id=1)
    planner.tick(np.array([0.50, 0.0]), np.zeros(2), 0.0, [post()], touch)
    assert planner.tick(np.array([0.49, 0.0]), np.zeros(2), 0.3, [post()]).intent == PERCEIVE
    assert planner.tick(np.array([0.49, 0.0]), np.zeros(2), 0.6, [post()]).intent == APPROACH


def test_g_star_goes_round_an_inoperable_object_and_keeps_its_side():
    goal = np.array([0.8, 0.0])
    obstacle = discs((0.56, 0.0, 0.04 + 0.02 + 0.01))
    tool = np.array([0.48, 0.001])
    first = free_local_target(tool, goal, 0.08, obstacle)
    assert free(tool, first, obstacle) and abs(first[1]) > 0.03
    mirrored = np.array([0.48, -0.001])
    kept = free_local_target(mirrored, goal, 0.08, obstacle, previous=first)
    assert np.sign(kept[1]) == np.sign(first[1]), "no flip to the other side for a millimetre"
    assert np.allclose(free_local_target(tool, np.array([0.48, 0.3]), 0.08, obstacle), [0.48, 0.081])


def test_g_star_follows_an_inoperable_object_that_moves_or_changes_class_between_ticks():
    """The clearances and obstacle discs are kept while the objects stay as they are (``_layout``): the
    tick after the object moves off the line, or another, movable one, takes its place, g* is on the
    line again."""
    planner, tool = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005), np.array([0.48, 0.0])
    g_star = [planner.tick(tool, np.zeros(2), 0.01 * i, [belief]).local_target[1] for i, belief in enumerate(
        [post("fixed"), post("fixed"), replace(post("fixed"), centre=np.array([0.56, 0.3])),
         replace(post("movable"), id=2), post("fixed")])]
    assert abs(g_star[0]) > 0.03 and g_star[1] == g_star[0], "round the fixed object, on the same side"
    assert g_star[2] == g_star[3] == 0.0, "on the line: the fixed object moved away, a movable one there"
    assert abs(g_star[4]) > 0.03, "round it again"


def test_the_hausdorff_point_is_off_the_line_between_tool_and_target():
    tool, goal = np.array([0.48, 0.0]), np.array([0.8, 0.0])
    centre = hausdorff_point(post(), tool, goal, 0.08)
    assert centre is not None and abs(centre[1]) > 0.03, "not on the tool–target line: no saddle there"
    assert hausdorff_point(post(x=0.9), tool, goal, 0.08) is None, "nothing in ε"
    push = repulsive_force(np.array([0.50, 0.005]), centre, 0.002, 0.01, 300.0)
    assert push @ (np.array([0.50, 0.005]) - centre) > 0.0
    assert np.array_equal(repulsive_force(tool, centre, 0.02, 0.01, 300.0), np.zeros(2))


def test_pushing_an_operable_object_adds_its_expected_resistance_up_to_the_limit():
    movable = post("movable", stiffness=0.0, damping=5.0, constant_force=2.5)
    assert pushing_force(movable, 0.01, 0.02 * X, X, 15.0) == pytest.approx(2.6 * X)
    spring = post("elastic", stiffness=400.0, damping=10.0, constant_force=math.nan)
    assert pushing_force(spring, 0.1, np.zeros(2), X, 15.0) == pytest.approx(15.0 * X)
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    free_force = planner.tick(np.array([0.50, 0.0]), np.zeros(2), 0.0).force
    pushing = planner.tick(np.array([0.50, 0.0]), np.zeros(2), 0.01, [movable],
                           Contact(np.array([0.52, 0.0]), X, 2.0, object_id=1))
    assert pushing.intent == APPROACH and pushing.force[0] == pytest.approx(free_force[0] + 2.5)


def test_a_contact_nothing_explains_is_pressed_gently():
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    out = planner.tick(np.array([0.50, 0.0]), np.zeros(2), 0.0, [], Contact(np.array([0.52, 0.0]), X, 1.0))
    assert out.intent == APPROACH and out.force[0] == pytest.approx(P.touch_force)


def test_the_skin_contact_is_force_weighted_and_assigned_to_the_nearest_outline():
    positions = np.array([[0.52, 0.01, 0.05], [0.52, -0.01, 0.05], [0.5, 0.0, 0.05]])
    normals = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    contact = skin_contact(positions, normals, np.array([1.0, 3.0, np.nan]), [post()], 0.02, 0.2)
    assert contact.force == 4.0 and contact.object_id == 1
    np.testing.assert_allclose(contact.point, [0.52, -0.005])
    np.testing.assert_allclose(contact.direction, [1.0, 0.0])
    assert skin_contact(positions, normals, np.array([0.05, 0.05, 0.0]), [post()], 0.02, 0.2) is None
    assert skin_contact(positions, normals, np.ones(3), [post(x=0.9)], 0.02, 0.2).object_id == -1


def test_a_class_once_decided_is_kept_when_the_model_falls_back_to_unknown():
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    touch = Contact(np.array([0.52, 0.0]), X, 2.0, object_id=1)
    planner.tick(np.array([0.50, 0.0]), np.zeros(2), 0.0, [post("elastic", stiffness=300.0)], touch)
    out = planner.tick(np.array([0.50, 0.0]), np.zeros(2), 0.1, [post("unknown")], touch)
    assert out.intent == APPROACH and out.object_class == "elastic" and planner.decided == {1: "elastic"}


def test_an_operable_object_that_does_not_give_way_under_the_push_limit_is_gone_round():
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    spring = post("elastic", stiffness=2000.0)
    planner.tick(np.array([0.50, 0.0]), np.zeros(2), 0.0, [spring], Contact(np.array([0.52, 0.0]), X, 5.0, 1))
    assert planner.blocking == set()
    pressed = Contact(np.array([0.52, 0.0]), X, P.push_force, 1)
    planner.tick(np.array([0.50, 0.0]), np.zeros(2), 0.1, [spring], pressed)
    assert planner.blocking == {1}
    out = planner.tick(np.array([0.50, 0.0]), np.zeros(2), 0.11, [spring], pressed)  # the next tick's g*
    assert abs(out.local_target[1]) > 0.02


def test_a_push_never_drives_the_tool_into_an_unknown_neighbour_faster_than_its_approach_allows():
    """The pushed object's resistance is added before the neighbours' viscous fields: pushing a movable
    object at 27° off +x, towards an unknown one 2 mm to the side, the force towards it is the touch force's."""
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    n = np.array([2.0, 1.0]) / math.sqrt(5.0)
    movable = ObjectBelief(1, np.array([0.50, 0.0]) + 0.06 * n, 0.04, "movable", stiffness=0.0, damping=5.0,
                           constant_force=6.0)
    side = ObjectBelief(2, np.array([0.50, 0.062]), 0.04, "unknown")  # 2 mm from the tool at (0.50, 0)
    out = planner.tick(np.array([0.50, 0.0]), np.array([0.01, 0.0]), 0.0, [movable, side],
                       Contact(np.array([0.50, 0.0]) + 0.02 * n, n, 6.0, object_id=1))
    to_side = np.array([0.0, 1.0])
    assert out.force[0] > 5.0, "the push goes on"
    assert out.force @ to_side <= P.touch_force + 1e-9


def test_the_probe_is_damped_with_d_max_above_its_speed_limit():
    probe = ProbingParams()
    start, now = np.array([0.5, 0.0]), 2.0
    slow = probing_force(probe, start, X, now, start, (probe.max_speed - 0.01) * X)
    fast = probing_force(probe, start, X, now, start, (probe.max_speed + 0.01) * X)
    assert (slow - fast) @ X == pytest.approx(probe.damping * 0.02 + probe.max_damping * 0.01)


def test_the_viscous_fields_of_a_narrow_gap_hold_jointly():
    """Two unknown objects either side of a gap narrower than the tool: the drive into the gap is cut
    so that it pushes towards neither by more than its cap (cut one after the other, the second cut
    pushed the tool towards the first)."""
    n1, n2 = np.array([np.cos(1.3), np.sin(1.3)]), np.array([np.cos(-1.3), np.sin(-1.3)])  # 150° apart
    drive = np.array([8.0, 3.0])
    force = limit_towards(drive, np.zeros(2), np.array([n1, n2]), np.array([P.safe_speed] * 2), P.viscous_gain,
                          P.max_damping, P.touch_force)
    assert force @ n1 <= P.touch_force + 0.01 and force @ n2 <= P.touch_force + 0.01
    single = limit_towards(drive, np.zeros(2), n1, P.safe_speed, P.viscous_gain, P.max_damping, P.touch_force)
    assert single @ n2 > 1.0, "n₁ alone leaves the drive towards n₂"


def test_a_pushed_objects_reaction_towards_an_unknown_neighbour_is_held_back():
    n = np.array([0.0, 1.0])  # the neighbour
    reaction = np.array([0.0, 4.0])  # the pushed spring pushes the tool towards it with 4 N
    force = limit_towards(np.array([5.0, 0.0]), np.zeros(2), n, 0.01, P.viscous_gain, P.max_damping, P.touch_force,
                          reaction)
    assert force @ n == pytest.approx(max(P.max_damping * 0.01, P.touch_force) - 4.0)
    away = limit_towards(np.array([5.0, 0.0]), np.zeros(2), n, 0.01, P.viscous_gain, P.max_damping, P.touch_force,
                         -reaction)
    np.testing.assert_allclose(away, [5.0, 0.0]), "a reaction away from it loosens nothing"


def test_the_nearest_unexplained_point_per_sector_is_taken_once():
    tool = np.array([0.5, 0.0])
    points = np.array([[0.53, 0.0], [0.535, 0.002], [0.5, 0.04], [0.7, 0.0], [0.5, -0.025]])
    directions, gaps = nearest_per_sector(tool, points, 0.02, 0.08)
    assert len(gaps) == 3, "0.53 and 0.535 are one sector, 0.7 beyond ε"
    order = np.argsort(gaps)
    np.testing.assert_allclose(gaps[order], [0.005, 0.01, 0.02], atol=1e-9)
    np.testing.assert_allclose(directions[order[0]], [0.0, -1.0], atol=1e-9)


def test_the_surface_no_object_explains_slows_the_tool_as_an_unknown_object_would():
    reading = TaxelReading(stamp=0.0, sequence=0, ids=np.arange(2), positions=np.array(
        [[0.52, 0.0, 0.05], [0.5, 0.02, 0.05]]), normals=np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
        proximity=np.array([0.004, 0.03]), force=np.zeros(2), status=np.full(2, STATUS_VALID, dtype=np.uint8))
    known = ObjectBelief(1, np.array([0.5, 0.09]), 0.04, "unknown")  # explains the point at (0.5, 0.05)
    surface = reading_surface(reading, [known], 0.0, 0.02, P.wrist_height)
    points = surface.unexplained
    np.testing.assert_allclose(points, [[0.524, 0.0]], atol=1e-6)
    assert surface.raised.shape == (0, 2), "5 cm up: below the wrist"
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    cruising = CRUISE * X
    free = planner.tick(np.array([0.5, 0.0]), cruising, 0.0).force
    slowed = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005).tick(np.array([0.5, 0.0]), cruising, 0.0,
                                                                  unexplained=points).force
    assert slowed[0] < free[0] - 1.0, "braking towards the unexplained surface 4 mm ahead"


def test_an_operable_object_not_in_contact_is_met_at_the_push_speed_not_at_cruise():
    movable = post("movable", x=0.5 + 0.02 + 0.04 + 0.002, stiffness=0.0, damping=5.0, constant_force=2.0)  # 2 mm
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    out = planner.tick(np.array([0.5, 0.0]), CRUISE * X, 0.0, [movable])
    free = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005).tick(np.array([0.5, 0.0]), CRUISE * X, 0.0).force
    assert out.force[0] < free[0] - 1.0, "braking towards it"
    pushing = planner.tick(np.array([0.5, 0.0]), P.push_speed * X, 0.01, [movable],
                           Contact(np.array([0.52, 0.0]), X, 2.0, object_id=1))
    assert pushing.force[0] > out.force[0], "in contact, the push takes over"


def test_g_star_goes_round_a_wall_of_inoperable_objects_instead_of_shuttling_along_it():
    """Two fixed objects touching, between the tool and the target (random layout 5): measured in a
    straight line, the ring points past either end of the wall come nearer the target in turn, and a
    tool stepping towards g* shuttled along the wall; along the way round (the roadmap) it goes round
    one end and reaches the target."""
    clearance = P.tool_radius + P.clearance
    wall = discs((0.496, -0.033, 0.052 + clearance), (0.487, 0.086, 0.07 + clearance))
    goal, tool, previous = np.array([0.643, 0.024]), np.array([0.40, -0.003]), None
    for _ in range(300):  # 5 mm steps towards g*: 1.5 m, three times the way round
        previous = free_local_target(tool, goal, P.energy_radius, wall, previous)
        step = previous - tool
        tool = tool + step * min(1.0, 0.005 / max(float(np.linalg.norm(step)), 1e-9))
        assert (np.linalg.norm(tool - wall.centres, axis=1) >= wall.radii - 1e-6).all()
    assert np.linalg.norm(tool - goal) < 0.005


def test_the_roadmap_distance_is_the_way_round_and_infinite_where_the_target_is_shut_in():
    ways = roadmap(np.array([0.3, 0.0]), discs((0.0, 0.0, 0.1)))
    seen, behind = ways.distance(np.array([[0.3, 0.2], [-0.3, 0.0]]))
    assert seen == pytest.approx(0.2)
    tangent = math.sqrt(0.3**2 - 0.1**2)  # the shortest way: tangent, arc, tangent
    assert behind == pytest.approx(2 * tangent + 0.1 * (math.pi - 2 * math.acos(0.1 / 0.3)), rel=0.01)
    ring = discs(*((0.3 + 0.15 * math.cos(a), 0.15 * math.sin(a), 0.08)
                   for a in np.arange(8) * math.pi / 4))  # discs overlapping all round the target
    assert not np.isfinite(roadmap(np.array([0.3, 0.0]), ring).distance(np.array([[-0.3, 0.0]]))).any()


def test_the_planner_builds_its_roadmap_again_only_when_an_obstacle_or_the_goal_moves(monkeypatch):
    """Ticks on the same layout, or on one whose fixed object moved by less than ROADMAP_TOLERANCE (the
    tracker's jitter), reuse the roadmap; a move by more builds it again."""
    import imp_ros.core.planning.planner as planner_module

    built = []
    monkeypatch.setattr(planner_module, "roadmap",
                        lambda goal, obstacles: built.append(goal) or roadmap(goal, obstacles))
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    tool = np.array([0.5, 0.0])
    for step, shift in enumerate((0.0, 0.0, 0.0, 0.001, 0.001, 0.02)):
        wall = ObjectBelief(1, np.array([0.6 + shift, 0.0]), 0.05, "fixed")
        planner.tick(tool, np.zeros(2), 0.01 * step, [wall])
        assert len(built) == (1 if shift < planner_module.ROADMAP_TOLERANCE else 2), f"tick {step}"


def test_a_planner_given_the_same_beliefs_tick_after_tick_plans_as_one_given_fresh_copies_of_them():
    """The planner keeps what it derives from the objects while the same beliefs come back (``_take``),
    and works it out again when its own state they depend on changes: an object blocking, one seen
    raised, one not understood, a class decided on a new list."""
    rng = np.random.default_rng(3)
    layout = [ObjectBelief(i, np.array([0.5, 0.0]) + rng.uniform(-0.12, 0.12, 2), float(rng.uniform(0.02, 0.04)),
                           ("unknown", "fixed", "movable", "elastic")[i % 4], 0.9, 300.0, 5.0, 1.0) for i in range(8)]
    kept, fresh = (ReactivePlanner(P, np.array([[0.8, 0.05]]), 0.005) for _ in range(2))
    objects = layout
    for step in range(120):
        if step == 60:  # a new list: the unknown object 0 now elastic (a decision), object 1 relabelled movable
            objects = [replace(o, label="elastic") if o.id == 0 else replace(o, label="movable") if o.id == 1 else o
                       for o in layout]
        for planner in (kept, fresh):
            if step == 20:
                planner.blocking.add(3)
            if step == 40:
                planner.not_understood.add(0)
        raised = objects[2].centre[None, :] + [[objects[2].radius, 0.0]] if step == 30 else None
        tool, velocity = np.array([0.45, 0.0]) + rng.normal(0.0, 0.01, 2), rng.normal(0.0, 0.02, 2)
        a = kept.tick(tool, velocity, 0.01 * step, objects, raised=raised)
        b = fresh.tick(tool, velocity, 0.01 * step, [replace(o) for o in objects], raised=raised)
        assert np.array_equal(a.force, b.force) and np.array_equal(a.local_target, b.local_target), f"tick {step}"
        assert [(o.radius, o.label, m) for o, m in kept.seen] == [(o.radius, o.label, m) for o, m in fresh.seen]
    assert 2 in kept.raised and kept.raised == fresh.raised and kept.decided[0] == "elastic"
    assert kept.decided[1] == "fixed" and kept.not_understood == {0}
    widened = dict((o.id, o.radius) for o, _ in kept.seen)
    assert widened[2] == pytest.approx(objects[2].radius + P.wrist_radius - P.tool_radius)
    taken = kept._taken  # and it did keep them: ten more ticks on the same beliefs take nothing again
    for step in range(120, 130):
        kept.tick(np.array([0.45, 0.0]), np.zeros(2), 0.01 * step, objects)
    assert kept._taken is taken


def test_the_roadmaps_nearest_point_is_the_least_distance_plus_penalty_of_all_of_them():
    """``Roadmap.nearest`` (branch and bound over the points) picks what the full look-up would, on random
    layouts of 1-15 discs with the target in the open, behind them or shut in, ties to the first."""
    rng = np.random.default_rng(7)
    tried = shut = 0
    ring = [(0.3 + 0.15 * math.cos(a), 0.15 * math.sin(a), 0.08) for a in np.arange(8) * math.pi / 4]
    for trial in range(300):
        k = int(rng.integers(1, 16))
        layout = [(*rng.uniform(-0.15, 0.15, 2), float(rng.uniform(0.03, 0.08))) for _ in range(k)]
        if trial % 10 == 0:  # the target shut in by a ring of discs
            layout = layout[:3] + ring
        obstacles = discs(*layout)
        ways = roadmap(np.array([0.3, 0.0]) if trial % 10 == 0 else rng.uniform(-0.3, 0.3, 2), obstacles)
        points = rng.uniform(-0.3, 0.5, (int(rng.integers(1, 40)), 2))
        points = points[[(np.linalg.norm(p - obstacles.centres, axis=1) > obstacles.radii).all() for p in points]]
        if not len(points):
            continue
        penalty = 0.01 * rng.integers(0, 2, len(points))
        cost = ways.distance(points) + penalty
        expected = int(np.argmin(cost)) if np.isfinite(cost).any() else None
        assert ways.nearest(points, penalty) == expected
        tried, shut = tried + 1, shut + (expected is None)
    assert tried > 200 and shut > 0


def test_a_fixed_object_within_the_clearance_is_not_pressed_when_an_unknown_neighbours_cap_cuts_the_drive():
    """The tool in a gap narrower than itself, against a fixed object it has probed, 2 mm from an unknown
    one, the target past the gap (random layout 2): the cap towards the unknown object took the
    repulsion's push off the fixed one away, and the attraction left along the cap's edge pressed the
    tool into the fixed object with ~1 N, touching it again and again."""
    fixed = ObjectBelief(2, np.array([0.317, 0.166]), 0.046, "fixed")
    unknown = ObjectBelief(1, np.array([0.428, 0.166]), 0.040, "unknown")
    tool = np.array([0.375, 0.133])
    planner = ReactivePlanner(P, np.array([[0.316, 0.305]]), 0.005)
    out = planner.tick(tool, np.zeros(2), 0.0, [fixed, unknown])
    into_fixed = (fixed.centre - tool) / np.linalg.norm(fixed.centre - tool)
    into_unknown = (unknown.centre - tool) / np.linalg.norm(unknown.centre - tool)
    assert out.force @ into_fixed <= 1e-9, "F* never presses the fixed object"
    assert out.force @ into_unknown <= P.touch_force + 1e-9, "nor the unknown one harder than its cap"
    alone = holding_off(np.array([3.0, 1.0]), np.array([[1.0, 0.0], [0.0, 1.0]]))
    np.testing.assert_allclose(alone, [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(holding_off(np.array([-3.0, 1.0]), np.array([[1.0, 0.0]])), [-3.0, 1.0])


def test_an_elastic_object_that_turns_blocking_under_the_tool_holds_it_instead_of_throwing_it_at_a_neighbour():
    """Random layout 6: the tool pressed an elastic object with 17.6 N when it became blocking (a wall),
    an unknown neighbour 3.5 mm behind the tool, nearly opposite. The spring's reaction tightened the
    neighbour's cap (hold the tool against it) while the wall forbade any push into the elastic one:
    their wedge's nearest point was far off, F* threw the tool sideways at 30 N, and it hit the
    neighbour at 6.3 N. F* may now hold the tool against the reaction, no harder."""
    tool = np.array([0.461, 0.142])
    wall = np.array([0.017, -0.011]) / math.hypot(0.017, -0.011)  # tool → the contact on the elastic object
    neighbour = np.array([0.3908, 0.185]) - tool
    gap = np.linalg.norm(neighbour) - 0.0595 - P.tool_radius
    neighbour /= np.linalg.norm(neighbour)
    reaction = -17.6 * wall
    drive = np.array([4.3, 6.8]) - 14.0 * wall  # the attraction to g* and the repulsion off the elastic object
    limit = approach_speed_limit(gap, CRUISE, P.safe_speed, P.approach_deceleration, P.creep_gap)
    force = limit_towards(drive, np.zeros(2), neighbour, limit, P.viscous_gain, P.max_damping, P.touch_force,
                          reaction, wall)
    cap = max(P.max_damping * limit, P.touch_force)
    assert neighbour @ wall < -0.99 and 0.0 < gap < 0.004
    assert np.linalg.norm(force + reaction) <= 10.0, f"F* = {force} throws the tool (698 N before the cap)"
    assert (force + reaction) @ neighbour <= cap + 1e-9, "the net force towards the neighbour stays under its cap"
    assert (force + reaction) @ wall <= 1e-9, "and never presses the blocking object"
    np.testing.assert_allclose(wall_bounds(np.array([wall, -wall]), reaction), [17.6, 0.0])
    np.testing.assert_allclose(wall_bounds(np.array([wall]), None), [0.0])
    held = holding_off(np.array([20.0, 0.0]), np.array([[1.0, 0.0]]), np.array([-5.0, 3.0]))
    np.testing.assert_allclose(held, [5.0, 0.0]), "holding off: F* holds the tool against 5 N off the wall"


def test_an_inoperable_object_the_target_lies_in_is_not_pressed_either():
    """Random layout 21: a pushed object stuck on the target, taken as inoperable. Its clearance is 0
    (the target lies inside it), so it was no wall: the tool, 0.5 mm from it and 2 mm from an unknown
    neighbour whose cap cut the drive, pressed it with ~2 N for 100 s. Within the creep gap it is a wall."""
    stuck = ObjectBelief(1, np.array([0.492, 0.263]), 0.039, "fixed")
    unknown = ObjectBelief(3, np.array([0.573, 0.206]), 0.051, "unknown")
    tool = np.array([0.500, 0.2035])
    planner = ReactivePlanner(P, np.array([[0.4901, 0.2758]]), 0.005)
    out = planner.tick(tool, np.zeros(2), 0.0, [stuck, unknown])
    into_stuck = (stuck.centre - tool) / np.linalg.norm(stuck.centre - tool)
    assert np.linalg.norm(stuck.centre - tool) - stuck.radius - P.tool_radius < P.creep_gap
    assert out.force @ into_stuck <= 1e-9, f"F* = {out.force} presses the object the target lies in"


def test_a_drive_just_over_two_caps_is_projected_onto_their_vertex_not_onto_a_far_edge():
    """A drive that breaks two caps by 0.05 N and is well inside a third: the projection is the vertex
    of the two, beside the drive. Projected on the third's line too, the drive became a point inside
    the polygon but 11 N off (random layout 4: ±16 N flipping tick by tick, the tool shaking in place)."""
    n1, n3 = np.array([math.cos(0.5), math.sin(0.5)]), np.array([math.cos(-0.5), math.sin(-0.5)])
    force = np.array([1.0, 0.0])
    directions = np.array([n1, [-1.0, 0.0], n3])
    bounds = np.array([force @ n1 - 0.05, 10.0, force @ n3 - 0.05])
    out = project_onto_caps(force, directions, bounds)
    assert np.all(directions @ out <= bounds + 1e-9)
    np.testing.assert_allclose(out, np.linalg.solve(directions[[0, 2]], bounds[[0, 2]]), atol=1e-9)
    assert np.linalg.norm(out - force) < 0.1


def test_a_probe_that_times_out_leaves_whatever_it_pressed_inoperable_under_any_id():
    """Random layout 15: the probed object's track merged into a movable neighbour's, the contact was
    assigned to the merged track (movable), the probe pressed on for max_time; the planner then
    pushed the fixed object as movable and met it again at the push speed (21 N)."""
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    tool = np.array([0.50, 0.0])
    merged = post("movable", stiffness=0.0, damping=5.0, constant_force=2.0)  # id 1
    probed = ObjectBelief(2, np.array([0.56, 0.0]), 0.04, "unknown")
    planner.tick(tool, np.zeros(2), 0.0, [probed], Contact(np.array([0.52, 0.0]), X, 1.0, object_id=2))
    for t in np.arange(0.1, P.probing.max_time + 0.5, 0.1):  # the track of 2 is gone: the contact is on 1
        out = planner.tick(tool, np.zeros(2), float(t), [merged], Contact(np.array([0.52, 0.0]), X, 1.0, object_id=1))
    assert out.intent == APPROACH and planner.not_understood == {1, 2}
    assert out.force @ X <= 1e-9, "not pushed: held off"


def test_a_probe_that_times_out_beside_an_understood_neighbour_leaves_the_neighbour_as_it_was():
    """The probed object still in the list, the skin's strongest contact now and then on a movable
    neighbour pressed beside it: only the probed object is not understood when the probe times out
    (the neighbour's class stands; it was not the object probed under another id)."""
    planner = ReactivePlanner(P, np.array([[0.5, 0.3]]), 0.005)
    tool = np.array([0.50, 0.0])
    probed = post()  # id 1, at +x
    neighbour = ObjectBelief(2, np.array([0.5, -0.06]), 0.04, "movable", 0.9, 0.0, 5.0, 2.0)  # at −y
    on_probed = Contact(np.array([0.52, 0.0]), X, 1.0, object_id=1)
    on_neighbour = Contact(np.array([0.5, -0.02]), np.array([0.0, -1.0]), 1.2, object_id=2, others=(on_probed,))
    for k, t in enumerate(np.arange(0.0, P.probing.max_time + 0.5, 0.1)):
        out = planner.tick(tool, np.zeros(2), float(t), [probed, neighbour], on_neighbour if k % 3 else on_probed)
    assert out.intent == APPROACH and planner.not_understood == {1}


def test_a_target_nearer_a_fixed_object_than_the_clearance_is_reached():
    """Random layout 0: the target 1.4 cm from a blocking object's outline, inside the clearance: g*
    was never the target (it lay inside the obstacle disc) and the repulsion held the tool short; it
    shuttled 6 mm from the target for 30 s. The clearance kept from that object is the target's gap."""
    fixed = ObjectBelief(1, np.array([0.577, 0.184]), 0.051, "fixed")
    goal = np.array([0.662, 0.1765])
    planner = ReactivePlanner(P, goal[None, :], 0.005)
    tool, velocity, mass = np.array([0.60, 0.09]), np.zeros(2), 3.0
    for k in range(2000):  # 20 s
        out = planner.tick(tool, velocity, k * P.period, [fixed])
        if out.done:
            break
        for _ in range(10):
            velocity = velocity + out.force / mass * 0.001
            tool = tool + velocity * 0.001
        assert np.linalg.norm(tool - fixed.centre) > fixed.radius + P.tool_radius, "never touches it"
    assert out.done


def test_a_passage_between_fixed_objects_that_the_tool_fits_is_taken_with_the_clearance_it_leaves():
    """The target inside a ring of fixed objects whose one passage is 7 cm wide (the tool 4 cm): with
    the full 2 cm clearance on both sides the passage was shut and the target looked shut in (random
    layouts 0 and 17); the clearance there is what the tool leaves free, 1.5 cm a side."""
    goal, radius, ring = np.array([0.5, 0.0]), 0.05, 0.15
    passage = 2.0 * math.asin((0.07 + 2 * radius) / (2 * ring))  # the angle the 7 cm passage takes
    angles = passage / 2 + np.arange(7) * (2 * math.pi - passage) / 6  # the others 2.3 cm: shut
    fixed = [ObjectBelief(i, goal + ring * np.array([math.cos(a), math.sin(a)]), radius, "fixed")
             for i, a in enumerate(angles)]
    planner = ReactivePlanner(P, goal[None, :], 0.005)
    tool, velocity, mass = goal + np.array([0.35, 0.05]), np.zeros(2), 3.0
    for k in range(3000):  # 30 s
        out = planner.tick(tool, velocity, k * P.period, fixed)
        if out.done:
            break
        for _ in range(10):
            velocity = velocity + out.force / mass * 0.001
            tool = tool + velocity * 0.001
        assert min(np.linalg.norm(tool - o.centre) - o.radius for o in fixed) > P.tool_radius, "never touches one"
    assert out.done


def test_a_push_keeps_its_displacement_when_the_pushed_objects_track_is_renamed():
    """Random layout 5: the track of an elastic object being pushed was dropped for a tick (a contact no
    object explains) and replaced by one with a new id; the push restarted there, Δx fell to 0 and with
    it the feed-forward K̂ Δx, and the tool held the spring at the attraction's 8 N for 53 s. The contact
    went on: Δx is counted from where it began."""
    def pushed(planner: ReactivePlanner, ids: tuple[int, int]) -> np.ndarray:
        spring = lambda i: ObjectBelief(i, np.array([0.60, 0.0]), 0.04, "elastic", 0.9, 300.0, 5.0, 0.0)
        planner.tick(np.array([0.50, 0.0]), np.zeros(2), 0.0, [spring(ids[0])],
                     Contact(np.array([0.52, 0.0]), X, 1.0, object_id=ids[0]))
        if ids[1] != ids[0]:  # the track dropped: the contact is unexplained for a tick
            planner.tick(np.array([0.51, 0.0]), np.zeros(2), 0.005, [], Contact(np.array([0.53, 0.0]), X, 3.0))
        return planner.tick(np.array([0.52, 0.0]), np.zeros(2), 0.01, [spring(ids[1])],
                            Contact(np.array([0.54, 0.0]), X, 6.0, object_id=ids[1])).force
    same = pushed(ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005), (1, 1))
    renamed = pushed(ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005), (1, 7))
    np.testing.assert_allclose(renamed, same)
    assert same[0] > P.attraction_gain * P.energy_radius + 300.0 * 0.02 - 0.5, "K̂ Δx on top of the attraction"


def test_an_operable_object_the_tool_does_not_advance_into_is_gone_round():
    """Random layout 5: an elastic object held at the attraction's 8 N, below push_force, the tool still
    for 53 s: neither through nor round. A push that gains less than 5 mm in push_stall_time is blocked."""
    spring = ObjectBelief(1, np.array([0.60, 0.0]), 0.04, "elastic", 0.9, math.nan, math.nan, math.nan)
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    touch = Contact(np.array([0.54, 0.0]), X, 8.0, object_id=1)
    for t in np.arange(0.0, P.push_stall_time - 0.1, 0.01):
        planner.tick(np.array([0.52, 0.0]), np.zeros(2), float(t), [spring], touch)
    assert planner.blocking == set(), "still pushing"
    for t in np.arange(P.push_stall_time - 0.1, P.push_stall_time + 0.2, 0.01):
        out = planner.tick(np.array([0.52, 0.0]), np.zeros(2), float(t), [spring], touch)
    assert planner.blocking == {1} and out.force @ X <= 1e-9, "blocked: held off, g* leads round it"
    moving = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    for k, t in enumerate(np.arange(0.0, 2 * P.push_stall_time, 0.01)):  # advancing 1 cm/s: a push
        moving.tick(np.array([0.52 + 0.01 * t, 0.0]), 0.01 * X, float(t), [spring], touch)
    assert moving.blocking == set()


def test_a_stalled_push_is_raised_until_the_object_gives_way_then_falls_back_at_the_same_rate():
    """Random layout 45: a movable object held 1 cm short of the target at 2 N (the attraction and K̂ Δx + Ĉ),
    which its friction and a neighbour's held back with 4.3 N, was given up as stalled. A push that has
    not advanced 5 mm for push_ramp_delay rises by push_ramp_rate per second, up to push_force; once the
    object gives way the raise falls at that rate, not in a tick (random layout 32: kept, it drove the
    tool after the object sliding off it)."""
    box = ObjectBelief(1, np.array([0.60, 0.0]), 0.04, "movable", 0.9, math.nan, math.nan, math.nan)
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    touch = Contact(np.array([0.54, 0.0]), X, 2.0, object_id=1)
    attraction = P.attraction_gain * P.energy_radius
    stall = P.push_ramp_delay + 1.5
    held = np.array([0.52, 0.0])
    pushes = {round(float(t), 2): float(planner.tick(held, np.zeros(2), float(t), [box], touch).force @ X)
              for t in np.arange(0.0, stall, 0.01)}  # held still
    assert pushes[P.push_ramp_delay] == pytest.approx(attraction, abs=0.01), "not raised before the delay"
    assert pushes[round(stall - 0.01, 2)] == pytest.approx(attraction + P.push_ramp_rate * 1.49, abs=0.02)
    moving = {round(float(t), 2): float(planner.tick(np.array([0.52 + 0.012 * (t - stall + 0.5), 0.0]), np.zeros(2),
                                                     float(t), [box], touch).force @ X)
              for t in np.arange(stall, stall + 2.0, 0.01)}  # giving way at 1.2 cm/s from ``stall``
    assert moving[round(stall, 2)] == pytest.approx(pushes[round(stall - 0.01, 2)], abs=0.05), "no drop in a tick"
    assert moving[round(stall + 0.5, 2)] == pytest.approx(attraction + P.push_ramp_rate * 1.0, abs=0.1)
    assert moving[round(stall + 1.9, 2)] == pytest.approx(attraction, abs=0.01), "back to the fit's push"
    assert planner.blocking == set()
    low = ReactivePlanner(replace(P, push_force=10.0), np.array([[0.8, 0.0]]), 0.005)
    capped = [low.tick(np.array([0.52, 0.0]), np.zeros(2), float(t), [box], touch).force @ X
              for t in np.arange(0.0, P.push_stall_time, 0.01)]
    assert max(capped) == pytest.approx(10.0), "push_force at most"


def test_a_wedged_tool_presses_the_unknown_object_beside_it_harder_until_the_skin_can_see_it():
    """Random layouts 72 and 52: the tool held still against an object it pressed, an unknown one 1–3 mm off
    pressed with ~0.1 N, under contact_force, never probed, for 29 s. Held within 2 mm for wedge_time with a
    contact, the cap towards the unknown object rises from touch_force by wedge_rate per second, up to
    wedge_touch_force; once the tool moves, it falls at that rate; without a contact it is not raised."""
    tool = np.array([0.5, 0.0])
    unknown = ObjectBelief(1, tool + [P.tool_radius + 0.002 + 0.03, 0.0], 0.03, "unknown")
    fixed = ObjectBelief(2, tool - [0.0, P.tool_radius + 0.04], 0.04, "fixed", 0.9, 1e5, 0.0, 0.0)
    below = Contact(tool - [0.0, P.tool_radius], np.array([0.0, -1.0]), 1.0, object_id=2)

    def pushes(planner: ReactivePlanner, times: np.ndarray, contact: Contact | None, speed: float = 0.0) -> dict:
        """F*·n towards the unknown object at each tick, the tool moving along +y at ``speed`` [m/s] from times[0]."""
        out = {}
        for t in times:
            at = tool + [0.0, speed * (t - times[0])]
            n = (unknown.centre - at) / np.linalg.norm(unknown.centre - at)
            force = planner.tick(at, np.zeros(2), float(t), [unknown, fixed], contact).force
            out[round(float(t), 2)] = float(force @ n)
        return out

    planner = ReactivePlanner(P, np.array([[0.7, 0.0]]), 0.005)
    held = pushes(planner, np.arange(0.0, 4.5, 0.01), below)
    assert held[round(P.wedge_time - 0.01, 2)] == pytest.approx(P.touch_force), "not raised before wedge_time"
    assert held[round(P.wedge_time + 1.0, 2)] == pytest.approx(P.touch_force + P.wedge_rate * 1.01, abs=1e-6)
    assert held[4.49] == pytest.approx(P.wedge_touch_force), "wedge_touch_force at most"
    assert max(held.values()) <= P.wedge_touch_force + 1e-9
    moving = pushes(planner, np.arange(4.5, 5.5, 0.01), below, speed=0.005)  # along the unknown object's outline
    freed = 4.5 + WEDGE_DISTANCE / 0.005  # 2 mm from where it was wedge_time before
    assert moving[round(freed - 0.02, 2)] == pytest.approx(P.wedge_touch_force, abs=1e-3), "held: still raised"
    assert moving[5.49] == pytest.approx(P.wedge_touch_force - P.wedge_rate * (5.49 - freed), abs=0.01), "falls"
    free = pushes(ReactivePlanner(P, np.array([[0.7, 0.0]]), 0.005), np.arange(0.0, 3.0, 0.01), None)
    assert max(free.values()) == pytest.approx(P.touch_force), "no contact: not raised"


def test_a_blocking_elastic_object_is_held_off_from_its_squeezed_outline_so_the_tool_may_squeeze_past_it():
    """Random layout 0: the tool 6.6 mm from an elastic object it pushed with push_force (blocking, K̂
    201 N/m), in a 3.7 cm gap (the tool: 4 cm) to an unknown neighbour it is about to push: the full
    disc's repulsion (clearance 2 cm) drove it back out of the gap with ~4 N; the disc squeezed by
    squeeze_force / K̂ (1.5 cm) is 2.1 cm off, beyond the clearance, and the tool is not driven off."""
    from dataclasses import replace

    elastic = ObjectBelief(1, np.array([0.5787, 0.1833]), 0.0486, "elastic", 0.9, 201.0, 10.0, 0.0)
    tool = np.array([0.608, 0.114])
    away = (tool - elastic.centre) / np.linalg.norm(tool - elastic.centre)
    goal = tool + 0.2 * np.array([-away[1], away[0]])  # the target along the outline: no drive off it

    def off(params: PlannerParams) -> float:
        planner = ReactivePlanner(params, goal[None, :], 0.005)
        planner.blocking.add(elastic.id)
        return float(planner.tick(tool, np.zeros(2), 0.0, [elastic]).force @ away)

    assert off(replace(P, squeeze_force=0.0)) > 3.0, "the full disc repels"
    assert abs(off(P)) < 1e-6, "the squeezed one does not"


def test_the_squeezed_disc_shrinks_by_the_give_under_the_squeeze_force_and_by_half_its_radius_at_most():
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    soft, stiff, unblocked = (ObjectBelief(i, np.array([0.5, 0.1 * i]), 0.04, "elastic", 0.9, stiffness=k)
                              for i, k in ((1, 10.0), (2, 600.0), (3, 600.0)))
    fixed, movable = ObjectBelief(4, np.zeros(2), 0.04, "fixed"), ObjectBelief(5, np.ones(2), 0.04, "movable")
    planner.blocking |= {1, 2, 4, 5}
    radii = [o.radius for o in planner._squeezed([soft, stiff, unblocked, fixed, movable])]
    assert radii == pytest.approx([0.02, 0.04 - P.squeeze_force / 600.0, 0.04, 0.04, 0.04])


def test_a_probe_does_not_carry_the_tool_into_an_unknown_neighbour_faster_than_its_approach_allows():
    """Random layout 26: probing an object that gives way, the tool followed it and slid into the
    unknown object beside it at 3.4 cm/s, a first touch of 6.8 N. The probe's force now brakes the
    tool's speed towards the neighbour down to its v_lim, and is capped along it."""
    probed = ObjectBelief(1, np.array([0.56, 0.0]), 0.04, "unknown")
    neighbour = ObjectBelief(2, np.array([0.5, 0.065]), 0.04, "unknown")  # gap 5 mm, straight up
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    tool, up = np.array([0.5, 0.0]), np.array([0.0, 1.0])
    touch = Contact(np.array([0.52, 0.0]), X, 1.0, object_id=1)
    out = planner.tick(tool, 0.03 * up, 0.0, [probed, neighbour], touch)
    assert out.intent == PERCEIVE
    v_lim = approach_speed_limit(0.005, CRUISE, P.safe_speed, P.approach_deceleration, P.creep_gap)
    assert out.force @ up <= -P.max_damping * (0.03 - v_lim) + 1e-6, "braked towards the neighbour"
    alone = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005).tick(tool, 0.03 * up, 0.0, [probed], touch)
    assert alone.force @ up > -P.max_damping * (0.03 - v_lim) / 2, "without it, the probe alone does not brake"


def test_a_probed_springs_reaction_towards_an_unknown_neighbour_is_held_back():
    """Random layout 21: an elastic object pressed with 4 N, its contact turned as the tool slid round
    it, pushed the tool at its unknown neighbour; the probe's caps bounded only its own push along
    its line, and the tool hit the neighbour at 4.5 cm/s (2.6 N). The reaction's push towards the
    neighbour now tightens its cap."""
    tool, up = np.array([0.5, 0.0]), np.array([0.0, 1.0])
    neighbour = ObjectBelief(2, np.array([0.5, 0.061]), 0.04, "unknown")  # gap 1 mm, straight up
    planner = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    probed = ObjectBelief(1, np.array([0.56, 0.0]), 0.04, "unknown")
    planner.tick(tool, np.zeros(2), 0.0, [probed, neighbour], Contact(np.array([0.52, 0.0]), X, 1.0, object_id=1))
    turned = np.array([0.79, -0.62]) / np.linalg.norm([0.79, -0.62])  # the contact, 1.5 s on
    probed = ObjectBelief(1, tool + 0.06 * turned, 0.04, "unknown")
    out = planner.tick(tool, np.zeros(2), 1.5, [probed, neighbour], Contact(tool + 0.02 * turned, turned, 4.0, object_id=1))
    assert out.intent == PERCEIVE
    reaction_up = float((-4.0 * turned) @ up)  # 2.5 N towards the neighbour
    assert out.force @ up <= P.touch_force - reaction_up + 1e-6, "F* holds the tool back against the reaction"


def test_an_unknown_object_beside_the_way_is_passed_not_pressed_and_one_in_the_way_is_touched():
    """Random layout 33: passing an unknown object at the 1 mm creep gap at 3 cm/s, the touch force
    pressed the tool onto it: a 10 ms graze at 0.2 N, too short to classify it. Beside the way to g*
    it is now a wall; in the way, it is pressed with the touch force as before."""
    tool, up = np.array([0.5, 0.0]), np.array([0.0, 1.0])
    beside = ObjectBelief(1, np.array([0.5 - 0.061, 0.0]), 0.04, "unknown")  # 1 mm gap, to the left
    out = ReactivePlanner(P, np.array([[0.45, 0.3]]), 0.005).tick(tool, 0.03 * up, 0.0, [beside])
    assert out.force @ np.array([-1.0, 0.0]) <= 1e-9, "the target up and a little left: passed"
    ahead = ObjectBelief(1, np.array([0.5, 0.061]), 0.04, "unknown")  # 1 mm gap, straight ahead
    out = ReactivePlanner(P, np.array([[0.5, 0.3]]), 0.005).tick(tool, np.zeros(2), 0.0, [ahead])
    assert out.force @ up == pytest.approx(P.touch_force, abs=0.05), "in the way: touched"


def test_a_dip_of_the_skins_force_does_not_loosen_the_cap_towards_a_neighbour_and_a_lost_contact_forgets():
    """Random layout 46: pushing an elastic object with 5 N, the skin's force dipped to 2.9 N for a frame
    every third tick; the cap towards the unknown neighbour beside it loosened with each dip and F*
    pressed the tool onto it at 4.7 N. The reaction is held at its peak for ``reaction_hold``, while
    the contact lasts."""
    tool, up = np.array([0.5, 0.0]), np.array([0.0, 1.0])
    turned = np.array([0.82, -0.57]) / np.linalg.norm([0.82, -0.57])  # the pushed object, down and ahead
    pushed = ObjectBelief(1, tool + 0.06 * turned, 0.04, "elastic", 0.9, 600.0, 5.0, 0.0)
    neighbour = ObjectBelief(2, np.array([0.5, 0.061]), 0.04, "unknown")  # gap 1 mm, straight up
    objects = [pushed, neighbour]

    def press(planner: ReactivePlanner, time: float, force: float) -> float:
        contact = Contact(tool + 0.02 * turned, turned, force, object_id=1)
        return float(planner.tick(tool, np.zeros(2), time, objects, contact).force @ up)

    held = ReactivePlanner(P, np.array([[0.8, 0.2]]), 0.005)
    press(held, 0.0, 5.0)
    dip = press(held, 0.01, 2.9)
    assert dip <= P.touch_force - float((-5.0 * turned) @ up) + 1e-6, "held at the 5 N reaction's push"
    fresh = press(ReactivePlanner(P, np.array([[0.8, 0.2]]), 0.005), 0.01, 2.9)
    assert fresh > dip + 1.0, "a 2.9 N reaction of its own allows more"
    assert press(held, 0.01 + P.reaction_hold + 0.01, 2.9) == pytest.approx(fresh, abs=1e-6), "the peak forgotten"
    held.tick(tool, np.zeros(2), 0.2, objects, None)  # the contact lost: forgotten at once
    assert press(held, 0.21, 2.9) == pytest.approx(fresh, abs=1e-6)


def test_the_viscous_fields_force_is_continuous_in_the_drive():
    """Random layout 46: an unknown object's f_i = F·n_i crossed 0 every third tick, its bound on the
    joint projection fell from its cap to 0, and F* jumped by 11.4 N at 33 Hz. A drive of 8 N turned
    through 360° in 0.05° steps (7 mN each), three objects round the tool: each step of F* is as small,
    and the caps hold."""
    angles = np.radians([0.0, 70.0, -140.0])
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    limits = np.array([P.safe_speed, 0.045, 0.02])  # at contact, in ε, nearer
    turns = np.linspace(0.0, 2.0 * np.pi, 7201)
    forces = np.array([limit_towards(8.0 * np.array([np.cos(t), np.sin(t)]), np.zeros(2), directions, limits,
                                     P.viscous_gain, P.max_damping, P.touch_force) for t in turns])
    steps = np.linalg.norm(np.diff(forces, axis=0), axis=1)
    assert steps.max() < 0.05, f"F* jumps by {steps.max():.2f} N at {np.degrees(turns[steps.argmax()]):.1f}°"
    caps = np.maximum(P.max_damping * limits, P.touch_force)
    assert np.all(forces @ directions.T <= caps + 1e-9)


def test_an_object_the_skin_sees_rise_above_the_flange_is_met_by_the_wrist_not_the_probe():
    """three_objects: a 20 cm fixed object was first touched by the wrist (4 cm about the probe's axis)
    at 9.5 N, the probe 2 cm short of the creep. A wrist taxel's point 18 cm up on its outline widens
    its disc by wrist_radius − tool_radius, for good: the tool slows to the creep 2 cm earlier."""
    post = ObjectBelief(1, np.array([0.60, 0.0]), 0.05, "unknown")
    wrist_taxel = TaxelReading(stamp=0.0, sequence=0, ids=np.arange(1), positions=np.array([[0.50, 0.0, 0.18]]),
                               normals=np.array([[1.0, 0.0, 0.0]]), proximity=np.array([0.05]), force=np.zeros(1),
                               status=np.full(1, STATUS_VALID, dtype=np.uint8))
    surface = reading_surface(wrist_taxel, [post], 0.0, 0.02, P.wrist_height)
    np.testing.assert_allclose(surface.raised, [[0.55, 0.0]], atol=1e-9)
    assert surface.unexplained.shape == (0, 2), "on the post's outline"
    tool = np.array([0.50, 0.0])  # the wrist 1 cm from the post, the probe 3 cm
    cruising = CRUISE * X
    probe_only = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    wrist = ReactivePlanner(P, np.array([[0.8, 0.0]]), 0.005)
    assert wrist.tick(tool, cruising, 0.0, [post], raised=surface.raised).force[0] \
        < probe_only.tick(tool, cruising, 0.0, [post]).force[0] - 1.0, "braking for the wrist's 1 cm gap"
    later = wrist.tick(tool, cruising, 0.01, [post]).force
    assert later[0] == pytest.approx(wrist.tick(tool, cruising, 0.02, [post], raised=surface.raised).force[0])
    assert wrist.raised == {1} and later[0] < probe_only.tick(tool, cruising, 0.01, [post]).force[0] - 1.0, \
        "once seen raised, always widened"


def test_a_fixed_object_in_contact_is_never_pressed_with_its_own_reaction():
    """Random layout 28: the tool, squeezed between an elastic object and a fixed one, met the fixed one
    at 26 N. Its reaction loosened its wall's bound (F* + F_ext never into a wall) to what the skin
    read there, held at its peak: F* pressed it at 29 N for 0.8 s, 48 N on it. A fixed object pushes
    back only with the tool's own push: F* does not press it, whatever the skin reads."""
    fixed = post("fixed")  # (0.56, 0), radius 0.04
    elastic = ObjectBelief(2, np.array([0.44, 0.0]), 0.04, "elastic", 0.9, 300.0, 5.0, 0.0)  # behind the tool
    tool = np.array([0.50, 0.004])  # touching both
    planner = ReactivePlanner(P, np.array([[0.80, 0.03]]), 0.005)
    for k, force in enumerate((5.0, 26.0, 37.0, 30.0)):
        touch = Contact(np.array([0.52, 0.004]), X, force, object_id=1)
        out = planner.tick(tool, np.zeros(2), 0.01 * k, [fixed, elastic], touch)
        assert out.force @ X <= 1e-9, f"F* = {out.force} presses the fixed object, skin {force} N"


def test_the_skin_contact_is_one_per_object_pressed_the_strongest_first():
    """A tool between two objects: each object's taxels give its own contact, not one mixed of both."""
    right, left = post(), ObjectBelief(2, np.array([0.44, 0.0]), 0.04)  # the tool at 0.50 touches both
    positions = np.array([[0.52, 0.0, 0.05], [0.52, 0.005, 0.05], [0.48, 0.0, 0.05]])
    normals = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    contact = skin_contact(positions, normals, np.array([0.25, 0.25, 3.0]), [right, left], 0.02, 0.2)
    assert contact.object_id == 2 and contact.force == 3.0
    np.testing.assert_allclose(contact.direction, [-1.0, 0.0])
    (other,) = contact.others
    assert other.object_id == 1 and other.force == 0.5 and contact.total_force == 3.5
    np.testing.assert_allclose(other.direction, [1.0, 0.0])
    np.testing.assert_allclose(other.point, [0.52, 0.0025])


def test_a_push_is_not_raised_by_the_caps_its_own_reaction_tightens():
    """Random layout 9: an elastic object pushed along n, an unknown neighbour nearly opposite. Its
    cap, tightened by the pushed object's reaction, was met by pushing harder, which raised the
    reaction: 12.6 N, the tool 1 mm off the neighbour. The push is held at most at the neighbour's
    cap over −n·n_i, so its reaction never presses the tool towards the neighbour past its cap."""
    n = np.array([-0.56, 0.83]) / np.hypot(0.56, 0.83)  # into the pushed object
    neighbour = np.array([0.99, -0.1]) / np.hypot(0.99, 0.1)
    cap = max(P.max_damping * P.safe_speed, P.touch_force)
    most = cap / -(n @ neighbour)
    drive, reaction = 8.0 * n + np.array([0.0, 2.0]), -8.0 * n
    raised = limit_towards(drive, np.zeros(2), neighbour, P.safe_speed, P.viscous_gain, P.max_damping,
                           P.touch_force, reaction)
    assert raised @ n > 8.5, "without the ceiling the cap is met by pushing harder"
    held = limit_towards(drive, np.zeros(2), neighbour, P.safe_speed, P.viscous_gain, P.max_damping,
                         P.touch_force, reaction, push=(n, 8.0))
    assert held @ n == pytest.approx(most) and held @ neighbour <= cap - reaction @ neighbour + 1e-9
    rows, bounds = push_ceiling((n, 8.0), -neighbour[None, :], np.array([cap]))
    assert bounds[0] == 8.0, "a neighbour behind the pushed object does not bound the push"
    np.testing.assert_allclose(rows, [n])
    assert holding_off(drive, np.empty((0, 2)), None, (n, 3.0)) @ n == pytest.approx(3.0)


def test_the_reaction_of_a_fixed_object_touched_beside_an_elastic_one_is_not_taken():
    """The tool between an elastic object and a fixed one, the target beyond the fixed one: F_ext is
    the elastic one's push only (the fixed one returns the tool's own), so F* does not press the
    fixed one, though the skin presses it harder than the elastic one."""
    fixed = post("fixed")  # (0.56, 0), radius 0.04
    elastic = ObjectBelief(2, np.array([0.44, 0.0]), 0.04, "elastic", 0.9, 300.0, 5.0, 0.0)
    tool = np.array([0.50, 0.0])
    planner = ReactivePlanner(P, np.array([[0.80, 0.03]]), 0.005)
    on_elastic = Contact(np.array([0.48, 0.0]), -X, 6.0, object_id=2)
    for k in range(3):
        touch = Contact(np.array([0.52, 0.0]), X, 26.0, object_id=1, others=(on_elastic,))
        out = planner.tick(tool, np.zeros(2), 0.01 * k, [fixed, elastic], touch)
        assert out.force @ X <= 1e-9, f"F* = {out.force} presses the fixed object"
        assert out.contact_force == 32.0 and out.object_id == 1


def test_a_reaction_held_from_an_object_now_read_fixed_is_dropped():
    """Random layout 63: a probe pressed an unknown object, and the next ticks read it fixed. The
    reaction held at its peak for reaction_hold was the probe's, the object's push-back included:
    it loosened the fixed object's wall, and the tool stayed on it. The held readings are summed
    again each tick, without the objects not pushed now. (Its outline 2 mm off, within the creep
    gap, its clearance 0: g* round it lies 46° off the contact, and the attraction presses it.)"""
    tool = np.array([0.50, 0.0])
    planner = ReactivePlanner(replace(P, clearance=0.0), np.array([[0.80, 0.03]]), 0.005)
    touch = Contact(np.array([0.52, 0.0]), X, 5.0, object_id=1)
    unknown = ObjectBelief(1, np.array([0.56, 0.0]), 0.038)
    assert planner.tick(tool, np.zeros(2), 0.0, [unknown], touch).intent == PERCEIVE
    fixed = ObjectBelief(1, np.array([0.56, 0.0]), 0.038, "fixed", 0.9, 1e5, 0.0, 0.0)
    for k in range(1, 4):
        out = planner.tick(tool, np.zeros(2), 0.01 * k, [fixed], touch)
        assert out.force @ X <= 1e-9, f"F* = {out.force} presses the object read fixed at tick {k}"
        assert out.force @ (out.local_target - tool) / np.linalg.norm(out.local_target - tool) > 1.0, "round it"


def test_a_push_goes_on_while_the_skin_presses_a_fixed_object_behind_the_tool_harder():
    """Random layout 63: the tool pushed a movable object with a fixed one behind it, and the skin's
    strongest contact went from one to the other and back. On the fixed one the push stopped, the
    movable object was met as one not in contact (5 N), and F* jumped by 9 N each time. The push goes
    on on the movable object, bounded by the wall behind (``fields.push_ceiling``), whichever is strongest."""
    tool = np.array([0.5, 0.0])
    fixed = ObjectBelief(1, np.array([0.5, 0.06]), 0.04, "fixed", 0.9, 1e5, 0.0, 0.0)
    movable = ObjectBelief(2, np.array([0.5, -0.06]), 0.04, "movable", 0.9, 0.0, 5.0, 2.0)
    on_fixed = Contact(np.array([0.5, 0.02]), np.array([0.0, 1.0]), 0.87, object_id=1)
    on_movable = Contact(np.array([0.5, -0.02]), np.array([0.0, -1.0]), 0.85, object_id=2)
    planner = ReactivePlanner(P, np.array([[0.8, -0.05]]), 0.005)
    pushes = []
    for k in range(8):
        strongest = replace(on_fixed, others=(on_movable,)) if k % 2 else replace(on_movable, others=(on_fixed,))
        out = planner.tick(tool, np.zeros(2), 0.01 * k, [fixed, movable], strongest)
        pushes.append(float(out.force @ on_movable.direction))
        assert out.object_id == strongest.object_id, "the output names the skin's strongest contact"
    assert max(pushes) - min(pushes) < 0.05, f"the push along n switches: {np.round(pushes, 2)}"
    assert max(pushes) <= P.touch_force + 1e-6, "its reaction presses the fixed object behind at most with touch_force"


def test_the_next_goal_on_the_same_beliefs_is_planned_with_its_own_clearances():
    """``_layout`` keeps its clearances while the same discs and marks come back with the same goal. The
    first target reached, the second, 5 mm off a fixed object, shrinks that object's clearance: the tool
    3 mm from it is drawn to it, not held off by the first target's 2 cm clearance."""
    fixed = ObjectBelief(1, np.array([0.6, 0.0]), 0.04, "fixed", 0.9, 1e5, 0.0, 0.0)
    second = np.array([0.6, 0.04 + P.tool_radius + 0.005])
    planner = ReactivePlanner(P, np.array([[0.45, 0.15], second]), 0.005)
    objects = [fixed]
    planner.tick(np.array([0.45, 0.2]), np.zeros(2), 0.0, objects)
    assert planner.tick(np.array([0.45, 0.15]), np.zeros(2), 0.01, objects).active_target == 1
    tool = second + [0.0, 0.003]
    force = planner.tick(tool, np.zeros(2), 0.02, objects).force
    assert force @ (second - tool) / 0.003 == pytest.approx(P.attraction_gain * 0.003), f"F* = {force}: held off"
