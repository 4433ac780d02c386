"""The run summary (``summary.json``), computed from the bag alone, from ground truth.

The tool path comes from the recorded /joint_states through forward kinematics, not from what the
planner believed; contact forces from the fake hardware's /ground_truth/objects. A target counts
as reached at the first instant the tool is within the scenario's tolerance of it, after the
previous target was reached (the scenario visits targets in order). Schema: docs/summary.md.

Contact episodes (paper VI, "initial contact force"): an object's ground-truth force f(t) [N] (the
peak since the previous 100 Hz message) is *in contact* when f > ``CONTACT_THRESHOLD``; consecutive
in-contact samples closer than ``CONTACT_GAP`` in time belong to one episode, a longer gap starts a
new one. The initial contact force is max f over [t_start, t_start + ``INITIAL_WINDOW``]: the impact
peak of the first touch, before the controller has reacted (one sample alone may catch the rising
edge); the episode's max force may come much later, from pushing.

Estimated objects: each /understanding/objects track is matched to the true object nearest to its
circle, measured by the Hausdorff distance between the two circles ‖c − o‖ + |r − r_o| [m], with the
true pose of the /ground_truth/objects message closest in time (a pushed object moves); a track
takes the object of its latest appearance within ``MATCH_TOLERANCE``. The last /understanding/
contact_models entry of the object's track gives its estimated class, stiffness and confidence.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from imp_ros.bag.reader import joint_state_rows, read_topics
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import RobotConfig, load_robot_config
from imp_ros.core.scenario import Scenario
from imp_ros.evaluation.free_space import FreeSpaceError, scenario_free_space

OUTCOMES = ("reached", "failed", "timeout", "aborted")
JOINT_STATES_TOPIC = "/joint_states"
GROUND_TRUTH_TOPIC = "/ground_truth/objects"
OBJECTS_TOPIC = "/understanding/objects"
MODELS_TOPIC = "/understanding/contact_models"
INTENT_TOPIC = "/planner/intent"

CONTACT_THRESHOLD = 0.2  # N, ground-truth force above which robot and object are in contact
CONTACT_GAP = 0.1  # s, longest time below the threshold inside one contact episode
INITIAL_WINDOW = 0.05  # s, from the episode's start, over which the initial (impact) force is taken
STAMP_TOLERANCE = 1e-6  # s, float stamps: a gap of exactly CONTACT_GAP does not split
MATCH_TOLERANCE = 0.03  # m, largest circle distance between a track and the true object it is matched to
UNKNOWN_CLASS = "unknown"  # estimated class of an object without a contact model


@dataclass(frozen=True)
class ObjectTruth:
    """Ground truth of one object: stamps [s] (K,), centres [m] (K, 2), peak contact force since the
    previous message [N] (K,), radius [m] and kind (fixed | movable | elastic)."""

    times: np.ndarray
    xy: np.ndarray
    force: np.ndarray
    radius: float
    kind: str


@dataclass(frozen=True)
class TrackRecord:
    """/understanding/objects flattened, one row per (message, track): stamps [s] (R,), track ids (R,),
    circle centres [m] (R, 2) and radii [m] (R,); ``final`` the rows of the last message."""

    times: np.ndarray
    ids: np.ndarray
    xy: np.ndarray
    radius: np.ndarray
    final: np.ndarray  # bool (R,)


@dataclass(frozen=True)
class ContactModelEntry:
    """One track's entry of a /understanding/contact_models message: θ = [K, D, C] in N/m, N·s/m, N."""

    time: float
    track_id: int
    label: str
    stiffness: float
    damping: float
    constant_force: float
    confidence: float


@dataclass(frozen=True)
class IntentRecord:
    """/planner/intent as arrays: stamps [s] (N,), intent (N,) (0 APPROACH, 1 PERCEIVE), object id (N,)
    (-1: none), contact force [N] (N,)."""

    times: np.ndarray
    intent: np.ndarray
    object_id: np.ndarray
    contact_force: np.ndarray


@dataclass(frozen=True)
class ContactEpisode:
    """A contact between robot and one object: start, end and initial-peak time [s], forces [N]."""

    object: str
    start_s: float
    end_s: float
    initial_force_n: float
    max_force_n: float
    initial_time_s: float

    def as_dict(self) -> dict[str, Any]:
        """The ``contacts[]`` entry of summary.json."""
        return {"object": self.object, "start_s": self.start_s, "end_s": self.end_s,
                "initial_force_n": self.initial_force_n, "max_force_n": self.max_force_n}


