"""Objects from the skin's proximity: surface points (proximity_points.py) and, in the simulator, the tracker.

In-process, no ROS: the arm is teleported (tool-down IK) along a path past cylinders in a SimWorld, the
SimulatedSkin's readings become surface points, the ObjectTracker turns them into circles, which
must match the scenario's cylinders.
"""

from __future__ import annotations

import numpy as np
import pytest

from imp_ros.core.control.inverse_kinematics import home_joint_positions, solve_tool_down
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.scenario import parse_scenario
from imp_ros.core.skin.calibration import default_calibration_path, load_calibration
from imp_ros.core.skin.layout import default_layout_path, load_layout
from imp_ros.core.skin.taxel_stream import STATUS_NEAR, STATUS_VALID
from imp_ros.core.understanding.object_tracker import ObjectTracker
from imp_ros.core.understanding.proximity_points import ProximityInputError, surface_points
from imp_ros.sim.skin import SimulatedSkin, SkinNoise
from imp_ros.sim.world import SimWorld

CONFIG = load_robot_config()
ROBOT = RobotModel(CONFIG.tool)
LAYOUT = load_layout(default_layout_path())
CALIBRATION = load_calibration(default_calibration_path())
PERIOD = 0.02  # s between readings (0.2 m/s at the 4 mm path step)
STEP = 0.004  # m along the path between readings
FLICKER = 0.2  # probability that the flickering taxel reads a phantom surface


# --- surface points: pure -----------------------------------------------------------------------
def test_a_hit_is_the_taxel_position_plus_proximity_along_its_normal():
    positions = np.array([[0.4, 0.0, 0.05], [0.4, 0.0, 0.05]])
    normals = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(np.pi / 6), 0.5]])  # level; 30° up
    found = surface_points(positions, normals, np.array([0.03, 0.02]), z_table=0.0)
    np.testing.assert_allclose(found.points, [[0.43, 0.0], [0.4, 0.02 * np.cos(np.pi / 6)]])
    np.testing.assert_allclose(found.heights, [0.05, 0.06])
    np.testing.assert_array_equal(found.taxels, [0, 1])


def test_table_hits_steep_rays_and_invalid_readings_are_rejected_and_counted():
    down = np.array([0.0, 0.0, -1.0])
    slanted_down = np.array([0.8, 0.0, -0.6])  # 37° below horizontal: not steep, but it meets the table
    positions = np.tile([0.5, 0.1, 0.03], (7, 1))
    normals = np.array([down, slanted_down, [1.0, 0.0, 0.0], [0.0, 0.6, -0.8], [1.0, 0.0, 0.0],
                        [1.0, 0.0, 0.0], [np.nan, 0.0, 0.0]])
    proximity = np.array([0.03, 0.05, np.inf, 0.02, np.nan, -0.01, 0.02])
    found = surface_points(positions, normals, proximity, z_table=0.0)
    assert len(found.points) == 0
    assert (found.table, found.steep, found.invalid) == (2, 1, 3)


def test_taxels_marked_not_valid_give_no_points():
    positions = np.tile([0.4, 0.0, 0.05], (3, 1))
    normals = np.tile([1.0, 0.0, 0.0], (3, 1))
    status = np.array([STATUS_VALID | STATUS_NEAR, STATUS_NEAR, 0], dtype=np.uint8)  # the last: a stale reading's
    found = surface_points(positions, normals, np.full(3, 0.03), 0.0, valid=(status & STATUS_VALID) > 0)
    np.testing.assert_array_equal(found.taxels, [0])
    assert found.invalid == 2


def test_the_table_plane_is_the_given_height():
    positions, normals = np.array([[0.5, 0.0, 0.83]]), np.array([[0.0, 0.0, -1.0]])
    assert surface_points(positions, normals, np.array([0.03]), z_table=0.8).table == 1
    slanted = np.array([[0.8, 0.0, -0.6]])
    assert len(surface_points(positions, slanted, np.array([0.03]), z_table=0.8).points) == 1  # 1.2 cm above it
    assert surface_points(positions, slanted, np.array([0.03]), z_table=0.81).table == 1


