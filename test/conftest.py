"""Shared fixtures: an isolated ROS environment per test run (and per pytest-xdist worker), node graphs
that always end, each test's turn on the machine (``alone`` ones with nothing beside them,
``background`` ones at idle priority beside anything), and reproducible property tests (hypothesis
derandomized, no example database: CI runs what ran here)."""

from __future__ import annotations

import fcntl
import os
import random
import resource
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from hypothesis import settings

from imp_ros import paths
from imp_ros.core.control.robot_model import RobotModel
from imp_ros.core.robot_config import RobotConfig, load_robot_config
from imp_ros.launch.processes import NodeProcess, NodeSpec, stop_all

REPO = Path(__file__).resolve().parents[1]


def _worker_index() -> int:
    """The index of this pytest-xdist worker (``gw3``: 3); 0 in a run without workers."""
    return int(os.environ.get("PYTEST_XDIST_WORKER", "gw0")[2:])


def _isolate_ros() -> None:
    """A domain id of this run's own (the caller's, else a random one in 1..100; each further xdist
    worker takes the next one, wrapping within 1..100), localhost-only discovery, the project's Fast
    DDS profile."""
    base = int(os.environ.get("ROS_DOMAIN_ID") or random.SystemRandom().randint(1, 100))
    index = _worker_index()
    os.environ["ROS_DOMAIN_ID"] = str((base - 1 + index) % 100 + 1 if index else base)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="imp_ros_test_logs_"))
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(paths.fastdds_profiles()))


_isolate_ros()
settings.register_profile("imp_ros", derandomize=True, database=None, deadline=None)
settings.load_profile("imp_ros")

# The folder of the run's two lock files (``machine_turn``): made by the process that starts the run
# (pytest itself, or xdist's controller, before it starts its workers, which inherit it).
LOCKS = "IMP_TEST_LOCKS"


def pytest_configure(config: pytest.Config) -> None:
    if "PYTEST_XDIST_WORKER" not in os.environ:
        os.environ[LOCKS] = tempfile.mkdtemp(prefix="imp_ros_test_locks_")


def pytest_unconfigure(config: pytest.Config) -> None:
    if "PYTEST_XDIST_WORKER" not in os.environ:
        shutil.rmtree(os.environ.pop(LOCKS), ignore_errors=True)


TURNS = ("background", "alone", "shared")  # a test's turn on the machine (``turn_of``), in the order they start


