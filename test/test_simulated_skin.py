"""The simulated TacSuit skin of the fake hardware (imp_ros/sim/skin.py), in-process, no ROS.

What the bridge will be given must be what PyBullet's world holds: proximity from ray casts,
force from contact points, counts from the device calibration, time from the device clock.
"""

from __future__ import annotations

import numpy as np
import pytest

from imp_ros import paths
from imp_ros.core.control.inverse_kinematics import home_joint_positions, solve_tool_down
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.scenario import load_scenario
from imp_ros.core.skin.calibration import default_calibration_path, load_calibration, to_si
from imp_ros.core.skin.layout import default_layout_path, load_layout
from imp_ros.core.skin.protocol import RAW_MAX, FrameDecoder, encode_frame
from imp_ros.sim.skin import RAY_START, DeviceClock, SimulatedSkin, SkinNoise, segment_box_entries
from imp_ros.sim.world import SimWorld

CONFIG = load_robot_config()
ROBOT = RobotModel(CONFIG.tool)
LAYOUT = load_layout(default_layout_path())
CALIBRATION = load_calibration(default_calibration_path())
POST = (0.52, 0.0, 0.04)  # x, y, radius of config/scenarios/fixed_post.yaml
SIDE = np.flatnonzero((np.array(LAYOUT.links) == "tool") & (np.abs(LAYOUT.normals[:, 2]) < 0.5))  # the probe's side


def make_skin(scenario: str, noise: SkinNoise = SkinNoise(0.0, 0.0), clock: DeviceClock = DeviceClock()):
    spec = load_scenario(paths.scenario_path(scenario), CONFIG.reach)
    world = SimWorld(spec, CONFIG.tool, home_joint_positions(ROBOT, CONFIG, spec.table.height))
    return world, SimulatedSkin(world, LAYOUT, CALIBRATION, noise, clock, seed=3)


def tool_at(world: SimWorld, x: float, y: float, guess: np.ndarray) -> np.ndarray:
    q = solve_tool_down(ROBOT, np.array([x, y, CONFIG.tool_height]), 0.0, guess)
    world.reset_robot(q)
    return q


