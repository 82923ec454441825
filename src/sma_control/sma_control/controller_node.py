"""The ``sma_controller`` node: wire states in, current commands and self-sensed strains out.

``ros2 run sma_control controller [--ros-args -p robot:=... -p kp:=... ...]``

A thin adapter over :class:`sma_control.loop.ControlLoop` (the whole control law). Every
``wire_states`` sample (sensor_msgs/JointState from the driver: ``position`` = resistance [Ω],
NaN when not measurable, ``effort`` = current [A]) is one control step, timed by the sample's
stamp. The step is event-driven rather than timer-driven: the controller then acts on every
sample the moment it arrives (one DDS hop of latency, no beating between two unsynchronised
clocks), and the PID integrates the true sample period. ``control_rate`` decimates the input
when the driver samples faster than the control law should run.

Publishes ``current_command`` (std_msgs/Float64MultiArray, A per wire in description order),
``wire_strain`` (JointState, ``position`` = self-sensed strain [1], stamped with the sample
stamp), ``~/state`` (JointState for plotting, layout in :data:`STATE_FIELDS`) and
``/diagnostics``. Subscribes ``setpoint/sections`` (``<section>/kappa`` [1/m],
``<section>/phi`` [rad]) and ``setpoint/wires`` (target resistance [Ω] per wire id).

Stale input: when no valid ``wire_states`` sample has arrived for ``stale_timeout`` the node
publishes one all-zero ``current_command`` (an explicit safe state at once, rather than the
last command held until the driver's watchdog expires), then publishes nothing until fresh
samples arrive, so the driver's command watchdog owns the safe state; diagnostics report
ERROR. Setpoints are kept and control resumes bumplessly on the next sample. The watch, the
diagnostics timer and every arrival time run on the steady (monotonic) clock whatever
``use_sim_time`` says (ROS time only stamps messages), and a run-time change of
``use_sim_time`` is refused with a reason.

Implausible samples: a sample with a physically impossible value
(:func:`sma_control.measurement.check_sample`: a resistance or current outside the wire's band
from the robot description, inf, a finite resistance with a NaN current; a NaN resistance alone
is a wire without current, as the topic contract says) is dropped whole before anything of it
enters a state, counted and reported WARN (``dropped_samples``, ``last_dropped_sample``); the
next valid sample continues as after a lost one. A non-finite current about to be published is
replaced by 0 A for that wire, counted (``nonfinite_outputs``) and reported ERROR.

Setpoints are validated in their callback (a bad one is rejected, counted and reported at
once) and stored, the newest per section; they take effect on the next control step. A flood
of setpoints therefore costs one cheap callback per message and never one control-law call
each, and the subscriptions keep only the last few messages.

A driven wire whose resistance stays unmeasurable (NaN/inf) for longer than
``stale_timeout`` while current is commanded on it has failed (broken wire, open connector):
the node commands 0 A on it, drops its section's setpoint (the other wires of that section go
idle, the other sections keep theirs), refuses setpoints for that section and reports the wire
ERROR. It recovers when the wire's resistance reads again for ``stale_timeout`` (the driver
keeps a sensing current on it) or on ``~/clear``; the section's setpoint must then be sent
again.

The node watches its consumer: once the kinematics node has answered ``wire_strain`` on
``sections``, a silence of ``sections`` longer than :data:`KINEMATICS_TIMEOUT` while strains are
published is reported WARN in the status ``sma_controller: kinematics`` (and OK again when it
returns). A killed process is caught this way within about a second; its DDS subscription
would linger for the discovery lease (about 20 s).

No callback exception ends the spin: it is caught, counted, logged (throttled) and reported;
in the control step the node commands zero for that sample.

Services: ``~/autotune`` (std_srvs/Trigger: open-loop step on ``autotune_wire``, FOPDT fit,
tuning rule, the gains set as parameters and quoted in the response; one run at a time, a
concurrent call refused with the reason; the run holds ``kp``, ``ti``, ``td`` and the
``autotune_*`` parameters, whose changes are refused until it ends; a fit outside the physical
bounds of the wire, :func:`sma_control.identification.check_fopdt`, is refused and the gains
stay), ``~/clear``
(std_srvs/Trigger: drop every setpoint). The ``preset`` parameter runs an ATBR Table I trial
(``a``-``f``) on feed-forward robots.
"""

from __future__ import annotations

import array
import math
import sys
import threading
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterType, SetParametersResult
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from sma_kinematics.errors import RobotDescriptionError
from sma_kinematics.robot_description import load_robot
from sma_kinematics.runtime import (EXECUTORS, THREAD_PRIORITY_RANGE, StopSignals, freeze_heap,
                                    make_executor, set_thread_priority)
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from .errors import ControlConfigError, ControlError, SetpointError
from .feedforward import TABLE_I_TRIALS, preset_times
from .identification import RULES, StepData, check_fopdt, fit_fopdt, tune
from .loop import ControlLoop, LoopConfig, calibration_path
from .measurement import SampleFault, check_sample, describe_faults, nominal_resistance
from .pid import PidConfig
from .preheat import PreheatConfig
from .self_sensing import SelfSensing
from .types import FopdtModel, LoopOutput, WireMode
from sma_kinematics.parameters import descriptor as _descriptor

NODE_NAME = 'sma_controller'
EXIT_BAD_CONFIG = 2
DIAGNOSTICS_PERIOD = 1.0        # s between periodic /diagnostics
LOG_THROTTLE = 1.0              # s between repeated log lines of one kind
REJECT_WARN_TIME = 2.0          # s a rejected setpoint keeps the node status at WARN
DROP_WARN_TIME = 2.0            # s a dropped (implausible) sample keeps the node status at WARN
OUTPUT_ERROR_TIME = 2.0         # s a replaced non-finite output keeps the node status at ERROR
AUTOTUNE_THREADS = 4            # threads serving ~/autotune: a concurrent call is refused at once
#: parameters a running ~/autotune holds (refused until it ends): its own settings, and the
#: gains it will set
AUTOTUNE_HELD = frozenset({'kp', 'ti', 'td', 'autotune_wire', 'autotune_base', 'autotune_step',
                           'autotune_settle', 'autotune_duration', 'autotune_rule'})
EVENT_DIAG_PERIOD = 0.2         # s between event-triggered /diagnostics (rejects, clamps)
KINEMATICS_TIMEOUT = 1.0        # s without ``sections`` while wire_strain flows: kinematics lost
SPIN_TIMEOUT = 0.1              # s, longest wait in spin_once: the reaction time to a signal
SETPOINT_DEPTH = 5              # KEEP_LAST depth of the setpoint subscriptions
CONTROL_RATE_RANGE = (1.0, 2000.0)
#: s, hard ceiling of ``stale_timeout`` (at start; at runtime it is also bounded by its start
#: value): the longest the node goes on driving a wire whose resistance is lost, the same
#: bound as the driver's command watchdog
STALE_TIMEOUT_CEILING = 2.0

#: Fields of ``~/state``: one JointState entry ``<wire>/<field>`` per wire and field, value in
#: ``position``. setpoint, measurement, error [Ω] (error = measurement - setpoint); p, i, d
#: [A] PID terms; command [A]; strain [1] self-sensed; mode: index into :data:`MODE_CODES`.
STATE_FIELDS = ('setpoint', 'measurement', 'error', 'p', 'i', 'd', 'command', 'strain', 'mode')
#: ``mode`` codes of ``~/state``, in this order: 0 idle, 1 floor, 2 pulse, 3 ramp, 4 active,
#: 5 limited, 6 feed_forward, 7 hold, 8 autotune (open-loop identification step).
MODE_CODES = tuple(m.value for m in WireMode) + ('autotune',)

_D, _I, _S, _B = (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_INTEGER,
                  ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_BOOL)
_OK, _WARN, _ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def _float_array(values: np.ndarray) -> array.array:
    out = array.array('d')
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def _stamp_seconds(stamp: Any) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


@dataclass(frozen=True)
class ControllerSettings:
    """Validated run-time parameters of the node (SI units).

    ``ti`` = 0 in the parameter means no integral action (``math.inf`` here).
    """

    control_rate: float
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


