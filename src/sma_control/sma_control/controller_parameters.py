"""The parameters of the ``sma_controller`` node: one table, the settings built from it.

Every parameter is one :class:`ParameterSpec` in :data:`STARTUP_PARAMETERS`,
:data:`SETTING_PARAMETERS` or :data:`PRESET_PARAMETER` (name, type, range, description,
default). :func:`declarations` derives the ROS declarations (a ``ParameterDescriptor`` with
the range) from it, :func:`build_settings` the range checks; the rules that tie several
parameters together follow the range checks in :func:`build_settings` and
:func:`check_change`. :class:`RuntimeParameters` validates a run-time change and applies it.
No rclpy here: the node declares and reads the parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Callable, Collection, Mapping

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from sma_common.parameters import HARDWARE_ID_TEXT, descriptor
from sma_common import EXECUTORS, THREAD_PRIORITY_RANGE

from .errors import ControlConfigError, ControlError
from .feedforward import TABLE_I_TRIALS, preset_times
from .identification import RULES
from .loop_config import LoopConfig, calibration_path
from .pid import PidConfig
from .preheat import PreheatConfig
from .self_sensing import SelfSensing

CONTROL_RATE_RANGE = (1.0, 2000.0)
#: s, hard ceiling of ``stale_timeout`` (at start; at runtime it is also bounded by its start
#: value): the longest the node goes on driving a wire whose resistance is lost, the same
#: bound as the driver's command watchdog
STALE_TIMEOUT_CEILING = 2.0
#: upper bound of a range that stands for the description's largest wire current [A]
CEILING = 'ceiling'

_D, _I, _S, _B = (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_INTEGER,
                  ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_BOOL)


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter of the node.

    ``text`` is the description, units in brackets; ``{ceiling}`` in it stands for the
    robot's largest wire current [A] and ``{wires}`` for its wire ids. ``default`` is the
    value, or a function of (robot description, :class:`~sma_control.loop.LoopConfig`)
    giving it. ``low``/``high`` are the inclusive range of a number (``high`` may be
    :data:`CEILING`); ``open_low`` excludes ``low`` in :func:`build_settings` (a
    ``ParameterDescriptor`` range is always closed).
    """

    name: str
    kind: int                                   # rcl_interfaces.msg.ParameterType
    text: str
    default: Any
    low: float | None = None
    high: float | str | None = None
    open_low: bool = False
    read_only: bool = False

    def bounds(self, ceiling: float) -> tuple[float, float]:
        """The range ``(low, high)`` with :data:`CEILING` resolved to ``ceiling`` [A]."""
        return self.low, ceiling if self.high == CEILING else self.high


def _pid_ti(d: Any, base: LoopConfig) -> float:
    return 0.0 if math.isinf(base.pid.ti) else float(base.pid.ti)


def current_ceiling(description: Any) -> float:
    """The largest ``max_current`` [A] of the description's wires."""
    return max(w.max_current for w in description.wires)


#: read-only parameters read before the robot description is loaded
STARTUP_PARAMETERS = (
    ParameterSpec('robot', _S, 'shipped robot id or robot description YAML path',
                  'goergen_3wire', read_only=True),
    ParameterSpec('executor', _S, f'executor spinning the node, one of {EXECUTORS} (events: '
                  'rclpy.experimental.EventsExecutor, lowest latency)', 'events',
                  read_only=True),
    ParameterSpec('thread_priority', _I, 'SCHED_FIFO priority of every thread of the process, '
                  '1-99 (0: the normal scheduler); needs CAP_SYS_NICE or an rtprio limit', 0,
                  *THREAD_PRIORITY_RANGE, read_only=True),
    ParameterSpec('hardware_id', _S, HARDWARE_ID_TEXT, '', read_only=True),
    ParameterSpec('driver_node', _S, 'the driver node whose /diagnostics status says when it '
                  'drives no current (e-stop, disabled, not active): then the wires are not '
                  "taken for broken and the shape is published unknown; a relative name is "
                  "in this node's namespace", 'sma_driver', read_only=True),
)

