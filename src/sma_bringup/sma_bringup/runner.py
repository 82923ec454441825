"""Process supervision of a node graph: start, prefixed logs, readiness, ordered clean stop.

The children are the very executables ``ros2 run <package> <executable>`` starts, found through
the ament index as ros2run finds them (``<prefix>/lib/<package>/<executable>``). Each child runs
in its own session (a terminal's Ctrl-C reaches only the supervisor, which then stops the
children in the order it chooses), its stdout and stderr are merged and streamed line by line
with a ``[name]`` prefix, and optionally copied to ``<log_dir>/<name>.log``.

DDS stays on this machine unless the caller asks otherwise: :func:`ros_environment` sets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` when the user has not set it, and a domain id of the
graph's own (see :func:`claim_domain_id`).

No rclpy import here; :mod:`sma_bringup.sim` adds the graph probe.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Callable, Mapping, Sequence, TextIO

from sma_common import launching
from sma_common.launching import LaunchError, executable_path

__all__ = ['RunnerError', 'executable_path', 'ros_environment', 'claim_domain_id',
           'describe_exit', 'ChildSpec', 'Child', 'Supervisor', 'DOMAIN_RANGE']

#: Domain ids the runner claims when ROS_DOMAIN_ID is unset (tests use 120-199, demos 60-79).
DOMAIN_RANGE = range(100, 120)
#: The error of every start, readiness and domain-claim failure (raised by
#: :func:`executable_path` and :func:`claim_domain_id` of :mod:`sma_common.launching` too).
RunnerError = LaunchError


def claim_domain_id(candidates: Sequence[int] = DOMAIN_RANGE) -> tuple[int, IO[str]]:
    """Claim a ROS domain id no other run on this machine holds (a lock file per id).

    Returns the id and the open lock file; the claim lasts until the file is closed.
    """
    return launching.claim_domain_id(candidates)


def ros_environment(domain_id: int, *, network: bool = False,
                    base: Mapping[str, str] | None = None) -> dict[str, str]:
    """The children's environment: domain ``domain_id``, loopback discovery unless ``network``.

    With ``network`` false, ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is ``LOCALHOST`` unless the user
    set it; with ``network`` true the user's settings (or the DDS defaults) are kept.
    """
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    if not network:
        env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        env.pop('ROS_LOCALHOST_ONLY', None)
    env.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
    return env


def describe_exit(code: int | None) -> str:
    """'exit code 1', 'killed by SIGKILL', 'still running'."""
    if code is None:
        return 'still running'
    if code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'killed by signal {-code}'
    return f'exit code {code}'


@dataclass(frozen=True)
class ChildSpec:
    """What to start: ``argv[0]`` is ``ros2 run``'s executable of ``package``/``executable``.

    ``args`` follow the executable (e.g. ``--ros-args --params-file F``). ``stop_timeout`` [s]
    is how long a SIGINT may take before SIGKILL.
    """

    name: str
    package: str
    executable: str
    args: tuple[str, ...] = ()
    stop_timeout: float = 10.0

    def argv(self) -> list[str]:
        return [str(executable_path(self.package, self.executable)), *self.args]


class Child:
    """A running child: its process, a log pump thread, and the last lines it printed."""

    def __init__(self, spec: ChildSpec, env: Mapping[str, str], out: TextIO,
                 log_dir: Path | None = None, keep_lines: int = 400):
        self.spec = spec
        self.name = spec.name
        self.argv = spec.argv()
        self._out = out
        self._out_lock = _OUT_LOCK
        self._lines: deque[str] = deque(maxlen=keep_lines)
        self._lines_lock = threading.Lock()
        self._log = open(log_dir / f'{spec.name}.log', 'w') if log_dir is not None else None
        self.started = time.monotonic()
        self.stopping = False
        self.popen = subprocess.Popen(self.argv, env=dict(env), stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                      start_new_session=True, text=True, errors='replace',
                                      bufsize=1)
        self._pump = threading.Thread(target=self._read, name=f'log-{spec.name}', daemon=True)
        self._pump.start()

    @property
    def pid(self) -> int:
        return self.popen.pid

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for line in self.popen.stdout:
            line = line.rstrip('\n')
            with self._lines_lock:
                self._lines.append(line)
            if self._log is not None:
                self._log.write(line + '\n')
                self._log.flush()
            with self._out_lock:
                try:
                    self._out.write(f'[{self.name}] {line}\n')
                    self._out.flush()
                except (OSError, ValueError):
                    pass

    def output(self) -> str:
        """The last lines the child printed (stdout and stderr)."""
        with self._lines_lock:
            return '\n'.join(self._lines)

    def matches(self, pattern: str) -> bool:
        """Whether a kept output line matches ``pattern`` (a regex)."""
        rx = re.compile(pattern)
        with self._lines_lock:
            return any(rx.search(line) for line in self._lines)

    def poll(self) -> int | None:
        return self.popen.poll()

    def alive(self) -> bool:
        return self.popen.poll() is None

    def signal(self, sig: int) -> None:
        """Send ``sig`` to the child's process group (it and anything it started)."""
        if self.alive():
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, timeout: float | None = None) -> int:
        """SIGINT (Ctrl-C), wait up to ``timeout`` [s], then SIGKILL; the exit code."""
        self.stopping = True
        timeout = self.spec.stop_timeout if timeout is None else timeout
        if self.alive():
            self.signal(signal.SIGINT)
            try:
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self._note(f'did not stop within {timeout:g} s of SIGINT: SIGKILL')
                self.signal(signal.SIGKILL)
                self.popen.wait(timeout=5.0)
        self._pump.join(timeout=2.0)
        if self._log is not None:
            self._log.close()
            self._log = None
        return self.popen.returncode

    def _note(self, text: str) -> None:
        with self._out_lock:
            self._out.write(f'[{self.name}] {text}\n')
            self._out.flush()


