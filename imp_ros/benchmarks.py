"""Benchmarks that print numbers (``./imp bench``); results go to docs/BENCHMARKS.md.

    sim      fake-hardware physics steps per second, headless, 10 objects (target ≥ 10× real time)
    loop     the in-process closed loop (``sim.closed_loop``: physics, skin, understanding, planner,
             controller) on random layouts: sim seconds per CPU second, the best of a few repeats (the set-up included)
    compute  controller and planner compute time per cycle, median and p99 (target p99 < 0.5 ms), the
             planner with 15 objects in its local energy domain (target p99 < 0.5 ms), also each tick's
             least over a few runs of the same ticks: a shared machine's interruptions land on other ticks
             in each run, what a tick costs itself does not
    skin     frame codec (target ≥ 20,000 frames/s parsed, 256 taxels), taxel kinematics, clock
             alignment, simulated skin cost per frame
    understanding  contact-model estimation cost and accuracy (synthetic), object tracker cost and circle
             accuracy, the node's model per reading and per tracker update on simulated readings (target
             p99 < 1 ms per reading), probing ≥ 100 random objects in the simulator (K, D errors,
             classification; ~3 min)
    graph    the running graph in real time: planner period jitter p99 (target < 1.5 ms), fake-hardware
             overruns and sim/wall ratio, recorder completeness
    latency  the running graph in real time with a contact (fixed_on_line, movable_on_line): end-to-end
             reaction latency, skin sensing → the controller's command computed from it, median and p99
             (target p99 ≤ 10 ms), by segment
"""

from __future__ import annotations

import argparse
import math
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from imp_ros.core.control.controller import ControllerParams, LowLevelController
from imp_ros.core.control.inverse_kinematics import home_joint_positions
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.planning.planner import PlannerParams, ReactivePlanner
from imp_ros.core.robot_config import load_robot_config
from imp_ros.core.scenario import parse_scenario
from imp_ros.core.scenario_generation import random_scenario
from imp_ros.paths import repo_root
from imp_ros.sim.closed_loop import run_closed_loop
from imp_ros.sim.world import SimWorld

CLUTTERED_RUNS = 5  # runs of the same 15-object ticks, each tick's least taken


def _percentiles(durations: list[float] | np.ndarray) -> str:
    values = np.array(durations) * 1e3
    return f"median {np.median(values):.3f} ms, p99 {np.percentile(values, 99):.3f} ms, max {values.max():.3f} ms"


def ten_object_scenario():
    """Ten movable cylinders in two rows away from the arm, one target."""
    config = load_robot_config()
    objects = [{"name": f"c{i}", "x": 0.55 + 0.12 * (i % 5), "y": (-0.3 if i < 5 else 0.3), "kind": "movable"}
               for i in range(10)]
    return parse_scenario({"objects": objects, "targets": [[0.5, 0.0]]}, config.reach, "bench"), config


def bench_sim(steps: int = 20000) -> None:
    """Physics steps per second with the controller's torque command applied each step."""
    scenario, config = ten_object_scenario()
    robot = RobotModel(config.tool)
    home = home_joint_positions(robot, config, 0.0)
    world = SimWorld(scenario, config.tool, home)
    world.command_torques(robot.gravity_torques(home))
    start = time.perf_counter()
    world.step(steps)
    elapsed = time.perf_counter() - start
    world.close()
    rate = steps / elapsed
    print(f"sim: {rate:,.0f} physics steps/s headless with 10 objects = {rate * world.time_step:.1f}x real time "
          f"at {1 / world.time_step:.0f} Hz ({elapsed / steps * 1e6:.1f} us/step)")


