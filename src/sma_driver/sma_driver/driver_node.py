"""The ``sma_driver`` node: a managed (lifecycle) node between the topics and the hardware.

``ros2 run sma_driver driver [--ros-args -p robot:=... -p backend:=sim|serial|i2c ...]``

Lifecycle (as a ros2_control hardware component): *configure* opens the backend and starts
publishing ``wire_states`` at the sensing current; *activate* is the only state in which
commanded current flows; *deactivate*, *cleanup* and *shutdown* bring every channel to zero and
(cleanup, shutdown) close the hardware. ``autostart`` (default true) walks the node to active.

Every current passes :class:`sma_driver.safety.SafetySupervisor` first. A
:class:`~sma_hardware_interface.BackendError` from any backend call never stops the node: it
reports ERROR on ``/diagnostics``, commands zero where it can, closes the backend and reopens
it with exponential backoff (``reconnect_delay`` doubling up to ``reconnect_max_delay``), then
resumes publishing. See the package README for parameters (declared in
:mod:`sma_driver.driver_parameters`), topics and services.

Clocks: the tick, the diagnostics timer, the command watchdog, the thermal estimate, the on-time
budget and the reconnect timers run on the steady (monotonic) clock, whatever ``use_sim_time``
says; ROS time only stamps the messages. ``use_sim_time`` is fixed at start (a run-time change
is refused): a ``/clock`` that stops or runs slow cannot stretch a guard.

Lifecycle requests: every ``change_state`` request is answered; a transition that is not
available from the current state (or an unknown id or label) is refused (``success`` false,
the reason logged), never raised out of the executor.
"""

from __future__ import annotations

import array
import math
import sys
import threading
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from lifecycle_msgs.srv import ChangeState
from rcl_interfaces.msg import ParameterType, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from sma_common import NodeHooks, run_node
from sma_common.parameters import descriptor as _descriptor
from sma_common.parameters import integers_as_doubles
from sma_description import load_robot
from sma_description.errors import RobotDescriptionError
from sma_hardware_interface import BackendError, CommandRejected, Health, reset_faults
from sma_kinematics.messages import quaternion_from_matrix, set_pose
from sma_kinematics.transforms import tip_transform
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from . import diagnostics
from .backends import create_backend
from .command_message import command_values
from .config import (DriverConfig, absolute_limits, check_max_current, check_runtime_guard,
                     validate_config, wire_thermal_models)
from .driver_parameters import declare_driver_parameters
from .errors import DriverConfigError
from .safety import SafetySupervisor, ThermalGuard

NODE_NAME = 'sma_driver'
OPEN_CIRCUIT_TIME = 0.1     # s a commanded current must be missing before it is reported
REJECT_LOG_PERIOD = 1.0     # s between log lines about rejected commands
DIAGNOSTICS_PERIOD = 1.0    # s
# A: a measured current within this of zero below it is ADC noise of a unipolar source and is
# published as 0; a more negative one is published as measured (a wiring fault to see)
NEGATIVE_NOISE = 0.005

_S = ParameterType.PARAMETER_STRING


def _float_field(msg: Any, field: str, n: int) -> np.ndarray:
    """Give ``msg.<field>`` (a float64[] field) ``n`` zeros; return a writable numpy view of it.

    The view is taken of the ``array('d')`` the message stores (its setter may copy), so
    writing through it updates the field in place, with no allocation per message.
    """
    setattr(msg, field, array.array('d', bytes(8 * n)))
    return np.frombuffer(getattr(msg, field), dtype=np.float64)


def _set_stamp(stamp: Any, nanoseconds: int) -> None:
    """Write ``nanoseconds`` [ns] into a builtin_interfaces/Time in place."""
    stamp.sec, stamp.nanosec = divmod(nanoseconds, 1_000_000_000)


