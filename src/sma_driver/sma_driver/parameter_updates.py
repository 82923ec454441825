"""Run-time parameter changes of the driver: which are allowed, and what they set (no rclpy).

The node's parameter callbacks call :func:`check_update` for every parameter of a request (one
refusal refuses the request) and, once accepted, :func:`apply_to_supervisor` for each. The
guards may be tightened at run time and restored up to their start values, never weakened
(:func:`sma_driver.config.check_runtime_guard`); ``max_current`` may only lower the
description's hard limits and must stay above the sensing current; ``use_sim_time`` is fixed at
start (the guards run on the steady clock; ROS time only stamps messages).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from sma_description import RobotDescription

from .config import DriverConfig, absolute_limits, check_max_current, check_runtime_guard
from .errors import DriverConfigError
from .safety import SafetySupervisor

#: Guards bounded at run time by their start values alone (config.check_runtime_guard).
RUNTIME_GUARDS = ('command_timeout', 'max_wire_temperature', 'max_on_time', 'on_time_recovery',
                  'publish_rate', 'reconnect_delay', 'reconnect_max_delay')


def check_update(name: str, value: Any, *, supervisor: SafetySupervisor, backend: str,
                 start_config: DriverConfig, description: RobotDescription) -> None:
    """Refuse a run-time change of parameter ``name`` to ``value`` that is not allowed.

    ``supervisor`` holds the guards in force, ``backend`` is the node's backend name and
    ``start_config`` the configuration the node started with. Other names pass.

    Raises
    ------
    DriverConfigError
        Naming the parameter, the bound and why.
    """
    if name == 'max_current':
        check_max_current(value, description)
        limit = float(np.minimum(absolute_limits(description), value).min())
        if supervisor.sensing_current > limit:
            raise DriverConfigError(
                f'max_current {value!r} A is below sensing_current '
                f'{supervisor.sensing_current!r} A')
    elif name == 'sensing_current':
        if not (math.isfinite(value) and 0.0 <= value <= supervisor.limits.min()):
            raise DriverConfigError(
                f'sensing_current {value!r} A must be in '
                f'[0, {float(supervisor.limits.min())!r}] A')
        check_runtime_guard(name, value, start_config, description)
    elif name in RUNTIME_GUARDS:
        check_runtime_guard(name, value, start_config, description)
    elif name == 'use_sim_time':
        raise DriverConfigError(
            'use_sim_time is fixed at start on the driver (its guards run on the '
            'steady clock; ROS time only stamps messages)')
    elif name == 'sim_link_down' and backend != 'sim':
        raise DriverConfigError('sim_link_down only applies to backend sim')


def apply_to_supervisor(supervisor: SafetySupervisor, name: str, value: Any) -> None:
    """Set an accepted guard parameter (``max_current`` [A], ``sensing_current`` [A],
    ``command_timeout`` [s], ``max_wire_temperature`` [K], ``max_on_time`` [s],
    ``on_time_recovery`` [s]) on ``supervisor``; any other name is left alone."""
    if name == 'max_current':
        supervisor.set_max_current(value)
    elif name == 'sensing_current':
        supervisor.set_sensing_current(value)
    elif name == 'command_timeout':
        supervisor.watchdog.timeout = value
    elif name == 'max_wire_temperature':
        supervisor.guard.max_temperature = float(value)
    elif name == 'max_on_time':
        supervisor.guard.max_on_time = float(value)
    elif name == 'on_time_recovery':
        supervisor.guard.on_time_recovery = float(value)