def turn_of(item: pytest.Item) -> str:
    """``alone`` or ``background`` (marked so), else ``shared``."""
    return next((turn for turn in TURNS if item.get_closest_marker(turn)), "shared")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Whole modules, each in its order: those with a ``background`` test first, then those with an
    ``alone`` test, then the rest. The long in-process computations then fill the cores that the
    real-time tests, one at a time, leave idle."""
    turns = {}
    for item in items:
        turns[item.module] = min(turns.get(item.module, "shared"), turn_of(item), key=TURNS.index)
    items.sort(key=lambda item: TURNS.index(turns[item.module]))


def can_leave_idle() -> bool:
    """Whether this process may go back from SCHED_IDLE: as root, or with an RLIMIT_NICE that allows
    its nice value (sched(7))."""
    return os.geteuid() == 0 or 20 - resource.getrlimit(resource.RLIMIT_NICE)[0] <= os.nice(0)


@contextmanager
def idle_priority() -> Iterator[None]:
    """This thread, and every process it starts meanwhile, at SCHED_IDLE: the CPU only when nothing
    else wants it. Then the thread's scheduling as it was. Where it could not go back (``can_leave_idle``),
    the scheduling is left as it is."""
    if not can_leave_idle():
        yield
        return
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    try:
        yield
    finally:
        os.sched_setscheduler(0, policy, param)


@contextmanager
def machine_turn(folder: Path, turn: str) -> Iterator[None]:
    """Hold the machine for one test. ``shared``: with the tests of the other workers. ``alone``: to
    itself; it first takes the turn, so that no other test starts, then waits for the running ones to
    end (flock on two files: it is not starved by a stream of shared holders). ``background``: pure
    computation, beside anything, even an ``alone`` test, at idle priority."""
    if turn == "background":
        with idle_priority():
            yield
        return
    alone = turn == "alone"
    with open(folder / "turn", "a") as turns, open(folder / "machine", "a") as machine:
        fcntl.flock(turns, fcntl.LOCK_EX if alone else fcntl.LOCK_SH)
        fcntl.flock(machine, fcntl.LOCK_EX if alone else fcntl.LOCK_SH)
        if not alone:
            fcntl.flock(turns, fcntl.LOCK_UN)
        yield  # closing the files lets go of both locks


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None):
    """Each test (with the module fixtures it sets up or tears down) in its turn on the machine."""
    with machine_turn(Path(os.environ[LOCKS]), turn_of(item)):
        return (yield)


@pytest.fixture(scope="session")
def config() -> RobotConfig:
    """config/robot.yaml: the probe tool, working height, reach and home pose."""
    return load_robot_config()


@pytest.fixture(scope="session")
def robot(config: RobotConfig) -> RobotModel:
    """The Pinocchio model of the UR5 with its probe (shared: tests must not change it)."""
    return RobotModel(config.tool)


# Real-time graph tests pace the fake hardware (and the controller's latency) at this many sim seconds
# per wall second. This machine kind needed ~4 cores per sim second for the full graph at its rates on
# 2026-12-20 (docs/BENCHMARKS.md, session 13: ~0.3 ms of CPU per rclpy message), 1.3 at 0.25; on a
# machine that keeps real time, IMP_TEST_REALTIME_FACTOR=1 runs them unpaced.
REALTIME_FACTOR = float(os.environ.get("IMP_TEST_REALTIME_FACTOR", "0.25"))


def node_spec(name: str, **overrides: object) -> NodeSpec:
    """The spec of a graph node with its config/<name>.yaml and ``overrides``."""
    return NodeSpec(name=name, module=f"imp_ros.nodes.{name}", param_files=[str(REPO / "config" / f"{name}.yaml")],
                    overrides=dict(overrides))


class Graph:
    """Nodes started by a test; every one is stopped at the end of the test, whatever happens."""

    def __init__(self) -> None:
        self.processes: list[NodeProcess] = []

    def start(self, spec: NodeSpec) -> NodeProcess:
        """Start one node process."""
        process = NodeProcess(spec, dict(os.environ))
        self.processes.append(process)
        return process

    def alive(self) -> None:
        """Fail the test, with the node's last output, if a node has died."""
        for process in self.processes:
            code = process.exit_code()
            if code is not None:
                tail = "\n".join(process.tail())
                pytest.fail(f"node {process.name} exited with {code}:\n{tail}")

    def stop(self) -> None:
        """Stop everything, the recorder last."""
        stop_all(self.processes, last={"recorder"})


@pytest.fixture
def graph() -> Iterator[Graph]:
    """A node graph that is torn down after the test."""
    nodes = Graph()
    try:
        yield nodes
    finally:
        nodes.stop()


_executors: dict[object, object] = {}  # a test node → the EventsExecutor that spins it (spin_once)


def spin_once(node, timeout_sec: float) -> None:
    """Handle one callback of the test's ``node``, waiting at most ``timeout_sec`` [s], on an
    EventsExecutor of its own. ``rclpy.spin_once`` builds a SingleThreadedExecutor's wait set on every
    call: ~1 ms a message on a slow machine of this kind (2026-12-20), 2.5× the EventsExecutor, and a
    test watching /joint_states at 500 Hz with it took a core from the graph it watched."""
    from rclpy.experimental import EventsExecutor

    executor = _executors.get(node)
    if executor is None:
        executor = _executors[node] = EventsExecutor()
        executor.add_node(node)
    executor.spin_once(timeout_sec=timeout_sec)


def stop_spinning() -> None:
    """Shut down the executors ``spin_once`` made (before the nodes and the rclpy context go)."""
    while _executors:
        _executors.popitem()[1].shutdown()


@contextmanager
def ros_participant(make: Callable[[], object]) -> Iterator[object]:
    """An rclpy context and the test's own participant ``make()`` (it holds its rclpy node as ``.node``),
    both shut down after."""
    import rclpy

    rclpy.init()
    participant = make()
    try:
        yield participant
    finally:
        stop_spinning()
        participant.node.destroy_node()
        rclpy.try_shutdown()


def kill_children(children: list[subprocess.Popen], timeout: float) -> None:
    """Kill every child process still running, then reap each (at most ``timeout`` [s] apiece)."""
    for child in children:
        if child.poll() is None:
            child.kill()
        child.wait(timeout)


def wait_until(condition, timeout: float, spin=None, what: str = "condition") -> None:
    """Poll ``condition()`` (spinning ``spin()`` between polls) until true or fail after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout} s waiting for {what}")
        if spin is not None:
            spin()
        else:
            time.sleep(0.05)
