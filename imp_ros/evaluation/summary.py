"""The run summary (``summary.json``), computed from the bag alone, from ground truth.

The tool path comes from the recorded /joint_states through forward kinematics, not from what the
planner believed; contact forces from the fake hardware's /ground_truth/objects. A target counts
as reached at the first instant the tool is within the scenario's tolerance of it, after the
previous target was reached (the scenario visits targets in order). Schema: docs/summary.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from imp_ros.bag.reader import TopicNotInBagError, joint_states_arrays, read_topic
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.scenario import Scenario

OUTCOMES = ("reached", "failed", "timeout", "aborted")
GROUND_TRUTH_TOPIC = "/ground_truth/objects"


@dataclass(frozen=True)
class RunTrace:
    """What a run did: times [s], tool positions [m] (N, 3), tool speeds [m/s] (N,), peak contact force [N] per object."""

    times: np.ndarray
    tool_positions: np.ndarray
    tool_speeds: np.ndarray
    contact_force: dict[str, float]
    object_start: dict[str, tuple[float, float]]
    object_end: dict[str, tuple[float, float]]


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


def trace_from_bag(bag: Path, robot: RobotModel) -> RunTrace:
    """Tool path and speeds from /joint_states, contacts and object motion from the ground truth."""
    stamps, positions, velocities, _ = joint_states_arrays(bag)
    tool = np.zeros((len(stamps), 3))
    speeds = np.zeros(len(stamps))
    for i, (q, v) in enumerate(zip(positions, velocities)):
        tool[i], velocity = robot.tool_motion(q, v)
        speeds[i] = float(np.linalg.norm(velocity[:2]))
    force: dict[str, float] = {}
    start: dict[str, tuple[float, float]] = {}
    end: dict[str, tuple[float, float]] = {}
    try:
        truth = read_topic(bag, GROUND_TRUTH_TOPIC)
    except TopicNotInBagError:
        truth = []
    for _, msg in truth:
        for name, x, y, f in zip(msg.names, msg.x, msg.y, msg.contact_force):
            force[name] = max(force.get(name, 0.0), float(f))
            start.setdefault(name, (float(x), float(y)))
            end[name] = (float(x), float(y))
    return RunTrace(stamps, tool, speeds, force, start, end)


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
    trace: RunTrace, scenario: Scenario, run_outcome: str, bag: Path, extra: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The summary dictionary; ``outcome`` is ``final_outcome(run_outcome, every target reached)``."""
    targets = np.array(scenario.targets)
    if trace.times.size:
        reach = target_reach_times(trace.times, trace.tool_positions, targets, scenario.target_tolerance)
    else:
        reach = [math.nan] * len(targets)
    all_reached = all(math.isfinite(t) for t in reach)
    max_force = max(trace.contact_force.values(), default=0.0)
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
        "bag": str(bag),
    }
    summary.update(extra or {})
    return summary
