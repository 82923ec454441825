"""Hardware backends of the driver, selected by name (the node's read-only ``backend`` parameter).

Backends are found through the registry of :mod:`sma_hardware_interface.registry` (entry
points): this package registers ``serial`` (:class:`sma_driver.backends.serial.SerialBackend`,
needs pyserial) and ``i2c`` (:class:`sma_driver.backends.i2c.I2cBackend`, needs smbus2, or an
emulated bus); sma_sim_hw registers ``sim`` (:class:`sma_sim_hw.sim_backend.SimBackend`). A
backend module is imported only when that backend is selected. Every class satisfies
:class:`sma_hardware_interface.Backend` and is constructed as ``Cls(description,
**backend_params)``.

:data:`BACKEND_PARAMS` says which of the node's parameters each backend takes.
"""

from __future__ import annotations

import warnings
from typing import Any

from sma_hardware_interface.registry import (BACKEND_GROUP, backend_class, backend_names,
                                             create_backend, registered)

# The constructor keyword arguments each backend takes from the node's parameters.
BACKEND_PARAMS: dict[str, tuple[str, ...]] = {
    'sim': ('physics_rate', 'seed', 'physics_mode', 'command_latency', 'measurement_latency',
            'jitter', 'sample_loss'),
    'serial': ('port', 'baudrate'),
    'i2c': ('bus', 'monitor'),
}

__all__ = ['BACKEND_PARAMS', 'backend_class', 'backend_names', 'create_backend']

_MOVED = {'Backend', 'Health', 'HealthLevel', 'Sample'}


def __getattr__(name: str) -> Any:
    if name == 'BACKENDS':
        warnings.warn('sma_driver.backends.BACKENDS is deprecated: use sma_hardware_interface.'
                      'registry.registered(BACKEND_GROUP)', DeprecationWarning, stacklevel=2)
        return registered(BACKEND_GROUP)
    if name in _MOVED:
        warnings.warn(f'sma_driver.backends.{name} is deprecated: import it from '
                      f'sma_hardware_interface', DeprecationWarning, stacklevel=2)
        import sma_hardware_interface
        return getattr(sma_hardware_interface, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
