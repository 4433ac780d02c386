"""Environment understanding node: skin taxels + joint states → objects and their contact models (paper III-A).

Subscribes /skin/taxels (imp_msgs/TaxelArray, from the driver bridge); each reading goes, with the
joint state the bridge placed it with (interpolated at its sensed stamp; so no /joint_states here,
whose 500 Hz would cost this node a tenth of a core), through ``EnvironmentModel``
(imp_ros/core/understanding/environment.py): its contact path in the callback, its surface points
to a worker thread that runs the object tracker on ``object_period`` s of them at a time (a refit
costs milliseconds; objects move slowly, contacts must not wait for them). Python's thread switch
interval is lowered to ``SWITCH_INTERVAL`` so that the worker holds a reading up by no more than
that. Publishes at ``publish_rate`` (steady clock; in lock-step on the readings' stamps, below):

    /understanding/objects         imp_msgs/ObjectList: id, centre, radius, class, last seen, hits
    /understanding/contact_models  imp_msgs/ContactModels: θ = [K, D, C], covariance, J1, σ, class, pairs
    /understanding/markers         visualization_msgs/MarkerArray: a cylinder per object, coloured by class
    /diagnostics                   counters, the cost per reading (compute_*) and per tracker update
                                   (objects_*), median and p99, in CPU time: this best-effort node is
                                   preempted by the real-time loop, which wall time would count

Lock-step (``lockstep``, set by the bringup's ``--fast``): the outputs must be functions of the
readings alone, not of when the worker thread finished or the steady timer fired
(imp_ros/core/lockstep.py). So each reading goes through ``EnvironmentModel.update`` in the
callback, both paths in order (the tracker still on ``object_period`` s of points, batched on the
readings' stamps), stale readings are skipped (a wall-clock pause is not a stale device), and the
three topics are published (the first time once ``lockstep_subscribers`` are matched) after the
first reading of each period of 1 / ``publish_rate`` s of
reading time, stamped with that reading's stamp: the newest reading they include. The planner waits
for them. /skin/taxels is then received with a queue of ``LOCKSTEP_DEPTH``, so that none is lost
while the node runs behind the loop (the planner's lag plus one period at most); its compute figures
include the tracker updates.

Readings whose arrays disagree, or without a joint state (positions and velocities), are dropped and
counted; so are the readings it never saw because it fell behind (gaps in the frames' sequence numbers).
"""

from __future__ import annotations

import queue
import sys
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from imp_msgs.msg import ContactModels, ObjectList, TaxelArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from visualization_msgs.msg import Marker, MarkerArray

from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.lockstep import period_of
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.skin.layout import LayoutError, default_layout_path, load_layout
from imp_ros.core.understanding.classification import ClassifierParams
from imp_ros.core.understanding.environment import EnvironmentModel, EnvironmentParams, ObjectBatch
from imp_ros.nodes.conversions import CLASS_COLOURS, diagnostics, to_time_msg
from imp_ros.nodes.params import Param, ParameterError, declare_parameters
from imp_ros.nodes.runner import MATCH_TIMEOUT, run_node, wait_for_matched
from imp_ros.nodes.skin_messages import from_msg
from imp_ros.nodes.timing import CycleTimer

PARAMS = [
    Param("table_height", 0.0, "table-top height [m]", -1.0, 2.0),
    Param("layout", "", "skin layout file ('' = config/skin/layout.yaml)"),
    Param("assign_distance", 0.02, "a contact this close to an object's outline is on it [m]", 0.001, 0.2),
    Param("forgetting", 1.0, "forgetting factor λ of the recursive least squares", 0.9, 1.0),
    Param("confidence_threshold", 0.8, "an object is classified once its confidence σ reaches this", 0.0, 1.0),
    Param("publish_rate", 10.0, "rate of the object list, contact models and markers [Hz]", 0.5, 100.0),
    Param("object_period", 0.05, "the tracker takes this long of surface points at a time [s]", 0.005, 1.0),
    Param("lockstep", False, "lock-step: one thread, published on the readings' stamps (set with the fake "
          "hardware's realtime false)"),
    Param("lockstep_subscribers", 0, "lock-step: the first publish waits (up to runner.MATCH_TIMEOUT s) until the "
          "objects and contact models have this many matched subscribers", 0, 100),
]
LOCKSTEP_DEPTH = 200  # lock-step: /skin/taxels queue depth (1 s of frames)
SWITCH_INTERVAL = 0.0002  # s, Python's thread switch interval in this node (default 0.005)
OBJECT_CLASS = {"unknown": ObjectList.UNKNOWN, "operable": ObjectList.OPERABLE, "inoperable": ObjectList.INOPERABLE}
MARKER_HEIGHT = 0.1  # m, drawn height of an object's cylinder