def bench_loop(seeds: tuple[int, ...] = (0, 6), duration: float = 8.0, repeats: int = 3) -> None:
    """Sim seconds per CPU second of ``duration`` [s] of each layout's closed loop (the best of ``repeats``:
    the machine's speed varies from run to run, the best is the least disturbed)."""
    for seed in seeds:
        scenario = random_scenario(seed)
        costs = []
        for _ in range(repeats):
            start = time.process_time()
            trace = run_closed_loop(scenario, time_limit=duration)
            costs.append(time.process_time() - start)
        simulated = trace.times[-1]
        print(f"loop: random layout {seed} ({len(scenario.objects)} objects), {simulated:.2f} s simulated: "
              f"{simulated / min(costs):.2f}x real time per CPU (CPU {min(costs):.2f} s best, "
              f"{np.median(costs):.2f} s median of {repeats})")


def bench_compute(cycles: int = 5000) -> None:
    """Controller cycle (both modes) and planner tick (with its forward kinematics) on a moving arm."""
    config = load_robot_config()
    robot = RobotModel(config.tool)
    home = home_joint_positions(robot, config, 0.0)
    rng = np.random.default_rng(0)
    states = [(home + rng.normal(0, 0.05, 6), rng.normal(0, 0.2, 6)) for _ in range(cycles)]
    for mode in ("impedance", "admittance"):
        controller = LowLevelController(robot, ControllerParams(mode=mode), home)
        durations = []
        for i, (q, v) in enumerate(states):
            controller.set_planar_force(np.array([5.0, 1.0]), i * 0.002)
            controller.set_delta_v(np.array([0.001, 0.0]), i * 0.002)
            start = time.perf_counter()
            controller.compute(q, v, i * 0.002)
            durations.append(time.perf_counter() - start)
        print(f"controller ({mode}) cycle: {_percentiles(durations)}")
    planner = ReactivePlanner(PlannerParams(), np.array([[0.7, 0.2], [0.4, -0.2]]), 0.005)
    durations = []
    for i, (q, v) in enumerate(states):
        start = time.perf_counter()
        position, velocity = robot.tool_motion(q, v)
        planner.tick(position[:2], velocity[:2], i * 0.01)
        durations.append(time.perf_counter() - start)
    print(f"planner tick (FK + fields): {_percentiles(durations)}")
    runs = np.array([cluttered_ticks(cycles) for _ in range(CLUTTERED_RUNS)])
    print(f"planner tick, 15 objects in the local energy domain (unknown, fixed, movable, elastic): "
          f"{_percentiles(runs[0])}")
    print(f"  the same ticks, each the least of {CLUTTERED_RUNS} runs (its own cost, without the machine's "
          f"interruptions of a run): {_percentiles(runs.min(axis=0))}")


def cluttered_ticks(cycles: int) -> list[float]:
    """Durations [s] of planner ticks (contact fields only, no FK) with 15 objects 7–12 cm from the tool,
    of every class, the tool jittering about one spot."""
    from imp_ros.core.planning.belief import ObjectBelief

    rng = np.random.default_rng(1)
    tool, labels = np.array([0.5, 0.0]), ("unknown", "fixed", "movable", "elastic")
    bearings, distances = rng.uniform(0.0, 2.0 * np.pi, 15), rng.uniform(0.07, 0.12, 15)
    objects = [ObjectBelief(i, tool + d * np.array([np.cos(a), np.sin(a)]), 0.03, labels[i % 4], 0.9, 300.0, 5.0, 1.0)
               for i, (a, d) in enumerate(zip(bearings, distances))]
    planner = ReactivePlanner(PlannerParams(), np.array([[0.8, 0.0]]), 0.005)
    durations = []
    for i in range(cycles):
        position, velocity = tool + rng.normal(0.0, 0.002, 2), rng.normal(0.0, 0.01, 2)
        start = time.perf_counter()
        planner.tick(position, velocity, i * 0.01, objects)
        durations.append(time.perf_counter() - start)
    return durations


