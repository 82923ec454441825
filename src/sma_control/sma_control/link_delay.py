"""The delay of the link between the controller's commands and the currents that flow.

A command reaches the wires late -- the middleware, a USB serial or I2C link, the driver's
own sample clock -- and a bursty link loses or merges commands on the way. The driver
measures each wire's current, so the delay shows: the measured currents match the commands
of some samples ago. :class:`LinkDelay` keeps the last :data:`LAG_SAMPLES` commands of the
wires it watches and finds the lag [samples] whose commands match the measured currents
best (least mean square over :data:`LAG_FILTER` seconds).

The lag is found per group of wires -- per antagonistic pair with a thermal law, although one
link carries every wire: a section held steady adds only the current measurement's noise to
every lag's mismatch, and over six wires of which two move that noise slowed the recognition
of a jittered link's changing delay (in the graph, 10° steps at 30 ms with 20 ms of jitter:
one estimate for the robot settled 2 of 6 within 1.5 s and held one 2.1° over; one per pair
settled all 6 within 1.54 s). The groups share the arrays, so that one set of numpy calls
serves them all. The thermal pair law's observer (:meth:`sma_control.pair_law.
ThermalPairLaw.measure`) uses its pair's lag to advance the measured heat by what was
commanded since (a Smith predictor).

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
    """The lags [samples] of ``groups`` groups of ``wires`` wires each: their commands behind
    their measured currents.

    Call :meth:`command` with the currents [A] commanded for the next sample, and
    :meth:`measure` with each sample's measured currents, which flowed over the last dt; both
    take every wire, group after group (``groups * wires`` values).
    """

    def __init__(self, groups: int, wires: int = 2):
        if groups < 1 or wires < 1:
            raise ValueError(f'a link delay needs at least one group of at least one wire, '
                             f'got {groups} of {wires}')
        self.groups, self.wires = groups, wires
        m = groups * wires
        self._cmd = np.zeros((LAG_SAMPLES, m))      # the commands [A], newest first
        self._cost = np.zeros((LAG_SAMPLES, groups))  # mean squared mismatch per lag [A²]
        # scratch arrays: the measured currents [A], their mismatch per lag [A] (then squared)
        # and its sum per group [A²] -- a few wires, so numpy's per-call cost is all, and none
        # allocates
        self._probe = np.zeros(m)
        self._diff = np.zeros((LAG_SAMPLES, m))
        self._miss = np.zeros((LAG_SAMPLES, groups))
        self.reset()

    def reset(self) -> None:
        """Forget the commands and the lags."""
        self._cmd[:] = 0.0
        self._cost[:] = 0.0
        self._count = 0                         # commands in the history
        #: samples: the link delay recognised, per group
        self.lags = [0] * self.groups

    def command(self, currents: Sequence[float]) -> None:
        """The currents [A] commanded for the next sample."""
        cmd = self._cmd
        cmd[1:] = cmd[:-1]
        cmd[0] = currents
        n = self._count
        if n < LAG_SAMPLES:
            # a lag just within the history has no mismatch of its own yet: it starts at the
            # worst one, so that it is chosen only once its commands match better
            self._cost[n] = self._cost[:n].max(axis=0, initial=0.0)
            self._count = n + 1

    def measure(self, currents: Sequence[float], dt: float) -> list[int]:
        """The currents [A] measured at this sample (NaN: not measured; such a wire is left
        out, a group with none measured keeps its mismatch), after ``dt`` [s]; returns the lag
        [samples] of every group: the one whose commands match best, changed only for a
        clearly better one (equal mismatches, as of steady commands, keep it)."""
        n = self._count
        lags = self.lags
        if not dt > 0.0 or n == 0:
            return lags
        ok = [math.isfinite(c) for c in currents]
        if not any(ok):
            return lags
        probe = self._probe
        for j, c in enumerate(currents):
            probe[j] = c
        if n == LAG_SAMPLES:
            cmd, diff, miss, cost = self._cmd, self._diff, self._miss, self._cost
        else:
            cmd, diff, miss, cost = self._cmd[:n], self._diff[:n], self._miss[:n], self._cost[:n]
        np.subtract(cmd, probe, out=diff)
        np.multiply(diff, diff, out=diff)
        w = self.wires
        kept = None
        if not all(ok):
            diff[:, [j for j, f in enumerate(ok) if not f]] = 0.0
            unmeasured = [g for g in range(self.groups) if not any(ok[g * w:(g + 1) * w])]
            kept = [(g, cost[:, g].copy()) for g in unmeasured]
        if w == 2:
            np.add(diff[:, 0::2], diff[:, 1::2], out=miss)
        else:
            np.sum(diff.reshape(n, self.groups, w), axis=2, out=miss)
        np.subtract(miss, cost, out=miss)
        miss *= -math.expm1(-dt / LAG_FILTER)
        cost += miss
        if kept:
            for g, column in kept:
                cost[:, g] = column
        best = cost.argmin(axis=0).tolist()
        for g, b in enumerate(best):
            if cost[b, g] < LAG_SWITCH * cost[min(lags[g], n - 1), g]:
                lags[g] = b
        return lags
