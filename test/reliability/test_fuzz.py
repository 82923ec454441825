"""Fuzzing every subscriber: property-based in-process, a random burst per node process.

In-process (hypothesis, few examples, no deadline) over the pure validation logic behind each
subscription:

* driver ``current_command`` -> :class:`sma_driver.safety.SafetySupervisor`: for any sequence of
  messages (any length, NaN, inf, negative, huge) the output currents are finite and within
  [0, description limit]; a bad message leaves the command in force unchanged.
* kinematics ``wire_strain`` -> :class:`sma_kinematics.messages.WireStrainDecoder`: any names and
  positions either decode to finite strains in description order or are rejected with one of
  the documented reasons.
* controller ``setpoint/*`` and ``wire_states`` -> :class:`sma_control.loop.ControlLoop`: any
  accepted setpoint and any sample give finite currents within [0, limit].

Process level: a burst of random messages on every topic a node subscribes to; the process stays
alive and answers a good message afterwards.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

pytestmark = [pytest.mark.reliability, pytest.mark.graph]

# derandomize: the same examples in every run, so that CI is reproducible
FUZZ = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)
WIRE_IDS = ('w1', 'w2', 'w3')


# driver -------------------------------------------------------------------------------------
def _supervisor(robot: str = 'goergen_3wire'):
    from sma_driver.config import absolute_limits, driver_defaults, wire_thermal_models
    from sma_driver.safety import SafetySupervisor, ThermalGuard
    from sma_description import load_robot

    d = load_robot(robot)
    df = driver_defaults(d)
    guard = ThermalGuard(wire_thermal_models(d, df), df['ambient_temperature'],
                         df['max_wire_temperature'], df['max_on_time'], df['sensing_current'])
    sup = SafetySupervisor(absolute_limits(d), d.max_channels_on, guard,
                           df['command_timeout'], sensing_current=df['sensing_current'],
                           names=d.wire_ids)
    return d, sup


@pytest.mark.timeout(120)
@FUZZ
@given(messages=st.lists(st.lists(ANY_FLOAT, max_size=6), min_size=1, max_size=12),
       lowered=st.one_of(st.none(), st.floats(0.01, 0.6)))
@example(messages=[[]], lowered=0.015625)   # found by hypothesis: a limit below sensing
def test_driver_command_validation_keeps_output_within_limits(messages, lowered):
    from sma_hardware_interface.errors import CommandRejected

    d, sup = _supervisor()
    limits = np.array([w.max_current for w in d.wires])
    if lowered is not None:
        sup.set_max_current(lowered)
        limits = np.minimum(limits, lowered)
    in_force = None
    for k, data in enumerate(messages):
        copy = list(data)
        now = 0.01 * k
        before = sup.output(now, True)
        try:
            applied = sup.command(data, now)
        except CommandRejected as exc:
            assert str(exc)                                     # a reason
            after = sup.output(now, True)
            np.testing.assert_array_equal(after, before)        # no state change
        else:
            in_force = applied
            assert len(data) == 3 and all(math.isfinite(v) and v >= 0 for v in data)
        assert data == copy or all(map(math.isnan, [a for a, b in zip(data, copy) if a != b]))
        out = sup.output(now, True)
        assert out.shape == (3,) and np.all(np.isfinite(out))
        assert np.all(out >= 0.0) and np.all(out <= limits + 1e-12), (out, limits)
    if in_force is not None:
        assert np.all(in_force <= limits + 1e-12)


@pytest.mark.timeout(120)
@FUZZ
@given(messages=st.lists(st.lists(ANY_FLOAT, max_size=16), min_size=1, max_size=8))
def test_driver_relay_limit_holds_for_any_tendril_command(messages):
    from sma_hardware_interface.errors import CommandRejected

    _, sup = _supervisor('atbr_tendril')
    for k, data in enumerate(messages):
        try:
            sup.command(data, 0.01 * k)
        except CommandRejected:
            pass
        out = sup.output(0.01 * k, True)
        assert np.count_nonzero(out > 0.0) <= 1 and np.all(out <= 1.0)


# kinematics -------------------------------------------------------------------------------
NAMES = st.lists(st.one_of(st.sampled_from(WIRE_IDS + ('w4', '', 'W1', 's1/kappa')),
                           st.text(max_size=6)), max_size=5)


@pytest.mark.timeout(120)
@FUZZ
@given(names=NAMES, positions=st.lists(ANY_FLOAT, max_size=5))
def test_kinematics_strain_decoder_accepts_or_names_the_reason(names, positions):
    from sma_kinematics.messages import REJECT_REASONS, InputRejected, WireStrainDecoder

    decoder = WireStrainDecoder(WIRE_IDS)
    try:
        strains = decoder.decode(names, positions)
    except InputRejected as exc:
        assert exc.reason in REJECT_REASONS and str(exc)
        return
    assert sorted(names) == sorted(WIRE_IDS) and len(positions) == 3
    assert np.all(np.isfinite(strains))
    for k, w in enumerate(WIRE_IDS):
        assert strains[k] == positions[names.index(w)]


@pytest.mark.timeout(120)
@FUZZ
@given(strains=st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3))
def test_kinematics_inverse_of_any_finite_strains_is_finite_or_rejected(strains):
    from sma_kinematics.mappings import arcs_from_strains
    from sma_description import load_robot

    d = load_robot('goergen_3wire')
    try:
        arcs = arcs_from_strains(d, np.array(strains))
    except (ValueError, ArithmeticError) as exc:
        assert str(exc)
        return
    assert all(np.all(np.isfinite(tuple(a))) for a in arcs)


# controller -------------------------------------------------------------------------------
@pytest.fixture(scope='module')
def goergen_loop_parts():
    from sma_control.loop import LoopConfig, calibration_path
    from sma_control.self_sensing import SelfSensing
    from sma_description import load_robot

    d = load_robot('goergen_3wire')
    sensing = SelfSensing.from_yaml(calibration_path('goergen_3wire.yaml'), d)
    return d, LoopConfig.from_description(d, sensing=sensing)


@pytest.mark.timeout(120)
@FUZZ
@given(kappa=ANY_FLOAT, phi=ANY_FLOAT, wire_r=ANY_FLOAT,
       samples=st.lists(st.tuples(st.lists(ANY_FLOAT, min_size=3, max_size=3),
                                  st.lists(ANY_FLOAT, min_size=3, max_size=3),
                                  st.floats(-0.1, 0.1)), min_size=1, max_size=6))
def test_controller_any_setpoint_and_sample_gives_safe_currents(goergen_loop_parts, kappa, phi,
                                                                wire_r, samples):
    from sma_control.errors import ControlError
    from sma_control.loop import ControlLoop

    d, config = goergen_loop_parts
    loop = ControlLoop(d, config)
    limits = np.array([w.max_current for w in d.wires])
    for call in (lambda: loop.set_section_setpoints({'s1': (kappa, phi)}),
                 lambda: loop.set_wire_setpoint('w2', wire_r)):
        try:
            call()
        except (ControlError, ValueError) as exc:
            assert str(exc)
    now = 0.0
    for r, i, dt in samples:
        now += abs(dt)
        try:
            out = loop.update(np.array(r), np.array(i), dt, now)
        except (ControlError, ValueError) as exc:
            assert str(exc)
            continue
        c = np.asarray(out.currents)
        assert c.shape == (3,) and np.all(np.isfinite(c)), c
        assert np.all(c >= 0.0) and np.all(c <= limits + 1e-9), c


# process level ----------------------------------------------------------------------------
def _random_joint_state(probe, rng, pool):
    n = int(rng.integers(0, 6))
    names = [str(rng.choice(pool)) for _ in range(n)]
    m = int(rng.integers(0, 6)) if rng.random() < 0.3 else n
    specials = [math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -0.0]
    pos = [float(rng.choice(specials)) if rng.random() < 0.3 else float(rng.normal(0, 10))
           for _ in range(m)]
    msg = probe.joint_state(names, pos)
    if rng.random() < 0.3:
        msg.effort = [float(rng.normal()) for _ in range(int(rng.integers(0, 5)))]
    return msg


@pytest.mark.timeout(90)
def test_driver_process_survives_command_burst_and_answers(ros_graph, probe):
    from std_msgs.msg import Float64MultiArray

    proc = ros_graph.start('sma_driver', 'driver', params={'publish_rate': 100.0})
    probe.wait_states()
    rng = np.random.default_rng(7)
    t0 = time.monotonic()
    for _ in range(400):
        n = int(rng.integers(0, 8))
        data = [float(v) for v in rng.choice([math.nan, math.inf, -1.0, 1e300, 0.2, 5.0], n)]
        msg = Float64MultiArray(data=data)
        msg.layout.data_offset = int(rng.integers(0, 2**32))
        probe.pub_command.publish(msg)
        ros_graph.spin_for(0.002)
    assert proc.alive()
    assert probe.max_effort(t0).max() <= 0.6 + 0.01
    probe.hold([0.0, 0.2, 0.0], 0.4)
    assert probe.effort(0.1)[1] == pytest.approx(0.2, abs=0.01)
    assert 'Traceback' not in proc.output()


@pytest.mark.timeout(90)
def test_kinematics_process_survives_strain_burst_and_answers(ros_graph, probe):
    proc = ros_graph.start('sma_kinematics', 'kinematics')
    proc.wait_for_output('listening on', timeout=30.0)
    # 'listening on' comes before discovery has matched this probe (0.6-2.8 s later on an idle
    # machine): answer a bent strain first, so that the burst reaches the node at all
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and not probe.tips:
        probe.pub_strain.publish(probe.joint_state(['w1', 'w2', 'w3'], [0.019, 0.025, 0.025]))
        ros_graph.spin_for(0.1)
    assert probe.tips, 'no tip_pose for a good wire_strain before the burst'
    rng = np.random.default_rng(8)
    pool = ['w1', 'w2', 'w3', 'w4', '', 'x' * 300, 's1/kappa']
    for _ in range(400):
        probe.pub_strain.publish(_random_joint_state(probe, rng, pool))
        ros_graph.spin_for(0.002)
    ros_graph.spin_for(0.5)
    assert proc.alive()
    n = len(probe.tips)
    deadline = time.monotonic() + 10.0      # the node reads best effort: re-send until seen
    while time.monotonic() < deadline and len(probe.tips) <= n:
        probe.pub_strain.publish(probe.joint_state(['w3', 'w1', 'w2'], [0.021] * 3))
        ros_graph.spin_for(0.1)
    assert len(probe.tips) > n, 'no tip_pose for a good wire_strain after the burst'
    assert probe.tips[-1].pose.position.z == pytest.approx(0.1, abs=1e-6)
    assert 'dropped a wire_strain message' in proc.output()     # the burst was received
    assert 'Traceback' not in proc.output()


@pytest.mark.timeout(120)
def test_controller_process_survives_setpoint_and_state_burst_and_answers(ros_graph, probe):
    from sensor_msgs.msg import JointState
    from rclpy.qos import qos_profile_sensor_data

    proc = ros_graph.start('sma_control', 'controller', params={'stale_timeout': 0.3})
    fake_states = probe.node.create_publisher(JointState, 'wire_states',
                                              qos_profile_sensor_data)
    proc.wait_for_output('control_rate', timeout=30.0)
    rng = np.random.default_rng(9)
    pool_s = ['s1/kappa', 's1/phi', 's2/kappa', 's1', 'kappa', '']
    pool_w = ['w1', 'w2', 'w3', 'w9', '']
    t0 = time.monotonic()
    # first one of each failure kind, in a fixed order: a rejected setpoint (logged as a
    # warning), then a malformed sample (logged as an error)
    probe.send_wires(['w9'], [7.0])
    ros_graph.spin_for(0.3)
    fake_states.publish(probe.joint_state(['w1', 'w2'], [7.0]))
    ros_graph.spin_for(0.3)
    for _ in range(300):
        probe.pub_sections.publish(_random_joint_state(probe, rng, pool_s))
        probe.pub_wires.publish(_random_joint_state(probe, rng, pool_w))
        fake_states.publish(_random_joint_state(probe, rng, pool_w))
        ros_graph.spin_for(0.003)
    ros_graph.spin_for(0.5)
    assert proc.alive(), proc.output()[-2000:]
    sent = [c for t, c in probe.commands if t >= t0]
    for c in sent:
        assert c.shape == (3,) and np.all(np.isfinite(c)) and np.all((c >= 0) & (c <= 0.6)), c
    # answers a good setpoint on good samples afterwards: a driver joins, w1 gets heated
    ros_graph.start('sma_driver', 'driver', params={'publish_rate': 100.0})
    probe.wait_states(10, timeout=30.0)
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and not (probe.commands and
                                               probe.commands[-1][1][0] > 0.04):
        probe.send_wires(['w1'], [6.95])
        ros_graph.spin_for(0.2)
    assert probe.commands[-1][1][0] > 0.04, probe.commands[-1]
    assert 'Traceback' not in proc.output()
