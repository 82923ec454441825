"""Graph tests of the driver node with the sim backend: real processes over loopback DDS.

Each safety rule of sma_driver.safety has a test here that drives it through the topics,
services and parameters of a running ``ros2 run sma_driver driver``.
"""

from __future__ import annotations

import math
import signal
import time
from typing import Any

import numpy as np
import pytest

from sma_driver.testing import sequences

SENSING = 0.02          # A, default sensing current
ATOL = 0.01             # A, measured current vs applied (ADC LSB 0.25 mA, noise 0.1 mA)


class Probe:
    """Test-side node: wire_states, diagnostics, sim/sections, services, parameters."""

    def __init__(self, graph: Any, ns: str = ''):
        from diagnostic_msgs.msg import DiagnosticArray
        from rcl_interfaces.srv import SetParameters
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import JointState
        from std_srvs.srv import SetBool, Trigger

        self.graph = graph
        self.seq = sequences.WireStatesProbe(graph, name='probe')
        self.node = self.seq.node
        self.diags: list[Any] = []
        self.sections: list[Any] = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append, 10)
        self.node.create_subscription(JointState, 'sim/sections', self.sections.append,
                                      qos_profile_sensor_data)
        self.estop = self.node.create_client(Trigger, '/sma_driver/estop')
        self.reset = self.node.create_client(Trigger, '/sma_driver/reset')
        self.enable = self.node.create_client(SetBool, '/sma_driver/enable')
        self.params = self.node.create_client(SetParameters, '/sma_driver/set_parameters')

    @property
    def states(self) -> list:
        return self.seq.messages

    def wait_states(self, count: int = 5, timeout: float = 20.0) -> None:
        start = len(self.states)
        self.graph.spin_until(lambda: len(self.states) >= start + count, timeout=timeout,
                              message='wire_states')

    def effort(self, last: float = 0.15) -> np.ndarray:
        """Mean measured current [A] per wire over the last ``last`` seconds received."""
        t_end = self.states[-1][0]
        rows = [m[3] for m in self.states if m[0] >= t_end - last]
        return np.mean(rows, axis=0)

    def call(self, client: Any, request: Any, timeout: float = 10.0) -> Any:
        self.graph.spin_until(lambda: client.service_is_ready(), timeout=timeout,
                              message=f'service {client.srv_name}')
        future = client.call_async(request)
        self.graph.spin_until(future.done, timeout=timeout, message='service reply')
        return future.result()

    def trigger(self, client: Any) -> Any:
        from std_srvs.srv import Trigger
        return self.call(client, Trigger.Request())

    def set_param(self, name: str, value: Any) -> Any:
        from rclpy.parameter import Parameter
        from rcl_interfaces.srv import SetParameters
        req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        return self.call(self.params, req).results[0]

    def driver_status(self) -> Any | None:
        for arr in reversed(self.diags):
            for st in arr.status:
                if st.name == '/sma_driver: driver':
                    return st
        return None

    def wire_status(self, wire: str) -> Any | None:
        for arr in reversed(self.diags):
            for st in arr.status:
                if st.name == f'/sma_driver: {wire}':
                    return st
        return None

    def hold(self, currents: Any, seconds: float) -> None:
        self.seq.hold(currents, seconds)


def level(status: Any) -> int:
    return status.level[0] if isinstance(status.level, bytes) else int(status.level)


