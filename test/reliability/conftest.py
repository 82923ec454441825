"""Fixtures of the reliability suite: a probe of the whole graph and product nodes in-process.

The graph-test harness (:mod:`sma_common.testing.graph`) gives every test a private ROS graph
(``ros_graph``). This file adds:

* :class:`Probe` (fixture ``probe``): one test-side node that subscribes to ``wire_states``,
  ``/diagnostics``, ``sim/sections``, publishes ``current_command`` and the setpoints, and calls
  the driver's services and any node's ``set_parameters``.
* :class:`InProcessNode` (fixture ``inproc``): a product node (the real class, e.g.
  :class:`sma_driver.driver_node.DriverNode`) constructed in the test process, in its own rclpy
  Context on the graph's domain, spun on a background thread. The test then reaches the node's
  hardware objects directly -- the simulated backend's ``break_wire`` and ``truth()``, the I2C
  rig's fault hooks -- which no topic, parameter or service of the driver process exposes.

Nodes made in this process (the probe, in-process product nodes) read the DDS discovery range
from this process's environment, not from the child environment the harness builds, so it is
confined to loopback here before any Context exists.
"""

from __future__ import annotations

import math
import os
import threading
import time
from typing import Any, Callable, Iterator, Sequence

import numpy as np
import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')

DRIVER = '/sma_driver'
CONTROLLER = '/sma_controller'
KINEMATICS = '/sma_kinematics'


def level(status: Any) -> int:
    """The level of a diagnostic_msgs/DiagnosticStatus as an int (it is a byte in rclpy)."""
    return status.level[0] if isinstance(status.level, bytes) else int(status.level)


def values(status: Any) -> dict[str, str]:
    """The key/value pairs of a DiagnosticStatus."""
    return {kv.key: kv.value for kv in status.values}