#: the parameters :class:`ControllerSettings` is built from, in declaration order
SETTING_PARAMETERS = (
    ParameterSpec('control_rate', _D, 'control steps per second [Hz]: every wire_states '
                  'sample is a step, decimated to this rate',
                  lambda d, b: float(d.block('control').get('rate', 200.0)),
                  *CONTROL_RATE_RANGE),
    ParameterSpec('idle_rate', _D, 'control steps per second [Hz] while no setpoint is held '
                  '(every section idle, no ~/autotune run): the idle currents and the sensed '
                  'shape need no more, and an idle robot costs a tenth; the first setpoint is '
                  'acted on at the next sample; 0 = control_rate always', 20.0,
                  0.0, CONTROL_RATE_RANGE[1]),
    ParameterSpec('kp', _D, 'proportional gain [A per unit strain]; live-tunable',
                  lambda d, b: float(b.pid.kp), 0.0, 1.0e6),
    ParameterSpec('ti', _D, 'integral time [s]; 0 = no integral action', _pid_ti, 0.0, 1.0e4),
    ParameterSpec('td', _D, 'derivative time [s] (derivative on the filtered measurement)',
                  lambda d, b: float(b.pid.td), 0.0, 1.0e3),
    ParameterSpec('max_current', _D, 'output limit [A] of every wire, (0, {ceiling}]; the '
                  'description limit of each wire always applies',
                  lambda d, b: float(current_ceiling(d)), 0.0, CEILING, open_low=True),
    ParameterSpec('preheat', _B, 'pre-heating (fish paper): floor current, activation pulse, '
                  'ramp', lambda d, b: bool(b.preheat.enabled)),
    ParameterSpec('preheat_reference_current', _D, 'current the pre-heat fractions refer to '
                  '[A]', lambda d, b: float(b.preheat.reference_current), 0.0, CEILING),
    ParameterSpec('preheat_floor_fraction', _D, 'floor of every wire of a controlled section, '
                  'fraction of the reference [1]', lambda d, b: float(b.preheat.floor_fraction),
                  0.0, 1.0),
    ParameterSpec('preheat_pulse_current', _D, 'activation pulse current [A]',
                  lambda d, b: float(b.preheat.pulse_current), 0.0, CEILING),
    ParameterSpec('preheat_pulse_time', _D, 'activation pulse duration [s]',
                  lambda d, b: float(b.preheat.pulse_time), 0.0, 10.0),
    ParameterSpec('preheat_ramp_start_fraction', _D, 'start of the ramp after the pulse, '
                  'fraction of the PID output [1]',
                  lambda d, b: float(b.preheat.ramp_start_fraction), 0.0, 1.0),
    ParameterSpec('preheat_ramp_time', _D, 'duration of the ramp to the PID output [s]',
                  lambda d, b: float(b.preheat.ramp_time), 0.0, 10.0),
    ParameterSpec('calibration', _S, "self-sensing calibration YAML: a path or a shipped name; "
                  "'' = the robot's control.calibration or sma_control/calibrations/<robot>.yaml;"
                  " 'none' = no maps", ''),
    ParameterSpec('stale_timeout', _D, 'no wire_states sample for this long [s] -> stop '
                  'commanding, diagnostics ERROR; at runtime never above its start value',
                  lambda d, b: float(b.stale_timeout), 0.0, STALE_TIMEOUT_CEILING,
                  open_low=True),
    ParameterSpec('state_rate', _D, 'rate of ~/state [Hz]; 0 = every control step', 50.0,
                  0.0, CONTROL_RATE_RANGE[1]),
    ParameterSpec('autotune_wire', _S, 'wire ~/autotune identifies, one of {wires}',
                  lambda d, b: d.wire_ids[0]),
    ParameterSpec('autotune_base', _D, 'current before the identification step [A]',
                  lambda d, b: float(b.preheat.floor), 0.0, CEILING),
    ParameterSpec('autotune_step', _D, 'current of the identification step [A]',
                  lambda d, b: 0.5 * float(current_ceiling(d)), 0.0, CEILING, open_low=True),
    ParameterSpec('autotune_settle', _D, 'time at autotune_base before the step [s]', 1.0,
                  0.1, 30.0),
    ParameterSpec('autotune_duration', _D, 'time recorded after the step [s]', 4.0, 0.5, 120.0),
    ParameterSpec('autotune_rule', _S, f'tuning rule, one of {sorted(RULES)}', 'zn'),
)