@dataclass(frozen=True)
class RunTrace:
    """What a run did: times [s], tool positions [m] (N, 3), tool speeds [m/s] (N,), peak contact force [N]
    per object, first and last true object centres [m]; the ground truth per object, the understanding's
    tracks and last contact model per track id, the planner's intent (None: not in the bag)."""

    times: np.ndarray
    tool_positions: np.ndarray
    tool_speeds: np.ndarray
    contact_force: dict[str, float]
    object_start: dict[str, tuple[float, float]]
    object_end: dict[str, tuple[float, float]]
    objects: dict[str, ObjectTruth] = field(default_factory=dict)
    tracks: TrackRecord | None = None
    models: dict[int, ContactModelEntry] = field(default_factory=dict)
    intent: IntentRecord | None = None


def target_reach_times(times: np.ndarray, positions: np.ndarray, targets: np.ndarray, tolerance: float) -> list[float]:
    """Time [s] each target was first reached in order (NaN if never), from tool positions [m] (N, ≥2)."""
    reached: list[float] = []
    start = 0
    for target in targets:
        inside = np.flatnonzero(np.linalg.norm(positions[start:, :2] - target, axis=1) <= tolerance)
        if inside.size == 0:
            reached.extend([math.nan] * (len(targets) - len(reached)))
            break
        start += int(inside[0])
        reached.append(float(times[start]))
    return reached


def path_length(positions: np.ndarray) -> float:
    """Length [m] of the planar tool path."""
    return float(np.sum(np.linalg.norm(np.diff(positions[:, :2], axis=0), axis=1)))


def _stamp(msg: Any) -> float:
    """Header stamp [s] of a message."""
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def objects_from_truth(messages: list[tuple[int, object]]) -> dict[str, ObjectTruth]:
    """Per-object ground truth from /ground_truth/objects messages (an object missing from a message has no row)."""
    rows: dict[str, list[tuple[float, float, float, float]]] = {}
    meta: dict[str, tuple[float, str]] = {}
    for _, msg in messages:
        t = _stamp(msg)
        for i, (name, x, y, f) in enumerate(zip(msg.names, msg.x, msg.y, msg.contact_force)):
            rows.setdefault(name, []).append((t, float(x), float(y), float(f)))
            radius = float(msg.radius[i]) if i < len(msg.radius) else math.nan
            meta[name] = (radius, msg.kinds[i] if i < len(msg.kinds) else "")
    truth = {}
    for name, values in rows.items():
        a = np.array(values, dtype=float).reshape(-1, 4)
        a = a[np.argsort(a[:, 0], kind="stable")]
        truth[name] = ObjectTruth(a[:, 0], a[:, 1:3], a[:, 3], *meta[name])
    return truth


def tracks_from_messages(messages: list[tuple[int, object]]) -> TrackRecord | None:
    """/understanding/objects messages flattened into a TrackRecord (None: no message)."""
    if not messages:
        return None
    times, ids, xs, ys, radii, final = [], [], [], [], [], []
    for k, (_, msg) in enumerate(messages):
        n = min(len(msg.ids), len(msg.x), len(msg.y), len(msg.radius))
        times += [_stamp(msg)] * n
        ids += [int(i) for i in msg.ids[:n]]
        xs += [float(v) for v in msg.x[:n]]
        ys += [float(v) for v in msg.y[:n]]
        radii += [float(v) for v in msg.radius[:n]]
        final += [k == len(messages) - 1] * n
    return TrackRecord(np.array(times, dtype=float), np.array(ids, dtype=int),
                       np.column_stack([xs, ys]).reshape(-1, 2).astype(float), np.array(radii, dtype=float),
                       np.array(final, dtype=bool))


