"""Lock-step runs do not depend on the machine's load (graph test): the same scenario with contact,
``bringup --fast``, once on an idle machine and once with every core busy with a CPU hog, gives the
same planner decisions, tick by tick, and the same outcome. Both runs use the default node set
without its real-time priorities and nice values: with them the nodes would mostly preempt the hog,
and the test would not show that the result does not depend on who gets the CPU when.

The comparison is exact: in lock-step every input of a planner tick is chosen by sim time
(imp_ros/core/lockstep.py), the physics is deterministic, and so is the skin's noise (seeded). Any
difference is a race left somewhere, not a tolerance to tune. The two bags end at different
ticks (the bringup stops the run when it sees the target reached, in wall time), and the recorder
may miss the very first intent, so the intents are compared tick by tick on the stamps both have.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from conftest import kill_children
from imp_ros.bag.reader import read_topic

REPO = Path(__file__).resolve().parents[1]
SCENARIO = "movable_on_line"  # touched at ~2 s, probed, pushed aside, reached at ~14 s
HOG = "while True: pass"


def plain_graph(path: Path) -> Path:
    """bringup/graph.yaml without scheduling: every node at normal priority, competing with the hog."""
    graph = yaml.safe_load((REPO / "bringup" / "graph.yaml").read_text())
    for node in graph["nodes"]:
        for key in ("realtime_priority", "lockstep_realtime_priority", "nice"):
            node.pop(key, None)
    path.write_text(yaml.safe_dump(graph))
    return path


def run(folder: Path, graph: Path) -> tuple[dict, list[tuple], str]:
    """``bringup --fast`` of SCENARIO: its summary, its /planner/intent sequence and its output."""
    result = subprocess.run([sys.executable, str(REPO / "bringup" / "bringup.py"), "--scenario", SCENARIO, "--fast",
                             "--graph", str(graph), "--record", str(folder), "--timeout", "120", "--no-plot"],
                            capture_output=True, text=True, timeout=180)
    log = result.stdout[-3000:] + result.stderr[-2000:]
    summary = json.loads((folder / "summary.json").read_text())
    intents = [((m.header.stamp.sec, m.header.stamp.nanosec),
                (m.intent, m.object_id, m.object_class, repr(m.confidence), m.contact_force, tuple(m.planned_state),
                 tuple(m.local_target), tuple(m.force)))
               for _, m in read_topic(folder / "bag", "/planner/intent")]  # repr: NaN (no object) equals NaN
    return summary, intents, log


@pytest.mark.graph
@pytest.mark.alone
def test_a_lockstep_run_with_contact_is_the_same_on_a_loaded_machine(tmp_path: Path) -> None:
    graph = plain_graph(tmp_path / "graph.yaml")
    idle, idle_intents, idle_log = run(tmp_path / "idle", graph)
    hogs = [subprocess.Popen([sys.executable, "-c", HOG]) for _ in range(os.cpu_count() or 2)]
    try:
        time.sleep(0.5)
        loaded, loaded_intents, loaded_log = run(tmp_path / "loaded", graph)
    finally:
        kill_children(hogs, timeout=5.0)
    logs = idle_log + loaded_log
    assert idle["outcome"] == loaded["outcome"] == "reached", logs
    # no wait gave up: a tick without its inputs (planner), a command without its tick (controller)
    assert "lock-step:" not in logs and "planner silent" not in logs, logs
    # by stamp: the recorder may miss the first intent (it subscribes once the topic appears) and the last ones
    idle_ticks, loaded_ticks = dict(idle_intents), dict(loaded_intents)
    common = sorted(set(idle_ticks) & set(loaded_ticks))
    assert len(common) > 95 * idle["targets"][0]["time_s"], "the comparison covers the run up to the reach"
    differing = next((t for t in common if idle_ticks[t] != loaded_ticks[t]), None)
    assert differing is None, f"tick {differing}: {idle_ticks[differing]} idle, {loaded_ticks[differing]} loaded"
    assert any(idle_ticks[t][0] == 1 for t in common), "it perceived: the contact was in the comparison"
    reached = idle["targets"][0]["time_s"]
    assert idle["targets"] == loaded["targets"]  # reach time
    assert first_touches(idle, reached) == first_touches(loaded, reached)
    assert displacement_at(tmp_path / "idle", reached) == displacement_at(tmp_path / "loaded", reached) > 0.01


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
