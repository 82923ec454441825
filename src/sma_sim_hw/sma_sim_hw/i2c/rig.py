"""The I2C hardware of a robot, emulated chip by chip and backed by the wire physics.

Per wire (channel k, in robot-description order)::

    MCP4728 V_OUT --> voltage-controlled current source (I = g * V_dac, g [A/V] = 1 / R_sense)
                      --> R_shunt --> INA IN+ / IN- (and VBUS on the INA226) --> SMA wire --> GND

so the monitor's shunt voltage is I * R_shunt and its bus voltage is the voltage across the wire,
I * R_wire. The source saturates at its compliance voltage: I = min(g V_dac, V_c / (R_wire +
R_shunt)). An open wire therefore reads zero current at the full compliance voltage; a shorted
wire reads the commanded current at zero bus voltage (and no current heats the wire).

Default addresses: monitor of wire k at 0x40 + k; DAC (0x60 + k // 4), channel k % 4.

Time is passed in (:meth:`I2cRig.advance`). For a live backend the rig can also follow a clock:
:meth:`I2cRig.start` runs the physics in real time on a thread and syncs it before every bus
transfer, so each register read sees the state of the wire at the moment of the read.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Protocol, Sequence

import numpy as np
from numpy.typing import NDArray

from .bus import EmulatedBus
from .errors import I2cConfigError
from .ina import INA_ADDRESSES, Ina219, Ina226, InaMonitor
from .mcp4728 import CHANNELS, MCP4728_ADDRESSES, Mcp4728

MONITORS = {'ina219': Ina219, 'ina226': Ina226}


class Physics(Protocol):
    """What the rig needs of the robot physics (``sma_sim_hw.robot_sim.RobotSim`` has it)."""

    wire_ids: Sequence[str]

    def step(self, currents: NDArray[np.float64], dt: float) -> None:
        """Apply ``currents`` [A] for ``dt`` [s]."""

    def truth(self) -> Any:
        """State with a ``resistance`` [Ω] array (inf or NaN for a broken wire)."""


@dataclass(frozen=True)
class ChannelWiring:
    """Where one wire's chips sit on the bus."""

    wire_id: str
    monitor_address: int
    dac_address: int
    dac_channel: int