def last_models(messages: list[tuple[int, object]]) -> dict[int, ContactModelEntry]:
    """Track id → its entry in the last /understanding/contact_models message that has one."""
    models: dict[int, ContactModelEntry] = {}
    for _, msg in messages:
        t = _stamp(msg)
        n = min(len(msg.object_ids), len(msg.stiffness), len(msg.damping), len(msg.constant_force),
                len(msg.confidence), len(msg.classes))
        for i in range(n):
            track = int(msg.object_ids[i])
            models[track] = ContactModelEntry(t, track, str(msg.classes[i]), float(msg.stiffness[i]),
                                              float(msg.damping[i]), float(msg.constant_force[i]),
                                              float(msg.confidence[i]))
    return models


def intent_from_messages(messages: list[tuple[int, object]]) -> IntentRecord | None:
    """/planner/intent messages as arrays (None: no message)."""
    if not messages:
        return None
    return IntentRecord(
        np.array([_stamp(m) for _, m in messages], dtype=float),
        np.array([int(m.intent) for _, m in messages], dtype=int),
        np.array([int(m.object_id) for _, m in messages], dtype=int),
        np.array([float(m.contact_force) for _, m in messages], dtype=float),
    )


def trace_from_bag(bag: Path, robot: RobotModel) -> RunTrace:
    """Tool path and speeds from /joint_states, contacts and object motion from the ground truth,
    the understanding's tracks and models and the planner's intent; a topic not in the bag leaves
    its part empty."""
    topics = read_topics(bag, (JOINT_STATES_TOPIC, GROUND_TRUTH_TOPIC, OBJECTS_TOPIC, MODELS_TOPIC, INTENT_TOPIC))
    stamps, positions, velocities, _ = joint_state_rows(topics[JOINT_STATES_TOPIC], f"{bag} {JOINT_STATES_TOPIC}")
    tool = np.zeros((len(stamps), 3))
    speeds = np.zeros(len(stamps))
    for i, (q, v) in enumerate(zip(positions, velocities)):
        tool[i], velocity = robot.tool_motion(q, v)
        speeds[i] = float(np.linalg.norm(velocity[:2]))
    truth = objects_from_truth(topics[GROUND_TRUTH_TOPIC])
    force = {name: float(max(0.0, np.nanmax(o.force, initial=0.0))) for name, o in truth.items()}
    start = {name: (float(o.xy[0, 0]), float(o.xy[0, 1])) for name, o in truth.items()}
    end = {name: (float(o.xy[-1, 0]), float(o.xy[-1, 1])) for name, o in truth.items()}
    return RunTrace(stamps, tool, speeds, force, start, end, truth,
                    tracks_from_messages(topics[OBJECTS_TOPIC]),
                    last_models(topics[MODELS_TOPIC]),
                    intent_from_messages(topics[INTENT_TOPIC]))


def contact_episodes(
    times: np.ndarray, force: np.ndarray, name: str = "", threshold: float = CONTACT_THRESHOLD,
    gap: float = CONTACT_GAP, initial_window: float = INITIAL_WINDOW,
) -> list[ContactEpisode]:
    """Contact episodes of one object from its force samples: times [s] (K,), increasing; force [N] (K,).

    A sample is in contact when force > threshold [N] (NaN: not); in-contact samples at most ``gap``
    [s] apart are one episode, from its first to its last in-contact sample (the force of a sample is
    the peak since the previous one, so t_next − t_last bounds the time spent below the threshold).
    initial_force_n is the largest force within ``initial_window`` [s] of the start, max_force_n the
    episode's largest.
    """
    t = np.asarray(times, dtype=float)
    f = np.asarray(force, dtype=float)
    above = np.flatnonzero(np.nan_to_num(f, nan=-np.inf) > threshold)
    if above.size == 0:
        return []
    split = np.flatnonzero(np.diff(t[above]) > gap + STAMP_TOLERANCE)
    episodes = []
    for first, last in zip(np.r_[0, split + 1], np.r_[split, above.size - 1]):
        i0, i1 = int(above[first]), int(above[last])
        window = i0 + int(np.searchsorted(t[i0:i1 + 1], t[i0] + initial_window + STAMP_TOLERANCE, side="right"))
        peak = i0 + int(np.nanargmax(f[i0:window]))
        episodes.append(ContactEpisode(name, float(t[i0]), float(t[i1]), float(f[peak]),
                                       float(np.nanmax(f[i0:i1 + 1])), float(t[peak])))
    return episodes