class DriverNode(LifecycleNode):
    """Lifecycle node driving one robot's wires through a backend (see the module docstring).

    Raises (from the constructor)
    ------
    RobotDescriptionError, DriverConfigError
        For a bad robot or bad parameters (the message names the value).
    """

    def __init__(self, **kwargs: Any):
        super().__init__(NODE_NAME, **kwargs)
        robot = self.declare_parameter(
            'robot', 'goergen_3wire',
            _descriptor('shipped robot id or robot description YAML path', _S,
                        read_only=True)).value
        self.description = load_robot(robot)
        # the guards' clock: monotonic whatever use_sim_time says (ROS time stamps messages)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.config = validate_config(self._declare_parameters(robot), self.description)
        self.start_config = self.config     # the bounds of the guards at runtime
        d = self.description
        self.wire_ids = list(d.wire_ids)
        self.n = len(self.wire_ids)
        guard = ThermalGuard(wire_thermal_models(d, self._defaults),
                             self.config.ambient_temperature, self.config.max_wire_temperature,
                             self.config.max_on_time, self.config.sensing_current,
                             self.config.on_time_recovery)
        self.supervisor = SafetySupervisor(
            absolute_limits(d), d.max_channels_on, guard, self.config.command_timeout,
            self.config.max_current, self.config.sensing_current, names=self.wire_ids)

        self.backend: Any = None
        self.active = False
        self.fault = ''
        self.configure_error = ''
        self.applied = np.zeros(self.n)
        self._last_sample_current = np.full(self.n, math.nan)
        self._last_sample_resistance = np.full(self.n, math.nan)
        self._missing_since = np.full(self.n, math.nan)
        self._open_circuit = np.zeros(self.n, dtype=bool)
        self._cut = np.zeros(self.n, dtype=bool)    # open circuits, held at 0 A until ~/reset
        self._backend_cut = np.zeros(self.n, dtype=bool)   # held at 0 A by the backend itself
        self._health: Health | None = None
        self._last_levels: tuple[int, ...] = ()
        self._last_tick: float | None = None
        self._next_reconnect = 0.0
        self._reconnect_delay = self.config.reconnect_delay
        self._reconnect_attempts = 0
        self._last_reject_log = -math.inf
        self._last_truth = -math.inf
        self._timer = None

        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_states = self.create_publisher(JointState, 'wire_states', qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', qos)
        self.pub_sim_sections = self.pub_sim_tip = self.pub_sim_wires = None
        if self.config.backend == 'sim':
            self.pub_sim_sections = self.create_publisher(JointState, 'sim/sections', qos)
            self.pub_sim_tip = self.create_publisher(PoseStamped, 'sim/tip_pose', qos)
            self.pub_sim_wires = self.create_publisher(JointState, 'sim/wires', qos)
        # current_command is a forward-command interface: only the newest command matters
        # (each one replaces the last). The tick takes it from a keep-last-1 queue, and no
        # executor callback runs per message: a flood overwrites commands in the middleware
        # (about 20 µs of its receive thread each) instead of costing the process a Python
        # callback each (about 75 µs) that competes with the tick
        command_qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        self._command_sub = self.create_subscription(
            Float64MultiArray, 'current_command', self._on_command, command_qos, raw=True)
        self._subscriptions.remove(self._command_sub)     # polled by _take_command, not spun
        self.create_service(Trigger, '~/estop', self._on_estop)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(SetBool, '~/enable', self._on_enable)
        self.add_pre_set_parameters_callback(integers_as_doubles(self))
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.create_timer(DIAGNOSTICS_PERIOD, self._publish_diagnostics, clock=self._steady)
        # rclpy's change_state service raises RCLError out of the executor for a transition
        # that is not available now: answer every request instead
        self._lifecycle_change_state = self._service_change_state.callback
        self._service_change_state.callback = self._on_change_state

        # the hot path's preallocated objects: one message, its arrays, scratch buffers
        self._states_msg = JointState()
        self._states_msg.name = self.wire_ids
        self._position = _float_field(self._states_msg, 'position', self.n)
        self._effort = _float_field(self._states_msg, 'effort', self.n)
        self._position[:] = math.nan
        self._guard_current = np.zeros(self.n)
        self._any_missing = False
        self._any_cut = False
        self._truth_period = 1.0 / self.config.sim_truth_rate
        self._sections_msg = JointState()
        self._sections_msg.name = [f'{s}/{f}' for s in d.section_ids
                                   for f in ('kappa', 'phi', 'length')]
        self._sections_position = _float_field(self._sections_msg, 'position',
                                               3 * len(d.section_ids))
        self._tip_msg = PoseStamped()
        self._tip_msg.header.frame_id = d.base_frame
        self._wires_msg = JointState()
        self._wires_msg.name = [f'{w}/{f}' for f in ('current', 'applied', 'temperature')
                                for w in self.wire_ids]
        self._wires_position = _float_field(self._wires_msg, 'position', 3 * self.n)

    def destroy_node(self) -> None:
        """Destroy the polled command subscription (the node's list no longer holds it), then
        the node."""
        self._command_sub.destroy()
        super().destroy_node()

    # parameters ---------------------------------------------------------------------------
    def _declare_parameters(self, robot: str) -> DriverConfig:
        config, self._defaults, self.hardware_id = declare_driver_parameters(
            self, self.description, robot)
        return config

    def _validate_parameters(self, params: list) -> SetParametersResult:
        try:
            for prm in params:
                name, value = prm.name, prm.value
                if name == 'max_current':
                    check_max_current(value, self.description)
                    limit = float(np.minimum(absolute_limits(self.description), value).min())
                    if self.supervisor.sensing_current > limit:
                        raise DriverConfigError(
                            f'max_current {value!r} A is below sensing_current '
                            f'{self.supervisor.sensing_current!r} A')
                elif name == 'sensing_current':
                    if not (math.isfinite(value) and 0.0 <= value <= self.supervisor.limits.min()):
                        raise DriverConfigError(
                            f'sensing_current {value!r} A must be in '
                            f'[0, {float(self.supervisor.limits.min())!r}] A')
                    check_runtime_guard(name, value, self.start_config, self.description)
                elif name in ('command_timeout', 'max_wire_temperature', 'max_on_time',
                              'on_time_recovery', 'publish_rate', 'reconnect_delay',
                              'reconnect_max_delay'):
                    check_runtime_guard(name, value, self.start_config, self.description)
                elif name == 'use_sim_time':
                    raise DriverConfigError(
                        'use_sim_time is fixed at start on the driver (its guards run on the '
                        'steady clock; ROS time only stamps messages)')
                elif name == 'sim_link_down' and self.config.backend != 'sim':
                    raise DriverConfigError('sim_link_down only applies to backend sim')
        except DriverConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list) -> None:
        changes = {}
        for prm in params:
            name, value = prm.name, prm.value
            if name == 'max_current':
                self.supervisor.set_max_current(value)
            elif name == 'sensing_current':
                self.supervisor.set_sensing_current(value)
            elif name == 'command_timeout':
                self.supervisor.watchdog.timeout = value
            elif name == 'max_wire_temperature':
                self.supervisor.guard.max_temperature = float(value)
            elif name == 'max_on_time':
                self.supervisor.guard.max_on_time = float(value)
            elif name == 'on_time_recovery':
                self.supervisor.guard.on_time_recovery = float(value)
            elif name == 'sim_link_down' and self.backend is not None:
                self.backend.link_down = bool(value)
            elif name == 'publish_rate' and self._timer is not None:
                self.destroy_timer(self._timer)
                self._timer = self.create_timer(1.0 / value, self._tick, clock=self._steady)
            if name in DriverConfig.__dataclass_fields__:
                changes[name] = value
        if changes:
            self.config = self.config.replace(**changes)
        if self.backend is not None:
            self._apply(self._now())

    # lifecycle ----------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self.backend = create_backend(self.config.backend, self.description,
                                          **self.config.backend_params)
        except Exception as exc:   # any constructor failure (e.g. OSError of a port) is reported
            self.configure_error = f'backend {self.config.backend!r}: {exc}'
            if not self.config.autostart:
                # with autostart, main() prints it as the process's one error line and exits 2
                self.get_logger().error(self.configure_error)
            return TransitionCallbackReturn.FAILURE
        if self.config.backend == 'sim':
            self.backend.link_down = bool(self.get_parameter('sim_link_down').value)
        self.configure_error = ''
        self.fault = ''
        self._reconnect_delay = self.config.reconnect_delay
        try:
            self.backend.open()
            self._health = self.backend.health()
        except BackendError as exc:
            self._on_fault(exc, self._now())
        self.applied = np.full(self.n, -1.0)   # force the first write
        self._apply(self._now())
        self._timer = self.create_timer(1.0 / self.config.publish_rate, self._tick,
                                        clock=self._steady)
        self.get_logger().info(
            f'configured: robot {self.description.id!r}, backend {self.config.backend!r}, '
            f'{self.n} channels, {self.config.publish_rate:g} Hz')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.supervisor.clear_command()
        self.active = True
        self._apply(self._now())
        self.get_logger().info('active: commanded currents flow')
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self.supervisor.clear_command()
        self._apply(self._now())
        self.get_logger().info('inactive: commanded currents zero')
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.release_hardware()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.release_hardware()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.release_hardware()
        return TransitionCallbackReturn.SUCCESS

    def release_hardware(self) -> None:
        """Zero every channel, close the backend and stop publishing (idempotent).

        The hardware comes first (no ROS call can stop it from being zeroed); the timer is
        destroyed last, and a failure to destroy it (context already shut down) is ignored.
        """
        self.active = False
        self.supervisor.clear_command()
        backend, self.backend = self.backend, None
        if backend is not None:
            try:
                backend.set_currents(np.zeros(self.n))
            except (BackendError, CommandRejected):
                pass
            try:
                backend.close()
            except BackendError as exc:
                self.get_logger().warning(f'closing the backend failed: {exc}')
        if self._timer is not None:
            timer, self._timer = self._timer, None
            try:
                self.destroy_timer(timer)
            except Exception:    # noqa: BLE001 - teardown after the context ended
                pass
        self.applied = np.zeros(self.n)

    def _on_change_state(self, request: ChangeState.Request, response: ChangeState.Response
                         ) -> ChangeState.Response:
        """Answer a lifecycle ``change_state`` request: run it if it is available from the
        current state, otherwise refuse it (``success`` false) and log why."""
        t = request.transition
        available = {(tid, label) for tid, label, *_ in self._state_machine.available_transitions}
        match = [tid for tid, label in available
                 if (t.label and label == t.label) or (not t.label and tid == t.id)]
        state = self._state_machine.current_state[1]
        if not match:
            names = sorted(f'{label} ({tid})' for tid, label in available)
            self.get_logger().warning(
                f'lifecycle request refused: transition {t.label or t.id!r} is not available '
                f'in state {state!r} (available: {", ".join(names)})',
                throttle_duration_sec=1.0)
            response.success = False
            return response
        request.transition.id, request.transition.label = match[0], ''
        try:
            return self._lifecycle_change_state(request, response)
        except Exception as exc:   # noqa: BLE001 - a request must never stop the driver
            self.get_logger().error(f'lifecycle request {t.id!r} in state {state!r} failed: '
                                    f'{exc}')
            response.success = False
            return response

    # the loop -----------------------------------------------------------------------------
    def _now(self) -> float:
        """Seconds on the steady clock: the time base of every guard."""
        return time.monotonic()

    def _apply(self, now: float) -> None:
        """Write the supervisor's output to the backend if it changed."""
        if self.backend is None or self.fault:
            return
        out = self.supervisor.output(now, self.active)
        if self._any_cut:
            out[self._cut] = 0.0
        if (out != self.applied).any():
            try:
                self.backend.set_currents(out)
            except BackendError as exc:
                self._on_fault(exc, now)
                return
            self.applied = out

    def _on_fault(self, exc: Exception, now: float) -> None:
        first = not self.fault
        self.fault = str(exc) or type(exc).__name__
        try:
            self.backend.set_currents(np.zeros(self.n))
        except BackendError:
            pass
        try:
            self.backend.close()
        except BackendError:
            pass
        self.applied = np.zeros(self.n)
        self._next_reconnect = now + self._reconnect_delay
        if first:
            self.get_logger().error(f'hardware fault: {self.fault}; reconnecting')
            self._publish_diagnostics()

    def _reconnect(self, now: float) -> None:
        self._reconnect_attempts += 1
        try:
            self.backend.open()
            self._health = self.backend.health()
        except BackendError as exc:
            self.fault = str(exc) or type(exc).__name__
            self._reconnect_delay = min(2.0 * self._reconnect_delay,
                                        self.config.reconnect_max_delay)
            self._next_reconnect = now + self._reconnect_delay
            return
        self.get_logger().info(
            f'hardware back after {self._reconnect_attempts} attempt(s): {self.fault}')
        self.fault = ''
        self._reconnect_delay = self.config.reconnect_delay
        self._reconnect_attempts = 0
        self.applied = np.full(self.n, -1.0)
        self._apply(now)
        self._publish_diagnostics()

    def _tick(self) -> None:
        """Sample, guard, apply, publish: the hot path, run at ``publish_rate``.

        One clock read, no per-tick allocation besides the backend's sample and the numpy
        temporaries of a few vector operations; diagnostics are published here only when a
        level changes (:meth:`_levels` is a cheap signature), otherwise by their 1 Hz timer.
        """
        backend = self.backend
        if backend is None:
            return
        self._take_command()
        now = time.monotonic()
        if self.fault:
            if now >= self._next_reconnect:
                self._reconnect(now)
            if self.fault:
                self._last_tick = now
                return
        try:
            sample = backend.sample()
        except BackendError as exc:
            self._on_fault(exc, now)
            return
        if sample.lost:
            # nothing arrived: nothing to publish; the next sample's step covers the gap
            self._apply(now)
            return
        dt = 0.0 if self._last_tick is None else min(max(now - self._last_tick, 0.0), 0.1)
        self._last_tick = now
        current, resistance = sample.current, sample.resistance
        guard_current = self._guard_current
        np.copyto(guard_current, self.applied)
        np.copyto(guard_current, current, where=np.isfinite(current))
        if self.supervisor.observe(guard_current, resistance, dt):
            for k in np.flatnonzero(self.supervisor.guard.tripped):
                self.get_logger().error(
                    f'{self.wire_ids[k]} tripped: {self.supervisor.guard.trip_reason[k]}',
                    throttle_duration_sec=1.0)
        self._apply(now)
        self._track_open_circuit(current, now)
        self._last_sample_current = current
        self._last_sample_resistance = resistance
        msg = self._states_msg
        _set_stamp(msg.header.stamp, self.get_clock().now().nanoseconds)
        self._position[:] = resistance
        effort = self._effort
        effort[:] = current
        np.copyto(effort, 0.0, where=(effort < 0.0) & (effort > -NEGATIVE_NOISE))
        self.pub_states.publish(msg)
        if self.pub_sim_sections is not None and now - self._last_truth >= self._truth_period:
            self._last_truth = now
            self._publish_truth(msg.header.stamp)
        if self._levels(now) != self._last_levels:
            self._publish_diagnostics()

    def _track_open_circuit(self, measured: np.ndarray, now: float) -> None:
        """A wire is open when its commanded current (> 10 mA) has not flowed, i.e. measured
        below 20 % of it or not measured at all, for longer than OPEN_CIRCUIT_TIME."""
        applied = self.applied
        missing = (applied > 0.01) & ~(np.abs(measured) >= 0.2 * applied)   # NaN: missing
        if not missing.any():
            if self._any_missing:
                self._missing_since.fill(math.nan)
                self._open_circuit = self._cut.copy()
                self._any_missing = False
            return
        self._any_missing = True
        since = self._missing_since
        np.copyto(since, now, where=missing & np.isnan(since))
        since[~missing] = math.nan
        overdue = missing & (now - since > OPEN_CIRCUIT_TIME)
        opened = overdue & ~self._cut
        if opened.any():
            # is the missing current explained by the backend holding the channel at zero
            # itself (a chip that does not answer, a latched short)? then the backend owns
            # the channel and reports its cause; it revives the channel on its own
            revived = self._refresh_backend_cut()
            held = opened & (self._backend_cut | revived)
            if held.any():
                # restart their timers: re-checked every OPEN_CIRCUIT_TIME while held, and a
                # channel the backend has just revived gets the full time for its current to
                # flow (its first sample may still read the zero it was held at)
                opened &= ~held
                since[held] = now
        if opened.any():
            # no current into an open circuit (a loose connector may arc): cut the channel
            # to zero, latched until ~/reset; the wire stays ERROR on /diagnostics
            self._cut |= opened
            self._any_cut = True
            for k in np.flatnonzero(opened):
                self.get_logger().error(
                    f'{self.wire_ids[k]}: commanded {applied[k]:.3f} A does not flow (open '
                    f'circuit); channel cut to 0 A until ~/reset')
            self._apply(now)
        self._open_circuit = ((missing & (now - since > OPEN_CIRCUIT_TIME) & ~self._backend_cut)
                              | self._cut)

    def _refresh_backend_cut(self) -> np.ndarray:
        """Fetch the backend's health now and take its ``channel_cut`` mask; return the
        channels it released since the last refresh (their open-circuit timers restart)."""
        revived = np.zeros(self.n, dtype=bool)
        try:
            self._health = self.backend.health()
        except BackendError as exc:
            self._on_fault(exc, self._now())
            return revived
        cut = np.zeros(self.n, dtype=bool)
        if self._health.channel_cut:
            cut[:len(self._health.channel_cut)] = self._health.channel_cut[:self.n]
        np.greater(self._backend_cut, cut, out=revived)
        if revived.any():
            self._missing_since[revived] = math.nan
        self._backend_cut[:] = cut
        return revived

    def _levels(self, now: float | None = None) -> tuple:
        """A cheap signature of everything that decides a diagnostic level."""
        s = self.supervisor
        if now is None:
            now = self._now()
        return (bool(self.fault), s.estop.latched, s.enabled,
                self.active and s.watchdog.expired(now),
                s.guard.tripped.tobytes(), self._open_circuit.tobytes(),
                self._backend_cut.tobytes())

    def _publish_truth(self, stamp: Any) -> None:
        """Publish the simulator's ground truth (sim backend) on sim/sections, sim/tip_pose and
        sim/wires (``<wire>/current``: the true current [A], ``<wire>/applied``: the current the
        physics is given [A], ``<wire>/temperature``: the true wire temperature [K]).

        Reuses one message of each type; the quaternion is the plain-float Shepperd method
        of :func:`sma_kinematics.messages.quaternion_from_matrix` (microseconds, where
        scipy's Rotation costs tens of them).
        """
        try:
            truth = self.backend.truth()
        except BackendError as exc:
            self._on_fault(exc, self._now())
            return
        arcs = [tuple(a) for a in truth.arcs]
        wires = self._wires_msg
        wires.header.stamp.sec, wires.header.stamp.nanosec = stamp.sec, stamp.nanosec
        n = self.n
        self._wires_position[:n] = truth.current
        self._wires_position[n:2 * n] = self.backend.applied_currents()
        self._wires_position[2 * n:] = truth.temperature
        self.pub_sim_wires.publish(wires)
        t = tip_transform(self.description, arcs)
        sections = self._sections_msg
        sections.header.stamp.sec, sections.header.stamp.nanosec = stamp.sec, stamp.nanosec
        self._sections_position[:] = np.asarray(arcs, dtype=float).reshape(-1)
        self.pub_sim_sections.publish(sections)
        pose = self._tip_msg
        pose.header.stamp.sec, pose.header.stamp.nanosec = stamp.sec, stamp.nanosec
        set_pose(pose.pose, t[:3, 3].tolist(), quaternion_from_matrix(t))
        self.pub_sim_tip.publish(pose)

    def _publish_diagnostics(self) -> None:
        now = self._now()
        if self.backend is not None and not self.fault:
            self._refresh_backend_cut()
        state = self._state_label()
        a = diagnostics.assess(
            lifecycle_state=state, backend_name=self.config.backend, fault=self.fault,
            safety=self.supervisor.state(now), health=self._health, wire_ids=self.wire_ids,
            current=self._last_sample_current, resistance=self._last_sample_resistance,
            applied=self.applied, limits=self.supervisor.limits,
            temperature=self.supervisor.guard.temperature,
            max_temperature=self.supervisor.guard.max_temperature,
            open_circuit=tuple(self._open_circuit), active=self.active,
            reconnect_attempts=self._reconnect_attempts)
        self._last_levels = self._levels()
        self.pub_diag.publish(diagnostics.build_array(
            a, self.wire_ids, self.hardware_id, self.get_clock().now().to_msg(),
            self.get_fully_qualified_name()))

    def _state_label(self) -> str:
        if self.active:
            return 'active'
        return 'inactive' if self.backend is not None else 'unconfigured'

    # commands and services ----------------------------------------------------------------
    def _take_command(self) -> None:
        """Take the newest ``current_command`` waiting in the middleware (if any), serialized."""
        taken = self._command_sub.handle.take_message(Float64MultiArray, True)
        if taken is not None:
            self._on_command(taken[0])

    def _on_command(self, raw: bytes) -> None:
        """Validate and store a serialized command (cheap); this tick applies it.

        A command waits at most one tick period (1 / ``publish_rate``) in the middleware. Its
        length is checked on the bytes before any value is read
        (:func:`~sma_driver.command_message.command_values`).
        """
        now = self._now()
        try:
            try:
                values = command_values(raw)
            except ValueError as exc:
                self.supervisor.reject(f'current_command not readable: {exc}')
            self.supervisor.command(values, now)
        except CommandRejected as exc:
            if now - self._last_reject_log >= REJECT_LOG_PERIOD:
                self._last_reject_log = now
                self.get_logger().warning(
                    f'current_command rejected ({self.supervisor.rejected_count} so far): {exc}')

    def _on_estop(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self.supervisor.estop.trigger('~/estop service')
        self._apply(self._now())
        self.get_logger().warning('e-stop latched: zero current until ~/reset')
        self._publish_diagnostics()
        response.success = True
        response.message = 'e-stop latched: every channel at zero until ~/reset'
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        ok, message = self.supervisor.reset()
        if self.backend is not None:
            released = reset_faults(self.backend)
            if released:
                message += f'; backend faults released {released!r}'
        if self._any_cut:
            names = [self.wire_ids[k] for k in np.flatnonzero(self._cut)]
            message += f'; open-circuit channels {names!r} re-enabled'
            self._cut[:] = False
            self._any_cut = False
            self._open_circuit = np.zeros(self.n, dtype=bool)
            self._missing_since.fill(math.nan)
        self._apply(self._now())
        self.get_logger().info(f'reset: {message}')
        self._publish_diagnostics()
        response.success = ok
        response.message = message
        return response

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response
                   ) -> SetBool.Response:
        self.supervisor.enabled = bool(request.data)
        self._apply(self._now())
        self._publish_diagnostics()
        response.success = True
        response.message = 'enabled' if request.data else 'disabled: sensing current only'
        return response