class Probe:
    """Test-side node of a reliability test (see the module docstring).

    ``states`` holds ``(monotonic receive time, stamp [s], resistance (n,), effort (n,))`` per
    ``wire_states`` message; ``diags`` every ``/diagnostics`` array received.
    """

    def __init__(self, graph: Any, name: str = 'reliability_probe'):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        self.graph = graph
        self.node = graph.node(name)
        self.states: list[tuple[float, float, np.ndarray, np.ndarray]] = []
        self.names: list[str] = []
        self.diags: list[Any] = []
        self.sections: list[Any] = []
        self.tips: list[Any] = []
        self.commands: list[tuple[float, np.ndarray]] = []
        self.strains: list[tuple[float, np.ndarray]] = []
        self.node.create_subscription(JointState, 'wire_states', self._on_states,
                                      qos_profile_sensor_data)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 50)
        self.node.create_subscription(JointState, 'sim/sections', self.sections.append,
                                      qos_profile_sensor_data)
        self.node.create_subscription(PoseStamped, 'tip_pose', self.tips.append,
                                      qos_profile_sensor_data)
        self.node.create_subscription(Float64MultiArray, 'current_command', self._on_command,
                                      qos_profile_sensor_data)
        self.node.create_subscription(JointState, 'wire_strain', self._on_strain,
                                      qos_profile_sensor_data)
        self.pub_command = self.node.create_publisher(Float64MultiArray, 'current_command', 10)
        self.pub_sections = self.node.create_publisher(JointState, 'setpoint/sections', 10)
        self.pub_wires = self.node.create_publisher(JointState, 'setpoint/wires', 10)
        self.pub_strain = self.node.create_publisher(JointState, 'wire_strain', 10)
        self._clients: dict[tuple[type, str], Any] = {}

    # receiving ----------------------------------------------------------------------------
    def _on_states(self, msg: Any) -> None:
        self.names = list(msg.name)
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.states.append((time.monotonic(), stamp, np.array(msg.position),
                            np.array(msg.effort)))

    def _on_command(self, msg: Any) -> None:
        self.commands.append((time.monotonic(), np.array(msg.data)))

    def _on_strain(self, msg: Any) -> None:
        self.strains.append((time.monotonic(), np.array(msg.position)))

    def since(self, t0: float) -> list[tuple[float, float, np.ndarray, np.ndarray]]:
        """``wire_states`` received after monotonic time ``t0``."""
        return [m for m in self.states if m[0] >= t0]

    def wait_states(self, count: int = 5, timeout: float = 30.0) -> None:
        """Spin until ``count`` more ``wire_states`` arrived."""
        start = len(self.states)
        self.graph.spin_until(lambda: len(self.states) >= start + count, timeout=timeout,
                              message=f'{count} wire_states')

    def effort(self, last: float = 0.15) -> np.ndarray:
        """Mean measured current [A] per wire over the last ``last`` seconds received."""
        assert self.states, 'no wire_states received'
        t_end = self.states[-1][0]
        return np.mean([m[3] for m in self.states if m[0] >= t_end - last], axis=0)

    def efforts_after(self, start: int, currents: Sequence[float] | None, count: int = 10,
                      skip: int = 2, timeout: float = 10.0) -> np.ndarray:
        """The measured currents [A], shape (count, n), of the ``wire_states`` received after
        the first ``start`` + ``skip`` messages, spinning (and re-sending ``currents`` at 20 Hz)
        until ``count`` of them are in: the samples the driver took after an event seen when
        ``start`` messages had arrived, judged by message, not by a time window (a driver not
        scheduled for a while sends nothing new, and the last messages received are then
        older than the event). ``skip``: a message of another topic may overtake one of
        ``wire_states`` in the middleware."""
        first = start + skip
        deadline = time.monotonic() + timeout
        while len(self.states) < first + count:
            assert time.monotonic() < deadline, (
                f'{first + count - len(self.states)} more wire_states did not arrive')
            if currents is not None:
                self.send(currents)
            self.graph.spin_for(0.05)
        return np.array([m[3] for m in self.states[first:first + count]])

    def max_effort(self, t0: float = -math.inf) -> np.ndarray:
        """Largest measured current [A] per wire in the ``wire_states`` since ``t0``."""
        rows = [m[3] for m in self.states if m[0] >= t0]
        assert rows, 'no wire_states received'
        return np.nanmax(np.array(rows), axis=0)

    def status(self, name: str, since: float | None = None) -> Any | None:
        """The latest DiagnosticStatus called ``name`` (e.g. '/sma_driver: driver')."""
        for arr in reversed(self.diags):
            for st in arr.status:
                if st.name == name:
                    return st
        return None

    def statuses(self, name: str) -> list[Any]:
        """Every DiagnosticStatus called ``name`` received so far, oldest first."""
        return [st for arr in self.diags for st in arr.status if st.name == name]

    def driver_status(self) -> Any | None:
        return self.status('/sma_driver: driver')

    def wire_status(self, wire: str) -> Any | None:
        return self.status(f'/sma_driver: {wire}')

    # sending ------------------------------------------------------------------------------
    def send(self, currents: Sequence[float]) -> None:
        """Publish one ``current_command`` [A]."""
        from std_msgs.msg import Float64MultiArray
        self.pub_command.publish(Float64MultiArray(data=[float(c) for c in currents]))

    def hold(self, currents: Sequence[float] | None, seconds: float, rate: float = 20.0
             ) -> float:
        """Spin ``seconds``, re-sending ``currents`` at ``rate`` Hz; returns the start time."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            if currents is not None:
                self.send(currents)
            self.graph.spin_for(1.0 / rate)
        return t0

    def joint_state(self, names: Sequence[str], position: Sequence[float]) -> Any:
        from sensor_msgs.msg import JointState
        msg = JointState()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.name = list(names)
        msg.position = [float(p) for p in position]
        return msg

    def send_sections(self, names: Sequence[str], position: Sequence[float]) -> None:
        self.pub_sections.publish(self.joint_state(names, position))

    def send_wires(self, names: Sequence[str], position: Sequence[float]) -> None:
        self.pub_wires.publish(self.joint_state(names, position))

    # services and parameters --------------------------------------------------------------
    def client(self, srv_type: type, name: str) -> Any:
        key = (srv_type, name)
        if key not in self._clients:
            self._clients[key] = self.node.create_client(srv_type, name)
        return self._clients[key]

    def call(self, srv_type: type, name: str, request: Any, timeout: float = 15.0) -> Any:
        client = self.client(srv_type, name)
        self.graph.spin_until(client.service_is_ready, timeout=timeout,
                              message=f'service {name}')
        future = client.call_async(request)
        self.graph.spin_until(future.done, timeout=timeout, message=f'reply of {name}')
        return future.result()

    def trigger(self, name: str) -> Any:
        from std_srvs.srv import Trigger
        return self.call(Trigger, name, Trigger.Request())

    def set_bool(self, name: str, data: bool) -> Any:
        from std_srvs.srv import SetBool
        return self.call(SetBool, name, SetBool.Request(data=data))

    def set_param_msgs(self, node: str, params: Sequence[Any]) -> list[Any]:
        """SetParameters with ready-made rcl_interfaces/Parameter messages; the results."""
        from rcl_interfaces.srv import SetParameters
        req = SetParameters.Request(parameters=list(params))
        return list(self.call(SetParameters, f'{node}/set_parameters', req).results)

    def set_param(self, node: str, name: str, value: Any) -> Any:
        """Set one parameter of ``node`` (e.g. '/sma_driver'); the SetParametersResult."""
        from rclpy.parameter import Parameter
        return self.set_param_msgs(node, [Parameter(name, value=value).to_parameter_msg()])[0]

    def get_params(self, node: str, names: Sequence[str]) -> list[Any]:
        """Current values (rcl_interfaces/ParameterValue) of ``names`` on ``node``."""
        from rcl_interfaces.srv import GetParameters
        req = GetParameters.Request(names=list(names))
        return list(self.call(GetParameters, f'{node}/get_parameters', req).values)

    def wait_for(self, predicate: Callable[[], bool], timeout: float = 15.0,
                 message: str = 'condition') -> None:
        self.graph.spin_until(predicate, timeout=timeout, message=message)


class InProcessNode:
    """A product node object spun in this process, in its own Context (see module docstring)."""

    def __init__(self, factory: Callable[..., Any], domain_id: int,
                 overrides: dict[str, Any] | None = None):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        params = [Parameter(k, value=v) for k, v in (overrides or {}).items()]
        self.node = factory(context=self.context, parameter_overrides=params)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self.lock = threading.Lock()      # held around each spin_once: test-side access
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            with self.lock:
                self.executor.spin_once(timeout_sec=0.005)
            time.sleep(0)   # let the test thread take the lock between callbacks

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        release = getattr(self.node, 'release_hardware', None)
        if release is not None:
            release()
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def probe(ros_graph: Any) -> Probe:
    """A :class:`Probe` in the test's graph."""
    return Probe(ros_graph)


