#!/usr/bin/env python3
"""Bring up the imp_ros node graph for one scenario run, record it, summarise and plot it.

    python bringup/bringup.py --scenario config/scenarios/default.yaml --record runs/demo --timeout 300

Starts the nodes of ``--graph`` as separate processes (logs prefixed with the node name), stops
everything cleanly on Ctrl-C, and if a node dies stops the rest and exits non-zero naming it.
Writes ``summary.json`` (docs/summary.md) and ``plot.png`` next to the bag. Exit status: 0 only
when every target was reached; 1 otherwise; 2 for bad input (scenario, graph, arguments).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import sys
import threading
import time
from datetime import datetime
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from imp_ros import paths  # noqa: E402
from imp_ros.core.control.robot_model import RobotModel  # noqa: E402
from imp_ros.core.robot_config import load_robot_config  # noqa: E402
from imp_ros.core.scenario import Scenario, ScenarioError, load_scenario  # noqa: E402
from imp_ros.evaluation.plot import plot_run  # noqa: E402
from imp_ros.evaluation.summary import summarize, trace_from_bag  # noqa: E402
from imp_ros.launch.processes import NodeProcess, NodeSpec, stop_all  # noqa: E402
from imp_ros.nodes.timing import REALTIME_FACTOR_RANGE  # noqa: E402

RECORDER = "recorder"
READY_TIMEOUT = 60.0  # s of wall time for the nodes before a start_when_ready one to say they are ready
GRAPH_FILE = REPO / "bringup" / "graph.yaml"  # the default node set


def realtime_factor(text: str) -> float:
    """``--realtime-factor``: sim seconds per wall second, in ``REALTIME_FACTOR_RANGE`` (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    low, high = REALTIME_FACTOR_RANGE
    if not low <= value <= high:
        raise argparse.ArgumentTypeError(f"{text} is not between {low:g} and {high:g} (sim seconds per wall second)")
    return value


def parse_args(argv: list[str]) -> argparse.Namespace:
    """Command-line arguments."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="default", help="scenario file, or name under config/scenarios")
    parser.add_argument("--record", type=Path, help="run folder for bag, summary and plot (default runs/<time>-<scenario>)")
    parser.add_argument("--timeout", type=float, default=600.0, help="wall-clock limit [s] of the run")
    parser.add_argument("--graph", type=Path, default=GRAPH_FILE, help="node set")
    parser.add_argument("--mode", choices=("impedance", "admittance"), default="impedance", help="control mode")
    parser.add_argument("--fast", action="store_true", help="lock-step on sim time, as fast as the machine goes")
    parser.add_argument("--realtime-factor", type=realtime_factor, default=1.0, metavar="R",
                        help="real time paced at R sim seconds per wall second (0.05..1), for a machine that "
                             "cannot keep the graph's rates in real time")
    parser.add_argument("--gui", action="store_true", help="open the PyBullet window")
    parser.add_argument("--no-plot", action="store_true", help="skip the PNG plot")
    parser.add_argument("--param", action="append", default=[], metavar="NODE:NAME:=VALUE",
                        help="extra parameter override, repeatable")
    args = parser.parse_args(argv)
    if args.fast and args.realtime_factor != 1.0:
        parser.error("--realtime-factor paces a real-time run; --fast is lock-step: choose one")
    return args


def load_graph(path: Path, lockstep: bool = False) -> list[NodeSpec]:
    """The node set of a graph file (in lock-step, a node's ``lockstep_realtime_priority`` replaces its
    ``realtime_priority``)."""
    data = yaml.safe_load(path.read_text())
    specs = []
    for entry in data["nodes"]:
        files = [str(REPO / f) for f in entry.get("params", [])]
        priority = entry.get("lockstep_realtime_priority" if lockstep and "lockstep_realtime_priority" in entry
                             else "realtime_priority", 0)
        specs.append(NodeSpec(name=entry["name"], module=entry["module"], param_files=files,
                              realtime_priority=int(priority), nice=int(entry.get("nice", 0)),
                              start_when_ready=bool(entry.get("start_when_ready", False)),
                              joint_states=bool(entry.get("joint_states", True))))
    return specs


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to now (the kernel's pick)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def apply_overrides(specs: list[NodeSpec], args: argparse.Namespace, scenario: Scenario, bag: Path) -> None:
    """The run's parameters: scenario, timing mode, control mode, bag path, the skin link's port (a free
    one, so that runs side by side do not share it), and ``--param`` extras."""
    skin_port = free_udp_port()
    run = {
        "fake_hardware": {"scenario": scenario.source, "realtime": not args.fast, "gui": args.gui,
                          "skin_port": skin_port, "realtime_factor": args.realtime_factor},
        "controller": {"mode": args.mode, "table_height": scenario.table.height, "lockstep": args.fast,
                       "realtime_factor": args.realtime_factor},
        "planner": {"scenario": scenario.source, "mode": args.mode},
        "understanding": {"table_height": scenario.table.height},
        # the fake hardware sends each frame with its instant's state: no least latency
        "driver_bridge": {"transport_latency": 0.0, "udp_port": skin_port},
        RECORDER: {"output": str(bag), "use_sim_time": True},
    }
    names = {s.name for s in specs}
    for extra in args.param:
        node, _, assignment = extra.partition(":")
        name, _, value = assignment.partition(":=")
        if not (node and name and value):
            raise SystemExit(f"--param {extra!r}: expected NODE:NAME:=VALUE")
        if node not in names:
            raise SystemExit(f"--param {extra!r}: node {node!r} is not in the graph {sorted(names)}")
        run.setdefault(node, {})[name] = value
    if RECORDER in names:  # the bag has every topic from t = 0
        run["fake_hardware"]["wait_for_recorder"] = RECORDER
    for spec in specs:
        spec.overrides.update(run.get(spec.name, {}))
    by_name = {s.name: s for s in specs}
    if "planner" in by_name:  # the frame period it ticks on: none without a bridge, else the fake hardware's
        planner = by_name["planner"]
        if "driver_bridge" not in by_name:
            planner.overrides.setdefault("frame_period", 0.0)
        elif "fake_hardware" in by_name:
            planner.overrides.setdefault("frame_period", skin_frame_period(by_name["fake_hardware"]))
        # in real time with a skin it ticks on the frames and takes no /joint_states
        planner.joint_states = bool(args.fast) or float(param_value(planner, "frame_period", 0.0)) <= 0.0
    if "fake_hardware" in by_name:
        by_name["fake_hardware"].overrides.setdefault(
            "wait_for_subscribers", sum(s.joint_states for s in specs if s.name != "fake_hardware"))
    if args.fast:
        lockstep_overrides(specs)


def param_value(spec: NodeSpec, name: str, default: object) -> object:
    """A parameter of ``spec`` as the node will see it: its override, else its last param file's value."""
    if name in spec.overrides:
        return spec.overrides[name]
    value = default
    for file in spec.param_files:
        value = ((yaml.safe_load(Path(file).read_text()) or {}).get(spec.name, {}).get("ros__parameters", {})
                 .get(name, value))
    return value


def skin_frame_period(hardware: NodeSpec) -> float:
    """The fake hardware's skin frame period [s]: 1 / its skin_rate, 0 with its skin off."""
    skin = str(param_value(hardware, "skin", True)).lower() not in ("false", "0")
    return 1.0 / float(param_value(hardware, "skin_rate", 200.0)) if skin else 0.0


def lockstep_overrides(specs: list[NodeSpec]) -> None:
    """``--fast``: every node outside the loop fake hardware → controller → planner runs on sim time
    too (imp_ros/core/lockstep.py): the driver bridge stamps frames with their sensing instants, the
    understanding publishes on its readings' stamps, and the planner waits at each tick for the skin
    contacts and understanding outputs that its state's sim time calls for. Told here, from the
    nodes' own parameters, the frame period and the understanding's period (the speed limit and the
    /clock of every state that lock-step once needed are gone: nothing depends on the wall clock)."""
    by_name = {s.name: s for s in specs}
    hardware, understanding = by_name.get("fake_hardware"), by_name.get("understanding")
    frame_period = skin_frame_period(hardware) if hardware is not None else 0.0
    understanding_period = 1.0 / float(param_value(understanding, "publish_rate", 10.0)) if understanding else 0.0
    # the waits' wall-time limits, each below the one waiting on it: a frame for its joint state (bridge),
    # a tick for its inputs (planner), the command for the tick (controller); long, so that a loaded
    # machine never reaches them (the start is the slowest: the planner's first tick waits until DDS has
    # matched its topics, 2 s once on a loaded machine), short enough for a dead node
    # the first messages wait until their subscribers are matched: the consumer and the recorder
    also = int(RECORDER in by_name)
    extra = {"driver_bridge": {"lockstep_frame_period": frame_period, "lockstep_timeout": 2.0,
                               "lockstep_taxel_subscribers": int("understanding" in by_name) + also,
                               "lockstep_contact_subscribers": int("planner" in by_name) + also},
             "understanding": {"lockstep": True, "lockstep_subscribers": int("planner" in by_name) + also},
             "controller": {"lockstep_timeout": 10.0},
             "planner": {"lockstep": True, "lockstep_timeout": 8.0,
                         # 0: no understanding node, nothing to wait for
                         "lockstep_understanding_period": understanding_period if understanding else 0.0}}
    for name, values in extra.items():
        if name in by_name:
            for key, value in values.items():
                by_name[name].overrides.setdefault(key, value)  # a --param of the user's wins


def node_environment() -> dict[str, str]:
    """The children's environment: this one, with the venv prefix for ament, a log folder, the
    Fast DDS profile (``paths.fastdds_profiles``) and one OpenBLAS thread a node (``tools/env.sh``)."""
    env = dict(os.environ)
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env.setdefault("ROS_LOG_DIR", "/tmp/imp_ros_logs")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(paths.fastdds_profiles()))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    return env


