"""Deprecated: the bag library moved to the package :mod:`sma_bag`.

``sma_bringup.bag`` and its modules (``sma_bringup.bag.reader``, ``.writer``, ...) are the
modules of ``sma_bag`` for one release; importing this package warns (``DeprecationWarning``).
The tools ``ros2 run sma_bringup record|play|recover|info`` are unchanged.
"""

from __future__ import annotations

import importlib
import sys
import warnings

import sma_bag
from sma_bag import *  # noqa: F401,F403
from sma_bag import __all__  # noqa: F401

warnings.warn('sma_bringup.bag is deprecated: import sma_bag', DeprecationWarning, stacklevel=2)

for _name in ('errors', 'info', 'metadata', 'msgdef', 'qos', 'reader', 'recovery', 'schedule',
              'selection', 'testing', 'writer'):
    sys.modules[f'{__name__}.{_name}'] = importlib.import_module(f'sma_bag.{_name}')


def __getattr__(name: str):
    if name == 'ros':           # the rclpy adapter: imported on first use only
        module = importlib.import_module('sma_bag.ros')
        sys.modules[f'{__name__}.ros'] = module
        return module
    return getattr(sma_bag, name)