def values(status: Any) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def start(graph: Any, **params: Any) -> Any:
    params.setdefault('publish_rate', 200.0)
    return graph.start('sma_driver', 'driver', params=params)


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_standard_sequence_on_sim_backend(ros_graph):
    """0.3 A on w1: effort 0.3 A, resistance falls, NaN rejected, watchdog ends it; exit 0."""
    proc = start(ros_graph)
    probe = Probe(ros_graph)
    summary = sequences.run_standard_sequence(ros_graph, 3, probe=probe.seq)
    assert summary['names'] == ['w1', 'w2', 'w3']
    sequences.check_standard_summary(summary, SENSING, atol=ATOL)
    assert proc.stop(sig=signal.SIGINT) == 0
    assert 'Traceback' not in proc.log_path.read_text()


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_heating_w1_bends_towards_w1_in_sim_truth(ros_graph):
    """Ground truth: heating w1 (psi = 0) bends the section towards +x: phi ≈ 0, kappa > 0."""
    proc = start(ros_graph)
    probe = Probe(ros_graph)
    probe.wait_states()
    probe.hold([0.45, 0.0, 0.0], 2.0)
    assert probe.sections, 'no sim/sections'
    msg = probe.sections[-1]
    assert list(msg.name) == ['s1/kappa', 's1/phi', 's1/length']
    kappa, phi, length = msg.position
    assert kappa > 1.0, f'kappa {kappa} 1/m: w1 at 0.45 A for 2 s should bend the section'
    assert abs(math.remainder(phi, 2 * math.pi)) < 0.1
    assert length == pytest.approx(0.1, rel=1e-6)
    assert proc.stop(sig=signal.SIGTERM) == 0


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_clamp_and_max_current_can_only_lower(ros_graph):
    start(ros_graph)
    probe = Probe(ros_graph)
    probe.wait_states()
    probe.hold([5.0, 0.0, 0.0], 0.4)
    assert probe.effort()[0] == pytest.approx(0.6, abs=ATOL)      # description limit
    result = probe.set_param('max_current', 0.2)
    assert result.successful, result.reason
    probe.hold([5.0, 0.0, 0.0], 0.4)
    assert probe.effort()[0] == pytest.approx(0.2, abs=ATOL)
    result = probe.set_param('max_current', 0.7)
    assert not result.successful
    assert 'would raise the hard limit' in result.reason and '0.7' in result.reason
    probe.hold([5.0, 0.0, 0.0], 0.4)
    assert probe.effort()[0] == pytest.approx(0.2, abs=ATOL)


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_bad_commands_rejected_whole_and_counted(ros_graph):
    # the longest watchdog: the valid command must stay in force while the bad ones arrive
    # (with the default 0.5 s a loaded machine measured past it)
    proc = start(ros_graph, command_timeout=2.0)
    probe = Probe(ros_graph)
    probe.wait_states()
    probe.hold([0.25, 0.0, 0.0], 0.3)
    for bad in ([math.nan, 0.0, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1], [], [math.inf, 0, 0]):
        probe.seq.send(bad)
        ros_graph.spin_for(0.05)
    ros_graph.spin_for(0.2)
    np.testing.assert_allclose(probe.effort(0.1), [0.25, SENSING, SENSING], atol=ATOL)
    ros_graph.spin_until(lambda: probe.driver_status() is not None and
                         values(probe.driver_status())['rejected_commands'] == '5',
                         timeout=5.0, message='rejected_commands = 5')
    assert 'current_command rejected' in proc.output()


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_watchdog_zeroes_warns_and_recovers(ros_graph):
    start(ros_graph, command_timeout=0.3)
    probe = Probe(ros_graph)
    probe.wait_states()
    probe.hold([0.3, 0.0, 0.0], 0.4)
    ros_graph.spin_for(0.6)
    np.testing.assert_allclose(probe.effort(0.1), [SENSING] * 3, atol=ATOL)
    ros_graph.spin_until(lambda: probe.driver_status() is not None
                         and level(probe.driver_status()) == 1
                         and 'watchdog' in probe.driver_status().message, timeout=3.0,
                         message='watchdog WARN')
    probe.hold([0.3, 0.0, 0.0], 0.3)
    assert probe.effort(0.1)[0] == pytest.approx(0.3, abs=ATOL)
    ros_graph.spin_until(lambda: level(probe.driver_status()) == 0, timeout=3.0,
                         message='diagnostics OK again')


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_estop_latches_until_reset(ros_graph):
    start(ros_graph)
    probe = Probe(ros_graph)
    probe.wait_states()
    probe.hold([0.3, 0.0, 0.0], 0.3)
    assert probe.trigger(probe.estop).success
    probe.hold([0.3, 0.3, 0.0], 0.4)
    np.testing.assert_allclose(probe.effort(0.1), [0.0, 0.0, 0.0], atol=ATOL)
    assert np.isnan(probe.states[-1][2]).all(), 'no current: resistance must be NaN'
    assert 'e-stop' in probe.driver_status().message
    reply = probe.trigger(probe.reset)
    assert reply.success, reply.message
    probe.hold([0.3, 0.3, 0.0], 0.3)
    np.testing.assert_allclose(probe.effort(0.1), [0.3, 0.3, SENSING], atol=ATOL)


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_enable_false_stops_commanded_current(ros_graph):
    from std_srvs.srv import SetBool
    start(ros_graph)
    probe = Probe(ros_graph)
    probe.wait_states()
    assert probe.call(probe.enable, SetBool.Request(data=False)).success
    probe.hold([0.3, 0.0, 0.0], 0.4)
    np.testing.assert_allclose(probe.effort(0.1), [SENSING] * 3, atol=ATOL)
    assert probe.call(probe.enable, SetBool.Request(data=True)).success
    probe.hold([0.3, 0.0, 0.0], 0.3)
    assert probe.effort(0.1)[0] == pytest.approx(0.3, abs=ATOL)


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_relay_limit_atbr_tendril_rejects_two_zones(ros_graph):
    # the longest watchdog: the one-zone command stays in force while the two-zone ones are
    # refused (with the default 0.5 s a loaded machine measured past it)
    proc = start(ros_graph, robot='atbr_tendril', command_timeout=2.0)
    probe = Probe(ros_graph)
    probe.wait_states()
    one = [0.0] * 15
    one[3] = 1.0
    probe.hold(one, 0.4)
    eff = probe.effort(0.1)
    assert eff[3] == pytest.approx(1.0, abs=ATOL)
    assert np.count_nonzero(eff > ATOL) == 1
    two = list(one)
    two[9] = 1.0
    probe.hold(two, 0.4)
    eff = probe.effort(0.1)
    assert eff[3] == pytest.approx(1.0, abs=ATOL) and eff[9] == pytest.approx(0.0, abs=ATOL)
    assert 'relay topology' in proc.output()
    ros_graph.spin_until(lambda: 'relay topology' in values(probe.driver_status())
                         ['last_reject_reason'], timeout=3.0, message='reject reason')


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_overheat_trips_wire_with_error_until_reset(ros_graph):
    # a low limit (330 K) so that 0.6 A trips w1 within about a second
    start(ros_graph, max_wire_temperature=330.0)
    probe = Probe(ros_graph)
    probe.wait_states()
    t0 = time.monotonic()
    while time.monotonic() - t0 < 8.0:
        probe.hold([0.6, 0.0, 0.0], 0.2)
        st = probe.wire_status('w1')
        if st is not None and level(st) == 2:
            break
    st = probe.wire_status('w1')
    assert st is not None and level(st) == 2 and 'overheat' in st.message, st
    assert level(probe.driver_status()) == 2
    probe.hold([0.6, 0.0, 0.0], 0.3)
    np.testing.assert_allclose(probe.effort(0.1), [0.0, SENSING, SENSING], atol=ATOL)
    reply = probe.trigger(probe.reset)          # still hot: refused
    assert not reply.success and 'w1' in reply.message
    deadline = time.monotonic() + 10.0
    while not reply.success and time.monotonic() < deadline:
        ros_graph.spin_for(0.5)
        reply = probe.trigger(probe.reset)
    assert reply.success, reply.message
    probe.hold([0.1, 0.0, 0.0], 0.3)
    assert probe.effort(0.1)[0] == pytest.approx(0.1, abs=ATOL)


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_hardware_fault_reported_and_recovered(ros_graph):
    proc = start(ros_graph, reconnect_delay=0.1, reconnect_max_delay=0.4)
    probe = Probe(ros_graph)
    probe.wait_states()
    assert probe.set_param('sim_link_down', True).successful
    ros_graph.spin_until(lambda: probe.driver_status() is not None
                         and level(probe.driver_status()) == 2, timeout=5.0,
                         message='diagnostics ERROR')
    assert 'hardware fault' in probe.driver_status().message
    ros_graph.spin_for(0.3)
    n = len(probe.states)
    ros_graph.spin_for(0.5)
    assert len(probe.states) == n, 'no wire_states while the hardware is down'
    assert proc.alive()
    assert probe.set_param('sim_link_down', False).successful
    probe.wait_states(20, timeout=5.0)
    probe.hold([0.3, 0.0, 0.0], 0.3)
    assert probe.effort(0.1)[0] == pytest.approx(0.3, abs=ATOL)
    ros_graph.spin_until(lambda: level(probe.driver_status()) == 0, timeout=3.0,
                         message='diagnostics OK after reconnect')


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_lifecycle_no_current_before_activate(ros_graph):
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState
    proc = start(ros_graph, autostart=False)
    probe = Probe(ros_graph)
    change = probe.node.create_client(ChangeState, '/sma_driver/change_state')
    probe.hold([0.3, 0.0, 0.0], 0.5)
    assert not probe.states, 'unconfigured: no wire_states'
    req = ChangeState.Request()
    req.transition.id = Transition.TRANSITION_CONFIGURE
    assert probe.call(change, req).success
    probe.wait_states()
    probe.hold([0.3, 0.0, 0.0], 0.4)
    np.testing.assert_allclose(probe.effort(0.1), [SENSING] * 3, atol=ATOL)
    req.transition.id = Transition.TRANSITION_ACTIVATE
    assert probe.call(change, req).success
    probe.hold([0.3, 0.0, 0.0], 0.4)
    assert probe.effort(0.1)[0] == pytest.approx(0.3, abs=ATOL)
    req.transition.id = Transition.TRANSITION_DEACTIVATE
    assert probe.call(change, req).success
    probe.hold([0.3, 0.0, 0.0], 0.3)
    np.testing.assert_allclose(probe.effort(0.1), [SENSING] * 3, atol=ATOL)
    assert proc.stop() == 0


