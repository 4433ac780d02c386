"""Node processes of the bringup (imp_ros/launch/processes.py, bringup/bringup.py): real-time priority
and nice values are set in the child before exec, so the node and every thread it starts run with
them; a node is ready once it logs so, and a staged start waits for it."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from imp_ros.launch.processes import ORPHANED_EXIT, NodeProcess, NodeSpec, _child_setup

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bringup"))
import bringup  # noqa: E402
from bringup import NotReady, wait_until_ready  # noqa: E402



@pytest.fixture
def sleeper_module(tmp_path, monkeypatch):
    """A module that sleeps 5 s, importable by the child through PYTHONPATH."""
    package = tmp_path / "imp_ros_sched_probe"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "sleep.py").write_text("import time\ntime.sleep(5)\n")
    (package / "ready.py").write_text("import time\ntime.sleep(0.3)\nprint('[INFO] [0.0] [probe]: ready', flush=True)\n"
                                      "time.sleep(5)\n")
    (package / "fail.py").write_text("raise SystemExit(3)\n")
    env = dict(os.environ, PYTHONPATH=f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    return "imp_ros_sched_probe.sleep", env


def start(spec: NodeSpec, env: dict[str, str]) -> NodeProcess:
    return NodeProcess(spec, env, log=io.StringIO())


def test_realtime_priority_is_given_to_the_node_or_its_refusal_reported(sleeper_module):
    module, env = sleeper_module
    process = start(NodeSpec("probe", module, realtime_priority=12), env)
    try:
        allowed = os.geteuid() == 0  # this project's machines and CI run as root
        assert process.scheduling_refused is (not allowed)
        if allowed:
            assert os.sched_getscheduler(process.popen.pid) == os.SCHED_FIFO
            assert os.sched_getparam(process.popen.pid).sched_priority == 12
    finally:
        assert process.stop(timeout=2.0) is not None


def test_nice_value_is_applied_and_default_scheduling_is_left_alone(sleeper_module):
    module, env = sleeper_module
    niced = start(NodeSpec("niced", module, nice=7), env)
    plain = start(NodeSpec("plain", module), env)
    try:
        base = os.getpriority(os.PRIO_PROCESS, 0)
        assert os.getpriority(os.PRIO_PROCESS, niced.popen.pid) == min(19, base + 7)
        assert os.sched_getscheduler(plain.popen.pid) == os.SCHED_OTHER
        assert os.getpriority(os.PRIO_PROCESS, plain.popen.pid) == base
        assert not niced.scheduling_refused and not plain.scheduling_refused
    finally:
        niced.stop(timeout=2.0)
        plain.stop(timeout=2.0)


def test_a_node_has_a_process_group_of_its_own_in_the_bringups_session(sleeper_module):
    """Its own group: the bringup signals it alone. The bringup's session: with autogroup scheduling a
    session of its own would weigh as much as the bringup's, whatever its nice value."""
    module, env = sleeper_module
    process = start(NodeSpec("probe", module), env)
    try:
        assert os.getpgid(process.popen.pid) == process.popen.pid != os.getpgid(0)
        assert os.getsid(process.popen.pid) == os.getsid(0)
        if Path("/proc/self/autogroup").exists():  # "/autogroup-2951 nice 0"; empty where autogroup is off
            assert Path(f"/proc/{process.popen.pid}/autogroup").read_text() == Path("/proc/self/autogroup").read_text()
    finally:
        process.stop(timeout=2.0)


def test_a_child_whose_starter_died_before_its_prctl_ends_before_exec():
    """PR_SET_PDEATHSIG only covers a parent alive at the prctl: the child checks that it still is."""
    command = [sys.executable, "-c", "raise SystemExit(0)"]
    assert subprocess.run(command, preexec_fn=_child_setup(0, 0, os.getpid())).returncode == 0
    someone_else = os.getppid()  # not the child's parent: as if this process had died and it were reparented
    assert subprocess.run(command, preexec_fn=_child_setup(0, 0, someone_else)).returncode == ORPHANED_EXIT


@pytest.mark.parametrize("field, value", [("realtime_priority", 100), ("realtime_priority", -1), ("nice", 20), ("nice", -21)])
def test_out_of_range_scheduling_is_refused_with_the_node_named(field, value):
    with pytest.raises(ValueError, match=rf"node probe: {field} {value} outside"):
        NodeSpec("probe", "x", **{field: value})