def default_wiring(wire_ids: Sequence[str], monitor_addresses: Sequence[int] | None = None,
                   dac_addresses: Sequence[int] | None = None) -> tuple[ChannelWiring, ...]:
    """Wiring of ``wire_ids``: monitors 0x40 + k, DACs ``dac_addresses[k // 4]`` channel k % 4.

    Raises
    ------
    I2cConfigError
        When there are more wires than addresses, or an address is out of range or repeated.
    """
    n = len(wire_ids)
    monitors = list(monitor_addresses) if monitor_addresses is not None else [
        0x40 + k for k in range(n)]
    n_dacs = -(-n // CHANNELS)
    dacs = list(dac_addresses) if dac_addresses is not None else [
        0x60 + k for k in range(n_dacs)]
    if len(monitors) != n:
        raise I2cConfigError(f'{n} wires need {n} monitor addresses, got {monitors!r}')
    if len(dacs) < n_dacs:
        raise I2cConfigError(f'{n} wires need {n_dacs} MCP4728 addresses, got {dacs!r}')
    for a in monitors:
        if a not in INA_ADDRESSES:
            raise I2cConfigError(f'monitor address must be in 0x40..0x4F, got {a!r}')
    for a in dacs:
        if a not in MCP4728_ADDRESSES:
            raise I2cConfigError(f'MCP4728 address must be in 0x60..0x67, got {a!r}')
    if len(set(monitors)) != len(monitors) or len(set(dacs)) != len(dacs):
        raise I2cConfigError(f'addresses must be distinct, got {monitors!r} and {dacs!r}')
    return tuple(ChannelWiring(w, monitors[k], dacs[k // CHANNELS], k % CHANNELS)
                 for k, w in enumerate(wire_ids))


class I2cRig:
    """Chips, current sources and wire physics of one robot on an emulated bus.

    Parameters
    ----------
    description : RobotDescription
        The robot (wire ids and order).
    physics : Physics, optional
        The wire and backbone physics; by default ``RobotSim(description, seed=seed)``.
    monitor : {'ina226', 'ina219'}
        The monitor chip on every channel.
    wiring : sequence of ChannelWiring, optional
        Addresses; by default :func:`default_wiring`.
    shunt_resistance : float
        R_shunt [Ω].
    transconductance : float
        g [A/V] of the voltage-controlled current sources.
    compliance_voltage : float
        Supply headroom of the sources [V]: the largest voltage they drive across shunt + wire.
    vdd : float
        MCP4728 supply [V].
    seed : int
        Seed of the physics and of each monitor's ADC noise (offset by channel).
    noise_lsb : float
        Monitor ADC noise per sample [LSB].
    max_step : float
        Longest physics step [s].
    sync_resolution : float
        In real-time mode, the bus advances the physics before a transfer only when at least
        this much time [s] has passed (bursts of register reads see one state).
    """

    def __init__(self, description: Any, *, physics: Physics | None = None,
                 monitor: str = 'ina226', wiring: Sequence[ChannelWiring] | None = None,
                 shunt_resistance: float = 0.05, transconductance: float = 0.5,
                 compliance_voltage: float = 12.0, vdd: float = 5.0, seed: int = 0,
                 noise_lsb: float = 0.5, max_step: float = 10e-3,
                 sync_resolution: float = 1e-3):
        if monitor not in MONITORS:
            raise I2cConfigError(f'monitor must be one of {sorted(MONITORS)}, got {monitor!r}')
        for name, value in (('shunt_resistance', shunt_resistance),
                            ('transconductance', transconductance),
                            ('compliance_voltage', compliance_voltage),
                            ('max_step', max_step)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise I2cConfigError(f'{name} must be a finite number > 0, got {value!r}')
        if physics is None:
            from sma_sim_hw.robot_sim import RobotSim
            physics = RobotSim(description, seed=seed)
        self.description = description
        self.physics = physics
        self.wire_ids = tuple(description.wire_ids)
        self.wiring = tuple(wiring) if wiring is not None else default_wiring(self.wire_ids)
        if [c.wire_id for c in self.wiring] != list(self.wire_ids):
            raise I2cConfigError(f'wiring must list the wires {self.wire_ids!r} in order')
        self.shunt_resistance = float(shunt_resistance)
        self.transconductance = float(transconductance)
        self.compliance_voltage = float(compliance_voltage)
        self.max_step = float(max_step)
        self.sync_resolution = float(sync_resolution)
        cls = MONITORS[monitor]
        self.monitors: tuple[InaMonitor, ...] = tuple(
            cls(c.monitor_address, seed=seed * 1009 + k + 1, noise_lsb=noise_lsb)
            for k, c in enumerate(self.wiring))
        self.dacs: dict[int, Mcp4728] = {}
        for c in self.wiring:
            if c.dac_address not in self.dacs:
                self.dacs[c.dac_address] = Mcp4728(c.dac_address, vdd=vdd)
        self.lock = threading.RLock()
        self.bus = EmulatedBus([*self.monitors, *self.dacs.values()], lock=self.lock)
        self.time = 0.0
        n = len(self.wire_ids)
        self._open = np.zeros(n, dtype=bool)
        self._short = np.zeros(n, dtype=bool)
        self._resistance = self._true_resistance()
        self._clock: Callable[[], float] | None = None
        self._clock_origin = 0.0
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    # faults ---------------------------------------------------------------------------------
    def _index(self, wire_id: str) -> int:
        if wire_id not in self.wire_ids:
            raise KeyError(f'no wire {wire_id!r}; wires are {self.wire_ids!r}')
        return self.wire_ids.index(wire_id)

    def open_wire(self, wire_id: str, on: bool = True) -> None:
        """Disconnect (or reconnect) ``wire_id``: zero current at the full compliance voltage."""
        with self.lock:
            self._open[self._index(wire_id)] = on

    def short_wire(self, wire_id: str, on: bool = True) -> None:
        """Short (or un-short) ``wire_id`` at the monitor: current flows, zero bus voltage."""
        with self.lock:
            self._short[self._index(wire_id)] = on

    # electrical -----------------------------------------------------------------------------
    def _true_resistance(self) -> NDArray[np.float64]:
        return np.asarray(self.physics.truth().resistance, dtype=float).copy()

    def dac_voltages(self) -> NDArray[np.float64]:
        """V_OUT [V] of the DAC channel of every wire."""
        return np.array([self.dacs[c.dac_address].output_voltage(c.dac_channel)
                         for c in self.wiring])

    def electrical(self) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                  NDArray[np.float64]]:
        """(source current [A], current through the wire [A], bus voltage [V]) per channel."""
        setpoint = np.maximum(self.transconductance * self.dac_voltages(), 0.0)
        r_wire = np.where(self._short, 0.0, self._resistance)
        broken = self._open | ~np.isfinite(r_wire)
        r_safe = np.where(broken, 1.0, r_wire)
        limit = self.compliance_voltage / (r_safe + self.shunt_resistance)
        source = np.where(broken, 0.0, np.minimum(setpoint, limit))
        bus = np.where(broken, np.where(setpoint > 0.0, self.compliance_voltage, 0.0),
                       source * r_safe)
        through_wire = np.where(self._short, 0.0, source)
        return source, through_wire, bus

    # time -----------------------------------------------------------------------------------
    def advance(self, dt: float) -> None:
        """Run chips and physics for ``dt`` [s], in steps of at most ``max_step``."""
        if dt < 0.0 or not math.isfinite(dt):
            raise ValueError(f'dt must be finite and >= 0, got {dt!r}')
        with self.lock:
            while dt > 1e-12:
                h = min(dt, self.max_step)
                source, through_wire, bus = self.electrical()
                for k, chip in enumerate(self.monitors):
                    chip.set_inputs(source[k] * self.shunt_resistance, bus[k])
                    chip.advance(h)
                for dac in self.dacs.values():
                    dac.advance(h)
                self.physics.step(through_wire, h)
                self._resistance = self._true_resistance()
                self.time += h
                dt -= h

    def sync(self) -> None:
        """Advance to the clock's present time (real-time mode; no-op otherwise)."""
        if self._clock is None:
            return
        with self.lock:
            target = self._clock() - self._clock_origin
            if target - self.time >= self.sync_resolution:
                self.advance(target - self.time)

    def start(self, clock: Callable[[], float] = time.monotonic,
              period: float | None = 0.01) -> None:
        """Follow ``clock`` [s]: the bus syncs before each transfer, and a thread advances the
        physics every ``period`` [s] of wall time. ``period=None`` starts no thread: for a
        simulated clock (:class:`~sma_sim_hw.i2c.bus.BusClock`), which only moves with the
        bus and its owner's waits, so chips and physics are advanced at transfers only."""
        if self._clock is not None:
            return
        self._clock = clock
        self._clock_origin = clock() - self.time
        self.bus.before_transfer = self.sync
        if period is None:
            return
        self._stop.clear()

        def run() -> None:
            while not self._stop.wait(period):
                self.sync()

        self._thread = threading.Thread(target=run, name='i2c-rig-physics', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop following the clock (idempotent)."""
        if self._thread is not None:
            self._stop.set()
            self._thread.join(timeout=2.0)
            self._thread = None
        self.bus.before_transfer = None
        self._clock = None

    def truth(self) -> Any:
        """The physics' ground truth (thread-safe)."""
        with self.lock:
            return self.physics.truth()


def emulated_bus(description: Any, *, monitor: str,
                 wiring: Sequence[tuple[str, int, int, int]], shunt_resistance: float,
                 transconductance: float, compliance_voltage: float, seed: int) -> I2cRig:
    """The ``emulated`` I2C bus of the driver's ``i2c`` backend (``bus:=emulated``): an
    :class:`I2cRig` on the robot's physics with the backend's wiring and sources.

    Registered in the entry-point group ``sma_hardware_interface.i2c_buses`` (this package's
    ``setup.py``); satisfies :class:`sma_hardware_interface.EmulatedI2cBus`. ``wiring`` holds
    ``(wire_id, monitor_address, dac_address, dac_channel)`` per channel, in description order.
    """
    return I2cRig(description, monitor=monitor,
                  wiring=[ChannelWiring(*channel) for channel in wiring],
                  shunt_resistance=shunt_resistance, transconductance=transconductance,
                  compliance_voltage=compliance_voltage, seed=seed)
