"""The controller's end-to-end reaction latency on /diagnostics, in a real-time run with a contact (graph test).

Times are not asserted (the benchmark measures them: ./imp bench --only latency); only that the
reading is there, counts reactions and is a finite positive time made of its segments.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from imp_ros.bag.reader import read_topic

REPO = Path(__file__).resolve().parents[1]
STAMP_ERROR_MS = 1.0  # ms, bound on the driver bridge's error in a frame's sensing stamp (docs/BENCHMARKS.md: 0.05-0.41)


@pytest.mark.graph
def test_controller_reports_a_finite_positive_reaction_latency_in_a_real_time_run_with_a_contact(tmp_path: Path) -> None:
    run = tmp_path / "run"
    # Real time (no --fast): the latency is wall time. The tool meets the cylinder ~3 s into the run;
    # the run ends when the target is reached or at the wall-clock limit, whichever comes first.
    result = subprocess.run([sys.executable, str(REPO / "bringup" / "bringup.py"), "--scenario", "movable_on_line",
                             "--record", str(run), "--no-plot", "--timeout", "30"],
                            capture_output=True, text=True, timeout=120)
    bag = run / "bag"
    assert bag.exists(), result.stdout[-3000:] + result.stderr[-3000:]
    statuses = [{kv.key: kv.value for kv in status.values}
                for _, msg in read_topic(bag, "/diagnostics") for status in msg.status
                if status.name.split(":")[0] == "controller"]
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
