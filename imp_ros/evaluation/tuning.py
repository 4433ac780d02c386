"""Offline tuning: the environment understanding over a recorded bag, for one or more parameter sets.

    python -m imp_ros.evaluation.tuning bags/movable_on_line --set default: \\
        --set cautious:classifier.confidence_threshold=0.9,forgetting=0.99 [--plot tuning.png]

Each set is ``NAME:key=value,...`` over ``EnvironmentParams`` (dotted for its parts: ``tracker.gate``,
``classifier.min_force``, ``confidence.tolerance``, ``pairs.max_gap``); an empty list is the
defaults. Every /skin/taxels reading of the bag (each with the joint state it was placed with)
goes through ``EnvironmentModel.update`` as the understanding node would take it; the result per
object (matched to the /ground_truth/objects path passing nearest to its track, else by track id): its
class and when it was decided (the planner's decision: a class once found is kept), θ̂ = [K, D, C],
σ and pairs, side by side per set; the plot shows σ over time. A parameter set that does not exist,
or a value out of its range, is refused with the name of the parameter.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path

import numpy as np

from imp_ros.bag.reader import TopicNotInBagError, read_topic
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.skin.layout import default_layout_path, load_layout
from imp_ros.core.understanding.environment import EnvironmentModel, EnvironmentParams
from imp_ros.nodes.skin_messages import from_msg

MATCH_DISTANCE = 0.05  # m, a track this close to a true object's start or end position is that object


class TuningError(ValueError):
    """A parameter set that cannot be applied: unknown name, bad value."""


@dataclass
class ObjectHistory:
    """One object under one parameter set: its class, when decided, its last model, σ over time."""

    label: str = "unknown"
    decided_at: float = math.nan  # s, bag time of the first class other than unknown
    theta: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    confidence: float = 0.0
    pairs: int = 0
    times: list[float] = field(default_factory=list)
    sigma: list[float] = field(default_factory=list)
    centre: np.ndarray | None = None  # m, its track's circle centre when its model last changed


def parse_set(text: str) -> tuple[str, dict[str, str]]:
    """``NAME:key=value,...`` → (name, {key: value})."""
    name, _, assignments = text.partition(":")
    if not name:
        raise TuningError(f"--set {text!r}: expected NAME:key=value,...")
    values = {}
    for item in filter(None, assignments.split(",")):
        key, sep, value = item.partition("=")
        if not sep:
            raise TuningError(f"--set {text!r}: {item!r} is not key=value")
        values[key.strip()] = value.strip()
    return name, values


def with_values(params: object, values: dict[str, str], prefix: str = "") -> object:
    """``params`` (a frozen dataclass) with the dotted ``values`` set, each converted to its field's type."""
    names = {f.name: f for f in fields(params)}
    changes = {}
    for key, value in values.items():
        head, _, rest = key.partition(".")
        if head not in names:
            raise TuningError(f"parameter {prefix}{key} does not exist; {prefix.rstrip('.') or 'EnvironmentParams'} "
                              f"has {sorted(names)}")
        current = getattr(params, head)
        if rest:
            if not is_dataclass(current):
                raise TuningError(f"parameter {prefix}{head} has no part {rest}")
            changes[head] = with_values(changes.get(head, current), {rest: value}, f"{prefix}{head}.")
            continue
        try:
            changes[head] = type(current)(float(value) if isinstance(current, float) else int(value))
        except ValueError:
            raise TuningError(f"parameter {prefix}{key}: {value!r} is not a {type(current).__name__}") from None
    try:
        return replace(params, **changes)
    except ValueError as error:
        raise TuningError(f"{', '.join(prefix + k for k in values)}: {error}") from None


def object_paths(bag: Path) -> tuple[list[str], np.ndarray]:
    """The true objects' names and positions over time (T, k, 2) [m] from /ground_truth/objects (empty if none)."""
    try:
        messages = read_topic(bag, "/ground_truth/objects")
    except TopicNotInBagError:
        return [], np.empty((0, 0, 2))
    return list(messages[0][1].names), np.array([np.column_stack([m.x, m.y]) for _, m in messages])


