"""I2C backend: per-wire INA219/INA226 monitors and MCP4728 DACs driving current sources.

The hardware (wiring, addresses, register settings, calibration maths) is documented for
builders in ``sma_driver/I2C.md``. In short, wire k is fed by a voltage-controlled current
source (I = g V_dac) from channel k % 4 of the MCP4728 at ``dac_addresses[k // 4]`` (default
0x60 + k // 4), through a shunt into the INA at ``monitor_addresses[k]`` (default 0x40 + k),
whose bus voltage is the voltage across the wire; resistance = V_bus / I.

``bus='emulated'`` replaces ``smbus2.SMBus(bus)`` by an emulated bus found in the registry
(:data:`sma_hardware_interface.I2C_BUS_GROUP`; sma_sim_hw registers ``emulated``: the chip
emulators of :mod:`sma_sim_hw.i2c`, backed by the robot physics running in real time on a
thread); the emulated hardware is then :attr:`I2cBackend.rig` (faults can be injected there).
This module does not import the simulator.

Sample consistency: the monitors load every result register at once at the end of a
conversion, and sample shunt and bus voltage at different times within it. A sample therefore
reads the current on both sides of the bus voltage and retries when a conversion completed in
between. At a DAC step the monitor is halted (power-down mode) before the DAC write and its
conversion restarted after it, so no conversion straddles the step and the readings stay usable;
only after a step that comes before the last restarted conversion has completed is the
resistance discarded until the conversion-ready flag shows the new one; see ``I2C.md``.

Byte order: the INA registers are sent MSB first, while SMBus word transfers put the first byte
in the low half of the word; every word read and write here swaps bytes, as any smbus2 code for
these chips must.
"""

from __future__ import annotations

import errno
import math
import time
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray
from sma_hardware_interface import (BackendError, CommandRejected, Health, HealthLevel, Sample,
                                    i2c_bus_factory, i2c_bus_names)

from ..errors import DriverConfigError

MONITORS = ('ina219', 'ina226')
#: Relative resistance error [-] a conversion that straddles a DAC step may carry; at a larger
#: step the conversion is restarted after it, or, where that cannot be done, the straddling
#: conversion is discarded (resistance NaN until a clean one is read).
STEP_TOLERANCE = 1e-3
CONVERSION_READY = {'ina219': 0x0002, 'ina226': 0x0008}   # CNVR (bus reg.), CVRF (mask/enable)
#: After a DAC step, readings are clean once this many typical conversion cycles have passed
#: (two, each allowed 50 % longer than typical), whatever the ready flag has shown.
SETTLE_CYCLES = 3.0
#: A conversion restarted after a DAC step has completed once this many typical cycles have
#: passed (one cycle, 50 % longer than typical), whatever the ready flag has shown.
RESTART_CYCLES = 1.5
MODE_BITS = 0x0007                  # config bits 2..0; 000 = power-down (conversions halted)
NACK_ERRNOS = (errno.EREMOTEIO, errno.ENXIO)

# INA register map (both chips unless noted).
REG_CONFIG, REG_SHUNT, REG_BUS, REG_POWER, REG_CURRENT, REG_CALIBRATION = range(6)
REG_MASK_ENABLE, REG_ALERT_LIMIT = 0x06, 0x07          # INA226
REG_MANUFACTURER_ID, REG_DIE_ID = 0xFE, 0xFF           # INA226
INA226_IDS = (0x5449, 0x2260)
INA_RESET_CONFIG = {'ina219': 0x399F, 'ina226': 0x4127}

# Datasheet constants: (shunt LSB [V], bus LSB [V], calibration constant, current divisor).
INA_CONSTANTS = {'ina219': (10e-6, 4e-3, 0.04096), 'ina226': (2.5e-6, 1.25e-3, 0.00512)}
INA226_AVERAGES = (1, 4, 16, 64, 128, 256, 512, 1024)
INA226_CONVERSION_TIMES = (140e-6, 204e-6, 332e-6, 588e-6, 1.1e-3, 2.116e-3, 4.156e-3, 8.244e-3)
INA219_AVERAGES = (1, 2, 4, 8, 16, 32, 64, 128)
INA219_PGA_RANGES = (0.04, 0.08, 0.16, 0.32)           # V, PG = 0..3