class ObjectWorker:
    """A thread that feeds batches of surface points to ``EnvironmentModel.update_objects``."""

    def __init__(self, model: EnvironmentModel) -> None:
        self.model = model
        self.timer = CycleTimer(clock=time.thread_time)
        self._inbox: queue.SimpleQueue[tuple[float, np.ndarray, np.ndarray]] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="objects", daemon=True)
        self._thread.start()

    def put(self, stamp: float, points: np.ndarray, probe: np.ndarray) -> None:
        """One reading's surface points (k, 2) [m], sensed at ``stamp`` [s], and the probe's disc (3,) [m] then."""
        self._inbox.put((stamp, points, probe))

    def close(self) -> None:
        """Stop the thread (it finishes the update it is in)."""
        self._stop.set()
        self._thread.join(timeout=1.0)

    def _run(self) -> None:
        batches = ObjectBatch(self.model.params.object_period)
        while not self._stop.is_set():
            try:
                batch = batches.add(*self._inbox.get(timeout=0.1))
            except queue.Empty:
                continue
            if batch is not None:
                with self.timer:
                    self.model.update_objects(*batch)


class UnderstandingNode(Node):
    """Converts messages, keeps the joint-state history, and calls ``EnvironmentModel.update`` per reading."""

    def __init__(self) -> None:
        super().__init__("understanding")
        p = declare_parameters(self, PARAMS)
        self.p = p
        try:
            layout = load_layout(p["layout"] or default_layout_path())
        except LayoutError as error:
            raise ParameterError(f"parameter 'layout': {error}") from None
        robot = RobotModel(load_robot_config().tool)
        self.joint_names = tuple(robot.joint_names)
        params = EnvironmentParams(table_height=p["table_height"], assign_distance=p["assign_distance"],
                                   forgetting=p["forgetting"], object_period=p["object_period"],
                                   classifier=ClassifierParams(confidence_threshold=p["confidence_threshold"]))
        self.model = EnvironmentModel(robot, layout, params)
        self.lockstep = p["lockstep"]
        self.published_period = -(2**62)  # lock-step: period index of the last publish
        if not self.lockstep:
            sys.setswitchinterval(SWITCH_INTERVAL)
        self.objects = None if self.lockstep else ObjectWorker(self.model)
        self.timer = CycleTimer(clock=time.thread_time)
        self.dropped = {"malformed": 0, "no_joint_state": 0, "missed_readings": 0}
        self.last_sequence: int | None = None
        self.last_stamp = 0.0
        self.objects_pub = self.create_publisher(ObjectList, "/understanding/objects", 10)
        self.models_pub = self.create_publisher(ContactModels, "/understanding/contact_models", 10)
        self.markers_pub = self.create_publisher(MarkerArray, "/understanding/markers", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(TaxelArray, "/skin/taxels", self.on_taxels, LOCKSTEP_DEPTH if self.lockstep else 10)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if not self.lockstep:
            self.create_timer(1.0 / p["publish_rate"], self.publish_state, clock=steady)
        self.create_timer(1.0, self.publish_diagnostics, clock=steady)

    def on_taxels(self, msg: TaxelArray) -> None:
        """One reading through the environment model."""
        reading = from_msg(msg, self.joint_names)
        if reading is None:
            self.dropped["malformed"] += 1
            return
        if self.lockstep and reading.stale:
            return
        if not reading.stale:
            if self.last_sequence is not None and reading.sequence > self.last_sequence + 1:
                self.dropped["missed_readings"] += reading.sequence - self.last_sequence - 1  # queue overflowed
            self.last_sequence = reading.sequence
        q, v = reading.joint_positions, reading.joint_velocities
        if q is None or v is None or not (np.isfinite(q).all() and np.isfinite(v).all()):
            self.dropped["no_joint_state"] += 1
            return
        if self.lockstep:
            self.on_reading_lockstep(reading, q, v)
            return
        with self.timer:
            self.objects.put(reading.stamp, *self.model.surface(reading, q))
            self.model.update_contact(reading, q, v)
        self.last_stamp = max(self.last_stamp, reading.stamp)

    def on_reading_lockstep(self, reading, q: np.ndarray, v: np.ndarray) -> None:
        """Lock-step: the reading through both paths, then the outputs if it is the first of a period."""
        with self.timer:
            self.model.update(reading, q, v)
        self.last_stamp = max(self.last_stamp, reading.stamp)
        period = period_of(reading.stamp, 1.0 / self.p["publish_rate"])
        if period > self.published_period:
            if self.published_period < -1:
                self._wait_for_subscribers()
            self.published_period = period
            self.publish_state()

    def _wait_for_subscribers(self) -> None:
        """Lock-step, the first publish: until the objects and contact models have their subscribers
        (``runner.wait_for_matched``; the planner waits for them)."""
        count = self.p["lockstep_subscribers"]
        wanted = [(self.objects_pub, count), (self.models_pub, count)]
        if not wait_for_matched(wanted):
            self.get_logger().warning(f"lock-step: the outputs' subscribers not all matched after "
                                      f"{MATCH_TIMEOUT} s: going on")

    def publish_state(self) -> None:
        """Object list, contact models and markers."""
        stamp = to_time_msg(self.last_stamp)
        tracks = self.model.tracks()
        objects = ObjectList(ids=[t.id for t in tracks], x=[float(t.centre[0]) for t in tracks],
                             y=[float(t.centre[1]) for t in tracks], radius=[float(t.radius) for t in tracks],
                             classes=bytes(OBJECT_CLASS[t.status] for t in tracks),
                             last_seen=[float(t.last_seen) for t in tracks], hits=[int(t.points) for t in tracks])
        objects.header.stamp, objects.header.frame_id = stamp, "world"
        self.objects_pub.publish(objects)
        models = [m for m in self.model.models.values() if m.estimate is not None]
        contact = ContactModels(
            object_ids=[m.object_id for m in models],
            stiffness=[float(m.estimate.theta[0]) for m in models],
            damping=[float(m.estimate.theta[1]) for m in models],
            constant_force=[float(m.estimate.theta[2]) for m in models],
            covariance=[float(c) for m in models for c in m.estimate.covariance.ravel()],
            criterion=[float(m.estimate.criterion) for m in models],
            confidence=[float(m.estimate.confidence) for m in models],
            classes=[m.label for m in models], pairs=[int(m.estimate.pairs) for m in models])
        contact.header.stamp, contact.header.frame_id = stamp, "world"
        self.models_pub.publish(contact)
        self.markers_pub.publish(MarkerArray(markers=[self._marker(t, stamp) for t in tracks]))

    def _marker(self, track, stamp) -> Marker:
        marker = Marker(ns="objects", id=int(track.id), type=Marker.CYLINDER, action=Marker.ADD)
        marker.header.stamp, marker.header.frame_id = stamp, "world"
        marker.pose.position.x, marker.pose.position.y = float(track.centre[0]), float(track.centre[1])
        marker.pose.position.z = self.p["table_height"] + MARKER_HEIGHT / 2.0
        marker.pose.orientation.w = 1.0
        marker.scale.x = marker.scale.y = 2.0 * float(track.radius)
        marker.scale.z = MARKER_HEIGHT
        marker.color.r, marker.color.g, marker.color.b = CLASS_COLOURS[track.status]
        marker.color.a = 0.8
        return marker

    def publish_diagnostics(self) -> None:
        """Counters and cost."""
        c = self.model.counters
        values = {"readings": c.readings, "surface_points": c.surface_points, "pairs": c.pairs,
                  "unassigned_pairs": c.unassigned_pairs, "turned_pairs": c.turned_pairs,
                  "turned_episodes": self.model.pairs.counters.turned,
                  "split_readings": self.model.pairs.counters.split, "objects": len(self.model.tracks()),
                  "models": len(self.model.models), **self.dropped,
                  **{f"pairs_rejected_{k}": v for k, v in self.model.pairs.counters.rejected.items()},
                  **self.timer.summary(), **(self.objects.timer.summary("objects") if self.objects else {})}
        self.diag_pub.publish(diagnostics(to_time_msg(self.last_stamp), "understanding", DiagnosticStatus.OK,
                                          "understanding", values))


    def close(self) -> None:
        """Stop the tracker's thread."""
        if self.objects is not None:
            self.objects.close()


def main() -> None:
    """Entry point of ``imp_understanding``."""
    run_node("understanding", UnderstandingNode)


if __name__ == "__main__":
    main()
