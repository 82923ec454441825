"""Register-level INA219/INA226/MCP4728 emulators and an emulated bus (see :mod:`.i2c`).

This module is the stable import path; the implementation lives in the :mod:`sma_sim_hw.i2c`
subpackage, one module per chip plus the bus and the physics-backed rig.
"""

from __future__ import annotations

from .i2c import (BusClock, ChannelWiring, DacChannel, EmulatedBus, I2cConfigError, I2cDevice,
                  I2cRig, Ina219, Ina226, InaMonitor, Mcp4728, default_wiring, nack)

__all__ = [
    'BusClock', 'ChannelWiring', 'DacChannel', 'EmulatedBus', 'I2cConfigError', 'I2cDevice',
    'I2cRig', 'Ina219', 'Ina226', 'InaMonitor', 'Mcp4728', 'default_wiring', 'nack',
]