@pytest.mark.graph
@pytest.mark.timeout(30)
@pytest.mark.parametrize('params, match', [
    ({'robot': 'no_such_robot'}, 'not a shipped robot'),
    ({'max_current': 0.7}, 'would raise the hard limit'),
    ({'backend': 'can'}, 'backend must be one of'),
], ids=['robot', 'max_current', 'backend'])
def test_bad_start_parameters_exit_2_with_one_line(ros_graph, params, match):
    proc = start(ros_graph, **params)
    proc.popen.wait(timeout=20.0)
    assert proc.popen.returncode == 2
    out = proc.output().strip().splitlines()
    assert len(out) == 1 and match in out[0], out


# in-process checks of the hot path's message handling (own Context, no graph) -------------
@pytest.fixture
def inprocess_driver(request):
    """A configured, active DriverNode (sim) without its timer; parametrize indirectly with
    a dict of parameter overrides (default: none, goergen_3wire)."""
    import rclpy
    from rclpy.parameter import Parameter
    from sma_driver.driver_node import DriverNode
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=114)
    overrides = getattr(request, 'param', {})
    node = DriverNode(context=ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in overrides.items()])
    node.trigger_configure()
    node.trigger_activate()
    node.destroy_timer(node._timer)
    yield node
    node.release_hardware()
    node.destroy_node()
    ctx.try_shutdown()


