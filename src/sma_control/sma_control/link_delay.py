"""The delay of the link between the controller's commands and the currents that flow.

A command reaches the wires late -- the middleware, a USB serial or I2C link, the driver's
own sample clock -- and a bursty link loses or merges commands on the way. The driver
measures each wire's current, so the delay shows: the measured currents match the commands
of some samples ago. :class:`LinkDelay` keeps the last :data:`LAG_SAMPLES` commands of the
wires it watches and finds the lag [samples] whose commands match the measured currents
best (least mean square over :data:`LAG_FILTER` seconds). One link carries every wire of a
robot, so one estimate serves all of them: a section holding steady says nothing about the
delay, another that moves does.

The thermal pair law's observer (:meth:`sma_control.pair_law.ThermalPairLaw.measure`) uses
the lag to advance the measured heat by what was commanded since (a Smith predictor).

Pure numpy, no ROS.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

LAG_SAMPLES = 40      # longest link delay recognised [samples] (0.2 s at 200 Hz)
LAG_FILTER = 0.5      # s, mean of the command/measurement mismatch that picks the lag
LAG_SWITCH = 0.8      # another lag is taken once its mismatch is below this share of the present's

__all__ = ['LAG_FILTER', 'LAG_SAMPLES', 'LAG_SWITCH', 'LinkDelay']


class LinkDelay:
    """The lag [samples] of the commands of ``n_wires`` wires behind their measured currents.

    Call :meth:`command` with the currents [A] commanded for the next sample, and
    :meth:`measure` with each sample's measured currents, which flowed over the last dt.
    """

    def __init__(self, n_wires: int):
        if n_wires < 1:
            raise ValueError(f'a link delay needs at least one wire, got {n_wires}')
        self._cmd = np.zeros((LAG_SAMPLES, n_wires))    # the commands [A], newest first
        self._cost = np.zeros(LAG_SAMPLES)      # mean squared current mismatch per lag [A²]
        # scratch arrays: the measured currents [A], their mismatch per lag [A] (then squared)
        # and its sum [A²] -- a few wires, so numpy's per-call cost is all, and none allocates
        self._probe = np.zeros(n_wires)
        self._diff = np.zeros((LAG_SAMPLES, n_wires))
        self._ones = np.ones(n_wires)
        self._miss = np.zeros(LAG_SAMPLES)
        self.reset()

    def reset(self) -> None:
        """Forget the commands and the lag."""
        self._cmd[:] = 0.0
        self._cost[:] = 0.0
        self._count = 0         # commands in the history
        self.lag = 0            # samples: the link delay recognised

    def command(self, currents: Sequence[float]) -> None:
        """The currents [A] commanded for the next sample, one per wire."""
        cmd = self._cmd
        cmd[1:] = cmd[:-1]
        cmd[0] = currents
        if self._count < LAG_SAMPLES:
            # a lag just within the history has no mismatch of its own yet: it starts at the
            # worst one, so that it is chosen only once its commands match better
            self._cost[self._count] = self._cost[:self._count].max(initial=0.0)
            self._count += 1

    def measure(self, currents: Sequence[float], dt: float) -> int:
        """The currents [A] measured at this sample (NaN: not measured; such a wire is left
        out), after ``dt`` [s]; returns the lag [samples] recognised: the one whose commands
        match best, changed only for a clearly better one (equal mismatches, as of steady
        commands, keep it)."""
        n = self._count
        if not dt > 0.0 or n == 0:
            return self.lag
        ok = [math.isfinite(c) for c in currents]
        if not any(ok):
            return self.lag
        probe, diff, miss = self._probe, self._diff[:n], self._miss[:n]
        probe[:] = currents
        np.subtract(self._cmd[:n], probe, out=diff)
        np.multiply(diff, diff, out=diff)
        if not all(ok):
            diff[:, [j for j, f in enumerate(ok) if not f]] = 0.0
        np.dot(diff, self._ones, out=miss)
        cost = self._cost[:n]
        np.subtract(miss, cost, out=miss)
        miss *= -math.expm1(-dt / LAG_FILTER)
        cost += miss
        best = int(cost.argmin())
        if cost[best] < LAG_SWITCH * cost[min(self.lag, n - 1)]:
            self.lag = best
        return self.lag
