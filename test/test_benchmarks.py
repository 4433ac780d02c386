"""The in-process loop's benchmark prints its speed from the runs it made; the compute benchmark the
15-object tick's least over its runs too; the latency benchmark says what a run without a reaction gave."""

from __future__ import annotations

import re
import subprocess
import warnings

from imp_ros import benchmarks
from imp_ros.bag import reader
from imp_ros.benchmarks import CLUTTERED_RUNS, bench_compute, bench_loop


def test_the_loop_benchmark_prints_sim_seconds_per_cpu_second_of_the_runs_it_made(capsys):
    bench_loop(seeds=(0,), duration=0.3, repeats=2)
    line = capsys.readouterr().out.strip()
    found = re.fullmatch(r"loop: random layout 0 \(\d objects\), ([\d.]+) s simulated: ([\d.]+)x real time per CPU "
                         r"\(CPU ([\d.]+) s best, ([\d.]+) s median of 2\)", line)
    assert found, line
    simulated, speed, best, median = map(float, found.groups())
    assert 0.28 <= simulated <= 0.3  # the last planner tick before the limit
    assert best <= median and abs(speed - simulated / best) <= 0.02  # each printed to 0.01


def test_the_compute_benchmark_prints_the_15_object_ticks_of_one_run_and_each_ticks_least_over_the_runs(capsys):
    bench_compute(cycles=40)
    lines = capsys.readouterr().out.strip().splitlines()
    number = r"median ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms"
    first = re.fullmatch(r"planner tick, 15 objects in the local energy domain \(unknown, fixed, movable, elastic\): "
                         + number, lines[-2])
    least = re.fullmatch(rf"  the same ticks, each the least of {CLUTTERED_RUNS} runs \(its own cost, without the "
                         r"machine's interruptions of a run\): " + number, lines[-1])
    assert first and least, lines
    assert all(0.0 < b <= a for a, b in zip(map(float, first.groups()), map(float, least.groups())))


def test_the_latency_benchmark_of_a_run_without_a_contact_prints_nan_without_a_warning(monkeypatch, capsys):
    """A starved real-time graph (the arm held before the object: no tick with a contact, no latency)."""
    monkeypatch.setattr(benchmarks, "_bringup_real_time", lambda *args: subprocess.CompletedProcess([], 1))
    monkeypatch.setattr(reader, "diagnostics_history", lambda bag: {})
    monkeypatch.setattr(reader, "read_topic", lambda bag, topic: iter(()))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        benchmarks.bench_latency(scenarios=("movable_on_line",), timeout=1.0)
    first = capsys.readouterr().out.splitlines()[0]
    assert "(exit 1, paced at 1)" in first and "median nan ms, p99 nan ms" in first, first
    assert "0 reactions (0 planner ticks with a contact in the bag)" in first, first
    assert "contact stamp error median nan ms" in first, first
