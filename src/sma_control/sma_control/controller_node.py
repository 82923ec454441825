"""The ``sma_controller`` node: wire states in, current commands and self-sensed strains out.

``ros2 run sma_control controller [--ros-args -p robot:=... -p kp:=... ...]``

A thin ROS adapter over :class:`sma_control.loop.ControlLoop` (the control law). Every
``wire_states`` sample (sensor_msgs/JointState from the driver: ``position`` = resistance [Ω],
NaN when not measurable, ``effort`` = current [A]) is one control step, timed by the sample's
stamp and decimated to ``control_rate``: event-driven, the controller acts on every sample the
moment it arrives and the PID integrates the true sample period.

Publishes ``current_command`` (std_msgs/Float64MultiArray, A per wire in description order),
``wire_strain`` (JointState, ``position`` = self-sensed strain [1], the sample's stamp; NaN
for a wire without a reading for more than ``stale_timeout``, and for every wire once the
input goes stale: the shape is unknown, not the last one sensed),
``~/state`` (JointState for plotting, layout in :mod:`~sma_control.state_topic`) and
``/diagnostics``.
Subscribes ``setpoint/sections`` (``<section>/kappa`` [1/m], ``<section>/phi`` [rad]),
``setpoint/wires`` (target resistance [Ω] per wire id) and ``sections`` (the kinematics node's
answer to ``wire_strain``) and ``/diagnostics`` (the status of ``driver_node``: while the
driver says it drives no current -- e-stop, disabled, not active -- wires without a reading are
not taken for broken; :mod:`~sma_control.driver_status`). Services ``~/autotune`` and
``~/clear`` (std_srvs/Trigger: drop every setpoint, reset failed wires). Supervision runs on
the steady clock whatever ``use_sim_time`` says (ROS time only stamps messages). No callback
exception ends the spin: it is caught, counted, logged (throttled) and reported; a failed
control step commands zero.

The parts, none of them using rclpy: parameters, settings and run-time changes in
:mod:`~sma_control.controller_parameters`, the control step in
:mod:`~sma_control.controller_step`, setpoints in :mod:`~sma_control.setpoints`, stale input,
implausible samples, failed wires and the output guard in :mod:`~sma_control.supervision`,
``~/autotune`` in :mod:`~sma_control.autotune`, ``/diagnostics`` in
:mod:`~sma_control.controller_diagnostics`.
"""

from __future__ import annotations

import array
import math
import sys
from dataclasses import replace
from typing import Any, Mapping

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from sma_common.parameters import declare, integers_as_doubles, robot_hardware_id, status_name
from sma_description import load_robot
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from .autotune import AUTOTUNE_HELD, AUTOTUNE_THREADS, AutotuneRun, Autotuner
from .controller_diagnostics import (DROP_WARN_TIME, KINEMATICS_TIMEOUT, NODE_NAME, OK,
                                     OUTPUT_ERROR_TIME, REJECT_WARN_TIME, ControllerParts,
                                     diagnostic_array, node_status)
from .controller_parameters import (CONTROL_RATE_RANGE, PRESET_PARAMETER, SETTING_NAMES,
                                    SETTING_PARAMETERS, STALE_TIMEOUT_CEILING,
                                    STARTUP_PARAMETERS, ControllerSettings, RuntimeParameters,
                                    apply_settings, build_settings, check_executor,
                                    declarations, load_sensing, resolve_node)
from .controller_step import ControlStep
from .driver_status import DriverWatch
from .loop import ControlLoop, LoopConfig
from .measurement import nominal_resistance
from .setpoints import SECTIONS, WIRES, SetpointStore
from .state_topic import MODE_CODES, STATE_FIELDS, StateRate, state_names, state_values
from .supervision import (CallbackErrors, InputWatch, KinematicsWatch, LogThrottle,
                          OutputGuard, WireSupervisor)
from .types import LoopOutput

__all__ = ['AUTOTUNE_HELD', 'AUTOTUNE_THREADS', 'CONTROL_RATE_RANGE', 'DROP_WARN_TIME',
           'KINEMATICS_TIMEOUT', 'MODE_CODES', 'NODE_NAME', 'OUTPUT_ERROR_TIME',
           'REJECT_WARN_TIME', 'STALE_TIMEOUT_CEILING', 'STATE_FIELDS', 'AutotuneRun',
           'ControllerNode', 'ControllerSettings', 'build_settings', 'load_sensing', 'main']

DIAGNOSTICS_PERIOD = 1.0        # s between periodic /diagnostics
LOG_THROTTLE = 1.0              # s between repeated log lines of one kind
EVENT_DIAG_PERIOD = 0.2         # s between event-triggered /diagnostics (rejects, clamps)
SETPOINT_DEPTH = 5              # KEEP_LAST depth of the setpoint subscriptions