@pytest.mark.parametrize("positions, normals, proximity, z_table, valid", [
    (np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(4), 0.0, None),
    (np.zeros((3, 2)), np.zeros((3, 3)), np.zeros(3), 0.0, None),
    (np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 1)), 0.0, None),
    (np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(3), np.nan, None),
    (np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(3), 0.0, np.ones(2, dtype=bool)),
])
def test_surface_points_refuse_arrays_that_do_not_match(positions, normals, proximity, z_table, valid):
    with pytest.raises(ProximityInputError):
        surface_points(positions, normals, proximity, z_table, valid)


# --- in the simulator ---------------------------------------------------------------------------
def polyline(waypoints: list[tuple[float, float]], step: float = STEP) -> np.ndarray:
    """Points [m] every ``step`` along the waypoints (x, y)."""
    corners = np.array(waypoints)
    parts = [a + (b - a) * u[:, None] for a, b in zip(corners[:-1], corners[1:])
             for u in [np.linspace(0.0, 1.0, max(2, int(np.linalg.norm(b - a) / step)), endpoint=False)]]
    return np.vstack(parts)


def sweep(objects: list[dict], waypoints: list[tuple[float, float]], flicker_taxel: int | None = None,
          dead_taxel: int | None = None):
    """Teleport the tool along the path past the objects; feed every reading's surface points to a tracker.
    Returns the tracker and, per reading, the tracks it returned."""
    spec = parse_scenario({"objects": objects, "targets": [[0.4, 0.0]]}, CONFIG.reach, "objects_from_skin")
    path = polyline(waypoints)
    for obj in spec.objects:  # the tool passes, it does not touch
        clearance = np.linalg.norm(path - [obj.x, obj.y], axis=1) - obj.radius - CONFIG.tool.radius
        assert clearance.min() > 0.01, obj.name
    world = SimWorld(spec, CONFIG.tool, home_joint_positions(ROBOT, CONFIG, spec.table.height))
    skin = SimulatedSkin(world, LAYOUT, CALIBRATION, SkinNoise(), seed=1)
    rng = np.random.default_rng(2)
    tracker, history = ObjectTracker(), []
    q = home_joint_positions(ROBOT, CONFIG, spec.table.height)
    try:
        for i, (x, y) in enumerate(path):
            q = solve_tool_down(ROBOT, np.array([x, y, spec.table.height + CONFIG.tool_height]), 0.0, q)
            world.reset_robot(q)
            proximity, _ = skin.readings()
            positions, normals = skin.world_taxels()
            if flicker_taxel is not None and rng.random() < FLICKER:
                proximity[flicker_taxel] = rng.uniform(0.005, 0.1)
            if dead_taxel is not None:
                proximity[dead_taxel] = np.nan
            found = surface_points(positions, normals, proximity, spec.table.height)
            history.append((found, tracker.update(i * PERIOD, found.points)))
    finally:
        world.close()
    return spec, tracker, history


def matched(spec, tracks) -> dict[str, list[int]]:
    """Ids of the tracks whose centre is within 2 cm of each object's."""
    return {o.name: [t.id for t in tracks if np.hypot(t.centre[0] - o.x, t.centre[1] - o.y) < 0.02]
            for o in spec.objects}


