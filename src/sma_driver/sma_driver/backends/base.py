"""The interface every hardware backend of the driver implements.

A backend only opens, reads and writes: it knows nothing of ROS, topics or safety policy. The
driver node applies the hard limits, the watchdog and the guards before a command reaches
:meth:`Backend.set_currents`, and calls :meth:`Backend.sample` at its publishing rate.
Backends may raise :class:`sma_driver.errors.BackendError` (or a subclass) from any method when
the hardware misbehaves; the node then reports it, keeps the currents safe and reconnects.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray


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
