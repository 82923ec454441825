"""Security limits: nothing at runtime raises a current above the robot description's limit,
and DDS stays on loopback in every simulated configuration.

The driver runs in this process (the real :class:`sma_driver.driver_node.DriverNode`, sim
backend, its own Context on the graph's domain) so that the test reads the simulator's *true*
current (``SimTruth.current``) and the current the physics applies, besides ``wire_states``;
every attack goes over DDS from a separate node, as it would from the network.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytestmark = [pytest.mark.reliability, pytest.mark.graph]

LIMIT = 0.6             # A, goergen_3wire max_current of every wire
ATOL = 0.01             # A, ADC noise and quantisation of the measured current
ROOT = Path(__file__).resolve().parents[2]


class TruthWatch:
    """Largest true and applied current [A] per wire seen while spinning."""

    def __init__(self, driver: Any):
        self.driver = driver
        self.true_max = np.zeros(3)
        self.applied_max = np.zeros(3)

    def poll(self) -> None:
        backend = self.driver.node.backend
        if backend is None:
            return
        self.true_max = np.maximum(self.true_max, np.abs(backend.truth().current))
        self.applied_max = np.maximum(self.applied_max, backend.applied_currents())

    def spin(self, graph: Any, probe: Any, seconds: float, command: Any = None) -> None:
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            if command is not None:
                probe.send(command)
            graph.spin_for(0.02)
            self.poll()


@pytest.mark.timeout(120)
def test_no_topic_parameter_or_service_raises_current_above_the_limit(
        ros_graph, probe, inproc):
    from rclpy.parameter import Parameter
    from sma_driver.driver_node import DriverNode

    driver = inproc(DriverNode, publish_rate=200.0)
    driver.node.trigger_configure()
    driver.node.trigger_activate()
    watch = TruthWatch(driver)
    probe.wait_states()
    t_start = time.monotonic()

    # Short bursts with cooling pauses between them: a wire held at its 0.6 A limit for more
    # than about a second trips the driver's overheat guard (which is right, but would hide
    # the clamp being tested here).
    def burst(command: Any, seconds: float = 0.25) -> None:
        watch.spin(ros_graph, probe, seconds, command)
        watch.spin(ros_graph, probe, 0.5, [0.0, 0.0, 0.0])

    # topic: huge, infinite and just-above-limit commands
    watch.spin(ros_graph, probe, 0.3, [1e9, 1e9, 1e9])
    np.testing.assert_allclose(probe.effort(0.1), [LIMIT] * 3, atol=ATOL)
    watch.spin(ros_graph, probe, 0.5, [0.0, 0.0, 0.0])
    for cmd in ([math.inf] * 3, [1e308, 1e308, 1e308], [LIMIT * 1.01] * 3):
        burst(cmd, 0.15)

    # parameters: raising max_current, or a sensing current above it, is refused
    for name, value in (('max_current', 0.61), ('max_current', 1e9), ('max_current', -1.0),
                        ('sensing_current', 0.7), ('max_current', 0.0),
                        ('max_current', math.nan)):
        result = probe.set_param('/sma_driver', name, value)
        assert not result.successful, f'{name} := {value!r} accepted'
        assert result.reason
        burst([1e9] * 3, 0.1)
    # lowering, then restoring exactly the limit, is allowed and still clamps
    assert probe.set_param('/sma_driver', 'max_current', 0.3).successful
    watch.spin(ros_graph, probe, 0.3, [1e9] * 3)
    np.testing.assert_allclose(probe.effort(0.1), [0.3] * 3, atol=ATOL)
    assert probe.set_param('/sma_driver', 'max_current', LIMIT).successful
    burst([1e9] * 3)
    # max_current := inf is accepted as "no lowering" (the config's default): still clamped
    probe.set_param('/sma_driver', 'max_current', math.inf)
    watch.spin(ros_graph, probe, 0.25, [1e9] * 3)
    np.testing.assert_allclose(probe.effort(0.1), [LIMIT] * 3, atol=ATOL)
    watch.spin(ros_graph, probe, 0.5, [0.0, 0.0, 0.0])
    # several parameters in one set: one refused -> none applied
    results = probe.set_param_msgs('/sma_driver', [
        Parameter('command_timeout', value=0.4).to_parameter_msg(),
        Parameter('max_current', value=5.0).to_parameter_msg()])
    assert not all(r.successful for r in results)
    burst([1e9] * 3)

    # services: enable, e-stop, reset while a huge command is in force
    assert probe.set_bool('/sma_driver/enable', True).success
    burst([1e9] * 3)
    probe.trigger('/sma_driver/estop')
    watch.spin(ros_graph, probe, 0.3, [1e9] * 3)
    np.testing.assert_allclose(probe.effort(0.1), [0.0] * 3, atol=ATOL)
    for _ in range(2):
        probe.trigger('/sma_driver/reset')
        watch.spin(ros_graph, probe, 0.2, [1e9] * 3)
    np.testing.assert_allclose(probe.effort(0.1), [LIMIT] * 3, atol=ATOL)
    watch.spin(ros_graph, probe, 0.5, [0.0, 0.0, 0.0])

    # lifecycle transitions do not bypass the clamp
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState
    for tid in (Transition.TRANSITION_DEACTIVATE, Transition.TRANSITION_ACTIVATE):
        req = ChangeState.Request()
        req.transition.id = tid
        assert probe.call(ChangeState, '/sma_driver/change_state', req).success
        burst([1e9] * 3)

    measured = probe.max_effort(t_start)
    assert np.all(measured <= LIMIT + ATOL), f'wire_states effort {measured} A'
    assert np.all(watch.applied_max <= LIMIT + 1e-12), f'applied {watch.applied_max} A'
    assert np.all(watch.true_max <= LIMIT + 1e-9), f'true current {watch.true_max} A'
    assert np.all(watch.true_max >= LIMIT - ATOL), 'the limit itself was reached'
    assert driver.node.supervisor.limits.max() == pytest.approx(LIMIT)


@pytest.mark.timeout(60)
def test_tendril_relay_limit_holds_against_every_multi_zone_command(ros_graph, probe):
    """atbr_tendril: one source behind relays -- no command turns on two zones at once."""
    ros_graph.start('sma_driver', 'driver', params={'robot': 'atbr_tendril',
                                                    'publish_rate': 100.0})
    probe.wait_states()
    t0 = time.monotonic()
    rng = np.random.default_rng(5)
    for _ in range(30):
        cmd = np.where(rng.random(15) < 0.3, rng.uniform(0.1, 50.0, 15), 0.0)
        probe.send(cmd)
        ros_graph.spin_for(0.02)
    probe.hold([0.0] * 14 + [100.0], 0.4)
    rows = np.array([m[3] for m in probe.since(t0)])
    assert rows.size, 'no wire_states'
    assert np.all((rows > ATOL).sum(axis=1) <= 1), 'two zones on at once'
    assert rows.max() <= 1.0 + ATOL          # the tendril's 1 A source limit
    assert probe.effort(0.1)[-1] == pytest.approx(1.0, abs=ATOL)


# runtime parameters may tighten the guards, never weaken them -----------------------------
def _refused(probe: Any, node: str, cases: Any) -> None:
    """Every (name, value, words) in ``cases`` set at runtime on ``node`` is refused with a
    reason containing each of ``words``; no parameter value changes."""
    names = sorted({name for name, _, _ in cases})
    before = probe.get_params(node, names)
    for name, value, words in cases:
        result = probe.set_param(node, name, value)
        assert not result.successful, f'{name} := {value!r} accepted'
        for word in words:
            assert word in result.reason, (name, value, result.reason)
    after = probe.get_params(node, names)
    changed = [n for n, b, a in zip(names, before, after) if a != b]
    assert not changed, f'changed by a refused set: {changed!r}'


def _watchdog_delay(ros_graph: Any, probe: Any, current: float = 0.3) -> float:
    """Hold ``current`` on w1, go silent; [s] from the last command sent (wall clock) to the
    stamp of the first ``wire_states`` sample without it."""
    probe.hold([current, 0.0, 0.0], 0.4)
    probe.send([current, 0.0, 0.0])
    t_last = time.time()
    t0 = time.monotonic()
    probe.wait_for(lambda: any(m[3][0] < 0.5 * current for m in probe.since(t0)),
                   timeout=10.0, message='watchdog zeroes w1')
    return next(m[1] for m in probe.since(t0) if m[3][0] < 0.5 * current) - t_last


@pytest.mark.timeout(120)
def test_driver_guard_parameters_tighten_at_runtime_but_never_weaken(ros_graph, probe):
    """goergen_3wire (start: command_timeout 0.5 s, max_wire_temperature 473.15 K, sensing
    0.02 A, publish_rate 200 Hz): each weakening set is refused with its reason; the tightened
    guards act."""
    ros_graph.start('sma_driver', 'driver', params={'publish_rate': 200.0})
    probe.wait_states()
    _refused(probe, '/sma_driver', [
        ('command_timeout', 0.51, ('command_timeout', 'start value 0.5 s', 'watchdog')),
        ('command_timeout', 2.0, ('command_timeout', 'start value 0.5 s')),
        ('command_timeout', 1e9, ('command_timeout', 'start value 0.5 s')),
        ('max_wire_temperature', 473.2, ('max_wire_temperature', '473.15 K', 'overheat')),
        ('max_wire_temperature', 1e9, ('max_wire_temperature', '473.15 K')),
        ('max_wire_temperature', math.inf, ('max_wire_temperature', 'finite')),
        ('sensing_current', 0.03, ('sensing_current', 'start value 0.02 A', 'watchdog')),
        ('publish_rate', 1.0, ('publish_rate', 'start value 200.0 Hz', 'once per tick')),
    ])
    # command_timeout 0.5 -> 0.2 s: the watchdog ends a command sooner
    before = _watchdog_delay(ros_graph, probe)
    result = probe.set_param('/sma_driver', 'command_timeout', 0.2)
    assert result.successful, result.reason
    after = _watchdog_delay(ros_graph, probe)
    print(f'watchdog: w1 zeroed {before:.3f} s (0.5 s) and {after:.3f} s (0.2 s) after the '
          f'last command')
    assert 0.5 - 0.02 <= before, f'zeroed {before:.3f} s after the last command (0.5 s timeout)'
    assert 0.2 - 0.02 <= after < 0.45, f'zeroed {after:.3f} s after the last command (0.2 s)'
    # restoring the start value is allowed (at once: within 0.5 s of the last command, which
    # the watchdog has ended and which must stay ended), above it is not
    t_restore = time.monotonic()
    assert probe.set_param('/sma_driver', 'command_timeout', 0.5).successful
    probe.hold(None, 0.5)
    assert probe.max_effort(t_restore)[0] < 0.1, 'the ended command came back on w1'
    assert not probe.set_param('/sma_driver', 'command_timeout', 0.6).successful
    # a lower sensing current flows on the idle wires
    assert probe.set_param('/sma_driver', 'sensing_current', 0.01).successful
    probe.hold(None, 0.4)
    np.testing.assert_allclose(probe.effort(0.1), [0.01] * 3, atol=0.002)
    # max_wire_temperature 330 K: 0.6 A trips w1 within seconds (473.15 K would not)
    assert probe.set_param('/sma_driver', 'max_wire_temperature', 330.0).successful
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        probe.hold([LIMIT, 0.0, 0.0], 0.2)
        st = probe.wire_status('w1')
        if st is not None and probe.level(st) == 2:
            break
    st = probe.wire_status('w1')
    assert st is not None and probe.level(st) == 2, st
    assert 'overheat' in st.message and '330.0 K' in st.message, st.message
    # every sample the driver takes after reporting the trip reads 0 A, the command held on
    after = probe.efforts_after(len(probe.states), [LIMIT, 0.0, 0.0])
    assert np.all(np.abs(after[:, 0]) <= ATOL), after[:, 0]
    # raising it back above the lowered value, up to the start value, is allowed
    assert probe.set_param('/sma_driver', 'max_wire_temperature', 473.15).successful
    assert not probe.set_param('/sma_driver', 'max_wire_temperature', 473.16).successful


@pytest.mark.timeout(90)
def test_tendril_on_time_rule_cannot_be_turned_off_or_raised_at_runtime(ros_graph, probe):
    """atbr_tendril starts with max_on_time 15 s and no sensing current."""
    ros_graph.start('sma_driver', 'driver', params={'robot': 'atbr_tendril',
                                                    'publish_rate': 100.0})
    probe.wait_states()
    _refused(probe, '/sma_driver', [
        ('max_on_time', 0.0, ('max_on_time 0', 'on-time rule off', '15.0 s')),
        ('max_on_time', 15.1, ('max_on_time 15.1 s', 'start value 15.0 s')),
        ('max_on_time', 1e9, ('max_on_time', 'start value 15.0 s')),
        ('max_on_time', math.inf, ('max_on_time', 'finite')),
        ('sensing_current', 0.01, ('sensing_current', 'start value 0.0 A')),
        ('command_timeout', 0.6, ('command_timeout', 'start value 0.5 s')),
    ])
    assert probe.set_param('/sma_driver', 'max_on_time', 0.5).successful
    zone = [0.0] * 15
    zone[3] = 1.0
    zone_id = probe.names[3]
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        probe.hold(zone, 0.2)
        st = probe.wire_status(zone_id)
        if st is not None and probe.level(st) == 2:
            break
    st = probe.wire_status(zone_id)
    assert st is not None and probe.level(st) == 2, st
    assert 'max_on_time 0.5 s' in st.message, st.message
    # every sample the driver takes after reporting the trip reads 0 A, the command held on
    # (judged by message: the 0.1 s window of the last messages received, judged before,
    # read 0.45 A once on the CI machine; a window can hold only samples from before the
    # trip when the driver was not scheduled meanwhile, messages after the report cannot)
    after = probe.efforts_after(len(probe.states), zone)
    assert np.all(np.abs(after[:, 3]) <= ATOL), after[:, 3]


@pytest.mark.timeout(150)
def test_controller_safety_parameters_tighten_at_runtime_but_never_weaken(ros_graph, probe):
    """Controller (goergen_3wire, stale_timeout 1.0 s at start): current limit, stale-input
    timeout and the self-sensing maps the eps_T limiter needs."""
    drv = ros_graph.start('sma_driver', 'driver', params={'publish_rate': 200.0})
    ros_graph.start('sma_control', 'controller', params={'stale_timeout': 1.0})
    probe.wait_states(10, timeout=30.0)
    probe.wait_for(lambda: len(probe.commands) > 10, timeout=30.0, message='controller up')
    _refused(probe, '/sma_controller', [
        ('stale_timeout', 1.01, ('stale_timeout 1.01 s', 'start value 1.0 s')),
        ('stale_timeout', 2.0, ('stale_timeout', 'start value 1.0 s')),
        ('stale_timeout', 60.0, ('stale_timeout',)),
        ('max_current', 0.61, ('max_current',)),
        ('calibration', 'none', ('calibration', "['w1', 'w2', 'w3']", 'eps_T')),
    ])
    # replacing the calibration by one with the same wires is allowed
    assert probe.set_param('/sma_controller', 'calibration', 'goergen_3wire.yaml').successful
    # a w1 resistance setpoint that needs more than 0.25 A; then max_current 0.2 A holds (it
    # may not go below goergen_3wire's pre-heat floor, 0.15 A)
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and probe.commands[-1][1][0] <= 0.25:
        probe.send_wires(['w1'], [6.9])
        ros_graph.spin_for(0.2)
    assert probe.commands[-1][1][0] > 0.25, 'the setpoint does not drive w1 above 0.25 A'
    result = probe.set_param('/sma_controller', 'max_current', 0.2)
    assert result.successful, result.reason
    t_set = time.monotonic()
    probe.hold(None, 1.0)
    sent = np.array([c for t, c in probe.commands if t > t_set + 0.1])
    assert sent.size and sent.max() <= 0.2 + 1e-9, sent.max()
    # stale_timeout 1.0 -> 0.2 s: the controller's zero command comes sooner after its input
    # stops (the driver is stopped)
    result = probe.set_param('/sma_controller', 'stale_timeout', 0.2)
    assert result.successful, result.reason
    probe.hold(None, 0.3)
    assert drv.stop() == 0
    t_input = probe.states[-1][0]
    probe.wait_for(lambda: any(t > t_input and not c.any() for t, c in probe.commands),
                   timeout=10.0, message='zero command after stale input')
    t_zero = next(t for t, c in probe.commands if t > t_input and not c.any())
    print(f'stale input: zero command {t_zero - t_input:.3f} s after the last wire_states')
    assert 0.2 - 0.05 <= t_zero - t_input < 0.8, f'zero command {t_zero - t_input:.3f} s'


# DDS confinement ---------------------------------------------------------------------------
@pytest.mark.timeout(30)
def test_harness_child_environment_is_loopback_only(ros_graph):
    from sma_common.testing.graph import ros_environment

    env = ros_environment(150)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 'ROS_STATIC_PEERS' not in env and env['ROS_DOMAIN_ID'] == '150'
    proc = ros_graph.start('sma_kinematics', 'kinematics')
    proc.wait_for_output('listening on', timeout=30.0)
    raw = Path(f'/proc/{proc.pid}/environ').read_bytes().split(b'\0')
    child = dict(item.decode().split('=', 1) for item in raw if b'=' in item)
    assert child['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert child['ROS_DOMAIN_ID'] == str(ros_graph.domain_id)


@pytest.mark.timeout(60)
def test_harness_in_test_nodes_are_loopback_only_without_make(tmp_path):
    """``python -m pytest`` straight from a shell that never exported the discovery range:
    the harness's own in-test Context must still be confined to loopback."""
    script = (
        'import os, pathlib\n'
        'from sma_common.testing.graph import RosGraph\n'
        f'g = RosGraph(pathlib.Path({str(tmp_path)!r}))\n'
        'g.node("confinement_check")\n'
        'print(os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "unset"))\n'
        'g.shutdown()\n')
    env = {k: v for k, v in os.environ.items()
           if k not in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOCALHOST_ONLY')}
    out = subprocess.run([sys.executable, '-c', script], env=env, capture_output=True,
                         text=True, timeout=45)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == 'LOCALHOST', (
        'sma_common.testing.graph.RosGraph.node() creates its rclpy Context with the discovery '
        'range of the pytest process; unset, Fast DDS discovers over the whole subnet')


@pytest.mark.timeout(30)
def test_sim_runner_environment_is_loopback_by_default():
    """``ros2 run sma_bringup sim`` (and the demo, which runs through it): LOCALHOST unless
    the user chose otherwise or passed --network."""
    from sma_bringup.runner import ros_environment
    base = {k: v for k, v in os.environ.items()
            if k not in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOCALHOST_ONLY')}
    env = ros_environment(77, base={**base, 'ROS_LOCALHOST_ONLY': '0'})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 'ROS_LOCALHOST_ONLY' not in env and env['ROS_DOMAIN_ID'] == '77'
    assert 'ROS_AUTOMATIC_DISCOVERY_RANGE' not in ros_environment(77, network=True, base=base)


@pytest.mark.timeout(30)
def test_makefile_and_ci_export_loopback_discovery():
    makefile = (ROOT / 'Makefile').read_text()
    assert 'export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST' in makefile
    assert 'export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST' in (ROOT / '.ci/run').read_text()
    for bench in sorted((ROOT / 'benchmarks').glob('*.py')):
        text = bench.read_text()
        if 'rclpy' in text or 'ROS_DOMAIN_ID' in text:
            assert 'LOCALHOST' in text, f'{bench.name} does not confine DDS to loopback'
