"""The driver node's parameters: one declaration of each, with its descriptor.

Every parameter is declared here with its description (units), type, range and read-only flag
(topology and hardware are read-only); the values are read into a
:class:`~sma_driver.config.DriverConfig`, which :func:`~sma_driver.config.validate_config`
checks once. Run-time changes are validated against the node's start configuration by
:func:`~sma_driver.parameter_updates.check_update` (which applies
:func:`~sma_driver.config.check_runtime_guard` to the guards).
"""

from __future__ import annotations

from functools import partial
from typing import Any

from rcl_interfaces.msg import ParameterType
from sma_common import THREAD_PRIORITY_RANGE
from sma_common.parameters import HARDWARE_ID_TEXT, declare, robot_hardware_id
from sma_common.parameters import descriptor as _descriptor

from .backends import BACKEND_PARAMS
from .config import (AMBIENT_TEMPERATURE_RANGE, BACKEND_NAMES, COMMAND_TIMEOUT_CEILING, EXECUTORS,
                     ON_TIME_RECOVERY_RANGE, PUBLISH_RATE_RANGE, RECONNECT_DELAY_RANGE,
                     RECONNECT_MAX_DELAY_RANGE, SIM_LINK_DELAY_RANGE, DriverConfig,
                     absolute_limits, driver_defaults)

__all__ = ['declare_driver_parameters']

_D, _I, _S, _B = (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_INTEGER,
                  ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_BOOL)


