"""Run summary extensions (imp_ros.evaluation.summary, plot): contact episodes from the true contact
force, understanding tracks matched to true objects, the free-space entry, and summarize + plot on a
small synthetic bag written with RunBagWriter (with and without /planner/intent). No simulator, no
ROS nodes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from imp_ros.bag.typestore import make_typestore
from imp_ros.bag.writer import RunBagWriter
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import RobotConfig
from imp_ros.core.scenario import Scenario, parse_scenario
from imp_ros.evaluation.free_space import FreeSpaceError, scenario_free_space
from imp_ros.evaluation.plot import plot_run
from imp_ros.evaluation.summary import (
    ContactModelEntry,
    ObjectTruth,
    TrackRecord,
    contact_episodes,
    free_space_entry,
    match_tracks,
    object_entries,
    summarize,
    trace_from_bag,
)

STORE = make_typestore()
DT = 0.01  # s, ground-truth period (100 Hz, as the fake hardware)
JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
          "wrist_3_joint"]


def scenario_of(config: RobotConfig, objects: list[dict], targets: list[list[float]] | None = None) -> Scenario:
    """A validated scenario on the default table."""
    raw = {"name": "synthetic", "objects": objects, "targets": targets or [[0.6, 0.3]]}
    return parse_scenario(raw, config.reach, source="<synthetic>")


THREE = [
    {"name": "m1", "kind": "movable", "x": 0.55, "y": 0.0},
    {"name": "e1", "kind": "elastic", "x": 0.45, "y": -0.25, "stiffness": 400.0, "damping": 8.0},
    {"name": "f1", "kind": "fixed", "x": 0.70, "y": 0.25, "radius": 0.06},
]


# --- contact episodes -------------------------------------------------------------------------------


def series(duration: float, pieces: list[tuple[float, float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """Force samples every DT over [0, duration): value v on [t0, t1) for each (t0, t1, v), else 0."""
    t = np.round(np.arange(0.0, duration, DT), 6)
    f = np.zeros_like(t)
    for t0, t1, value in pieces:
        f[(t >= t0 - 1e-9) & (t < t1 - 1e-9)] = value
    return t, f


def test_no_episode_at_or_below_the_threshold() -> None:
    t, f = series(2.0, [(0.5, 1.5, 0.2)])
    assert contact_episodes(t, f) == []
    t, f = series(2.0, [(0.5, 1.5, 0.21)])
    (episode,) = contact_episodes(t, f, "a")
    assert (episode.object, episode.start_s, episode.end_s) == ("a", 0.5, 1.49)
    assert contact_episodes(t, np.full_like(f, np.nan)) == []


def test_short_gaps_merge_and_long_gaps_split_episodes() -> None:
    # in contact until 1.00 s and again from 1.10 s (0.1 s apart): one episode; until 1.99 s and
    # again from 2.10 s (0.11 s apart): two.
    t, f = series(4.0, [(0.5, 1.01, 1.0), (1.10, 2.0, 1.0), (2.10, 3.0, 1.0)])
    episodes = contact_episodes(t, f)
    assert [(e.start_s, e.end_s) for e in episodes] == [(0.5, 1.99), (2.1, 2.99)]
    assert len(contact_episodes(t, f, gap=0.2)) == 1


def test_initial_force_is_the_impact_peak_of_the_first_50_ms_and_max_the_whole_episode() -> None:
    # rising edge 1 N, impact peak 6 N 20 ms later, pushing at 1.5 N, a 9 N peak 60 ms after the start
    t, f = series(2.0, [(0.50, 0.51, 1.0), (0.52, 0.53, 6.0), (0.53, 1.5, 1.5), (0.56, 0.57, 9.0)])
    (episode,) = contact_episodes(t, f)
    assert episode.initial_force_n == 6.0 and episode.initial_time_s == 0.52
    assert episode.max_force_n == 9.0
    (wide,) = contact_episodes(t, f, initial_window=0.06)
    assert wide.initial_force_n == 9.0


# --- track-to-object matching ----------------------------------------------------------------------


def pushed_objects() -> dict[str, ObjectTruth]:
    """m1 pushed 0.2 m along +x between 1 and 3 s; e1 and f1 never move."""
    t = np.arange(0.0, 5.0, DT)
    x = 0.55 + 0.1 * np.clip(t - 1.0, 0.0, 2.0)
    m1 = ObjectTruth(t, np.column_stack([x, np.zeros_like(t)]), np.where((t > 1) & (t < 3), 1.0, 0.0), 0.05, "movable")
    e1 = ObjectTruth(t, np.tile([0.45, -0.25], (t.size, 1)), np.zeros_like(t), 0.05, "elastic")
    f1 = ObjectTruth(t, np.tile([0.70, 0.25], (t.size, 1)), np.zeros_like(t), 0.06, "fixed")
    return {"m1": m1, "e1": e1, "f1": f1}


def track_rows(rows: list[tuple[float, int, float, float, float]]) -> TrackRecord:
    """A TrackRecord from (time [s], id, x [m], y [m], radius [m]) rows; the last time's rows are final."""
    a = np.array(rows, dtype=float)
    return TrackRecord(a[:, 0], a[:, 1].astype(int), a[:, 2:4], a[:, 4], a[:, 0] == a[:, 0].max())


