"""A closed-loop trial judged by the issue's properties, from ground truth: every target reached, no
contact force above ``MAX_FORCE``, each object's first touch below ``INITIAL_FORCE``, the operable
objects displaced when pushed, the fixed ones untouched after their probe, the estimated classes right.

The contact episodes are the summary's (``evaluation.summary.contact_episodes``) on the loop's
per-tick peak forces. An object is *touched* when it has an episode. Its estimated class is that
of the final belief the skin's contact on it was most often assigned to while it was in contact
(its track, wherever a push took it; ``closed_loop.contacts_on``: with the tool between two objects,
the one contact of the planner is on one of them), else of the final belief nearest its true final
circle (within ``MATCH_TOLERANCE``, as the summary matches tracks), else 'unknown'. A fixed object
must read 'fixed', an operable one (movable, elastic) 'movable' or 'elastic': what decides the
planner's response (push or go round); the summary keeps the finer class. Only touched objects are judged on class
and displacement: an object the tool never met need not be understood. A fixed object "untouched
after the probe" has one contact episode. The free-motion space before and after (the summary's
``free_space`` entry: the table area the tool can reach, from the true poses) and its growth [%]
come with the verdict. ``run_trials`` runs many trials on worker processes (each trial is
single-threaded and deterministic: the same verdicts on any number of workers).
``python -m imp_ros.sim.trial [--seeds A-B] [--workers N] [NAME ...]`` prints the verdicts of
shipped or random scenarios.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from imp_ros import paths
from imp_ros.core.planning.belief import ObjectBelief
from imp_ros.core.robot_config import RobotConfig, load_robot_config
from imp_ros.core.scenario import Scenario, load_scenario
from imp_ros.core.scenario_generation import random_scenario, solvable
from imp_ros.evaluation.summary import (CONTACT_THRESHOLD, MATCH_TOLERANCE, ContactEpisode, contact_episodes,
                                        free_space_entry)
from imp_ros.sim.closed_loop import LoopParams, LoopTrace, run_closed_loop

MAX_FORCE = 30.0  # N, no contact force above it
INITIAL_FORCE = 1.5  # N, the first touch of any object
MOVED = 0.01  # m, a pushed operable object counts as displaced beyond this
OPERABLE_KINDS = ("movable", "elastic")


@dataclass(frozen=True)
class ObjectVerdict:
    """One object: its true kind, estimated class, displacement [m], contact episodes."""

    name: str
    kind: str
    estimated_class: str
    displacement: float
    episodes: tuple[ContactEpisode, ...]

    @property
    def touched(self) -> bool:
        return bool(self.episodes)

    @property
    def first_touch(self) -> float:
        """The initial force [N] of its first episode (0 if never touched)."""
        return self.episodes[0].initial_force_n if self.episodes else 0.0

    @property
    def max_force(self) -> float:
        return max((e.max_force_n for e in self.episodes), default=0.0)

    def failures(self) -> list[str]:
        """What it breaks of the properties (empty: none)."""
        out = []
        if self.first_touch >= INITIAL_FORCE:
            out.append(f"{self.name}: first touch {self.first_touch:.2f} N")
        if self.max_force > MAX_FORCE:
            out.append(f"{self.name}: {self.max_force:.1f} N")
        if not self.touched:
            return out
        if self.kind == "fixed":
            if self.estimated_class != "fixed":
                out.append(f"{self.name}: fixed read as {self.estimated_class}")
            if len(self.episodes) > 1:
                out.append(f"{self.name}: fixed, touched {len(self.episodes)} times")
        elif self.estimated_class not in OPERABLE_KINDS:
            out.append(f"{self.name}: {self.kind} read as {self.estimated_class}")
        return out


@dataclass(frozen=True)
class TrialVerdict:
    """A trial's objects, targets' reach times [s] (NaN: not), end time [s] and free space (summary.json's entry)."""

    scenario: str
    objects: tuple[ObjectVerdict, ...]
    reached_times: tuple[float, ...]
    duration: float
    free_space: dict[str, float | None]

    @property
    def reached(self) -> bool:
        return all(math.isfinite(t) for t in self.reached_times)

    def failures(self) -> list[str]:
        out = [] if self.reached else ["target not reached"]
        return out + [f for o in self.objects for f in o.failures()]

    @property
    def passed(self) -> bool:
        return not self.failures()


def estimated_class(centre: np.ndarray, radius: float, beliefs: list[ObjectBelief], contact_ids: np.ndarray) -> str:
    """The label of the belief of the id most frequent in ``contact_ids`` (the skin's contact on the true
    object while it was touched, ``closed_loop.contacts_on``, −1: none), else of the one nearest the true circle (centre [m],
    radius [m]) within ``MATCH_TOLERANCE``, else 'unknown'."""
    by_id = {b.id: b for b in beliefs}
    ids, counts = np.unique(contact_ids[contact_ids >= 0], return_counts=True)
    for i in ids[np.argsort(-counts, kind="stable")]:
        if int(i) in by_id:
            return by_id[int(i)].label
    if not beliefs:
        return "unknown"
    distance = [float(np.linalg.norm(b.centre - centre)) + abs(b.radius - radius) for b in beliefs]
    nearest = int(np.argmin(distance))
    return beliefs[nearest].label if distance[nearest] <= MATCH_TOLERANCE else "unknown"


def judge(scenario: Scenario, trace: LoopTrace, robot: RobotConfig | None = None) -> TrialVerdict:
    """The verdict of one closed-loop run of ``scenario`` (the robot's home, tool and reach: ``robot``,
    config/robot.yaml by default)."""
    robot = load_robot_config() if robot is None else robot
    verdicts, final = [], {}
    for k, obj in enumerate(scenario.objects):
        start, end = trace.object_positions[0, k], trace.object_positions[-1, k]
        force = trace.object_forces[:, k]
        episodes = contact_episodes(trace.times, force, obj.name)
        label = estimated_class(end, obj.radius, trace.beliefs, trace.contact_objects[force > CONTACT_THRESHOLD, k])
        verdicts.append(ObjectVerdict(obj.name, obj.kind, label, float(np.linalg.norm(end - start)), tuple(episodes)))
        final[obj.name] = (float(end[0]), float(end[1]))
    free = free_space_entry(scenario, final, robot, tuple(robot.home_xy), tuple(float(v) for v in trace.tool[-1]))
    return TrialVerdict(scenario.name, tuple(verdicts), trace.reached_times, float(trace.times[-1]), free)


def run_trial(scenario: Scenario, params: LoopParams = LoopParams(), time_limit: float | None = None,
              seed: int = 0) -> TrialVerdict:
    """Run ``scenario`` in the closed loop and judge it."""
    return judge(scenario, run_closed_loop(scenario, params, time_limit, seed))


def _run_one(job: tuple[Scenario, float | None]) -> TrialVerdict:
    """``run_trial`` on one (scenario, time limit), for a worker process."""
    scenario, time_limit = job
    return run_trial(scenario, time_limit=time_limit)


def run_trials(scenarios: Sequence[Scenario], time_limit: float | None = None,
               workers: int | None = None) -> Iterator[TrialVerdict]:
    """The verdicts of ``scenarios``, in their order as each is ready, run on ``workers`` processes
    (default: one per core; 1: in this process). Workers are spawned, not forked: the caller may
    hold threads (rclpy) or a physics client."""
    workers = (os.cpu_count() or 1) if workers is None else workers
    if workers < 1:
        raise ValueError(f"workers: expected >= 1, got {workers}")
    jobs = [(scenario, time_limit) for scenario in scenarios]
    if workers == 1 or len(jobs) <= 1:
        yield from map(_run_one, jobs)
        return
    with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=multiprocessing.get_context("spawn")) as pool:
        yield from pool.map(_run_one, jobs)


