"""Exceptions of sma_driver; each subclasses a built-in, so callers can catch the built-in.

The backend errors (``BackendError``, ``BackendUnavailable``, ``CommandRejected``) are the
hardware interface's (:mod:`sma_hardware_interface.errors`); they are still found here for one
release, with a ``DeprecationWarning``.
"""

from __future__ import annotations

import warnings
from typing import Any

from sma_hardware_interface.errors import BackendConfigError

__all__ = ['DriverConfigError', 'SafetyTrip']


class DriverConfigError(BackendConfigError):
    """A driver parameter, the robot description's ``driver`` block, or the parameters of one
    of the driver's backends are invalid (a ``BackendConfigError``, a ``ValueError``)."""


class SafetyTrip(RuntimeError):
    """A guard tripped a channel (overheat, on-time); latched until an explicit reset."""


_MOVED = ('BackendError', 'BackendUnavailable', 'CommandRejected')


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        warnings.warn(f'sma_driver.errors.{name} is deprecated: import it from '
                      f'sma_hardware_interface.errors', DeprecationWarning, stacklevel=2)
        from sma_hardware_interface import errors
        return getattr(errors, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
