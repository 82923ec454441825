"""Setpoint lead: a moving target extrapolated ahead, against the wires' thermal lag.

An SMA wire answers its command a few tenths of a second late (it must heat or cool first), so a
streamed trajectory -- a swim pattern, a tip circle -- is tracked with a phase lag of up to
~100° at 0.5 Hz. :class:`SetpointLead` keeps the rate of a target between its successive
setpoints and offers ``lead`` seconds of it to add to the target. The rate is taken between
setpoints, not between control steps: setpoints come at their own rate (the scenarios stream
at 50 Hz), the control steps at theirs, and a per-step difference would be a train of spikes.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ['SetpointLead']


class SetpointLead:
    """Rate of a (vector) target between its setpoints, and the lead it gives.

    Parameters
    ----------
    lead : float
        [s] how far ahead the target is extrapolated; 0 turns the lead off.
    filter_time : float
        Time constant [s] of a first-order low-pass on the rate (0: the last interval's rate).
    max_rate : float
        A setpoint that moves any component faster than this [units/s] is a step, not a
        trajectory: the rate is cleared.
    expiry : float
        The lead lapses when no setpoint came within this many of the last intervals (the
        target stopped being streamed and holds).
    """

    def __init__(self, lead: float, filter_time: float = 0.0, max_rate: float = math.inf,
                 expiry: float = 2.0) -> None:
        self.lead = lead
        self.filter_time = filter_time
        self.max_rate = max_rate
        self.expiry = expiry
        self.reset()

    def reset(self) -> None:
        """Forget the target: no lead until two setpoints have come again."""
        self._values: NDArray | None = None
        self._stamp = math.nan
        self._interval = math.nan
        self._rates: list[float] | None = None      # per component [units/s]

    def update(self, values: Sequence[float] | NDArray, stamp: float) -> None:
        """A new setpoint ``values`` at time ``stamp`` [s].

        A setpoint with the same or an earlier stamp than the last one (two in one control
        sample) replaces its values and keeps the rate and the time.
        """
        v = np.array(values, dtype=float)
        prev = self._values
        if self.lead <= 0.0 or prev is None or prev.shape != v.shape \
                or not (math.isfinite(stamp) and math.isfinite(self._stamp)):
            self._values, self._stamp, self._interval = v, stamp, math.nan
            self._rates = [0.0] * v.size
            return
        interval = stamp - self._stamp
        if not interval > 0.0:
            self._values = v
            return
        raw = (v - prev) / interval
        rates = np.array(self._rates)
        if np.any(np.abs(raw) > self.max_rate):
            rates = np.zeros_like(v)
        else:
            rates = rates + interval / (self.filter_time + interval) * (raw - rates)
        self._values, self._stamp, self._interval = v, stamp, interval
        self._rates = rates.tolist()

    def rates(self, now: float) -> list[float] | None:
        """The target's rate [units/s] at time ``now`` [s]; None when there is no lead (off,
        fewer than two setpoints, or lapsed)."""
        if self.lead <= 0.0 or self._rates is None or not math.isfinite(self._interval) \
                or not now - self._stamp <= self.expiry * self._interval:
            return None
        return self._rates

    def offset(self, now: float) -> list[float] | None:
        """``lead`` × the rate at ``now`` [units]; None when there is no lead."""
        rates = self.rates(now)
        return None if rates is None else [self.lead * r for r in rates]
