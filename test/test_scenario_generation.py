"""Shipped clutter scenarios and the random layout generator (imp_ros.core.scenario_generation):
the objects stand where each scenario says, the walled-in targets have no collision-free path but
become reachable once the movable objects are pushed away, and the random layouts are seeded,
never overlapping, mixed in kind, mostly solvable and loadable in PyBullet. ROS-free, a few seconds.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml

from imp_ros import paths
from imp_ros.core.control.inverse_kinematics import home_joint_positions
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.scenario import Scenario, load_scenario
from imp_ros.core.scenario_generation import (
    CLEARANCE,
    MAX_OBJECTS,
    GenerationError,
    collision_free,
    random_scenario,
    random_scenario_mapping,
    scenario_properties,
    solvable,
)
from imp_ros.sim.world import SimWorld

ROBOT = load_robot_config()
HOME = np.array(ROBOT.home_xy)  # m, (0.40, 0.0)
TOOL = ROBOT.tool.radius  # m, 0.02
SCENARIO_DIR = paths.repo_root() / "config" / "scenarios"
ON_LINE = ("movable_on_line", "fixed_on_line", "elastic_on_line")
WALLED = ("wall_with_gap", "cabinet")  # a way only through operable objects, or a long one round
SEEDS = range(200)


def shipped(name: str) -> Scenario:
    return load_scenario(SCENARIO_DIR / f"{name}.yaml", ROBOT.reach)


def without(scenario: Scenario, name: str) -> Scenario:
    """``scenario`` with the object ``name`` taken away (pushed out of the way)."""
    return dataclasses.replace(scenario, objects=tuple(o for o in scenario.objects if o.name != name))


@pytest.fixture(scope="module")
def generated() -> list[tuple[Scenario, object]]:
    """(scenario, properties) of every seed in SEEDS."""
    return [(s, scenario_properties(s, ROBOT)) for s in (random_scenario(seed, robot=ROBOT) for seed in SEEDS)]


# --- the shipped scenarios --------------------------------------------------------------------


@pytest.mark.parametrize("name", ON_LINE + WALLED)
def test_shipped_clutter_scenario_validates_below_the_wrist_and_clear_of_the_start(name: str):
    path = SCENARIO_DIR / f"{name}.yaml"
    raw = yaml.safe_load(path.read_text())
    scenario = shipped(name)
    assert scenario.name == name and raw.get("description")
    assert path.read_text().startswith("# ")
    assert 90 <= scenario.time_limit <= 180
    assert scenario.objects and all(o.height == pytest.approx(0.10) for o in scenario.objects)
    assert scenario_properties(scenario, ROBOT).start_clearance > 0


@pytest.mark.parametrize("name", ON_LINE)
def test_line_scenario_has_its_one_object_on_the_segment_from_home_to_the_target(name: str):
    scenario = shipped(name)
    (obj,), (target,) = scenario.objects, scenario.targets
    assert obj.kind == name.split("_")[0]
    along = np.array(target) - HOME
    t = float(np.dot(np.array([obj.x, obj.y]) - HOME, along) / np.dot(along, along))
    assert scenario_properties(scenario, ROBOT).path_distances[obj.name] == pytest.approx(0.0, abs=1e-9)
    assert 0.0 < t < 1.0
    assert math.dist((obj.x, obj.y), target) > obj.radius + TOOL + scenario.target_tolerance  # target behind it


def test_fixed_on_line_is_solved_by_going_round_the_post():
    scenario = shipped("fixed_on_line")
    assert solvable(scenario, ROBOT) and collision_free(scenario, ROBOT)


def test_the_cabinets_target_has_no_collision_free_path_but_is_solvable():
    name = "cabinet"
    scenario = shipped(name)
    assert not collision_free(scenario, ROBOT)
    assert solvable(scenario, ROBOT)
    assert not solvable(dataclasses.replace(
        scenario, objects=tuple(dataclasses.replace(o, kind="fixed", stiffness=None, damping=None)
                                for o in scenario.objects)), ROBOT)


@pytest.mark.parametrize(("name", "door"), [("wall_with_gap", "door"), ("cabinet", "door_movable")])
def test_pushing_the_movable_door_away_opens_a_path(name: str, door: str):
    scenario = shipped(name)
    assert next(o for o in scenario.objects if o.name == door).kind == "movable"
    opened = without(scenario, door)
    assert collision_free(opened, ROBOT)
    assert scenario_properties(opened, ROBOT).free_area > scenario_properties(scenario, ROBOT).free_area


def test_wall_with_gap_is_two_fixed_and_one_movable_nearly_touching_across_the_straight_way():
    scenario = shipped("wall_with_gap")
    assert Counter(o.kind for o in scenario.objects) == {"fixed": 2, "movable": 1}
    properties = scenario_properties(scenario, ROBOT)
    assert properties.min_object_gap < 2 * TOOL
    assert properties.path_distances["door"] < next(o.radius for o in scenario.objects if o.name == "door")


def test_cabinet_mixes_kinds_round_the_target():
    kinds = Counter(o.kind for o in shipped("cabinet").objects)
    assert kinds["fixed"] >= 3 and kinds["movable"] >= 1 and kinds["elastic"] >= 1


# --- the generator ----------------------------------------------------------------------------


def test_same_seed_gives_the_same_scenario_and_other_seeds_differ():
    assert random_scenario(7, robot=ROBOT) == random_scenario(7, robot=ROBOT)
    assert random_scenario(7, 4, robot=ROBOT) == random_scenario(7, 4, robot=ROBOT)
    layouts = {(s.objects, s.targets) for s in (random_scenario(seed, robot=ROBOT) for seed in range(50))}
    assert len(layouts) == 50


def test_random_scenario_written_as_yaml_loads_back_unchanged(tmp_path: Path):
    path = tmp_path / "random_3.yaml"
    path.write_text(yaml.safe_dump(random_scenario_mapping(3, robot=ROBOT), sort_keys=False))
    assert load_scenario(path, ROBOT.reach) == random_scenario(3, robot=ROBOT)


@pytest.mark.parametrize("count", range(1, MAX_OBJECTS + 1))
def test_object_count_is_the_one_asked_for(count: int):
    assert len(random_scenario(11, count, robot=ROBOT).objects) == count


@pytest.mark.parametrize("count", [0, 7, 2.0, True])
def test_object_count_out_of_range_is_refused(count: object):
    with pytest.raises(GenerationError, match="objects"):
        random_scenario(0, count, robot=ROBOT)  # type: ignore[arg-type]


def test_random_objects_never_overlap_each_other_the_start_or_the_targets(generated):
    for scenario, props in generated:
        assert props.min_object_gap >= CLEARANCE - 1e-9, scenario.name
        assert props.start_clearance >= CLEARANCE - 1e-9, scenario.name
        for o in scenario.objects:
            for target in scenario.targets:
                assert math.dist((o.x, o.y), target) >= o.radius + TOOL + scenario.target_tolerance, scenario.name
        assert 1 <= props.objects <= MAX_OBJECTS and props.targets in (1, 2)


def test_random_kinds_are_mixed_over_the_seeds(generated):
    kinds = Counter()
    for _, props in generated:
        kinds.update(props.kinds)
    total = sum(kinds.values())
    assert all(kinds[k] / total > 0.25 for k in ("fixed", "movable", "elastic")), kinds
    ratios = {props.fixed_ratio for _, props in generated}
    assert 0.0 in ratios and 1.0 in ratios and any(0 < r < 1 for r in ratios)


def test_random_objects_stand_mostly_on_the_way_to_the_targets(generated):
    distances = [d for _, props in generated for d in props.path_distances.values()]
    near = np.mean(np.array(distances) < 0.10)
    assert near > 0.6, f"{near:.0%} of the objects within 0.10 m of the straight path"


def test_most_random_scenarios_are_solvable_and_some_need_pushing(generated, record_property):
    solvable_share = np.mean([props.solvable for _, props in generated])
    walled_in = np.mean([not props.collision_free for _, props in generated])
    record_property("solvable_share", float(solvable_share))
    record_property("not_collision_free_share", float(walled_in))
    print(f"\n{len(generated)} seeds: {solvable_share:.1%} solvable, {walled_in:.1%} without a collision-free path")
    assert solvable_share >= 0.9
    assert walled_in >= 0.05
    assert all(props.solvable for _, props in generated if props.collision_free)


def test_walled_in_random_scenario_needs_its_movable_objects(generated):
    scenario = next(s for s, props in generated if not props.collision_free and props.kinds["fixed"] < props.objects)
    all_fixed = dataclasses.replace(scenario, objects=tuple(
        dataclasses.replace(o, kind="fixed", stiffness=None, damping=None) for o in scenario.objects))
    assert solvable(scenario, ROBOT) and not solvable(all_fixed, ROBOT)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_scenario_loads_in_pybullet(seed: int):
    scenario = random_scenario(seed, robot=ROBOT)
    world = SimWorld(scenario, ROBOT.tool, home_joint_positions(RobotModel(ROBOT.tool), ROBOT, scenario.table.height))
    try:
        world.engage_brakes()
        world.step(100)  # 0.1 s: nothing touches, so nothing moves
        states = world.object_states()
        assert states.names == tuple(o.name for o in scenario.objects)
        expected = [(o.x, o.y, scenario.table.height + o.height / 2) for o in scenario.objects]
        np.testing.assert_allclose(states.positions, expected, atol=1e-3)
        tip, _ = world.tool_pose()
        np.testing.assert_allclose(tip[:2], HOME, atol=1e-3)
    finally:
        world.close()


def test_no_object_stands_where_the_arms_base_and_lower_links_are(generated):
    for scenario, _ in generated:
        for o in scenario.objects:
            assert math.hypot(o.x, o.y) - o.radius >= ROBOT.reach.min_radius, (scenario.name, o)
