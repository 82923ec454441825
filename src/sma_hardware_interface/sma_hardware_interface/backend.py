"""The interface every hardware backend of the driver implements.

A backend only opens, reads and writes: it knows nothing of ROS, topics or safety policy. The
driver node applies the hard limits, the watchdog and the guards before a command reaches
:meth:`Backend.set_currents`, and calls :meth:`Backend.sample` at its publishing rate.
Backends may raise :class:`sma_hardware_interface.errors.BackendError` (or a subclass) from any
method when the hardware misbehaves; the node then reports it, keeps the currents safe and
reconnects. A backend is constructed as ``Cls(description, **params)`` and registered under a
name (:mod:`sma_hardware_interface.registry`).

:class:`EmulatedI2cBus` is the interface of an I2C bus emulator (the chips on the robot's
physics) that the I2C backend opens instead of a real bus.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

__all__ = ['Backend', 'EmulatedI2cBus', 'Health', 'HealthLevel', 'Sample', 'reset_faults']


class HealthLevel(IntEnum):
    """Severity, numerically equal to diagnostic_msgs/DiagnosticStatus levels."""

    OK = 0
    WARN = 1
    ERROR = 2


@dataclass(frozen=True)
class Sample:
    """One reading of every channel, in robot-description order.

    Attributes
    ----------
    resistance : (n,) float array
        Measured wire resistance [Ω]; NaN where no current flows to measure it.
    current : (n,) float array
        Measured current [A].
    voltage : (n,) float array
        Measured voltage across the wire [V].
    hardware_time : float
        The hardware's own clock at the sample [s], or NaN if it has none.
    lost : bool
        True when the reading did not arrive (lost on the link): the arrays repeat the last
        reading, and the driver publishes nothing for it.
    """

    resistance: NDArray[np.float64]
    current: NDArray[np.float64]
    voltage: NDArray[np.float64]
    hardware_time: float = float('nan')
    lost: bool = False


@dataclass(frozen=True)
class Health:
    """Backend health: overall level, a message, and per-channel levels and messages.

    ``channel_cut[k]`` is true when the backend itself holds channel k at zero current
    (a chip that does not answer, a latched wire fault): the missing current is then
    explained, and the node does not report it as an open circuit of its own. An empty
    tuple means no channel is cut.
    """

    level: HealthLevel
    message: str
    channel_levels: tuple[HealthLevel, ...] = ()
    channel_messages: tuple[str, ...] = ()
    channel_cut: tuple[bool, ...] = ()


@runtime_checkable
class Backend(Protocol):
    """A set of current-source channels with resistance sensing."""

    channel_count: int

    def open(self) -> None:
        """Connect to the hardware and bring every channel to zero current."""

    def set_currents(self, currents: NDArray[np.float64]) -> None:
        """Apply ``currents`` [A], shape (channel_count,), already limited by the driver."""

    def sample(self) -> Sample:
        """Read every channel now."""

    def health(self) -> Health:
        """Current health of the link and of each channel."""

    def close(self) -> None:
        """Bring every channel to zero current and release the hardware (idempotent)."""


@runtime_checkable
class EmulatedI2cBus(Protocol):
    """Chip emulators behind an ``smbus2.SMBus``-like :attr:`bus`, on a robot's physics.

    Made by a factory registered in :data:`~sma_hardware_interface.registry.I2C_BUS_GROUP` as
    ``factory(description, *, monitor, wiring, shunt_resistance, transconductance,
    compliance_voltage, seed)``, where ``wiring`` holds one ``(wire_id, monitor_address,
    dac_address, dac_channel)`` per channel in description order.
    """

    #: the SMBus-like bus (``open``, ``close`` and smbus2's transfer methods)
    bus: Any

    @property
    def time(self) -> float:
        """Time [s] of the emulated hardware."""

    def start(self) -> None:
        """Run the physics behind the chips (idempotent)."""

    def stop(self) -> None:
        """Stop the physics; the emulated robot keeps its state until the next start."""


def reset_faults(backend: object) -> list[str]:
    """Clear the wire faults a backend latched (its optional ``reset_faults()``), if any.

    Returns
    -------
    list of str
        What was cleared (one text per channel), as the backend reports it; empty for a
        backend that latches nothing.
    """
    method = getattr(backend, 'reset_faults', None)
    return list(method()) if callable(method) else []
