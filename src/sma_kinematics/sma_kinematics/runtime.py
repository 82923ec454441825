"""Deprecated: the process plumbing moved to :mod:`sma_common` (signals, executors, real-time
scheduling, run_node).

This module re-exports it for one release and warns (``DeprecationWarning``) when imported;
import from ``sma_common`` instead.
"""

from __future__ import annotations

import warnings

from sma_common.executors import (EXECUTORS, SPIN_TIMEOUT, make_executor,  # noqa: F401
                                  spin_until_stopped)
from sma_common.process import init_ros, run_node  # noqa: F401
from sma_common.realtime import (SWITCH_INTERVAL, THREAD_PRIORITY_RANGE,  # noqa: F401
                                 check_thread_priority, freeze_heap, set_thread_priority)
from sma_common.signals import StopSignals  # noqa: F401

warnings.warn('sma_kinematics.runtime is deprecated: import from sma_common',
              DeprecationWarning, stacklevel=2)
