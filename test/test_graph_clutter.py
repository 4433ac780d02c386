"""The perception–motion loop in the running graph (separate processes, lock-step): the shipped clutter
scenarios, judged from their summary.json (ground truth and the recorded understanding)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from imp_ros.bag.reader import read_topic

REPO = Path(__file__).resolve().parents[1]
MAX_FORCE = 30.0  # N, no contact force above it
INITIAL_FORCE = 1.5  # N, the first touch of any object
MOVED = 0.01  # m, a movable object counts as displaced beyond this
CLUTTER_SCENARIOS = ("fixed_on_line", "movable_on_line", "elastic_on_line", "wall_with_gap", "cabinet")


def run_scenario(name: str, folder: Path) -> dict:
    """``bringup --fast`` of a shipped scenario; its summary."""
    result = subprocess.run([sys.executable, str(REPO / "bringup" / "bringup.py"), "--scenario", name, "--fast",
                             "--record", str(folder), "--timeout", "400"], capture_output=True, text=True, timeout=460)
    summary = json.loads((folder / "summary.json").read_text())
    summary["log"] = result.stdout[-4000:] + result.stderr[-2000:]
    return summary


@pytest.mark.graph
@pytest.mark.parametrize("name", CLUTTER_SCENARIOS)
def test_the_target_behind_an_object_is_reached_by_touch_gently_and_the_object_understood(name, tmp_path):
    summary = run_scenario(name, tmp_path / "run")
    assert summary["outcome"] == "reached", summary["log"]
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
    intents = [m.intent for _, m in read_topic(tmp_path / "run" / "bag", "/planner/intent")]
    assert intents[0] == 0 and 1 in intents, "it approached, then perceived (a probed movable object may slide"
    # all the way to the target under the probe: the run can end while perceiving)
