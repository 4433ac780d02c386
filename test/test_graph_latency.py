"""A real-time run with a contact through the bringup (graph tests): the controller's end-to-end
reaction latency on /diagnostics, and a bag that has every topic from the run's start; the fake
hardware's pacing below the wall clock.

Times are not asserted (the benchmark measures them: ./imp bench --only latency); only that the
reading is there, counts reactions and is a finite positive time made of its segments.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REALTIME_FACTOR, Graph, node_spec, ros_participant, spin_once, wait_until
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from imp_ros.bag.reader import diagnostics_history, read_topic, status_values

REPO = Path(__file__).resolve().parents[1]
STAMP_ERROR_MS = 1.0  # ms, bound on the driver bridge's error in a frame's sensing stamp (docs/BENCHMARKS.md: 0.05-0.41)


@pytest.fixture(scope="module")
def real_time_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The bag of one real-time run of movable_on_line, shared by the tests of this module."""
    run = tmp_path_factory.mktemp("latency") / "run"
    # Real time (no --fast), paced at REALTIME_FACTOR: the latency is wall time. The tool meets the
    # cylinder ~3 s of sim time into the run; the run ends when the target is reached or at the wall-clock
    # limit (10 s of sim time), whichever comes first.
    result = subprocess.run([sys.executable, str(REPO / "bringup" / "bringup.py"), "--scenario", "movable_on_line",
                             "--record", str(run), "--no-plot", "--timeout", f"{10.0 / REALTIME_FACTOR:.0f}",
                             "--realtime-factor", str(REALTIME_FACTOR)],
                            capture_output=True, text=True, timeout=60 + 10.0 / REALTIME_FACTOR)
    bag = run / "bag"
    assert bag.exists(), result.stdout[-3000:] + result.stderr[-3000:]
    return bag


@pytest.mark.graph
@pytest.mark.alone
def test_the_bag_of_a_real_time_run_has_every_topic_from_its_start(real_time_bag: Path) -> None:
    """The fake hardware holds time at 0 until the recorder subscribes to every published topic
    (``wait_for_recorder``): before, a real-time bag began 0.5–1.8 s late on the controller's,
    the planner's, the skin's and the understanding's topics."""
    # the answers to the first state begin with it; the skin's topics with the first frame the bridge
    # places on a joint state (tens of ms into the run, 137 ms once), the understanding's with them, and
    # the planner's too: in real time it ticks on the skin's frames (its first tick on the first frame)
    begins = {"/joint_states": 0.05, "/clock": 0.05, "/ground_truth/objects": 0.05, "/joint_command": 0.05,
              "/planner/force": 0.25, "/planner/intent": 0.25, "/skin/contacts": 0.25, "/skin/taxels": 0.25,
              "/understanding/objects": 0.25}
    firsts = {}
    for topic, latest in begins.items():
        msg = next((m for _, m in read_topic(real_time_bag, topic)), None)
        assert msg is not None, f"{topic} is not in the bag"
        stamp = msg.clock if topic == "/clock" else msg.header.stamp
        firsts[topic] = stamp.sec + stamp.nanosec * 1e-9
        assert firsts[topic] < latest, f"{topic} begins at {firsts[topic]:.3f} s"
    assert firsts["/planner/force"] - firsts["/skin/contacts"] < 0.0101, firsts  # within a planner period


@pytest.mark.graph
@pytest.mark.alone
def test_controller_reports_a_finite_positive_reaction_latency_in_a_real_time_run_with_a_contact(
        real_time_bag: Path) -> None:
    bag = real_time_bag
    statuses = diagnostics_history(bag).get("controller", [])
    assert statuses, "no controller diagnostics in the bag"
    last = statuses[-1]
    assert int(last["latency_count"]) > 0, f"no reaction measured: {last}"
    intents = [m for _, m in read_topic(bag, "/planner/intent")]
    assert any(m.contact_stamp.sec or m.contact_stamp.nanosec for m in intents), "no tick carried a contact stamp"
    median, p99 = float(last["latency_median_ms"]), float(last["latency_p99_ms"])
    assert math.isfinite(median) and math.isfinite(p99)
    assert 0.0 < median <= p99
    segments = [float(last[f"latency_{name}_median_ms"]) for name in ("sensed_to_tick", "tick_to_state",
                                                                      "state_to_command")]
    # the tick takes the frame of its own instant: sensed_to_tick is ~0, off by the bridge's stamp error
    assert all(math.isfinite(s) and s >= -STAMP_ERROR_MS for s in segments), last


class HardwareDiagnostics:
    """The test's node: the fake hardware's /diagnostics values, in order."""

    def __init__(self) -> None:
        self.node = Node("test_pacing")
        self.history: list[dict[str, str]] = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        self.history += [status_values(status) for status in msg.status if status.name == "fake_hardware"]

    def spin(self) -> None:
        spin_once(self.node, timeout_sec=0.05)

    def sim_time(self) -> float:
        return float(self.history[-1]["sim_time"]) if self.history else 0.0


@pytest.mark.graph
@pytest.mark.alone
def test_the_fake_hardware_paced_at_half_runs_one_sim_second_per_two_wall_seconds(graph: Graph) -> None:
    graph.start(node_spec("fake_hardware", scenario="movable_on_line", realtime_factor=0.5))
    with ros_participant(HardwareDiagnostics) as hardware:
        wait_until(lambda: hardware.sim_time() >= 5.0, 60, hardware.spin, "5 s of sim time")
        history = hardware.history
    # its diagnostics come once a sim second: the pace between those of 2 s and 5 s, past the start
    first, last = (next(v for v in history if float(v["sim_time"]) >= t) for t in (2.0, 5.0))
    pace = (float(last["sim_time"]) - float(first["sim_time"])) / (float(last["wall_time"]) - float(first["wall_time"]))
    assert last["realtime_factor"] == "0.5"
    assert 0.4 <= pace <= 0.505, (first, last)  # never ahead of its pace; behind it only if the machine is