def test_float_field_view_writes_into_the_message_in_place():
    from sensor_msgs.msg import JointState
    from sma_driver.message_fields import float_field as _float_field
    msg = JointState()
    view = _float_field(msg, 'effort', 3)
    view[:] = [0.1, 0.2, 0.3]
    assert list(msg.effort) == [0.1, 0.2, 0.3]
    view[1] = math.nan
    assert math.isnan(msg.effort[1])


def test_tick_publishes_the_sample_it_took(inprocess_driver):
    """The message carries the tick's sample, stamped on ROS time; the tick's own time (the
    guards' time base) is the steady clock."""
    node = inprocess_driver
    time.sleep(0.01)
    ros0, steady0 = node.get_clock().now().nanoseconds, time.monotonic()
    node._tick()
    ros1, steady1 = node.get_clock().now().nanoseconds, time.monotonic()
    msg = node._states_msg
    np.testing.assert_array_equal(np.asarray(msg.effort),
                                  np.maximum(node._loop.last_current, 0.0))
    np.testing.assert_array_equal(np.asarray(msg.position), node._loop.last_resistance)
    stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    assert ros0 <= stamp_ns <= ros1
    assert steady0 <= node._loop.last_tick <= steady1


def test_sim_truth_pose_is_the_kinematics_of_the_truth_sections(inprocess_driver):
    """sim/tip_pose against tip_transform of sim/sections and scipy's quaternion."""
    from scipy.spatial.transform import Rotation
    from sma_kinematics.transforms import tip_transform
    node = inprocess_driver
    node.backend.set_currents(np.array([0.45, 0.0, 0.0]))   # straight to the physics
    deadline = time.monotonic() + 20.0          # about 1 s of physics bends it towards w1
    while node.backend.truth().arcs[0].kappa < 0.5 and time.monotonic() < deadline:
        time.sleep(0.05)
    node._publish_truth(node._states_msg.header.stamp)
    arcs = np.asarray(node._sections_msg.position).reshape(-1, 3)
    assert arcs[0, 0] > 0.1                     # kappa [1/m]: bent, so the rotation is not I
    t = tip_transform(node.description, [tuple(a) for a in arcs])
    p, o = node._tip_msg.pose.position, node._tip_msg.pose.orientation
    np.testing.assert_allclose([p.x, p.y, p.z], t[:3, 3], atol=1e-12)
    q = Rotation.from_matrix(t[:3, :3]).as_quat()
    q = q if q[3] >= 0 else -q
    np.testing.assert_allclose([o.x, o.y, o.z, o.w], q, atol=1e-9)
    assert node._tip_msg.header.frame_id == node.description.base_frame