#: an action rather than a setting: queues the activation times of a trial
PRESET_PARAMETER = ParameterSpec(
    'preset', _S, f'feed-forward robots: set to an ATBR Table I trial {sorted(TABLE_I_TRIALS)} '
    'to queue its activation times', '')

SETTING_NAMES = tuple(spec.name for spec in SETTING_PARAMETERS)


def declarations(specs: tuple[ParameterSpec, ...], description: Any = None,
                 base: LoopConfig | None = None
                 ) -> list[tuple[str, Any, ParameterDescriptor]]:
    """``(name, default, descriptor)`` of each of ``specs`` for ``declare_parameter``.

    ``description`` and ``base`` resolve the robot-dependent defaults and ranges (not needed
    for :data:`STARTUP_PARAMETERS`).
    """
    ceiling = current_ceiling(description) if description is not None else math.nan
    wires = list(description.wire_ids) if description is not None else []
    out = []
    for spec in specs:
        default = spec.default(description, base) if callable(spec.default) else spec.default
        span = spec.bounds(ceiling) if spec.low is not None else None
        out.append((spec.name, default, descriptor(
            spec.text.format(ceiling=ceiling, wires=wires), spec.kind, read_only=spec.read_only,
            float_range=span if spec.kind == _D else None,
            int_range=span if spec.kind == _I else None)))
    return out


@dataclass(frozen=True)
class ControllerSettings:
    """Validated run-time parameters of the node (SI units).

    ``ti`` = 0 in the parameter means no integral action (``math.inf`` here).
    """

    control_rate: float
    idle_rate: float
    kp: float
    ti: float
    td: float
    max_current: float
    preheat: PreheatConfig
    calibration: str
    stale_timeout: float
    state_rate: float
    autotune_wire: str
    autotune_base: float
    autotune_step: float
    autotune_settle: float
    autotune_duration: float
    autotune_rule: str


def _number(spec: ParameterSpec, x: Any, ceiling: float) -> float:
    low, high = spec.bounds(ceiling)
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) \
            or not (low < x if spec.open_low else low <= x) or not x <= high:
        bracket = '(' if spec.open_low else '['
        raise ControlConfigError(f'parameter {spec.name} must be a number in {bracket}{low}, '
                                 f'{high}], got {x!r}')
    return float(x)


