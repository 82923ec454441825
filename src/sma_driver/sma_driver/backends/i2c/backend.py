"""The I2C backend: per-wire INA219/INA226 monitors and MCP4728 DACs driving current sources.

The chips' register maps and bring-up are in :mod:`.ina` and :mod:`.mcp4728`; why a channel is
held at zero is a :class:`~.faults.ChannelFault`.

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

Sample consistency across DAC steps: :mod:`.consistency`.

Byte order: the INA registers are sent MSB first, while SMBus word transfers put the first byte
in the low half of the word; every word read and write here swaps bytes, as any smbus2 code for
these chips must.
"""

from __future__ import annotations

import math
import time
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray
from sma_hardware_interface import (BackendError, CommandRejected, Health, HealthLevel, Sample,
                                    i2c_bus_factory, i2c_bus_names)

from ...errors import DriverConfigError
from .consistency import StepConsistency
from .faults import ChannelFault, Isolation
from .ina import MONITORS, NACK_ERRNOS, MonitorSetup, configure_monitor, s16, swap
from .mcp4728 import DAC_FULL_CODE, MCP4728_VREF, configure_dac, dac_bytes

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


class I2cBackend(StepConsistency):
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
        self.setup = MonitorSetup(monitor, self.shunt_resistance, float(self.max_current.max()),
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
        self._isolated: list[Isolation | None] = [None] * n   # None while the channel is live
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
        return swap(self._bus.read_word_data(address, register))

    def _write_reg(self, address: int, register: int, value: int) -> None:
        self._bus.write_word_data(address, register, swap(value))

    def _dac_channels(self, address: int) -> list[int]:
        return [k for k, (_, dac, _) in enumerate(self.wiring) if dac == address]

    def _dac_bytes(self, channel: int, code: int, pd: int = 0) -> list[int]:
        return dac_bytes(channel, code, self.dac_gain, pd)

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

    # chip setup -----------------------------------------------------------------------------
    def _configure_monitor(self, k: int) -> None:
        """Reset, identify, configure and calibrate the monitor of channel k (raises OSError,
        LookupError)."""
        address = self.wiring[k][0]
        configure_monitor(lambda reg: self._read_reg(address, reg),
                          lambda reg, value: self._write_reg(address, reg, value),
                          address, self.monitor, self.setup)

    def _configure_dac(self, address: int) -> None:
        """Zero the DAC's outputs and make its EEPROM power up at zero (raises OSError,
        LookupError)."""
        configure_dac(self._bus, address, self.dac_gain, lambda: self._write_dac(address))

    def _isolate(self, k: int, fault: ChannelFault, reason: str) -> None:
        self._isolated[k] = Isolation(fault, reason)
        self._codes[k] = 0

    def _isolation_reasons(self) -> str:
        return '; '.join(sorted({str(i) for i in self._isolated if i is not None}))

    def _bring_up(self, channels: Sequence[int]) -> None:
        """Configure the chips of ``channels``; isolate those whose chips fail."""
        dacs = sorted({self.wiring[k][1] for k in channels})
        for address in dacs:
            try:
                self._configure_dac(address)
            except OSError as exc:
                self._guard(exc, f'MCP4728 0x{address:02x}')
                for k in self._dac_channels(address):
                    self._isolate(k, ChannelFault.DAC_SILENT,
                                  f'MCP4728 0x{address:02x} not acknowledging ({exc})')
            except LookupError as exc:
                for k in self._dac_channels(address):
                    self._isolate(k, ChannelFault.DAC_MISMATCH, str(exc))
        for k in channels:
            if self._isolated[k] is not None and self._isolated[k].on_dac:
                continue
            try:
                self._configure_monitor(k)
                if self._isolated[k] is not None:
                    # revived: its source takes the current last commanded again
                    self._isolated[k] = None
                    if not self._shorted[k]:
                        self._codes[k] = int(round(self._commanded[k] / self.current_step))
            except OSError as exc:
                self._guard(exc, f'monitor 0x{self.wiring[k][0]:02x}')
                self._isolate(k, ChannelFault.MONITOR_SILENT,
                              f'monitor 0x{self.wiring[k][0]:02x} not acknowledging ({exc})')
            except LookupError as exc:
                self._isolate(k, ChannelFault.MONITOR_MISMATCH, str(exc))
        for k in channels:
            if self._isolated[k] is not None and not self._isolated[k].on_dac:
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
        self._isolated = [None] * self.channel_count
        self._link_error = ''
        self._opened = True
        try:
            self._bring_up(range(self.channel_count))
        except BackendError:
            self.close()
            raise
        if all(self._isolated):
            reasons = self._isolation_reasons()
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
            if all(self._isolated[k] is not None and self._isolated[k].on_dac for k in members):
                continue
            try:
                self._write_dac(address)
            except OSError as exc:
                self._guard(exc, f'MCP4728 0x{address:02x}')
                for k in members:
                    self._isolate(k, ChannelFault.DAC_SILENT,
                                  f'MCP4728 0x{address:02x} not acknowledging ({exc})')
        self._check_alive()

    def _check_alive(self) -> None:
        if all(self._isolated):
            reasons = self._isolation_reasons()
            self._link_error = f'no chip answers: {reasons}'
            raise BackendError(f'I2C bus {self.bus_name!r}: no channel answers: {reasons}')

    def _hardware_time(self) -> float:
        """Time [s] of the hardware: the emulated rig's, else the monotonic clock."""
        return float(self.rig.time) if self.rig is not None else time.monotonic()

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
                self._isolate(k, ChannelFault.MONITOR_SILENT,
                              f'monitor 0x{address:02x} not acknowledging ({exc})')
                self._zero_channel(k)
                continue
            if self.monitor == 'ina219':
                bus >>= 3                                             # BD12..BD0
            voltage[k] = bus * self.setup.bus_lsb
            current[k] = s16(raw_current) * self.setup.current_lsb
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

    @property
    def isolations(self) -> tuple[Isolation | None, ...]:
        """Per channel: why the backend holds it at zero (an :class:`Isolation`: the chip
        fault and its reason), or None while it is live. A latched short is not an isolation
        (:meth:`reset_faults`)."""
        return tuple(self._isolated)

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