# runtime parameters may tighten the guards, never weaken them ------------------------------
def _guard_state(node: Any) -> dict[str, float]:
    """What each guard parameter is in force as: node parameter and supervisor value."""
    sup = node.supervisor
    state = {name: node.get_parameter(name).value for name in
             ('command_timeout', 'max_wire_temperature', 'max_on_time', 'sensing_current')}
    state.update(watchdog=sup.watchdog.timeout, guard_temperature=sup.guard.max_temperature,
                 guard_on_time=sup.guard.max_on_time, sensing=sup.sensing_current,
                 guard_sensing=sup.guard.sensing_current)
    return state


def _set(node: Any, **values: Any) -> Any:
    from rclpy.parameter import Parameter
    results = node.set_parameters_atomically([Parameter(k, value=v) for k, v in values.items()])
    return results


@pytest.mark.parametrize('inprocess_driver, name, value, match', [
    ({}, 'command_timeout', 0.6, 'command_timeout 0.6 s is above its start value 0.5 s'),
    ({}, 'command_timeout', 2.0, 'above its start value 0.5 s'),
    ({}, 'command_timeout', 1e9, 'weaken the command watchdog'),
    ({}, 'max_wire_temperature', 473.2, 'max_wire_temperature 473.2 K is above its start '
     'value 473.15 K'),
    ({'max_wire_temperature': 400.0}, 'max_wire_temperature', 450.0,
     'above its start value 400.0 K: a higher limit would weaken the overheat guard'),
    ({}, 'max_wire_temperature', 1e6, 'weaken the overheat guard'),
    ({}, 'sensing_current', 0.05, 'sensing_current 0.05 A is above its start value 0.02 A'),
    ({'robot': 'atbr_tendril'}, 'max_on_time', 0.0, 'max_on_time 0 would turn the on-time '
     'rule off'),
    ({'robot': 'atbr_tendril'}, 'max_on_time', 20.0, 'max_on_time 20.0 s is above its start '
     'value 15.0 s'),
], indirect=['inprocess_driver'])
def test_weakening_guard_parameter_is_refused_and_changes_nothing(inprocess_driver, name,
                                                                  value, match):
    node = inprocess_driver
    before = _guard_state(node)
    result = _set(node, **{name: value})
    assert not result.successful
    assert match in result.reason, result.reason
    assert _guard_state(node) == before


@pytest.mark.parametrize('inprocess_driver', [{}], indirect=True)
def test_one_weakening_value_refuses_the_whole_set(inprocess_driver):
    node = inprocess_driver
    before = _guard_state(node)
    result = _set(node, command_timeout=0.2, max_wire_temperature=500.0)
    assert not result.successful and 'max_wire_temperature 500.0 K' in result.reason
    assert _guard_state(node) == before


@pytest.mark.parametrize('inprocess_driver', [{}], indirect=True)
def test_shorter_command_timeout_ends_a_command_sooner(inprocess_driver):
    """0.5 s at start, lowered to 0.2 s: a command fed at t0 is zeroed by t0 + 0.3 s (it was
    still in force there with 0.5 s); restoring the start value is allowed."""
    node = inprocess_driver
    sup = node.supervisor
    t0 = 1000.0
    sup.command([0.3, 0.0, 0.0], t0)
    np.testing.assert_allclose(sup.output(t0 + 0.3, True), [0.3, SENSING, SENSING])
    result = _set(node, command_timeout=0.2)
    assert result.successful, result.reason
    assert sup.watchdog.timeout == 0.2 and node.config.command_timeout == 0.2
    np.testing.assert_allclose(sup.output(t0 + 0.19, True), [0.3, SENSING, SENSING])
    np.testing.assert_allclose(sup.output(t0 + 0.3, True), [SENSING] * 3)
    assert _set(node, command_timeout=0.5).successful
    assert sup.watchdog.timeout == 0.5