def test_a_pushed_object_is_matched_at_its_pose_of_the_time() -> None:
    objects = pushed_objects()
    # track 3 follows m1 (4 mm off), ends 0.2 m from m1's start; track 9 is nowhere near anything
    follow = [(t, 3, 0.554 + 0.1 * min(max(t - 1.0, 0.0), 2.0), 0.0, 0.051) for t in np.arange(0.5, 5.0, 0.5)]
    tracks = track_rows(follow + [(4.5, 9, 0.30, 0.30, 0.05)])
    assert match_tracks(tracks, objects) == {3: "m1"}
    # the last appearance alone, far from m1's start pose: still m1 (its pose at 4.5 s)
    assert match_tracks(track_rows([(4.5, 3, 0.754, 0.0, 0.05)]), objects) == {3: "m1"}
    # the same circle compared with a truth that had not moved yet would not match
    m1 = objects["m1"]
    still = {"m1": ObjectTruth(m1.times[:50], m1.xy[:50], m1.force[:50], 0.05, "movable")}
    assert match_tracks(track_rows([(4.5, 3, 0.754, 0.0, 0.05)]), still) == {}
    # a radius off by 4 cm is not within the circle distance tolerance
    assert match_tracks(track_rows([(4.5, 3, 0.75, 0.0, 0.09)]), objects) == {}


def test_object_entries_give_the_last_model_and_unknown_for_untouched_objects(config: RobotConfig) -> None:
    scenario = scenario_of(config, THREE)
    objects = pushed_objects()
    tracks = track_rows([(1.0, 3, 0.554, 0.0, 0.05), (4.0, 3, 0.754, 0.0, 0.05), (4.0, 7, 0.70, 0.251, 0.06)])
    models = {3: ContactModelEntry(4.0, 3, "movable", 0.4, 2.0, 1.1, 0.93)}
    entries = {e["name"]: e for e in object_entries(scenario, objects, tracks, models)}
    assert entries["m1"] == {"name": "m1", "true_kind": "movable", "track_id": 3, "estimated_class": "movable",
                             "stiffness_true": 0.0, "stiffness_est": 0.4, "confidence": 0.93,
                             "displacement_m": pytest.approx(0.2)}
    # seen by proximity (track 7) but never touched, and never seen at all: unknown, no estimates
    assert entries["f1"]["track_id"] == 7 and entries["f1"]["estimated_class"] == "unknown"
    assert entries["f1"]["stiffness_true"] is None and entries["f1"]["stiffness_est"] is None
    assert entries["e1"]["track_id"] is None and entries["e1"]["estimated_class"] == "unknown"
    assert entries["e1"]["stiffness_true"] == 400.0 and entries["e1"]["confidence"] is None
    assert entries["e1"]["displacement_m"] == 0.0
    none = {e["name"]: e for e in object_entries(scenario, {}, None, {})}
    assert none["m1"]["displacement_m"] is None and none["m1"]["estimated_class"] == "unknown"


# --- free space ------------------------------------------------------------------------------------


def test_free_space_entry_matches_the_helper_and_grows_from_the_tool_when_the_start_is_covered(
    config: RobotConfig,
) -> None:
    scenario = scenario_of(config, THREE)
    home = config.home_xy
    moved = {"m1": (0.75, 0.0), "e1": (0.45, -0.25), "f1": (0.70, 0.25)}
    entry = free_space_entry(scenario, moved, config, home, (0.6, 0.3))
    change = scenario_free_space(scenario, moved, config.tool.radius, config.reach, home)
    assert entry == {"before_m2": change.before_m2, "after_m2": change.after_m2,
                     "growth_percent": change.growth_percent}
    # m1 pushed onto the home pose: the after space is grown from the tool's final position
    onto = {**moved, "m1": (home[0] + 0.01, home[1])}
    entry = free_space_entry(scenario, onto, config, home, (0.6, 0.3))
    expected = scenario_free_space(scenario, onto, config.tool.radius, config.reach, home, start_after=(0.6, 0.3))
    assert entry["after_m2"] == expected.after_m2 and entry["after_m2"] > 0
    assert entry["growth_percent"] == pytest.approx(0.0, abs=0.5)  # m1 moved within the same component
    with pytest.raises(FreeSpaceError, match="inside object 0"):  # grown from home, as before the run
        scenario_free_space(scenario, onto, config.tool.radius, config.reach, home)
    # no final tool position, or a pose missing: nulls, no exception
    assert free_space_entry(scenario, onto, config, home, None) == dict.fromkeys(entry)
    assert free_space_entry(scenario, {"m1": (0.75, 0.0)}, config, home, (0.6, 0.3)) == dict.fromkeys(entry)