def build_settings(values: Mapping[str, Any], description: Any) -> ControllerSettings:
    """Check parameter values together and build the settings.

    ``values`` maps every name of :data:`SETTING_NAMES` to its value. Each number is checked
    against its range in :data:`SETTING_PARAMETERS`, then the rules across parameters.

    Raises
    ------
    ControlConfigError
        Naming the parameter and quoting its value (and the other value of a cross rule).
    KeyError
        If a name is missing from ``values``.
    """
    ceiling = current_ceiling(description)
    v = {spec.name: _number(spec, values[spec.name], ceiling) if spec.kind == _D
         else values[spec.name] for spec in SETTING_PARAMETERS}
    rate, stale = v['control_rate'], v['stale_timeout']
    if stale * rate < 2.0:
        raise ControlConfigError(f'parameter stale_timeout {stale!r} s must span at least two '
                                 f'control periods at control_rate {rate!r} Hz')
    idle = v['idle_rate']
    if idle != 0.0 and stale * min(idle, rate) < 2.0:
        raise ControlConfigError(f'parameter idle_rate {idle!r} Hz must give at least two '
                                 f'control periods in stale_timeout {stale!r} s (or be 0)')
    ti = math.inf if v['ti'] == 0.0 else v['ti']
    try:
        preheat = PreheatConfig(
            enabled=bool(v['preheat']), reference_current=v['preheat_reference_current'],
            floor_fraction=v['preheat_floor_fraction'],
            pulse_current=v['preheat_pulse_current'], pulse_time=v['preheat_pulse_time'],
            ramp_start_fraction=v['preheat_ramp_start_fraction'],
            ramp_time=v['preheat_ramp_time'])
        PidConfig(kp=v['kp'], ti=ti, td=v['td'])
    except ControlConfigError as exc:
        raise ControlConfigError(f'parameter {exc}') from None
    max_current = v['max_current']
    if preheat.enabled and preheat.floor > max_current:
        raise ControlConfigError(
            f'parameter preheat floor {preheat.floor!r} A (preheat_floor_fraction x '
            f'preheat_reference_current) exceeds max_current {max_current!r} A')
    wire = v['autotune_wire']
    if wire and wire not in description.wire_ids:
        raise ControlConfigError(f'parameter autotune_wire must be one of '
                                 f'{list(description.wire_ids)!r} (or empty), got {wire!r}')
    base, step = v['autotune_base'], v['autotune_step']
    if not step > base:
        raise ControlConfigError(f'parameter autotune_step {step!r} A must exceed autotune_base '
                                 f'{base!r} A')
    rule = v['autotune_rule']
    if rule not in RULES:
        raise ControlConfigError(f'parameter autotune_rule must be one of {sorted(RULES)!r}, '
                                 f'got {rule!r}')
    return ControllerSettings(
        control_rate=rate, idle_rate=idle, kp=v['kp'], ti=ti, td=v['td'], max_current=max_current,
        preheat=preheat, calibration=str(v['calibration']), stale_timeout=stale,
        state_rate=v['state_rate'], autotune_wire=wire, autotune_base=base, autotune_step=step,
        autotune_settle=v['autotune_settle'], autotune_duration=v['autotune_duration'],
        autotune_rule=rule)


def check_executor(kind: str) -> str:
    """``kind`` if it names an executor of :data:`sma_common.runtime.EXECUTORS`.

    Raises
    ------
    ValueError
        Otherwise.
    """
    if kind not in EXECUTORS:
        raise ValueError(f'parameter executor must be one of {EXECUTORS}, got {kind!r}')
    return kind


def check_sim_time(changes: Mapping[str, Any], current: bool) -> None:
    """Refuse a run-time change of ``use_sim_time`` (``current`` is its value).

    Raises
    ------
    ControlConfigError
        If ``changes`` sets it to another value.
    """
    if 'use_sim_time' in changes and changes['use_sim_time'] != current:
        raise ControlConfigError(
            f'parameter use_sim_time cannot change at run time (it is {current!r}): the time '
            f'base of the sample stamps would jump; set it at start (supervision runs on the '
            f'steady clock either way)')


def check_change(changes: Mapping[str, Any], values: Mapping[str, Any], description: Any,
                 start: ControllerSettings) -> ControllerSettings:
    """The settings after a run-time change ``changes`` (``values``: every setting with the
    change applied), checked against the rules that hold at run time.

    ``preset`` is for feed-forward robots only; ``stale_timeout`` may only be lowered below
    its value in ``start``.

    Raises
    ------
    ControlConfigError, KeyError
        Naming the parameter and the reason.
    """
    if 'preset' in changes and changes['preset']:
        if description.mode != 'feed_forward':
            raise ControlConfigError(f'parameter preset: robot {description.id!r} is closed '
                                     f'loop, presets are for feed-forward')
        preset_times(changes['preset'])
    settings = build_settings(values, description)
    if settings.stale_timeout > start.stale_timeout:
        raise ControlConfigError(
            f'parameter stale_timeout {settings.stale_timeout!r} s is above its start value '
            f'{start.stale_timeout!r} s: a longer timeout would weaken the stale-input and '
            f'lost-wire detection (at runtime it may only be lowered)')
    return settings


