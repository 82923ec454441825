"""The transport between a controller and simulated hardware: delay, jitter and loss.

Real current sources answer late: a USB serial link adds 1-10 ms, an I2C bus 0.7-3.7 ms per
sample, the operating system's scheduling 1-20 ms more. :class:`LinkModel` gives the simulator
those properties, seeded, so that the graph can be tested as hardware runs it:

* ``command_latency`` [s]: a command given at time t reaches the wires at t + latency;
* ``measurement_latency`` [s]: a sample read at time t shows the wires as they were at
  t - latency;
* ``jitter`` [s]: each of those delays is longer by a uniform draw from [0, jitter]; order is
  kept (a command never overtakes an earlier one, a sample is never older than the one before),
  as on a serial link or a bus;
* ``sample_loss`` [0..1]: the probability that a sample is lost on the way.

Pure: no clock is read here, times are passed in (seconds on the caller's clock).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

T = TypeVar('T')
MAX_LATENCY = 1.0       # s, largest command or measurement latency plus jitter


@dataclass(frozen=True)
class LinkConfig:
    """Delays [s] and loss probability of the link (all zero: an ideal link)."""

    command_latency: float = 0.0
    measurement_latency: float = 0.0
    jitter: float = 0.0
    sample_loss: float = 0.0

    def __post_init__(self) -> None:
        for name in ('command_latency', 'measurement_latency', 'jitter'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)
                    and 0.0 <= value <= MAX_LATENCY):
                raise ValueError(f'{name} must be in [0, {MAX_LATENCY:g}] s, got {value!r}')
        if self.command_latency + self.jitter > MAX_LATENCY or \
                self.measurement_latency + self.jitter > MAX_LATENCY:
            raise ValueError(f'a latency plus the jitter must not exceed {MAX_LATENCY:g} s')
        loss = self.sample_loss
        if not (isinstance(loss, (int, float)) and 0.0 <= loss < 1.0):
            raise ValueError(f'sample_loss must be in [0, 1), got {loss!r}')

    @property
    def ideal(self) -> bool:
        """True when the link neither delays nor loses anything."""
        return (self.command_latency == self.measurement_latency == self.jitter
                == self.sample_loss == 0.0)

    @property
    def delays_measurements(self) -> bool:
        """True when samples show the past (measurement latency or jitter)."""
        return self.measurement_latency > 0.0 or self.jitter > 0.0


class LinkModel(Generic[T]):
    """Delays commands, delays and drops samples, per :class:`LinkConfig`, seeded.

    Commands: :meth:`command_time` gives the time a command sent now arrives. Samples: the
    caller :meth:`record` s what the hardware measured at each of its steps, and
    :meth:`sample` returns what a read at ``now`` sees (``None`` when lost, or before the first
    record old enough).
    """

    def __init__(self, config: LinkConfig, seed: int = 0, history: float = MAX_LATENCY):
        self.config = config
        self._rng = np.random.default_rng(seed)
        self._last_command = -math.inf
        self._last_sample = -math.inf
        self._history: deque[tuple[float, T]] = deque()
        self._keep = float(history) + 0.1
        self.lost = 0

    def _jitter(self) -> float:
        j = self.config.jitter
        return float(self._rng.uniform(0.0, j)) if j > 0.0 else 0.0

    def command_time(self, now: float) -> float:
        """When a command sent at ``now`` [s] reaches the wires [s] (never before an earlier
        command's time)."""
        t = now + self.config.command_latency + self._jitter()
        t = max(t, self._last_command)
        self._last_command = t
        return t

    def record(self, t: float, value: T) -> None:
        """The hardware measured ``value`` at time ``t`` [s] (nondecreasing)."""
        history = self._history
        history.append((t, value))
        while history and history[0][0] < t - self._keep:
            history.popleft()

    def sample(self, now: float) -> T | None:
        """What a read at ``now`` [s] receives: the newest record made at or before
        ``now - latency - jitter`` (never older than the last one returned); ``None`` when the
        sample is lost or nothing is old enough yet."""
        cfg = self.config
        if self.lose():
            return None
        when = max(now - cfg.measurement_latency - self._jitter(), self._last_sample)
        found: tuple[float, T] | None = None
        for entry in reversed(self._history):
            if entry[0] <= when:
                found = entry
                break
        if found is None:
            return None
        self._last_sample = found[0]
        return found[1]

    def lose(self) -> bool:
        """Draw whether one message is lost (probability ``sample_loss``); counted."""
        if self.config.sample_loss > 0.0 and self._rng.random() < self.config.sample_loss:
            self.lost += 1
            return True
        return False
