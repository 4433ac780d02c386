"""The in-process loop's benchmark prints its speed from the runs it made."""

from __future__ import annotations

import re

from imp_ros.benchmarks import bench_loop


def test_the_loop_benchmark_prints_sim_seconds_per_cpu_second_of_the_runs_it_made(capsys):
    bench_loop(seeds=(0,), duration=0.3, repeats=2)
    line = capsys.readouterr().out.strip()
    found = re.fullmatch(r"loop: random layout 0 \(\d objects\), ([\d.]+) s simulated: ([\d.]+)x real time per CPU "
                         r"\(CPU ([\d.]+) s best, ([\d.]+) s median of 2\)", line)
    assert found, line
    simulated, speed, best, median = map(float, found.groups())
    assert 0.28 <= simulated <= 0.3  # the last planner tick before the limit
    assert best <= median and abs(speed - simulated / best) <= 0.02  # each printed to 0.01
