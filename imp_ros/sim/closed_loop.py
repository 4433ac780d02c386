"""The perception–motion loop in-process (no ROS): fake hardware, skin, bridge core, environment
understanding, planner and controller stepped in lock-step, as the node graph runs them.

Physics at ``physics_step``; the controller every ``control_period`` from the state at that
instant (each state also goes to the bridge core with its velocities, as /joint_states does);
the skin every ``skin_period``, its frame through the bridge core (``TaxelStream``) into the
environment model (``EnvironmentModel.update``, the understanding node's two paths in one
thread); the planner every ``planner.period`` from the same state, with the object list and
models as the understanding node last published them (every ``belief_period``), the newest
reading's contact (``belief.skin_contact``) and the surface it sees that no object explains or
that rises above the wrist (``belief.reading_surface``). Headless and deterministic for a seed: tests,
tuning and campaigns run on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from imp_ros.core.control.controller import ControllerParams, LowLevelController
from imp_ros.core.control.inverse_kinematics import home_joint_positions
from imp_ros.core.planning.belief import Contact, ObjectBelief, combine, reading_contact, reading_surface
from imp_ros.core.planning.planner import PlannerOutput, PlannerParams, ReactivePlanner
from imp_ros.core.scenario import Scenario
from imp_ros.core.skin.protocol import encode_frame
from imp_ros.core.skin.taxel_stream import StreamParams, TaxelReading, TaxelStream
from imp_ros.core.understanding.environment import EnvironmentModel, EnvironmentParams
from imp_ros.sim.episode import apply_command, send_plan
from imp_ros.sim.probing import SkinSetup, default_setup
from imp_ros.sim.skin import SimulatedSkin, SkinNoise
from imp_ros.sim.world import SimWorld


@dataclass(frozen=True)
class LoopParams:
    """Periods [s] of the loop's parts and the contact assignment distance [m]."""

    physics_step: float = 0.001
    control_period: float = 0.002
    skin_period: float = 0.005
    belief_period: float = 0.1  # the understanding node's publish period
    assign_distance: float = 0.02
    controller: ControllerParams = field(default_factory=lambda: ControllerParams(mode="impedance"))
    planner: PlannerParams = field(default_factory=PlannerParams)
    environment: EnvironmentParams = field(default_factory=EnvironmentParams)


@dataclass(frozen=True)
class LoopTrace:
    """Per planner tick: time [s], tool position [m] (N, 2), speed [m/s], intent, skin contact force [N];
    per object and tick: the belief id of the skin's contact on it (−1: none; ``contacts_on``), true
    position [m] (N, k, 2) and robot contact force [N] (N, k); the final beliefs; per target: reach
    time [s] (NaN if not)."""

    times: np.ndarray
    tool: np.ndarray
    speed: np.ndarray
    intents: list[str]
    contact_objects: np.ndarray
    skin_force: np.ndarray
    object_names: tuple[str, ...]
    object_positions: np.ndarray
    object_forces: np.ndarray
    beliefs: list[ObjectBelief]
    reached_times: tuple[float, ...]

    @property
    def all_reached(self) -> bool:
        return bool(np.all(np.isfinite(self.reached_times)))


def beliefs_of(model: EnvironmentModel) -> list[ObjectBelief]:
    """The planner's view of the environment model: each track with its contact model's class and θ̂."""
    models = {i: (m.label, float(m.estimate.confidence), tuple(float(v) for v in m.estimate.theta))
              for i, m in model.models.items() if m.estimate is not None}
    return combine(((t.id, t.centre, t.radius) for t in model.tracks()), models)


def contacts_on(contact: Contact | None, centres: np.ndarray, radii: np.ndarray, within: float) -> np.ndarray:
    """The belief id of the skin's contact on each true object (centres [m] (k, 2), radii [m] (k,)): each
    of the reading's contacts (``belief.skin_contact``, one per belief pressed) goes to the object whose
    outline its point is nearest, within ``within`` [m]; −1 where none (k,)."""
    ids = np.full(len(radii), -1)
    if contact is None or not len(radii):
        return ids
    for each in (contact, *contact.others):
        gaps = np.abs(np.hypot(*(centres - each.point).T) - radii)
        nearest = int(np.argmin(gaps))
        if gaps[nearest] <= within:
            ids[nearest] = each.object_id
    return ids