def build_settings(values: Mapping[str, Any], description: Any) -> ControllerSettings:
    """Check parameter values together and build the settings.

    Raises
    ------
    ControlConfigError
        Naming the parameter and quoting its value (and the other value of a cross rule).
    """
    v = dict(values)

    def number(name: str, low: float, high: float, *, open_low: bool = False) -> float:
        x = v[name]
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) \
                or not (low < x if open_low else low <= x) or not x <= high:
            bracket = '(' if open_low else '['
            raise ControlConfigError(f'parameter {name} must be a number in {bracket}{low}, '
                                     f'{high}], got {x!r}')
        return float(x)

    ceiling = max(w.max_current for w in description.wires)
    rate = number('control_rate', *CONTROL_RATE_RANGE)
    kp = number('kp', 0.0, 1.0e6)
    ti = number('ti', 0.0, 1.0e4)
    td = number('td', 0.0, 1.0e3)
    max_current = number('max_current', 0.0, ceiling, open_low=True)
    stale = number('stale_timeout', 0.0, STALE_TIMEOUT_CEILING, open_low=True)
    if stale * rate < 2.0:
        raise ControlConfigError(f'parameter stale_timeout {stale!r} s must span at least two '
                                 f'control periods at control_rate {rate!r} Hz')
    state_rate = number('state_rate', 0.0, CONTROL_RATE_RANGE[1])
    try:
        preheat = PreheatConfig(
            enabled=bool(v['preheat']),
            reference_current=number('preheat_reference_current', 0.0, ceiling),
            floor_fraction=number('preheat_floor_fraction', 0.0, 1.0),
            pulse_current=number('preheat_pulse_current', 0.0, ceiling),
            pulse_time=number('preheat_pulse_time', 0.0, 10.0),
            ramp_start_fraction=number('preheat_ramp_start_fraction', 0.0, 1.0),
            ramp_time=number('preheat_ramp_time', 0.0, 10.0))
        PidConfig(kp=kp, ti=math.inf if ti == 0.0 else ti, td=td)
    except ControlConfigError as exc:
        raise ControlConfigError(f'parameter {exc}') from None
    if preheat.enabled and preheat.floor > max_current:
        raise ControlConfigError(
            f'parameter preheat floor {preheat.floor!r} A (preheat_floor_fraction x '
            f'preheat_reference_current) exceeds max_current {max_current!r} A')
    wire = v['autotune_wire']
    if wire and wire not in description.wire_ids:
        raise ControlConfigError(f'parameter autotune_wire must be one of '
                                 f'{list(description.wire_ids)!r} (or empty), got {wire!r}')
    base = number('autotune_base', 0.0, ceiling)
    step = number('autotune_step', 0.0, ceiling, open_low=True)
    if not step > base:
        raise ControlConfigError(f'parameter autotune_step {step!r} A must exceed autotune_base '
                                 f'{base!r} A')
    rule = v['autotune_rule']
    if rule not in RULES:
        raise ControlConfigError(f'parameter autotune_rule must be one of {sorted(RULES)!r}, '
                                 f'got {rule!r}')
    return ControllerSettings(
        control_rate=rate, kp=kp, ti=math.inf if ti == 0.0 else ti, td=td,
        max_current=max_current, preheat=preheat, calibration=str(v['calibration']),
        stale_timeout=stale, state_rate=state_rate, autotune_wire=wire, autotune_base=base,
        autotune_step=step, autotune_settle=number('autotune_settle', 0.1, 30.0),
        autotune_duration=number('autotune_duration', 0.5, 120.0), autotune_rule=rule)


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


@dataclass
class AutotuneRun:
    """One ``~/autotune`` identification step.

    Created by the service thread under ``ControllerNode._autotune_lock`` (the check that no
    run is in progress and the start are one step); then driven by the control thread, which
    alone writes the record. ``settings`` is the snapshot of the parameters the run holds
    (``autotune_*`` and the rule; ``max_current`` stays live so that lowering it applies at
    once).
    """

    settings: ControllerSettings
    wire: str
    j: int
    done: threading.Event = field(default_factory=threading.Event)
    start: float | None = None                  # s, stamp of the run's first sample
    t: list[float] = field(default_factory=list)     # s since start
    u: list[float] = field(default_factory=list)     # A, step current
    y: list[float] = field(default_factory=list)     # Ω, measured resistance
    result: tuple[bool, str] = (False, 'autotune did not finish')
    finishing: bool = False                     # identifying and applying (control thread)


