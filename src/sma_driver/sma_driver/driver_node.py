"""The ``sma_driver`` node: a managed (lifecycle) node between the topics and the hardware.

``ros2 run sma_driver driver [--ros-args -p robot:=... -p backend:=sim|serial|i2c ...]``

Lifecycle (as a ros2_control hardware component): *configure* opens the backend and starts
publishing ``wire_states`` at the sensing current; *activate* is the only state in which
commanded current flows; *deactivate*, *cleanup* and *shutdown* bring every channel to zero and
(cleanup, shutdown) close the hardware. ``autostart`` (default true) walks the node to active.

Every current passes :class:`sma_driver.safety.SafetySupervisor` first; what a tick does to the
hardware is :class:`sma_driver.driver_loop.DriverLoop`. A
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

import math
import sys
import threading
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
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
from sma_hardware_interface import BackendError, CommandRejected
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from . import diagnostics
from .backends import create_backend
from .command_message import command_values
from .config import DriverConfig, absolute_limits, validate_config, wire_thermal_models
from .driver_loop import DriverLoop
from .driver_parameters import declare_driver_parameters
from .errors import DriverConfigError
from .lifecycle_requests import answer_every_request
from .message_fields import float_field
from .message_fields import set_stamp as _set_stamp
from .parameter_updates import apply_to_supervisor, check_update
from .safety import SafetySupervisor, ThermalGuard
from .sim_truth import SimTruthMessages

NODE_NAME = 'sma_driver'
REJECT_LOG_PERIOD = 1.0     # s between log lines about rejected commands
DIAGNOSTICS_PERIOD = 1.0    # s
# A: a measured current within this of zero below it is ADC noise of a unipolar source and is
# published as 0; a more negative one is published as measured (a wiring fault to see)
NEGATIVE_NOISE = 0.005

_S = ParameterType.PARAMETER_STRING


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

        self._loop = DriverLoop(self.supervisor, self.wire_ids, lambda: self.config,
                                self.get_logger(), self._publish_diagnostics, self._now)
        self.configure_error = ''
        self._last_levels: tuple[int, ...] = ()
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
        answer_every_request(self)

        # the hot path's preallocated objects: one message and its arrays
        self._states_msg = JointState()
        self._states_msg.name = self.wire_ids
        self._position = float_field(self._states_msg, 'position', self.n)
        self._effort = float_field(self._states_msg, 'effort', self.n)
        self._position[:] = math.nan
        self._truth_period = 1.0 / self.config.sim_truth_rate
        self._truth = SimTruthMessages(d)
        self._sections_msg, self._tip_msg = self._truth.sections, self._truth.tip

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
                check_update(prm.name, prm.value, supervisor=self.supervisor,
                             backend=self.config.backend, start_config=self.start_config,
                             description=self.description)
        except DriverConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: list) -> None:
        changes = {}
        for prm in params:
            name, value = prm.name, prm.value
            if name == 'sim_link_down' and self.backend is not None:
                self.backend.link_down = bool(value)
            elif name == 'publish_rate' and self._timer is not None:
                self.destroy_timer(self._timer)
                self._timer = self.create_timer(1.0 / value, self._tick, clock=self._steady)
            else:
                apply_to_supervisor(self.supervisor, name, value)
            if name in DriverConfig.__dataclass_fields__:
                changes[name] = value
        if changes:
            self.config = self.config.replace(**changes)
        if self.backend is not None:
            self._loop.apply(self._now())

    # lifecycle ----------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            backend = create_backend(self.config.backend, self.description,
                                     **self.config.backend_params)
        except Exception as exc:   # any constructor failure (e.g. OSError of a port) is reported
            self.configure_error = f'backend {self.config.backend!r}: {exc}'
            if not self.config.autostart:
                # with autostart, main() prints it as the process's one error line and exits 2
                self.get_logger().error(self.configure_error)
            return TransitionCallbackReturn.FAILURE
        if self.config.backend == 'sim':
            backend.link_down = bool(self.get_parameter('sim_link_down').value)
        self.configure_error = ''
        self._loop.open(backend)
        self._timer = self.create_timer(1.0 / self.config.publish_rate, self._tick,
                                        clock=self._steady)
        self.get_logger().info(
            f'configured: robot {self.description.id!r}, backend {self.config.backend!r}, '
            f'{self.n} channels, {self.config.publish_rate:g} Hz')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.supervisor.clear_command()
        self._loop.active = True
        self._loop.apply(self._now())
        self.get_logger().info('active: commanded currents flow')
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._loop.active = False
        self.supervisor.clear_command()
        self._loop.apply(self._now())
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
        self._loop.active = False
        self.supervisor.clear_command()
        self._loop.release()
        if self._timer is not None:
            timer, self._timer = self._timer, None
            try:
                self.destroy_timer(timer)
            except Exception:    # noqa: BLE001 - teardown after the context ended
                pass

    # the loop -----------------------------------------------------------------------------
    def _now(self) -> float:
        """Seconds on the steady clock: the time base of every guard."""
        return time.monotonic()

    def _tick(self) -> None:
        """Take the newest command, run the loop's tick (:meth:`DriverLoop.step`), publish the
        sample on wire_states (and, at ``sim_truth_rate``, the simulator's ground truth): the
        hot path, run at ``publish_rate``.

        One clock read, no per-tick allocation besides the backend's sample and the numpy
        temporaries of a few vector operations; diagnostics are published here only when a
        level changes (:meth:`DriverLoop.levels` is a cheap signature), otherwise by their
        1 Hz timer.
        """
        if self._loop.backend is None:
            return
        self._take_command()
        now = time.monotonic()
        sample = self._loop.step(now)
        if sample is None:
            return
        msg = self._states_msg
        _set_stamp(msg.header.stamp, self.get_clock().now().nanoseconds)
        self._position[:] = sample.resistance
        effort = self._effort
        effort[:] = sample.current
        np.copyto(effort, 0.0, where=(effort < 0.0) & (effort > -NEGATIVE_NOISE))
        self.pub_states.publish(msg)
        if self.pub_sim_sections is not None and now - self._last_truth >= self._truth_period:
            self._last_truth = now
            self._publish_truth(msg.header.stamp)
        if self._loop.levels(now) != self._last_levels:
            self._publish_diagnostics()

    # the loop's state, as the node's clients read it
    @property
    def backend(self) -> Any:
        """The configured backend (None before configure and after cleanup)."""
        return self._loop.backend

    @property
    def applied(self) -> np.ndarray:
        """The currents [A] last written to the backend."""
        return self._loop.applied

    @applied.setter
    def applied(self, value: np.ndarray) -> None:
        self._loop.applied = value

    def _publish_truth(self, stamp: Any) -> None:
        """Publish the simulator's ground truth (sim backend) on sim/wires, sim/sections and
        sim/tip_pose (:mod:`sma_driver.sim_truth`), stamped ``stamp``."""
        try:
            truth = self.backend.truth()
        except BackendError as exc:
            self._loop.fail(exc, self._now())
            return
        self.pub_sim_wires.publish(
            self._truth.fill_wires(stamp, truth, self.backend.applied_currents()))
        sections, tip = self._truth.fill_shape(stamp, truth)
        self.pub_sim_sections.publish(sections)
        self.pub_sim_tip.publish(tip)

    def _publish_diagnostics(self) -> None:
        """Publish the driver's and every wire's status on /diagnostics (:meth:`DriverLoop.assess`,
        the backend's health fetched first)."""
        now = self._now()
        if self.backend is not None and not self._loop.fault:
            self._loop.refresh_backend_cut()
        a = self._loop.assess(now, self.config.backend)
        self._last_levels = self._loop.levels(self._now())
        self.pub_diag.publish(diagnostics.build_array(
            a, self.wire_ids, self.hardware_id, self.get_clock().now().to_msg(),
            self.get_fully_qualified_name()))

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
        self._loop.apply(self._now())
        self.get_logger().warning('e-stop latched: zero current until ~/reset')
        self._publish_diagnostics()
        response.success = True
        response.message = 'e-stop latched: every channel at zero until ~/reset'
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        ok, message = self._loop.reset()
        self._loop.apply(self._now())
        self.get_logger().info(f'reset: {message}')
        self._publish_diagnostics()
        response.success = ok
        response.message = message
        return response

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response
                   ) -> SetBool.Response:
        self.supervisor.enabled = bool(request.data)
        self._loop.apply(self._now())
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
