"""Reactive planner node: joint states, objects, contact models and skin contacts → F* (/planner/force)
or Δv (/planner/delta_v) at 100 Hz, with the motion intent (/planner/intent).

Only the command the controller's ``mode`` takes is published: F* for impedance, Δv = F* T / m_a for
admittance (the bringup sets both nodes' mode). Every tick's F* and x* are on /planner/intent as
well, so the bag has the decision either way; x* also goes on /planner/planned_pose for RViz, at
``status_rate``.

Ticks on the robot's clock, at each multiple of the period, and stamps its outputs with the stamp
of the state it planned from (tool position and velocity by forward kinematics). Real time with a
skin (``frame_period`` > 0): on the first /skin/contacts frame sensed at or past each multiple (less
half a frame period, the bridge's stamp error), from the joint state the bridge placed that
frame's taxels with (``TaxelArray.joint_positions``, ``joint_velocities``): the tick always has the
frame of its own instant, at once, and the planner does not subscribe to /joint_states. Its 500
messages a second cost 6–7 % of a core (docs/BENCHMARKS.md), and a tick on a state had to wait
for that instant's frame, which comes after the state. A dead skin leaves the planner silent, and
the controller's watchdog holds the arm. Without a skin, and in lock-step, on the first
/joint_states message at or past each multiple. It needs no clock of its own (no /clock,
use_sim_time false): robot time comes with the frames or the states, and /diagnostics are stamped
with the latest one. Publishes the planned state x* (/planner/planned_pose,
geometry_msgs/PoseStamped), the progress through the targets (/planner/status,
imp_msgs/PlannerStatus) and RViz markers of the tick's decision (/planner/markers,
visualization_msgs/MarkerArray: the objects as the planner took them, coloured by its classes, with
their discs widened for the wrist; ε; g*; x*; F* as an arrow), all at ``status_rate`` (the status
also on progress).

The environment (core: ``planning.belief``): the newest /understanding/objects and
/understanding/contact_models make the objects the planner knows; the newest /skin/contacts (the
taxels in contact or with an object near, stamped when sensed), if sensed within ``contact_timeout``
of the tick's state, the contact (``belief.reading_contact``) and the surface no object explains
yet or that rises above the wrist (``belief.reading_surface``; the wrist's height is the flange's,
robot.yaml's tool_height + tool length). Each tick's decision goes on /planner/intent (imp_msgs/MotionIntent): intent, the
object in contact with its class and σ, x*, g* and F*, and the sensing stamp of the contact F* was
computed from (``contact_stamp``, zero without one: the controller measures the reaction latency
with it, imp_ros/core/control/reaction_latency.py).

Lock-step (``lockstep``, set by the bringup's ``--fast``): a tick must depend on sim time only
(imp_ros/core/lockstep.py). The tick on the state of stamp t waits (the controller waits for it in
turn) until it has the driver bridge's /skin/contacts of the newest frame sensed at or before t
(frames every ``frame_period``, all sent by the fake hardware before the state t) and the
understanding's objects and contact models of the period of t − ``lockstep_understanding_lag``
(the understanding publishes once per ``lockstep_understanding_period`` of reading time, after the
first reading of the period), and ticks on exactly those. The messages are kept by frame and
period index in small logs as they arrive, so a callback costs a dictionary insert; stale contacts
are ignored. After ``lockstep_timeout`` s of wall time without them the tick goes on with what it
has and the node logs what was missing (a dead input must not stop the run). The first tick also
waits until its command and input topics are matched (DDS matches them after the nodes say they
are ready: a first message lost to it would be waited for in vain).

In real time the newest of each input is used, as it comes.
"""

from __future__ import annotations

import math
import time
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Point, PoseStamped, TwistStamped, WrenchStamped
from imp_msgs.msg import ContactModels, MotionIntent, ObjectList, PlannerStatus, TaxelArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from imp_ros import paths
from imp_ros.core.control.controller import CONTROL_MODES
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.lockstep import InputLog, frame_of, frames_due, period_due, period_of
from imp_ros.core.planning.belief import (NO_SURFACE, Contact, ObjectBelief, Surface, combine, reading_contact,
                                         reading_surface)