def replay(bag: Path, params: EnvironmentParams) -> dict[int, ObjectHistory]:
    """The environment model over the bag's readings: a history per track id."""
    config = load_robot_config()
    robot = RobotModel(config.tool)
    model = EnvironmentModel(robot, load_layout(default_layout_path()), params)
    histories: dict[int, ObjectHistory] = {}
    for _, msg in read_topic(bag, "/skin/taxels"):
        reading = from_msg(msg, tuple(robot.joint_names))
        if reading is None or reading.joint_positions is None or reading.joint_velocities is None:
            continue
        update = model.update(reading, reading.joint_positions, reading.joint_velocities)
        changed = update.changed
        if changed is None or changed.estimate is None:
            continue
        history = histories.setdefault(changed.object_id, ObjectHistory())
        history.centre = next((t.centre for t in update.tracks if t.id == changed.object_id), history.centre)
        if changed.label != "unknown" and math.isnan(history.decided_at):
            history.decided_at = reading.stamp
        history.label = changed.label
        history.theta = tuple(float(v) for v in changed.estimate.theta)
        history.confidence, history.pairs = float(changed.estimate.confidence), int(changed.estimate.pairs)
        history.times.append(reading.stamp)
        history.sigma.append(history.confidence)
    return histories


def label_of(track_id: int, history: ObjectHistory, names: list[str], paths: np.ndarray) -> str:
    """The true object whose path (T, k, 2) [m] passes nearest to the track's last centre, within
    ``MATCH_DISTANCE``, else ``track <id>``."""
    if history.centre is not None and names:
        distance = np.linalg.norm(paths - history.centre, axis=2).min(axis=0)
        if distance.min() < MATCH_DISTANCE:
            return names[int(np.argmin(distance))]
    return f"track {track_id}"


def table(results: dict[str, dict[str, ObjectHistory]]) -> str:
    """Markdown table: one row per object, a column group per parameter set."""
    sets = list(results)
    objects = sorted({name for r in results.values() for name in r})
    header = "| object | " + " | ".join(f"{s}: class (decided at) | {s}: K, D, C | {s}: σ, pairs" for s in sets) + " |"
    lines = [header, "| --- " * (1 + 3 * len(sets)) + "|"]
    for name in objects:
        cells = []
        for s in sets:
            h = results[s].get(name)
            if h is None:
                cells += ["—", "—", "—"]
                continue
            cells += [f"{h.label} ({h.decided_at:.2f} s)", ", ".join(f"{v:.3g}" for v in h.theta),
                      f"{h.confidence:.2f}, {h.pairs}"]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(results: dict[str, dict[str, ObjectHistory]], path: Path) -> None:
    """σ over time per object, a line style per parameter set."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(7, 4))
    styles = ["-", "--", ":", "-."]
    for k, (set_name, histories) in enumerate(results.items()):
        for name, h in histories.items():
            axes.plot(h.times, h.sigma, styles[k % len(styles)], label=f"{set_name}: {name}")
    axes.set_xlabel("time [s]")
    axes.set_ylabel("perception confidence σ")
    axes.set_ylim(0.0, 1.05)
    axes.legend(fontsize="small")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def run(bag: Path, sets: list[str]) -> dict[str, dict[str, ObjectHistory]]:
    """Each parameter set over the bag: {set: {object: history}}."""
    names, paths = object_paths(bag)
    results = {}
    for text in sets or ["default:"]:
        name, values = parse_set(text)
        histories = replay(bag, with_values(EnvironmentParams(), values))
        results[name] = {label_of(i, h, names, paths): h for i, h in histories.items()}
    return results


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="rosbag2 folder with /skin/taxels")
    parser.add_argument("--set", action="append", default=[], help="NAME:key=value,... (repeatable)")
    parser.add_argument("--plot", type=Path, help="σ over time, one line per object and set")
    args = parser.parse_args(argv)
    try:
        results = run(args.bag, args.set)
    except (TuningError, TopicNotInBagError, FileNotFoundError) as error:
        raise SystemExit(f"tuning: {error}") from None
    print(table(results))
    if args.plot:
        plot(results, args.plot)
        print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
