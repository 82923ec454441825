"""Backends and emulated I2C buses by name, found through entry points.

A package provides a backend by registering its class in the entry-point group
:data:`BACKEND_GROUP` (in its ``setup.py``)::

    entry_points={'sma_hardware_interface.backends': ['sim = sma_sim_hw.sim_backend:SimBackend']}

so the driver finds ``backend:=sim`` when the simulator is installed, and never imports it
otherwise. The shipped providers: ``serial`` and ``i2c`` (sma_driver), ``sim`` (sma_sim_hw).
Emulated I2C buses (``bus:=emulated`` of the ``i2c`` backend) are registered the same way in
:data:`I2C_BUS_GROUP` (a factory returning an
:class:`~sma_hardware_interface.backend.EmulatedI2cBus`). A module is imported only when its
name is selected, so a missing optional library (pyserial, smbus2) never affects the others.
:func:`register_backend` adds one at run time (tests, plugins without packaging).
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points
from typing import Any, Callable

from .errors import BackendUnavailable

__all__ = ['BACKEND_GROUP', 'I2C_BUS_GROUP', 'PROVIDERS', 'backend_class', 'backend_names',
           'create_backend', 'i2c_bus_factory', 'i2c_bus_names', 'register_backend',
           'register_i2c_bus', 'registered']

BACKEND_GROUP = 'sma_hardware_interface.backends'
I2C_BUS_GROUP = 'sma_hardware_interface.i2c_buses'
#: The package that ships each documented name (named when the name is not installed).
PROVIDERS: dict[str, str] = {'sim': 'sma_sim_hw', 'serial': 'sma_driver', 'i2c': 'sma_driver',
                             'emulated': 'sma_sim_hw'}

_ADDED: dict[str, dict[str, str]] = {BACKEND_GROUP: {}, I2C_BUS_GROUP: {}}


def registered(group: str) -> dict[str, str]:
    """``{name: 'module:attribute'}`` of ``group``: its entry points, then what
    :func:`register_backend` / :func:`register_i2c_bus` added (which win)."""
    found = {ep.name: ep.value for ep in entry_points(group=group)}
    found.update(_ADDED.get(group, {}))
    return found


def register_backend(name: str, target: str) -> None:
    """Register the backend class ``target`` (``'module:Class'``) as ``name``."""
    _ADDED[BACKEND_GROUP][name] = target


def register_i2c_bus(name: str, target: str) -> None:
    """Register the emulated-bus factory ``target`` (``'module:function'``) as ``name``."""
    _ADDED[I2C_BUS_GROUP][name] = target


def backend_names() -> tuple[str, ...]:
    """Names of the installed backends, sorted."""
    return tuple(sorted(registered(BACKEND_GROUP)))


def i2c_bus_names() -> tuple[str, ...]:
    """Names of the installed emulated I2C buses, sorted."""
    return tuple(sorted(registered(I2C_BUS_GROUP)))


def _load(group: str, kind: str, name: str) -> Any:
    targets = registered(group)
    if name not in targets:
        if name in PROVIDERS:
            raise BackendUnavailable(
                f'{kind} {name!r} is not installed: it comes with package {PROVIDERS[name]!r} '
                f'(installed: {sorted(targets)})')
        raise KeyError(f'unknown {kind} {name!r}; known: {sorted(targets)}')
    module_name, _, attribute = targets[name].partition(':')
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise BackendUnavailable(
            f'{kind} {name!r} is not available: {exc} (install what it needs, see the '
            f'sma_driver README)') from exc
    try:
        return getattr(module, attribute)
    except AttributeError as exc:
        raise BackendUnavailable(
            f'{kind} {name!r}: module {module_name!r} has no attribute {attribute!r}') from exc


def backend_class(name: str) -> type:
    """The backend class registered as ``name``, imported now.

    Raises
    ------
    KeyError
        If no backend is registered as ``name`` and it is none of the documented ones (the
        message lists the installed ones).
    BackendUnavailable
        If a documented backend's package is not installed, or its module, or a library it
        needs, cannot be imported.
    """
    return _load(BACKEND_GROUP, 'backend', name)


def create_backend(name: str, description: Any, **params: Any) -> Any:
    """Construct the backend ``name`` for ``description`` with its ``params``."""
    return backend_class(name)(description, **params)


def i2c_bus_factory(name: str) -> Callable[..., Any]:
    """The factory of the emulated I2C bus registered as ``name`` (errors as
    :func:`backend_class`)."""
    return _load(I2C_BUS_GROUP, 'emulated I2C bus', name)