class Interrupted(Exception):
    """Ctrl-C or SIGTERM during the run."""


_stop_requested = threading.Event()  # set by SIGINT or SIGTERM


def _request_stop(*_: object) -> None:
    """The SIGINT/SIGTERM handler: it only sets a flag. An exception raised from a handler lands in
    whatever runs then, rclpy's C++ among it: pybind11, converting a message, turns it into a
    RuntimeError ("Unable to convert call argument"), and the bringup would end on it, without its report."""
    _stop_requested.set()


def raise_if_stop_requested() -> None:
    """Interrupted if a stop signal came; called between the bringup's steps."""
    if _stop_requested.is_set():
        raise Interrupted


class NotReady(Exception):
    """A node exited, or did not say it was ready in time, before the next one could start."""


def wait_until_ready(processes: list[NodeProcess], timeout: float) -> None:
    """Block until every process has logged that it is ready; NotReady names the ones that did not."""
    deadline = time.monotonic() + timeout
    while not all(p.ready for p in processes):
        raise_if_stop_requested()
        dead = [f"'{p.name}' (status {p.exit_code()})" for p in processes if p.exit_code() is not None]
        if dead:
            raise NotReady(f"node {', '.join(dead)} exited while starting")
        if time.monotonic() > deadline:
            late = [p.name for p in processes if not p.ready]
            raise NotReady(f"node(s) {late} not ready after {timeout:.0f} s")
        time.sleep(0.05)


