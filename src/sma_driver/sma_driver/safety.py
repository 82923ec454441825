"""The driver's safety rules, as plain numpy objects (no ROS): the last word before hardware.

Every current that reaches a backend has passed through :class:`SafetySupervisor`, which
combines the rules below. Each rule is a small function or class with its own tests.

* **Command validation** (:func:`validate_command`): a command containing NaN/inf or a negative
  value, of the wrong length, or empty, is rejected whole with a reason; the last valid command
  stays in force (until the watchdog ends it).
* **Relay topology limit** (:func:`check_relay_topology`): at most ``max_channels_on`` channels
  may carry current at once (``atbr_tendril``: one source switched by relays, so 1). A command
  with more channels on is *rejected*, not trimmed: which channel to keep is a decision about
  the robot's shape that belongs to the controller's schedule, and trimming would silently apply
  a command nobody sent.
* **Hard clamp** (:func:`clamp`): each channel to min(description ``max_current``, the
  ``max_current`` parameter); the parameter may only lower the limit.
* **Command watchdog** (:class:`Watchdog`): no valid command for ``command_timeout`` -> commanded
  currents fall to zero (the sensing current stays); the next valid command recovers.
* **Overheat / energy guard** (:class:`ThermalGuard`): a lumped thermal estimate per wire from
  the measured I^2 R against convection, and an on-time budget per channel; a wire above
  ``max_wire_temperature`` (or whose budget is spent) is tripped to zero, latched until
  :meth:`SafetySupervisor.reset` -- which clears a trip only once the estimate has cooled
  :data:`RESET_MARGIN` below the limit (or halfway to ambient, if that is closer) and the
  budget has recovered to :data:`BUDGET_RESET_FRACTION` of ``max_on_time``. The estimate's
  ambient is never below :data:`AMBIENT_FLOOR` (a configured ambient that is too cold would
  make the estimate run cool).
* **E-stop latch** (:class:`EStopLatch`): zero current on every channel, sensing included, until
  reset.
* **Enable**: a disabled driver applies no commanded current (sensing current only).

Time is always passed in (seconds on the caller's clock); nothing here reads a clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sma_hardware_interface.errors import CommandRejected

from .config import WireThermal
from .errors import DriverConfigError

RESET_MARGIN = 30.0     # K below max_wire_temperature before a tripped wire may be reset
ON_MARGIN = 5.0e-3      # A above the sensing current that counts as "on" for the on-time rule
# K: the ambient the thermal estimate assumes is the hotter of the configured one and this (a
# room at 20 °C): a configured ambient below the real one would let the estimate run cool
AMBIENT_FLOOR = 293.15
# share of max_on_time the on-time budget must have drained back to before ~/reset clears a trip
BUDGET_RESET_FRACTION = 0.5
QUOTED_VALUES = 4       # values a rejection reason quotes at most (a command may be huge)


def quote_values(arr: NDArray[np.float64], limit: int = QUOTED_VALUES) -> str:
    """The first ``limit`` values of ``arr`` for a message, with the count of the rest."""
    head = ', '.join(repr(float(v)) for v in arr[:limit])
    rest = arr.size - limit
    return f'[{head}, ... {rest} more]' if rest > 0 else f'[{head}]'


def quote_channels(indices: NDArray[np.intp], limit: int = QUOTED_VALUES) -> str:
    """The first ``limit`` channel indices for a message, with the count of the rest."""
    head = ', '.join(str(int(k)) for k in indices[:limit])
    rest = indices.size - limit
    return f'[{head}, ... {rest} more]' if rest > 0 else f'[{head}]'


def validate_command(values: ArrayLike, n_channels: int) -> NDArray[np.float64]:
    """Check a current command [A] and return it as a new float array of shape (n_channels,).

    The length is checked first, in O(1) for any sized input (a message's ``data``), so a
    command of millions of values costs nothing but its rejection; a reason quotes at most
    :data:`QUOTED_VALUES` values.

    Raises
    ------
    CommandRejected
        If it is empty, has the wrong length, or holds a non-finite or negative value; the
        message quotes the offending value(s).
    """
    try:
        size = len(values)  # type: ignore[arg-type]
    except TypeError:
        size = None
    if size == 0:
        raise CommandRejected(f'current command is empty; expected {n_channels} values [A]')
    if size is not None and size != n_channels:
        raise CommandRejected(f'current command has {size} values, expected {n_channels}')
    try:
        arr = np.array(values, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise CommandRejected(
            f'current command is not numeric: {str(values)[:80]!r}') from exc
    if arr.size == 0:
        raise CommandRejected(f'current command is empty; expected {n_channels} values [A]')
    if arr.size != n_channels:
        raise CommandRejected(f'current command has {arr.size} values, expected {n_channels}')
    bad = ~np.isfinite(arr)
    if bad.any():
        raise CommandRejected(
            f'current command holds non-finite values at channels '
            f'{quote_channels(np.flatnonzero(bad))}: {quote_values(arr)}')
    neg = arr < 0.0
    if neg.any():
        raise CommandRejected(
            f'current command holds negative currents at channels '
            f'{quote_channels(np.flatnonzero(neg))}: {quote_values(arr)} (current sources are '
            f'unipolar)')
    return arr


def check_relay_topology(currents: NDArray[np.float64], max_channels_on: int,
                         names: Sequence[str] | None = None) -> None:
    """Refuse a command with more than ``max_channels_on`` channels above zero current.

    Raises
    ------
    CommandRejected
        Naming the channels that are on.
    """
    on = np.flatnonzero(np.asarray(currents) > 0.0)
    if on.size > max_channels_on:
        which = [names[i] for i in on] if names is not None else on.tolist()
        raise CommandRejected(
            f'{on.size} channels on {which!r}, but the hardware switches at most '
            f'{max_channels_on} at once (relay topology); command rejected, not trimmed')


def clamp(currents: NDArray[np.float64], limits: NDArray[np.float64]) -> NDArray[np.float64]:
    """Currents [A] clamped to [0, limits] per channel (a new array)."""
    return np.clip(np.asarray(currents, dtype=float), 0.0, limits)


class Watchdog:
    """Command watchdog: expires ``timeout`` seconds after the last :meth:`feed`.

    Before the first feed it is *idle* (there is nothing to keep in force); :meth:`expired`
    is true only after a feed was followed by ``timeout`` seconds without another. Each feed
    sets a deadline; a shorter timeout brings it forward, a longer one applies from the next
    feed on: raising the timeout never revives a command that has already expired (or would
    have, under the timeout it was fed with).
    """

    def __init__(self, timeout: float):
        self._last: float | None = None
        self._deadline = math.inf
        self.timeout = timeout

    @property
    def timeout(self) -> float:
        """Timeout [s]."""
        return self._timeout

    @timeout.setter
    def timeout(self, value: float) -> None:
        if not (math.isfinite(value) and value > 0.0):
            raise DriverConfigError(f'command_timeout must be finite and > 0, got {value!r}')
        self._timeout = float(value)
        if self._last is not None:
            self._deadline = min(self._deadline, self._last + self._timeout)

    def feed(self, now: float) -> None:
        """A valid command arrived at ``now`` [s]."""
        self._last = now
        self._deadline = now + self._timeout

    def clear(self) -> None:
        """Back to idle (no command yet)."""
        self._last = None
        self._deadline = math.inf

    @property
    def idle(self) -> bool:
        """True before the first feed (or after :meth:`clear`)."""
        return self._last is None

    def expired(self, now: float) -> bool:
        """True if fed once and not again before its deadline, up to ``now`` [s]."""
        return self._last is not None and now > self._deadline


class EStopLatch:
    """Emergency stop: once triggered, stays latched until :meth:`reset`."""

    def __init__(self) -> None:
        self.latched = False
        self.reason = ''

    def trigger(self, reason: str = 'e-stop') -> None:
        """Latch (idempotent; the first reason is kept)."""
        if not self.latched:
            self.reason = reason
        self.latched = True

    def reset(self) -> None:
        """Release the latch."""
        self.latched = False
        self.reason = ''


class ThermalGuard:
    """Overheat and on-time guard of every channel.

    The estimate integrates, per wire, C dT/dt = I^2 R - G (T - T_amb) exactly for piecewise
    constant power over each step (stable for any dt), with R the measured resistance (the
    nominal resistance where it is NaN) and T_amb the hotter of the configured ambient and
    :data:`AMBIENT_FLOOR`. Channels without geometry (NaN heat capacity) have no estimate (NaN
    temperature) and are guarded by the on-time budget only.

    The on-time budget is a leaky bucket per channel: it fills by one second per second of
    current above ``sensing_current`` + :data:`ON_MARGIN` (for a source of fixed current, as
    the tendril's relay-switched 1 A source, that is the energy in) and drains at
    ``max_on_time / on_time_recovery`` per second while the channel is off (the cooling out).
    It trips the channel when it holds more than ``max_on_time``: from a recovered channel
    that is ``max_on_time`` of continuous current, and no train of short gaps or resets can
    stretch it (a 15 ms gap drains ``15 ms * max_on_time / on_time_recovery``). The sustained
    duty it allows is ``r / (1 + r)`` with ``r = max_on_time / on_time_recovery``.

    Parameters
    ----------
    models : sequence of WireThermal
        Per-wire constants.
    ambient_temperature, max_temperature : float
        [K].
    max_on_time : float
        On-time budget [s] of a channel; 0 disables the rule.
    sensing_current : float
        [A].
    on_time_recovery : float
        Time [s] off in which a spent budget drains back to empty (default: 2 *
        ``max_on_time``).
    """

    def __init__(self, models: Sequence[WireThermal], ambient_temperature: float,
                 max_temperature: float, max_on_time: float = 0.0,
                 sensing_current: float = 0.0, on_time_recovery: float | None = None):
        self.capacity = np.array([m.heat_capacity for m in models], dtype=float)
        self.conductance = np.array([m.conductance for m in models], dtype=float)
        self.nominal_resistance = np.array([m.nominal_resistance for m in models], dtype=float)
        self.ambient = max(float(ambient_temperature), AMBIENT_FLOOR)
        self.max_temperature = float(max_temperature)
        self.max_on_time = float(max_on_time)
        self.on_time_recovery = (2.0 * self.max_on_time if on_time_recovery is None
                                 else float(on_time_recovery))
        self.sensing_current = float(sensing_current)
        self.modelled = np.isfinite(self.capacity)
        n = len(models)
        self.temperature = np.where(self.modelled, self.ambient, np.nan)
        self.on_time = np.zeros(n)       # the on-time budget in use [s]
        self.tripped = np.zeros(n, dtype=bool)
        self.trip_reason = [''] * n
        self._i, self._power, self._decay = np.zeros(n), np.zeros(n), np.zeros(n)
        self._on = np.zeros(n, dtype=bool)

    @property
    def drain_rate(self) -> float:
        """Rate [s/s] at which an off channel's on-time budget drains."""
        if self.max_on_time <= 0.0 or self.on_time_recovery <= 0.0:
            return math.inf
        return self.max_on_time / self.on_time_recovery

    def update(self, current: NDArray[np.float64], resistance: NDArray[np.float64],
               dt: float) -> list[int]:
        """Advance the estimate by ``dt`` [s] under ``current`` [A], ``resistance`` [Ω].

        Returns
        -------
        list of int
            Channels newly tripped by this step.
        """
        if not dt > 0.0:
            return []
        # in place on preallocated buffers: this runs on every driver tick (up to 2 kHz)
        i, power, decay, on = self._i, self._power, self._decay, self._on
        np.abs(np.asarray(current, dtype=float), out=i)
        np.copyto(i, 0.0, where=np.isnan(i))
        res = np.asarray(resistance, dtype=float)
        np.copyto(power, self.nominal_resistance)
        np.copyto(power, res, where=np.isfinite(res) & (res > 0.0))
        power *= i
        power *= i                                       # I^2 R [W]
        # unmodelled channels have NaN constants: their estimate stays NaN, quietly
        t_ss = power
        t_ss /= self.conductance
        t_ss += self.ambient                             # steady state [K]
        np.divide(self.conductance, self.capacity, out=decay)
        decay *= -dt
        np.exp(decay, out=decay)
        temp = self.temperature
        temp -= t_ss
        temp *= decay
        temp += t_ss
        np.greater(i, self.sensing_current + ON_MARGIN, out=on)
        budget = self.on_time
        budget += np.where(on, dt, -dt * self.drain_rate)
        np.maximum(budget, 0.0, out=budget)
        trip = temp > self.max_temperature               # False where NaN
        if self.max_on_time > 0.0:
            trip |= budget > self.max_on_time
        trip &= ~self.tripped
        if not trip.any():
            return []
        new: list[int] = []
        for k in np.flatnonzero(trip):
            self.tripped[k] = True
            if temp[k] > self.max_temperature:
                self.trip_reason[k] = (
                    f'overheat: estimated {temp[k]:.1f} K > limit '
                    f'{self.max_temperature:.1f} K')
            else:
                self.trip_reason[k] = (
                    f'on-time budget spent: {budget[k]:.1f} s > max_on_time '
                    f'{self.max_on_time:.1f} s (drains back in {self.on_time_recovery:g} s off)')
            new.append(int(k))
        return new

    @property
    def reset_temperature(self) -> float:
        """Estimate [K] below which a tripped wire may be reset: :data:`RESET_MARGIN` below
        the limit, or halfway between ambient and the limit if that is closer."""
        margin = min(RESET_MARGIN, 0.5 * (self.max_temperature - self.ambient))
        return self.max_temperature - margin

    @property
    def reset_budget(self) -> float:
        """On-time budget [s] a tripped channel must have drained to before it may be reset."""
        return BUDGET_RESET_FRACTION * self.max_on_time

    def reset(self) -> list[int]:
        """Clear the trips of channels that have recovered; return the channels still tripped.

        A tripped channel may be reset once its estimate (if modelled) is below
        :attr:`reset_temperature` and, with the on-time rule on, its budget has drained to
        :attr:`reset_budget`; the budget is not cleared by a reset.
        """
        cool = ~self.modelled | (self.temperature < self.reset_temperature)
        if self.max_on_time > 0.0:
            cool &= self.on_time <= self.reset_budget
        clear = self.tripped & cool
        self.tripped &= ~clear
        for k in np.flatnonzero(clear):
            self.trip_reason[k] = ''
        return np.flatnonzero(self.tripped).tolist()


def steady_safe_current(models: Sequence[WireThermal], ambient_temperature: float,
                        max_temperature: float, margin: float = RESET_MARGIN,
                        resistance_factor: float = 1.25) -> NDArray[np.float64]:
    """Per wire, the largest current [A] the overheat guard lets flow indefinitely: its
    steady estimate T_amb + I² R / G stays ``margin`` [K] below ``max_temperature``, with R the
    nominal resistance times ``resistance_factor`` (a hot or contracted wire reads more than
    the nominal) and T_amb the guard's ambient (never below :data:`AMBIENT_FLOOR`). NaN for a
    wire without a thermal model (a tendril zone: its on-time budget guards it instead)."""
    ambient = max(float(ambient_temperature), AMBIENT_FLOOR)
    rise = max(float(max_temperature) - margin - ambient, 0.0)
    out = np.full(len(models), np.nan)
    for k, m in enumerate(models):
        if math.isfinite(m.heat_capacity) and m.nominal_resistance > 0.0:
            out[k] = math.sqrt(rise * m.conductance / (resistance_factor * m.nominal_resistance))
    return out


@dataclass(frozen=True)
class SafetyState:
    """A snapshot of the supervisor for diagnostics."""

    estop: bool
    estop_reason: str
    enabled: bool
    watchdog_expired: bool
    watchdog_idle: bool
    rejected_count: int
    last_reject_reason: str
    tripped: tuple[bool, ...]
    trip_reasons: tuple[str, ...]


class SafetySupervisor:
    """All the rules together: validates commands and computes the currents to apply.

    Parameters
    ----------
    absolute_limits : (n,) array
        The description's per-wire ``max_current`` [A]; nothing can raise these.
    max_channels_on : int
        Relay topology limit.
    guard : ThermalGuard
        The overheat / on-time guard.
    command_timeout : float
        Watchdog timeout [s].
    max_current : float
        The lowering parameter [A] (``inf`` = no lowering).
    sensing_current : float
        Current [A] kept on idle channels to measure their resistance.
    names : sequence of str, optional
        Channel ids, for messages.
    """

    def __init__(self, absolute_limits: ArrayLike, max_channels_on: int, guard: ThermalGuard,
                 command_timeout: float, max_current: float = math.inf,
                 sensing_current: float = 0.0, names: Sequence[str] | None = None):
        self.absolute_limits = np.array(absolute_limits, dtype=float)
        self.n = self.absolute_limits.size
        self.max_channels_on = int(max_channels_on)
        self.guard = guard
        self.watchdog = Watchdog(command_timeout)
        self.estop = EStopLatch()
        self.names = tuple(names) if names is not None else tuple(str(i) for i in range(self.n))
        self.enabled = True
        self.rejected_count = 0
        self.last_reject_reason = ''
        self._command: NDArray[np.float64] | None = None
        self.set_max_current(max_current)
        self.set_sensing_current(sensing_current)

    # limits ---------------------------------------------------------------------------------
    def set_max_current(self, value: float) -> None:
        """Lower (or restore) the per-wire limit; never above the absolute limits.

        The sensing current in force is ``min(requested sensing current, smallest limit)``:
        a limit below the requested sensing current lowers the sensing current with it (so
        no channel ever carries more than its limit), and raising the limit again restores
        the requested value.

        Raises
        ------
        DriverConfigError
            If ``value`` is not > 0 or exceeds the largest absolute limit.
        """
        value = float(value)
        ceiling = float(self.absolute_limits.max())
        if math.isnan(value) or value <= 0.0 or (math.isfinite(value) and value > ceiling):
            raise DriverConfigError(
                f'max_current {value!r} A rejected: it must be > 0 and may only lower the '
                f'hard limit {ceiling!r} A of the robot description')
        self.max_current = value
        self.limits = np.minimum(self.absolute_limits, value)
        self._update_sensing()

    def set_sensing_current(self, value: float) -> None:
        """Set the sensing current [A]; it may not exceed any channel's limit.

        Raises
        ------
        DriverConfigError
            If negative, non-finite or above the smallest limit.
        """
        value = float(value)
        if not (math.isfinite(value) and 0.0 <= value <= float(self.limits.min())):
            raise DriverConfigError(
                f'sensing_current {value!r} A must be in [0, {float(self.limits.min())!r}] A '
                f'(the smallest wire limit)')
        self.requested_sensing_current = value
        self._update_sensing()

    def _update_sensing(self) -> None:
        """Sensing current in force [A]: the requested one, never above the smallest limit."""
        requested = getattr(self, 'requested_sensing_current', 0.0)
        self.sensing_current = min(requested, float(self.limits.min()))
        self.guard.sensing_current = self.sensing_current

    # commands -------------------------------------------------------------------------------
    def command(self, values: ArrayLike, now: float) -> NDArray[np.float64]:
        """Accept a command at ``now`` [s]; return the clamped currents now in force [A].

        Raises
        ------
        CommandRejected
            The command is refused whole (the previous one stays in force); counted.
        """
        try:
            arr = validate_command(values, self.n)
            check_relay_topology(arr, self.max_channels_on, self.names)
        except CommandRejected as exc:
            self.reject(str(exc))
        self._command = clamp(arr, self.limits)
        self.watchdog.feed(now)
        return self._command.copy()

    def reject(self, reason: str) -> None:
        """Count a refused command and raise :class:`CommandRejected` with ``reason``."""
        self.rejected_count += 1
        self.last_reject_reason = reason
        raise CommandRejected(reason)

    def clear_command(self) -> None:
        """Forget the command in force and idle the watchdog (on activate/deactivate)."""
        self._command = None
        self.watchdog.clear()

    def output(self, now: float, active: bool) -> NDArray[np.float64]:
        """The currents [A] to apply at ``now`` [s]; ``active`` = lifecycle state is active.

        Commanded current flows only when active, enabled, not e-stopped and the watchdog has
        not expired; tripped channels carry nothing; every other channel carries at least the
        sensing current when the relay topology allows all channels on at once.
        """
        if self.estop.latched:
            return np.zeros(self.n)
        if (active and self.enabled and self._command is not None
                and not self.watchdog.expired(now)):
            out = np.minimum(self._command, self.limits)     # the command is >= 0 (validated)
        else:
            out = np.zeros(self.n)
        if self.sensing_current > 0.0 and self.n <= self.max_channels_on:
            np.maximum(out, self.sensing_current, out=out)
        if self.guard.tripped.any():
            out[self.guard.tripped] = 0.0
        return out

    def observe(self, current: NDArray[np.float64], resistance: NDArray[np.float64],
                dt: float) -> list[int]:
        """Feed a measurement to the guard; return channels newly tripped."""
        return self.guard.update(current, resistance, dt)

    def reset(self) -> tuple[bool, str]:
        """Release the e-stop and the trips of cooled wires; (all clear?, message)."""
        self.estop.reset()
        still = self.guard.reset()
        if still:
            g = self.guard
            names = [self.names[k] for k in still]
            why = [f'estimate above {g.reset_temperature:.1f} K']
            if g.max_on_time > 0.0:
                why.append(f'or on-time budget above {g.reset_budget:g} s of {g.max_on_time:g} s')
            return False, (f'e-stop released; wires {names!r} not recovered yet '
                           f'({" ".join(why)})')
        return True, 'e-stop and trips reset'

    def state(self, now: float) -> SafetyState:
        """A snapshot for diagnostics."""
        return SafetyState(
            estop=self.estop.latched, estop_reason=self.estop.reason, enabled=self.enabled,
            watchdog_expired=self.watchdog.expired(now), watchdog_idle=self.watchdog.idle,
            rejected_count=self.rejected_count, last_reject_reason=self.last_reject_reason,
            tripped=tuple(bool(t) for t in self.guard.tripped),
            trip_reasons=tuple(self.guard.trip_reason))
