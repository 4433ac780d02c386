"""Node processes of a bringup: start with prefixed logs, watch, stop in order (no rclpy here).

Each node is a separate Python process (``python -m <module> --ros-args ...``) in its own process
group, with PR_SET_PDEATHSIG so that it receives SIGINT if the bringup itself dies (even by
SIGKILL): the recorder then still closes its bag. The group is not a session of its own: with the
kernel's autogroup scheduling (sched(7)) each session is a scheduling group of its own, and the nodes'
nice values would count only within it, a node's session weighing as much as the bringup's.

Scheduling: a node may ask for a real-time priority (SCHED_FIFO, as ros2_control's controller
manager does) or a nice value. Both are set in the child before exec, so every thread it starts
(DDS included) inherits them. Where the OS refuses (no CAP_SYS_NICE, RLIMIT_RTPRIO 0) the node
runs with normal scheduling and ``NodeProcess.scheduling_refused`` says so; the kernel's RT
throttling (sched_rt_runtime_us, 95 % by default) keeps a runaway real-time node from freezing the machine.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TextIO

_PR_SET_PDEATHSIG = 1
READY_MESSAGE = "ready"  # what a node logs (rclpy logger, INFO) once constructed: "[INFO] [...] [name]: ready"
# s wall, a stopping node's longest wait for its reliable subscribers' acknowledgements: they come on
# the writer's heartbeats, every 0.1 s with config/fastdds.xml, every 3 s by Fast DDS's default
ACKNOWLEDGEMENT_TIMEOUT = 5.0
STOP_TIMEOUT = ACKNOWLEDGEMENT_TIMEOUT + 3.0  # s wall from SIGINT to SIGKILL
ORPHANED_EXIT = 128 + signal.SIGINT  # a node's status when its bringup died before its exec: as if the SIGINT came


def _child_setup(realtime_priority: int, nice: int, parent: int) -> Callable[[], None]:
    """What the child runs before exec: SIGINT when the parent dies, then its scheduling (best effort).
    ``parent`` is the starting process's pid: one that died between the fork and the prctl sends no
    signal, so the child then ends before exec with ``ORPHANED_EXIT``, instead of running unowned."""

    def setup() -> None:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGINT)
        if os.getppid() != parent:
            os._exit(ORPHANED_EXIT)
        try:
            if realtime_priority:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(realtime_priority))
            if nice:
                os.nice(nice)
        except OSError:
            pass  # the parent sees the policy it got (NodeProcess.scheduling_refused)

    return setup


@dataclass
class NodeSpec:
    """A node to start: its name, Python module, parameter files and single overrides."""

    name: str
    module: str
    param_files: list[str] = field(default_factory=list)
    overrides: dict[str, object] = field(default_factory=dict)
    realtime_priority: int = 0  # SCHED_FIFO priority 1..99; 0: normal scheduling
    nice: int = 0  # -20..19, for normal scheduling
    start_when_ready: bool = False  # start it once every node started before it is ready
    joint_states: bool = True  # it subscribes to /joint_states (the fake hardware waits for it)

    def __post_init__(self) -> None:
        if not 0 <= self.realtime_priority <= 99:
            raise ValueError(f"node {self.name}: realtime_priority {self.realtime_priority} outside 0..99")
        if not -20 <= self.nice <= 19:
            raise ValueError(f"node {self.name}: nice {self.nice} outside -20..19")

    def command(self) -> list[str]:
        """The argv that starts it."""
        args = [sys.executable, "-u", "-m", self.module, "--ros-args", "-r", f"__node:={self.name}"]
        for path in self.param_files:
            args += ["--params-file", path]
        for key, value in self.overrides.items():
            text = str(value).lower() if isinstance(value, bool) else str(value)
            args += ["-p", f"{key}:={text}"]
        return args


class NodeProcess:
    """One running node; its output lines are copied to ``log`` prefixed with ``[name]``."""

    def __init__(self, spec: NodeSpec, env: dict[str, str], log: TextIO = sys.stdout) -> None:
        self.spec = spec
        self.popen = subprocess.Popen(
            spec.command(), env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, bufsize=1, process_group=0,
            preexec_fn=_child_setup(spec.realtime_priority, spec.nice, os.getpid()),
        )
        self.scheduling_refused = self._scheduling_refused()
        self._log = log
        self._lines: list[str] = []
        self._reader = threading.Thread(target=self._copy_output, daemon=True)
        self._reader.start()

    def _copy_output(self) -> None:
        assert self.popen.stdout is not None
        for line in self.popen.stdout:
            self._lines.append(line.rstrip())
            print(f"[{self.spec.name}] {line.rstrip()}", file=self._log, flush=True)

    def _scheduling_refused(self) -> bool:
        """Whether the child runs without the real-time priority it asked for."""
        if not self.spec.realtime_priority:
            return False
        try:
            return os.sched_getscheduler(self.popen.pid) != os.SCHED_FIFO
        except OSError:  # already gone
            return False

    @property
    def name(self) -> str:
        """The node's name."""
        return self.spec.name

    def exit_code(self) -> int | None:
        """None while running, else the exit status (negative: killed by that signal)."""
        return self.popen.poll()

    @property
    def ready(self) -> bool:
        """Whether the node has logged READY_MESSAGE (it is constructed and spinning)."""
        return any(line.endswith(f"]: {READY_MESSAGE}") for line in self._lines)

    def tail(self, lines: int = 20) -> list[str]:
        """Its last output lines."""
        return self._lines[-lines:]

    def interrupt(self) -> None:
        """Send SIGINT if it is still running."""
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)

    def wait_or_kill(self, timeout: float) -> int:
        """Wait up to ``timeout`` [s] for it to end, then SIGKILL its group; returns the exit status."""
        try:
            self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.popen.pid, signal.SIGKILL)
            self.popen.wait()
        self._reader.join(timeout=2.0)
        return self.popen.returncode

    def stop(self, timeout: float) -> int:
        """SIGINT, then SIGKILL after ``timeout`` [s]; returns the exit status."""
        self.interrupt()
        return self.wait_or_kill(timeout)


def stop_all(processes: list[NodeProcess], last: set[str], timeout: float = STOP_TIMEOUT) -> None:
    """Stop every process, those named in ``last`` (the recorder) after all the others have ended
    (each node first waits for its reliable subscribers' acknowledgements: the recorder then holds
    every message, whatever its backlog, and writes it before it closes)."""
    first = [p for p in processes if p.name not in last]
    for process in first:
        process.interrupt()
    deadline = time.monotonic() + timeout
    for process in first:
        process.wait_or_kill(max(0.1, deadline - time.monotonic()))
    for process in processes:
        if process.name in last:
            process.stop(2 * timeout)
