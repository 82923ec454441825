"""Configuration of the driver: defaults, the description's ``driver`` block, cross-checks.

The driver's parameters come from three places, in increasing priority: the built-in defaults
below, the robot description's optional top-level ``driver`` block (per robot), and the node's
ROS parameters. :func:`driver_defaults` merges the first two; :func:`validate_config` checks a
complete :class:`DriverConfig` once, at configure time, with messages that name both values of a
violated cross-parameter rule. The per-wire thermal constants of the overheat guard are built
here from the wire geometry (:func:`wire_thermal_models`).

No rclpy here: this module is imported by tests and tools without ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray
from sma_common import EXECUTORS, check_thread_priority
from sma_description.material import THERMAL_KEYS, require_material
from sma_hardware_interface.registry import backend_names

from .errors import DriverConfigError

#: The documented backends (``sim`` comes with sma_sim_hw); a backend another package
#: registers (sma_hardware_interface.registry) is accepted too.
BACKEND_NAMES = ('sim', 'serial', 'i2c')
PUBLISH_RATE_RANGE = (1.0, 2000.0)   # Hz
# K, the ambients a robot computer's wires can meet (-40 °C to 60 °C): the overheat guard's
# estimate starts from the ambient, so a value outside would move its trip point
AMBIENT_TEMPERATURE_RANGE = (233.15, 333.15)
RECONNECT_DELAY_RANGE = (0.01, 60.0)        # s, first reconnect delay after a fault
RECONNECT_MAX_DELAY_RANGE = (0.01, 600.0)   # s, cap of the reconnect backoff
ON_TIME_RECOVERY_RANGE = (1.0, 3600.0)      # s
SIM_LINK_DELAY_RANGE = (0.0, 1.0)           # s, sim backend: command/measurement latency, jitter
# s, hard ceiling of ``command_timeout`` (at start and at runtime): a controller that dies with
# a current in force leaves it on for at most this long (the serial board's own watchdog is
# 0.2 s; a wire at its limit current reaches about 330 K in about 1 s)
COMMAND_TIMEOUT_CEILING = 2.0
# keys of the description's ``driver`` block that are hard limits of the robot, validated by
# the description loader (sma_description.loader), not parameter defaults
DESCRIPTION_LIMIT_KEYS = ('max_wire_temperature_ceiling',)

# Electrical resistivity of NiTi (austenite/martensite mean, 0.8 to 1.0 µΩ m), only used for a
# wire's heat while no resistance was measured. The guard's density, specific heat and
# convection coefficient are the robot's material (sma_description.material, the ``material``
# block the physics reads too), overridable in the ``driver`` block; none has a default.
NITI_RESISTIVITY = 1.0e-6           # Ω m (upper end: conservative)
# The estimate's convective conductance is this share of the one the constants give: a
# calibrated description matches the wire in still air, but the guard's estimate must run
# hotter than the wire, not level with it (with the physics' own constants it ran 2-3 K cooler
# than the simulated wire under 0.6 A, which let the true wire pass the limit before the trip);
# 0.8 covers the spread of still-air convection around a thin wire with orientation and draughts
GUARD_CONVECTION_SHARE = 0.8

DEFAULTS: dict[str, Any] = {
    'publish_rate': 200.0,          # Hz
    'command_timeout': 0.5,         # s
    'sensing_current': 0.02,        # A
    'max_wire_temperature': 473.15,  # K (200 °C: well above A_f, below where NiTi degrades)
    'ambient_temperature': 293.15,  # K
    'max_on_time': 0.0,             # s, on-time budget per channel (safety.ThermalGuard); 0 = off
    'on_time_recovery': 30.0,       # s off in which a spent on-time budget drains back to empty
    'reconnect_delay': 0.2,         # s, first reconnect attempt after a hardware fault
    'reconnect_max_delay': 5.0,     # s, cap of the exponential backoff
    'sim_truth_rate': 50.0,         # Hz, rate of sim/sections and sim/tip_pose
}
# keys of the ``driver`` block that override the material's constants in the overheat guard's
# estimate (kg/m^3, J/(kg K), W/(m^2 K)); no default
THERMAL_OVERRIDE_KEYS = THERMAL_KEYS

# ATBR §II-D: zones are heated for 5 s (shapes) to 10 s (identification); more than 15 s of
# continuous current through one zone is not part of any documented use.
TENDRIL_MAX_ON_TIME = 15.0          # s
TENDRIL_SENSING_CURRENT = 0.0       # A: open loop, and one source behind relays


def _positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DriverConfigError(f'{name} must be a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value) or value < 0.0 or (value == 0.0 and not allow_zero):
        bound = '>= 0' if allow_zero else '> 0'
        raise DriverConfigError(f'{name} must be finite and {bound}, got {value!r}')
    return value


def absolute_limits(description: Any) -> NDArray[np.float64]:
    """Per-wire absolute current limits [A] of the description, shape (n_wires,)."""
    return np.array([w.max_current for w in description.wires], dtype=float)


def driver_defaults(description: Any) -> dict[str, Any]:
    """Built-in defaults overridden by the description's ``driver`` block.

    Tendril robots (open loop behind a relay) default to no sensing current and a 15 s
    continuous on-time limit per zone. ``max_wire_temperature`` defaults to the smaller of
    473.15 K and the description's ``max_wire_temperature_ceiling``.

    Raises
    ------
    DriverConfigError
        For an unknown key or a bad value in the ``driver`` block (the message names it).
    """
    out = dict(DEFAULTS)
    out['max_wire_temperature'] = min(DEFAULTS['max_wire_temperature'],
                                      description.max_wire_temperature_ceiling)
    if any(s.kind == 'tendril' for s in description.sections):
        out['max_on_time'] = TENDRIL_MAX_ON_TIME
        out['sensing_current'] = TENDRIL_SENSING_CURRENT
    # a mapping: the description loader checks it, with the limit keys it owns
    for key, value in description.block('driver').items():
        if key in DESCRIPTION_LIMIT_KEYS:
            continue
        if key not in DEFAULTS and key not in THERMAL_OVERRIDE_KEYS:
            known = sorted([*DEFAULTS, *THERMAL_OVERRIDE_KEYS]) + list(DESCRIPTION_LIMIT_KEYS)
            raise DriverConfigError(f'robot {description.id!r}: driver.{key}: unknown key '
                                    f'(known: {known})')
        out[key] = _positive(f'driver.{key}', value,
                             allow_zero=key in ('sensing_current', 'max_on_time'))
    return out


@dataclass(frozen=True)
class DriverConfig:
    """Everything the driver node runs with (units SI: A, s, Hz, K)."""

    robot: str = 'goergen_3wire'
    backend: str = 'sim'
    publish_rate: float = DEFAULTS['publish_rate']
    command_timeout: float = DEFAULTS['command_timeout']
    sensing_current: float = DEFAULTS['sensing_current']
    max_current: float = math.inf
    max_wire_temperature: float = DEFAULTS['max_wire_temperature']
    ambient_temperature: float = DEFAULTS['ambient_temperature']
    max_on_time: float = DEFAULTS['max_on_time']
    on_time_recovery: float = DEFAULTS['on_time_recovery']
    reconnect_delay: float = DEFAULTS['reconnect_delay']
    reconnect_max_delay: float = DEFAULTS['reconnect_max_delay']
    sim_truth_rate: float = DEFAULTS['sim_truth_rate']
    autostart: bool = True
    executor: str = 'events'
    thread_priority: int = 0
    backend_params: Mapping[str, Any] = field(default_factory=dict)

    def replace(self, **changes: Any) -> 'DriverConfig':
        """A copy with ``changes`` applied (fields by name)."""
        names = {f.name for f in fields(self)}
        bad = set(changes) - names
        if bad:
            raise DriverConfigError(f'unknown driver config fields {sorted(bad)!r}')
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values.update(changes)
        return DriverConfig(**values)


def validate_config(config: DriverConfig, description: Any) -> DriverConfig:
    """Check every field and the cross-parameter rules; return ``config`` unchanged.

    Rules: ``backend`` is one of :data:`BACKEND_NAMES` or a registered one (whether it is
    installed is found when it is made, at configure); ``publish_rate`` within
    :data:`PUBLISH_RATE_RANGE`; ``max_current`` > 0 and not above the largest absolute limit of
    the description; ``sensing_current`` not above the smallest effective wire limit;
    ``reconnect_delay`` <= ``reconnect_max_delay``, each within its range;
    ``ambient_temperature`` within :data:`AMBIENT_TEMPERATURE_RANGE`; ``max_wire_temperature``
    above ``ambient_temperature`` and not above the description's ``max_wire_temperature_ceiling``;
    ``command_timeout`` not above :data:`COMMAND_TIMEOUT_CEILING`.

    Raises
    ------
    DriverConfigError
        Naming the parameter(s) and quoting the value(s).
    """
    known = tuple(dict.fromkeys(BACKEND_NAMES + backend_names()))
    if config.backend not in known:
        raise DriverConfigError(f'backend must be one of {known}, got {config.backend!r}')
    if config.executor not in EXECUTORS:
        raise DriverConfigError(f'executor must be one of {EXECUTORS}, got {config.executor!r}')
    try:
        check_thread_priority(config.thread_priority)
    except ValueError as exc:
        raise DriverConfigError(str(exc)) from None
    lo, hi = PUBLISH_RATE_RANGE
    rate = _positive('publish_rate', config.publish_rate)
    if not lo <= rate <= hi:
        raise DriverConfigError(f'publish_rate must be in [{lo}, {hi}] Hz, got {rate!r}')
    check_command_timeout(config.command_timeout, COMMAND_TIMEOUT_CEILING, 'the hard ceiling')
    _positive('sensing_current', config.sensing_current, allow_zero=True)
    _positive('max_on_time', config.max_on_time, allow_zero=True)
    _positive('sim_truth_rate', config.sim_truth_rate)
    check_max_current(config.max_current, description)
    limits = effective_limits(description, config.max_current)
    if config.sensing_current > limits.min():
        raise DriverConfigError(
            f'sensing_current {config.sensing_current!r} A is above the smallest wire limit '
            f'{float(limits.min())!r} A (max_current {config.max_current!r} A)')
    if check_in_range('reconnect_delay', config.reconnect_delay, RECONNECT_DELAY_RANGE, 's') \
            > check_in_range('reconnect_max_delay', config.reconnect_max_delay,
                             RECONNECT_MAX_DELAY_RANGE, 's'):
        raise DriverConfigError(
            f'reconnect_delay {config.reconnect_delay!r} s must not exceed reconnect_max_delay '
            f'{config.reconnect_max_delay!r} s')
    check_in_range('on_time_recovery', config.on_time_recovery, ON_TIME_RECOVERY_RANGE, 's')
    ambient = check_in_range('ambient_temperature', config.ambient_temperature,
                             AMBIENT_TEMPERATURE_RANGE, 'K')
    if _positive('max_wire_temperature', config.max_wire_temperature) <= ambient:
        raise DriverConfigError(
            f'max_wire_temperature {config.max_wire_temperature!r} K must be above '
            f'ambient_temperature {config.ambient_temperature!r} K')
    check_max_wire_temperature(
        config.max_wire_temperature, description.max_wire_temperature_ceiling,
        f'the ceiling of robot {description.id!r} (driver.max_wire_temperature_ceiling)')
    return config


def check_in_range(name: str, value: Any, bounds: tuple[float, float], unit: str) -> float:
    """Validate a number [``unit``] within the closed interval ``bounds``; return it as float.

    Raises
    ------
    DriverConfigError
        Naming the parameter, the value and the range.
    """
    lo, hi = bounds
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not lo <= float(value) <= hi:
        raise DriverConfigError(f'{name} must be in [{lo:g}, {hi:g}] {unit}, got {value!r}')
    return float(value)


def check_command_timeout(value: Any, bound: float, what: str) -> float:
    """Validate ``command_timeout`` [s]: finite, > 0 and not above ``bound`` [s].

    ``what`` names the bound in the message (the hard ceiling, or the start value at runtime).

    Raises
    ------
    DriverConfigError
        Naming the parameter, the bound and why.
    """
    value = _positive('command_timeout', value)
    if value > bound:
        raise DriverConfigError(
            f'command_timeout {value!r} s is above {what} {bound!r} s: a longer timeout would '
            f'weaken the command watchdog')
    return value


def check_max_wire_temperature(value: Any, bound: float, what: str) -> float:
    """Validate ``max_wire_temperature`` [K]: a finite number not above ``bound`` [K].

    ``what`` names the bound in the message. The check against ambient is the caller's.

    Raises
    ------
    DriverConfigError
        Naming the parameter, the bound and why.
    """
    value = _positive('max_wire_temperature', value)
    if value > bound:
        raise DriverConfigError(
            f'max_wire_temperature {value!r} K is above {what} {bound!r} K: a higher limit '
            f'would weaken the overheat guard')
    return value


def check_runtime_guard(name: str, value: Any, start: DriverConfig, description: Any) -> None:
    """Refuse a runtime change of a guard parameter that would weaken the guard.

    ``start`` is the configuration the node started with (validated by
    :func:`validate_config`). Each guard may be tightened at runtime and restored up to its
    start value, never weakened beyond it:

    * ``command_timeout`` [s]: finite, > 0, not above its start value;
    * ``max_wire_temperature`` [K]: above ambient, not above its start value (which is not above
      the description's ``max_wire_temperature_ceiling``);
    * ``max_on_time`` [s]: >= 0; on a robot that starts with a nonzero value (the tendril) not
      above it and not 0 (the rule off); 0 at start means no limit, so any value is a tightening;
    * ``sensing_current`` [A]: not above its start value (it flows whatever the watchdog says
      and is the threshold of the on-time rule). Its bound by the wire limits is the node's;
    * ``on_time_recovery`` [s]: not below its start value;
    * ``reconnect_delay``, ``reconnect_max_delay`` [s]: within their ranges;
    * ``publish_rate`` [Hz]: not below its start value (the watchdog, the thermal guard and the
      open-circuit check run once per tick, so a slower tick delays each of them). Its range is
      the node's descriptor.

    Other names pass.

    Raises
    ------
    DriverConfigError
        Naming the parameter, the bound and why.
    """
    if name == 'command_timeout':
        check_command_timeout(value, start.command_timeout, 'its start value')
    elif name == 'max_wire_temperature':
        value = _positive('max_wire_temperature', value)
        if value <= start.ambient_temperature:
            raise DriverConfigError(
                f'max_wire_temperature {value!r} K must be above ambient_temperature '
                f'{start.ambient_temperature!r} K')
        check_max_wire_temperature(value, start.max_wire_temperature, 'its start value')
    elif name == 'max_on_time':
        value = _positive('max_on_time', value, allow_zero=True)
        if start.max_on_time > 0.0 and value == 0.0:
            raise DriverConfigError(
                f'max_on_time 0 would turn the on-time rule off; robot {description.id!r} '
                f'started with max_on_time {start.max_on_time!r} s, so at runtime it may only '
                f'be lowered, to a value in (0, {start.max_on_time!r}] s')
        if start.max_on_time > 0.0 and value > start.max_on_time:
            raise DriverConfigError(
                f'max_on_time {value!r} s is above its start value {start.max_on_time!r} s: a '
                f'longer on-time would weaken the on-time rule')
    elif name == 'on_time_recovery':
        value = check_in_range(name, value, ON_TIME_RECOVERY_RANGE, 's')
        if value < start.on_time_recovery:
            raise DriverConfigError(
                f'on_time_recovery {value!r} s is below its start value '
                f'{start.on_time_recovery!r} s: a faster recovery would weaken the on-time '
                f'budget, so at runtime it may only be raised')
    elif name in ('reconnect_delay', 'reconnect_max_delay'):
        check_in_range(name, value, RECONNECT_DELAY_RANGE if name == 'reconnect_delay'
                       else RECONNECT_MAX_DELAY_RANGE, 's')
    elif name == 'publish_rate':
        value = _positive('publish_rate', value)
        if value < start.publish_rate:
            raise DriverConfigError(
                f'publish_rate {value!r} Hz is below its start value {start.publish_rate!r} Hz:'
                f' the watchdog and the thermal guard run once per tick, so at runtime it may '
                f'only be raised')
    elif name == 'sensing_current':
        value = _positive('sensing_current', value, allow_zero=True)
        if value > start.sensing_current:
            raise DriverConfigError(
                f'sensing_current {value!r} A is above its start value '
                f'{start.sensing_current!r} A: it flows even after the command watchdog and '
                f'raises the on-time threshold, so at runtime it may only be lowered')


def check_max_current(max_current: float, description: Any) -> float:
    """Validate the ``max_current`` parameter [A]: > 0 and never above the description.

    Raises
    ------
    DriverConfigError
        If it is not a positive number or exceeds the description's largest absolute limit.
    """
    if isinstance(max_current, float) and math.isinf(max_current) and max_current > 0:
        return max_current
    value = _positive('max_current', max_current)
    ceiling = float(absolute_limits(description).max())
    if value > ceiling:
        raise DriverConfigError(
            f'max_current {value!r} A would raise the hard limit of robot {description.id!r} '
            f'({ceiling!r} A, from its description); it may only lower it')
    return value


def effective_limits(description: Any, max_current: float) -> NDArray[np.float64]:
    """Per-wire hard limits [A]: min(description max_current, ``max_current`` parameter)."""
    return np.minimum(absolute_limits(description), float(max_current))


@dataclass(frozen=True)
class WireThermal:
    """Lumped thermal constants of one wire for the driver's temperature estimate.

    ``heat_capacity`` [J/K] (NaN for a channel without wire geometry: no estimate),
    ``conductance`` [W/K] to ambient, ``nominal_resistance`` [Ω] used while no resistance is
    measured.
    """

    heat_capacity: float
    conductance: float
    nominal_resistance: float


def material_thermal_constants(description: Any) -> dict[str, float]:
    """Density [kg/m^3], specific heat [J/(kg K)] and convection coefficient [W/(m^2 K)] of
    the description's material (the ``material`` block, as the physics reads it), so that the
    guard's estimate and a calibrated description agree.

    Raises
    ------
    sma_description.MaterialError
        If the description has no ``material`` block (a bad value in it is refused when the
        description is loaded); never a fallback.
    """
    mat = require_material(description, "the driver's overheat guard")
    return {key: float(getattr(mat, key)) for key in THERMAL_KEYS}


def wire_thermal_models(description: Any, defaults: Mapping[str, Any] | None = None,
                        ) -> tuple[WireThermal, ...]:
    """Thermal constants of every wire from its geometry (diameter, length, strands).

    Mass m = density * strands * pi d^2 / 4 * length, heat capacity m c, convective
    conductance :data:`GUARD_CONVECTION_SHARE` * h * strands * pi d * length (the estimate runs
    hotter than the wire); nominal resistance of the whole wire (legs in
    series) resistivity * strands * length / (pi d^2 / 4). The constants come from the
    description's material (:func:`material_thermal_constants`), each overridden by the same
    key of ``defaults`` (:func:`driver_defaults`: the description's ``driver`` block) when
    given there. Tendril zones (no diameter) get NaN: the on-time rule guards them instead.

    Raises
    ------
    sma_description.MaterialError
        If a wire has geometry, a constant is not overridden and the description has no
        ``material`` block.
    """
    given = {k: float(defaults[k]) for k in THERMAL_OVERRIDE_KEYS
             if defaults is not None and k in defaults}
    geometric = any(w.diameter > 0.0 and w.length > 0.0 for w in description.wires)
    d = dict(given)
    if geometric and len(given) < len(THERMAL_OVERRIDE_KEYS):
        d = {**material_thermal_constants(description), **given}
    out = []
    for w in description.wires:
        if w.diameter <= 0.0 or w.length <= 0.0:
            out.append(WireThermal(math.nan, math.nan, math.nan))
            continue
        area = math.pi * w.diameter ** 2 / 4.0
        wire_length = w.strands * w.length
        out.append(WireThermal(
            heat_capacity=d['density'] * area * wire_length * d['specific_heat'],
            conductance=GUARD_CONVECTION_SHARE * d['convection_coefficient']
            * math.pi * w.diameter * wire_length,
            nominal_resistance=NITI_RESISTIVITY * wire_length / area))
    return tuple(out)
