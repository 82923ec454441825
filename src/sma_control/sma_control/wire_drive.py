"""One wire's actuator side: its PIDs, its pre-heater and its current range.

Every law of :mod:`sma_control.loop` ends in :meth:`WireDrive.drive`: a PID output [A above
the onset current] becomes the wire's current through the pre-heater
(:mod:`sma_control.preheat`), between the pre-heat floor and the wire's limit. A wire carries up
to three PIDs, each reverse acting (heating shortens the wire):

- ``strain``: on the self-sensed strain [A per unit strain] (three-wire sections) or on the
  resistance scaled by dε/dR (raw resistance setpoints without ``resistance_pid``);
- ``resistance``: raw resistance setpoints [A/Ω] (``control.resistance_pid``);
- ``pair_resistance``: the pulling wire of an antagonistic pair on its resistance target
  [A/Ω] (``control.pair_resistance_pid``).
"""

from __future__ import annotations

import math
from dataclasses import replace

from .pid import Pid, PidConfig
from .preheat import PreheatConfig, WirePreheater
from .types import WireMode

__all__ = ['WireDrive']


class WireDrive:
    """The PIDs, pre-heater and current range of one wire.

    Parameters
    ----------
    max_current : float
        The wire's limit [A] (description).
    config : LoopConfig
        Read for ``pid``, ``resistance_pid``, ``pair_resistance_pid``, ``onset_current``,
        ``contraction_current`` and ``preheat``.
    """

    def __init__(self, max_current: float, config: object):
        self.onset = float(config.onset_current)
        self.contraction = float(config.contraction_current)
        self.max_current = float(max_current)
        self.pre = WirePreheater(config.preheat, self.max_current)
        self.strain = self._pid(config.pid)
        self.resistance = (self._pid(config.resistance_pid)
                           if config.resistance_pid is not None else None)
        self.pair_resistance = (self._pid(config.pair_resistance_pid)
                                if config.pair_resistance_pid is not None else None)

    @property
    def floor(self) -> float:
        """The pre-heat floor current [A] in force."""
        return self.pre.config.floor

    def _output_max(self) -> float:
        """Output limit [A above the onset] of a PID (``contraction_current``)."""
        cap = self.contraction
        top = self.max_current if math.isnan(cap) else min(cap, self.max_current)
        return max(top - self.onset, 1e-9)

    def _pid(self, config: PidConfig) -> Pid:
        return Pid(replace(config, output_min=min(self.floor - self.onset, 0.0),
                           output_max=self._output_max(), reverse_acting=True))

    def pids(self) -> list[Pid]:
        """Every PID of the wire."""
        return [p for p in (self.strain, self.resistance, self.pair_resistance)
                if p is not None]

    def reset(self) -> None:
        for pid in self.pids():
            pid.reset()
        self.pre.reset()

    def drive(self, u: float, active: bool, dt: float) -> tuple[float, WireMode]:
        """Current [A] and mode for PID output ``u`` [A above the onset] via pre-heating."""
        target = min(max(self.onset + u, self.pre.config.floor), self.max_current)
        return self.pre.update(active, target, dt)

    def idle(self, dt: float) -> tuple[float, WireMode]:
        """A wire in use that does not pull: the pre-heat floor."""
        return self.pre.update(False, 0.0, dt)

    def hold(self) -> tuple[float, WireMode]:
        """Safe hold without a usable reading: the floor current, PIDs restarted from it."""
        self.strain.set_output(self.floor - self.onset)
        if self.resistance is not None:
            self.resistance.set_output(self.floor - self.onset)
        self.pre.reset()
        return min(self.floor, self.max_current), WireMode.HOLD

    def resume(self, current: float) -> None:
        """A new kind of plan: the PIDs continue from the present current (bumpless)."""
        self.strain.set_output(current - self.onset)
        if self.resistance is not None:
            # from the onset current at least (dead-zone compensation)
            self.resistance.set_output(max(current - self.onset, 0.0))

    def add_resistance_pid(self, config: PidConfig) -> None:
        """Give the wire a raw-resistance PID (run-time gains on a robot without one)."""
        self.resistance = self._pid(config)

    def set_max_current(self, limit: float) -> None:
        """A new current range [A]; every PID's output limit follows."""
        self.max_current = float(limit)
        self.pre.max_current = self.max_current
        top = self._output_max()
        for pid in self.pids():
            pid.config = replace(pid.config, output_max=max(top, pid.config.output_min + 1e-9))

    def set_preheat(self, preheat: PreheatConfig) -> None:
        self.pre.config = preheat