def _float_array(values: np.ndarray) -> array.array:
    out = array.array('d')
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def _stamp_seconds(stamp: Any) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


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
        startup = {decl[0]: decl for decl in declarations(STARTUP_PARAMETERS)}
        robot = self.declare_parameter(*startup['robot']).value
        self.executor_kind = check_executor(self.declare_parameter(*startup['executor']).value)
        self.thread_priority = self.declare_parameter(*startup['thread_priority']).value
        hardware_id = self.declare_parameter(*startup['hardware_id']).value
        driver_node = self.declare_parameter(*startup['driver_node']).value
        self.description = d = load_robot(robot)
        self.wire_ids = list(d.wire_ids)
        self.n = len(self.wire_ids)
        base = LoopConfig.from_description(d, load_calibration=False)
        for decl in declarations(SETTING_PARAMETERS + (PRESET_PARAMETER,), d, base):
            declare(self, *decl)
        self.runtime = RuntimeParameters(self._values(), d)
        self.settings = s = self.runtime.start                 # the settings in force
        sensing = self.runtime.sensing
        self.loop = ControlLoop(d, replace(base, sensing=sensing, stale_timeout=s.stale_timeout))
        apply_settings(self.loop, s)

        # the parts (no ROS) and the node's own run-time state
        self._throttled = LogThrottle(self.get_logger(), self._now, LOG_THROTTLE)
        self.inputs = InputWatch(self.wire_ids, d.id, self._throttled, self._event_diagnostics)
        self.wires = WireSupervisor([w.section for w in d.wires], self._on_wire_failed,
                                    self._on_wire_recovered)
        self.output_guard = OutputGuard(self.wire_ids)
        self.errors = CallbackErrors(self._throttled, self._now)
        self.kinematics = KinematicsWatch()
        self.driver = DriverWatch(status_name(resolve_node(driver_node, self.get_namespace()),
                                              'driver'))
        self.setpoints = SetpointStore(self.loop, d, self._reject, self._on_clamp,
                                       self._event_diagnostics)
        # a run taking its first sample drops every setpoint (control thread)
        self.autotuner = Autotuner(self.loop, d, nominal_resistance(d), self.get_logger(),
                                   self._set_gains, self.setpoints.drop_all,
                                   self._publish_diagnostics)
        self._step = ControlStep(self.loop, self.setpoints, self.wires, self.autotuner,
                                 self._throttled)
        self._parts = ControllerParts(
            d, self.loop, self.inputs, self.setpoints, self.wires, self.output_guard,
            self.errors, self.kinematics, self.autotuner, self.get_fully_qualified_name(),
            robot_hardware_id(hardware_id, self.get_namespace(), d.id), self.driver)
        self._steps = 0
        self._last_output: LoopOutput | None = None
        self._state_rate = StateRate()
        self._last_currents = np.zeros(self.n)        # A, last commanded
        self._last_event_diag = -math.inf

        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_command = self.create_publisher(Float64MultiArray, 'current_command', reliable)
        self.pub_strain = self.create_publisher(JointState, 'wire_strain', reliable)
        self.pub_state = self.create_publisher(JointState, '~/state', reliable)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', reliable)
        setpoints = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SETPOINT_DEPTH,
                               reliability=ReliabilityPolicy.RELIABLE)
        guard = self.errors.guard
        self.create_subscription(JointState, 'wire_states',
                                 guard('wire_states', self._on_wire_states, self._step_failed),
                                 qos_profile_sensor_data)
        self.create_subscription(JointState, SECTIONS,
                                 guard(SECTIONS, self._on_section_setpoint), setpoints)
        self.create_subscription(JointState, WIRES, guard(WIRES, self._on_wire_setpoint),
                                 setpoints)
        self.create_subscription(DiagnosticArray, '/diagnostics',
                                 guard('/diagnostics', self._on_diagnostics), reliable)
        # raw: only the arrival time matters (no deserialisation)
        self.create_subscription(JointState, 'sections', guard('sections', self._on_sections),
                                 qos_profile_sensor_data, raw=True)
        # ~/autotune blocks for the whole step: it is served by a helper node spun in a
        # thread of its own (controller_main.serve_autotune), so the control callbacks keep
        # running in order on the main executor
        self.create_service(Trigger, '~/clear', guard('~/clear', self._on_clear,
                                                      self._service_failed))
        self.add_pre_set_parameters_callback(integers_as_doubles(self))
        self.add_on_set_parameters_callback(guard('set_parameters', self._validate_parameters,
                                                  self._parameters_failed))
        self.add_post_set_parameters_callback(guard('parameters', self._apply_parameters))
        self.create_timer(DIAGNOSTICS_PERIOD, guard('diagnostics', self._publish_diagnostics),
                          clock=self._steady)
        self._stale_timer = self._start_watch()

        self._command_msg = Float64MultiArray()
        self._strain_msg = JointState()
        self._strain_msg.name = self.wire_ids
        self._state_msg = JointState()
        self._state_msg.name = state_names(self.wire_ids)
        self.get_logger().info(
            f'robot {d.id!r} ({d.mode}), {self.n} channels, control_rate '
            f'{s.control_rate:g} Hz, calibration '
            f'{sensing.source if sensing is not None else "none"!r}')

    # parameters ---------------------------------------------------------------------------
    def _values(self, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
        out = {name: self.get_parameter(name).value for name in SETTING_NAMES}
        out.update(overrides or {})
        return out

    def _validate_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes = {prm.name: prm.value for prm in params}
        ok, reason = self.runtime.validate(changes, self._values(changes),
                                           self.get_parameter('use_sim_time').value,
                                           self.autotuner.check_hold)
        return SetParametersResult(successful=ok, reason=reason)

    def _apply_parameters(self, params: list[Parameter]) -> None:
        names = {prm.name for prm in params}
        self.settings = self.runtime.apply(self.loop, names, self._values(),
                                           self.get_parameter('preset').value,
                                           self.get_logger().info)
        if 'stale_timeout' in names or 'control_rate' in names:
            self.destroy_timer(self._stale_timer)
            self._stale_timer = self._start_watch()
        self.autotuner.retarget(self.settings)

    def _set_gains(self, kp: float, ti: float, td: float) -> list[str]:
        """Set the PID gains as parameters; the reasons of the refused ones."""
        result = self.set_parameters([Parameter('kp', value=kp), Parameter('ti', value=ti),
                                      Parameter('td', value=td)])
        return [r.reason for r in result if not r.successful]

    def _start_watch(self) -> Any:
        """The steady-clock timer of the stale-input watch at the period the settings give."""
        period = max(min(self.settings.stale_timeout / 4.0, 0.1), 0.005)
        return self.create_timer(period, self.errors.guard('input watch', self._watch_input),
                                 clock=self._steady)

    # logging and errors -------------------------------------------------------------------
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
                                   reason=f'internal error: {self.errors.last}')

    def _now(self) -> float:
        """Steady (monotonic) time [s]: arrival times, timeouts, throttles. The node's ROS
        clock (``use_sim_time``) only stamps messages."""
        return self._steady.now().nanoseconds * 1e-9

    # setpoints and failed wires -----------------------------------------------------------
    def _on_section_setpoint(self, msg: JointState) -> None:
        self.setpoints.take(SECTIONS, msg, self.wires.failed)

    def _on_wire_setpoint(self, msg: JointState) -> None:
        self.setpoints.take(WIRES, msg, self.wires.failed)

    def _reject(self, topic: str, reason: str) -> None:
        self.setpoints.note_reject(topic, reason, self._now())
        self._throttled(f'reject {topic}', 'warning',
                        f'{topic} rejected ({self.setpoints.rejected} so far): {reason}')
        self._event_diagnostics()

    def _on_clamp(self, key: str, message: str) -> None:
        self._throttled(f'clamp {key}', 'warning', f'setpoint clamped: {message}')

    def _on_clear(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self.setpoints.drop_all()
        recovered = [self.wire_ids[j] for j in self.wires.reset()]
        response.success = True
        response.message = 'setpoints cleared: every wire idle'
        if recovered:
            response.message += f'; failed wires {recovered!r} reset'
            self.get_logger().info(f'~/clear: failed wires {recovered!r} reset')
        self._publish_diagnostics()
        return response

    def _on_wire_failed(self, j: int) -> None:
        self.setpoints.drop_section(self.description.wires[j].section)
        self.get_logger().error(f'wire {self.wire_ids[j]!r} {self.wires.failed[j]}')
        self._publish_diagnostics()

    def _on_wire_recovered(self, j: int) -> None:
        self.get_logger().info(f'wire {self.wire_ids[j]!r}: resistance readable again; '
                               f'section {self.description.wires[j].section!r} accepts '
                               f'setpoints')
        self._publish_diagnostics()

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        """The driver's status: whether it drives the commanded currents."""
        if not self.driver.take(msg.status, self._now()):
            return
        if self.driver.reason:
            self.get_logger().warning(
                f'driver drives no current ({self.driver.reason}): wires not judged, shape '
                f'published unknown until it drives again')
        else:
            self.get_logger().info('driver drives the commanded currents again')
        self._publish_diagnostics()

    # the control step ---------------------------------------------------------------------
    def _on_wire_states(self, msg: JointState) -> None:
        arrival = self._now()
        sample = self.inputs.take(list(msg.name), msg.position, msg.effort,
                                  self.loop.measurement_limits, arrival)
        if sample is None:
            return                                 # unusable or implausible: logged, counted
        r, i, resumed = sample
        stamp = _stamp_seconds(msg.header.stamp) or arrival
        if resumed:
            self.get_logger().info('wire_states fresh again: control resumes')
        step = self._step.run(stamp, r, i, self.settings, self._last_currents,
                              driving=not self.driver.not_driving(arrival))
        if step is None:
            return                                       # decimated to control_rate
        currents, out, last = step
        currents = self._publish_command(currents)
        self._steps += 1
        if out is None:
            return
        self._last_output = out
        self._strain_msg.header.stamp = msg.header.stamp
        self._strain_msg.position = _float_array(out.strains)
        self.pub_strain.publish(self._strain_msg)
        self.kinematics.last_strain_pub = arrival
        if self._state_rate.due(stamp, self.settings.state_rate):
            self._publish_state(msg.header.stamp, out, currents)
        self._step.log_flags(out, last)
        if resumed:
            self._publish_diagnostics()

    def _publish_command(self, currents: np.ndarray) -> np.ndarray:
        """Publish ``currents`` [A] as ``current_command`` (non-finite values replaced by 0 A,
        counted and reported ERROR); the values published."""
        currents, replaced = self.output_guard.check(currents, self._now())
        if replaced:
            self._throttled('non-finite output', 'error', self.output_guard.message)
            self._event_diagnostics()
        self._command_msg.data = _float_array(currents)
        self.pub_command.publish(self._command_msg)
        self._last_currents = currents
        return currents

    def _publish_state(self, stamp: Any, out: LoopOutput, currents: np.ndarray) -> None:
        run = self.autotuner.run
        self._state_msg.header.stamp = stamp
        self._state_msg.position = _float_array(
            state_values(out, currents, run.j if run is not None else None))
        self.pub_state.publish(self._state_msg)

    def _on_sections(self, raw: bytes) -> None:
        """The kinematics node's answer to ``wire_strain`` arrived (content unused)."""
        if self.kinematics.answered(self._now()):
            self.get_logger().info('kinematics answers wire_strain again (sections arriving)')
            self._publish_diagnostics()

    def _watch_input(self) -> None:
        """Steady-clock timer: no valid sample for ``stale_timeout`` -> zero once, the shape
        unknown (NaN ``wire_strain``) once, ERROR."""
        gap = self.inputs.expire(self._now(), self.settings.stale_timeout)
        if gap is None:
            return
        self._command_msg.data = _float_array(np.zeros(self.n))
        self.pub_command.publish(self._command_msg)
        self._strain_msg.header.stamp = self.get_clock().now().to_msg()
        self._strain_msg.position = _float_array(np.full(self.n, math.nan))
        self.pub_strain.publish(self._strain_msg)
        self.get_logger().error(self.inputs.stale_message(gap, self.settings.stale_timeout))
        self.autotuner.finish(self.settings, error='wire_states went stale during the step')
        self._publish_diagnostics()

    # autotune -----------------------------------------------------------------------------
    def _on_autotune(self, request: Trigger.Request, response: Trigger.Response
                     ) -> Trigger.Response:
        """``~/autotune`` (a service thread): start a run and wait for its result."""
        response.success, response.message = self.autotuner.serve(self.settings,
                                                                  self.inputs.fresh)
        return response

    # diagnostics --------------------------------------------------------------------------
    def _node_status(self) -> Any:
        return node_status(self._parts, self.settings, self._last_output, self._steps,
                           self._now())

    def _publish_diagnostics(self) -> None:
        arr = diagnostic_array(self._parts, self._node_status(), self._last_output,
                               self._last_currents, self.pub_strain.get_subscription_count(),
                               self._now(), self.get_clock().now().to_msg())
        kinematics = arr.status[-1]
        if self.kinematics.report(kinematics.level != OK):
            self._throttled('kinematics', 'warning', kinematics.message)
        self.pub_diag.publish(arr)

    def _event_diagnostics(self) -> None:
        """Publish /diagnostics after an event (reject, clamp), at most every
        :data:`EVENT_DIAG_PERIOD` (a flood of bad setpoints stays cheap)."""
        now = self._now()
        if now - self._last_event_diag >= EVENT_DIAG_PERIOD:
            self._last_event_diag = now
            self._publish_diagnostics()

    def command_zero(self) -> None:
        """Publish one all-zero command and wait briefly for its delivery (clean exit; the
        driver's watchdog is the backstop)."""
        self._command_msg.data = _float_array(np.zeros(self.n))
        self.pub_command.publish(self._command_msg)
        self.pub_command.wait_for_all_acked(Duration(seconds=0.5))


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run sma_control controller``; returns the exit code (see
    :mod:`sma_control.controller_main`)."""
    from .controller_main import main as run

    return run(args)


if __name__ == '__main__':
    sys.exit(main())
