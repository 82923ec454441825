"""The INA219/INA226 current and bus-voltage monitors of the I2C backend: register map,
datasheet constants, the register settings computed from the backend's parameters
(:class:`MonitorSetup`) and the chip's bring-up (:func:`configure_monitor`).

Register values are as the datasheets write them (MSB first); :func:`swap` converts to and
from the SMBus word order. No bus access here but through the ``read``/``write`` callables
given to :func:`configure_monitor`.
"""

from __future__ import annotations

import errno
import math
from typing import Callable

from ...errors import DriverConfigError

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
#: errnos of a chip that does not acknowledge (one chip missing, not the bus)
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


def swap(word: int) -> int:
    """Swap the two bytes of a 16-bit word (SMBus little-endian <-> INA big-endian)."""
    return ((word & 0xFF) << 8) | ((word >> 8) & 0xFF)


def s16(value: int) -> int:
    """A 16-bit register value as a signed integer (two's complement)."""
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


class MonitorSetup:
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


def configure_monitor(read: Callable[[int], int], write: Callable[[int, int], None],
                      address: int, monitor: str, setup: MonitorSetup) -> None:
    """Reset, identify, configure and calibrate the monitor at ``address``.

    ``read(register)`` and ``write(register, value)`` access its registers (datasheet order).

    Raises
    ------
    OSError
        From the bus (a NACK: the chip does not answer).
    LookupError
        When the chip at ``address`` is not the ``monitor`` expected, or does not keep its
        settings.
    """
    write(REG_CONFIG, 0x8000)                                         # RST
    reset_value = read(REG_CONFIG)
    expected = INA_RESET_CONFIG[monitor]
    if reset_value != expected:                                       # INA219: the only id
        raise LookupError(f'not an {monitor.upper()} at 0x{address:02x}: config '
                          f'reads 0x{reset_value:04x} after reset, expected '
                          f'0x{expected:04x}')
    if monitor == 'ina226':
        ids = (read(REG_MANUFACTURER_ID), read(REG_DIE_ID))
        if ids != INA226_IDS:
            raise LookupError(f'not an INA226 at 0x{address:02x}: ids '
                              f'0x{ids[0]:04x}/0x{ids[1]:04x}')
    write(REG_CALIBRATION, setup.calibration)
    write(REG_CONFIG, setup.config)
    config = read(REG_CONFIG)
    cal = read(REG_CALIBRATION)
    if (config, cal) != (setup.config, setup.calibration):
        raise LookupError(f'monitor 0x{address:02x} read back config 0x{config:04x} and '
                          f'calibration 0x{cal:04x}, wrote 0x{setup.config:04x} and '
                          f'0x{setup.calibration:04x}')
