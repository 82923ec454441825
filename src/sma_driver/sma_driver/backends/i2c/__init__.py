"""The ``i2c`` backend (:class:`I2cBackend`): one module per chip and the channel faults.

:mod:`.backend` (the backend), :mod:`.ina` (INA219/INA226 monitors), :mod:`.mcp4728` (the DAC),
:mod:`.faults` (:class:`ChannelFault`, :class:`Isolation`). See ``sma_driver/I2C.md``.
"""

from __future__ import annotations

from .backend import DEBOUNCE, DEFAULTS, I2cBackend
from .faults import ChannelFault, Isolation
from .ina import MONITORS, MonitorSetup, calibration_value, nice_current_lsb
from .mcp4728 import DAC_FULL_CODE, MCP4728_VREF

__all__ = ['ChannelFault', 'DAC_FULL_CODE', 'DEBOUNCE', 'DEFAULTS', 'I2cBackend', 'Isolation',
           'MCP4728_VREF', 'MONITORS', 'MonitorSetup', 'calibration_value', 'nice_current_lsb']
