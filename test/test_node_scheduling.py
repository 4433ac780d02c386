"""Per-node scheduling of the bringup (imp_ros/launch/processes.py): real-time priority and nice values
are set in the child before exec, so the node and every thread it starts run with them."""

from __future__ import annotations

import io
import os

import pytest

from imp_ros.launch.processes import NodeProcess, NodeSpec



@pytest.fixture
def sleeper_module(tmp_path, monkeypatch):
    """A module that sleeps 5 s, importable by the child through PYTHONPATH."""
    package = tmp_path / "imp_ros_sched_probe"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "sleep.py").write_text("import time\ntime.sleep(5)\n")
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


@pytest.mark.parametrize("field, value", [("realtime_priority", 100), ("realtime_priority", -1), ("nice", 20), ("nice", -21)])
def test_out_of_range_scheduling_is_refused_with_the_node_named(field, value):
    with pytest.raises(ValueError, match=rf"node probe: {field} {value} outside"):
        NodeSpec("probe", "x", **{field: value})
