"""What the driver does to its hardware, tick by tick, as plain numpy (no ROS).

One :class:`DriverLoop` holds the backend of a driver node behind its
:class:`~sma_driver.safety.SafetySupervisor`. A tick (:meth:`DriverLoop.step`) takes one sample,
updates the supervisor's thermal estimate and on-time budget from it, writes the supervisor's
output to the backend when it changed (:meth:`DriverLoop.apply`; channels cut as open circuits
stay at 0 A) and runs the open-circuit check (:mod:`sma_driver.open_circuit`).

A :class:`~sma_hardware_interface.BackendError` from any backend call never escapes: the loop
latches it as its fault, commands zero where it can, closes the backend, and reopens it at the
next tick after ``reconnect_delay`` [s], the delay doubling after every failed attempt up to
``reconnect_max_delay`` [s] (both read from the node's current configuration).

Publishing is the node's. The node also passes in the clock (seconds on the steady clock, the
time base of every guard), its rclpy logger (``error``/``warning``/``info``, throttled where a
line may repeat every tick) and ``on_change``, called when a hardware fault starts or ends (the
node publishes its diagnostics then).
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Sequence

import numpy as np
from sma_hardware_interface import BackendError, CommandRejected, Health, reset_faults

from . import diagnostics
from .config import DriverConfig
from .open_circuit import OpenCircuitDetector
from .safety import SafetySupervisor

MAX_TICK_STEP = 0.1     # s: the longest time step one sample gives the thermal estimate


class DriverLoop:
    """The hardware side of one driver node (see the module docstring).

    Attributes
    ----------
    backend : Backend or None
        The configured backend (None before configure and after :meth:`release`).
    active : bool
        Whether commanded current flows (the node's lifecycle state is active).
    fault : str
        The latched hardware fault ('' when none).
    health : Health or None
        The backend's last health report.
    applied : NDArray, shape (n,)
        The currents [A] last written to the backend (-1: the next write is forced).
    last_current, last_resistance : NDArray, shape (n,)
        The last sample's measured current [A] and resistance [Ω] (NaN before the first).
    last_tick : float or None
        Time [s] of the last sample taken or the last tick under a fault.
    circuits : OpenCircuitDetector
        The open-circuit state of the channels.
    """

    def __init__(self, supervisor: SafetySupervisor, wire_ids: Sequence[str],
                 config: Callable[[], DriverConfig], logger: Any, on_change: Callable[[], None],
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.supervisor = supervisor
        self.wire_ids = list(wire_ids)
        self.n = len(self.wire_ids)
        self._config = config
        self._logger = logger
        self._on_change = on_change
        self._clock = clock
        self.backend: Any = None
        self.active = False
        self.fault = ''
        self.health: Health | None = None
        self.applied = np.zeros(self.n)
        self.last_current = np.full(self.n, math.nan)
        self.last_resistance = np.full(self.n, math.nan)
        self.last_tick: float | None = None
        self.circuits = OpenCircuitDetector(self.n)
        self.reconnect_attempts = 0
        self._reconnect_delay = config().reconnect_delay
        self._next_reconnect = 0.0
        self._guard_current = np.zeros(self.n)

    # the backend ------------------------------------------------------------------------
    def open(self, backend: Any) -> None:
        """Take the new ``backend``, open it (a failure is latched as the fault) and force the
        first write of the supervisor's output."""
        self.backend = backend
        self.fault = ''
        self._reconnect_delay = self._config().reconnect_delay
        self.applied = np.full(self.n, -1.0)   # force the first write
        try:
            backend.open()
            self.health = backend.health()
        except BackendError as exc:
            self.fail(exc, self._clock())      # zero applied: nothing flows until reconnected
        self.apply(self._clock())

    def release(self) -> None:
        """Zero every channel and close the backend (idempotent); failures are ignored, a
        failure to close is logged."""
        backend, self.backend = self.backend, None
        if backend is not None:
            try:
                backend.set_currents(np.zeros(self.n))
            except (BackendError, CommandRejected):
                pass
            try:
                backend.close()
            except BackendError as exc:
                self._logger.warning(f'closing the backend failed: {exc}')
        self.applied = np.zeros(self.n)

    def apply(self, now: float) -> None:
        """Write the supervisor's output at ``now`` [s] to the backend if it changed."""
        if self.backend is None or self.fault:
            return
        out = self.supervisor.output(now, self.active)
        if self.circuits.any_cut:
            out[self.circuits.cut] = 0.0
        if (out != self.applied).any():
            try:
                self.backend.set_currents(out)
            except BackendError as exc:
                self.fail(exc, now)
                return
            self.applied = out

    def fail(self, exc: Exception, now: float) -> None:
        """Latch the hardware fault ``exc`` at ``now`` [s]: zero and close the backend where
        it can, schedule the reconnect; the first one is logged and reported (``on_change``)."""
        first = not self.fault
        self.fault = str(exc) or type(exc).__name__
        try:
            self.backend.set_currents(np.zeros(self.n))
        except BackendError:
            pass
        try:
            self.backend.close()
        except BackendError:
            pass
        self.applied = np.zeros(self.n)
        self._next_reconnect = now + self._reconnect_delay
        if first:
            self._logger.error(f'hardware fault: {self.fault}; reconnecting')
            self._on_change()

    def _reconnect(self, now: float) -> None:
        self.reconnect_attempts += 1
        try:
            self.backend.open()
            self.health = self.backend.health()
        except BackendError as exc:
            self.fault = str(exc) or type(exc).__name__
            self._reconnect_delay = min(2.0 * self._reconnect_delay,
                                        self._config().reconnect_max_delay)
            self._next_reconnect = now + self._reconnect_delay
            return
        self._logger.info(
            f'hardware back after {self.reconnect_attempts} attempt(s): {self.fault}')
        self.fault = ''
        self._reconnect_delay = self._config().reconnect_delay
        self.reconnect_attempts = 0
        self.applied = np.full(self.n, -1.0)
        self.apply(now)
        self._on_change()

    # the tick ---------------------------------------------------------------------------
    def step(self, now: float) -> Any:
        """One tick at ``now`` [s] (see the module docstring): the sample taken, to publish,
        or None when there is none (a fault latched, a failed or a lost sample)."""
        if self.fault:
            if now >= self._next_reconnect:
                self._reconnect(now)
            if self.fault:
                self.last_tick = now
                return None
        try:
            sample = self.backend.sample()
        except BackendError as exc:
            self.fail(exc, now)
            return None
        if sample.lost:
            # nothing arrived: nothing to publish; the next sample's step covers the gap
            self.apply(now)
            return None
        dt = 0.0 if self.last_tick is None else min(max(now - self.last_tick, 0.0),
                                                    MAX_TICK_STEP)
        self.last_tick = now
        current, resistance = sample.current, sample.resistance
        guard_current = self._guard_current
        np.copyto(guard_current, self.applied)
        np.copyto(guard_current, current, where=np.isfinite(current))
        if self.supervisor.observe(guard_current, resistance, dt):
            for k in np.flatnonzero(self.supervisor.guard.tripped):
                self._logger.error(
                    f'{self.wire_ids[k]} tripped: {self.supervisor.guard.trip_reason[k]}',
                    throttle_duration_sec=1.0)
        self.apply(now)
        self.track_open_circuit(current, now)
        self.last_current = current
        self.last_resistance = resistance
        return sample

    def track_open_circuit(self, measured: np.ndarray, now: float) -> None:
        """Open-circuit check of one sample's ``measured`` currents [A]
        (:meth:`OpenCircuitDetector.track`)."""
        self.circuits.track(self.applied, measured, now, self.refresh_backend_cut,
                            self._cut_open_circuits)

    def _cut_open_circuits(self, opened: np.ndarray, applied: np.ndarray, now: float) -> None:
        """No current into an open circuit (a loose connector may arc): the channels are cut
        to zero, latched until ~/reset; the wires stay ERROR on /diagnostics."""
        for k in np.flatnonzero(opened):
            self._logger.error(
                f'{self.wire_ids[k]}: commanded {applied[k]:.3f} A does not flow (open '
                f'circuit); channel cut to 0 A until ~/reset')
        self.apply(now)

    def refresh_backend_cut(self) -> np.ndarray:
        """Fetch the backend's health now and take its ``channel_cut`` mask; return the
        channels it released since the last refresh (their open-circuit timers restart)."""
        try:
            self.health = self.backend.health()
        except BackendError as exc:
            self.fail(exc, self._clock())
            return np.zeros(self.n, dtype=bool)
        return self.circuits.take_backend_cut(self.health.channel_cut)

    def reset(self) -> tuple[bool, str]:
        """``~/reset``: the supervisor's latches, the backend's latched faults and the channels
        cut as open circuits; whether every latch cleared, and what was done."""
        ok, message = self.supervisor.reset()
        if self.backend is not None:
            released = reset_faults(self.backend)
            if released:
                message += f'; backend faults released {released!r}'
        cut = self.circuits.release()
        if cut:
            names = [self.wire_ids[k] for k in cut]
            message += f'; open-circuit channels {names!r} re-enabled'
        return ok, message

    # the state, as the diagnostics report it ---------------------------------------------
    def state_label(self) -> str:
        """The lifecycle state: 'active', 'inactive' (configured) or 'unconfigured'."""
        if self.active:
            return 'active'
        return 'inactive' if self.backend is not None else 'unconfigured'

    def levels(self, now: float) -> tuple:
        """A cheap signature of everything that decides a diagnostic level at ``now`` [s]."""
        s = self.supervisor
        return (bool(self.fault), s.estop.latched, s.enabled,
                self.active and s.watchdog.expired(now),
                s.guard.tripped.tobytes(), self.circuits.open_circuit.tobytes(),
                self.circuits.backend_cut.tobytes())

    def assess(self, now: float, backend_name: str) -> diagnostics.Assessment:
        """The diagnostic levels and messages of the driver and its wires at ``now`` [s]
        (:func:`sma_driver.diagnostics.assess`); ``backend_name`` as configured."""
        s = self.supervisor
        return diagnostics.assess(
            lifecycle_state=self.state_label(), backend_name=backend_name, fault=self.fault,
            safety=s.state(now), health=self.health, wire_ids=self.wire_ids,
            current=self.last_current, resistance=self.last_resistance,
            applied=self.applied, limits=s.limits, temperature=s.guard.temperature,
            max_temperature=s.guard.max_temperature,
            open_circuit=tuple(self.circuits.open_circuit), active=self.active,
            reconnect_attempts=self.reconnect_attempts)
