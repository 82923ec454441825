"""Link faults of the board emulator: bytes lost, spoilt, doubled or late on purpose (pure).

``--fault`` specs of :mod:`sma_sim_hw.virtual_board` (``garbage``, ``drop``, ``duplicate``,
``corrupt`` at a rate per frame, ``delay`` in seconds, ``disconnect`` windows) parse into a
:class:`FaultConfig`; a :class:`FaultInjector` applies it to both directions of the link from
a seeded RNG, so that a seed gives the same faults every run. No clock is read here: times are
passed in, in seconds of emulator time.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field


@dataclass
class FaultConfig:
    """Link faults: rates are probabilities per frame (per received chunk host -> board)."""

    garbage: float = 0.0
    drop: float = 0.0
    duplicate: float = 0.0
    corrupt: float = 0.0
    delay: float = 0.0
    disconnects: list[tuple[float, float]] = field(default_factory=list)

    def disconnected(self, t: float) -> bool:
        """True while a disconnect window covers emulator time ``t`` [s]."""
        return any(at <= t < at + dur for at, dur in self.disconnects)


def parse_fault(text: str, config: FaultConfig) -> None:
    """Add one ``--fault`` spec to ``config``; raises ValueError naming the bad spec."""
    kind, _, rest = text.partition(':')
    try:
        if kind in ('garbage', 'drop', 'duplicate', 'corrupt'):
            rate = float(rest)
            if not 0.0 <= rate <= 1.0:
                raise ValueError
            setattr(config, kind, rate)
        elif kind == 'delay':
            delay = float(rest)
            if not 0.0 <= delay <= 10.0:
                raise ValueError
            config.delay = delay
        elif kind == 'disconnect':
            at, dur = (float(x) for x in rest.split(':'))
            if not (math.isfinite(at) and at >= 0.0 and math.isfinite(dur) and dur > 0.0):
                raise ValueError
            config.disconnects.append((at, dur))
        else:
            raise KeyError(kind)
    except KeyError:
        raise ValueError(f'unknown fault {kind!r} in {text!r} (garbage, drop, duplicate, '
                         'corrupt, delay, disconnect)') from None
    except ValueError:
        raise ValueError(f'bad fault spec {text!r}: expected garbage|drop|duplicate|corrupt:RATE '
                         '(0..1), delay:SECONDS (0..10) or disconnect:AT_S:FOR_S') from None


class FaultInjector:
    """Applies a :class:`FaultConfig` to both directions of the link, from a seeded RNG."""

    def __init__(self, config: FaultConfig, seed: int = 0):
        self.config = config
        self.rng = random.Random(seed)
        self.queue: list[tuple[float, bytes]] = []

    def _junk(self) -> bytes:
        return bytes(self.rng.randrange(256) for _ in range(self.rng.randint(1, 16)))

    def _flip(self, data: bytes) -> bytes:
        if len(data) < 3:
            return data
        buf = bytearray(data)
        buf[self.rng.randrange(1, len(buf) - 1)] ^= 1 << self.rng.randrange(8)
        return bytes(buf)

    def incoming(self, data: bytes) -> list[bytes]:
        """Chunks the board actually receives for ``data`` read from the host."""
        c = self.config
        if c.drop and self.rng.random() < c.drop:
            return []
        if c.corrupt and self.rng.random() < c.corrupt:
            data = self._flip(data)
        if c.garbage and self.rng.random() < c.garbage:
            cut = self.rng.randrange(len(data) + 1)
            data = data[:cut] + self._junk() + data[cut:]
        if c.duplicate and self.rng.random() < c.duplicate:
            return [data, data]
        return [data]

    def outgoing(self, frame: bytes, now: float) -> None:
        """Queue a frame from the board for the host, spoiled as configured."""
        c = self.config
        if c.drop and self.rng.random() < c.drop:
            return
        if c.corrupt and self.rng.random() < c.corrupt:
            frame = self._flip(frame)
        if c.garbage and self.rng.random() < c.garbage:
            frame = self._junk() + frame
        copies = 2 if c.duplicate and self.rng.random() < c.duplicate else 1
        for _ in range(copies):
            self.queue.append((now + c.delay, frame))

    def due(self, now: float) -> bytes:
        """Bytes whose release time has come, in order."""
        out = bytearray()
        while self.queue and self.queue[0][0] <= now:
            out += self.queue.pop(0)[1]
        return bytes(out)

    def next_release(self) -> float | None:
        """Release time [s] of the next queued frame, if any."""
        return self.queue[0][0] if self.queue else None
