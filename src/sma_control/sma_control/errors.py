"""Exceptions of sma_control; each subclasses a built-in so callers can catch the standard type."""

from __future__ import annotations

import math
from typing import Any, Iterable

__all__ = ['ControlError', 'ControlConfigError', 'SetpointError', 'CalibrationError',
           'IdentificationError', 'ScheduleError', 'require_non_negative']


class ControlError(Exception):
    """Base class of every sma_control error."""


class ControlConfigError(ControlError, ValueError):
    """A control parameter (gain, limit, pre-heat number, file) is invalid."""


class SetpointError(ControlError, ValueError):
    """A setpoint names an unknown section or wire, or is NaN/inf."""


class CalibrationError(ControlError, ValueError):
    """A calibration run or calibration file is unusable."""


class IdentificationError(ControlError, ValueError):
    """A step response cannot be fitted with a first-order-plus-dead-time model."""


class ScheduleError(ControlError, ValueError):
    """A feed-forward target or activation schedule is impossible."""


def require_non_negative(config: Any, block: str, names: Iterable[str]) -> None:
    """Raise :class:`ControlConfigError` naming ``block.name`` unless each of ``config``'s
    fields ``names`` is a finite number >= 0."""
    for name in names:
        v = getattr(config, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
            raise ControlConfigError(f'{block}.{name} must be a number >= 0, got {v!r}')
