"""Supervision of the controller node's input, wires, output and consumer (no ROS).

* :class:`InputWatch`: the ``wire_states`` input. A sample with a physically impossible value
  (:func:`sma_control.measurement.check_sample`) is dropped whole before anything of it
  enters a state, counted and reported WARN; no valid sample for ``stale_timeout`` (steady
  clock) makes the input stale: the node commands zero once, then nothing until fresh samples
  arrive (the driver's command watchdog owns the safe state), and reports ERROR.
* :class:`Decimator`: which samples are control steps at ``control_rate``.
* :class:`WireSupervisor`: a driven wire whose resistance stays unmeasurable (NaN/inf) for
  longer than ``stale_timeout`` while current is commanded on it has failed (broken wire,
  open connector); it recovers when its resistance reads again for ``stale_timeout``.
* :class:`OutputGuard`: a non-finite current about to be published is replaced by 0 A,
  counted and reported ERROR.
* :class:`KinematicsWatch`: whether the kinematics node answers ``wire_strain`` on
  ``sections``.
* :class:`CallbackErrors`: exceptions caught in callbacks (no callback exception ends the
  spin).

Times are in seconds: arrival times on the steady clock, stamps on the samples' clock.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import numpy as np

from .measurement import check_sample, describe_faults


def _no_log(key: str, level: str, text: str) -> None:
    pass


class InputWatch:
    """Counts and state of the ``wire_states`` input (steady-clock times [s]) of the wires
    ``wire_ids`` (description order) of robot ``robot_id``.

    :meth:`take` logs an unusable message or a dropped sample with ``log(key, level, text)``
    (throttled, :class:`LogThrottle`) and calls ``on_drop()`` after a dropped one.
    """

    def __init__(self, wire_ids: list[str], robot_id: str,
                 log: Callable[[str, str, str], None] = _no_log,
                 on_drop: Callable[[], None] | None = None) -> None:
        self._wire_ids = list(wire_ids)
        self._robot_id = robot_id
        self._log = log
        self._on_drop = on_drop
        self._names: list[str] | None = None        # last name list
        self._order: np.ndarray | None = None       # message index of each description wire
        self.samples = 0                        # valid samples
        self.bad_samples = 0                    # unusable messages (layout)
        self.bad_sample_reason = ''
        self.dropped = 0                        # implausible samples dropped
        self.last_dropped = ''
        self.last_drop_time = -math.inf
        self.last_arrival: float | None = None  # of the last valid sample
        self.stale = False
        self.stale_events = 0

    def take(self, names: list[str], position: Sequence[float], effort: Sequence[float],
             limits: Any, arrival: float) -> tuple[np.ndarray, np.ndarray, bool] | None:
        """A ``wire_states`` message arrived at ``arrival``: its resistances [Ω] and currents
        [A] in description order and whether it ends a stale input; None for an unusable
        message (:meth:`bad`) or a sample with a value impossible within ``limits``
        (:func:`sma_control.measurement.check_sample`; :meth:`drop`)."""
        try:
            r, i = self.read(names, position, effort)
        except ValueError as exc:
            self.bad(str(exc))
            self._log('bad sample', 'error', f'wire_states ignored: {exc}')
            return None
        faults = check_sample(r, i, limits)
        if faults:
            # before anything of the sample (stamp, values) enters a state: the next valid
            # sample continues as after a lost one
            self.drop(describe_faults(faults), arrival)
            self._log('dropped sample', 'warning', f'wire_states sample dropped '
                      f'({self.dropped} so far): implausible {self.last_dropped}')
            if self._on_drop is not None:
                self._on_drop()
            return None
        return r, i, self.accept(arrival)

    def read(self, names: list[str], position: Sequence[float], effort: Sequence[float]
             ) -> tuple[np.ndarray, np.ndarray]:
        """Resistances [Ω] and currents [A] of a message, in description order.

        Raises
        ------
        ValueError
            If a wire is missing or a name lacks its position or effort.
        """
        order = self._wire_order(names)
        r = np.asarray(position, dtype=float)
        i = np.asarray(effort, dtype=float)
        if r.size != len(names) or i.size != len(names):
            raise ValueError(f'wire_states needs position and effort per name, got '
                             f'{r.size} and {i.size} for {len(names)} names')
        return r[order], i[order]

    def _wire_order(self, names: list[str]) -> np.ndarray:
        if names == self._names and self._order is not None:
            return self._order
        if names == self._wire_ids:
            order = np.arange(len(names))
        else:
            index = {name: k for k, name in enumerate(names)}
            missing = [w for w in self._wire_ids if w not in index]
            if missing:
                raise ValueError(f'wire_states lacks wires {missing!r} of robot '
                                 f'{self._robot_id!r}; got names {names!r}')
            order = np.array([index[w] for w in self._wire_ids])
        self._names, self._order = list(names), order
        return order

    def bad(self, reason: str) -> None:
        """An unusable message (no sample can be read from it)."""
        self.bad_samples += 1
        self.bad_sample_reason = reason

    def drop(self, faults: str, arrival: float) -> None:
        """A sample with physically impossible values ``faults`` arrived at ``arrival``."""
        self.dropped += 1
        self.last_dropped = faults
        self.last_drop_time = arrival

    def accept(self, arrival: float) -> bool:
        """A valid sample arrived at ``arrival``; whether it ends a stale input."""
        self.samples += 1
        self.last_arrival = arrival
        resumed = self.stale
        self.stale = False
        return resumed

    def expire(self, now: float, timeout: float) -> float | None:
        """The gap [s] since the last valid sample if it exceeds ``timeout`` now and the
        input was not stale yet (it is from here on), else None."""
        if self.stale or self.last_arrival is None:
            return None
        gap = now - self.last_arrival
        if gap <= timeout:
            return None
        self.stale = True
        self.stale_events += 1
        return gap

    def stale_message(self, gap: float, timeout: float) -> str:
        """The log line of an input gone stale after ``gap`` [s] > ``timeout`` [s]."""
        dropped = (f' ({self.dropped} implausible samples dropped so far, last: '
                   f'{self.last_dropped})' if self.dropped_since_arrival else '')
        return (f'wire_states stale: no valid sample for {gap:.3f} s > stale_timeout '
                f'{timeout:g} s{dropped}; commanded zero once, then silent until fresh '
                f'samples arrive')

    @property
    def fresh(self) -> bool:
        """Whether valid samples arrive (one has, and the input is not stale)."""
        return not self.stale and self.last_arrival is not None

    @property
    def dropped_since_arrival(self) -> bool:
        """Whether a sample was dropped after the last valid one."""
        return self.last_arrival is not None and self.last_drop_time >= self.last_arrival

    @property
    def unusable(self) -> bool:
        """Whether every message so far was unusable."""
        return self.bad_samples > 0 and self.samples == 0


class Decimator:
    """Which samples are control steps at a control period.

    Steps are due on a grid of the period; a sample counts for the step due when it comes no
    earlier than half an input period before it. At a driver rate equal to the control rate
    every sample is a step even with timer jitter up to half a period; at a driver rate m
    times the control rate every m-th sample is one. A gap of more than a period restarts the
    grid at the sample.
    """

    def __init__(self) -> None:
        self._next_due = -math.inf
        self._input_period = math.nan           # s, mean spacing of incoming samples
        self._last_input_stamp: float | None = None

    def restart(self) -> None:
        """Make the next sample a step (a shorter period starts, as when a setpoint ends
        the idle rate)."""
        self._next_due = -math.inf

    def due(self, stamp: float, period: float, last_step: float | None) -> bool:
        """Whether the sample stamped ``stamp`` [s] is a step at ``period`` [s];
        ``last_step`` is the stamp of the last step (None before the first)."""
        prev = self._last_input_stamp
        self._last_input_stamp = stamp
        if prev is not None and 0.0 < stamp - prev < 1.0:
            gap = stamp - prev
            self._input_period = gap if math.isnan(self._input_period) else \
                self._input_period + 0.1 * (gap - self._input_period)
        if last_step is None or stamp < last_step:   # first sample, or a clock reset
            self._next_due = stamp + period
            return True
        spacing = period if math.isnan(self._input_period) else self._input_period
        if stamp < self._next_due - 0.5 * min(spacing, period):
            return False
        self._next_due += period
        if self._next_due <= stamp:                  # behind by a period or more
            self._next_due = stamp + period
        return True


class WireSupervisor:
    """Failed wires: resistance lost while driven.

    ``on_fail(j)`` is called once wire ``j`` has failed (its reason in :attr:`failed`),
    ``on_recover(j)`` once it reads again; both within :meth:`check`, wire by wire.
    """

    def __init__(self, sections: list[str], on_fail: Callable[[int], None],
                 on_recover: Callable[[int], None]):
        n = len(sections)
        self._sections = sections
        self._on_fail = on_fail
        self._on_recover = on_recover
        self._unmeasured_since = np.full(n, np.nan)    # s, stamp of the first NaN
        self._readable_since = np.full(n, np.nan)      # s, failed wire reading again
        self.failed: dict[int, str] = {}               # wire index -> reason
        self.failures = 0

    def check(self, stamp: float, r: np.ndarray, currents: np.ndarray, timeout: float
              ) -> None:
        """Fail a driven wire whose resistance ``r`` [Ω] stays unmeasurable for ``timeout``
        [s]; recover a failed one whose resistance reads again for as long. ``currents`` [A]
        are the last commanded."""
        unreadable = ~(np.isfinite(r) & (r > 0.0))
        driven = currents > 0.0
        for j in range(len(self._sections)):
            if j in self.failed:
                if unreadable[j]:
                    self._readable_since[j] = np.nan
                    continue
                if math.isnan(self._readable_since[j]):
                    self._readable_since[j] = stamp
                if stamp - self._readable_since[j] >= timeout:
                    self.failed.pop(j, None)
                    self._readable_since[j] = np.nan
                    self._on_recover(j)
                continue
            if not unreadable[j] or not (driven[j] or np.isfinite(self._unmeasured_since[j])):
                self._unmeasured_since[j] = np.nan
                continue
            if math.isnan(self._unmeasured_since[j]):
                self._unmeasured_since[j] = stamp
            elif stamp - self._unmeasured_since[j] > timeout:
                self._fail(j, stamp - self._unmeasured_since[j], currents[j])

    def _fail(self, j: int, lost: float, current: float) -> None:
        self.failures += 1
        self.failed[j] = (f'failed: resistance not measurable for {lost:.2f} s while '
                          f'{current:.3g} A commanded (broken wire or open connector?); '
                          f'commanding 0 A, section {self._sections[j]!r} setpoint dropped')
        self._unmeasured_since[j] = np.nan
        self._readable_since[j] = np.nan
        self._on_fail(j)

    def pause(self) -> None:
        """The driver drives no current (it says why): no reading is missed, the timers of
        wires not yet failed restart."""
        self._unmeasured_since[:] = np.nan

    def reset(self) -> list[int]:
        """Forget every failure (``~/clear``); the wires that had failed."""
        recovered = list(self.failed)
        self.failed.clear()
        self._unmeasured_since[:] = np.nan
        self._readable_since[:] = np.nan
        return recovered


class OutputGuard:
    """The last line of defence on ``current_command``.

    A non-finite value (a defect of the control law; the driver would reject the whole
    command) is replaced by 0 A for that wire and counted.
    """

    def __init__(self, wire_ids: list[str]):
        self._wire_ids = wire_ids
        self.nonfinite_outputs = 0
        self.last_nonfinite = ''                # the wires of the last replacement
        self.last_nonfinite_time = -math.inf

    def check(self, currents: np.ndarray, now: float) -> tuple[np.ndarray, bool]:
        """``currents`` [A] with non-finite values replaced by 0 A, and whether any was."""
        bad = ~np.isfinite(currents)
        if not bad.any():
            return currents, False
        self.nonfinite_outputs += 1
        self.last_nonfinite = ', '.join(self._wire_ids[j] for j in np.flatnonzero(bad))
        self.last_nonfinite_time = now
        return np.where(bad, 0.0, currents), True

    @property
    def message(self) -> str:
        """The log line of the last replacement."""
        return (f'non-finite current for {self.last_nonfinite} replaced by 0 A '
                f'({self.nonfinite_outputs} so far)')


class KinematicsWatch:
    """Arrival times [s, steady] of ``sections`` and of the last ``wire_strain`` published."""

    def __init__(self) -> None:
        self.sections_seen: float | None = None
        self.last_strain_pub = -math.inf
        self.lost = False                       # reported lost (the edge is logged)

    def answered(self, now: float) -> bool:
        """``sections`` arrived at ``now``; whether that ends a loss."""
        self.sections_seen = now
        returned, self.lost = self.lost, False
        return returned

    def report(self, lost: bool) -> bool:
        """The diagnostics report the kinematics ``lost`` (or not); whether that starts a
        loss (the edge to log)."""
        starts = lost and not self.lost
        self.lost = lost
        return starts


class CallbackErrors:
    """Exceptions caught in the node's callbacks (steady-clock time [s] of the last).

    ``log(key, level, text)`` logs throttled (:class:`LogThrottle`); ``now()`` is steady
    time [s].
    """

    def __init__(self, log: Callable[[str, str, str], None], now: Callable[[], float]) -> None:
        self._log = log
        self._now = now
        self.count = 0
        self.last = ''                          # '<callback>: <exception>'
        self.last_time = -math.inf

    def note(self, what: str, exc: BaseException) -> None:
        """Count ``exc`` raised in callback ``what`` and log it (throttled, one line)."""
        self.count += 1
        text = ' '.join(f'{type(exc).__name__}: {exc}'.split())
        self.last = f'{what}: {text}'
        self.last_time = self._now()
        try:
            self._log(f'internal {what}', 'error',
                      f'{what} callback failed ({self.count} so far): {text}')
        except Exception:                 # noqa: BLE001 -- logging itself must not end it
            pass

    def guard(self, what: str, callback: Callable[..., Any],
              on_error: Callable[..., Any] | None = None) -> Callable[..., Any]:
        """``callback`` wrapped so that no exception escapes into the executor: one is
        counted and logged (:meth:`note`), and ``on_error`` (called with the callback's
        arguments) then gives the return value and the safe reaction."""
        def call(*args: Any) -> Any:
            try:
                return callback(*args)
            except Exception as exc:      # noqa: BLE001 -- a callback must not end the spin
                self.note(what, exc)
                return on_error(*args) if on_error is not None else None
        return call


class LogThrottle:
    """Log a line of a kind at most once per ``period`` [s]: ``throttle(key, level, text)``
    with ``level`` 'error', 'warning' or 'info'.

    One call site per severity: rclpy remembers the severity of each logging call site and
    raises ValueError when one site logs at another level.

    Parameters
    ----------
    logger : rclpy logger (or anything with ``error``, ``warning`` and ``info``)
    now : callable
        Steady time [s].
    period : float
        [s] between two lines of one key.
    """

    def __init__(self, logger: Any, now: Callable[[], float], period: float):
        self.logger = logger
        self.now = now
        self.period = period
        self._times: dict[str, float] = {}

    def reset(self) -> None:
        """Forget when each key last logged: its next line is logged."""
        self._times.clear()

    def __call__(self, key: str, level: str, text: str) -> None:
        now = self.now()
        if now - self._times.get(key, -math.inf) < self.period:
            return
        self._times[key] = now
        if level == 'error':
            self.logger.error(text)
        elif level == 'warning':
            self.logger.warning(text)
        else:
            self.logger.info(text)
