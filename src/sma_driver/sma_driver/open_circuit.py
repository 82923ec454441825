"""Open-circuit detection of the driver's channels, as plain numpy (no ROS).

A wire is open when the current commanded into it does not flow: a broken wire, a loose
connector (which may arc if current keeps being pushed into it). The driver cuts such a channel
to 0 A, latched until ``~/reset``, and reports it ERROR on ``/diagnostics``. A backend may hold a
channel at zero itself (an I2C current monitor that does not answer, a latched short: its
``Health.channel_cut``): then the missing current is explained, the backend owns the channel
and reports its cause, and it revives the channel on its own; the driver does not cut it.

Time is passed in (seconds on the caller's clock); nothing here reads a clock.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

OPEN_CIRCUIT_TIME = 0.1     # s a commanded current must be missing before it is reported
COMMANDED = 0.01            # A above which a channel's current is expected to flow
FLOWING_FRACTION = 0.2      # share of the commanded current a measurement must reach


class OpenCircuitDetector:
    """The open-circuit state of ``n`` channels.

    Attributes
    ----------
    cut : NDArray[bool], shape (n,)
        Channels cut to 0 A as open circuits, latched until :meth:`release` (updated in place).
    any_cut : bool
        Whether any channel is cut (a cheap test for the hot path).
    open_circuit : NDArray[bool], shape (n,)
        Channels reported open: commanded current missing for longer than
        :data:`OPEN_CIRCUIT_TIME` and not held at zero by the backend, or cut.
    backend_cut : NDArray[bool], shape (n,)
        Channels the backend holds at zero itself (its last ``Health.channel_cut``).
    """

    def __init__(self, n: int) -> None:
        self.missing_since = np.full(n, math.nan)   # s when each channel's current went missing
        self.open_circuit = np.zeros(n, dtype=bool)
        self.cut = np.zeros(n, dtype=bool)
        self.backend_cut = np.zeros(n, dtype=bool)
        self.any_cut = False
        self._any_missing = False

    def track(self, applied: NDArray[np.float64], measured: NDArray[np.float64], now: float,
              refresh_backend_cut: Callable[[], NDArray[np.bool_]],
              on_cut: Callable[[NDArray[np.bool_], NDArray[np.float64], float], None]) -> None:
        """Update the state from one sample and cut the channels found open.

        A channel is open when its ``applied`` current [A] (> :data:`COMMANDED`) has not
        flowed, i.e. ``measured`` [A] below :data:`FLOWING_FRACTION` of it or not measured at
        all (NaN), for longer than :data:`OPEN_CIRCUIT_TIME` [s]. Before cutting, the backend is
        asked whether it holds the channel at zero itself (``refresh_backend_cut``: the
        channels it has released since, see :meth:`take_backend_cut`); the timers of those it
        holds or has just revived restart, so that a revived channel gets the full time for its
        current to flow (its first sample may still read the zero it was held at).
        ``on_cut(opened, applied, now)`` is called with the channels newly cut, before
        :attr:`open_circuit` is updated.
        """
        missing = (applied > COMMANDED) & ~(np.abs(measured) >= FLOWING_FRACTION * applied)
        if not missing.any():
            if self._any_missing:
                self.missing_since.fill(math.nan)
                self.open_circuit = self.cut.copy()
                self._any_missing = False
            return
        self._any_missing = True
        since = self.missing_since
        np.copyto(since, now, where=missing & np.isnan(since))
        since[~missing] = math.nan
        overdue = missing & (now - since > OPEN_CIRCUIT_TIME)
        opened = overdue & ~self.cut
        if opened.any():
            revived = refresh_backend_cut()
            held = opened & (self.backend_cut | revived)
            if held.any():
                # re-checked every OPEN_CIRCUIT_TIME while the backend holds them
                opened &= ~held
                since[held] = now
        if opened.any():
            self.cut |= opened
            self.any_cut = True
            on_cut(opened, applied, now)
        self.open_circuit = ((missing & (now - since > OPEN_CIRCUIT_TIME) & ~self.backend_cut)
                             | self.cut)

    def take_backend_cut(self, channel_cut: Sequence[bool]) -> NDArray[np.bool_]:
        """Take the backend's ``Health.channel_cut`` mask (shorter: the rest not cut); return
        the channels it released since the last one (their open-circuit timers restart)."""
        n = self.cut.size
        revived = np.zeros(n, dtype=bool)
        cut = np.zeros(n, dtype=bool)
        if channel_cut:
            cut[:len(channel_cut)] = channel_cut[:n]
        np.greater(self.backend_cut, cut, out=revived)
        if revived.any():
            self.missing_since[revived] = math.nan
        self.backend_cut[:] = cut
        return revived

    def release(self) -> list[int]:
        """Re-enable every cut channel (``~/reset``); the indices of those that were cut."""
        if not self.any_cut:
            return []
        released = np.flatnonzero(self.cut).tolist()
        self.cut[:] = False
        self.any_cut = False
        self.open_circuit = np.zeros(self.cut.size, dtype=bool)
        self.missing_since.fill(math.nan)
        return released
