"""Register-level emulators of the TI INA219 and INA226 current/power monitors.

Each monitor measures the voltage across its shunt (``IN+`` to ``IN-``) and the bus voltage
(``IN-``, INA219; ``VBUS``, INA226, to ground), and computes current and power from a
calibration register, exactly as the datasheets specify:

============  ===================================  ===================================
quantity      INA219 (SBOS448)                     INA226 (SBOS547)
============  ===================================  ===================================
shunt LSB     10 µV, range ±40/80/160/320 mV (PGA)  2.5 µV, range ±81.92 mV
bus LSB       4 mV (register bits 15..3)           1.25 mV (bits 14..0)
calibration   CAL = trunc(0.04096 / (I_LSB R_sh))  CAL = trunc(0.00512 / (I_LSB R_sh))
current       shunt * CAL / 4096                   shunt * CAL / 2048
power         current * bus / 5000, LSB 20 I_LSB   current * bus / 20000, LSB 25 I_LSB
ready flag    CNVR, bus register bit 1; cleared    CVRF, mask/enable bit 3; cleared by
              by reading power or writing config   reading mask/enable or writing config
ids           none                                 0xFE = 0x5449 ('TI'), 0xFF = 0x2260
============  ===================================  ===================================

Conversions take the time the configuration register selects (conversion time per ADC and
averaging); result registers change only when a conversion completes, all of them at once, so a
read before that returns the previous value. Shunt and bus voltage are sampled at different
times, as the datasheets describe: the INA226 converts a shunt sample followed by a bus sample
and repeats the pair AVG times; the INA219 converts all SADC shunt samples, then all BADC bus
samples. Each input is integrated over its own ADC windows (what averaging does to a changing
signal), so a current step inside a cycle reaches the two registers in different proportions.
Gaussian ADC noise (``noise_lsb`` per single sample, reduced by sqrt of the number of averaged
samples) comes from a seeded generator.

Registers go over the wire most-significant byte first. (An SMBus word read assembles the
first byte as the *low* byte, so host code must swap; see ``sma_driver/I2C.md``.)

Emulator simplifications, each documented where it is implemented: the INA219's 9..11-bit modes
quantise to 2**(12 - bits) register LSBs; a pointer to an unimplemented register is NACKed; the
INA226 alert pin is the logical alert state (``alert_asserted``), polarity applied.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from .device import nack
from .errors import I2cConfigError

INA_ADDRESSES = range(0x40, 0x50)

# Operating modes (both chips, config bits 2..0).
MODE_POWER_DOWN = 0
MODE_SHUNT_TRIGGERED = 1
MODE_BUS_TRIGGERED = 2
MODE_SHUNT_BUS_TRIGGERED = 3
MODE_ADC_OFF = 4
MODE_SHUNT_CONTINUOUS = 5
MODE_BUS_CONTINUOUS = 6
MODE_SHUNT_BUS_CONTINUOUS = 7


def _to_u16(value: int) -> int:
    return value & 0xFFFF


def _to_s16(value: int) -> int:
    value &= 0xFFFF
    return value - 0x10000 if value & 0x8000 else value


def _clip(value: int, low: int, high: int) -> tuple[int, bool]:
    """``value`` clipped to [low, high] and whether it had to be clipped."""
    if value < low:
        return low, True
    if value > high:
        return high, True
    return value, False


class InaMonitor:
    """What the INA219 and INA226 emulators share: pointer, registers, conversion timing.

    Parameters
    ----------
    address : int
        7-bit I2C address, 0x40..0x4F (set by the A0/A1 pins).
    seed : int
        Seed of the ADC noise generator.
    noise_lsb : float
        Standard deviation of the noise of one ADC sample, in register LSBs.
    """

    REGISTERS: ClassVar[tuple[int, ...]] = ()
    WRITABLE: ClassVar[tuple[int, ...]] = (0x00, 0x05)
    CONFIG_RESET: ClassVar[int] = 0
    SHUNT_LSB: ClassVar[float] = 1.0
    BUS_LSB: ClassVar[float] = 1.0
    INTERLEAVED: ClassVar[bool] = False     # True: shunt, bus, shunt, bus ... (INA226)
    name: ClassVar[str] = 'INA'

    def __init__(self, address: int, *, seed: int = 0, noise_lsb: float = 0.5):
        if address not in INA_ADDRESSES:
            raise I2cConfigError(f'{self.name} address must be in 0x40..0x4F, got {address!r}')
        if not (math.isfinite(noise_lsb) and noise_lsb >= 0.0):
            raise I2cConfigError(f'noise_lsb must be finite and >= 0, got {noise_lsb!r}')
        self.address = address
        self.noise_lsb = noise_lsb
        self._rng = np.random.default_rng(seed)
        self.shunt_voltage_in = 0.0   # V, analog input IN+ - IN-
        self.bus_voltage_in = 0.0     # V, analog input (IN- or VBUS) to GND
        self.conversions = 0          # completed conversion cycles (for tests and diagnostics)
        self._reset()

    # registers ------------------------------------------------------------------------------
    def _reset(self) -> None:
        self.pointer = 0x00
        self.regs: dict[int, int] = {r: 0 for r in self.REGISTERS}
        self.regs[0x00] = self.CONFIG_RESET
        self._ready = False
        self._restart()

    def peek(self, register: int) -> int:
        """Value of ``register`` as the chip holds it (no read side effects), 16-bit unsigned."""
        if register not in self.regs:
            raise KeyError(f'{self.name} has no register {register!r}')
        return self._read_register(register, side_effects=False)

    def _read_register(self, register: int, side_effects: bool) -> int:
        return self.regs[register]

    def _write_register(self, register: int, value: int) -> None:
        raise NotImplementedError

    # I2C ------------------------------------------------------------------------------------
    def write(self, data: bytes) -> None:
        """Pointer write ``[ptr]`` or register write ``[ptr, msb, lsb]``."""
        if not data:
            return
        if data[0] not in self.regs:
            raise nack(self.address, f'{self.name} has no register 0x{data[0]:02x}')
        if len(data) > 3:
            raise nack(self.address, f'{self.name} register write of {len(data)} bytes')
        self.pointer = data[0]
        if len(data) == 3:
            if self.pointer in self.WRITABLE:
                self._write_register(self.pointer, (data[1] << 8) | data[2])
            # writes to read-only registers are ignored, as on the chip

    def read(self, length: int) -> bytes:
        """Clock out the register at the pointer, MSB first (repeating for longer reads)."""
        value = self._read_register(self.pointer, side_effects=True)
        word = bytes(((value >> 8) & 0xFF, value & 0xFF))
        return bytes(word[i % 2] for i in range(length))

    def general_call(self, data: bytes) -> bool:
        """The monitors do not take part in general calls (not acknowledged)."""
        return False

    # conversions ----------------------------------------------------------------------------
    @property
    def mode(self) -> int:
        """Operating mode, config bits 2..0."""
        return self.regs[0x00] & 0x7

    def set_inputs(self, shunt_voltage: float, bus_voltage: float) -> None:
        """Set the analog inputs [V]: shunt (IN+ - IN-) and bus (to ground) voltage."""
        self.shunt_voltage_in = float(shunt_voltage)
        self.bus_voltage_in = float(bus_voltage)

    def _measures(self) -> tuple[bool, bool]:
        mode = self.mode
        return bool(mode & 0x1), bool(mode & 0x2)

    def _adc_times(self) -> tuple[float, float, int, int]:
        """(shunt time [s], bus time [s], shunt samples, bus samples) of one conversion."""
        raise NotImplementedError

    def conversion_cycle(self) -> float:
        """Duration [s] of one conversion cycle in the configured mode (0 if not converting)."""
        shunt, bus = self._measures()
        t_sh, t_bus, _, _ = self._adc_times()
        return (t_sh if shunt else 0.0) + (t_bus if bus else 0.0)

    @property
    def conversion_phase(self) -> float:
        """Fraction [0, 1) of the conversion cycle in progress that has elapsed (0 when idle)."""
        cycle = self.conversion_cycle()
        return self._elapsed / cycle if self._converting and cycle > 0.0 else 0.0

    def _windows(self) -> tuple[tuple[bool, float], ...]:
        """The ADC windows of one cycle in conversion order: (is bus, duration [s])."""
        shunt, bus = self._measures()
        t_sh, t_bus, n_sh, _ = self._adc_times()
        if self.INTERLEAVED:
            pair = ((False, t_sh / n_sh),) * shunt + ((True, t_bus / n_sh),) * bus
            return pair * n_sh
        return ((False, t_sh),) * shunt + ((True, t_bus),) * bus

    def _restart(self) -> None:
        """Abort a conversion in progress and start a new cycle (a config write does this)."""
        self._elapsed = 0.0
        self._schedule = self._windows()
        self._window = 0
        self._window_elapsed = 0.0
        self._acc = [0.0, 0.0]          # V s, shunt and bus integrated over their windows
        self._converting = self.mode not in (MODE_POWER_DOWN, MODE_ADC_OFF)

    def advance(self, dt: float) -> None:
        """Let ``dt`` [s] pass with the analog inputs held at their present values."""
        if dt < 0.0 or not math.isfinite(dt):
            raise ValueError(f'dt must be finite and >= 0, got {dt!r}')
        while dt > 0.0 and self._converting:
            is_bus, length = self._schedule[self._window]
            step = min(dt, length - self._window_elapsed)
            self._acc[is_bus] += (self.bus_voltage_in if is_bus else self.shunt_voltage_in) * step
            self._window_elapsed += step
            self._elapsed += step
            dt -= step
            if self._window_elapsed < length * (1.0 - 1e-12):
                continue
            self._window += 1
            self._window_elapsed = 0.0
            if self._window < len(self._schedule):
                continue
            t_sh, t_bus, _, _ = self._adc_times()
            self._complete(self._acc[0] / t_sh, self._acc[1] / t_bus)
            self._elapsed = 0.0
            self._window = 0
            self._acc = [0.0, 0.0]
            if self.mode < MODE_ADC_OFF:      # triggered: one conversion, then idle
                self._converting = False

    def _noisy_counts(self, volts: float, lsb: float, samples: int) -> float:
        sigma = self.noise_lsb / math.sqrt(samples)
        noise = self._rng.normal(0.0, sigma) if sigma > 0.0 else 0.0
        return volts / lsb + noise

    def _complete(self, shunt_voltage: float, bus_voltage: float) -> None:
        raise NotImplementedError


class Ina219(InaMonitor):
    """INA219 emulator (registers 0x00 config .. 0x05 calibration; no id registers).

    Configuration (0x00, reset 0x399F): RST (15), BRNG (13: 0 = 16 V, 1 = 32 V), PG (12..11:
    gain /1../8, ±40..±320 mV), BADC (10..7), SADC (6..3), MODE (2..0). ADC codes 0X00..0X11
    select 9..12-bit single samples (84, 148, 276, 532 µs); 1000..1111 select 1..128 averaged
    12-bit samples (532 µs .. 68.10 ms). A cycle converts all shunt samples, then all bus samples.
    """

    REGISTERS = (0x00, 0x01, 0x02, 0x03, 0x04, 0x05)
    CONFIG_RESET = 0x399F
    SHUNT_LSB = 10e-6
    BUS_LSB = 4e-3
    name = 'INA219'
    # (bits, samples, conversion time [s]) per 4-bit ADC code (datasheet table 5).
    ADC_MODES: ClassVar[dict[int, tuple[int, int, float]]] = {
        **{code: (9, 1, 84e-6) for code in (0b0000, 0b0100)},
        **{code: (10, 1, 148e-6) for code in (0b0001, 0b0101)},
        **{code: (11, 1, 276e-6) for code in (0b0010, 0b0110)},
        **{code: (12, 1, 532e-6) for code in (0b0011, 0b0111, 0b1000)},
        0b1001: (12, 2, 1.06e-3), 0b1010: (12, 4, 2.13e-3), 0b1011: (12, 8, 4.26e-3),
        0b1100: (12, 16, 8.51e-3), 0b1101: (12, 32, 17.02e-3), 0b1110: (12, 64, 34.05e-3),
        0b1111: (12, 128, 68.10e-3),
    }

    def _reset(self) -> None:
        self._ovf = False
        super()._reset()

    @property
    def shunt_full_scale(self) -> float:
        """Shunt voltage range [V] set by PG: 0.04 * 2**PG."""
        return 0.04 * 2 ** ((self.regs[0x00] >> 11) & 0x3)

    @property
    def bus_full_scale(self) -> float:
        """Bus voltage range [V] set by BRNG: 16 or 32 V."""
        return 32.0 if self.regs[0x00] & (1 << 13) else 16.0

    def _adc(self, shift: int) -> tuple[int, int, float]:
        return self.ADC_MODES[(self.regs[0x00] >> shift) & 0xF]

    def _adc_times(self) -> tuple[float, float, int, int]:
        _, n_sh, t_sh = self._adc(3)
        _, n_bus, t_bus = self._adc(7)
        return t_sh, t_bus, n_sh, n_bus

    def _read_register(self, register: int, side_effects: bool) -> int:
        value = self.regs[register]
        if register == 0x02:
            value = (value & 0xFFF8) | (0x2 if self._ready else 0) | (0x1 if self._ovf else 0)
        if side_effects and register == 0x03:
            self._ready = False          # reading the power register clears CNVR
        return value

    def _write_register(self, register: int, value: int) -> None:
        if register == 0x00:
            if value & 0x8000:
                self._reset()
                return
            self.regs[0x00] = value & 0x3FFF
            if self.mode not in (MODE_POWER_DOWN, MODE_ADC_OFF):
                self._ready = False
            self._restart()
        elif register == 0x05:
            self.regs[0x05] = value & 0xFFFE      # FS0 is read-only 0

    def _complete(self, shunt_voltage: float, bus_voltage: float) -> None:
        do_shunt, do_bus = self._measures()
        _, _, n_sh, n_bus = self._adc_times()
        self._ovf = False
        if do_shunt:
            bits = self._adc(3)[0]
            step = 2 ** (12 - bits)
            counts = self._noisy_counts(shunt_voltage, self.SHUNT_LSB, n_sh)
            full = int(round(self.shunt_full_scale / self.SHUNT_LSB))
            counts_i = int(round(counts / step)) * step
            counts_i, clipped = _clip(counts_i, -full, full)
            self._ovf |= clipped
            self.regs[0x01] = _to_u16(counts_i)
        if do_bus:
            counts = self._noisy_counts(bus_voltage, self.BUS_LSB, n_bus)
            full = int(round(self.bus_full_scale / self.BUS_LSB))
            bd, _ = _clip(int(round(counts)), 0, min(full, 0x1FFF))
            self.regs[0x02] = bd << 3
        cal = self.regs[0x05]
        current = int(_to_s16(self.regs[0x01]) * cal / 4096)
        current, clipped = _clip(current, -0x8000, 0x7FFF)
        self._ovf |= clipped
        power = int(abs(current) * (self.regs[0x02] >> 3) / 5000)
        power, clipped = _clip(power, 0, 0xFFFF)
        self._ovf |= clipped
        self.regs[0x04] = _to_u16(current)
        self.regs[0x03] = power
        self._ready = True
        self.conversions += 1


class Ina226(InaMonitor):
    """INA226 emulator (registers 0x00..0x07, ids 0xFE/0xFF).

    Configuration (0x00, reset 0x4127): RST (15), bits 14..12 read 100, AVG (11..9: 1, 4, 16,
    64, 128, 256, 512, 1024 samples), VBUSCT (8..6) and VSHCT (5..3: 140, 204, 332, 588 µs,
    1.1, 2.116, 4.156, 8.244 ms), MODE (2..0). In shunt-and-bus modes one cycle is
    AVG * (VSHCT + VBUSCT): a shunt sample, then a bus sample, AVG times. Mask/enable (0x06):
    SOL, SUL, BOL, BUL, POL, CNVR (15..10), AFF (4), CVRF (3), OVF (2), APOL (1), LEN (0); the
    alert limit (0x07) is compared with the register the selected function names (the power
    function with the power register).
    """

    REGISTERS = (0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0xFE, 0xFF)
    WRITABLE = (0x00, 0x05, 0x06, 0x07)
    CONFIG_RESET = 0x4127
    SHUNT_LSB = 2.5e-6
    BUS_LSB = 1.25e-3
    MANUFACTURER_ID = 0x5449
    DIE_ID = 0x2260
    INTERLEAVED = True
    name = 'INA226'
    AVERAGES: ClassVar[tuple[int, ...]] = (1, 4, 16, 64, 128, 256, 512, 1024)
    CONVERSION_TIMES: ClassVar[tuple[float, ...]] = (140e-6, 204e-6, 332e-6, 588e-6, 1.1e-3,
                                                     2.116e-3, 4.156e-3, 8.244e-3)

    def _reset(self) -> None:
        super()._reset()
        self.regs[0xFE] = self.MANUFACTURER_ID
        self.regs[0xFF] = self.DIE_ID
        self._aff = False
        self._ovf = False

    @property
    def averages(self) -> int:
        """Number of averaged samples (AVG, config bits 11..9)."""
        return self.AVERAGES[(self.regs[0x00] >> 9) & 0x7]

    def _adc_times(self) -> tuple[float, float, int, int]:
        n = self.averages
        t_bus = self.CONVERSION_TIMES[(self.regs[0x00] >> 6) & 0x7]
        t_sh = self.CONVERSION_TIMES[(self.regs[0x00] >> 3) & 0x7]
        return n * t_sh, n * t_bus, n, n

    def _read_register(self, register: int, side_effects: bool) -> int:
        value = self.regs[register]
        if register == 0x06:
            value = ((value & 0xFC03) | (0x10 if self._aff else 0) | (0x8 if self._ready else 0)
                     | (0x4 if self._ovf else 0))
            if side_effects:
                self._ready = False       # reading mask/enable clears CVRF ...
                if value & 0x1:
                    self._aff = False     # ... and, in latch mode, the alert flag
        return value

    def _write_register(self, register: int, value: int) -> None:
        if register == 0x00:
            if value & 0x8000:
                self._reset()
                return
            self.regs[0x00] = (value & 0x0FFF) | 0x4000
            if self.mode not in (MODE_POWER_DOWN, MODE_ADC_OFF):
                self._ready = False
            self._restart()
        elif register == 0x05:
            self.regs[0x05] = value & 0x7FFF          # bit 15 reserved
        elif register == 0x06:
            self.regs[0x06] = value & 0xFC03          # flags are read-only
            if not value & 0x1:
                self._aff = self._alert_condition()
        elif register == 0x07:
            self.regs[0x07] = value

    @property
    def alert_asserted(self) -> bool:
        """Logical state of the ALERT function (AFF, or CVRF when CNVR is enabled)."""
        mask = self.regs[0x06]
        return self._aff or bool(mask & 0x0400 and self._ready)

    @property
    def alert_pin_low(self) -> bool:
        """ALERT pin level: low when asserted with APOL = 0 (open drain, active low)."""
        return self.alert_asserted != bool(self.regs[0x06] & 0x2)

    def _alert_condition(self) -> bool:
        mask = self.regs[0x06]
        limit = self.regs[0x07]
        shunt = _to_s16(self.regs[0x01])
        if mask & 0x8000:
            return shunt > _to_s16(limit)
        if mask & 0x4000:
            return shunt < _to_s16(limit)
        if mask & 0x2000:
            return self.regs[0x02] > limit
        if mask & 0x1000:
            return self.regs[0x02] < limit
        if mask & 0x0800:
            return self.regs[0x03] > limit
        return False

    def _complete(self, shunt_voltage: float, bus_voltage: float) -> None:
        do_shunt, do_bus = self._measures()
        n = self.averages
        if do_shunt:
            counts = self._noisy_counts(shunt_voltage, self.SHUNT_LSB, n)
            value, _ = _clip(int(round(counts)), -0x8000, 0x7FFF)
            self.regs[0x01] = _to_u16(value)
        if do_bus:
            counts = self._noisy_counts(bus_voltage, self.BUS_LSB, n)
            value, _ = _clip(int(round(counts)), 0, 0x7FFF)
            self.regs[0x02] = value
        cal = self.regs[0x05]
        current = int(_to_s16(self.regs[0x01]) * cal / 2048)
        current, ovf_i = _clip(current, -0x8000, 0x7FFF)
        power = int(abs(current) * self.regs[0x02] / 20000)
        power, ovf_p = _clip(power, 0, 0xFFFF)
        self._ovf = ovf_i or ovf_p
        self.regs[0x04] = _to_u16(current)
        self.regs[0x03] = power
        self._ready = True
        if self.regs[0x06] & 0x1:
            self._aff = self._aff or self._alert_condition()    # latched
        else:
            self._aff = self._alert_condition()                 # transparent
        self.conversions += 1
