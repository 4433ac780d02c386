"""The perception–motion loop in the running graph (separate processes, lock-step): the shipped clutter
scenarios, judged from their summary.json (ground truth and the recorded understanding); and a
lock-step run's independence of the machine's load.

Lock-step runs do not depend on the load: ``movable_on_line`` (touched at ~2 s, probed, pushed aside,
reached at ~14 s), run once with the default node set beside the suite's other tests and once alone
with every core busy with a CPU hog and the node set without its real-time priorities and nice values
(with them the nodes would mostly preempt the hog, and the test would not show that the result does
not depend on who gets the CPU when), gives the same planner decisions, tick by tick, and the same
outcome. The comparison is exact: in lock-step every input of a planner tick is chosen by sim time
(imp_ros/core/lockstep.py), the physics is deterministic, and so is the skin's noise (seeded). Any
difference is a race left somewhere, not a tolerance to tune. The two bags end at different ticks
(the bringup stops the run when it sees the target reached, in wall time), and the recorder may miss
the very first intent, so the intents are compared tick by tick on the stamps both have.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from conftest import kill_children
from imp_ros.bag.reader import read_topic

REPO = Path(__file__).resolve().parents[1]
GRAPH = REPO / "bringup" / "graph.yaml"
MAX_FORCE = 30.0  # N, no contact force above it
INITIAL_FORCE = 1.5  # N, the first touch of any object
MOVED = 0.01  # m, a movable object counts as displaced beyond this
CLUTTER_SCENARIOS = ("fixed_on_line", "movable_on_line", "elastic_on_line", "wall_with_gap", "cabinet")
LOAD_SCENARIO = "movable_on_line"  # the run compared with one on a loaded machine
HOG = "while True: pass"


@dataclass(frozen=True)
class Run:
    """A finished ``bringup --fast`` run: its folder, summary.json and the end of its output."""

    folder: Path
    summary: dict
    log: str

    def intents(self) -> dict[tuple[int, int], tuple]:
        """Its /planner/intent messages by stamp (sec, nanosec): the decision and what it acts on."""
        return {(m.header.stamp.sec, m.header.stamp.nanosec):
                (m.intent, m.object_id, m.object_class, repr(m.confidence), m.contact_force, tuple(m.planned_state),
                 tuple(m.local_target), tuple(m.force))  # repr: NaN (no object) equals NaN
                for _, m in read_topic(self.folder / "bag", "/planner/intent")}


def run_scenario(name: str, folder: Path, graph: Path = GRAPH) -> Run:
    """``bringup --fast`` of a shipped scenario on the node set ``graph``."""
    result = subprocess.run([sys.executable, str(REPO / "bringup" / "bringup.py"), "--scenario", name, "--fast",
                             "--graph", str(graph), "--record", str(folder), "--timeout", "400"],
                            capture_output=True, text=True, timeout=460)
    log = result.stdout[-4000:] + result.stderr[-2000:]
    return Run(folder, json.loads((folder / "summary.json").read_text()), log)


@pytest.fixture(scope="module")
def shipped_run(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], Run]:
    """The run of a shipped scenario on the default node set, made once for the module's tests."""
    runs: dict[str, Run] = {}

    def get(name: str) -> Run:
        if name not in runs:
            runs[name] = run_scenario(name, tmp_path_factory.mktemp(name) / "run")
        return runs[name]

    return get


