"""Hardware backends of the driver, selected by name (the node's read-only ``backend`` parameter).

:data:`BACKENDS` maps a name to the dotted path of its class; :func:`backend_class` imports the
module only when that backend is selected, so a missing optional library (pyserial, smbus2)
never affects the other backends. Every class satisfies :class:`.base.Backend` and is
constructed as ``Cls(description, **backend_params)``.

| name | class | needs |
|---|---|---|
| ``sim`` | :class:`sma_driver.backends.sim.SimBackend` | sma_sim_hw |
| ``serial`` | :class:`sma_driver.backends.serial.SerialBackend` | pyserial |
| ``i2c`` | :class:`sma_driver.backends.i2c.I2cBackend` | smbus2 |
"""

from __future__ import annotations

import importlib
from typing import Any

from ..errors import BackendUnavailable
from .base import Backend, Health, HealthLevel, Sample

BACKENDS: dict[str, str] = {
    'sim': 'sma_driver.backends.sim:SimBackend',
    'serial': 'sma_driver.backends.serial:SerialBackend',
    'i2c': 'sma_driver.backends.i2c:I2cBackend',
}

# The constructor keyword arguments each backend takes from the node's parameters.
BACKEND_PARAMS: dict[str, tuple[str, ...]] = {
    'sim': ('physics_rate', 'seed', 'physics_mode', 'command_latency', 'measurement_latency',
            'jitter', 'sample_loss'),
    'serial': ('port', 'baudrate'),
    'i2c': ('bus', 'monitor'),
}


def backend_class(name: str) -> type:
    """The backend class registered as ``name``, imported now.

    Raises
    ------
    KeyError
        If no backend is registered as ``name`` (the message lists the known ones).
    BackendUnavailable
        If its module, or a library it needs, cannot be imported.
    """
    if name not in BACKENDS:
        raise KeyError(f'unknown backend {name!r}; known: {sorted(BACKENDS)}')
    module_name, _, class_name = BACKENDS[name].partition(':')
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise BackendUnavailable(
            f'backend {name!r} is not available: {exc} (install what it needs, see '
            f'sma_driver README)') from exc
    try:
        return getattr(module, class_name)
    except AttributeError as exc:
        raise BackendUnavailable(
            f'backend {name!r}: module {module_name!r} has no class {class_name!r}') from exc


def create_backend(name: str, description: Any, **params: Any) -> Backend:
    """Construct the backend ``name`` for ``description`` with its ``params``."""
    return backend_class(name)(description, **params)


__all__ = ['BACKENDS', 'BACKEND_PARAMS', 'Backend', 'Health', 'HealthLevel', 'Sample',
           'backend_class', 'create_backend']