_OUT_LOCK = threading.Lock()


@dataclass
class Supervisor:
    """Starts children, watches them, and stops them in a given order.

    Parameters
    ----------
    env : mapping
        Environment of every child (see :func:`ros_environment`).
    out : text stream
        Where prefixed child output and the supervisor's own lines go.
    log_dir : path, optional
        Also write each child's output to ``<log_dir>/<name>.log``.
    """

    env: Mapping[str, str]
    out: TextIO = field(default_factory=lambda: sys.stdout)
    log_dir: Path | None = None
    prefix: str = 'sim'
    children: dict[str, Child] = field(default_factory=dict)

    def say(self, text: str) -> None:
        """A line of the supervisor's own, prefixed ``[<prefix>]``."""
        with _OUT_LOCK:
            self.out.write(f'[{self.prefix}] {text}\n')
            self.out.flush()

    def start(self, spec: ChildSpec) -> Child:
        if spec.name in self.children:
            raise RunnerError(f'a child called {spec.name!r} is already running')
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        try:
            child = Child(spec, self.env, self.out, self.log_dir)
        except OSError as exc:
            raise RunnerError(f'cannot start {spec.name!r}: {exc}') from exc
        self.children[spec.name] = child
        self.say(f'started {spec.name} (pid {child.pid}): {spec.package} {spec.executable}')
        return child

    def dead(self) -> list[Child]:
        """Children that exited without being asked to stop."""
        return [c for c in self.children.values() if not c.stopping and not c.alive()]

    def wait_until(self, predicate: Callable[[], bool], timeout: float, what: str,
                   step: Callable[[float], None] | None = None,
                   stop: Callable[[], bool] | None = None) -> None:
        """Wait for ``predicate``; fail early if a child dies (or ``stop()`` turns true).

        ``step(seconds)`` is called between checks (e.g. to spin a probe node); the default
        sleeps.

        Raises
        ------
        RunnerError
            On timeout, a dead child, or ``stop()``, naming what was awaited.
        """
        deadline = time.monotonic() + timeout
        while True:
            if predicate():
                return
            dead = self.dead()
            if dead:
                c = dead[0]
                raise RunnerError(f'{c.name} died ({describe_exit(c.poll())}) while waiting '
                                  f'for {what}')
            if stop is not None and stop():
                raise RunnerError(f'interrupted while waiting for {what}')
            if time.monotonic() > deadline:
                raise RunnerError(f'timed out after {timeout:g} s waiting for {what}')
            (step or time.sleep)(0.05)

    def stop_all(self, order: Sequence[str] | None = None) -> dict[str, int]:
        """Stop the children in ``order`` (names; the rest afterwards, newest first).

        Returns every child's exit code.
        """
        names = [n for n in (order or []) if n in self.children]
        names += [n for n in reversed(list(self.children)) if n not in names]
        codes: dict[str, int] = {}
        for n in names:
            child = self.children[n]
            was_alive = child.alive()
            codes[n] = child.stop()
            if was_alive:
                self.say(f'stopped {n}: {describe_exit(codes[n])}')
        return codes