# --- summarize + plot on a synthetic bag -----------------------------------------------------------


def header(stamp_ns: int) -> object:
    """A std_msgs/Header stamped ``stamp_ns`` [ns], frame world."""
    types = STORE.types
    time_msg = types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    return types["std_msgs/msg/Header"](stamp=time_msg, frame_id="world")


def write_bag(bag: Path, config: RobotConfig, with_intent: bool, with_truth: bool = True) -> None:
    """6 s of a run: the tool swings about the base axis; m1 is pushed 0.1 m with an impact peak at 1 s,
    f1 is touched at 4.5 s, e1 never; tracks on m1, f1 and a spurious one; models; intent (optional)."""
    types = STORE.types
    cdr = STORE.serialize_cdr
    guess = np.array(config.joint_guess)
    with RunBagWriter(bag) as writer:
        joints = writer.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        truth = writer.add_topic("/ground_truth/objects", "imp_msgs/msg/ObjectStates") if with_truth else None
        tracks = writer.add_topic("/understanding/objects", "imp_msgs/msg/ObjectList")
        models = writer.add_topic("/understanding/contact_models", "imp_msgs/msg/ContactModels")
        intent = writer.add_topic("/planner/intent", "imp_msgs/msg/MotionIntent") if with_intent else None
        for i in range(600):
            t = i * DT
            stamp = i * 10**7  # ns: the header stamp and the bag time
            q = guess + np.array([0.3 * math.sin(0.5 * t), 0, 0, 0, 0, 0])
            v = np.array([0.15 * math.cos(0.5 * t), 0, 0, 0, 0, 0])
            writer.write(joints, stamp, cdr(types["sensor_msgs/msg/JointState"](
                header=header(stamp), name=JOINTS, position=q, velocity=v, effort=np.zeros(0)),
                "sensor_msgs/msg/JointState"))
            m1_x = 0.55 + 0.05 * min(max(t - 1.0, 0.0), 2.0)
            force = [5.0 if abs(t - 1.01) < 1e-6 else (1.2 if 1.0 <= t < 3.0 else 0.0), 0.0,
                     2.0 if 4.5 <= t < 4.8 else 0.0]
            if truth is not None:
                writer.write(truth, stamp, cdr(types["imp_msgs/msg/ObjectStates"](
                    header=header(stamp), names=["m1", "e1", "f1"], kinds=["movable", "elastic", "fixed"],
                    x=np.array([m1_x, 0.45, 0.70]), y=np.array([0.0, -0.25, 0.25]), z=np.full(3, 0.1),
                    yaw=np.zeros(3), radius=np.array([0.05, 0.05, 0.06]), contact_force=np.array(force)),
                    "imp_msgs/msg/ObjectStates"))
            if intent is not None:
                writer.write(intent, stamp, cdr(types["imp_msgs/msg/MotionIntent"](
                    header=header(stamp), intent=1 if 1.0 <= t < 2.0 else 0, object_id=3 if 1.0 <= t < 3.0 else -1,
                    object_class="unknown", confidence=math.nan, contact_force=force[0],
                    planned_state=np.array([0.6, 0.3]), local_target=np.array([0.6, 0.3]), force=np.zeros(2),
                    contact_stamp=header(0).stamp),
                    "imp_msgs/msg/MotionIntent"))
            if i % 20 == 0 and t >= 0.5:
                ids, xs, ys, rs = [3, 9], [m1_x + 0.003, 0.3], [0.0, 0.3], [0.051, 0.05]
                if t >= 4.6:
                    ids, xs, ys, rs = ids + [7], xs + [0.70], ys + [0.252], rs + [0.06]
                n = len(ids)
                writer.write(tracks, stamp, cdr(types["imp_msgs/msg/ObjectList"](
                    header=header(stamp), ids=np.array(ids, dtype=np.uint32), x=np.array(xs), y=np.array(ys),
                    radius=np.array(rs), classes=np.zeros(n, dtype=np.uint8), last_seen=np.full(n, t),
                    hits=np.full(n, 50, dtype=np.uint32)), "imp_msgs/msg/ObjectList"))
                model_ids = [3] + ([7] if t >= 4.8 else [])
                labels = ["unknown" if t < 2.0 else "movable"] + (["fixed"] if t >= 4.8 else [])
                k = len(model_ids)
                writer.write(models, stamp, cdr(types["imp_msgs/msg/ContactModels"](
                    header=header(stamp), object_ids=np.array(model_ids, dtype=np.uint32),
                    stiffness=np.array([0.5 / t] + [5e4] * (k - 1)), damping=np.full(k, 2.0),
                    constant_force=np.full(k, 1.1), covariance=np.zeros(9 * k), criterion=np.ones(k),
                    confidence=np.array([min(1.0, t / 5)] + [0.8] * (k - 1)), classes=labels,
                    pairs=np.full(k, 10, dtype=np.uint32)), "imp_msgs/msg/ContactModels"))