def test_cylinders_of_three_radii_are_found_once_each_within_1_cm_with_stable_ids():
    objects = [dict(name="small", kind="fixed", x=0.50, y=0.16, radius=0.03, height=0.12),
               dict(name="medium", kind="fixed", x=0.52, y=-0.12, radius=0.05, height=0.15),
               dict(name="large", kind="movable", x=0.66, y=0.04, radius=0.07, height=0.20)]
    waypoints = [(0.40, 0.30), (0.40, -0.24), (0.61, -0.22), (0.61, -0.07), (0.55, 0.02), (0.58, 0.17), (0.74, 0.16)]
    side = np.flatnonzero((np.array(LAYOUT.links) == "tool") & (np.abs(LAYOUT.normals[:, 2]) < 0.5))
    spec, tracker, history = sweep(objects, waypoints, flicker_taxel=int(side[3]), dead_taxel=int(side[20]))
    tracks = history[-1][1]
    assert len(tracks) == 3, tracks  # not the table, not the flicker
    for obj in spec.objects:
        (track,) = (t for t in tracks if np.hypot(t.centre[0] - obj.x, t.centre[1] - obj.y) < 0.02)
        assert np.hypot(track.centre[0] - obj.x, track.centre[1] - obj.y) < 0.01, (obj, track)
        assert abs(track.radius - obj.radius) < 0.01, (obj, track)
    first_ids: dict[str, int] = {}
    for _, step_tracks in history:  # once found, an object keeps its id and is never found twice
        assert all(len(ids) <= 1 for ids in matched(spec, step_tracks).values())
        for name, ids in matched(spec, step_tracks).items():
            if ids:
                assert first_ids.setdefault(name, ids[0]) == ids[0], name
        assert len(step_tracks) == sum(len(ids) for ids in matched(spec, step_tracks).values())
    assert sum(found.table for found, _ in history) > 1000, "the tip disc saw the table all along"
    assert sum(found.invalid for found, _ in history) == len(history), "the dead taxel, every reading"


@pytest.mark.parametrize("gap", [0.01, 0.02])
def test_two_cylinders_a_few_cm_apart_are_two_objects(gap):
    left_radius, right_radius = 0.04, 0.05
    left_x = 0.55
    right_x = left_x + left_radius + gap + right_radius
    objects = [dict(name="left", kind="fixed", x=left_x, y=0.05, radius=left_radius, height=0.15),
               dict(name="right", kind="fixed", x=right_x, y=0.05, radius=right_radius, height=0.15)]
    waypoints = [(0.45, 0.16), (0.45, -0.04), (right_x + 0.10, -0.04), (right_x + 0.10, 0.14)]
    spec, tracker, history = sweep(objects, waypoints)
    tracks = history[-1][1]
    assert len(tracks) == 2, tracks
    for obj in spec.objects:
        (track,) = (t for t in tracks if np.hypot(t.centre[0] - obj.x, t.centre[1] - obj.y) < 0.02)
        assert np.hypot(track.centre[0] - obj.x, track.centre[1] - obj.y) < 0.01, (obj, track)
        assert abs(track.radius - obj.radius) < 0.01, (obj, track)


def test_a_cylinder_pushed_by_the_probe_is_followed_under_one_id():
    spec = parse_scenario({"objects": [dict(name="pushed", kind="movable", x=0.55, y=0.0, radius=0.05, height=0.15,
                                            mass=0.3)], "targets": [[0.4, 0.0]]}, CONFIG.reach, "push")
    world = SimWorld(spec, CONFIG.tool, home_joint_positions(ROBOT, CONFIG, 0.0))
    skin = SimulatedSkin(world, LAYOUT, CALIBRATION, SkinNoise(), seed=1)
    tracker, ids, errors = ObjectTracker(), set(), []
    q = home_joint_positions(ROBOT, CONFIG, 0.0)
    try:
        for x in np.arange(0.40, 0.56, 0.001):  # contact at x = 0.48, then an 8 cm push
            q = solve_tool_down(ROBOT, np.array([x, 0.0, CONFIG.tool_height]), 0.0, q)
            world.reset_robot(q)
            world.engage_brakes()
            world.step(20)
            proximity, _ = skin.readings()
            positions, normals = skin.world_taxels()
            tracks = tracker.update(world.time, surface_points(positions, normals, proximity, 0.0).points)
            ids.update(t.id for t in tracks)
            truth = world.object_states().positions[0, :2]
            errors.append([np.linalg.norm(t.centre - truth) for t in tracks])
    finally:
        world.close()
    assert np.linalg.norm(truth - [0.55, 0.0]) > 0.05, "the probe pushed it"
    assert len(ids) == 1 and tracker.counters.moves > 0
    seen = [e for e in errors if e]
    assert all(len(e) == 1 for e in seen) and len(seen) > 0.9 * len(errors)
    assert max(e[0] for e in seen[-60:]) < 0.01, "followed during the push, within 1 cm"
    assert abs(tracks[0].radius - 0.05) < 0.015
