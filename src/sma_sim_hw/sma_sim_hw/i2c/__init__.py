"""Register-level emulators of the I2C chips of the SMA driver hardware, backed by the physics.

``Ina219``/``Ina226`` current monitors, the ``Mcp4728`` quad DAC, an ``EmulatedBus`` with the
``smbus2.SMBus`` method signatures (and a ``BusClock`` for simulated time), and ``I2cRig``: a
robot's chips, current sources and wire physics wired together. See ``sma_driver/I2C.md`` for
the hardware these emulate.
"""

from __future__ import annotations

from .bus import BusClock, EmulatedBus
from .device import I2cDevice, nack
from .errors import I2cConfigError
from .ina import Ina219, Ina226, InaMonitor
from .mcp4728 import DacChannel, Mcp4728
from .rig import ChannelWiring, I2cRig, default_wiring

__all__ = [
    'BusClock', 'ChannelWiring', 'DacChannel', 'EmulatedBus', 'I2cConfigError', 'I2cDevice',
    'I2cRig', 'Ina219', 'Ina226', 'InaMonitor', 'Mcp4728', 'default_wiring', 'nack',
]