def test_staged_start_waits_until_the_node_says_it_is_ready(sleeper_module):
    module, env = sleeper_module
    package = module.rsplit(".", 1)[0]
    process = start(NodeSpec("probe", f"{package}.ready"), env)
    try:
        assert not process.ready
        begin = time.monotonic()
        wait_until_ready([process], timeout=10.0)
        assert process.ready and time.monotonic() - begin >= 0.2
    finally:
        process.stop(timeout=2.0)


def test_staged_start_names_a_node_that_exits_or_stays_silent(sleeper_module):
    module, env = sleeper_module
    package = module.rsplit(".", 1)[0]
    failing = start(NodeSpec("failing", f"{package}.fail"), env)
    silent = start(NodeSpec("silent", module), env)
    try:
        with pytest.raises(NotReady, match=r"'failing' \(status 3\) exited while starting"):
            wait_until_ready([failing], timeout=10.0)
        with pytest.raises(NotReady, match=r"\['silent'\] not ready after 1 s"):
            wait_until_ready([silent], timeout=1.0)
    finally:
        failing.stop(timeout=2.0)
        silent.stop(timeout=2.0)


def test_a_stop_signal_while_a_node_starts_only_sets_a_flag_and_the_wait_ends_interrupted(sleeper_module):
    """The handler raises nothing (raised inside rclpy's C++, pybind11 turned the bringup's Interrupted into
    a RuntimeError and the bringup ended on it, without its report); the wait ends at its next look."""
    module, env = sleeper_module
    silent = start(NodeSpec("silent", module), env)
    previous = signal.signal(signal.SIGINT, bringup._request_stop)
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    try:
        timer.start()
        begin = time.monotonic()
        with pytest.raises(bringup.Interrupted):
            wait_until_ready([silent], timeout=10.0)
        assert 0.3 <= time.monotonic() - begin < 5.0
        assert bringup._request_stop(signal.SIGINT, None) is None
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
        bringup._stop_requested.clear()
        silent.stop(timeout=2.0)


def test_the_default_graph_lists_every_node_with_its_scheduling_for_each_mode():
    from bringup import GRAPH_FILE, load_graph

    live, lockstep = load_graph(GRAPH_FILE), load_graph(GRAPH_FILE, lockstep=True)
    assert [s.name for s in live] == ["recorder", "controller", "planner", "driver_bridge", "understanding",
                                      "fake_hardware"]
    recorder = {s.name: s for s in live}["recorder"], {s.name: s for s in lockstep}["recorder"]
    assert (recorder[0].realtime_priority, recorder[0].nice) == (0, 5)  # real time: best effort
    assert recorder[1].realtime_priority == 12  # lock-step: below the loop, above the understanding
    understanding = {s.name: s for s in lockstep}["understanding"]
    assert 0 < understanding.realtime_priority < min(s.realtime_priority for s in lockstep
                                                     if s.name in ("controller", "planner", "fake_hardware"))
    assert [s.name for s in live if not s.joint_states] == ["understanding"]
    assert live[-1].start_when_ready


def test_the_nodes_get_the_fast_dds_profile_and_fast_dds_loads_it(monkeypatch, tmp_path):
    from bringup import node_environment

    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE", raising=False)
    env = node_environment()
    profile = Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"])
    assert profile.name == "fastdds.xml" and profile.is_file()
    participant = ("import rclpy; from std_msgs.msg import String; rclpy.init(); "
                   "rclpy.create_node('profile_probe').create_publisher(String, '/profile_probe', 10); rclpy.shutdown()")
    result = subprocess.run([sys.executable, "-c", participant], env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0 and "XMLPARSER" not in result.stdout + result.stderr, result.stdout + result.stderr
    broken = profile.read_text().replace("</heartbeatPeriod>", "")  # the same check sees a profile it cannot parse
    (bad := tmp_path / "broken_fastdds.xml").write_text(broken)
    result = subprocess.run([sys.executable, "-c", participant], env={**env, "FASTRTPS_DEFAULT_PROFILES_FILE": str(bad)},
                            capture_output=True, text=True, timeout=60)
    assert "XMLPARSER" in result.stdout + result.stderr


def test_each_node_runs_one_openblas_thread(monkeypatch):
    from bringup import node_environment

    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    env = node_environment()
    assert env["OPENBLAS_NUM_THREADS"] == "1"
    threads = "import os, numpy; print(len(os.listdir('/proc/self/task')))"  # OpenBLAS's pool: threads of the process
    counts = [int(subprocess.run([sys.executable, "-c", threads], env=e, capture_output=True, text=True, timeout=60).stdout)
              for e in (env, {**env, "OPENBLAS_NUM_THREADS": "2"})]
    assert counts[0] == 1 and counts[1] == 2, counts
