"""The graph-test harness, a pytest plugin: fixture ``ros_graph``.

Installed with sma_common, pytest loads it through the ``pytest11`` entry point
``sma_ros_graph``, so the tests of every package (``colcon test --packages-select <pkg>``) and
the workspace's own get the fixture; other modules import :class:`RosGraph`,
:class:`NodeProcess`, :func:`ros_environment` and :func:`ros_args` from here.

Graph tests start node executables as real processes from the colcon install tree -- the very
files ``ros2 run <package> <executable>`` runs, found through the ament index as ros2run does --
and talk to them over real DDS from a test node in its own rclpy Context.

Every graph gets a ROS domain id of its own (held by a lock file, so concurrent test runs on this
machine never see each other) and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, so nothing leaves
loopback. Processes are ended (SIGINT, then SIGKILL) when the test ends, pass or fail.

Usage::

    def test_something(ros_graph):
        proc = ros_graph.start('sma_kinematics', 'kinematics', params={'robot': 'fish_3segment'})
        node = ros_graph.node('probe')
        ...
        ros_graph.spin_until(lambda: got, timeout=10.0)
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

import pytest

from sma_common.launching import claim_domain_id, executable_path

# The test process itself (in-test nodes, in-process node tests) is confined to loopback too.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)

DOMAIN_RANGE = range(120, 200)   # ids used by tests; the sim runner and demo use 100-119


def _claim_domain_id() -> tuple[int, Any]:
    """Claim a free ROS domain id on this machine; the returned file keeps the claim alive."""
    start = os.getpid() % len(DOMAIN_RANGE)
    return claim_domain_id(list(DOMAIN_RANGE[start:]) + list(DOMAIN_RANGE[:start]))


def ros_environment(domain_id: int, log_dir: Path | None = None) -> dict[str, str]:
    """The environment for a process of a test graph: confined to loopback, own domain."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)
    env.pop('ROS_STATIC_PEERS', None)
    env.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    env['PYTHONUNBUFFERED'] = '1'
    env['RCUTILS_COLORIZED_OUTPUT'] = '0'
    if log_dir is not None:
        env['ROS_LOG_DIR'] = str(log_dir)
    return env


def ros_args(params: Mapping[str, Any] | None = None,
             remaps: Mapping[str, str] | None = None,
             namespace: str | None = None, name: str | None = None) -> list[str]:
    """``--ros-args`` for parameters, remappings, namespace and node name."""
    out: list[str] = []
    for key, value in (params or {}).items():
        if isinstance(value, bool):
            text = 'true' if value else 'false'
        elif isinstance(value, (list, tuple)):
            text = '[' + ','.join(repr(v) if isinstance(v, str) else str(v) for v in value) + ']'
        else:
            text = str(value)
        out += ['-p', f'{key}:={text}']
    for src, dst in (remaps or {}).items():
        out += ['-r', f'{src}:={dst}']
    if namespace:
        out += ['-r', f'__ns:={namespace}']
    if name:
        out += ['-r', f'__node:={name}']
    return ['--ros-args', *out] if out else []


class NodeProcess:
    """A node executable running as its own process; output goes to a log file."""

    def __init__(self, argv: Sequence[str], env: Mapping[str, str], log_path: Path):
        self.argv = list(argv)
        self.log_path = log_path
        self._log = open(log_path, 'wb')
        self.popen = subprocess.Popen(self.argv, env=dict(env), stdout=self._log,
                                      stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                      start_new_session=True)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def output(self) -> str:
        """Everything the process printed so far (stdout and stderr)."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def wait_for_output(self, pattern: str, timeout: float = 15.0) -> re.Match[str]:
        """Wait until the output matches ``pattern`` (a regex); fail with the output if not."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            match = re.search(pattern, self.output())
            if match:
                return match
            if not self.alive():
                break
            time.sleep(0.05)
        raise AssertionError(f'{self.argv[0]}: no output matching {pattern!r} '
                             f'(exit code {self.popen.poll()}); output:\n{self.output()}')

    def send_signal(self, sig: int) -> None:
        if self.alive():
            os.killpg(self.popen.pid, sig)

    def stop(self, timeout: float = 10.0, sig: int = signal.SIGINT) -> int:
        """Send ``sig`` (Ctrl-C by default), wait, then SIGKILL; return the exit code."""
        if self.alive():
            try:
                self.send_signal(sig)
                self.popen.wait(timeout=timeout)
            except (subprocess.TimeoutExpired, ProcessLookupError):
                pass
        if self.alive():
            self.send_signal(signal.SIGKILL)
            self.popen.wait(timeout=5.0)
        self._log.close()
        return self.popen.returncode

    def kill(self) -> None:
        """SIGKILL the process group, as a crash would end it."""
        self.send_signal(signal.SIGKILL)
        self.popen.wait(timeout=5.0)


