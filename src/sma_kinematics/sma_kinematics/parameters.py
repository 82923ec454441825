"""Deprecated: the parameter helpers moved to :mod:`sma_common.parameters`.

This module re-exports them for one release and warns (``DeprecationWarning``) when imported;
import from ``sma_common.parameters`` instead.
"""

from __future__ import annotations

import warnings

from sma_common.parameters import (HARDWARE_ID_TEXT, declare, descriptor,  # noqa: F401
                                   integers_as_doubles, robot_hardware_id, status_name)

warnings.warn('sma_kinematics.parameters is deprecated: import from sma_common.parameters',
              DeprecationWarning, stacklevel=2)