class ControllerNode(Node):
    """The controller node (see the module docstring).

    Raises (from the constructor)
    ------
    RobotDescriptionError, ControlError
        For a bad robot, calibration or parameter (the message names the value).
    """

    def __init__(self, **kwargs: Any):
        super().__init__(NODE_NAME, **kwargs)
        # supervision runs on the steady clock whatever use_sim_time says: a /clock that
        # stops, runs slow or never comes must not stop the stale-input watch
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        robot = self.declare_parameter('robot', 'goergen_3wire', _descriptor(
            'shipped robot id or robot description YAML path', _S, read_only=True)).value
        self.executor_kind = self.declare_parameter('executor', 'events', _descriptor(
            f'executor spinning the node, one of {EXECUTORS} (events: '
            'rclpy.experimental.EventsExecutor, lowest latency)', _S, read_only=True)).value
        if self.executor_kind not in EXECUTORS:
            raise ValueError(f'parameter executor must be one of {EXECUTORS}, got '
                             f'{self.executor_kind!r}')
        self.thread_priority = self.declare_parameter('thread_priority', 0, _descriptor(
            'SCHED_FIFO priority of every thread of the process, 1-99 (0: the normal '
            'scheduler); needs CAP_SYS_NICE or an rtprio limit', _I, read_only=True,
            int_range=THREAD_PRIORITY_RANGE)).value
        self.description = load_robot(robot)
        d = self.description
        self.wire_ids = list(d.wire_ids)
        self.n = len(self.wire_ids)
        self._wire_index = {w: j for j, w in enumerate(self.wire_ids)}
        self._section_index = {s: i for i, s in enumerate(d.section_ids)}
        self._nominal_resistance = nominal_resistance(d)     # Ω per wire, NaN if unknown
        base = LoopConfig.from_description(d, load_calibration=False)
        self._declare_parameters(base)
        self.settings = build_settings(self._values(), d)
        self.start_settings = self.settings     # runtime bounds of the safety parameters
        sensing = load_sensing(self.settings.calibration, d)
        self._start_mapped = frozenset(sensing.maps) if sensing is not None else frozenset()
        self.loop = ControlLoop(d, replace(base, sensing=sensing,
                                           stale_timeout=self.settings.stale_timeout))
        self._apply_settings(self.settings, reload_calibration=False)

        # run-time state
        self._names: list[str] | None = None        # last wire_states name list
        self._order: np.ndarray | None = None       # message index of each description wire
        self._last_stamp: float | None = None        # s, stamp of the last control step
        self._next_due = -math.inf
        self._last_arrival: float | None = None      # s (steady) of the last valid sample
        self._stale = False
        self._stale_events = 0
        self._samples = 0
        self._steps = 0
        self._bad_samples = 0
        self._bad_sample_reason = ''
        self._rejected = 0
        self._last_reject_reason = ''
        self._last_reject_time = -math.inf
        self._clamped = 0
        self._clamp_active: dict[str, str] = {}      # section/wire -> message while clamped
        self._log_times: dict[str, float] = {}
        self._last_output: LoopOutput | None = None
        self._last_state_pub = -math.inf
        self._last_level: int | None = None
        self._autotune: AutotuneRun | None = None
        self._autotune_lock = threading.Lock()       # service thread vs control thread
        self._autotune_result = ''
        # implausible samples dropped (sma_control.measurement) and non-finite outputs
        self._dropped = 0
        self._last_dropped = ''
        self._last_drop_time = -math.inf
        self._nonfinite_outputs = 0
        self._last_nonfinite = ''
        self._last_nonfinite_time = -math.inf
        self._last_currents = np.zeros(self.n)
        self._pending_sensing: SelfSensing | None = None
        self._input_period = math.nan                # s, mean spacing of incoming samples
        self._last_input_stamp: float | None = None
        # setpoints: validated and stored per section, applied on the next control step;
        # entries ('shape', (kappa, phi)) or ('wires', {wire: resistance})
        self._pending: dict[str, tuple[str, Any]] = {}
        self._in_force: dict[str, tuple[str, Any]] = {}
        self._last_event_diag = -math.inf
        # failed wires (resistance lost while driven)
        self._unmeasured_since = np.full(self.n, np.nan)    # s, stamp of the first NaN
        self._readable_since = np.full(self.n, np.nan)      # s, failed wire reading again
        self._failed: dict[int, str] = {}
        self._failures = 0
        # callback exceptions
        self._internal_errors = 0
        self._last_internal_error = ''
        self._last_internal_time = -math.inf
        # the consumer of wire_strain (kinematics answers on sections)
        self._sections_seen: float | None = None     # s (steady) of the last sections
        self._last_strain_pub = -math.inf
        self._kinematics_lost = False

        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_command = self.create_publisher(Float64MultiArray, 'current_command', reliable)
        self.pub_strain = self.create_publisher(JointState, 'wire_strain', reliable)
        self.pub_state = self.create_publisher(JointState, '~/state', reliable)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', reliable)
        setpoints = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SETPOINT_DEPTH,
                               reliability=ReliabilityPolicy.RELIABLE)
        guard = self._guarded
        self.create_subscription(JointState, 'wire_states',
                                 guard('wire_states', self._on_wire_states, self._step_failed),
                                 qos_profile_sensor_data)
        self.create_subscription(JointState, 'setpoint/sections',
                                 guard('setpoint/sections', self._on_section_setpoint),
                                 setpoints)
        self.create_subscription(JointState, 'setpoint/wires',
                                 guard('setpoint/wires', self._on_wire_setpoint), setpoints)
        # raw: only the arrival time matters (no deserialisation)
        self.create_subscription(JointState, 'sections', guard('sections', self._on_sections),
                                 qos_profile_sensor_data, raw=True)
        # ~/autotune blocks for the whole step: it is served by a helper node spun in a
        # thread of its own (see serve_autotune), so the control callbacks keep running in
        # order on the main executor
        self.create_service(Trigger, '~/clear', guard('~/clear', self._on_clear,
                                                      self._service_failed))
        self.add_on_set_parameters_callback(guard('set_parameters', self._validate_parameters,
                                                  self._parameters_failed))
        self.add_post_set_parameters_callback(guard('parameters', self._apply_parameters))
        self.create_timer(DIAGNOSTICS_PERIOD, guard('diagnostics', self._publish_diagnostics),
                          clock=self._steady)
        self._stale_timer = self.create_timer(self._watch_period(),
                                              guard('input watch', self._watch_input),
                                              clock=self._steady)

        self._command_msg = Float64MultiArray()
        self._strain_msg = JointState()
        self._strain_msg.name = self.wire_ids
        self._state_msg = JointState()
        self._state_msg.name = [f'{w}/{f}' for w in self.wire_ids for f in STATE_FIELDS]
        self.get_logger().info(
            f'robot {d.id!r} ({d.mode}), {self.n} channels, control_rate '
            f'{self.settings.control_rate:g} Hz, calibration '
            f'{sensing.source if sensing is not None else "none"!r}')

    # parameters ---------------------------------------------------------------------------
    def _declare_parameters(self, base: LoopConfig) -> None:
        d = self.description
        ceiling = max(w.max_current for w in d.wires)
        pre = base.preheat
        rate = float(d.block('control').get('rate', 200.0))
        p = self.declare_parameter
        p('control_rate', rate, _descriptor(
            'control steps per second [Hz]: every wire_states sample is a step, decimated to '
            'this rate', _D, float_range=CONTROL_RATE_RANGE))
        p('kp', float(base.pid.kp), _descriptor(
            'proportional gain [A per unit strain]; live-tunable', _D, float_range=(0.0, 1.0e6)))
        p('ti', 0.0 if math.isinf(base.pid.ti) else float(base.pid.ti), _descriptor(
            'integral time [s]; 0 = no integral action', _D, float_range=(0.0, 1.0e4)))
        p('td', float(base.pid.td), _descriptor(
            'derivative time [s] (derivative on the filtered measurement)', _D,
            float_range=(0.0, 1.0e3)))
        p('max_current', float(ceiling), _descriptor(
            f'output limit [A] of every wire, (0, {ceiling}]; the description limit of each '
            'wire always applies', _D, float_range=(0.0, ceiling)))
        p('preheat', bool(pre.enabled), _descriptor(
            'pre-heating (fish paper): floor current, activation pulse, ramp', _B))
        p('preheat_reference_current', float(pre.reference_current), _descriptor(
            'current the pre-heat fractions refer to [A]', _D, float_range=(0.0, ceiling)))
        p('preheat_floor_fraction', float(pre.floor_fraction), _descriptor(
            'floor of every wire of a controlled section, fraction of the reference [1]', _D,
            float_range=(0.0, 1.0)))
        p('preheat_pulse_current', float(pre.pulse_current), _descriptor(
            'activation pulse current [A]', _D, float_range=(0.0, ceiling)))
        p('preheat_pulse_time', float(pre.pulse_time), _descriptor(
            'activation pulse duration [s]', _D, float_range=(0.0, 10.0)))
        p('preheat_ramp_start_fraction', float(pre.ramp_start_fraction), _descriptor(
            'start of the ramp after the pulse, fraction of the PID output [1]', _D,
            float_range=(0.0, 1.0)))
        p('preheat_ramp_time', float(pre.ramp_time), _descriptor(
            'duration of the ramp to the PID output [s]', _D, float_range=(0.0, 10.0)))
        p('calibration', '', _descriptor(
            "self-sensing calibration YAML: a path or a shipped name; '' = the robot's "
            "control.calibration or sma_control/calibrations/<robot>.yaml; 'none' = no maps",
            _S))
        p('stale_timeout', float(base.stale_timeout), _descriptor(
            'no wire_states sample for this long [s] -> stop commanding, diagnostics ERROR; '
            'at runtime never above its start value', _D,
            float_range=(0.0, STALE_TIMEOUT_CEILING)))
        p('state_rate', 50.0, _descriptor(
            'rate of ~/state [Hz]; 0 = every control step', _D,
            float_range=(0.0, CONTROL_RATE_RANGE[1])))
        p('autotune_wire', self.wire_ids[0], _descriptor(
            f'wire ~/autotune identifies, one of {self.wire_ids}', _S))
        p('autotune_base', float(pre.floor), _descriptor(
            'current before the identification step [A]', _D, float_range=(0.0, ceiling)))
        p('autotune_step', float(min(0.5 * ceiling, ceiling)), _descriptor(
            'current of the identification step [A]', _D, float_range=(0.0, ceiling)))
        p('autotune_settle', 1.0, _descriptor(
            'time at autotune_base before the step [s]', _D, float_range=(0.1, 30.0)))
        p('autotune_duration', 4.0, _descriptor(
            'time recorded after the step [s]', _D, float_range=(0.5, 120.0)))
        p('autotune_rule', 'zn', _descriptor(
            f'tuning rule, one of {sorted(RULES)}', _S))
        p('preset', '', _descriptor(
            f'feed-forward robots: set to an ATBR Table I trial {sorted(TABLE_I_TRIALS)} to '
            'queue its activation times', _S))

    _SETTING_NAMES = ('control_rate', 'kp', 'ti', 'td', 'max_current', 'preheat',
                      'preheat_reference_current', 'preheat_floor_fraction',
                      'preheat_pulse_current', 'preheat_pulse_time',
                      'preheat_ramp_start_fraction', 'preheat_ramp_time', 'calibration',
                      'stale_timeout', 'state_rate', 'autotune_wire', 'autotune_base',
                      'autotune_step', 'autotune_settle', 'autotune_duration', 'autotune_rule')

    def _values(self, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
        out = {name: self.get_parameter(name).value for name in self._SETTING_NAMES}
        out.update(overrides or {})
        return out

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes = {prm.name: prm.value for prm in params}
        try:
            if 'use_sim_time' in changes \
                    and changes['use_sim_time'] != self.get_parameter('use_sim_time').value:
                raise ControlConfigError(
                    f'parameter use_sim_time cannot change at run time (it is '
                    f'{self.get_parameter("use_sim_time").value!r}): the time base of the '
                    f'sample stamps would jump; set it at start (supervision runs on the '
                    f'steady clock either way)')
            run = self._autotune
            held = sorted(AUTOTUNE_HELD & set(changes))
            if run is not None and not run.finishing and held:
                raise ControlConfigError(
                    f'parameters {held!r} are held by the running autotune of {run.wire!r} '
                    f'until it ends (~{self._autotune_left(run):.1f} s left); set them after')
            if 'preset' in changes and changes['preset']:
                if self.description.mode != 'feed_forward':
                    raise ControlConfigError(f'parameter preset: robot {self.description.id!r} '
                                             f'is closed loop, presets are for feed-forward')
                preset_times(changes['preset'])
            settings = build_settings(self._values(changes), self.description)
            start = self.start_settings.stale_timeout
            if settings.stale_timeout > start:
                raise ControlConfigError(
                    f'parameter stale_timeout {settings.stale_timeout!r} s is above its start '
                    f'value {start!r} s: a longer timeout would weaken the stale-input and '
                    f'lost-wire detection (at runtime it may only be lowered)')
            if 'calibration' in changes:
                sensing = load_sensing(settings.calibration, self.description)
                self._check_calibration(settings.calibration, sensing)
                self._pending_sensing = sensing
        except (ControlError, KeyError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _check_calibration(self, name: str, sensing: SelfSensing | None) -> None:
        """Refuse a runtime calibration that drops the self-sensing map of a wire that had
        one at start: its strain, and the ε_T limiter acting on it, would be lost."""
        lost = sorted(self._start_mapped - (frozenset(sensing.maps) if sensing is not None
                                            else frozenset()))
        if lost:
            raise ControlConfigError(
                f'parameter calibration {name!r} has no self-sensing map for wires {lost!r}, '
                f'which had one at start: their strains and the eps_T strain limit acting on '
                f'them would be lost (at runtime the maps may be replaced, not removed)')

    def _apply_parameters(self, params: list[Parameter]) -> None:
        names = {prm.name for prm in params}
        self.settings = build_settings(self._values(), self.description)
        self._apply_settings(self.settings, reload_calibration='calibration' in names)
        if 'preset' in names:
            preset = self.get_parameter('preset').value
            if preset:
                sched = self.loop.set_activation_times(preset_times(preset))
                self.get_logger().info(
                    f'preset {preset!r}: {len(sched)} activations queued, '
                    f'{sum(a.duration for a in sched):.1f} s of heating')
        if 'stale_timeout' in names or 'control_rate' in names:
            self.destroy_timer(self._stale_timer)
            self._stale_timer = self.create_timer(self._watch_period(),
                                                  self._guarded('input watch',
                                                                self._watch_input),
                                                  clock=self._steady)
        with self._autotune_lock:
            run = self._autotune
            if run is not None and run.start is None:
                # a change validated just before a run was started, applied just after:
                # the run, which has not taken a sample yet, holds the new values
                wire = self.settings.autotune_wire or self.wire_ids[0]
                run.settings, run.wire, run.j = self.settings, wire, self._wire_index[wire]

    def _apply_settings(self, s: ControllerSettings, reload_calibration: bool) -> None:
        loop = self.loop
        loop.set_gains(s.kp, s.ti, s.td)
        loop.set_current_limit(s.max_current)
        loop.set_preheat(s.preheat)
        if loop.config.stale_timeout != s.stale_timeout:
            loop.config = replace(loop.config, stale_timeout=s.stale_timeout)
        if reload_calibration:
            sensing = getattr(self, '_pending_sensing', None)
            loop.set_sensing(sensing)
            self.get_logger().info(f'calibration: '
                                   f'{sensing.source if sensing is not None else "none"!r}')

    def _watch_period(self) -> float:
        return max(min(self.settings.stale_timeout / 4.0, 0.1), 0.005)

    # logging helpers ----------------------------------------------------------------------
    def _throttled(self, key: str, level: str, text: str) -> None:
        """Log ``text`` at ``level`` ('error', 'warning' or 'info') at most once per
        :data:`LOG_THROTTLE` per ``key``.

        One call site per severity: rclpy remembers the severity of each logging call site
        and raises ValueError when one site logs at another level.
        """
        now = self._now()
        if now - self._log_times.get(key, -math.inf) < LOG_THROTTLE:
            return
        self._log_times[key] = now
        logger = self.get_logger()
        if level == 'error':
            logger.error(text)
        elif level == 'warning':
            logger.warning(text)
        else:
            logger.info(text)

    def _guarded(self, what: str, callback: Any, on_error: Any = None) -> Any:
        """``callback`` wrapped so that no exception escapes into the executor.

        An exception is counted, logged (throttled, one line) and reported on
        ``/diagnostics``; ``on_error`` (called with the callback's arguments) then gives the
        return value and the safe reaction.
        """
        def call(*args: Any) -> Any:
            try:
                return callback(*args)
            except Exception as exc:      # noqa: BLE001 -- a callback must not end the spin
                self._internal_error(what, exc)
                return on_error(*args) if on_error is not None else None
        return call

    def _internal_error(self, what: str, exc: BaseException) -> None:
        self._internal_errors += 1
        text = ' '.join(f'{type(exc).__name__}: {exc}'.split())
        self._last_internal_error = f'{what}: {text}'
        self._last_internal_time = self._now()
        try:
            self._throttled(f'internal {what}', 'error',
                            f'{what} callback failed ({self._internal_errors} so far): {text}')
        except Exception:                 # noqa: BLE001 -- logging itself must not end it
            pass

    def _step_failed(self, msg: JointState) -> None:
        """Safe reaction to a failed control step: zero current on every wire."""
        self._last_currents = np.zeros(self.n)
        self._command_msg.data = _float_array(self._last_currents)
        self.pub_command.publish(self._command_msg)

    @staticmethod
    def _service_failed(request: Any, response: Any) -> Any:
        response.success = False
        response.message = 'internal error (see the node log and /diagnostics)'
        return response

    def _parameters_failed(self, params: list[Parameter]) -> SetParametersResult:
        return SetParametersResult(successful=False,
                                   reason=f'internal error: {self._last_internal_error}')

    def _event_diagnostics(self) -> None:
        """Publish /diagnostics after an event (reject, clamp), at most every
        :data:`EVENT_DIAG_PERIOD` (a flood of bad setpoints stays cheap)."""
        now = self._now()
        if now - self._last_event_diag >= EVENT_DIAG_PERIOD:
            self._last_event_diag = now
            self._publish_diagnostics()

    def _now(self) -> float:
        """Steady (monotonic) time [s]: arrival times, timeouts, throttles. The node's ROS
        clock (``use_sim_time``) only stamps messages."""
        return self._steady.now().nanoseconds * 1e-9

    def _reject(self, topic: str, reason: str) -> None:
        self._rejected += 1
        self._last_reject_reason = f'{topic}: {reason}'
        self._last_reject_time = self._now()
        self._throttled(f'reject {topic}', 'warning',
                        f'{topic} rejected ({self._rejected} so far): {reason}')
        self._event_diagnostics()

    def _note_clamp(self, key: str, clamped: bool, message: str) -> None:
        if clamped:
            self._clamped += 1
            self._clamp_active[key] = message
            self._throttled(f'clamp {key}', 'warning', f'setpoint clamped: {message}')
        else:
            self._clamp_active.pop(key, None)

    # setpoints ----------------------------------------------------------------------------
    def _on_section_setpoint(self, msg: JointState) -> None:
        """Validate and store (applied on the next control step)."""
        topic = 'setpoint/sections'
        try:
            targets = self._parse_sections(msg)
            if not self.loop.feed_forward and self.loop.config.sensing is None:
                raise SetpointError(
                    'no self-sensing calibration loaded (parameter calibration): section '
                    'setpoints need the resistance -> strain maps; use setpoint/wires')
            for sid in targets:
                self._refuse_failed(sid)
        except (SetpointError, ControlError, ValueError) as exc:
            self._reject(topic, str(exc))
            return
        for sid, value in targets.items():
            self._pending[sid] = ('shape', value)

    def _refuse_failed(self, section: str) -> None:
        failed = [self.wire_ids[j] for j in self._failed
                  if self.description.wires[j].section == section]
        if failed:
            raise SetpointError(
                f'section {section!r} has failed wire(s) {failed!r} (resistance not '
                f'measurable while driven): setpoints refused until their readings return or '
                f'~/clear')

    def _parse_sections(self, msg: JointState) -> dict[str, tuple[float, float]]:
        if len(msg.position) != len(msg.name) or not msg.name:
            raise SetpointError(f'need one position per name, got {len(msg.name)} names and '
                                f'{len(msg.position)} positions')
        fields: dict[str, dict[str, float]] = {}
        for name, value in zip(msg.name, msg.position):
            section, _, field = name.rpartition('/')
            if section not in self._section_index or field not in ('kappa', 'phi'):
                raise SetpointError(
                    f'unknown name {name!r}; expected <section>/kappa or <section>/phi with '
                    f'sections {list(self._section_index)!r}')
            if not math.isfinite(value):
                raise SetpointError(f'{name!r} must be finite, got {value!r}')
            fields.setdefault(section, {})[field] = float(value)
        out = {}
        for section, f in fields.items():
            if 'kappa' not in f:
                raise SetpointError(f'section {section!r}: {section}/kappa missing')
            out[section] = (f['kappa'], f.get('phi', 0.0))
        return out

    def _on_wire_setpoint(self, msg: JointState) -> None:
        """Validate and store (applied on the next control step)."""
        topic = 'setpoint/wires'
        try:
            if len(msg.position) != len(msg.name) or not msg.name:
                raise SetpointError(f'need one position per name, got {len(msg.name)} names '
                                    f'and {len(msg.position)} positions')
            for name, value in zip(msg.name, msg.position):
                if name not in self._wire_index:
                    raise SetpointError(f'unknown wire {name!r}; wires: {self.wire_ids!r}')
                if not (math.isfinite(value) and value > 0.0):
                    raise SetpointError(f'wire {name!r}: resistance must be finite and > 0 Ω, '
                                        f'got {value!r}')
            if self.loop.feed_forward:
                raise SetpointError(f'robot {self.description.id!r} is feed-forward: its zones '
                                    f'take no resistance setpoints')
            for name in msg.name:
                self._refuse_failed(self.description.wires[self._wire_index[name]].section)
        except (SetpointError, ControlError, ValueError) as exc:
            self._reject(topic, str(exc))
            return
        for name, value in zip(msg.name, msg.position):
            sid = self.description.wires[self._wire_index[name]].section
            kind, targets = self._pending.get(sid, ('wires', {}))
            if kind != 'wires':
                targets = {}                 # a shape before it in this period is replaced
            targets = dict(targets)
            targets[name] = float(value)
            self._pending[sid] = ('wires', targets)

    def _apply_setpoint(self, sid: str, kind: str, value: Any) -> None:
        """Hand one stored setpoint to the loop (clamps noted, loop errors rejected)."""
        topic = 'setpoint/sections' if kind == 'shape' else 'setpoint/wires'
        try:
            if kind == 'shape':
                results = self.loop.set_section_setpoints({sid: value})
                keys = {sid: f'section {sid}'}
            else:
                results = {w: self.loop.set_wire_setpoint(w, r) for w, r in value.items()}
                keys = {w: f'wire {w}' for w in value}
        except (SetpointError, ControlError, ValueError) as exc:
            self._reject(topic, str(exc))
            return
        if kind == 'wires' and self._in_force.get(sid, ('',))[0] == 'wires':
            value = {**self._in_force[sid][1], **value}
        self._in_force[sid] = (kind, value)
        changed = False
        for name, res in results.items():
            was = keys[name] in self._clamp_active
            self._note_clamp(keys[name], res.clamped, res.message)
            changed = changed or was != res.clamped
        if changed:
            self._event_diagnostics()

    def _apply_pending(self) -> None:
        pending, self._pending = self._pending, {}
        for sid, (kind, value) in pending.items():
            self._apply_setpoint(sid, kind, value)

    def _on_clear(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self.loop.clear_setpoints()
        self._pending.clear()
        self._in_force.clear()
        self._clamp_active.clear()
        recovered = [self.wire_ids[j] for j in self._failed]
        self._failed.clear()
        self._unmeasured_since[:] = np.nan
        self._readable_since[:] = np.nan
        response.success = True
        response.message = 'setpoints cleared: every wire idle'
        if recovered:
            response.message += f'; failed wires {recovered!r} reset'
            self.get_logger().info(f'~/clear: failed wires {recovered!r} reset')
        self._publish_diagnostics()
        return response

    # failed wires -------------------------------------------------------------------------
    def _check_wires(self, stamp: float, r: np.ndarray) -> None:
        """Fail a driven wire whose resistance stays unmeasurable for ``stale_timeout``;
        recover a failed one whose resistance reads again for as long."""
        if self.loop.feed_forward or self._autotune is not None:
            return
        timeout = self.settings.stale_timeout
        unreadable = ~(np.isfinite(r) & (r > 0.0))
        driven = self._last_currents > 0.0
        for j in range(self.n):
            if j in self._failed:
                if unreadable[j]:
                    self._readable_since[j] = np.nan
                    continue
                if math.isnan(self._readable_since[j]):
                    self._readable_since[j] = stamp
                if stamp - self._readable_since[j] >= timeout:
                    self._recover(j)
                continue
            if not unreadable[j] or not (driven[j] or np.isfinite(self._unmeasured_since[j])):
                self._unmeasured_since[j] = np.nan
                continue
            if math.isnan(self._unmeasured_since[j]):
                self._unmeasured_since[j] = stamp
            elif stamp - self._unmeasured_since[j] > timeout:
                self._fail(j, stamp - self._unmeasured_since[j])

    def _fail(self, j: int, lost: float) -> None:
        wire = self.wire_ids[j]
        section = self.description.wires[j].section
        self._failures += 1
        self._failed[j] = (f'failed: resistance not measurable for {lost:.2f} s while '
                           f'{self._last_currents[j]:.3g} A commanded (broken wire or open '
                           f'connector?); commanding 0 A, section {section!r} setpoint dropped')
        self._unmeasured_since[j] = np.nan
        self._readable_since[j] = np.nan
        self._pending.pop(section, None)
        if self._in_force.pop(section, None) is not None:
            # ControlLoop drops setpoints as a whole: the other sections get theirs again
            self.loop.clear_setpoints()
            for sid, (kind, value) in list(self._in_force.items()):
                self._apply_setpoint(sid, kind, value)
        for key in [k for k in self._clamp_active if k == f'section {section}'
                    or k in {f'wire {w.id}' for w in self.description.wires_of(section)}]:
            self._clamp_active.pop(key)
        self.get_logger().error(f'wire {wire!r} {self._failed[j]}')
        self._publish_diagnostics()

    def _recover(self, j: int) -> None:
        wire = self.wire_ids[j]
        self._failed.pop(j, None)
        self._readable_since[j] = np.nan
        self.get_logger().info(f'wire {wire!r}: resistance readable again; section '
                               f'{self.description.wires[j].section!r} accepts setpoints')
        self._publish_diagnostics()

    # the control step ---------------------------------------------------------------------
    def _wire_order(self, names: list[str]) -> np.ndarray:
        if names == self._names and self._order is not None:
            return self._order
        if names == self.wire_ids:
            order = np.arange(self.n)
        else:
            index = {name: k for k, name in enumerate(names)}
            missing = [w for w in self.wire_ids if w not in index]
            if missing:
                raise ValueError(f'wire_states lacks wires {missing!r} of robot '
                                 f'{self.description.id!r}; got names {names!r}')
            order = np.array([index[w] for w in self.wire_ids])
        self._names, self._order = list(names), order
        return order

    def _on_wire_states(self, msg: JointState) -> None:
        arrival = self._now()
        try:
            order = self._wire_order(list(msg.name))
            position = np.asarray(msg.position, dtype=float)
            effort = np.asarray(msg.effort, dtype=float)
            if position.size != len(msg.name) or effort.size != len(msg.name):
                raise ValueError(f'wire_states needs position and effort per name, got '
                                 f'{position.size} and {effort.size} for {len(msg.name)} names')
        except ValueError as exc:
            self._bad_samples += 1
            self._bad_sample_reason = str(exc)
            self._throttled('bad sample', 'error', f'wire_states ignored: {exc}')
            return
        r, i = position[order], effort[order]
        faults = check_sample(r, i, self.loop.measurement_limits)
        if faults:
            # before anything of the sample (stamp, values) enters a state: the next valid
            # sample continues as after a lost one
            self._drop_sample(faults, arrival)
            return
        self._samples += 1
        self._last_arrival = arrival
        stamp = _stamp_seconds(msg.header.stamp) or arrival
        resumed = self._stale
        if resumed:
            self._stale = False
            self.get_logger().info('wire_states fresh again: control resumes')
        period = 1.0 / self.settings.control_rate
        last = self._last_stamp
        if not self._decimate(stamp, period):
            return                                       # decimated to control_rate
        if last is None or stamp < last:                 # first sample, or a clock reset
            dt = 0.0 if last is None else stamp - last
        else:
            dt = stamp - last
        self._last_stamp = stamp
        if self._pending:
            self._apply_pending()
        self._check_wires(stamp, r)
        try:
            if self.loop.feed_forward and last is not None and stamp >= last \
                    and dt > self.settings.stale_timeout and self._relay_held(i):
                out = self._catch_up(r, i, last, dt)
            else:
                out = self.loop.update(r, i, dt, stamp)
        except (ValueError, ControlError) as exc:
            self._throttled('step', 'error', f'control step failed: {exc}; commanding zero')
            out = None
        currents = np.zeros(self.n) if out is None else out.currents
        run = self._autotune
        if run is not None:
            currents = self._autotune_step(run, stamp, r, i)
        if self._failed:
            currents = currents.copy()
            currents[list(self._failed)] = 0.0
        currents = self._publish_command(currents)
        self._steps += 1
        if out is None:
            return
        self._last_output = out
        self._strain_msg.header.stamp = msg.header.stamp
        self._strain_msg.position = _float_array(out.strains)
        self.pub_strain.publish(self._strain_msg)
        self._last_strain_pub = arrival
        rate = self.settings.state_rate
        if rate == 0.0 or stamp - self._last_state_pub >= 1.0 / rate or stamp < \
                self._last_state_pub:
            self._last_state_pub = stamp
            self._publish_state(msg.header.stamp, out, currents)
        for flag in out.state.flags:
            if last is None and flag.startswith('dt'):
                continue                         # the first sample has no period: expected
            self._throttled(f'flag {flag[:24]}', 'warning', flag)
        if resumed:
            self._publish_diagnostics()

    def _drop_sample(self, faults: tuple[SampleFault, ...], arrival: float) -> None:
        """Count and report a sample with physically impossible values (not used)."""
        self._dropped += 1
        self._last_dropped = describe_faults(faults)
        self._last_drop_time = arrival
        self._throttled('dropped sample', 'warning',
                        f'wire_states sample dropped ({self._dropped} so far): implausible '
                        f'{self._last_dropped}')
        self._event_diagnostics()

    def _publish_command(self, currents: np.ndarray) -> np.ndarray:
        """Publish ``currents`` [A] as ``current_command``; the values published.

        The last line of defence: a non-finite value (a defect of the control law; the driver
        would reject the whole command) is replaced by 0 A for that wire, counted and
        reported ERROR.
        """
        bad = ~np.isfinite(currents)
        if bad.any():
            currents = np.where(bad, 0.0, currents)
            self._nonfinite_outputs += 1
            self._last_nonfinite = ', '.join(self.wire_ids[j] for j in np.flatnonzero(bad))
            self._last_nonfinite_time = self._now()
            self._throttled('non-finite output', 'error',
                            f'non-finite current for {self._last_nonfinite} replaced by 0 A '
                            f'({self._nonfinite_outputs} so far)')
            self._event_diagnostics()
        self._command_msg.data = _float_array(currents)
        self.pub_command.publish(self._command_msg)
        self._last_currents = currents
        return currents

    def _decimate(self, stamp: float, period: float) -> bool:
        """Whether the sample stamped ``stamp`` [s] is a control step at ``period`` [s].

        Steps are due on a grid of ``period``; a sample counts for the step due when it comes
        no earlier than half an input period before it. At a driver rate equal to
        ``control_rate`` every sample is a step even with timer jitter up to half a period
        (the old rule, 0.25 period, dropped jittery samples); at a driver rate m times the
        control rate every m-th sample is one. A gap of more than a period restarts the
        grid at the sample.
        """
        prev = self._last_input_stamp
        self._last_input_stamp = stamp
        if prev is not None and 0.0 < stamp - prev < 1.0:
            gap = stamp - prev
            self._input_period = gap if math.isnan(self._input_period) else \
                self._input_period + 0.1 * (gap - self._input_period)
        last = self._last_stamp
        if last is None or stamp < last:             # first sample, or a clock reset
            self._next_due = stamp + period
            return True
        spacing = period if math.isnan(self._input_period) else self._input_period
        if stamp < self._next_due - 0.5 * min(spacing, period):
            return False
        self._next_due += period
        if self._next_due <= stamp:                  # behind by a period or more
            self._next_due = stamp + period
        return True

    def _on_sections(self, raw: bytes) -> None:
        """The kinematics node's answer to ``wire_strain`` arrived (content unused)."""
        self._sections_seen = self._now()
        if self._kinematics_lost:
            self._kinematics_lost = False
            self.get_logger().info('kinematics answers wire_strain again (sections arriving)')
            self._publish_diagnostics()

    def _relay_held(self, measured: np.ndarray) -> bool:
        """Whether every zone last commanded on still carries current [A] in this sample."""
        on = self._last_currents > 0.0
        return bool(on.any() and np.all(measured[on] > 0.5 * self._last_currents[on]))

    def _catch_up(self, r: np.ndarray, i: np.ndarray, last: float, gap: float) -> LoopOutput:
        """Feed-forward: advance the activation schedule over an input gap of ``gap`` [s].

        A gap longer than ``stale_timeout`` (the node was not scheduled, or samples were
        lost) makes the loop count at most ``stale_timeout`` of it; when the sample after the
        gap shows the relay still carrying current, the zone was heated for the whole gap, so
        the schedule is advanced over it in steps shorter than ``stale_timeout``.
        """
        steps = int(math.ceil(gap / (0.5 * self.settings.stale_timeout)))
        h = gap / steps
        out = None
        for k in range(1, steps + 1):
            out = self.loop.update(r, i, h, last + k * h)
        self._throttled('catch up', 'warning',
                        f'input gap of {gap:.3f} s with the relay on: schedule advanced over '
                        f'it (zone heated for the whole gap)')
        return out

    def _publish_state(self, stamp: Any, out: LoopOutput, currents: np.ndarray) -> None:
        st = out.state
        modes = np.array([MODE_CODES.index(m.value) for m in st.modes], dtype=float)
        run = self._autotune
        if run is not None:
            modes[run.j] = MODE_CODES.index('autotune')
        table = np.stack([st.setpoint, st.measurement, st.error, st.p, st.i, st.d, currents,
                          out.strains, modes], axis=1)
        self._state_msg.header.stamp = stamp
        self._state_msg.position = _float_array(table.reshape(-1))
        self.pub_state.publish(self._state_msg)

    def _watch_input(self) -> None:
        """Steady-clock timer: no valid sample for ``stale_timeout`` -> zero once, ERROR."""
        if self._stale or self._last_arrival is None:
            return
        gap = self._now() - self._last_arrival
        if gap > self.settings.stale_timeout:
            self._stale = True
            self._stale_events += 1
            self._command_msg.data = _float_array(np.zeros(self.n))
            self.pub_command.publish(self._command_msg)
            dropped = (f' ({self._dropped} implausible samples dropped so far, last: '
                       f'{self._last_dropped})' if self._last_drop_time >= self._last_arrival
                       else '')
            self.get_logger().error(
                f'wire_states stale: no valid sample for {gap:.3f} s > stale_timeout '
                f'{self.settings.stale_timeout:g} s{dropped}; commanded zero once, then silent '
                f'until fresh samples arrive')
            run = self._autotune
            if run is not None:
                self._finish_autotune(run, error='wire_states went stale during the step')
            self._publish_diagnostics()

    # autotune -----------------------------------------------------------------------------
    def _on_autotune(self, request: Trigger.Request, response: Trigger.Response
                     ) -> Trigger.Response:
        """``~/autotune`` (a service thread): start a run and wait for its result.

        One run at a time: the check that none is running and the start are one step under
        ``_autotune_lock``; a concurrent call is refused at once with the reason.
        """
        response.success = False
        with self._autotune_lock:
            running = self._autotune
            if self.loop.feed_forward:
                response.message = (f'refused: robot {self.description.id!r} is feed-forward, '
                                    f'nothing to tune')
                return response
            if running is not None:
                response.message = (f'refused: autotune of {running.wire!r} already running '
                                    f'(~{self._autotune_left(running):.1f} s left); one run at '
                                    f'a time')
                return response
            if self._stale or self._last_arrival is None:
                response.message = 'refused: no fresh wire_states (start the driver first)'
                return response
            s = self.settings
            wire = s.autotune_wire or self.wire_ids[0]
            run = AutotuneRun(s, wire, self._wire_index[wire])
            self._autotune = run            # the control thread runs the step from here on
        self.get_logger().info(
            f'autotune {wire!r}: {s.autotune_base:g} A for {s.autotune_settle:g} s, then '
            f'{s.autotune_step:g} A for {s.autotune_duration:g} s (other wires idle, '
            f'setpoints cleared; {sorted(AUTOTUNE_HELD)} held until it ends)')
        limit = s.autotune_settle + s.autotune_duration + 10.0 * s.stale_timeout + 5.0
        if not run.done.wait(timeout=limit):
            with self._autotune_lock:
                abandon = self._autotune is run and not run.finishing
                if abandon:
                    self._autotune = None
                    run.result = (False, f'autotune {run.wire!r} timed out: wire_states '
                                         f'stopped arriving; gains unchanged')
            if not abandon:
                run.done.wait(timeout=30.0)        # identifying: the result comes
        response.success, response.message = run.result
        return response

    def _autotune_left(self, run: AutotuneRun) -> float:
        """Seconds [s] a run has still to go (its whole length before its first sample)."""
        s = run.settings
        total = s.autotune_settle + s.autotune_duration
        if run.start is None or not run.t:
            return total
        return max(total - run.t[-1], 0.0)

    def _autotune_step(self, run: AutotuneRun, stamp: float, r: np.ndarray, i: np.ndarray
                       ) -> np.ndarray:
        """One sample of the open-loop step [A per wire] (control thread)."""
        s = run.settings
        j = run.j
        if run.start is None:
            run.start = stamp
            self.loop.clear_setpoints()
            self._pending.clear()
            self._in_force.clear()
            self._clamp_active.clear()
        t = stamp - run.start
        u = s.autotune_base if t < s.autotune_settle else s.autotune_step
        run.t.append(t)
        run.u.append(u)
        run.y.append(float(r[j]))
        currents = np.zeros(self.n)
        # max_current is live: lowering it during a run applies at once
        currents[j] = min(u, self.settings.max_current, self.description.wires[j].max_current)
        if t >= s.autotune_settle + s.autotune_duration:
            self._finish_autotune(run)
            currents[:] = 0.0
        return currents

    def _finish_autotune(self, run: AutotuneRun, error: str = '') -> None:
        """Identify, check the fit's physical bounds, set the gains (control thread)."""
        with self._autotune_lock:
            if self._autotune is not run or run.finishing:
                return                      # abandoned by the service thread, or done
            run.finishing = True            # the held parameters may now be set by the run
        try:
            self._conclude_autotune(run, error)
        finally:
            with self._autotune_lock:
                self._autotune = None
            run.done.set()
            self._publish_diagnostics()

    def _conclude_autotune(self, run: AutotuneRun, error: str) -> None:
        wire = run.wire
        s = self.settings
        unchanged = (f'gains unchanged (kp = {s.kp:.5g}, ti = {s.ti:.4g} s, '
                     f'td = {s.td:.4g} s)')
        if not error:
            try:
                model, gains, slope = self._identify(run)
            except (ControlError, ValueError) as exc:
                error = str(exc)
        if error:
            message = f'autotune {wire!r} failed: {error}; {unchanged}'
            self.get_logger().error(message)
            self._autotune_result = message
            run.result = (False, message)
            return
        ti_param = 0.0 if math.isinf(gains.ti) else gains.ti
        result = self.set_parameters([Parameter('kp', value=float(gains.kp)),
                                      Parameter('ti', value=float(ti_param)),
                                      Parameter('td', value=float(gains.td))])
        failed = [r.reason for r in result if not r.successful]
        rule = run.settings.autotune_rule
        message = (f'wire {wire!r}: FOPDT K = {model.gain:.5g} Ohm/A, L = {model.dead_time:.4g} '
                   f's, T = {model.time_constant:.4g} s (rms {model.rms_residual:.3g} Ohm); '
                   f'dstrain/dR = {slope:.4g} 1/Ohm; {rule}: kp = {gains.kp:.5g} A/strain, '
                   f'ti = {gains.ti:.4g} s, td = {gains.td:.4g} s')
        if failed:
            message += f'; gains NOT set: {failed[0]}'
        else:
            message += '; set as parameters kp, ti, td'
        self.get_logger().info(f'autotune {message}')
        self._autotune_result = message
        run.result = (not failed, message)

    def _identify(self, run: AutotuneRun) -> tuple[FopdtModel, Any, float]:
        """FOPDT fit of R(I) on the step, checked against the wire's physical bounds
        (:func:`sma_control.identification.check_fopdt`), converted to strain units for the
        PID.

        Raises
        ------
        IdentificationError
            If the record cannot be fitted or the fit is outside the bounds.
        """
        t = np.asarray(run.t)
        y = np.asarray(run.y)
        step = StepData(t, np.asarray(run.u), y)
        model = fit_fopdt(step)
        period = float(np.median(np.diff(t))) if t.size > 1 else 0.0
        check_fopdt(model, step, nominal_output=float(self._nominal_resistance[run.j]),
                    sample_period=period)
        sensing = self.loop.config.sensing
        wmap = sensing.maps.get(run.wire) if sensing is not None else None
        r_mid = float(np.nanmean(y[t >= step.t_step]))
        slope = (wmap.slope(r_mid, run.settings.autotune_step) if wmap is not None
                 else math.nan)
        if not (math.isfinite(slope) and slope != 0.0):
            slope = self.loop.config.nominal_slope
        strain_model = FopdtModel(model.gain * abs(slope), model.dead_time, model.time_constant,
                                  model.rms_residual)
        return model, tune(strain_model, run.settings.autotune_rule), abs(slope)

    # diagnostics --------------------------------------------------------------------------
    def _node_status(self) -> DiagnosticStatus:
        now = self._now()
        level, message = _OK, 'ok'
        out = self._last_output
        flags = out.state.flags if out is not None else ()
        if self._bad_samples and self._samples == 0:
            level, message = _ERROR, f'wire_states unusable: {self._bad_sample_reason}'
        elif self._stale:
            level, message = _ERROR, (f'wire_states stale (no valid sample for > '
                                      f'{self.settings.stale_timeout:g} s): not commanding')
            if self._last_arrival is not None and self._last_drop_time >= self._last_arrival:
                message += (f'; {self._dropped} implausible samples dropped, last: '
                            f'{self._last_dropped}')
        elif now - self._last_internal_time < REJECT_WARN_TIME:
            level, message = _ERROR, f'internal error in {self._last_internal_error}'
        elif now - self._last_nonfinite_time < OUTPUT_ERROR_TIME:
            level, message = _ERROR, (f'non-finite current for {self._last_nonfinite} '
                                      f'replaced by 0 A ({self._nonfinite_outputs} so far)')
        elif self._failed:
            j = next(iter(self._failed))
            level, message = _ERROR, f'wire {self.wire_ids[j]!r} {self._failed[j]}'
        elif now - self._last_drop_time < DROP_WARN_TIME:
            level, message = _WARN, (f'wire_states samples dropped as implausible: '
                                     f'{self._dropped} so far, last: {self._last_dropped}')
        elif self._last_arrival is None:
            level, message = _WARN, 'waiting for wire_states'
        elif self._autotune is not None:
            level, message = _WARN, f'autotune of {self._autotune.wire!r} running'
        elif self._clamp_active:
            level, message = _WARN, 'setpoint clamped: ' + next(iter(self._clamp_active.values()))
        elif now - self._last_reject_time < REJECT_WARN_TIME:
            level, message = _WARN, f'setpoint rejected: {self._last_reject_reason}'
        elif any('eps_T' in f for f in flags):
            level, message = _WARN, next(f for f in flags if 'eps_T' in f)
        st = DiagnosticStatus(level=level, name=f'{NODE_NAME}: controller', message=message,
                              hardware_id=self.description.id)
        s = self.settings
        values = {
            'robot': self.description.id, 'mode': self.description.mode,
            'stale': str(self._stale).lower(), 'stale_events': self._stale_events,
            'samples': self._samples, 'control_steps': self._steps,
            'bad_samples': self._bad_samples, 'dropped_samples': self._dropped,
            'last_dropped_sample': self._last_dropped,
            'nonfinite_outputs': self._nonfinite_outputs,
            'rejected_setpoints': self._rejected,
            'last_reject_reason': self._last_reject_reason, 'clamped_setpoints': self._clamped,
            'clamped_now': '; '.join(self._clamp_active.values()),
            'kp': f'{s.kp:.6g}', 'ti': f'{s.ti:.6g}', 'td': f'{s.td:.6g}',
            'max_current': f'{s.max_current:.4g}', 'control_rate': f'{s.control_rate:g}',
            'calibration': (self.loop.config.sensing.source
                            if self.loop.config.sensing is not None else 'none'),
            'autotune_result': self._autotune_result,
            'feed_forward_busy': str(self.loop.busy).lower(),
            'failed_wires': ' '.join(self.wire_ids[j] for j in self._failed),
            'wire_failures': self._failures,
            'internal_errors': self._internal_errors,
            'last_internal_error': self._last_internal_error,
        }
        st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        return st

    def _wire_status(self, j: int, level: int) -> DiagnosticStatus:
        wire = self.wire_ids[j]
        out = self._last_output
        st = DiagnosticStatus(level=level, name=f'{NODE_NAME}: {wire}',
                              hardware_id=self.description.id)
        if j in self._failed:
            st.level = _ERROR
        if out is None:
            st.message = self._failed.get(j, 'no control step yet')
            return st
        state = out.state
        st.message = self._failed.get(j, state.modes[j].value)
        st.values = [KeyValue(key=k, value=f'{v:.6g}') for k, v in (
            ('setpoint_ohm', state.setpoint[j]), ('measurement_ohm', state.measurement[j]),
            ('error_ohm', state.error[j]), ('command_a', self._last_currents[j]),
            ('strain', out.strains[j]))]
        return st

    def _kinematics_status(self) -> DiagnosticStatus:
        """Whether the consumer of ``wire_strain`` (the kinematics node) answers it."""
        now = self._now()
        subscribers = self.pub_strain.get_subscription_count()
        st = DiagnosticStatus(level=_OK, name=f'{NODE_NAME}: kinematics',
                              hardware_id=self.description.id)
        seen = self._sections_seen
        publishing = now - self._last_strain_pub < KINEMATICS_TIMEOUT
        if seen is None:
            st.message = 'no sections from a kinematics node yet'
        elif publishing and now - seen > KINEMATICS_TIMEOUT:
            st.level = _WARN
            st.message = (f'kinematics lost: no sections for {now - seen:.1f} s while '
                          f'wire_strain is published ({subscribers} subscriber(s) on '
                          f'wire_strain)')
        elif subscribers == 0:
            st.level = _WARN
            st.message = 'kinematics lost: no subscriber on wire_strain'
        else:
            st.message = 'kinematics answers wire_strain'
        lost = st.level != _OK
        if lost and not self._kinematics_lost:
            self._throttled('kinematics', 'warning', st.message)
        self._kinematics_lost = lost
        st.values = [KeyValue(key='wire_strain_subscribers', value=str(subscribers)),
                     KeyValue(key='sections_age_s',
                              value='nan' if seen is None else f'{now - seen:.3f}')]
        return st

    def _publish_diagnostics(self) -> None:
        node = self._node_status()
        self._last_level = node.level
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        # the input as a whole unusable: every wire ERROR; else each wire on its own
        global_error = self._stale or (self._bad_samples > 0 and self._samples == 0)
        wire_level = _ERROR if global_error else _OK
        arr.status = ([node] + [self._wire_status(j, wire_level) for j in range(self.n)]
                      + [self._kinematics_status()])
        self.pub_diag.publish(arr)

    def command_zero(self) -> None:
        """Publish one all-zero command and wait briefly for its delivery (clean exit; the
        driver's watchdog is the backstop)."""
        self._command_msg.data = _float_array(np.zeros(self.n))
        self.pub_command.publish(self._command_msg)
        self.pub_command.wait_for_all_acked(Duration(seconds=0.5))


def serve_autotune(node: ControllerNode) -> tuple[Node, MultiThreadedExecutor]:
    """Serve ``<node>/autotune`` from a hidden helper node spun in a daemon thread.

    The service call blocks for the whole identification step while the samples that drive
    it are handled by the main executor. (An async callback would starve rclpy 7's
    executors, and a multi-threaded main executor would run queued samples out of order.)
    The helper's own executor is multi-threaded with a reentrant group, so that a second
    call during a run is answered at once (refused, see ``_on_autotune``) instead of
    queueing behind the first and running after it.
    """
    helper = Node(f'_{node.get_name()}_autotune', namespace=node.get_namespace(),
                  context=node.context)
    helper.create_service(Trigger, f'{node.get_fully_qualified_name()}/autotune',
                          node._guarded('~/autotune', node._on_autotune, node._service_failed),
                          callback_group=ReentrantCallbackGroup())
    executor = MultiThreadedExecutor(num_threads=AUTOTUNE_THREADS, context=node.context)
    executor.add_node(helper)
    threading.Thread(target=executor.spin, name='autotune', daemon=True).start()
    return helper, executor


USAGE = """\
usage: ros2 run sma_control controller [-h] [--ros-args -p NAME:=VALUE ... -r __ns:=/NS]

The sma_controller node: self-sensing PID with pre-heating on wire resistance (closed-loop
robots) or the feed-forward activation schedule (atbr_tendril).

parameters (-p NAME:=VALUE):
  robot            shipped robot id (goergen_3wire, fish_3segment, atbr_tendril) or YAML path
  executor         events (default, rclpy.experimental.EventsExecutor) or single
  thread_priority  SCHED_FIFO priority 1-99 of every thread (default 0: normal scheduler)
  control_rate     control steps per second [Hz] (wire_states decimated to it)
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


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run sma_control controller``; returns the exit code."""
    argv = sys.argv[1:] if args is None else list(args)
    user = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    if '-h' in user or '--help' in user:
        print(USAGE, end='')
        return 0
    with StopSignals() as stop:
        try:
            # own signal handling: the context must outlive Ctrl-C for the final zero command
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except _rclpy.RCLError as exc:                 # unparsable --ros-args
            print(f'{NODE_NAME}: error: {exc}'.splitlines()[0], file=sys.stderr)
            return EXIT_BAD_CONFIG
        return _run(stop)


def _run(stop: StopSignals) -> int:
    """Create the node and spin it until ``stop`` is set; the exit code."""
    node = None
    executor = None
    helper = None
    try:
        try:
            node = ControllerNode()
        except (RobotDescriptionError, ControlError, KeyError, ValueError, TypeError,
                rclpy.exceptions.ParameterException) as exc:
            print(f'{NODE_NAME}: error: {exc}'.splitlines()[0], file=sys.stderr)
            return EXIT_BAD_CONFIG
        executor = make_executor(node.executor_kind)
        executor.add_node(node)
        helper = serve_autotune(node)
        set_thread_priority(node.thread_priority, node.get_logger())
        freeze_heap()
        while not stop.is_set() and rclpy.ok():
            try:
                # bounded waits: a signal is acted on within SPIN_TIMEOUT even when no
                # sample arrives (the events executor waits in C++)
                executor.spin_once(timeout_sec=SPIN_TIMEOUT)
            except ExternalShutdownException:
                raise
            except Exception as exc:     # noqa: BLE001 -- backstop: keep spinning, safe
                node._internal_error('executor', exc)
                node._step_failed(None)
    except ExternalShutdownException:
        pass
    finally:
        if helper is not None:
            helper[1].shutdown(timeout_sec=1.0)
            helper[0].destroy_node()
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            try:
                node.command_zero()
            except Exception:      # the context may already be gone (external shutdown)
                pass
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