def run_contacts(objects: Mapping[str, ObjectTruth], **options: float) -> list[ContactEpisode]:
    """Every object's contact episodes, in order of start time (options: see ``contact_episodes``)."""
    episodes = [e for name, o in objects.items() for e in contact_episodes(o.times, o.force, name, **options)]
    return sorted(episodes, key=lambda e: (e.start_s, e.object))


def nearest_index(times: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Index of the element of ``times`` [s] (increasing, non-empty) nearest to each of ``query`` [s]."""
    if times.size == 1:
        return np.zeros(np.shape(query), dtype=int)
    k = np.clip(np.searchsorted(times, query), 1, times.size - 1)
    return np.where(np.abs(times[k - 1] - query) <= np.abs(times[k] - query), k - 1, k)


def match_tracks(
    tracks: TrackRecord | None, objects: Mapping[str, ObjectTruth], tolerance: float = MATCH_TOLERANCE
) -> dict[int, str]:
    """Track id → name of the true object it is matched to (unmatched tracks are left out).

    Each track row (circle centre c, radius r at stamp t) is compared with every object's true disc
    (o, r_o) from the ground-truth sample nearest to t, by d = ‖c − o‖ + |r − r_o| [m] (the Hausdorff
    distance of the two circles); the row's object is the nearest one if d ≤ tolerance [m]. A track
    takes the object of its latest row that has one.
    """
    names = [n for n, o in objects.items() if o.times.size]
    if tracks is None or not tracks.ids.size or not names:
        return {}
    distance = np.empty((tracks.ids.size, len(names)))
    for j, name in enumerate(names):
        o = objects[name]
        k = nearest_index(o.times, tracks.times)
        distance[:, j] = np.linalg.norm(tracks.xy - o.xy[k], axis=1) + np.abs(tracks.radius - o.radius)
    nearest = np.argmin(np.nan_to_num(distance, nan=np.inf), axis=1)
    ok = distance[np.arange(tracks.ids.size), nearest] <= tolerance
    matched: dict[int, str] = {}
    for row in np.argsort(tracks.times, kind="stable"):  # later rows overwrite earlier ones
        if ok[row]:
            matched[int(tracks.ids[row])] = names[int(nearest[row])]
    return matched


def _number(value: float | None) -> float | None:
    """A finite float, or None (JSON has no NaN nor infinity)."""
    return float(value) if value is not None and math.isfinite(value) else None


def true_stiffness(kind: str, stiffness: float | None) -> float | None:
    """K [N/m] of the true object: the scenario's for elastic, 0 for movable (no spring), None for fixed (unbounded)."""
    if kind == "elastic":
        return stiffness
    return 0.0 if kind == "movable" else None


def object_entries(
    scenario: Scenario, objects: Mapping[str, ObjectTruth], tracks: TrackRecord | None,
    models: Mapping[int, ContactModelEntry], tolerance: float = MATCH_TOLERANCE,
) -> list[dict[str, Any]]:
    """The ``objects`` list of summary.json, one entry per scenario object, in scenario order.

    Of the tracks matched to an object, the one with the latest contact model is used (else the
    latest seen); without a model, estimated_class is ``unknown`` and the estimates are None.
    """
    matched = match_tracks(tracks, objects, tolerance)
    last_seen = {}
    if tracks is not None:
        for t, i in zip(tracks.times, tracks.ids):
            last_seen[int(i)] = max(last_seen.get(int(i), -math.inf), float(t))
    entries = []
    for obj in scenario.objects:
        candidates = [i for i, name in matched.items() if name == obj.name]
        with_model = [i for i in candidates if i in models]
        if with_model:
            track: int | None = max(with_model, key=lambda i: (models[i].time, i))
        else:
            track = max(candidates, key=lambda i: (last_seen.get(i, -math.inf), i)) if candidates else None
        model = models.get(track) if track is not None else None
        truth = objects.get(obj.name)
        moved = None
        if truth is not None and truth.times.size:
            moved = float(np.linalg.norm(truth.xy[-1] - truth.xy[0]))
        entries.append({
            "name": obj.name,
            "true_kind": obj.kind,
            "track_id": track,
            "estimated_class": model.label if model is not None else UNKNOWN_CLASS,
            "stiffness_true": _number(true_stiffness(obj.kind, obj.stiffness)),
            "stiffness_est": _number(model.stiffness) if model is not None else None,
            "confidence": _number(model.confidence) if model is not None else None,
            "displacement_m": _number(moved),
        })
    return entries


def free_space_entry(
    scenario: Scenario, final_poses: Mapping[str, tuple[float, float]], robot: RobotConfig,
    start: tuple[float, float], final_tool: tuple[float, float] | None,
) -> dict[str, float | None]:
    """The ``free_space`` entry of summary.json: F before / after [m²] and growth [%] (free_space.py).

    F before is grown from ``start`` [m] with the scenario's object poses, F after from ``start`` with
    the final true poses, or from the tool's final position ``final_tool`` [m] when an object now
    covers the start. None values when a pose is missing or the areas cannot be computed.
    """
    empty: dict[str, float | None] = {"before_m2": None, "after_m2": None, "growth_percent": None}
    if set(final_poses) != {o.name for o in scenario.objects}:
        return empty
    r_t = robot.tool.radius
    start_after: tuple[float, float] | None = start
    for obj in scenario.objects:
        x, y = final_poses[obj.name]
        if math.hypot(x - start[0], y - start[1]) < obj.radius + r_t:
            start_after = final_tool
    if start_after is None:
        return empty
    try:
        change = scenario_free_space(scenario, final_poses, r_t, robot.reach, start, start_after=start_after)
    except FreeSpaceError:
        return empty
    return {"before_m2": change.before_m2, "after_m2": change.after_m2,
            "growth_percent": _number(change.growth_percent)}


def final_outcome(run_outcome: str, all_reached: bool) -> str:
    """The run's outcome checked against ground truth.

    A run that failed (a node died) or was aborted stays so. Otherwise it is ``reached`` when the
    tool really reached every target; a run the planner reported as reached but the ground truth
    does not confirm has ``failed``; a timeout stays a timeout.
    """
    if run_outcome not in OUTCOMES:
        raise ValueError(f"outcome must be one of {OUTCOMES}, got {run_outcome!r}")
    if run_outcome in ("failed", "aborted"):
        return run_outcome
    if all_reached:
        return "reached"
    return "failed" if run_outcome == "reached" else run_outcome


def summarize(
    trace: RunTrace, scenario: Scenario, run_outcome: str, bag: Path, extra: dict[str, Any] | None = None,
    robot: RobotConfig | None = None,
) -> dict[str, Any]:
    """The summary dictionary; ``outcome`` is ``final_outcome(run_outcome, every target reached)``.

    robot: tool radius, reach and home for ``free_space`` (default ``config/robot.yaml``).
    """
    robot = robot or load_robot_config()
    targets = np.array(scenario.targets)
    if trace.times.size:
        reach = target_reach_times(trace.times, trace.tool_positions, targets, scenario.target_tolerance)
    else:
        reach = [math.nan] * len(targets)
    all_reached = all(math.isfinite(t) for t in reach)
    max_force = max(trace.contact_force.values(), default=0.0)
    if trace.times.size:
        first, last = trace.tool_positions[0], trace.tool_positions[-1]
        start = (float(first[0]), float(first[1]))
        final_tool: tuple[float, float] | None = (float(last[0]), float(last[1]))
    else:
        start, final_tool = (float(robot.home_xy[0]), float(robot.home_xy[1])), None
    summary: dict[str, Any] = {
        "outcome": final_outcome(run_outcome, all_reached),
        "scenario": scenario.source,
        "targets": [
            {"position": list(t), "reached": math.isfinite(r), "time_s": r if math.isfinite(r) else None}
            for t, r in zip(scenario.targets, reach)
        ],
        "duration_s": float(trace.times[-1] - trace.times[0]) if trace.times.size else 0.0,
        "path_length_m": path_length(trace.tool_positions) if trace.times.size else 0.0,
        "max_tool_speed_mps": float(trace.tool_speeds.max()) if trace.times.size else 0.0,
        "max_contact_force_n": float(max_force),
        "contacts": [e.as_dict() for e in run_contacts(trace.objects)],
        "objects": object_entries(scenario, trace.objects, trace.tracks, trace.models),
        "free_space": free_space_entry(scenario, trace.object_end, robot, start, final_tool),
        "bag": str(bag),
    }
    summary.update(extra or {})
    return summary