@pytest.fixture
def inproc(ros_graph: Any) -> Iterator[Callable[..., InProcessNode]]:
    """Factory: ``inproc(NodeClass, **parameter_overrides)`` -> a started InProcessNode."""
    made: list[InProcessNode] = []

    def make(factory: Callable[..., Any], **overrides: Any) -> InProcessNode:
        node = InProcessNode(factory, ros_graph.domain_id, overrides)
        made.append(node)
        return node

    try:
        yield make
    finally:
        for node in made:
            node.close()


def start_driver(graph: Any, **params: Any) -> Any:
    """``ros2 run sma_driver driver`` with the given parameters (200 Hz unless given)."""
    params.setdefault('publish_rate', 200.0)
    return graph.start('sma_driver', 'driver', params=params)


CONTROLLER_STATUS = '/sma_controller: controller'


def controller_values(probe: Probe) -> dict[str, str]:
    """The key/values of the controller's latest node status ({} before the first)."""
    st = probe.status(CONTROLLER_STATUS)
    return values(st) if st is not None else {}


def start_controlled(graph: Any, probe: Probe, **ctl: Any) -> tuple[Any, Any]:
    """A driver (200 Hz) and a controller process (``stale_timeout`` 0.3 s unless given);
    returns once the controller commands and reports its status."""
    drv = start_driver(graph)
    ctl.setdefault('stale_timeout', 0.3)
    c = graph.start('sma_control', 'controller', params=ctl)
    probe.wait_states(10, timeout=30.0)
    probe.wait_for(lambda: len(probe.commands) > 10 and probe.status(CONTROLLER_STATUS)
                   is not None, timeout=30.0, message='controller commanding and reporting')
    return drv, c


@pytest.fixture
def driver_starter(ros_graph: Any) -> Callable[..., Any]:
    """Factory: ``driver_starter(**params)`` starts a driver process in the test's graph."""
    return lambda **params: start_driver(ros_graph, **params)


Probe.level = staticmethod(level)
Probe.values = staticmethod(values)
Probe.controller_values = controller_values
Probe.start_controlled = lambda self, **ctl: start_controlled(self.graph, self, **ctl)
