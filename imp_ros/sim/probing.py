"""Probing one object in-process (no ROS): skin → bridge → contact pairs → estimate → class on the fake hardware.

What the graph does, in one process and in lock-step: PyBullet at ``physics_step`` with the object
alone on the table; the LowLevelController in impedance mode every ``control_period`` (its joint
command sent with ``episode.apply_command``); the SimulatedSkin sensed every ``skin_period`` with its
default noise, each frame encoded as a datagram and fed to the bridge core (``TaxelStream``) with the
joint states, arriving at the instant it was sensed (``transport_latency`` 0); each calibrated,
time-aligned reading and the joint state of its stamp → ``ContactPairBuilder`` → pairs; the pairs →
batch estimate of θ = [K, D, C] and its confidence as pairs accumulate → class.

The probing force is the planner's (``core.planning.probing.probing_force``, where it is derived),
along the push direction n from the robot base to the object. F₀ + F₁ = 7 N is above the
classifier's 5 N for a fixed object and compresses the stiffest spring (2000 N/m) by 3.5 mm, above
its 2 mm fixed-object displacement; the softest (50 N/m) by 14 cm. Friction with the table
μ m g sign(ẋ) is in phase with ẋ, not with Δx: it goes into D (and C while the object slides one
way), not into K. A movable object slides at about (F − μ m g)/b the whole time; a fixed one is
pressed between 1 and 7 N. The force ramps up over ``ramp`` from a tool ``gap`` short of the
object: hitting it at speed made light objects bounce off and the contact flicker. A movable
object's sliding force μ m g must be well above the skin's contact threshold (0.1 N), or the
contact flickers as well.

The builder gets the joint state (q, q̇) measured at the sensing instant (in the graph: the joint
state interpolated at the reading's stamp). The estimate uses the pairs of the longest contact
episode (Δx restarts with each; a separation over ``PairParams.max_gap`` readings ends one).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from imp_ros.core.control.controller import ControllerParams, LowLevelController
from imp_ros.core.control.inverse_kinematics import solve_tool_down
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.planning.probing import ProbingParams, probing_force
from imp_ros.core.robot_config import RobotConfig, load_robot_config
from imp_ros.core.scenario import ObjectSpec, Scenario, Table
from imp_ros.core.skin.calibration import Calibration, default_calibration_path, load_calibration
from imp_ros.core.skin.layout import SkinLayout, default_layout_path, load_layout
from imp_ros.core.skin.protocol import encode_frame
from imp_ros.core.skin.taxel_stream import StreamParams, TaxelReading, TaxelStream
from imp_ros.core.understanding.classification import ClassifierParams, classify
from imp_ros.core.understanding.contact_pairs import ContactPair, ContactPairBuilder, PairParams
from imp_ros.core.understanding.estimation import ContactModelEstimate, RecursiveEstimator, batch_estimate
from imp_ros.sim.episode import apply_command
from imp_ros.sim.skin import SimulatedSkin, SkinNoise
from imp_ros.sim.world import SimWorld

CONFIDENCE_EVERY = 10  # pairs between two entries of the confidence history


@dataclass(frozen=True)
class ProbeParams:
    """Probing settings: the planner's probing force (``core.planning.probing``), gap [m], periods [s]."""

    force: ProbingParams = field(default_factory=ProbingParams)
    gap: float = 0.002  # tool surface to object surface at the start
    physics_step: float = 0.001
    control_period: float = 0.002
    skin_period: float = 0.005
    pairs: PairParams = field(default_factory=PairParams)


@dataclass(frozen=True)
class ProbeResult:
    """One probe: the pairs of its longest contact episode, θ̂ from them, the class, the confidence σ after each
    ``CONFIDENCE_EVERY`` pairs (pairs, σ) (k, 2), the object probed, and the builder's rejections
    and the bridge's readings."""

    pairs: list[ContactPair]
    estimate: ContactModelEstimate
    classification: str
    confidence_history: np.ndarray
    truth: ObjectSpec
    rejected: dict[str, int]
    readings: int


@dataclass(frozen=True)
class SkinSetup:
    """What every probe shares: robot model and config, skin layout and calibration."""

    config: RobotConfig
    robot: RobotModel
    layout: SkinLayout
    calibration: Calibration


def default_setup() -> SkinSetup:
    """config/robot.yaml, config/skin/layout.yaml and calibration.yaml."""
    config = load_robot_config()
    return SkinSetup(config, RobotModel(config.tool), load_layout(default_layout_path()),
                     load_calibration(default_calibration_path()))


def start_pose(setup: SkinSetup, spec: ObjectSpec, gap: float, table_height: float) -> tuple[np.ndarray, np.ndarray]:
    """Joint positions [rad] with the tool ``gap`` [m] short of the object on the line from the robot base,
    at the working height, pointing down; and the push direction n (2,) (from the base to the object)."""
    centre = np.array([spec.x, spec.y])
    n = centre / np.linalg.norm(centre)
    tip = centre - (spec.radius + setup.config.tool.radius + gap) * n
    position = np.array([tip[0], tip[1], table_height + setup.config.tool_height])
    return solve_tool_down(setup.robot, position, setup.config.home_yaw, np.array(setup.config.joint_guess)), n