@pytest.mark.graph
@pytest.mark.parametrize("name", CLUTTER_SCENARIOS)
def test_the_target_behind_an_object_is_reached_by_touch_gently_and_the_object_understood(name, shipped_run):
    run = shipped_run(name)
    summary = run.summary
    assert summary["outcome"] == "reached", run.log
    contacts, objects = summary["contacts"], summary["objects"]
    assert contacts, "the object is on the way: it is touched"
    assert all(c["max_force_n"] < MAX_FORCE for c in contacts), contacts
    first = {}
    for c in contacts:
        first.setdefault(c["object"], c)
    assert all(c["initial_force_n"] < INITIAL_FORCE for c in first.values()), contacts
    touched = {c["object"] for c in contacts}
    for obj in (o for o in objects if o["name"] in touched):  # one the tool never met need not be understood
        if obj["true_kind"] == "fixed":
            assert obj["estimated_class"] == "fixed", objects
            assert obj["displacement_m"] < 0.001
            assert sum(c["object"] == obj["name"] for c in contacts) == 1, "untouched after the probe"
        else:
            assert obj["estimated_class"] in ("movable", "elastic"), objects  # operable: pushed
    assert all(o["displacement_m"] > MOVED for o in objects if o["true_kind"] == "movable" and o["name"] in touched)
    if name == "cabinet":  # no collision-free path: the pushed door opens the free space
        assert summary["free_space"]["growth_percent"] > 0.0, summary["free_space"]
    intents = [decision[0] for decision in run.intents().values()]
    assert intents[0] == 0 and 1 in intents, "it approached, then perceived (a probed movable object may slide"
    # all the way to the target under the probe: the run can end while perceiving)


def plain_graph(path: Path) -> Path:
    """bringup/graph.yaml without scheduling: every node at normal priority, competing with the hog."""
    graph = yaml.safe_load(GRAPH.read_text())
    for node in graph["nodes"]:
        for key in ("realtime_priority", "lockstep_realtime_priority", "nice"):
            node.pop(key, None)
    path.write_text(yaml.safe_dump(graph))
    return path


@pytest.mark.graph
@pytest.mark.alone
def test_a_lockstep_run_with_contact_is_the_same_on_a_loaded_machine(shipped_run, tmp_path: Path) -> None:
    shared = shipped_run(LOAD_SCENARIO)
    hogs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(os.cpu_count() or 2)]
    try:
        time.sleep(0.5)
        loaded = run_scenario(LOAD_SCENARIO, tmp_path / "loaded", plain_graph(tmp_path / "graph.yaml"))
    finally:
        kill_children(hogs, timeout=5.0)
    assert shared.summary["outcome"] == loaded.summary["outcome"] == "reached", shared.log + loaded.log
    # no wait gave up: a tick without its inputs (planner), a command without its tick (controller)
    for log in (shared.log, loaded.log):
        assert "lock-step:" not in log and "planner silent" not in log, log
    # by stamp: the recorder may miss the first intent (it subscribes once the topic appears) and the last ones
    shared_ticks, loaded_ticks = shared.intents(), loaded.intents()
    common = sorted(set(shared_ticks) & set(loaded_ticks))
    reached = shared.summary["targets"][0]["time_s"]
    assert len(common) > 95 * reached, "the comparison covers the run up to the reach"
    differing = next((t for t in common if shared_ticks[t] != loaded_ticks[t]), None)
    assert differing is None, f"tick {differing}: {shared_ticks[differing]} shared, {loaded_ticks[differing]} loaded"
    assert any(shared_ticks[t][0] == 1 for t in common), "it perceived: the contact was in the comparison"
    assert shared.summary["targets"] == loaded.summary["targets"]  # reach time
    assert first_touches(shared.summary, reached) == first_touches(loaded.summary, reached)
    assert displacement_at(shared.folder, reached) == displacement_at(loaded.folder, reached) > 0.01


def first_touches(summary: dict, until: float) -> list[tuple[float, float]]:
    """(start [s], initial force [N]) of the contact episodes that began before ``until`` [s]."""
    return [(c["start_s"], c["initial_force_n"]) for c in summary["contacts"] if c["start_s"] < until]


def displacement_at(folder: Path, when: float) -> float:
    """How far [m] the first object had moved from its start at sim time ``when`` [s] (ground truth)."""
    poses = [(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.x[0], m.y[0])
             for _, m in read_topic(folder / "bag", "/ground_truth/objects")]
    _, x0, y0 = poses[0]
    _, x, y = max((p for p in poses if p[0] <= when + 1e-6), key=lambda p: p[0])
    return ((x - x0) ** 2 + (y - y0) ** 2) ** 0.5