from imp_ros.core.planning.planner import PERCEIVE, PlannerOutput, PlannerParams, ReactivePlanner
from imp_ros.core.planning.probing import ProbingParams
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.scenario import load_scenario
from imp_ros.core.skin.taxel_stream import TaxelReading
from imp_ros.nodes.conversions import CLASS_COLOURS, diagnostics, to_seconds, to_time_msg, vector_or_none
from imp_ros.nodes.history import STREAM_DEPTH
from imp_ros.nodes.params import Param, ParameterError, declare_parameters
from imp_ros.nodes.runner import run_node
from imp_ros.nodes.skin_messages import from_msg
from imp_ros.nodes.timing import CycleTimer

PARAMS = [
    Param("scenario", "default", "scenario file or name under config/scenarios (targets, tolerance)"),
    Param("rate", 100.0, "planner tick rate [Hz]", 1.0, 1000.0),
    Param("energy_radius", 0.08, "radius r_p of the local energy domain [m]", 0.005, 1.0),
    Param("attraction_gain", 100.0, "k_g of the attractive field [N/m]", 0.0, 10000.0),
    Param("viscous_gain", 200.0, "k_d of the viscous field [N·s/m]", 0.0, 10000.0),
    Param("max_force", 30.0, "bound on |F*| [N]", 0.0, 200.0),
    Param("virtual_mass", 4.0, "virtual mass m_a turning F* into Δv [kg]", 0.01, 1000.0),
    Param("mode", "impedance", "the controller's mode: impedance takes F* (/planner/force), admittance Δv "
          "(/planner/delta_v); only that one is published", choices=CONTROL_MODES),
    Param("status_rate", 10.0, "rate of /planner/status and /planner/planned_pose [Hz]", 0.1, 1000.0),
    Param("safe_speed", 0.001, "V_safe, the creep onto an unknown object [m/s]", 0.0001, 0.1),
    Param("approach_deceleration", 0.05, "deceleration towards an unknown object [m/s²]", 0.001, 10.0),
    Param("creep_gap", 0.003, "last stretch to an unknown object at the creep [m]", 0.0, 0.05),
    Param("max_damping", 250.0, "largest damping of the viscous fields, D_max [N·s/m]", 1.0, 5000.0),
    Param("touch_force", 0.35, "least push at the creep, so that the skin sees the touch [N]", 0.0, 5.0),
    Param("clearance", 0.02, "kept between the tool and an inoperable object [m]", 0.0, 0.1),
    Param("repulsion_gain", 300.0, "k_0 of an inoperable object's repulsion [N/m]", 0.0, 10000.0),
    Param("push_force", 15.0, "most push on an operable object [N]", 0.0, 30.0),
    Param("push_speed", 0.02, "pushing faster is damped [m/s]", 0.001, 1.0),
    Param("contact_force", 0.2, "least skin force that is a contact [N]", 0.0, 10.0),
    Param("release_time", 0.5, "a probe ends when the contact has been lost this long [s]", 0.01, 10.0),
    Param("push_stall_time", 3.0, "a push that gains less than 5 mm in this long is blocked: gone round [s]",
          0.1, 60.0),
    Param("push_ramp_delay", 1.0, "a push that gains less than 5 mm in this long is raised by push_ramp_rate [s]",
          0.0, 60.0),
    Param("push_ramp_rate", 3.0, "a stalled push is raised by this much per second, up to push_force [N/s]",
          0.0, 100.0),
    Param("wedge_time", 1.0, "an approach that keeps the tool within 2 mm this long with a contact raises the "
          "unknown objects' touch_force by wedge_rate [s]", 0.01, 60.0),
    Param("wedge_rate", 0.3, "a wedged tool's touch force rises by this much per second, up to wedge_touch_force "
          "[N/s]", 0.0, 100.0),
    Param("wedge_touch_force", 1.0, "most push towards an unknown object of a wedged tool [N]", 0.0, 5.0),
    Param("squeeze_force", 3.0, "a blocked elastic object is gone round pressed with about this much [N]", 0.0, 15.0),
    Param("reaction_hold", 0.05, "the contact's measured reaction is held at its peak this long [s] (the skin's "
          "force dips for a frame as the contact moves between taxels)", 0.0, 1.0),
    Param("wrist_radius", 0.04, "the wrist's housings about the probe's axis [m]: an object the skin sees rise above "
          "the flange is gone round on its disc widened by wrist_radius − the tool's radius", 0.0, 0.2),
    Param("probe_mean_force", 4.0, "F₀ of the probing force [N]", 0.0, 30.0),
    Param("probe_force_amplitude", 3.0, "F₁ of the probing force [N], below F₀", 0.0, 30.0),
    Param("probe_frequency", 0.5, "f of the probing force [Hz]", 0.01, 10.0),
    Param("probe_damping", 60.0, "b, the probe's speed limit [N·s/m]", 0.0, 1000.0),
    Param("probe_lateral_stiffness", 300.0, "k_l, holds the probe on its line [N/m]", 0.0, 10000.0),
    Param("probe_ramp", 1.0, "soft start of the probing force [s]", 0.0, 10.0),
    Param("probe_max_time", 8.0, "an object still unknown after this long is taken as inoperable [s]", 0.1, 120.0),
    Param("probe_max_speed", 0.03, "the probe is damped with max_damping above this speed along its line [m/s]",
          0.001, 1.0),
    Param("assign_distance", 0.02, "a contact this close to an object's outline is on it [m]", 0.001, 0.2),
    Param("contact_timeout", 0.05, "a skin contact sensed longer ago than this before the state is old [s]",
          0.001, 1.0),
    Param("lockstep", False, "lock-step: each tick waits for the skin contacts and understanding outputs its "
          "state's sim time calls for (set with the fake hardware's realtime false)"),
    Param("frame_period", 0.005, "a skin frame is sensed every this long [s] (1 / the skin's rate; 0: no skin); "
          "real time with a skin: the ticks are on the frames", 0.0, 1.0),
    Param("lockstep_understanding_period", 0.1, "lock-step: the understanding publishes once per this much "
          "reading time [s] (1 / its publish_rate; 0: no understanding node)", 0.0, 10.0),
    Param("lockstep_understanding_lag", 0.01, "lock-step: a tick on the state t takes the understanding's "
          "output of the period of t − lag [s]", 0.0, 1.0),
    Param("lockstep_timeout", 0.3, "lock-step: wall time [s] a tick waits for its inputs before it goes on "
          "without them (below the controller's lockstep_timeout)", 0.01, 10.0),
]
LOCKSTEP_CHECK = 0.05  # s of steady time between two checks of a waiting tick's timeout
LOCKSTEP_SETTLE = 0.2  # s of steady time after its topics are first seen matched before the first tick


