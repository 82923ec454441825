"""Deprecated: the backend interface moved to :mod:`sma_hardware_interface.backend`.

This module re-exports it for one release and warns (``DeprecationWarning``) when imported.
"""

from __future__ import annotations

import warnings

from sma_hardware_interface.backend import (Backend, Health, HealthLevel, Sample,  # noqa: F401
                                            reset_faults)

warnings.warn('sma_driver.backends.base is deprecated: import from sma_hardware_interface',
              DeprecationWarning, stacklevel=2)