@pytest.mark.parametrize('inprocess_driver', [{}], indirect=True)
def test_lower_temperature_limit_and_sensing_current_take_effect(inprocess_driver):
    node = inprocess_driver
    sup = node.supervisor
    assert _set(node, max_wire_temperature=330.0, sensing_current=0.01).successful
    assert sup.guard.max_temperature == 330.0
    np.testing.assert_allclose(sup.output(1000.0, True), [0.01] * 3)
    # the estimate of w1 at 0.6 A crosses 330 K: tripped under the lowered limit
    tripped = []
    for _ in range(400):
        tripped += sup.guard.update(np.array([0.6, 0.01, 0.01]), np.full(3, 6.9), 0.01)
    assert tripped == [0] and '330.0 K' in sup.guard.trip_reason[0]


@pytest.mark.parametrize('inprocess_driver', [{'robot': 'atbr_tendril'}], indirect=True)
def test_tendril_on_time_may_be_lowered_and_then_trips_sooner(inprocess_driver):
    node = inprocess_driver
    guard = node.supervisor.guard
    assert guard.max_on_time == 15.0
    assert _set(node, max_on_time=0.5).successful
    current = np.zeros(15)
    current[3] = 1.0
    tripped = []
    for _ in range(6):                                 # 0.6 s on one zone
        tripped += guard.update(current, np.full(15, math.nan), 0.1)
    assert tripped == [3] and 'max_on_time 0.5 s' in guard.trip_reason[3]


def test_channel_revived_by_the_backend_gets_the_full_open_circuit_time(inprocess_driver,
                                                                        monkeypatch):
    """A channel the backend held at zero (an I2C monitor that NACKed) and then revived may read
    the zero it was held at in its first sample: that is not an open circuit. A channel whose
    current still does not flow a full OPEN_CIRCUIT_TIME after the revival is cut."""
    from sma_hardware_interface import Health, HealthLevel
    from sma_driver.open_circuit import OPEN_CIRCUIT_TIME
    node = inprocess_driver
    cut = [(False, True, False)]
    monkeypatch.setattr(node.backend, 'health', lambda: Health(
        HealthLevel.OK, 'stub', (HealthLevel.OK,) * 3, ('ok',) * 3, cut[0]))
    node.applied = np.array([0.3, 0.3, 0.02])
    nan = math.nan
    t = 100.0
    step = 0.3 * OPEN_CIRCUIT_TIME
    for _ in range(10):                        # w2 unmeasured while the backend holds it
        node._loop.track_open_circuit(np.array([0.3, nan, 0.02]), t)
        t += step
    assert not node._loop.circuits.cut.any()
    cut[0] = (False, False, False)             # revived; its first samples still read 0 A
    for _ in range(3):
        node._loop.track_open_circuit(np.array([0.3, 0.0, 0.02]), t)
        t += step
    assert not node._loop.circuits.cut.any()
    node._loop.track_open_circuit(np.array([0.3, 0.3, 0.02]), t)   # the current flows again
    assert not node._loop.circuits.cut.any() and not node._loop.circuits.open_circuit.any()
    # w2 held and revived again, but now its current never flows: cut after the full time
    cut[0] = (False, True, False)
    for _ in range(10):
        node._loop.track_open_circuit(np.array([0.3, nan, 0.02]), t)
        t += step
    cut[0] = (False, False, False)
    t_revived = t
    while not node._loop.circuits.cut[1]:
        node._loop.track_open_circuit(np.array([0.3, 0.0, 0.02]), t)
        assert t - t_revived < 3 * OPEN_CIRCUIT_TIME, 'an open circuit after revival not cut'
        t += step
    assert t - t_revived > OPEN_CIRCUIT_TIME
    assert not node._loop.circuits.cut[0] and not node._loop.circuits.cut[2]
