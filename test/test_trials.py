"""The perception–motion loop in-process (imp_ros/sim/closed_loop.py) on the shipped clutter scenario
that the graph's test does not run, judged by the issue's properties (imp_ros/sim/trial.py); and the
judge itself on made-up traces."""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest

from imp_ros import paths
from imp_ros.core.planning.belief import ObjectBelief
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.scenario import load_scenario
from imp_ros.core.planning.belief import Contact
from imp_ros.sim.closed_loop import LoopTrace, contacts_on
from imp_ros.sim.trial import INITIAL_FORCE, MAX_FORCE, judge, run_trials, seed_list

pytestmark = pytest.mark.background  # in-process computation only: beside any test, at idle priority

ROBOT = load_robot_config()
# the other shipped clutter scenarios run as the graph's processes, on the same core (test_graph_clutter.py)
IN_PROCESS = ("three_objects",)  # its objects are 20 cm tall: the wrist meets them first


def shipped(name: str):
    return load_scenario(paths.scenario_path(name), ROBOT.reach)


def trace(scenario, forces: np.ndarray, ends: np.ndarray, labels: list[str], contact_ids: np.ndarray,
          reached: float = 5.0) -> LoopTrace:
    """A made-up run of ``scenario``: per-tick forces (N, k), final positions (k, 2), final beliefs' labels,
    the ids of the skin's contacts on the objects (N, k)."""
    n, k = forces.shape
    starts = np.array([[o.x, o.y] for o in scenario.objects])
    positions = np.repeat(starts[None], n, axis=0)
    positions[-1] = ends
    beliefs = [ObjectBelief(i + 1, ends[i], o.radius, labels[i]) for i, o in enumerate(scenario.objects)]
    return LoopTrace(times=np.arange(n) * 0.01, tool=np.tile(ROBOT.home_xy, (n, 1)), speed=np.zeros(n),
                     intents=["approach"] * n, contact_objects=contact_ids, skin_force=np.zeros(n),
                     object_names=tuple(o.name for o in scenario.objects), object_positions=positions,
                     object_forces=forces, beliefs=beliefs, reached_times=(reached,))


def test_the_judge_names_each_broken_property():
    scenario = shipped("wall_with_gap")  # column_left, door, column_right
    forces = np.zeros((100, 3))
    forces[10:20, 0] = [INITIAL_FORCE + 0.5] + [1.0] * 9  # a hard first touch of a fixed column
    forces[60:70, 0] = 1.0  # and a second touch of it
    forces[30:50, 1] = MAX_FORCE + 1.0  # the door pushed too hard
    ends = np.array([[o.x, o.y] for o in scenario.objects])
    ends[1, 0] += 0.05
    ids = np.where(forces > 0.2, np.arange(1, 4), -1)  # the skin's contact on each object: its belief's id
    verdict = judge(scenario, trace(scenario, forces, ends, ["movable", "fixed", "fixed"], ids, math.nan))
    failures = verdict.failures()
    assert "target not reached" in failures
    assert any("column_left: first touch" in f for f in failures)
    assert any("column_left: fixed, touched 2 times" in f for f in failures)
    assert any("column_left: fixed read as movable" in f for f in failures)
    assert any("door: movable read as fixed" in f for f in failures)
    assert any(f.startswith("door: 31") for f in failures)
    assert not any("column_right" in f for f in failures), "never touched: not judged"
    assert verdict.objects[1].displacement == pytest.approx(0.05)


def test_a_clean_run_passes_and_its_free_space_grows_when_the_door_is_pushed_away():
    scenario = shipped("wall_with_gap")
    forces = np.zeros((100, 3))
    forces[10:40, 1] = np.r_[np.full(6, 0.8), np.full(24, 5.0)]  # a gentle touch, then the push
    ends = np.array([[o.x, o.y] for o in scenario.objects])
    ends[1] = [1.0, 0.35]  # the door pushed far out of the way
    ids = np.where(forces > 0.2, np.arange(1, 4), -1)
    verdict = judge(scenario, trace(scenario, forces, ends, ["unknown", "movable", "unknown"], ids))
    assert verdict.passed, verdict.failures()
    assert verdict.free_space["growth_percent"] > 0.0


@pytest.mark.parametrize("name", IN_PROCESS)
def test_a_shipped_clutter_scenario_is_solved_by_touch_in_process(name):
    verdict = next(run_trials([shipped(name)], workers=1))
    assert verdict.passed, verdict.failures()
    touched = [o for o in verdict.objects if o.touched]
    assert touched, "an object is on the way"
    assert all(o.displacement > 0.01 for o in touched if o.kind == "movable")


def test_trials_on_worker_processes_give_the_verdicts_of_one_process_in_order():
    scenarios = [shipped("fixed_on_line"), shipped("movable_on_line")]
    alone = list(run_trials(scenarios, time_limit=3.0, workers=1))
    pooled = list(run_trials(scenarios, time_limit=3.0, workers=2))
    assert [v.scenario for v in pooled] == ["fixed_on_line", "movable_on_line"]
    assert repr(pooled) == repr(alone), "bit for bit (repr: a target not reached is NaN)"
    with pytest.raises(ValueError, match="workers"):
        list(run_trials(scenarios, workers=0))


def test_an_empty_table_runs_in_the_loop_and_is_judged():
    """The default scenario has no objects: its trace has (N, 0) object arrays, not a crash."""
    verdict = next(run_trials([shipped("default")], time_limit=0.5, workers=1))
    assert verdict.objects == () and verdict.failures() == ["target not reached"]


def test_the_campaign_takes_seeds_and_ranges_and_refuses_what_is_neither():
    assert seed_list("0-3,28, 43") == [0, 1, 2, 3, 28, 43]
    assert seed_list("7") == [7]
    for bad in ("3-1", "a", "1-", "-2", "1,,2"):
        with pytest.raises(argparse.ArgumentTypeError):
            seed_list(bad)


def test_each_true_object_takes_the_id_of_the_skins_contact_on_it():
    """The tool between two objects: the planner's contact is the stronger one's; the judge reads each
    object's class from the contact on it, not from the planner's one contact."""
    centres, radii = np.array([[0.56, 0.0], [0.44, 0.0], [0.8, 0.3]]), np.array([0.04, 0.04, 0.05])
    weak = Contact(np.array([0.521, 0.0]), np.array([1.0, 0.0]), 0.5, object_id=7)
    strong = Contact(np.array([0.48, 0.0]), np.array([-1.0, 0.0]), 3.0, object_id=4, others=(weak,))
    np.testing.assert_array_equal(contacts_on(strong, centres, radii, 0.02), [7, 4, -1])
    np.testing.assert_array_equal(contacts_on(None, centres, radii, 0.02), [-1, -1, -1])
    far = Contact(np.array([0.2, -0.3]), np.array([1.0, 0.0]), 3.0, object_id=4)
    np.testing.assert_array_equal(contacts_on(far, centres, radii, 0.02), [-1, -1, -1])