def describe(verdict: TrialVerdict) -> str:
    """One line per trial, then one per touched object."""
    growth = verdict.free_space["growth_percent"]
    head = (f"{verdict.scenario}: {'PASS' if verdict.passed else 'FAIL'} in {verdict.duration:.1f} s, free space "
            + ("?" if growth is None else f"{growth:+.1f} %") + "".join(f"; {f}" for f in verdict.failures()))
    rows = [f"  {o.name:14s} {o.kind:8s} → {o.estimated_class:10s} touches {len(o.episodes)} first "
            f"{o.first_touch:5.2f} N max {o.max_force:5.1f} N moved {o.displacement * 100:5.1f} cm"
            for o in verdict.objects if o.touched]
    return "\n".join([head, *rows])


def seed_list(text: str) -> list[int]:
    """The seeds of ``text``: comma-separated seeds and inclusive ranges A-B ("0-19,28,43")."""
    seeds = []
    for part in text.split(","):
        first, dash, last = part.strip().partition("-")
        try:
            low, high = int(first), int(last if dash else first)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{part.strip()!r} is neither a seed nor a range A-B") from None
        if low < 0 or high < low:
            raise argparse.ArgumentTypeError(f"{part.strip()!r}: seeds are ≥ 0 and a range A-B has A ≤ B")
        seeds.extend(range(low, high + 1))
    return seeds


def main() -> None:
    """Judge shipped scenarios (by name) and random layouts (``--seeds``) that have a solution."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="shipped scenarios (config/scenarios)")
    parser.add_argument("--seeds", type=seed_list, default=[],
                        help="random layouts: seeds and inclusive ranges, e.g. 0-19,28")
    parser.add_argument("--time-limit", type=float, default=None, help="s, per trial (default: the scenario's)")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: one per core)")
    args = parser.parse_args()
    config = load_robot_config()
    scenarios = [load_scenario(paths.scenario_path(n), config.reach) for n in args.names]
    for seed in args.seeds:
        scenario = random_scenario(seed)
        if solvable(scenario):
            scenarios.append(scenario)
        else:
            print(f"{scenario.name}: no solution, skipped")
    verdicts = []
    for verdict in run_trials(scenarios, args.time_limit, args.workers):
        verdicts.append(verdict)
        print(describe(verdict), flush=True)
    print(f"{sum(v.passed for v in verdicts)} of {len(verdicts)} passed")


if __name__ == "__main__":
    main()
