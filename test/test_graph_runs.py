"""Whole runs through the bringup script, as a user starts them (graph tests)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from imp_ros.bag.reader import joint_states_arrays, topic_counts
from imp_ros.bag.typestore import make_typestore

REPO = Path(__file__).resolve().parents[1]
BRINGUP = [sys.executable, str(REPO / "bringup" / "bringup.py")]


def _nodes_on_this_domain() -> dict[int, str]:
    """The imp_ros node processes still running on this test's ROS domain: PID → module."""
    domain = os.environ["ROS_DOMAIN_ID"].encode()
    nodes = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            words = (entry / "cmdline").read_bytes().split(b"\0")
            environ = (entry / "environ").read_bytes()
        except OSError:
            continue
        module = next((w.decode() for w in words if w.startswith(b"imp_ros.nodes.")), None)
        if module and b"ROS_DOMAIN_ID=" + domain + b"\0" in environ:
            nodes[int(entry.name)] = module
    return nodes


@pytest.mark.graph
def test_default_scenario_reaches_every_target_and_records_a_readable_bag(tmp_path: Path) -> None:
    run = tmp_path / "run"
    result = subprocess.run([*BRINGUP, "--scenario", "default", "--record", str(run), "--fast", "--timeout", "400"],
                            capture_output=True, text=True, timeout=460)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    summary = json.loads((run / "summary.json").read_text())
    assert summary["outcome"] == "reached"
    assert all(t["reached"] for t in summary["targets"]) and len(summary["targets"]) == 3
    times = [t["time_s"] for t in summary["targets"]]
    assert times == sorted(times)
    assert 0.5 < summary["path_length_m"] < 1.2
    assert 0.0 < summary["max_tool_speed_mps"] < 0.1
    assert Path(summary["bag"]) == run / "bag"
    assert (run / "plot.png").stat().st_size > 10_000
    counts = topic_counts(run / "bag")
    for topic in ("/joint_states", "/clock", "/joint_command", "/planner/force", "/planner/status", "/ground_truth/objects",
                  "/skin/taxels", "/skin/contacts"):
        assert counts.get(topic, 0) > 0, f"{topic} missing from the bag: {counts}"
    stamps, positions, _, _ = joint_states_arrays(run / "bag")
    assert stamps[0] < 0.05, "the recorder starts first and the fake hardware last: the bag begins with the run"
    periods = np.diff(stamps)
    assert np.median(periods) == pytest.approx(0.002, abs=1e-6)
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert rate == pytest.approx(500.0, rel=0.01)
    assert positions.shape[1] == 6 and np.all(np.isfinite(positions))


@pytest.mark.graph
def test_admittance_mode_runs_on_the_planners_delta_v_alone(tmp_path: Path) -> None:
    run = tmp_path / "run"
    result = subprocess.run([*BRINGUP, "--scenario", "movable_on_line", "--mode", "admittance", "--record", str(run),
                             "--fast", "--no-plot", "--timeout", "240"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    summary = json.loads((run / "summary.json").read_text())
    assert summary["outcome"] == "reached" and summary["mode"] == "admittance"
    counts = topic_counts(run / "bag")
    assert counts.get("/planner/delta_v", 0) > 100 and "/planner/force" not in counts, counts
    assert counts["/planner/planned_pose"] == pytest.approx(counts["/planner/delta_v"] / 10, abs=2), counts


@pytest.mark.graph
def test_bad_scenario_file_gets_a_clear_error_and_starts_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects:\n  - {name: c1, x: 1.5, y: 0.0, kind: movable}\ntargets: [[0.6, 0.1]]\n")
    result = subprocess.run([*BRINGUP, "--scenario", str(bad), "--record", str(tmp_path / "run")],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert str(bad) in result.stderr and "off the table" in result.stderr and "c1" in result.stderr
    assert not (tmp_path / "run" / "bag").exists()


@pytest.mark.graph
@pytest.mark.parametrize("extra, message", [
    (["--realtime-factor", "0"], "not between 0.05 and 1"),
    (["--realtime-factor", "1.5"], "not between 0.05 and 1"),
    (["--realtime-factor", "half"], "'half' is not a number"),
    (["--realtime-factor", "0.5", "--fast"], "--fast is lock-step: choose one"),
])
def test_bringup_refuses_a_pacing_it_cannot_run(tmp_path: Path, extra: list[str], message: str) -> None:
    result = subprocess.run([*BRINGUP, "--record", str(tmp_path / "run"), *extra],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert message in result.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.graph
def test_node_refuses_an_out_of_range_parameter_with_a_clear_message() -> None:
    result = subprocess.run([sys.executable, "-m", "imp_ros.nodes.planner", "--ros-args", "-p", "attraction_gain:=-5.0"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "attraction_gain" in result.stderr and "out of range" in result.stderr


def _started_to_its_first_target(run: Path) -> subprocess.Popen:
    """A lock-step bringup of the default scenario, in a process group of its own (as a shell starts a
    command), once it has reached its first target (~10 s of sim time recorded, whatever the load) or
    60 s have passed."""
    bringup = subprocess.Popen([*BRINGUP, "--record", str(run), "--fast", "--no-plot"], process_group=0,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 60
    assert bringup.stdout is not None
    for line in bringup.stdout:
        if "target 1/3 reached" in line or time.monotonic() > deadline:
            break
    return bringup


def _assert_no_node_left() -> None:
    """Every node of this domain ends within 20 s (one still running is killed, and named)."""
    deadline = time.monotonic() + 20
    while _nodes_on_this_domain() and time.monotonic() < deadline:
        time.sleep(0.2)
    leftover = _nodes_on_this_domain()
    for pid in leftover:
        os.kill(pid, signal.SIGKILL)
    assert not leftover, f"nodes outlived their bringup by 20 s: {leftover}"


@pytest.mark.graph
def test_bringup_killed_by_sigkill_leaves_a_complete_bag_and_no_node_behind(tmp_path: Path) -> None:
    run = tmp_path / "run"
    bringup = _started_to_its_first_target(run)
    try:
        bringup.send_signal(signal.SIGKILL)
        bringup.wait(10)
    finally:
        if bringup.poll() is None:
            bringup.kill()
    _assert_no_node_left()
    with AnyReader([run / "bag"], default_typestore=make_typestore()) as reader:
        joint_states = [c for c in reader.connections if c.topic == "/joint_states"]
        assert joint_states and sum(c.msgcount for c in joint_states) > 500


@pytest.mark.graph
def test_ctrl_c_stops_every_node_and_loses_nothing_from_the_bag(tmp_path: Path) -> None:
    """SIGINT to the bringup's process group, as Ctrl-C in its terminal: the nodes, in groups of their
    own, get theirs from the bringup, in order; the bag has every joint state up to the stop."""
    run = tmp_path / "run"
    bringup = _started_to_its_first_target(run)
    try:
        os.killpg(bringup.pid, signal.SIGINT)
        output = bringup.communicate(timeout=60)[0]
    finally:
        if bringup.poll() is None:
            bringup.kill()
    assert bringup.returncode == 1 and "run over: aborted (interrupted)" in output, output[-3000:]
    _assert_no_node_left()
    assert json.loads((run / "summary.json").read_text())["outcome"] == "aborted"
    stamps, _, _, _ = joint_states_arrays(run / "bag")
    assert stamps[0] < 0.05 and stamps[-1] > 5.0, (stamps[0], stamps[-1])
    assert np.max(np.diff(stamps)) == pytest.approx(0.002, abs=1e-6), "no joint state missing"