def run_closed_loop(scenario: Scenario, params: LoopParams = LoopParams(), time_limit: float | None = None,
                    seed: int = 0, setup: SkinSetup | None = None) -> LoopTrace:
    """Run ``scenario`` until every target is reached or ``time_limit`` [s] (default: the scenario's)."""
    setup = default_setup() if setup is None else setup
    robot, config = setup.robot, setup.config
    home = home_joint_positions(robot, config, scenario.table.height)
    world = SimWorld(scenario, config.tool, home, time_step=params.physics_step)
    skin = SimulatedSkin(world, setup.layout, setup.calibration, SkinNoise(), seed=seed)
    stream = TaxelStream(setup.layout, setup.calibration, robot, StreamParams(transport_latency=0.0))
    environment = EnvironmentModel(robot, setup.layout, replace(params.environment, table_height=scenario.table.height))
    controller = LowLevelController(robot, params.controller, posture=home)
    planner = ReactivePlanner(params.planner, np.array(scenario.targets), scenario.target_tolerance)
    steps_per_control = max(1, round(params.control_period / params.physics_step))
    steps_per_frame = max(1, round(params.skin_period / params.physics_step))
    controls_per_plan = max(1, round(params.planner.period / params.control_period))
    limit = scenario.time_limit if time_limit is None else time_limit
    rows: list[tuple] = []
    beliefs: list[ObjectBelief] = []
    published_at = -math.inf
    reading: TaxelReading | None = None
    peak = np.zeros(len(scenario.objects))
    radii = np.array([o.radius for o in scenario.objects])
    cycle = physics = 0
    try:
        while world.time < limit:
            time = cycle * params.control_period
            q, v, _ = world.joint_state()
            stream.add_joint_state(time, robot.joint_names, q, steady_time=time, velocities=v)
            if cycle % controls_per_plan == 0:
                if time - published_at >= params.belief_period - 1e-9:
                    beliefs, published_at = beliefs_of(environment), time
                position, velocity = robot.tool_motion(q, v)
                contact = reading_contact(reading, beliefs, params.assign_distance, params.planner.contact_force)
                surface = reading_surface(reading, beliefs, scenario.table.height, params.assign_distance,
                                          params.planner.wrist_height)
                plan = planner.tick(position[:2], velocity[:2], time, beliefs, contact, surface.unexplained, surface.raised)
                objects = world.object_positions()[:, :2]
                on = contacts_on(contact, objects, radii, params.assign_distance)
                rows.append((time, position[:2], float(np.linalg.norm(velocity[:2])), plan, objects, peak, on))
                peak = np.zeros(len(scenario.objects))
                if plan.done:
                    break
                send_plan(controller, plan, time)
            apply_command(world, controller.compute(q, v, time))
            for _ in range(steps_per_control):
                world.step(1)
                physics += 1
                if physics % steps_per_frame == 0:
                    sensed = stream.receive_datagram(encode_frame(skin.sense()), world.time, world.time)
                    if sensed is not None:
                        reading = sensed
                        environment.update(sensed, sensed.joint_positions, sensed.joint_velocities)
            peak = np.maximum(peak, world.take_peak_forces())
            cycle += 1
    finally:
        world.close()
    return trace_of(rows, scenario, beliefs_of(environment), tuple(planner.reached_times))


def trace_of(rows: list[tuple], scenario: Scenario, beliefs: list[ObjectBelief], reached: tuple[float, ...]) -> LoopTrace:
    plans: list[PlannerOutput] = [r[3] for r in rows]
    k = len(scenario.objects)
    return LoopTrace(
        times=np.array([r[0] for r in rows]), tool=np.array([r[1] for r in rows]).reshape(-1, 2),
        speed=np.array([r[2] for r in rows]), intents=[p.intent for p in plans],
        contact_objects=np.array([r[6] for r in rows], dtype=int).reshape(len(rows), k),
        skin_force=np.array([p.contact_force for p in plans]),
        object_names=tuple(o.name for o in scenario.objects),
        object_positions=np.array([r[4] for r in rows]).reshape(len(rows), k, 2),
        object_forces=np.array([r[5] for r in rows]).reshape(len(rows), k), beliefs=beliefs, reached_times=reached)