@pytest.mark.parametrize("with_intent", [True, False])
def test_summarize_and_plot_a_synthetic_bag(tmp_path: Path, config: RobotConfig, robot: RobotModel,
                                            with_intent: bool) -> None:
    bag = tmp_path / "bag"
    write_bag(bag, config, with_intent)
    scenario = scenario_of(config, THREE)
    trace = trace_from_bag(bag, robot)
    assert (trace.intent is not None) == with_intent
    summary = summarize(trace, scenario, "timeout", bag)
    json.dumps(summary, allow_nan=False)  # strict JSON: no NaN anywhere
    assert [c["object"] for c in summary["contacts"]] == ["m1", "f1"]
    m1, f1 = ([c["start_s"], c["end_s"], c["initial_force_n"], c["max_force_n"]] for c in summary["contacts"])
    assert m1 == pytest.approx([1.0, 2.99, 5.0, 5.0]) and f1 == pytest.approx([4.5, 4.79, 2.0, 2.0])
    objects = {e["name"]: e for e in summary["objects"]}
    assert set(objects["m1"]) == {"name", "true_kind", "track_id", "estimated_class", "stiffness_true",
                                  "stiffness_est", "confidence", "displacement_m"}
    assert (objects["m1"]["track_id"], objects["m1"]["estimated_class"]) == (3, "movable")
    assert objects["m1"]["stiffness_est"] == pytest.approx(0.5 / 5.8) and objects["m1"]["confidence"] == 1.0
    assert objects["m1"]["displacement_m"] == pytest.approx(0.1)
    assert (objects["f1"]["track_id"], objects["f1"]["estimated_class"]) == (7, "fixed")
    e1 = objects["e1"]
    assert (e1["track_id"], e1["estimated_class"], e1["stiffness_est"]) == (None, "unknown", None)
    free = summary["free_space"]
    assert free["before_m2"] > 0 and free["after_m2"] > 0 and free["growth_percent"] is not None
    png = plot_run(trace, scenario, summary, tmp_path / "plot.png")  # its time is not bounded: beside load it varies
    assert png.stat().st_size > 10_000


def test_summary_without_ground_truth_has_empty_entries(tmp_path: Path, config: RobotConfig, robot: RobotModel) -> None:
    bag = tmp_path / "bag"
    write_bag(bag, config, with_intent=False, with_truth=False)
    scenario = scenario_of(config, THREE)
    trace = trace_from_bag(bag, robot)
    summary = summarize(trace, scenario, "timeout", bag)
    assert summary["contacts"] == []
    assert summary["free_space"] == {"before_m2": None, "after_m2": None, "growth_percent": None}
    assert all(e["estimated_class"] == "unknown" and e["displacement_m"] is None for e in summary["objects"])
    assert plot_run(trace, scenario, summary, tmp_path / "plot.png").stat().st_size > 10_000


def test_a_bag_with_only_the_intent_gives_an_empty_summary_and_a_plot(tmp_path: Path, config: RobotConfig,
                                                                      robot: RobotModel) -> None:
    bag = tmp_path / "bag"
    with RunBagWriter(bag) as writer:
        intent = writer.add_topic("/planner/intent", "imp_msgs/msg/MotionIntent")
        for i in range(10):
            writer.write(intent, i * 10**7, STORE.serialize_cdr(STORE.types["imp_msgs/msg/MotionIntent"](
                header=header(i * 10**7), intent=i % 2, object_id=-1, object_class="", confidence=math.nan,
                contact_force=0.0, planned_state=np.zeros(2), local_target=np.zeros(2), force=np.zeros(2),
                contact_stamp=header(0).stamp),
                "imp_msgs/msg/MotionIntent"))
    scenario = scenario_of(config, THREE)
    trace = trace_from_bag(bag, robot)
    summary = summarize(trace, scenario, "failed", bag)
    assert summary["duration_s"] == 0.0 and summary["contacts"] == [] and summary["free_space"]["after_m2"] is None
    assert trace.intent is not None and trace.intent.intent.tolist() == [0, 1] * 5
    assert plot_run(trace, scenario, summary, tmp_path / "plot.png").exists()