MCP4728_VREF = 2.048                                   # V, internal reference
DAC_FULL_CODE = 4095
DEFAULTS: dict[str, Any] = {
    'shunt_resistance': 0.05,       # Ω
    'transconductance': 0.5,        # A/V (R_sense = 2 Ω)
    'compliance_voltage': 12.0,     # V, emulated sources only
    'averaging': None,              # samples; None: 4 (INA226) / 4 (INA219)
    'conversion_time': None,        # s per ADC sample; None: 588 µs (INA226) / 532 µs (INA219)
    'bus_range': 32,                # V, INA219 BRNG
    'dac_gain': None,               # 1 or 2; None: the smallest that reaches max_current
    'min_sense_current': None,      # A; None: 20 shunt-resolution steps
    'short_voltage': None,          # V; None: 2 bus-voltage LSBs
    'monitor_addresses': None,
    'dac_addresses': None,
    'retry_samples': 50,            # samples between attempts to revive an isolated channel
    'seed': 0,
}
DEBOUNCE = 3                        # consecutive implausible samples before a channel is flagged


def _swap(word: int) -> int:
    """Swap the two bytes of a 16-bit word (SMBus little-endian <-> INA big-endian)."""
    return ((word & 0xFF) << 8) | ((word >> 8) & 0xFF)


def _s16(value: int) -> int:
    return value - 0x10000 if value & 0x8000 else value


def nice_current_lsb(minimum: float) -> float:
    """The smallest 1-2-5 decade value >= ``minimum`` [A] (a round Current_LSB)."""
    if not (math.isfinite(minimum) and minimum > 0.0):
        raise DriverConfigError(f'minimum current LSB must be > 0, got {minimum!r}')
    exponent = math.floor(math.log10(minimum))
    for mantissa in (1.0, 2.0, 5.0, 10.0):
        value = mantissa * 10.0 ** exponent
        if value >= minimum * (1.0 - 1e-9):
            return value
    return 10.0 ** (exponent + 1)  # pragma: no cover - the loop always returns


def calibration_value(monitor: str, current_lsb: float, shunt_resistance: float) -> int:
    """CAL register value: trunc(k / (Current_LSB R_shunt)), k = 0.04096 (INA219), 0.00512 (226).

    Raises
    ------
    ValueError
        When the value does not fit the register (bit 0 of the INA219's and bit 15 of the
        INA226's are not usable).
    """
    k = INA_CONSTANTS[monitor][2]
    cal = int(k / (current_lsb * shunt_resistance) * (1.0 + 1e-12))
    high = 0xFFFE if monitor == 'ina219' else 0x7FFF
    if not 1 <= cal <= high:
        raise DriverConfigError(
            f'{monitor} calibration {cal!r} out of range for Current_LSB '
            f'{current_lsb!r} A and R_shunt {shunt_resistance!r} Ω')
    if monitor == 'ina219':
        cal &= 0xFFFE
    return cal


