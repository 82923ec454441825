"""Why the I2C backend holds a channel at zero: a fault of one of its chips, as a value.

A channel is *isolated* when its DAC or its monitor does not answer or is not the chip
expected; the backend then holds its current at zero and tries to revive it every
``retry_samples`` samples. What is revived, and how, depends on :class:`ChannelFault` (a
channel whose DAC is gone is not probed through its monitor, and stays isolated until the DAC
answers), never on the wording of the message, which is :attr:`Isolation.reason`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

__all__ = ['ChannelFault', 'Isolation']


class ChannelFault(Enum):
    """The chip fault that isolates a channel."""

    #: the channel's MCP4728 does not acknowledge
    DAC_SILENT = 'dac_silent'
    #: a chip answers at the DAC's address but is not the MCP4728 expected (or its EEPROM
    #: cannot be made to start at zero)
    DAC_MISMATCH = 'dac_mismatch'
    #: the channel's INA monitor does not acknowledge
    MONITOR_SILENT = 'monitor_silent'
    #: a chip answers at the monitor's address but is not the INA expected, or does not keep
    #: its settings
    MONITOR_MISMATCH = 'monitor_mismatch'

    @property
    def on_dac(self) -> bool:
        """True for a fault of the channel's DAC (shared by its four channels)."""
        return self in (ChannelFault.DAC_SILENT, ChannelFault.DAC_MISMATCH)


@dataclass(frozen=True)
class Isolation:
    """An isolated channel: its :class:`ChannelFault` and the reason reported (health
    messages, the ``BackendError`` when no channel answers)."""

    fault: ChannelFault
    reason: str

    @property
    def on_dac(self) -> bool:
        """True when the channel's DAC is at fault."""
        return self.fault.on_dac

    def __str__(self) -> str:
        return self.reason