def bench_skin(frames: int = 1000) -> None:
    """The skin's parts on one core: codec, kinematics, alignment, and the simulated skin in the fake hardware."""
    from imp_ros.core.skin.alignment_benchmark import bench_time_alignment
    from imp_ros.core.skin.bridge_benchmark import bench_bridge
    from imp_ros.core.skin.calibration import default_calibration_path, load_calibration
    from imp_ros.core.skin.codec_benchmark import bench_parse
    from imp_ros.core.skin.kinematics_benchmark import bench_kinematics
    from imp_ros.core.skin.layout import default_layout_path, load_layout
    from imp_ros.sim.skin import SimulatedSkin

    codec = bench_parse(taxels=256)
    print(f"skin: codec, 256 taxels: decode {codec['decode_datagram_fps']:,.0f} frames/s (datagrams), "
          f"{codec['feed_fps']:,.0f} frames/s (stream), encode {codec['encode_fps']:,.0f} frames/s")
    kinematics = bench_kinematics()
    print(f"skin: taxel kinematics, {kinematics['taxels']:.0f} taxels: {kinematics['world_taxels_us']:.1f} us per call")
    clock = bench_time_alignment()
    print(f"skin: clock alignment: update {clock['update_us_mean']:.1f} us mean, {clock['update_us_p99']:.1f} us p99; "
          f"stamp error mean {clock['error_ms_mean']:.4f} ms, p99 {clock['error_ms_p99']:.4f} ms, "
          f"max {clock['error_ms_max']:.4f} ms after 5 s")
    bridge = bench_bridge()
    print(f"skin: driver bridge core (TaxelStream), {bridge['taxels']:.0f} taxels, per frame: median "
          f"{bridge['frame_us_median'] / 1e3:.3f} ms, p99 {bridge['frame_us_p99'] / 1e3:.3f} ms, max {bridge['frame_us_max'] / 1e3:.3f} ms")
    scenario, config = ten_object_scenario()
    robot = RobotModel(config.tool)
    world = SimWorld(scenario, config.tool, home_joint_positions(robot, config, 0.0))
    skin = SimulatedSkin(world, load_layout(default_layout_path()), load_calibration(default_calibration_path()))
    durations = []
    for _ in range(frames):
        start = time.perf_counter()
        skin.sense()
        durations.append(time.perf_counter() - start)
    world.close()
    print(f"skin: simulated skin, {skin.layout.count} taxels, 10 objects, per frame: {_percentiles(durations)}")


def _steady_counts(statuses: list[dict[str, str]], keys: tuple[str, ...], settle: float = 2.0) -> dict[str, int]:
    """Increase of each counter from the first status at sim_time ≥ ``settle`` s to the last but one
    (the last second is the shutdown, when the nodes stop one by one)."""
    steady = [v for v in statuses if float(v["sim_time"]) >= settle]
    if len(steady) < 3:
        return {key: -1 for key in keys}
    return {key: int(steady[-2][key]) - int(steady[0][key]) for key in keys}


def bench_understanding() -> None:
    """Environment understanding's parts: estimation, objects from proximity, probing in the simulator."""
    from imp_ros.core.understanding.estimation_benchmark import bench_estimation
    from imp_ros.core.understanding.objects_benchmark import bench_objects
    from imp_ros.sim.environment_benchmark import bench_environment
    from imp_ros.sim.probing_benchmark import bench_probing

    for name, result in (("estimation", bench_estimation()), ("objects", bench_objects()),
                         ("node model", bench_environment()), ("probing", bench_probing())):
        print(f"understanding: {name}: " + ", ".join(f"{k} {v:.3g}" for k, v in result.items()))