class _MonitorSetup:
    """Register settings of the monitors, computed once from the parameters."""

    def __init__(self, monitor: str, shunt: float, max_current: float, averaging: int | None,
                 conversion_time: float | None, bus_range: int):
        self.monitor = monitor
        self.shunt_lsb, self.bus_lsb, _ = INA_CONSTANTS[monitor]
        if monitor == 'ina226':
            n = 4 if averaging is None else averaging
            ct = 588e-6 if conversion_time is None else conversion_time
            if n not in INA226_AVERAGES:
                raise DriverConfigError(
                    f'INA226 averaging must be one of {INA226_AVERAGES}, got {n!r}')
            matches = [i for i, t in enumerate(INA226_CONVERSION_TIMES)
                       if abs(t - ct) <= 0.01 * t]
            if not matches:
                raise DriverConfigError(
                    f'INA226 conversion_time must be one of '
                    f'{INA226_CONVERSION_TIMES} s, got {ct!r}')
            ct_code = matches[0]
            self.config = (0x4000 | INA226_AVERAGES.index(n) << 9 | ct_code << 6
                           | ct_code << 3 | 0x7)
            self.cycle = n * 2 * INA226_CONVERSION_TIMES[ct_code]
            self.straddle_share = 1.0 / n      # shunt and bus samples alternate n times
            full_scale = 0x7FFF * self.shunt_lsb
        else:
            n = 4 if averaging is None else averaging
            if n not in INA219_AVERAGES:
                raise DriverConfigError(
                    f'INA219 averaging must be one of {INA219_AVERAGES}, got {n!r}')
            if conversion_time is not None and abs(conversion_time - 532e-6) > 5e-6:
                raise DriverConfigError(
                    f'INA219 12-bit conversion_time is 532e-6 s, '
                    f'got {conversion_time!r}')
            if bus_range not in (16, 32):
                raise DriverConfigError(f'INA219 bus_range must be 16 or 32 V, got {bus_range!r}')
            adc = 0b0011 if n == 1 else 0b1000 | INA219_AVERAGES.index(n)
            need = 1.1 * max_current * shunt
            pg = next((i for i, r in enumerate(INA219_PGA_RANGES) if r >= need), None)
            if pg is None:
                raise DriverConfigError(
                    f'INA219 cannot measure {max_current!r} A on a {shunt!r} Ω '
                    f'shunt (> 320 mV)')
            self.config = ((1 << 13 if bus_range == 32 else 0) | pg << 11 | adc << 7
                           | adc << 3 | 0x7)
            per_adc = {1: 532e-6, 2: 1.06e-3, 4: 2.13e-3, 8: 4.26e-3, 16: 8.51e-3,
                       32: 17.02e-3, 64: 34.05e-3, 128: 68.10e-3}[n]
            self.cycle = 2 * per_adc
            self.straddle_share = 1.0          # all shunt samples, then all bus samples
            full_scale = INA219_PGA_RANGES[pg]
        if max_current * shunt > full_scale:
            raise DriverConfigError(
                f'{monitor} shunt range {full_scale!r} V is below '
                f'{max_current!r} A x {shunt!r} Ω')
        self.current_lsb = nice_current_lsb(full_scale / shunt / 32768.0)
        self.calibration = calibration_value(monitor, self.current_lsb, shunt)


