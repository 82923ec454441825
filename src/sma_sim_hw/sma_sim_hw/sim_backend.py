"""The ``sim`` backend of the driver: the robot physics (RobotSim) stepping in real time.

Registered as ``sim`` in the entry-point group ``sma_hardware_interface.backends`` (this
package's ``setup.py``), so ``ros2 run sma_driver driver --ros-args -p backend:=sim`` finds it
when sma_sim_hw is installed; the driver itself does not import the simulator. It stands in for
the robot as ros2_control's mock hardware does.

The physics advances in fixed steps of ``dt = 1 / physics_rate`` seconds, paced by the
monotonic clock, and never runs ahead of real time. Two ways to drive it (``physics_mode``):

``lazy`` (default)
    No thread. Every call that looks at the hardware (:meth:`SimBackend.sample`,
    :meth:`SimBackend.truth`, :meth:`SimBackend.break_wire`) first advances the physics to
    *now* on the caller's thread: step ``k`` (1-based, covering ``[(k-1) dt, k dt]`` after
    :meth:`SimBackend.open`) is computed once the clock has passed ``k dt``. A command given to
    :meth:`SimBackend.set_currents` at time ``t`` is queued (O(1), no physics on the command
    path) and applies from the first step that starts at or after ``t``; steps before it, even
    if computed later, keep the previous currents. So the physics seen by the caller is the
    same as a thread's, without a second thread competing for the GIL with the ROS executor.
    The driver samples at ``publish_rate`` >= 1 Hz, so the catch-up per call is small; more
    than :data:`LAZY_MAX_CATCH_UP` seconds without a call is dropped (counted).
``thread``
    The physics runs on its own thread, catching up with several steps when it falls behind;
    more than :data:`MAX_CATCH_UP` seconds behind (a stalled machine) is dropped instead of
    raced through and counted in :attr:`SimBackend.dropped_time`. The ADCs are sampled after
    every step, so :meth:`SimBackend.sample` never waits for the physics.

The link between the driver and the simulated board can delay and lose what it carries, as a
USB serial link or an I2C bus does (:class:`sma_sim_hw.link.LinkModel`, seeded):
``command_latency`` [s] delays each command before it reaches the physics,
``measurement_latency`` [s] makes each sample show the wires as they were that long ago,
``jitter`` [s] lengthens each delay by a uniform draw from [0, jitter] (order kept), and
``sample_loss`` [0..1] loses samples (:attr:`Sample.lost`: the driver publishes nothing for
them). All zero by default: an ideal link, and no cost.

Besides the :class:`~sma_hardware_interface.Backend` methods it exposes the ground truth
(:meth:`SimBackend.truth`) for the driver's ``sim/*`` topics, and two fault injections for tests
of the driver's fault handling: :attr:`SimBackend.link_down` (every call raises
:class:`~sma_hardware_interface.BackendError`, as an unplugged board would) and
:meth:`SimBackend.break_wire` (an open circuit on one wire).
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray
from sma_hardware_interface import (BackendConfigError, BackendError, Health, HealthLevel,
                                    Sample)

from .link import LinkConfig, LinkModel
from .robot_sim import RobotSim

MAX_CATCH_UP = 0.1          # s of physics the thread catches up at most before dropping time
LAZY_MAX_CATCH_UP = 1.0     # s of physics one lazy call catches up at most (>= 1 / 1 Hz)
PHYSICS_MODES = ('lazy', 'thread')


class SimBackend:
    """Simulated robot behind the :class:`~sma_hardware_interface.Backend` interface.

    Parameters
    ----------
    description : RobotDescription
        The robot to simulate.
    physics_rate : float
        Physics steps per second [Hz] (default 1000; dt = 1/physics_rate must be <= 10 ms).
    seed : int
        Seed of the measurement noise.
    physics_mode : {'lazy', 'thread'}
        How the physics is advanced (see the module docstring); default ``'lazy'``.
    clock : callable, optional
        Monotonic clock [s] pacing the physics (default :func:`time.monotonic`).
    command_latency, measurement_latency, jitter : float
        Delays of the link [s] (see the module docstring); default 0.
    sample_loss : float
        Probability [0, 1) that a sample is lost; default 0.

    Raises
    ------
    BackendConfigError
        For a physics rate outside [100, 100000] Hz, an unknown ``physics_mode`` or a link
        setting out of its range.
    """

    def __init__(self, description: Any, physics_rate: float = 1000.0, seed: int = 0,
                 physics_mode: str = 'lazy', clock: Callable[[], float] | None = None,
                 command_latency: float = 0.0, measurement_latency: float = 0.0,
                 jitter: float = 0.0, sample_loss: float = 0.0, **_ignored: Any):
        rate = float(physics_rate)
        if not (math.isfinite(rate) and 100.0 <= rate <= 100000.0):
            raise BackendConfigError(
                f'physics_rate must be in [100, 100000] Hz (dt <= 10 ms), got {physics_rate!r}')
        if physics_mode not in PHYSICS_MODES:
            raise BackendConfigError(
                f'physics_mode must be one of {PHYSICS_MODES}, got {physics_mode!r}')
        try:
            link = LinkConfig(float(command_latency), float(measurement_latency), float(jitter),
                              float(sample_loss))
        except (TypeError, ValueError) as exc:
            raise BackendConfigError(f'sim backend link: {exc}') from None
        self.link = LinkModel(link, seed=int(seed) + 1)
        self._link_ideal = link.ideal
        self._link_past = link.delays_measurements
        self._commands: deque[tuple[float, NDArray[np.float64]]] = deque()   # thread mode
        self.description = description
        self.wire_ids = tuple(description.wire_ids)
        self.channel_count = len(self.wire_ids)
        self.physics_mode = physics_mode
        self.dt = 1.0 / rate
        self.sim = RobotSim(description, seed=int(seed))
        self.dropped_time = 0.0
        self.steps = 0
        self.link_down = False
        self._clock = clock if clock is not None else time.monotonic
        self._currents = np.zeros(self.channel_count)
        self._latest: Sample | None = None
        self._broken: set[str] = set()
        self._lock = threading.Lock()
        # thread mode
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        # lazy mode: step k is due at _t0 + k dt; _pending holds (first step, currents)
        self._open = False
        self._t0 = 0.0
        self._done = 0
        self._pending: deque[tuple[int, NDArray[np.float64]]] = deque()
        self._applying = np.zeros(self.channel_count)     # currents of the next lazy step
        self._delivered: Sample | None = None             # the last sample over the link
        self._lazy_max_steps = max(1, int(LAZY_MAX_CATCH_UP * rate))

    # Backend --------------------------------------------------------------------------------
    def open(self) -> None:
        """Start the physics (from its present state) with every channel at zero current."""
        self._check_link()
        with self._lock:
            self._currents = np.zeros(self.channel_count)
            self._applying = self._currents
            self._pending.clear()
            self._commands.clear()
            if self.physics_mode == 'lazy':
                if not self._open:
                    self._t0, self._done = self._clock(), 0
                    self._latest = None
                    self._open = True
                return
        if self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name='sma_sim_physics',
                                            daemon=True)
            self._thread.start()

    def set_currents(self, currents: NDArray[np.float64]) -> None:
        """Apply ``currents`` [A] (n,) from the next physics step that starts from now on."""
        self._check_open()
        arr = np.array(currents, dtype=float).reshape(-1)
        if arr.size != self.channel_count:
            raise BackendError(
                f'sim backend: {arr.size} currents for {self.channel_count} channels')
        now = self._clock()
        arrives = now if self._link_ideal else self.link.command_time(now)
        if self.physics_mode == 'lazy':
            first = int(math.ceil((arrives - self._t0) / self.dt - 1e-9))
            with self._lock:
                self._pending.append((max(first, self._done), arr))
        elif arrives > now:
            with self._lock:
                self._commands.append((arrives, arr))
            return
        self._currents = arr        # one reference assignment: atomic for the physics thread

    def sample(self) -> Sample:
        """The measurement (ADC quantisation and noise included) at the latest physics step.

        ``lazy``: the physics is first advanced to now. ``thread``: the physics thread samples
        the ADCs after every step, as the board's converters run at the physics rate, so this
        returns without waiting for the physics.
        """
        self._check_open()
        if self.physics_mode == 'lazy':
            with self._lock:
                self._advance()
                latest = self._latest
                if latest is None:
                    latest = self._latest = self._measure()
        else:
            latest = self._latest
            if latest is None:
                with self._lock:
                    latest = self._measure()
        if self._link_ideal:
            return latest
        return self._through_link(latest)

    def _through_link(self, latest: Sample) -> Sample:
        """What the driver receives of the board's readings over the link."""
        if self._link_past:
            with self._lock:
                seen = self.link.sample(self._clock())
        else:
            seen = None if self.link.lose() else latest
        if seen is None:
            last = self._delivered if self._delivered is not None else latest
            return Sample(last.resistance, last.current, last.voltage, last.hardware_time,
                          lost=True)
        self._delivered = seen
        return seen

    def health(self) -> Health:
        """ERROR while the link is down; an open-circuit wire is an ERROR channel."""
        levels = tuple(HealthLevel.ERROR if w in self._broken else HealthLevel.OK
                       for w in self.wire_ids)
        msgs = tuple('open circuit' if w in self._broken else 'ok' for w in self.wire_ids)
        if self.link_down:
            return Health(HealthLevel.ERROR, 'simulated link down', levels, msgs)
        if not self._is_open():
            return Health(HealthLevel.WARN, 'closed', levels, msgs)
        level = HealthLevel.ERROR if self._broken else HealthLevel.OK
        message = f'open circuit on {sorted(self._broken)!r}' if self._broken else (
            f'physics at {1.0 / self.dt:.0f} Hz ({self.physics_mode}), '
            f't = {self.sim.time:.3f} s')
        return Health(level, message, levels, msgs)

    def close(self) -> None:
        """Zero every channel and stop the physics (idempotent)."""
        with self._lock:
            if self._open:
                self._advance()
            self._open = False
            self._pending.clear()
            self._commands.clear()
            self._currents = np.zeros(self.channel_count)
        thread, self._thread = self._thread, None
        if thread is not None:
            self._stop.set()
            thread.join(timeout=2.0)

    # extras ---------------------------------------------------------------------------------
    def truth(self) -> Any:
        """The simulator's ground truth now (:class:`sma_sim_hw.robot_sim.SimTruth`)."""
        with self._lock:
            if self._open:
                self._advance()
            return self.sim.truth()

    def applied_currents(self) -> NDArray[np.float64]:
        """The currents [A] last given to :meth:`set_currents`, in force now (a copy)."""
        return self._currents.copy()

    def break_wire(self, wire_id: str) -> None:
        """Make ``wire_id`` an open circuit from now on."""
        with self._lock:
            if self._open:
                self._advance()
            self.sim.break_wire(wire_id)
            self._latest = None
        self._broken.add(wire_id)

    # internals ------------------------------------------------------------------------------
    def _is_open(self) -> bool:
        return self._open if self.physics_mode == 'lazy' else self._thread is not None

    def _check_link(self) -> None:
        if self.link_down:
            raise BackendError('sim backend: simulated link down')

    def _check_open(self) -> None:
        self._check_link()
        if not self._is_open():
            raise BackendError('sim backend: not open')

    def _measure(self) -> Sample:
        m = self.sim.measure()
        return Sample(resistance=np.asarray(m.resistance, dtype=float),
                      current=np.asarray(m.current, dtype=float),
                      voltage=np.asarray(m.voltage, dtype=float),
                      hardware_time=float(self.sim.time))

    def _advance(self) -> None:
        """Lazy mode (lock held): compute every step that is due by now."""
        # a step is due once the clock has passed its end (to 1e-6 of a step: float rounding)
        due = int((self._clock() - self._t0) / self.dt + 1e-6)
        behind = due - self._done
        if behind <= 0:
            return
        if behind > self._lazy_max_steps:
            drop = behind - self._lazy_max_steps
            self.dropped_time += drop * self.dt
            self._t0 += drop * self.dt
            due -= drop
            pending = self._pending     # the queued steps move with the dropped time
            for k in range(len(pending)):
                first, arr = pending[k]
                pending[k] = (max(first - drop, self._done), arr)
        pending, sim, dt = self._pending, self.sim, self.dt
        current = self._applying
        past = self._link_past
        for k in range(self._done, due):
            while pending and pending[0][0] <= k:
                current = pending.popleft()[1]
            sim.step(current, dt)
            if past:
                self.link.record(self._t0 + (k + 1) * dt, self._measure())
        self._applying = current
        self.steps += due - self._done
        self._done = due
        self._latest = None

    def _run(self) -> None:
        dt = self.dt
        next_t = self._clock()
        while not self._stop.is_set():
            now = self._clock()
            if now - next_t > MAX_CATCH_UP:
                self.dropped_time += now - next_t
                next_t = now
            stepped = False
            while next_t <= now:
                with self._lock:
                    commands = self._commands
                    while commands and commands[0][0] <= next_t:
                        self._currents = commands.popleft()[1]
                    self.sim.step(self._currents, dt)
                    if self._link_past:
                        self.link.record(next_t + dt, self._measure())
                self.steps += 1
                next_t += dt
                stepped = True
            if stepped:
                with self._lock:
                    self._latest = self._measure()
            self._stop.wait(max(next_t - self._clock(), 0.0))