MARKER_COLOURS = {**CLASS_COLOURS, "local_target": (0.2, 0.4, 1.0), "planned_state": (1.0, 1.0, 1.0),
                  "force": (1.0, 0.6, 0.0), "energy_domain": (0.2, 0.4, 1.0)}
FORCE_SCALE = 0.005  # m of arrow per N of F*
DISC_THICKNESS = 0.002  # m, the drawn discs


def _marker(header: Header, ns: str, kind: int, xy: np.ndarray, height: float, size: float, colour: str,
            alpha: float = 0.8, marker_id: int = 0) -> Marker:
    """One marker at (x, y, height) [m]: a flat disc (CYLINDER) of diameter ``size`` or a SPHERE."""
    marker = Marker(header=header, ns=ns, id=marker_id, type=kind, action=Marker.ADD)
    marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = float(xy[0]), float(xy[1]), float(height)
    marker.pose.orientation.w = 1.0
    marker.scale.x = marker.scale.y = float(size)
    marker.scale.z = DISC_THICKNESS if kind == Marker.CYLINDER else float(size)
    marker.color.r, marker.color.g, marker.color.b = MARKER_COLOURS[colour]
    marker.color.a = alpha
    return marker


def planner_markers(header: Header, out: PlannerOutput, tool: np.ndarray, seen: list[tuple[ObjectBelief, bool]],
                    energy_radius: float) -> MarkerArray:
    """What a tick decided, for RViz, in the tool's plane (``tool`` (3,) [m]): the objects as the
    planner took them (its classes, discs widened for the wrist or squeezed), ε, g*, x* and F*
    (an arrow from the tool, ``FORCE_SCALE`` m/N). The first marker clears the previous ones."""
    height = float(tool[2])
    markers = [Marker(header=header, action=Marker.DELETEALL)]
    for belief, inoperable in seen:
        kind = "inoperable" if inoperable else ("unknown" if belief.unknown else "operable")
        markers.append(_marker(header, "objects", Marker.CYLINDER, belief.centre, height, 2.0 * belief.radius, kind,
                               marker_id=belief.id))
    markers.append(_marker(header, "energy_domain", Marker.CYLINDER, tool, height, 2.0 * energy_radius,
                           "energy_domain", alpha=0.15))
    if out.local_target is not None:
        markers.append(_marker(header, "local_target", Marker.SPHERE, out.local_target, height, 0.01, "local_target"))
    markers.append(_marker(header, "planned_state", Marker.SPHERE, out.planned_position, height, 0.008, "planned_state"))
    arrow = Marker(header=header, ns="force", id=0, type=Marker.ARROW, action=Marker.ADD)
    arrow.points = [Point(x=float(tool[0]), y=float(tool[1]), z=height),
                    Point(x=float(tool[0] + FORCE_SCALE * out.force[0]), y=float(tool[1] + FORCE_SCALE * out.force[1]),
                          z=height)]
    arrow.pose.orientation.w = 1.0
    arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.003, 0.006, 0.008  # shaft and head diameters, head length
    arrow.color.r, arrow.color.g, arrow.color.b = MARKER_COLOURS["force"]
    arrow.color.a = 1.0
    markers.append(arrow)
    return MarkerArray(markers=markers)