class I2cBackend:
    """Backend on an I2C bus of INA219/INA226 monitors and MCP4728 DACs.

    Parameters
    ----------
    description : RobotDescription
        The robot; its ``driver.i2c`` block (if any) supplies defaults for the keyword
        parameters below, which override it.
    bus : str or int
        Bus number N or device path ``/dev/i2c-N`` (smbus2), or ``'emulated'`` (chip emulators
        on the robot physics)
    monitor : {'ina226', 'ina219'}
        Monitor chip type on every channel.
    **params
        ``shunt_resistance`` [Ω], ``transconductance`` [A/V], ``averaging`` [samples],
        ``conversion_time`` [s], ``bus_range`` [V] (INA219), ``dac_gain`` (1|2),
        ``min_sense_current`` [A], ``short_voltage`` [V], ``monitor_addresses``,
        ``dac_addresses``, ``retry_samples``; emulated only: ``compliance_voltage`` [V],
        ``seed``. See ``I2C.md``.

    Raises
    ------
    DriverConfigError
        (a ValueError) On a bad or unknown parameter (the message quotes it).
    """

    def __init__(self, description: Any, bus: str | int = '/dev/i2c-1', monitor: str = 'ina226',
                 **params: Any):
        block = description.block('driver')
        raw = block.get('i2c', {}) if isinstance(block, Mapping) else {}
        if not isinstance(raw, Mapping):
            raise DriverConfigError(f'driver.i2c must be a mapping, got {raw!r}')
        unknown = sorted((set(params) | set(raw)) - set(DEFAULTS))
        if unknown:
            raise DriverConfigError(
                f'unknown I2C backend parameters {unknown!r} (bus and '
                f'monitor are node parameters); known: '
                f'{sorted(DEFAULTS)!r}')
        cfg = {**DEFAULTS, **raw, **{k: v for k, v in params.items() if v is not None}}
        if monitor not in MONITORS:
            raise DriverConfigError(f'monitor must be one of {MONITORS}, got {monitor!r}')
        if isinstance(bus, bool) or not isinstance(bus, (str, int)) or bus == '':
            raise DriverConfigError(
                f"bus must be a bus number, a device path or 'emulated', "
                f"got {bus!r}")
        self.description = description
        self.bus_name = bus
        self.monitor = monitor
        self.wire_ids = tuple(description.wire_ids)
        self.channel_count = len(self.wire_ids)
        self.max_current = np.array([w.max_current for w in description.wires], dtype=float)
        for key in ('shunt_resistance', 'transconductance', 'compliance_voltage'):
            value = cfg[key]
            if (isinstance(value, bool) or not isinstance(value, (int, float))
                    or not math.isfinite(value) or value <= 0.0):
                raise DriverConfigError(f'{key} must be a finite number > 0, got {value!r}')
        self.shunt_resistance = float(cfg['shunt_resistance'])
        self.transconductance = float(cfg['transconductance'])
        self.compliance_voltage = float(cfg['compliance_voltage'])
        self.seed = int(cfg['seed'])
        self.retry_samples = int(cfg['retry_samples'])
        self.setup = _MonitorSetup(monitor, self.shunt_resistance, float(self.max_current.max()),
                                   cfg['averaging'], cfg['conversion_time'],
                                   int(cfg['bus_range']))
        gain = cfg['dac_gain']
        if gain is None:
            gain = 1 if self.max_current.max() <= self._dac_full_scale(1) else 2
        if gain not in (1, 2):
            raise DriverConfigError(f'dac_gain must be 1 or 2, got {gain!r}')
        self.dac_gain = int(gain)
        if self.max_current.max() > self._dac_full_scale(self.dac_gain):
            raise DriverConfigError(
                f'max_current {float(self.max_current.max())!r} A exceeds the DAC full scale '
                f'{self._dac_full_scale(self.dac_gain)!r} A (transconductance '
                f'{self.transconductance!r} A/V, gain {self.dac_gain!r})')
        self.current_step = self.transconductance * MCP4728_VREF * self.dac_gain / 4096.0
        shunt_current_lsb = self.setup.shunt_lsb / self.shunt_resistance
        self.min_sense_current = float(cfg['min_sense_current'] if cfg['min_sense_current']
                                       is not None else 20.0 * shunt_current_lsb)
        self.short_voltage = float(cfg['short_voltage'] if cfg['short_voltage'] is not None
                                   else 2.0 * self.setup.bus_lsb)
        self.wiring = self._wiring(cfg['monitor_addresses'], cfg['dac_addresses'])
        self.rig: Any = None
        # an emulated bus by name ('emulated', registered by sma_sim_hw), not a real one: its
        # factory is found now, so a simulator that is not installed fails the construction
        self._bus_factory = (i2c_bus_factory(bus) if isinstance(bus, str) and
                             (bus == 'emulated' or bus in i2c_bus_names()) else None)
        self._bus: Any = None
        self._opened = False
        n = self.channel_count
        self._codes = np.zeros(n, dtype=int)
        self._dac_codes = np.zeros(n, dtype=int)       # what each DAC channel was last sent
        self._settling = [0] * n       # conversion-ready flags still to see after a DAC step
        self._step_time = np.zeros(n)  # s, hardware time of the last step's flag clear
        self._restarting = [False] * n  # a conversion restarted at a step, not seen completed
        self._restart_time = np.zeros(n)  # s, hardware time of that restart
        self._commanded = np.zeros(n)
        self._isolated: list[str] = [''] * n           # reason, '' when live
        self._implausible = [''] * n
        self._implausible_count = [0] * n
        self._shorted: list[str] = [''] * n            # latched short, '' when none
        self._samples = 0
        self._link_error = ''

    # configuration --------------------------------------------------------------------------
    def _dac_full_scale(self, gain: int) -> float:
        return self.transconductance * MCP4728_VREF * gain * DAC_FULL_CODE / 4096.0

    def _wiring(self, monitors: Sequence[int] | None,
                dacs: Sequence[int] | None) -> tuple[tuple[int, int, int], ...]:
        n = self.channel_count
        mons = [int(a) for a in monitors] if monitors is not None else [0x40 + k for k in range(n)]
        n_dacs = -(-n // 4)
        dac_list = ([int(a) for a in dacs] if dacs is not None
                    else [0x60 + k for k in range(n_dacs)])
        if len(mons) != n:
            raise DriverConfigError(f'{n} wires need {n} monitor_addresses, got {mons!r}')
        if len(dac_list) < n_dacs:
            raise DriverConfigError(f'{n} wires need {n_dacs} dac_addresses, got {dac_list!r}')
        if any(not 0x40 <= a <= 0x4F for a in mons) or len(set(mons)) != n:
            raise DriverConfigError(
                f'monitor_addresses must be distinct in 0x40..0x4F, got {mons!r}')
        if any(not 0x60 <= a <= 0x67 for a in dac_list) or len(set(dac_list)) != len(dac_list):
            raise DriverConfigError(
                f'dac_addresses must be distinct in 0x60..0x67, got {dac_list!r}')
        return tuple((mons[k], dac_list[k // 4], k % 4) for k in range(n))

    # bus access -----------------------------------------------------------------------------
    def _bus_error(self, exc: OSError, what: str) -> BackendError:
        self._link_error = f'{what}: {exc}'
        return BackendError(f'I2C bus {self.bus_name!r}: {what}: {exc}')

    def _guard(self, exc: OSError, what: str) -> None:
        """Re-raise a bus-wide failure as BackendError; return for a NACK of one chip."""
        if exc.errno not in NACK_ERRNOS:
            raise self._bus_error(exc, what) from exc

    def _read_reg(self, address: int, register: int) -> int:
        return _swap(self._bus.read_word_data(address, register))

    def _write_reg(self, address: int, register: int, value: int) -> None:
        self._bus.write_word_data(address, register, _swap(value))

    def _dac_channels(self, address: int) -> list[int]:
        return [k for k, (_, dac, _) in enumerate(self.wiring) if dac == address]

    def _dac_bytes(self, channel: int, code: int, pd: int = 0) -> list[int]:
        return [0x40 | channel << 1,                                  # multi-write, UDAC = 0
                0x80 | pd << 5 | (self.dac_gain - 1) << 4 | (code >> 8) & 0xF,
                code & 0xFF]

    def _write_dac(self, address: int, pd: int = 0) -> None:
        """Send every channel of the DAC at ``address`` its code; a channel stepping by more
        than STEP_TOLERANCE has its monitor halted around the write where it can be
        (:meth:`_halt_for_step`), else its straddling conversion is discarded (:meth:`_dac_sent`).
        """
        data: list[int] = []
        sent: dict[int, int] = {}
        for k in self._dac_channels(address):
            code = 0 if self._isolated[k] or self._shorted[k] else int(self._codes[k])
            data += self._dac_bytes(self.wiring[k][2], code, pd)
            sent[k] = 0 if pd else code
        halted = [] if pd else [k for k, code in sent.items() if self._halt_for_step(k, code)]
        try:
            self._bus.write_i2c_block_data(address, data[0], data[1:])
        finally:
            for k in halted:
                self._restart_conversion(k)
        for k, code in sent.items():
            self._dac_sent(k, code, restarted=k in halted)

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

    def _read_dac(self, address: int) -> bytes:
        from smbus2 import i2c_msg

        msg = i2c_msg.read(address, 24)
        self._bus.i2c_rdwr(msg)
        return bytes(msg.buf[:24])

    # chip setup -----------------------------------------------------------------------------
    def _configure_monitor(self, k: int) -> None:
        """Reset, identify, configure and calibrate the monitor of channel k (raises OSError)."""
        address = self.wiring[k][0]
        self._write_reg(address, REG_CONFIG, 0x8000)                  # RST
        reset_value = self._read_reg(address, REG_CONFIG)
        expected = INA_RESET_CONFIG[self.monitor]
        if reset_value != expected:                                   # INA219: the only id
            raise LookupError(f'not an {self.monitor.upper()} at 0x{address:02x}: config '
                              f'reads 0x{reset_value:04x} after reset, expected '
                              f'0x{expected:04x}')
        if self.monitor == 'ina226':
            ids = (self._read_reg(address, REG_MANUFACTURER_ID),
                   self._read_reg(address, REG_DIE_ID))
            if ids != INA226_IDS:
                raise LookupError(f'not an INA226 at 0x{address:02x}: ids '
                                  f'0x{ids[0]:04x}/0x{ids[1]:04x}')
        self._write_reg(address, REG_CALIBRATION, self.setup.calibration)
        self._write_reg(address, REG_CONFIG, self.setup.config)
        config = self._read_reg(address, REG_CONFIG)
        cal = self._read_reg(address, REG_CALIBRATION)
        if (config, cal) != (self.setup.config, self.setup.calibration):
            raise LookupError(f'monitor 0x{address:02x} read back config 0x{config:04x} and '
                              f'calibration 0x{cal:04x}, wrote 0x{self.setup.config:04x} and '
                              f'0x{self.setup.calibration:04x}')

    def _configure_dac(self, address: int) -> None:
        """Zero the DAC's outputs and make its EEPROM power up at zero (raises OSError)."""
        self._write_dac(address)
        readback = self._read_dac(address)
        if readback[0] & 0x07 != address & 0x07:
            raise LookupError(f'MCP4728 at 0x{address:02x} reports address bits '
                              f'{readback[0] & 0x07!r}')
        safe = [0x80 | 0x1 << 5 | (self.dac_gain - 1) << 4, 0x00]    # code 0, 1 k to ground
        eeprom = [tuple(readback[6 * c + 4:6 * c + 6]) for c in range(4)]
        if any(e != tuple(safe) for e in eeprom):
            self._bus.write_i2c_block_data(address, 0x50, safe * 4)  # sequential from A
            deadline = time.monotonic() + 0.2
            while not self._read_dac(address)[0] & 0x80:             # RDY/BSY
                if time.monotonic() > deadline:
                    raise LookupError(f'MCP4728 at 0x{address:02x} EEPROM write did not finish')
                time.sleep(0.005)

    def _isolate(self, k: int, reason: str) -> None:
        self._isolated[k] = reason
        self._codes[k] = 0

    def _bring_up(self, channels: Sequence[int]) -> None:
        """Configure the chips of ``channels``; isolate those whose chips fail."""
        dacs = sorted({self.wiring[k][1] for k in channels})
        for address in dacs:
            try:
                self._configure_dac(address)
            except OSError as exc:
                self._guard(exc, f'MCP4728 0x{address:02x}')
                for k in self._dac_channels(address):
                    self._isolate(k, f'MCP4728 0x{address:02x} not acknowledging ({exc})')
            except LookupError as exc:
                for k in self._dac_channels(address):
                    self._isolate(k, str(exc))
        for k in channels:
            if self._isolated[k].startswith('MCP4728'):
                continue
            try:
                self._configure_monitor(k)
                if self._isolated[k]:
                    # revived: its source takes the current last commanded again
                    self._isolated[k] = ''
                    if not self._shorted[k]:
                        self._codes[k] = int(round(self._commanded[k] / self.current_step))
            except OSError as exc:
                self._guard(exc, f'monitor 0x{self.wiring[k][0]:02x}')
                self._isolate(k, f'monitor 0x{self.wiring[k][0]:02x} not acknowledging ({exc})')
            except LookupError as exc:
                self._isolate(k, str(exc))
        for k in channels:
            if self._isolated[k] and not self._isolated[k].startswith('MCP4728'):
                self._zero_channel(k)

    def _zero_channel(self, k: int) -> None:
        """Best effort: drive channel k's DAC output to zero."""
        address, channel = self.wiring[k][1], self.wiring[k][2]
        try:
            data = self._dac_bytes(channel, 0)
            self._bus.write_i2c_block_data(address, data[0], data[1:])
            self._dac_sent(k, 0)
        except OSError as exc:
            self._guard(exc, f'MCP4728 0x{address:02x}')

    # Backend protocol -----------------------------------------------------------------------
    def open(self) -> None:
        """Open the bus, configure every chip, bring every channel to zero current.

        Raises
        ------
        BackendError
            When the bus cannot be opened, fails as a whole, or no chip answers.
        """
        if self._opened:
            return
        if self._bus_factory is not None:
            if self.rig is None:
                wiring = [(w, *self.wiring[k]) for k, w in enumerate(self.wire_ids)]
                self.rig = self._bus_factory(self.description, monitor=self.monitor, wiring=wiring,
                                             shunt_resistance=self.shunt_resistance,
                                             transconductance=self.transconductance,
                                             compliance_voltage=self.compliance_voltage,
                                             seed=self.seed)
            self.rig.start()
            self._bus = self.rig.bus
            self._bus.open()
        else:
            try:
                from smbus2 import SMBus

                self._bus = SMBus(self.bus_name)
            except (OSError, ImportError) as exc:
                raise BackendError(f'cannot open I2C bus {self.bus_name!r}: {exc}') from exc
        self._codes[:] = 0
        self._dac_codes[:] = 0
        self._settling = [0] * self.channel_count
        self._restarting = [False] * self.channel_count
        self._commanded[:] = 0.0
        self._isolated = [''] * self.channel_count
        self._link_error = ''
        self._opened = True
        try:
            self._bring_up(range(self.channel_count))
        except BackendError:
            self.close()
            raise
        if all(self._isolated):
            reasons = '; '.join(sorted(set(self._isolated)))
            self.close()
            raise BackendError(f'I2C bus {self.bus_name!r}: no channel usable: {reasons}')

    def _require_open(self) -> None:
        if not self._opened:
            raise BackendError('I2C backend is not open')

    def set_currents(self, currents: NDArray[np.float64]) -> None:
        """Set the DAC codes for ``currents`` [A] (rounded to the DAC step, clamped 0..4095).

        Raises
        ------
        CommandRejected
            Wrong length, NaN/inf or negative entries.
        BackendError
            Bus-wide failure.
        """
        self._require_open()
        values = np.asarray(currents, dtype=float)
        if values.shape != (self.channel_count,):
            raise CommandRejected(f'expected {self.channel_count} currents, got shape '
                                  f'{values.shape!r}')
        if not np.all(np.isfinite(values)) or np.any(values < 0.0):
            raise CommandRejected(f'currents must be finite and >= 0, got {values.tolist()!r}')
        codes = np.clip(np.rint(values / self.current_step), 0, DAC_FULL_CODE).astype(int)
        self._commanded = codes * self.current_step
        for k in range(self.channel_count):
            self._codes[k] = 0 if self._isolated[k] or self._shorted[k] else codes[k]
        for address in sorted({dac for _, dac, _ in self.wiring}):
            members = self._dac_channels(address)
            if all(self._isolated[k].startswith('MCP4728') for k in members):
                continue
            try:
                self._write_dac(address)
            except OSError as exc:
                self._guard(exc, f'MCP4728 0x{address:02x}')
                for k in members:
                    self._isolate(k, f'MCP4728 0x{address:02x} not acknowledging ({exc})')
        self._check_alive()

    def _check_alive(self) -> None:
        if all(self._isolated):
            reasons = '; '.join(sorted(set(self._isolated)))
            self._link_error = f'no chip answers: {reasons}'
            raise BackendError(f'I2C bus {self.bus_name!r}: no channel answers: {reasons}')

    def _hardware_time(self) -> float:
        """Time [s] of the hardware: the emulated rig's, else the monotonic clock."""
        return float(self.rig.time) if self.rig is not None else time.monotonic()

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

    def sample(self) -> Sample:
        """Read bus voltage and current of every live channel, both of one conversion.

        Returns
        -------
        Sample
            Resistance V_bus / I [Ω] (NaN below ``min_sense_current``, on isolated
            channels, and for a conversion that may straddle a DAC step or whose two values
            could not be read from one conversion), current [A], voltage [V].
        """
        self._require_open()
        self._samples += 1
        if self.retry_samples > 0 and self._samples % self.retry_samples == 0:
            self._retry_isolated()
        n = self.channel_count
        current = np.full(n, np.nan)
        voltage = np.full(n, np.nan)
        usable = np.zeros(n, dtype=bool)
        for k in range(n):
            if self._isolated[k]:
                continue
            address = self.wiring[k][0]
            try:
                bus, raw_current, usable[k] = self._read_conversion(k)
            except OSError as exc:
                self._guard(exc, f'monitor 0x{address:02x}')
                self._isolate(k, f'monitor 0x{address:02x} not acknowledging ({exc})')
                self._zero_channel(k)
                continue
            if self.monitor == 'ina219':
                bus >>= 3                                             # BD12..BD0
            voltage[k] = bus * self.setup.bus_lsb
            current[k] = _s16(raw_current) * self.setup.current_lsb
        self._check_alive()
        with np.errstate(divide='ignore', invalid='ignore'):
            resistance = np.where(usable & (np.abs(current) >= self.min_sense_current),
                                  voltage / current, np.nan)
        self._judge(current, voltage)
        self._link_error = ''
        stamp = self.rig.time if self.rig is not None else float('nan')
        return Sample(resistance=resistance, current=current, voltage=voltage,
                      hardware_time=stamp)

    def _judge(self, current: NDArray[np.float64], voltage: NDArray[np.float64]) -> None:
        """Flag open and shorted wires after DEBOUNCE consecutive implausible samples.

        An open wire is only flagged (no current flows into it anyway; the node cuts its
        command). A short is cut here at once: its DAC is written to zero and the channel is
        held there, latched, until :meth:`reset_faults` (the node's ``~/reset``), because the
        current source would otherwise keep driving full current through the short.
        """
        for k in range(self.channel_count):
            if self._isolated[k] or self._shorted[k]:
                continue
            commanded = self._commanded[k]
            reason = ''
            short = False
            if commanded >= 2.0 * self.min_sense_current and current[k] < 0.5 * commanded:
                reason = (f'open circuit or source saturated: {current[k]:.4f} A at '
                          f'{voltage[k]:.3f} V with {commanded:.4f} A commanded')
            elif current[k] >= self.min_sense_current and voltage[k] <= self.short_voltage:
                reason = (f'short circuit: {voltage[k]:.4f} V across the wire at '
                          f'{current[k]:.4f} A')
                short = True
            self._implausible_count[k] = self._implausible_count[k] + 1 if reason else 0
            if self._implausible_count[k] >= DEBOUNCE:
                self._implausible[k] = reason
                if short:
                    self._shorted[k] = reason
                    self._codes[k] = 0
                    self._zero_channel(k)
            elif not reason:
                self._implausible[k] = ''

    def reset_faults(self) -> list[str]:
        """Release the latched shorts (the node calls this on ``~/reset``).

        Returns
        -------
        list of str
            ``'<wire id>: <reason>'`` of every channel released; its current is applied again
            with the next :meth:`set_currents` (and cut again if the short is still there).
        """
        released = [f'{self.wire_ids[k]}: {r}' for k, r in enumerate(self._shorted) if r]
        for k, r in enumerate(self._shorted):
            if r:
                self._shorted[k] = ''
                self._implausible[k] = ''
                self._implausible_count[k] = 0
        return released

    def _retry_isolated(self) -> None:
        dead = [k for k in range(self.channel_count) if self._isolated[k]]
        if dead:
            self._bring_up(dead)
            for address in sorted({self.wiring[k][1] for k in dead}):
                try:
                    self._write_dac(address)
                except OSError as exc:
                    self._guard(exc, f'MCP4728 0x{address:02x}')

    def health(self) -> Health:
        """Per-channel levels: ERROR for isolated, shorted or implausible channels, else OK.

        ``channel_cut`` marks the channels this backend holds at zero itself: isolated ones
        (revived automatically when their chips answer again) and latched shorts (released by
        :meth:`reset_faults`).
        """
        levels = []
        messages = []
        for k in range(self.channel_count):
            if self._isolated[k]:
                levels.append(HealthLevel.ERROR)
                messages.append(f'isolated, current set to zero: {self._isolated[k]}')
            elif self._shorted[k]:
                levels.append(HealthLevel.ERROR)
                messages.append(f'{self._shorted[k]}; channel cut to 0 A until ~/reset')
            elif self._implausible[k]:
                levels.append(HealthLevel.ERROR)
                messages.append(self._implausible[k])
            else:
                levels.append(HealthLevel.OK)
                messages.append('ok')
        cut = tuple(bool(i or s) for i, s in zip(self._isolated, self._shorted))
        if not self._opened:
            return Health(HealthLevel.ERROR, self._link_error or 'not open', tuple(levels),
                          tuple(messages), cut)
        bad = [self.wire_ids[k] for k, lv in enumerate(levels) if lv]
        level = HealthLevel.ERROR if bad or self._link_error else HealthLevel.OK
        message = (f'I2C {self.bus_name} ({self.monitor}): '
                   + (f'{len(bad)} channel(s) in error: {", ".join(bad)}' if bad else 'ok'))
        if self._link_error:
            message += f'; last bus failure: {self._link_error}'
        return Health(level, message, tuple(levels), tuple(messages), cut)

    def close(self) -> None:
        """Zero and power down every DAC channel, release the bus (idempotent)."""
        if self._bus is not None:
            self._codes[:] = 0
            for address in sorted({dac for _, dac, _ in self.wiring}):
                try:
                    self._write_dac(address, pd=1)                    # code 0, 1 k to ground
                except OSError:
                    pass
            try:
                self._bus.close()
            except OSError:
                pass
            self._bus = None
        if self.rig is not None:
            self.rig.stop()       # the emulated robot keeps its state until the next open()
        self._opened = False