def apply_settings(loop: Any, s: ControllerSettings) -> None:
    """Hand the run-time settings ``s`` to ``loop`` (a :class:`sma_control.loop.ControlLoop`):
    gains, current limit, pre-heating, stale timeout (the calibration is the node's)."""
    loop.set_gains(s.kp, s.ti, s.td)
    loop.set_current_limit(s.max_current)
    loop.set_preheat(s.preheat)
    if loop.config.stale_timeout != s.stale_timeout:
        loop.config = replace(loop.config, stale_timeout=s.stale_timeout)


def load_sensing(name: str, description: Any) -> SelfSensing | None:
    """The self-sensing maps named by the ``calibration`` parameter.

    ``''`` picks the description's ``control.calibration`` file, else a shipped
    ``sma_control/calibrations/<robot id>.yaml``; ``'none'`` loads nothing.

    Raises
    ------
    ControlError
        If a named file is missing or unusable.
    """
    if name == 'none' or description.mode == 'feed_forward':
        return None
    if not name:
        named = str(description.block('control').get('calibration') or '')
        for candidate in ([named] if named else []) + [f'{description.id}.yaml']:
            path = calibration_path(candidate)
            if path.is_file():
                return SelfSensing.from_yaml(path, description)
        return None
    path = calibration_path(name)
    if not path.is_file():
        raise ControlConfigError(f'parameter calibration: no file {name!r} (nor a shipped '
                                 f'calibration of that name)')
    return SelfSensing.from_yaml(path, description)


def load_runtime_sensing(name: str, description: Any, start_mapped: frozenset[str]
                         ) -> SelfSensing | None:
    """:func:`load_sensing` for a run-time change of ``calibration``.

    Refuses a calibration that drops the self-sensing map of a wire that had one at start
    (``start_mapped``): its strain, and the ε_T limiter acting on it, would be lost.

    Raises
    ------
    ControlError
        If the file is missing or unusable, or a map is lost.
    """
    sensing = load_sensing(name, description)
    lost = sorted(start_mapped - (frozenset(sensing.maps) if sensing is not None
                                  else frozenset()))
    if lost:
        raise ControlConfigError(
            f'parameter calibration {name!r} has no self-sensing map for wires {lost!r}, '
            f'which had one at start: their strains and the eps_T strain limit acting on '
            f'them would be lost (at runtime the maps may be replaced, not removed)')
    return sensing


class RuntimeParameters:
    """The settings of one node from its start on: validated run-time changes, applied.

    ``values`` maps every name of :data:`SETTING_NAMES` to its start value; :attr:`start`
    (the run-time bounds of the safety parameters) and :attr:`sensing` (the calibration at
    start, :func:`load_sensing`) are built from it. A change is checked by :meth:`validate`
    (which also loads a changed calibration) and then made by :meth:`apply`.

    Raises (from the constructor)
    ------
    ControlError, KeyError
        For a bad value or calibration (the message names the parameter).
    """

    def __init__(self, values: Mapping[str, Any], description: Any) -> None:
        self.description = description
        self.start = build_settings(values, description)
        self.sensing = load_sensing(self.start.calibration, description)
        self._start_mapped = (frozenset(self.sensing.maps) if self.sensing is not None
                              else frozenset())
        self._pending_sensing: SelfSensing | None = None     # validated, applied next

    def validate(self, changes: Mapping[str, Any], values: Mapping[str, Any],
                 use_sim_time: bool, check_hold: Callable[[Mapping[str, Any]], None]
                 ) -> tuple[bool, str]:
        """Whether the run-time change ``changes`` (name -> value) may be made, and the
        reason if not. ``values``: every setting with the change applied; ``use_sim_time``
        its current value; ``check_hold(changes)`` raises :class:`ControlError` for a
        parameter an ``~/autotune`` run holds. A changed calibration is loaded here."""
        try:
            check_sim_time(changes, use_sim_time)
            check_hold(changes)
            settings = check_change(changes, values, self.description, self.start)
            if 'calibration' in changes:
                self._pending_sensing = load_runtime_sensing(
                    settings.calibration, self.description, self._start_mapped)
        except (ControlError, KeyError) as exc:
            return False, str(exc)
        return True, ''

    def apply(self, loop: Any, names: Collection[str], values: Mapping[str, Any], preset: str,
              log: Callable[[str], None]) -> ControllerSettings:
        """Make the validated change of the parameters ``names`` on ``loop`` (a
        :class:`sma_control.loop.ControlLoop`; ``values``: every setting, ``preset`` the
        value of ``preset``): the settings (:func:`apply_settings`), the calibration
        :meth:`validate` loaded, a preset's activation times; ``log(text)`` logs at info.
        The settings in force after it."""
        settings = build_settings(values, self.description)
        apply_settings(loop, settings)
        if 'calibration' in names:
            sensing = self._pending_sensing
            loop.set_sensing(sensing)
            log(f'calibration: {sensing.source if sensing is not None else "none"!r}')
        if 'preset' in names and preset:
            sched = loop.set_activation_times(preset_times(preset))
            log(f'preset {preset!r}: {len(sched)} activations queued, '
                f'{sum(a.duration for a in sched):.1f} s of heating')
        return settings


