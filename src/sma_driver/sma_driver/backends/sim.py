"""Deprecated: the sim backend moved to :mod:`sma_sim_hw.sim_backend` (registered as ``sim``
by sma_sim_hw, so that the driver does not need the simulator).

``SimBackend`` (and the module's other names) are still found here for one release, with a
``DeprecationWarning``, when sma_sim_hw is installed; it is imported on first use only.
"""

from __future__ import annotations

import importlib
import warnings
from typing import Any


def __getattr__(name: str) -> Any:
    if name.startswith('__'):
        raise AttributeError(name)
    warnings.warn('sma_driver.backends.sim is deprecated: use sma_sim_hw.sim_backend (or the '
                  "registry: sma_hardware_interface.backend_class('sim'))",
                  DeprecationWarning, stacklevel=2)
    return getattr(importlib.import_module('sma_sim_hw.sim_backend'), name)
