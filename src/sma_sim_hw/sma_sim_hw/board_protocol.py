"""Deprecated: the board's byte protocol moved to :mod:`sma_hardware_interface.board_protocol`
(the board's contract, shared by the driver, the emulator and the firmware's tests).

This module re-exports it for one release and warns (``DeprecationWarning``) when imported.
"""

from __future__ import annotations

import warnings

from sma_hardware_interface.board_protocol import *  # noqa: F401,F403
from sma_hardware_interface.board_protocol import __all__  # noqa: F401

warnings.warn('sma_sim_hw.board_protocol is deprecated: import sma_hardware_interface.'
              'board_protocol', DeprecationWarning, stacklevel=2)