def resolve_node(name: str, namespace: str) -> str:
    """Fully qualified name of node ``name`` (``driver_node``; relative: in ``namespace``)."""
    if name.startswith('/'):
        return name
    return f"{namespace.rstrip('/')}/{name}"


#: ``--help`` of ``ros2 run sma_control controller``
USAGE = """\
usage: ros2 run sma_control controller [-h] [--ros-args -p NAME:=VALUE ... -r __ns:=/NS]

The sma_controller node: self-sensing PID with pre-heating on wire resistance (closed-loop
robots) or the feed-forward activation schedule (atbr_tendril).

parameters (-p NAME:=VALUE):
  robot            shipped robot id (goergen_3wire, fish_3segment, atbr_tendril) or YAML path
  executor         events (default, rclpy.experimental.EventsExecutor) or single
  thread_priority  SCHED_FIFO priority 1-99 of every thread (default 0: normal scheduler)
  driver_node      the driver whose /diagnostics status says when it drives no current
                   (default sma_driver, in this node's namespace)
  control_rate     control steps per second [Hz] (wire_states decimated to it)
  idle_rate        control steps per second [Hz] while no setpoint is held (default 20;
                   0 = control_rate always)
  kp, ti, td       PID gains [A per unit strain], [s] (ti 0 = no integral), [s]
  max_current      output limit of every wire [A] (never above the description limit)
  preheat, preheat_reference_current, preheat_floor_fraction, preheat_pulse_current,
  preheat_pulse_time, preheat_ramp_start_fraction, preheat_ramp_time
                   pre-heating (fish paper): floor, activation pulse, ramp
  calibration      self-sensing calibration YAML ('' = shipped, 'none' = no maps)
  stale_timeout    no valid wire_states for this long [s] (steady clock) -> zero command
                   once, then silent; at most 2 s, at runtime never above its start value
  state_rate       rate of ~/state [Hz] (0 = every step)
  autotune_wire, autotune_base, autotune_step, autotune_settle, autotune_duration,
  autotune_rule    open-loop identification step of ~/autotune [A], [s], rule (held, with
                   kp, ti, td, while a run is in progress)
  use_sim_time     ROS time for stamps only (supervision is on the steady clock); start-up
                   only, a change at run time is refused
  preset           feed-forward robots: ATBR Table I trial a-f to run

subscribes:  wire_states (sensor_msgs/JointState), setpoint/sections (JointState
             <section>/kappa [1/m], <section>/phi [rad]), setpoint/wires (JointState [Ohm])
publishes:   current_command (std_msgs/Float64MultiArray [A]), wire_strain (JointState),
             ~/state (JointState), /diagnostics (diagnostic_msgs/DiagnosticArray)
services:    ~/autotune, ~/clear (std_srvs/Trigger)

exit codes: 0 on Ctrl-C or SIGTERM (after one zero command), 2 on a bad robot, parameter or
calibration (one line on stderr).
"""