def distance_to_post(positions: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Exact distance [m] along horizontal normals from points to the post's vertical surface (inf: missed)."""
    centre, radius = np.array(POST[:2]), POST[2]
    d = normals[:, :2] / np.linalg.norm(normals[:, :2], axis=1, keepdims=True)
    w = positions[:, :2] - centre
    b = np.sum(w * d, axis=1)
    disc = b**2 - (np.sum(w * w, axis=1) - radius**2)
    return np.where(disc >= 0, -b - np.sqrt(np.maximum(disc, 0.0)), np.inf)


@pytest.fixture
def post_world():
    world, skin = make_skin("fixed_post")
    yield world, skin
    world.close()


def test_segment_box_entries_are_where_a_sampled_segment_first_enters_each_box():
    rng = np.random.default_rng(0)
    corner = rng.uniform(-1, 0.5, (3, 3))
    boxes = np.stack([corner, corner + rng.uniform(0.05, 0.5, (3, 3))], axis=1)
    starts = rng.uniform(-1, 1, (4000, 3))
    ends = starts + rng.normal(0, 0.5, (4000, 3))
    starts[:50, 1:] = rng.uniform(boxes[0, 0, 1:], boxes[0, 1, 1:], (50, 2))  # in box 0's slabs in y and z,
    starts[0, :2] = boxes[0, 0, 0] - 0.1, boxes[0, 0, 1]  # one on a face, into the box,
    ends[:50, 1:] = starts[:50, 1:]  # all along x (zero direction components)
    ends[0, 0] = boxes[0, 0, 0] + 0.1
    ends[50:60] = starts[50:60]  # points
    u = np.linspace(0.0, 1.0, 401)
    points = starts[:, None, :] + u[None, :, None] * (ends - starts)[:, None, :]
    inside = ((points[:, :, None, :] >= boxes[None, None, :, 0]) & (points[:, :, None, :] <= boxes[None, None, :, 1])).all(axis=3)
    sampled = inside.any(axis=1)  # (k, m)
    entries = segment_box_entries(starts, ends, boxes)
    assert sampled.sum() > 100 and sampled[:50, 0].sum() > 10 and sampled[0, 0]
    assert np.all(np.isfinite(entries[sampled])), "a segment with a point inside a box was missed"
    assert np.isfinite(entries).sum() - sampled.sum() < 0.02 * sampled.size, "the slab test must be tight"
    first = np.where(sampled, u[np.argmax(inside, axis=1)], np.inf)
    assert np.all((entries[sampled] <= first[sampled]) & (entries[sampled] >= first[sampled] - 1 / 400))
    np.testing.assert_array_equal(entries[sampled & inside[:, 0]], 0.0)  # starts inside


def test_ray_cast_equals_pybullet_casting_every_ray(post_world):
    """The rays solved on the table's box read what PyBullet's ray test reads, to a micrometre."""
    world, skin = post_world
    guess = home_joint_positions(ROBOT, CONFIG, 0.0)
    tested = 0
    for x, z in zip(np.linspace(0.40, 0.47, 8), np.linspace(CONFIG.tool_height, 0.01, 8)):
        guess = solve_tool_down(ROBOT, np.array([x, 0.01, z]), 0.3 * x, guess)
        world.reset_robot(guess)
        positions, normals = skin.world_taxels()
        ours = skin.proximity(positions, normals)
        starts = positions + RAY_START * normals
        body, fraction = world.cast_rays(starts, positions + LAYOUT.proximity_range[:, None] * normals)
        every = np.where(body >= 0, RAY_START + fraction * (LAYOUT.proximity_range - RAY_START), np.inf)
        np.testing.assert_array_equal(np.isfinite(ours), np.isfinite(every))
        np.testing.assert_allclose(ours[np.isfinite(ours)], every[np.isfinite(every)], rtol=0, atol=1e-6)
        tested += np.sum(np.isfinite(every) & (body == world.table))
    assert tested > 20, "rays on the table"


def test_proximity_falls_monotonically_to_contact_and_force_appears_on_the_taxels_facing_the_post(post_world):
    world, skin = post_world
    post_x, post_y, post_radius = POST
    contact_x = post_x - post_radius - CONFIG.tool.radius
    guess = home_joint_positions(ROBOT, CONFIG, 0.0)
    nearest = []
    for x in np.linspace(contact_x - 0.07, contact_x - 0.001, 30):
        guess = tool_at(world, x, post_y, guess)
        proximity, force = skin.readings()
        nearest.append(np.min(proximity[SIDE]))
        assert np.all(force == 0.0), "no contact yet"
    nearest = np.array(nearest)
    assert np.all(np.isfinite(nearest[5:])), "the post is within the 10 cm range"
    assert np.all(np.diff(nearest[np.isfinite(nearest)]) < 0), nearest
    assert nearest[-1] < 0.003
    positions, normals = skin.world_taxels()
    proximity, _ = skin.readings()
    seen = SIDE[np.isfinite(proximity[SIDE])]
    assert seen.size >= 3
    np.testing.assert_allclose(proximity[seen], distance_to_post(positions[seen], normals[seen]), atol=0.0015)

    guess = tool_at(world, contact_x + 0.002, post_y, guess)  # 2 mm into the post
    world.engage_brakes()
    world.step(1)
    _, force = skin.readings()
    pressed = np.flatnonzero(force > 0.0)
    assert pressed.size > 0 and force.sum() > 1.0
    positions, normals = skin.world_taxels()
    for i in pressed:
        to_post = np.array([post_x, post_y]) - positions[i, :2]
        assert LAYOUT.links[i] == "tool"
        assert normals[i, :2] @ (to_post / np.linalg.norm(to_post)) > 0.7, "force on a taxel that faces the post"


def test_frames_parse_back_to_the_sensed_values_within_quantisation(post_world):
    world, skin = post_world
    skin.noise = SkinNoise(0.0005, 0.05)
    tool_at(world, 0.45, 0.0, home_joint_positions(ROBOT, CONFIG, 0.0))
    world.engage_brakes()
    decoder = FrameDecoder(LAYOUT.count)
    for sequence in range(20):
        world.step(5)
        proximity, force = skin.readings()
        frame = decoder.decode_datagram(encode_frame(skin.frame(proximity, force)))
        assert frame is not None and frame.sequence == sequence
        parsed_p, parsed_f = to_si(CALIBRATION, frame.raw_proximity, frame.raw_force, frame.valid)
        near = np.isfinite(proximity)
        assert near.any()
        np.testing.assert_array_equal(np.isfinite(parsed_p), near)
        np.testing.assert_array_less(np.abs(parsed_p[near] - proximity[near]), CALIBRATION.proximity_gain[near] * 0.5 + 1e-12)
        in_range = frame.raw_force < RAW_MAX
        np.testing.assert_array_less(np.abs(parsed_f - np.maximum(force, 0.0))[in_range],
                                     CALIBRATION.force_gain[in_range] * 0.5 + 1e-12)
    assert decoder.counters.frames_ok == 20 and decoder.counters.rejected == 0


def test_frames_carry_the_device_clock():
    clock = DeviceClock(offset=321.0, drift_ppm=-40.0)
    world, skin = make_skin("default", clock=clock)
    try:
        world.step(250)
        frame = skin.sense()
        assert frame.device_time == pytest.approx(321.0 + world.time * (1 - 40e-6), abs=1e-9)
    finally:
        world.close()