class PlannerNode(Node):
    """Converts messages and calls ``ReactivePlanner.tick`` once per period."""

    def __init__(self) -> None:
        super().__init__("planner")
        p = declare_parameters(self, PARAMS)
        config = load_robot_config()
        scenario = load_scenario(paths.scenario_path(p["scenario"]), config.reach)
        self.robot = RobotModel(config.tool)
        self.period = 1.0 / p["rate"]
        if p["probe_force_amplitude"] >= p["probe_mean_force"]:
            raise ParameterError(f"probe_force_amplitude {p['probe_force_amplitude']} N must be below "
                                 f"probe_mean_force {p['probe_mean_force']} N (the probe must never pull away)")
        if p["wrist_radius"] < config.tool.radius:
            raise ParameterError(f"wrist_radius {p['wrist_radius']} m must be at least the tool's radius "
                                 f"{config.tool.radius} m (robot.yaml): the wrist is met no earlier than the probe")
        probing = ProbingParams(p["probe_mean_force"], p["probe_force_amplitude"], p["probe_frequency"],
                                p["probe_damping"], p["probe_lateral_stiffness"], p["probe_ramp"], p["probe_max_time"],
                                p["probe_max_speed"], p["max_damping"])
        self.planner = ReactivePlanner(
            PlannerParams(p["energy_radius"], p["attraction_gain"], p["viscous_gain"], p["max_force"],
                          p["virtual_mass"], self.period, config.tool.radius, p["safe_speed"],
                          p["approach_deceleration"], p["creep_gap"], p["max_damping"], p["touch_force"],
                          p["clearance"], p["repulsion_gain"], p["push_force"], p["push_speed"], p["contact_force"],
                          p["release_time"], probing, p["push_stall_time"], p["push_ramp_delay"],
                          p["push_ramp_rate"], p["squeeze_force"],
                          p["reaction_hold"], p["wrist_radius"], config.tool_height + config.tool.length,
                          p["wedge_time"], p["wedge_rate"], p["wedge_touch_force"]),
            np.array(scenario.targets),
            scenario.target_tolerance,
        )
        self.p = p
        self.table_height = scenario.table.height
        self._setup_lockstep()
        self.tracks: list[tuple[int, np.ndarray, float]] = []
        self.models: dict[int, tuple[str, float, tuple[float, float, float]]] = {}
        self.objects: list[ObjectBelief] = []
        self.contacts: TaxelArray | None = None
        self.command_pub = (self.create_publisher(WrenchStamped, "/planner/force", STREAM_DEPTH) if p["mode"] == "impedance"
                            else self.create_publisher(TwistStamped, "/planner/delta_v", STREAM_DEPTH))
        self.pose_pub = self.create_publisher(PoseStamped, "/planner/planned_pose", STREAM_DEPTH)
        self.status_pub = self.create_publisher(PlannerStatus, "/planner/status", STREAM_DEPTH)
        self.intent_pub = self.create_publisher(MotionIntent, "/planner/intent", STREAM_DEPTH)
        self.markers_pub = self.create_publisher(MarkerArray, "/planner/markers", 10)
        self.create_subscription(ObjectList, "/understanding/objects", self.on_objects, 10)
        self.create_subscription(ContactModels, "/understanding/contact_models", self.on_models, 10)
        self.create_subscription(TaxelArray, "/skin/contacts", self.on_contacts, 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.ticks_on_frames = not self.lockstep and p["frame_period"] > 0.0
        if not self.ticks_on_frames:
            self.create_subscription(JointState, "/joint_states", self.on_state, 10)
        self.create_timer(1.0, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.next_tick = 0.0
        self.ticks_per_status = max(1, int(round(p["rate"] / p["status_rate"])))
        self.tick_count = 0
        self.timer = CycleTimer()
        self.tick_walls: deque[float] = deque(maxlen=2000)  # wall time [s] of the latest ticks
        self.bad_states = 0
        self.last_active = -1
        self.last_state_stamp = -math.inf  # s, robot time of the newest joint state (or frame, ticks_on_frames)
        self.contact_stamp = 0.0  # s, sensing stamp of the contact of the latest skin_at (0: none)
        self.reading: tuple[TaxelArray | None, TaxelReading | None] = (None, None)  # self.contacts, converted

    def on_state(self, msg: JointState) -> None:
        """Tick on the first state at or past the next period boundary (lock-step: once its inputs are in)."""
        stamp = to_seconds(msg.header.stamp)
        self.last_state_stamp = max(self.last_state_stamp, stamp)
        if stamp < self.next_tick - 1e-7:
            return
        n = self.robot.dof
        q, v = vector_or_none(msg.position, n), vector_or_none(msg.velocity, n)
        if q is None or v is None:
            self.bad_states += 1
            return
        self.next_tick = (math.floor(stamp / self.period + 1e-6) + 1) * self.period
        if not self.lockstep:
            self.tick_on(msg, stamp, q, v)
            return
        if self.waiting is not None:  # a later tick's state: the controller stopped waiting
            self._tick_waiting("a later state came")
        self.waiting = (msg, stamp, q, v, time.monotonic())
        self._try_waiting()

    def on_frame(self, msg: TaxelArray) -> None:
        """Real time with a skin: tick on the first frame sensed at or past the next period boundary (less
        half a frame period), from its joint state; a stale frame, or one without a joint state, ticks not."""
        stamp = to_seconds(msg.header.stamp)
        half_frame = self.p["frame_period"] / 2
        if msg.stale or stamp < self.next_tick - half_frame:
            return
        self.last_state_stamp = max(self.last_state_stamp, stamp)
        reading = self._reading()
        q = None if reading is None else reading.joint_positions
        v = None if reading is None else reading.joint_velocities
        if q is None or v is None or not (np.isfinite(q).all() and np.isfinite(v).all()):
            self.bad_states += 1
            return
        self.next_tick = (math.floor((stamp + half_frame) / self.period + 1e-6) + 1) * self.period
        self.tick_on(msg, stamp, q, v)

    def tick_on(self, msg: JointState | TaxelArray, stamp: float, q: np.ndarray, v: np.ndarray) -> None:
        """One tick on the state of ``msg`` (stamp [s], q [rad], q̇ [rad/s]) with the inputs held now."""
        self.tick_walls.append(time.monotonic())
        with self.timer:
            position, velocity = self.robot.tool_motion(q, v)
            contact, surface = self.skin_at(stamp)
            out = self.planner.tick(position[:2], velocity[:2], stamp, self.objects, contact, surface.unexplained,
                                    surface.raised)
        self.publish(out, msg, position)

    def on_objects(self, msg: ObjectList) -> None:
        """The object list (arrays of one length, finite values; else ignored)."""
        n = len(msg.ids)
        if [len(msg.x), len(msg.y), len(msg.radius)] != [n] * 3 or not np.isfinite([*msg.x, *msg.y, *msg.radius]).all():
            self.bad_states += 1
            return
        tracks = [(int(i), np.array([x, y]), float(r)) for i, x, y, r in zip(msg.ids, msg.x, msg.y, msg.radius)]
        if self.lockstep:
            self.object_log.add(self._understanding_index(msg), tracks)
            self._try_waiting()
            return
        self.tracks = tracks
        self.objects = combine(self.tracks, self.models)

    def on_models(self, msg: ContactModels) -> None:
        """The contact models, by object id."""
        fields = (msg.stiffness, msg.damping, msg.constant_force, msg.confidence, msg.classes)
        if any(len(f) != len(msg.object_ids) for f in fields):
            self.bad_states += 1
            return
        models = {int(i): (c, float(s), (float(k), float(d), float(f)))
                  for i, k, d, f, s, c in zip(msg.object_ids, *fields)}
        if self.lockstep:
            self.model_log.add(self._understanding_index(msg), models)
            self._try_waiting()
            return
        self.models = models
        self.objects = combine(self.tracks, self.models)

    def on_contacts(self, msg: TaxelArray) -> None:
        """The newest pressed taxels (lock-step: kept by frame index; stale ones ignored)."""
        if not self.lockstep:
            self.contacts = msg
            if self.ticks_on_frames:
                self.on_frame(msg)
            return
        if msg.stale or self.p["frame_period"] <= 0.0:
            return
        self.contact_log.add(frame_of(to_seconds(msg.header.stamp), self.p["frame_period"]), msg)
        self._try_waiting()

    # --- lock-step ------------------------------------------------------------------------------
    def _setup_lockstep(self) -> None:
        """The logs of the inputs by index and the timeout check (lock-step only), and the held tick."""
        self.lockstep = bool(self.p["lockstep"])
        # the tick held for its inputs (lock-step): state, stamp, q, q̇,
        # steady time since
        self.waiting: tuple[JointState, float, np.ndarray, np.ndarray, float] | None = None
        self.contact_log: InputLog[TaxelArray] = InputLog(16)
        self.object_log: InputLog[list] = InputLog(8)
        self.model_log: InputLog[dict] = InputLog(8)
        self.applied_period: int | None = None  # the understanding period the beliefs are of
        self.lockstep_timeouts = 0
        self.matched_since: float | None = None  # steady time [s] its lock-step topics were first seen matched
        self.matched = False
        if self.lockstep:
            self.create_timer(LOCKSTEP_CHECK, self._check_waiting, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _understanding_index(self, msg: ObjectList | ContactModels) -> int:
        period = self.p["lockstep_understanding_period"]
        return period_of(to_seconds(msg.header.stamp), period) if period > 0.0 else -1

    def _due(self, stamp: float) -> tuple[int, int]:
        """The frame index and the understanding period a tick on the state of ``stamp`` [s] takes (frame
        < 1, period < 0: none yet)."""
        frame = frames_due(stamp, self.p["frame_period"]) if self.p["frame_period"] > 0.0 else 0
        period = self.p["lockstep_understanding_period"]
        return frame, (period_due(stamp - self.p["lockstep_understanding_lag"], period) if period > 0.0 else -1)

    def _missing(self, stamp: float) -> list[str]:
        """What the tick on ``stamp`` still waits for (empty: ready)."""
        frame, period = self._due(stamp)
        missing = [] if self._topics_matched() else ["the matching of its topics (controller, bridge, understanding)"]
        if frame >= 1 and not self.contact_log.ready(frame):
            missing.append(f"the skin contacts of frame {frame}")
        if period >= 0 and not (self.object_log.ready(period) and self.model_log.ready(period)):
            missing.append(f"the understanding of period {period}")
        return missing

    def _topics_matched(self) -> bool:
        """Whether the controller hears the commands and the planner its inputs (then LOCKSTEP_SETTLE s
        more, for the other side of each match): DDS matches endpoints after the nodes said they were
        ready, and a first message lost to it would be waited for in vain, or answered without."""
        if self.matched:
            return True
        if self.matched_since is None:
            inputs = {sub.topic_name: sub.get_publisher_count() for sub in self.subscriptions}
            needed = (["/skin/contacts"] if self.p["frame_period"] > 0.0 else []) + \
                (["/understanding/objects", "/understanding/contact_models"]
                 if self.p["lockstep_understanding_period"] > 0.0 else [])
            if self.command_pub.get_subscription_count() < 1 or any(inputs.get(topic, 0) < 1 for topic in needed):
                return False
            self.matched_since = time.monotonic()
        self.matched = time.monotonic() - self.matched_since >= LOCKSTEP_SETTLE
        return self.matched

    def _try_waiting(self) -> None:
        """Tick the waiting state once its inputs are all in."""
        if self.waiting is not None and not self._missing(self.waiting[1]):
            self._tick_waiting()

    def _check_waiting(self) -> None:
        """A waiting tick whose inputs have not come within ``lockstep_timeout`` goes on without them (and
        one whose topics were not matched yet is retried)."""
        self._try_waiting()
        if self.waiting is not None and time.monotonic() - self.waiting[4] > self.p["lockstep_timeout"]:
            self._tick_waiting(f"{self.p['lockstep_timeout']} s of wall time passed")

    def _tick_waiting(self, why: str = "") -> None:
        """Tick the waiting state on the inputs its stamp calls for (the newest before them if missing)."""
        msg, stamp, q, v, _ = self.waiting
        self.waiting = None
        if why:
            self.lockstep_timeouts += 1
            self.get_logger().warning(f"lock-step: the tick at {stamp:.3f} s went on without "
                                      f"{' and '.join(self._missing(stamp))} ({why}; {self.lockstep_timeouts} "
                                      "such ticks so far)", throttle_duration_sec=5.0)
        frame, period = self._due(stamp)
        self.contacts = self.contact_log.take(frame) if frame >= 1 else None
        if period >= 0 and period != self.applied_period:
            self.tracks = self.object_log.take(period) or []
            self.models = self.model_log.take(period) or {}
            self.objects = combine(self.tracks, self.models)
            self.applied_period = period if self.object_log.ready(period) and self.model_log.ready(period) else None
        self.tick_on(msg, stamp, q, v)

    def skin_at(self, stamp: float) -> tuple[Contact | None, Surface]:
        """The skin's contact and the surface it sees (``belief.reading_surface``), for a tick on the
        state of ``stamp`` [s]: of the newest /skin/contacts if sensed within ``contact_timeout``
        before it (or after), else None and none.
        Keeps the contact's sensing stamp [s] in ``contact_stamp`` (0 for None), for the tick's /planner/intent."""
        self.contact_stamp = 0.0
        reading = self._reading()
        if reading is None or stamp - reading.stamp > self.p["contact_timeout"]:
            return None, NO_SURFACE
        contact = reading_contact(reading, self.objects, self.p["assign_distance"], self.p["contact_force"])
        if contact is not None:
            self.contact_stamp = reading.stamp
        return contact, reading_surface(reading, self.objects, self.table_height, self.p["assign_distance"],
                                        self.planner.params.wrist_height)

    def _reading(self) -> TaxelReading | None:
        """``self.contacts`` as a TaxelReading (``skin_messages.from_msg``), converted once."""
        if self.reading[0] is not self.contacts:
            self.reading = (self.contacts, None if self.contacts is None
                            else from_msg(self.contacts, self.robot.joint_names))
        return self.reading[1]

    def publish(self, out: PlannerOutput, state: JointState | TaxelArray, tool: np.ndarray) -> None:
        """The controller's command (F* or Δv) and the intent each tick; x*, the markers and (also on
        progress) the status at ``status_rate``; all stamped with the state's stamp (``tool`` (3,) [m])."""
        header = Header(stamp=state.header.stamp, frame_id="world")
        if self.p["mode"] == "impedance":
            command = WrenchStamped(header=header)
            command.wrench.force.x, command.wrench.force.y = float(out.force[0]), float(out.force[1])
        else:
            command = TwistStamped(header=header)
            command.twist.linear.x, command.twist.linear.y = float(out.delta_v[0]), float(out.delta_v[1])
        self.command_pub.publish(command)
        intent = MotionIntent(intent=MotionIntent.PERCEIVE if out.intent == PERCEIVE else MotionIntent.APPROACH,
                              object_id=out.object_id, object_class=out.object_class,
                              confidence=float(out.confidence), contact_force=float(out.contact_force),
                              planned_state=[float(v) for v in out.planned_position],
                              local_target=[float(v) for v in (out.local_target if out.local_target is not None
                                                               else out.planned_position)],
                              force=[float(v) for v in out.force], contact_stamp=to_time_msg(self.contact_stamp))
        intent.header = header
        self.intent_pub.publish(intent)
        periodic = self.tick_count % self.ticks_per_status == 0
        if periodic:
            pose = PoseStamped(header=header)
            pose.pose.position.x, pose.pose.position.y = float(out.planned_position[0]), float(out.planned_position[1])
            pose.pose.position.z = float(tool[2])
            pose.pose.orientation.x = 1.0  # tool pointing down: 180° about x
            pose.pose.orientation.w = 0.0
            self.pose_pub.publish(pose)
            self.markers_pub.publish(planner_markers(header, out, tool, self.planner.seen, self.planner.params.energy_radius))
        if periodic or out.active_target != self.last_active:
            status = PlannerStatus(active_target=out.active_target, target_count=len(out.reached_times),
                                   reached_time=list(out.reached_times))
            status.header = header
            self.status_pub.publish(status)
            self.last_active = out.active_target
        self.tick_count += 1

    def publish_diagnostics(self) -> None:
        """Tick compute time and wall-clock period jitter on /diagnostics."""
        values: dict[str, object] = {"ticks": self.tick_count, "bad_joint_states": self.bad_states,
                                     "active_target": self.planner.active_target,
                                     **self.timer.summary()}
        walls = np.fromiter(self.tick_walls, float)
        if self.ticks_on_frames and not (walls.size and time.monotonic() - walls[-1] < 1.0):
            self.get_logger().warning("no tick for a second: it ticks on the skin's frames (/skin/contacts) and "
                                      "none came with a joint state (frame_period 0: on /joint_states)",
                                      throttle_duration_sec=10.0)
        if walls.size > 2:
            jitter = np.abs(np.diff(walls) - self.period) * 1e3
            values.update(period_jitter_median_ms=round(float(np.median(jitter)), 4),
                          period_jitter_p99_ms=round(float(np.percentile(jitter, 99)), 4))
        self.diag_pub.publish(diagnostics(to_time_msg(max(self.last_state_stamp, 0.0)), "planner", DiagnosticStatus.OK,
                                          "planning", values))


def main() -> None:
    """Entry point of ``imp_planner``."""
    run_node("planner", PlannerNode)


if __name__ == "__main__":
    main()