class RosGraph:
    """Real node processes plus in-test rclpy nodes, all in one private ROS domain."""

    def __init__(self, workdir: Path):
        self.domain_id, self._claim = _claim_domain_id()
        self.workdir = workdir
        self.env = ros_environment(self.domain_id, workdir / 'ros_log')
        self.processes: list[NodeProcess] = []
        self._context = None
        self._executor = None
        self._nodes: list[Any] = []

    # processes -----------------------------------------------------------------------------
    def start(self, package: str, executable: str, *args: str,
              params: Mapping[str, Any] | None = None, remaps: Mapping[str, str] | None = None,
              namespace: str | None = None, name: str | None = None) -> NodeProcess:
        """Start ``ros2 run package executable args --ros-args ...`` as a process."""
        argv = [str(executable_path(package, executable)), *args,
                *ros_args(params, remaps, namespace, name)]
        log = self.workdir / f'{package}.{executable}.{len(self.processes)}.log'
        proc = NodeProcess(argv, self.env, log)
        self.processes.append(proc)
        return proc

    def run(self, argv: Sequence[str], timeout: float = 60.0) -> subprocess.CompletedProcess:
        """Run a command to completion in this graph's environment (captures text output)."""
        return subprocess.run(list(argv), env=self.env, capture_output=True, text=True,
                              timeout=timeout, stdin=subprocess.DEVNULL)

    # in-test nodes -------------------------------------------------------------------------
    def node(self, name: str = 'probe') -> Any:
        """An rclpy node in this graph's own Context, spun by :meth:`spin_until`."""
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        if self._context is None:
            self._context = rclpy.Context()
            rclpy.init(context=self._context, domain_id=self.domain_id)
            self._executor = SingleThreadedExecutor(context=self._context)
        node = rclpy.create_node(name, context=self._context)
        self._executor.add_node(node)
        self._nodes.append(node)
        return node

    def spin_for(self, seconds: float) -> None:
        """Spin the in-test nodes for ``seconds`` of wall time."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self._executor.spin_once(timeout_sec=min(0.01, max(deadline - time.monotonic(), 0)))

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 15.0,
                   message: str = 'condition') -> None:
        """Spin until ``predicate()`` is true; fail with every process's output if it is not."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return
            self._executor.spin_once(timeout_sec=0.01)
        if predicate():
            return
        logs = '\n'.join(f'--- {p.argv[0]} (alive={p.alive()})\n{p.output()[-4000:]}'
                         for p in self.processes)
        raise AssertionError(f'timed out after {timeout} s waiting for {message}\n{logs}')

    # teardown ------------------------------------------------------------------------------
    def shutdown(self) -> None:
        for proc in self.processes:
            proc.stop(timeout=5.0)
        for node in self._nodes:
            node.destroy_node()
        if self._context is not None:
            self._executor.shutdown()
            self._context.try_shutdown()
        self._claim.close()


@pytest.fixture
def ros_graph(tmp_path: Path) -> Iterator[RosGraph]:
    """A private ROS graph for one test; its processes end with the test, pass or fail."""
    graph = RosGraph(tmp_path)
    try:
        yield graph
    finally:
        graph.shutdown()