def declare_driver_parameters(node: Any, description: Any, robot: str
                              ) -> tuple[DriverConfig, dict[str, Any], str]:
    """Declare every parameter of the driver node ``node`` (descriptors with units, ranges,
    read-only where it is topology or hardware) and read them.

    Returns
    -------
    (DriverConfig, dict, str)
        The configuration (not validated yet: :func:`~sma_driver.config.validate_config`), the
        defaults of ``description`` (:func:`~sma_driver.config.driver_defaults`) and the
        node's ``hardware_id``.
    """
    d = description
    df = driver_defaults(d)
    ceiling = float(absolute_limits(d).max())
    p = partial(declare, node)
    cfg: dict[str, Any] = {'robot': robot}
    cfg['backend'] = p('backend', 'sim', _descriptor(
        f'hardware backend, one of {BACKEND_NAMES}', _S, read_only=True)).value
    cfg['autostart'] = p('autostart', True, _descriptor(
        'walk the lifecycle to active at start', _B, read_only=True)).value
    cfg['executor'] = p('executor', 'events', _descriptor(
        f'executor, one of {EXECUTORS} (events: rclpy.experimental.EventsExecutor)', _S,
        read_only=True)).value
    hardware_id = robot_hardware_id(
        p('hardware_id', '', _descriptor(HARDWARE_ID_TEXT, _S, read_only=True)).value,
        node.get_namespace(), d.id)
    cfg['thread_priority'] = p('thread_priority', 0, _descriptor(
        'SCHED_FIFO priority of every thread of the process, 1-99 (0: the normal '
        'scheduler); needs CAP_SYS_NICE or an rtprio limit', _I, read_only=True,
        int_range=THREAD_PRIORITY_RANGE)).value
    cfg['publish_rate'] = p('publish_rate', float(df['publish_rate']), _descriptor(
        'wire_states rate [Hz]', _D, float_range=PUBLISH_RATE_RANGE)).value
    cfg['command_timeout'] = p('command_timeout', float(df['command_timeout']), _descriptor(
        'watchdog [s]: no valid current_command for this long -> commanded currents zero; '
        f'(0, {COMMAND_TIMEOUT_CEILING}], at runtime never above its start value',
        _D)).value
    cfg['sensing_current'] = p('sensing_current', float(df['sensing_current']), _descriptor(
        'current [A] kept on idle wires to measure resistance; <= every wire limit, at '
        'runtime never above its start value', _D)).value
    cfg['max_current'] = p('max_current', ceiling, _descriptor(
        f'per-wire current limit [A], (0, {ceiling}]: may lower the description limit, '
        f'never raise it', _D)).value
    cfg['max_wire_temperature'] = p(
        'max_wire_temperature', float(df['max_wire_temperature']), _descriptor(
            'overheat guard: trip a wire whose thermal estimate exceeds this [K]; <= the '
            f'description ceiling {d.max_wire_temperature_ceiling} K, at runtime never above '
            'its start value', _D)).value
    cfg['ambient_temperature'] = p(
        'ambient_temperature', float(df['ambient_temperature']), _descriptor(
            'ambient temperature of the thermal estimate [K]; the estimate assumes the '
            'hotter of this and 293.15 K', _D, read_only=True,
            float_range=AMBIENT_TEMPERATURE_RANGE)).value
    cfg['max_on_time'] = p('max_on_time', float(df['max_on_time']), _descriptor(
        'on-time budget of one channel [s]: continuous current from a rested channel; '
        '0 = no limit; if nonzero at start, at runtime never raised nor 0', _D)).value
    cfg['on_time_recovery'] = p(
        'on_time_recovery', float(df['on_time_recovery']), _descriptor(
            'time off [s] in which a spent on-time budget drains back to empty; at runtime '
            'never below its start value', _D, float_range=ON_TIME_RECOVERY_RANGE)).value
    cfg['reconnect_delay'] = p('reconnect_delay', float(df['reconnect_delay']), _descriptor(
        'first reconnect delay after a hardware fault [s] (doubles each failure)',
        _D, float_range=RECONNECT_DELAY_RANGE)).value
    cfg['reconnect_max_delay'] = p(
        'reconnect_max_delay', float(df['reconnect_max_delay']), _descriptor(
            'cap of the reconnect backoff [s]', _D,
            float_range=RECONNECT_MAX_DELAY_RANGE)).value
    cfg['sim_truth_rate'] = p('sim_truth_rate', float(df['sim_truth_rate']), _descriptor(
        'rate of sim/sections and sim/tip_pose [Hz] (sim backend)', _D,
        read_only=True)).value
    backend_params = {
        'physics_rate': p('physics_rate', 1000.0, _descriptor(
            'sim: physics steps per second [Hz]', _D, read_only=True,
            float_range=(100.0, 100000.0))).value,
        'seed': p('seed', 0, _descriptor('sim: measurement-noise seed', _I,
                                         read_only=True)).value,
        'physics_mode': p('physics_mode', 'lazy', _descriptor(
            'sim: lazy (physics advanced to now on each sample, no thread) | thread',
            _S, read_only=True)).value,
        'command_latency': p('command_latency', 0.0, _descriptor(
            'sim: delay [s] of each command on its way to the wires', _D, read_only=True,
            float_range=SIM_LINK_DELAY_RANGE)).value,
        'measurement_latency': p('measurement_latency', 0.0, _descriptor(
            'sim: age [s] of the wires\' state a sample shows', _D, read_only=True,
            float_range=SIM_LINK_DELAY_RANGE)).value,
        'jitter': p('jitter', 0.0, _descriptor(
            'sim: each delay is longer by a uniform draw from [0, jitter] [s]; order kept',
            _D, read_only=True, float_range=SIM_LINK_DELAY_RANGE)).value,
        'sample_loss': p('sample_loss', 0.0, _descriptor(
            'sim: probability that a sample is lost on the link (nothing published)', _D,
            read_only=True, float_range=(0.0, 0.99))).value,
        'port': p('port', '/dev/ttyACM0', _descriptor(
            'serial: device of the current-source board', _S, read_only=True)).value,
        'baudrate': p('baudrate', 115200, _descriptor(
            'serial: baud rate [bit/s]', _I, read_only=True,
            int_range=(1200, 10000000))).value,
        'bus': p('bus', '1', _descriptor(
            'i2c: bus number (passed as int) or device path', _S, read_only=True)).value,
        'monitor': p('monitor', 'ina226', _descriptor(
            'i2c: current monitor chip (ina219 | ina226)', _S, read_only=True)).value,
    }
    p('sim_link_down', False, _descriptor(
        'sim: fault injection; true makes every backend call fail like an unplugged link',
        _B))
    if str(backend_params['bus']).isdigit():
        backend_params['bus'] = int(backend_params['bus'])
    cfg['backend_params'] = {k: backend_params[k]
                             for k in BACKEND_PARAMS.get(cfg['backend'], ())}
    return DriverConfig(**cfg), df, hardware_id
