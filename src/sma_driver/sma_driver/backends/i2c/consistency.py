"""Readings of one conversion, across DAC steps: the I2C backend's sample consistency.

The monitors load every result register at once at the end of a conversion, and sample shunt
and bus voltage at different times within it. A sample therefore reads the current on both
sides of the bus voltage and retries when a conversion completed in between
(:meth:`StepConsistency._read_conversion`). At a DAC step the monitor is halted (power-down
mode) before the DAC write and its conversion restarted after it, so no conversion straddles
the step and the readings stay usable; only after a step that comes before the last
restarted conversion has completed is the resistance discarded until the conversion-ready
flag shows the new one. See ``I2C.md``.

:class:`StepConsistency` is a mixin of :class:`~.backend.I2cBackend`: it works on the
backend's channel state (``_dac_codes``, ``_settling``, ``_step_time``, ``_restarting``,
``_restart_time``) and bus access (``_read_reg``, ``_write_reg``, ``_guard``).
"""

from __future__ import annotations

from typing import Any

from .ina import (CONVERSION_READY, MODE_BITS, REG_BUS, REG_CONFIG, REG_CURRENT, REG_MASK_ENABLE,
                  REG_POWER, RESTART_CYCLES, SETTLE_CYCLES, STEP_TOLERANCE)

__all__ = ['StepConsistency']


class StepConsistency:
    """DAC-step handling and one-conversion reads of the I2C backend (module docstring)."""

    monitor: str
    setup: Any
    wiring: Any

    def _is_step(self, k: int, code: int) -> bool:
        """Whether a conversion straddling channel k's change to ``code`` could be off by more
        than STEP_TOLERANCE: shunt and bus weigh an instant by at most ``straddle_share``
        apart, so the error is at most share x |step| / the smaller current."""
        old = int(self._dac_codes[k])
        return abs(code - old) * self.setup.straddle_share > STEP_TOLERANCE * min(code, old)

    def _halt_for_step(self, k: int, code: int) -> bool:
        """Before a DAC write: halt channel k's monitor (power-down mode) if ``code`` is a step;
        True when halted.

        Halted, the monitor keeps the result registers of its last completed conversion,
        which ended before the step, and the conversion restarted after the write
        (:meth:`_restart_conversion`) begins after it, so no conversion straddles the step.
        The registers are clean then unless the channel was already discarding readings after
        an earlier step, or the conversion restarted at its last step has not completed (its
        ready flag is read now): then they may hold a straddling conversion, or one from
        before that restart, and readings are discarded until the restarted conversion is
        seen.
        """
        if not self._is_step(k, code) or self._isolated[k]:
            return False
        address = self.wiring[k][0]
        try:
            clean = not self._settling[k]
            if clean and self._restarting[k] and not self._restart_done(k):
                flags = (self._read_reg(address, REG_MASK_ENABLE) if self.monitor == 'ina226'
                         else self._read_reg(address, REG_BUS))
                clean = bool(flags & CONVERSION_READY[self.monitor])
            self._write_reg(address, REG_CONFIG, self.setup.config & ~MODE_BITS)
        except OSError as exc:
            self._guard(exc, f'monitor 0x{address:02x}')
            return False
        self._settling[k] = 0 if clean else 1
        return True

    def _restart_done(self, k: int) -> bool:
        """Whether channel k's restarted conversion has completed by the clock (RESTART_CYCLES
        after the restart)."""
        return (self._hardware_time() - self._restart_time[k]
                >= RESTART_CYCLES * self.setup.cycle)

    def _restart_conversion(self, k: int) -> None:
        """After the DAC write: restart channel k's conversions (the configuration write starts
        a new cycle and clears the ready flag, so the next flag seen is the restarted
        conversion's)."""
        address = self.wiring[k][0]
        self._restarting[k] = True
        self._restart_time[k] = self._step_time[k] = self._hardware_time()
        try:
            self._write_reg(address, REG_CONFIG, self.setup.config)
        except OSError as exc:
            self._guard(exc, f'monitor 0x{address:02x}')

    def _dac_sent(self, k: int, code: int, restarted: bool = False) -> None:
        """Channel k's DAC now holds ``code``: after a step (:meth:`_is_step`) that was not
        ``restarted`` around, its next conversion may straddle it.

        Then the monitor's conversion-ready flag is cleared, after the write, and the
        resistance is discarded until the flag has been seen set twice: the first conversion
        to complete after the clear may still have started before the step, the second
        cannot. Two cycles after the clear (SETTLE_CYCLES, with margin) the readings are clean
        whatever the flag showed.
        """
        step = self._is_step(k, code)
        self._dac_codes[k] = code
        if not step or restarted:
            return
        self._settling[k] = 2
        address = self.wiring[k][0]
        self._step_time[k] = self._hardware_time()
        try:
            if self.monitor == 'ina226':
                self._read_reg(address, REG_MASK_ENABLE)              # clears CVRF
            else:
                # the datasheet clears CNVR by a power read; some parts are reported to clear
                # it by a bus-voltage read: do both
                self._read_reg(address, REG_POWER)
                self._read_reg(address, REG_BUS)
        except OSError as exc:
            self._guard(exc, f'monitor 0x{address:02x}')

    def _read_conversion(self, k: int) -> tuple[int, int, bool]:
        """(bus register, current register, resistance usable) of channel k (raises OSError).

        Current, bus voltage, current: equal currents mean the bus voltage belongs to a
        conversion with that current (a conversion completing between two reads changes
        the current unless it is the same); otherwise bus and current are read once more
        and must be followed by the same current again. While the channel settles after a
        DAC step, or its conversion restarted at a step has not been seen completed, the
        conversion-ready flag is read too (INA226: mask/enable, before the values; INA219:
        CNVR in the bus register, cleared by a power read after it when set).
        """
        address = self.wiring[k][0]
        ready = False
        if self._restarting[k] and self._restart_done(k):
            self._restarting[k] = False
        watch = self._settling[k] or self._restarting[k]
        if watch and self.monitor == 'ina226':
            ready = bool(self._read_reg(address, REG_MASK_ENABLE) & CONVERSION_READY['ina226'])
        if (self._settling[k] and self._hardware_time() - self._step_time[k]
                >= SETTLE_CYCLES * self.setup.cycle):
            self._settling[k] = 0
        first = self._read_reg(address, REG_CURRENT)
        bus = self._read_reg(address, REG_BUS)
        if watch and self.monitor == 'ina219':
            ready = bool(bus & CONVERSION_READY['ina219'])
            if ready:
                # clears CNVR; only once seen, so a conversion completing after the bus read
                # stays flagged for the next one
                self._read_reg(address, REG_POWER)
        current = self._read_reg(address, REG_CURRENT)
        consistent = current == first
        if not consistent:
            bus = self._read_reg(address, REG_BUS)
            again = self._read_reg(address, REG_CURRENT)
            consistent = again == current
        if ready:
            self._settling[k] = max(self._settling[k] - 1, 0)
            self._restarting[k] = False
        return bus, current, consistent and not self._settling[k]