def autostart(node: DriverNode, stop: threading.Event) -> str:
    """Configure and activate ``node`` when its ``autostart`` parameter is set (and no stop
    signal came first); why configuring failed, '' when it did not."""
    if node.config.autostart and not stop.is_set():
        node.trigger_configure()
        if node.configure_error:
            return node.configure_error
        if not stop.is_set():
            node.trigger_activate()
    return ''


#: The driver's part of a node process (sma_common.run_nodes): autostart before the spin; at
#: the end every channel is zeroed and the backend closed while the ROS context is still valid.
PROCESS_HOOKS = NodeHooks(start=autostart, make_safe=DriverNode.release_hardware)
#: What the constructor raises for a bad robot or parameter (exit 2).
CONFIG_ERRORS = (RobotDescriptionError, DriverConfigError, KeyError, ParameterException,
                 ValueError, TypeError)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run sma_driver driver``; returns the exit code.

    SIGINT and SIGTERM only set a flag (rclpy's own handlers are not installed): the spin loop
    ends within one ``spin_once`` timeout, every channel is set to zero and the backend closed
    while the ROS context is still valid, and the process exits 0. With rclpy's handlers the
    context is shut down from the signal, asynchronously, and a tick or service callback that
    runs in that window raises on its publisher (exit 1). A bad robot, parameter or
    ``--ros-args``, or a backend that cannot be configured, exits 2 with one line on stderr.
    See :mod:`sma_common.process` for the order of start and teardown.
    """
    return run_node(NODE_NAME, args, DriverNode, CONFIG_ERRORS,
                    lambda node: node.config.executor, PROCESS_HOOKS,
                    lambda node: node.config.thread_priority)


if __name__ == '__main__':
    sys.exit(main())
