"""Exceptions of sma_kinematics; each subclasses a built-in so callers can catch the built-in.

``RobotDescriptionError`` moved to :mod:`sma_description.errors`; the name is still found here
for one release (with a ``DeprecationWarning``).
"""

from __future__ import annotations

import warnings
from typing import Any

__all__ = ['UnreachableError', 'ConfigurationError', 'InconsistentStrainsError', 'DesignError']


class UnreachableError(ValueError):
    """An inverse-kinematics target lies outside the reachable set (never answered wrongly)."""


class ConfigurationError(ValueError):
    """A configuration (arcs), strain vector or geometric argument is malformed or non-finite."""


class InconsistentStrainsError(ValueError):
    """Wire strains that no constant-curvature configuration of the section can produce."""


class DesignError(ValueError):
    """Physically impossible inputs of the design calculator (the message quotes the value)."""


def __getattr__(name: str) -> Any:
    if name == 'RobotDescriptionError':
        warnings.warn('sma_kinematics.errors.RobotDescriptionError is deprecated: import it '
                      'from sma_description', DeprecationWarning, stacklevel=2)
        from sma_description.errors import RobotDescriptionError
        return RobotDescriptionError
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
