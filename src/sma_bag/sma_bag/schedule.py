"""Playback timing: map bag time to wall time and wait for a deadline precisely.

Pure Python. Waiting sleeps until ``busy_slice`` before the deadline and then busy-waits on
``time.perf_counter`` (``time.sleep`` alone overshoots by 50-100 µs or more on a loaded
machine). The clock and sleep functions are parameters, so tests can drive a fake clock.
"""

from __future__ import annotations

import time
from typing import Callable


class PlaybackSchedule:
    """Bag time [ns] <-> wall time [s] for playback at ``rate`` times real time.

    Parameters
    ----------
    rate : float
        Playback speed, > 0 (2.0 plays twice as fast).
    clock : callable
        Monotonic wall clock [s]; ``time.perf_counter`` by default.
    sleep : callable
        Sleep function [s]; ``time.sleep`` by default.
    busy_slice : float
        The final part of each wait that is busy-waited [s].
    """

    def __init__(self, rate: float = 1.0, *, clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep, busy_slice: float = 0.002) -> None:
        if not rate > 0.0 or rate == float('inf'):
            raise ValueError(f'playback rate must be a finite number > 0, got {rate!r}')
        if busy_slice < 0.0:
            raise ValueError(f'busy_slice must be >= 0 [s], got {busy_slice!r}')
        self.rate = float(rate)
        self.clock = clock
        self.sleep = sleep
        self.busy_slice = busy_slice
        self._wall0 = 0.0
        self._bag0 = 0

    def start(self, bag_time: int, wall_time: float | None = None) -> None:
        """Anchor: ``bag_time`` [ns] plays at ``wall_time`` [s] (now by default)."""
        self._bag0 = int(bag_time)
        self._wall0 = self.clock() if wall_time is None else wall_time

    def wall_time(self, bag_time: int) -> float:
        """When [s, on ``clock``] the message stamped ``bag_time`` [ns] is due."""
        return self._wall0 + (bag_time - self._bag0) * 1e-9 / self.rate

    def bag_time(self, wall_time: float | None = None) -> int:
        """The bag time [ns] being played at ``wall_time`` (now by default)."""
        wall = self.clock() if wall_time is None else wall_time
        return self._bag0 + int(round((wall - self._wall0) * self.rate * 1e9))

    def wait_until(self, deadline: float, should_stop: Callable[[], bool] | None = None
                   ) -> float:
        """Wait until ``clock() >= deadline``; return the lateness ``clock() - deadline`` [s].

        Returns early (negative lateness) when ``should_stop()`` becomes true; it is polled
        at least every 50 ms.
        """
        while True:
            remaining = deadline - self.clock()
            if remaining <= self.busy_slice:
                break
            if should_stop is not None and should_stop():
                return self.clock() - deadline
            self.sleep(min(remaining - self.busy_slice, 0.05))
        while True:
            now = self.clock()
            if now >= deadline:
                return now - deadline
