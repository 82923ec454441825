"""The contract between the driver and the hardware (pure Python: numpy, no ROS).

* :mod:`.backend` -- the :class:`Backend` protocol every backend satisfies (open, set
  currents, sample, health, close), its value types :class:`Sample`, :class:`Health`,
  :class:`HealthLevel`, and :class:`EmulatedI2cBus`.
* :mod:`.errors` -- :class:`BackendError`, :class:`BackendUnavailable`,
  :class:`BackendConfigError`, :class:`CommandRejected`.
* :mod:`.registry` -- backends and emulated I2C buses by name, through entry points
  (``sim`` from sma_sim_hw, ``serial`` and ``i2c`` from sma_driver).
* :mod:`.board_protocol` -- the serial current-source board's byte protocol (``PROTOCOL.md``),
  shared by the driver's serial backend, the board emulator and the firmware's tests.
"""

from __future__ import annotations

from .backend import Backend, EmulatedI2cBus, Health, HealthLevel, Sample, reset_faults
from .errors import BackendConfigError, BackendError, BackendUnavailable, CommandRejected
from .registry import (BACKEND_GROUP, I2C_BUS_GROUP, backend_class, backend_names,
                       create_backend, i2c_bus_factory, i2c_bus_names, register_backend,
                       register_i2c_bus)

__all__ = ['BACKEND_GROUP', 'Backend', 'BackendConfigError', 'BackendError',
           'BackendUnavailable', 'CommandRejected', 'EmulatedI2cBus', 'Health', 'HealthLevel',
           'I2C_BUS_GROUP', 'Sample', 'backend_class', 'backend_names', 'create_backend',
           'i2c_bus_factory', 'i2c_bus_names', 'register_backend', 'register_i2c_bus',
           'reset_faults']