def _bringup_real_time(scenario: str, run: Path, timeout: float, realtime_factor: float) -> subprocess.CompletedProcess:
    """One real-time bringup run (paced at ``realtime_factor``), recorded to ``run``, output discarded."""
    return subprocess.run([sys.executable, str(repo_root() / "bringup" / "bringup.py"), "--scenario", scenario,
                           "--record", str(run), "--no-plot", "--timeout", str(timeout / realtime_factor),
                           "--realtime-factor", str(realtime_factor)], check=False,
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def bench_graph(scenario: str = "default", realtime_factor: float = 1.0) -> None:
    """Run a scenario in real time (paced at ``realtime_factor``) through the bringup and read the nodes'
    own timing from the bag."""
    from imp_ros.bag.reader import diagnostics_history, joint_states_arrays, read_topic

    with tempfile.TemporaryDirectory() as folder:
        run = Path(folder) / "run"
        wall = time.monotonic()
        cpu_before = resource.getrusage(resource.RUSAGE_CHILDREN)
        _bringup_real_time(scenario, run, 300.0, realtime_factor)
        wall = time.monotonic() - wall
        cpu_after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (cpu_after.ru_utime - cpu_before.ru_utime) + (cpu_after.ru_stime - cpu_before.ru_stime)
        bag = run / "bag"
        history = diagnostics_history(bag)
        stamps, _, _, _ = joint_states_arrays(bag)
        stamp_errors = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 - (m.sequence + 1) * 0.005
                                 for _, m in read_topic(bag, "/skin/taxels") if not m.stale])
    latest = {name: statuses[-1] for name, statuses in history.items()}
    planner, hardware, controller = latest.get("planner", {}), latest.get("fake_hardware", {}), latest.get("controller", {})
    bridge, understanding = latest.get("driver_bridge", {}), latest.get("understanding", {})
    print(f"graph: planner period jitter median {planner.get('period_jitter_median_ms')} ms, "
          f"p99 {planner.get('period_jitter_p99_ms')} ms (last 2000 ticks); planner tick p99 "
          f"{planner.get('compute_p99_ms')} ms; controller cycle p99 {controller.get('compute_p99_ms')} ms")
    sim, fh_wall = float(hardware.get("sim_time", "nan")), float(hardware.get("wall_time", "nan"))
    steady = _steady_counts(history.get("fake_hardware", []), ("overruns", "brake_cycles"))
    print(f"graph: fake hardware sim/wall {sim / fh_wall:.3f} (paced at {realtime_factor:g}); from 2 s to the shutdown: overruns {steady['overruns']}, "
          f"brake cycles {steady['brake_cycles']} (whole run: {hardware.get('overruns')}, {hardware.get('brake_cycles')}); "
          f"run wall time {wall:.1f} s, CPU {cpu / wall:.2f} cores")
    settled = np.abs(stamp_errors[stamp_errors.size // 4:]) * 1e3
    print(f"graph: driver bridge arrival -> publish latency median {bridge.get('latency_median_ms')} ms, "
          f"p99 {bridge.get('latency_p99_ms')} ms (last 2000 frames); {bridge.get('frames_ok')} frames, "
          f"{bridge.get('no_joint_state')} without joint state; sensed-stamp error after the first quarter "
          f"median {np.median(settled):.3f} ms, p99 {np.percentile(settled, 99):.3f} ms, max {settled.max():.3f} ms")
    print(f"graph: understanding per reading median {understanding.get('compute_median_ms')} ms, p99 "
          f"{understanding.get('compute_p99_ms')} ms; tracker update (own thread) median "
          f"{understanding.get('objects_median_ms')} ms, p99 {understanding.get('objects_p99_ms')} ms; "
          f"{understanding.get('readings')} readings, {understanding.get('missed_readings')} missed")
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    print(f"graph: /joint_states in the bag at {rate:.1f} Hz ({len(stamps)} messages over {stamps[-1] - stamps[0]:.1f} s)")


def bench_latency(scenarios: tuple[str, ...] = ("fixed_on_line", "movable_on_line", "elastic_on_line"),
                  skin_period: float = 0.005, timeout: float = 45.0, realtime_factor: float = 1.0) -> None:
    """End-to-end reaction latency in the real-time graph (not lock-step): the controller's own reading
    (imp_ros/core/control/reaction_latency.py) over every planner tick with a contact, its segments, and
    the same corrected for its two known errors: d_min, the least joint-state delay its clock mapping
    leaves out (its offset against the fake hardware's pacing epoch), and the bridge's stamp error (a
    contact's stamp against its true sensing instant, a multiple of ``skin_period`` [s] in sim time).
    Each run ends when its targets are reached or after ``timeout`` / ``realtime_factor`` [s] of wall time
    (the fake hardware paced at that factor; the controller reads the latency in wall time still)."""
    from imp_ros.bag.reader import diagnostics_history, read_topic

    for scenario in scenarios:
        with tempfile.TemporaryDirectory() as folder:
            run = Path(folder) / "run"
            result = _bringup_real_time(scenario, run, timeout, realtime_factor)
            history = diagnostics_history(run / "bag")
            stamps = np.array([m.contact_stamp.sec + m.contact_stamp.nanosec * 1e-9
                               for _, m in read_topic(run / "bag", "/planner/intent")])
        stamps = stamps[stamps > 0.0]
        stamp_error_ms = (float(np.median(stamps - np.round(stamps / skin_period) * skin_period)) * 1e3
                          if stamps.size else math.nan)  # no tick with a contact: the arm never reached it
        controller = next((v for v in reversed(history.get("controller", [])) if "latency_count" in v), {})
        hardware = history.get("fake_hardware", [{}])[-1]
        d_min_ms = (float(controller.get("clock_offset", "nan")) - float(hardware.get("wall_epoch", "nan"))) * 1e3
        bias_ms = d_min_ms + stamp_error_ms
        steady = _steady_counts(history.get("fake_hardware", []), ("overruns", "brake_cycles"))
        median, p99 = float(controller.get("latency_median_ms", "nan")), float(controller.get("latency_p99_ms", "nan"))
        print(f"latency: {scenario} (exit {result.returncode}, paced at {realtime_factor:g}): skin sensed -> command, median {median:.2f} ms, "
              f"p99 {p99:.2f} ms, {controller.get('latency_count', 0)} reactions ({stamps.size} planner ticks with a "
              f"contact in the bag); left out: d_min {d_min_ms:.3f} ms (clock mapping), contact stamp error median "
              f"{stamp_error_ms:.3f} ms; corrected median {median + bias_ms:.2f} ms, p99 {p99 + bias_ms:.2f} ms")
        segments = ", ".join(f"{name} {controller.get(f'latency_{name}_median_ms')} / "
                             f"{controller.get(f'latency_{name}_p99_ms')}"
                             for name in ("sensed_to_tick", "tick_to_state", "state_to_command"))
        print(f"latency: {scenario}: segments median / p99 [ms]: {segments}; fake hardware from 2 s to the "
              f"shutdown: overruns {steady['overruns']}, brake cycles {steady['brake_cycles']} (whole run: "
              f"{hardware.get('overruns')}, {hardware.get('brake_cycles')})")


def main(argv: list[str] | None = None) -> None:
    """Run the chosen benchmarks."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parts = (("sim", bench_sim), ("loop", bench_loop), ("compute", bench_compute), ("skin", bench_skin),
             ("understanding", bench_understanding), ("graph", bench_graph), ("latency", bench_latency))
    parser.add_argument("--only", default=",".join(name for name, _ in parts),
                        help=f"comma-separated subset of {','.join(name for name, _ in parts)}")
    parser.add_argument("--realtime-factor", type=float, default=1.0, metavar="R",
                        help="graph and latency: the real-time runs paced at R sim seconds per wall second")
    args = parser.parse_args(argv)
    chosen = args.only.split(",")
    for name, bench in parts:
        if name in chosen:
            bench(**({"realtime_factor": args.realtime_factor} if name in ("graph", "latency") else {}))


if __name__ == "__main__":
    main()
