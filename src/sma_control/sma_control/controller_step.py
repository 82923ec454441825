"""The control step of the controller node, one per decimated ``wire_states`` sample (no ROS).

In order: decimation to ``control_rate``, or to ``idle_rate`` while no setpoint is held
(:class:`~sma_control.supervision.Decimator`), the stored setpoints handed to the loop, the
failed-wire check, the control law
(:meth:`sma_control.loop.ControlLoop.update`, or for a feed-forward robot the catch-up over
an input gap with the relay held), the ``~/autotune`` step in place of the loop's currents
while a run is in progress, 0 A on failed wires; the output's flags logged
(:meth:`ControlStep.log_flags`). Publishing is the node's.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from .autotune import Autotuner
from .controller_parameters import ControllerSettings
from .errors import ControlError
from .setpoints import SetpointStore
from .supervision import Decimator, WireSupervisor
from .types import LoopOutput


def _relay_held(measured: np.ndarray, commanded: np.ndarray) -> bool:
    """Whether every zone ``commanded`` on [A] still carries current ``measured`` [A]."""
    on = commanded > 0.0
    return bool(on.any() and np.all(measured[on] > 0.5 * commanded[on]))


class ControlStep:
    """The control steps of one node.

    ``log(key, level, text)`` logs throttled per ``key`` (``level`` 'error' or 'warning').
    """

    def __init__(self, loop: Any, setpoints: SetpointStore, wires: WireSupervisor,
                 autotuner: Autotuner, log: Callable[[str, str, str], None]):
        self._loop = loop
        self._setpoints = setpoints
        self._wires = wires
        self._autotuner = autotuner
        self._log = log
        self._decimator = Decimator()
        self.last_stamp: float | None = None        # s, stamp of the last control step
        self.idling = False                         # stepping at the idle rate

    def _period(self, settings: ControllerSettings) -> float:
        """The control period [s]: at ``idle_rate`` while the loop has no setpoint, none is
        pending and no ``~/autotune`` run is in progress, else at ``control_rate``."""
        idling = (settings.idle_rate > 0.0 and not self._setpoints.pending
                  and self._autotuner.run is None and self._loop.idle)
        if self.idling and not idling:
            self._decimator.restart()              # a setpoint is acted on at this sample
        self.idling = idling
        rate = min(settings.idle_rate, settings.control_rate) if idling \
            else settings.control_rate
        return 1.0 / rate

    def run(self, stamp: float, r: np.ndarray, i: np.ndarray, settings: ControllerSettings,
            commanded: np.ndarray, driving: bool = True
            ) -> tuple[np.ndarray, LoopOutput | None, float | None] | None:
        """One sample stamped ``stamp`` [s] with resistances ``r`` [Ω] and currents ``i``
        [A], ``commanded`` [A] the currents last published: ``(currents [A] to publish, the
        loop's output or None if the step failed, the stamp of the step before or None)``,
        or None when the sample is decimated away. While the driver is not ``driving`` (it
        says so: e-stop, disabled, not active) a wire without a reading is not failed."""
        last = self.last_stamp
        if not self._decimator.due(stamp, self._period(settings), last):
            return None
        dt = 0.0 if last is None else stamp - last      # negative on a clock reset
        self.last_stamp = stamp
        loop = self._loop
        if self._setpoints.pending:
            self._setpoints.apply_pending()
        if not driving:
            self._wires.pause()
        elif not loop.feed_forward and self._autotuner.run is None:
            self._wires.check(stamp, r, commanded, settings.stale_timeout)
        try:
            if loop.feed_forward and last is not None and stamp >= last \
                    and dt > settings.stale_timeout and _relay_held(i, commanded):
                out = self._catch_up(r, i, last, dt, settings.stale_timeout)
            else:
                out = loop.update(r, i, dt, stamp)
        except (ValueError, ControlError) as exc:
            self._log('step', 'error', f'control step failed: {exc}; commanding zero')
            out = None
        currents = np.zeros(len(r)) if out is None else out.currents
        tuned = self._autotuner.step(stamp, r, settings)
        currents = currents if tuned is None else tuned
        failed = self._wires.failed
        if failed:
            currents = currents.copy()
            currents[list(failed)] = 0.0
        return currents, out, last

    def log_flags(self, out: LoopOutput, last: float | None) -> None:
        """Log the flags of a step's output ``out`` (throttled per flag); ``last`` is the
        stamp of the step before (None: the first step, which has no period: expected)."""
        for flag in out.state.flags:
            if last is None and flag.startswith('dt'):
                continue
            self._log(f'flag {flag[:24]}', 'warning', flag)

    def _catch_up(self, r: np.ndarray, i: np.ndarray, last: float, gap: float,
                  stale_timeout: float) -> LoopOutput:
        """Feed-forward: advance the activation schedule over an input gap of ``gap`` [s].

        A gap longer than ``stale_timeout`` [s] (the node was not scheduled, or samples were
        lost) makes the loop count at most ``stale_timeout`` of it; when the sample after the
        gap shows the relay still carrying current, the zone was heated for the whole gap, so
        the schedule is advanced over it in steps shorter than ``stale_timeout``.
        """
        steps = int(math.ceil(gap / (0.5 * stale_timeout)))
        h = gap / steps
        out = None
        for k in range(1, steps + 1):
            out = self._loop.update(r, i, h, last + k * h)
        self._log('catch up', 'warning',
                  f'input gap of {gap:.3f} s with the relay on: schedule advanced over it '
                  f'(zone heated for the whole gap)')
        return out