def confidence_history(pairs: list[ContactPair], every: int) -> np.ndarray:
    """(pairs, σ) (k, 2) of a recursive estimate after each ``every`` pairs."""
    estimator, history = RecursiveEstimator(), []
    for count, pair in enumerate(pairs, start=1):
        estimator.update(pair.displacement, pair.velocity, pair.force)
        if count % every == 0:
            history.append((count, estimator.estimate().confidence))
    return np.array(history, dtype=float).reshape(-1, 2)


def longest_episode(pairs: list[ContactPair]) -> list[ContactPair]:
    """The pairs of the contact episode with the most pairs (Δx restarts with each episode, so one
    regression must not mix them)."""
    if not pairs:
        return []
    episodes = [p.episode for p in pairs]
    longest = max(set(episodes), key=episodes.count)
    return [p for p in pairs if p.episode == longest]


def understand(pairs: list[ContactPair], classifier: ClassifierParams = ClassifierParams()
               ) -> tuple[ContactModelEstimate, str]:
    """θ̂ from the pairs of one episode (batch least squares) and the class it gives with their force
    peak [N] and Δx span [m]."""
    displacement = np.array([p.displacement for p in pairs])
    force = np.array([p.force for p in pairs])
    estimate = batch_estimate(displacement, np.array([p.velocity for p in pairs]), force)
    peak, span = (float(force.max()), float(np.ptp(displacement))) if pairs else (0.0, 0.0)
    return estimate, classify(estimate, peak, span, classifier)


@dataclass(frozen=True)
class ProbeSample:
    """One calibrated, time-aligned reading of a probe and the joint state (q [rad], q̇ [rad/s]) at its stamp."""

    reading: TaxelReading
    joint_positions: np.ndarray
    joint_velocities: np.ndarray


def probe_readings(spec: ObjectSpec, duration: float, seed: int, params: ProbeParams, setup: SkinSetup,
                   stream: TaxelStream, neighbours: tuple[ObjectSpec, ...] = ()) -> Iterator[ProbeSample]:
    """The readings of ``duration`` [s] of sim time probing ``spec`` on a default table (with
    ``neighbours`` standing by: seen by the skin, not probed), through the bridge core ``stream``;
    skin noise seeded with ``seed``."""
    table = Table()
    scenario = Scenario(table=table, objects=(spec, *neighbours), targets=((spec.x, spec.y),), name="probe")
    q0, direction = start_pose(setup, spec, params.gap, table.height)
    start = setup.robot.tool_pose(q0)[0][:2]
    world = SimWorld(scenario, setup.config.tool, q0, time_step=params.physics_step)
    controller = LowLevelController(setup.robot, ControllerParams(mode="impedance"), posture=q0)
    skin = SimulatedSkin(world, setup.layout, setup.calibration, SkinNoise(), seed=seed)
    steps_per_control = max(1, round(params.control_period / params.physics_step))
    steps_per_frame = max(1, round(params.skin_period / params.physics_step))
    names = setup.robot.joint_names
    try:
        for step in range(round(duration / params.physics_step)):
            time = world.time
            q, v, _ = world.joint_state()
            if step % steps_per_control == 0:  # the joint state of this instant first, as the fake hardware does
                stream.add_joint_state(time, names, q, steady_time=time, velocities=v)
                tool_position, tool_velocity = setup.robot.tool_motion(q, v)
                force = probing_force(params.force, start, direction, time, tool_position[:2], tool_velocity[:2])
                controller.set_planar_force(force, time)
                apply_command(world, controller.compute(q, v, time))
            if step % steps_per_frame == 0 and step > 0:
                reading = stream.receive_datagram(encode_frame(skin.sense()), time, time)
                if reading is not None:
                    yield ProbeSample(reading, q, v)
            world.step(1)
    finally:
        world.close()


def probe_object(spec: ObjectSpec, duration: float, seed: int, params: ProbeParams = ProbeParams(),
                 setup: SkinSetup | None = None) -> ProbeResult:
    """Probe ``spec`` alone on a default table for ``duration`` [s] of sim time (skin noise seeded with
    ``seed``): pairs → estimate → class. ``setup``: shared models (default: ``default_setup()``)."""
    setup = default_setup() if setup is None else setup
    stream = TaxelStream(setup.layout, setup.calibration, setup.robot, StreamParams(transport_latency=0.0))
    builder = ContactPairBuilder(setup.robot, setup.layout, Table().height, params.pairs)
    pairs: list[ContactPair] = []
    for sample in probe_readings(spec, duration, seed, params, setup, stream):
        pair = builder.update(sample.reading, sample.joint_positions, sample.joint_velocities)
        if pair is not None:
            pairs.append(pair)
    used = longest_episode(pairs)
    estimate, classification = understand(used)
    return ProbeResult(used, estimate, classification, confidence_history(used, CONFIDENCE_EVERY), spec,
                       dict(builder.counters.rejected), stream.counters.readings)