def supervise(processes: list[NodeProcess], scenario: Scenario, timeout: float) -> tuple[str, str]:
    """Follow the run until it ends; return (outcome, reason)."""
    from imp_ros.launch.monitor import RunMonitor

    monitor = RunMonitor()
    start = time.monotonic()
    reported = 0
    try:
        while True:
            monitor.spin_for(0.1)
            raise_if_stop_requested()
            for process in processes:
                code = process.exit_code()
                if code is not None:
                    return "failed", f"node '{process.name}' exited with status {code}"
            while reported < len(monitor.reached):
                print(f"[bringup] target {reported + 1}/{len(scenario.targets)} reached at "
                      f"t = {monitor.reached[reported]:.2f} s", flush=True)
                reported += 1
            if monitor.done:
                return "reached", "every target reached"
            if monitor.sim_time > scenario.time_limit:
                return "timeout", f"scenario time limit {scenario.time_limit} s of sim time"
            if time.monotonic() - start > timeout:
                return "timeout", f"wall-clock timeout {timeout} s"
    except Interrupted:
        return "aborted", "interrupted"
    finally:
        monitor.close()


def main(argv: list[str]) -> int:
    """Run one scenario; the exit status says whether every target was reached."""
    args = parse_args(argv)
    config = load_robot_config()
    try:
        scenario = load_scenario(paths.scenario_path(args.scenario), config.reach)
    except (ScenarioError, FileNotFoundError) as error:
        print(f"[bringup] error: {error}", file=sys.stderr)
        return 2
    run_dir = args.record or REPO / "runs" / f"{datetime.now():%Y%m%d-%H%M%S}-{scenario.name}"
    bag = run_dir / "bag"
    if bag.exists():
        print(f"[bringup] error: {bag} exists already; choose another --record folder", file=sys.stderr)
        return 2
    run_dir.mkdir(parents=True, exist_ok=True)
    specs = load_graph(args.graph, lockstep=args.fast)
    apply_overrides(specs, args, scenario, bag)
    signal.signal(signal.SIGINT, _request_stop)
    signal.signal(signal.SIGTERM, _request_stop)
    print(f"[bringup] scenario {scenario.source}: {len(scenario.objects)} objects, {len(scenario.targets)} targets, "
          f"mode {args.mode}, {'lock-step' if args.fast else 'real time'}"
          f"{f' paced at {args.realtime_factor:g}' if args.realtime_factor != 1.0 else ''}", flush=True)
    env = node_environment()
    processes: list[NodeProcess] = []
    try:
        for spec in specs:
            if spec.start_when_ready:
                wait_until_ready(processes, READY_TIMEOUT)
            raise_if_stop_requested()
            processes.append(NodeProcess(spec, env))
            if processes[-1].scheduling_refused:
                print(f"[bringup] {spec.name}: real-time priority {spec.realtime_priority} refused by the OS "
                      "(needs CAP_SYS_NICE or RLIMIT_RTPRIO); running with normal scheduling", flush=True)
        outcome, reason = supervise(processes, scenario, args.timeout)
    except Interrupted:
        outcome, reason = "aborted", "interrupted"
    except NotReady as error:
        outcome, reason = "failed", str(error)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        stop_all(processes, last={RECORDER})
    print(f"[bringup] run over: {outcome} ({reason})", flush=True)
    return report(run_dir, bag, scenario, outcome, reason, not args.no_plot, args.mode)


def report(run_dir: Path, bag: Path, scenario: Scenario, outcome: str, reason: str, plot: bool, mode: str) -> int:
    """Write summary.json (and plot.png) from the bag; print where they are."""
    if not (bag / "metadata.yaml").exists():
        print(f"[bringup] no bag was written at {bag}", file=sys.stderr)
        return 1
    trace = trace_from_bag(bag, RobotModel(load_robot_config().tool))
    summary = summarize(trace, scenario, outcome, bag, {"reason": reason, "mode": mode})
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps({k: summary[k] for k in ("outcome", "path_length_m", "max_tool_speed_mps",
                                              "max_contact_force_n")}), flush=True)
    for i, target in enumerate(summary["targets"]):
        when = f"{target['time_s']:.2f} s" if target["reached"] else "not reached"
        print(f"  target {i + 1} {target['position']}: {when}")
    print(f"[bringup] bag:     {bag}\n[bringup] summary: {run_dir / 'summary.json'}")
    if plot:
        print(f"[bringup] plot:    {plot_run(trace, scenario, summary, run_dir / 'plot.png')}")
    return 0 if summary["outcome"] == "reached" else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
