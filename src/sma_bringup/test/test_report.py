"""The run report against a synthetic bag whose errors are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sma_bag.qos import QosProfile
from sma_bag.testing import TYPESTORE, T
from sma_bag.writer import BagWriter
from sma_bringup.report import (ReportError, bending_error, format_table, hold_interpolate,
                                load_run, main, summarise, write_plots)

T0 = 1_700_000_000 * 10**9
LENGTH = 0.1
KAPPA_SP = math.radians(15.0) / LENGTH      # 15° central angle
ERR_TRUE = math.radians(1.0) / LENGTH       # true runs 1° behind the setpoint
ERR_SENSED = math.radians(0.5) / LENGTH     # sensed 0.5° above the truth
WIRES = ['w1', 'w2', 'w3']


def _header(ns: int):
    return T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
        sec=ns // 10**9, nanosec=ns % 10**9), frame_id='base_link')


def _joint(ns: int, names, position, effort=()):
    msg = T['sensor_msgs/msg/JointState'](
        header=_header(ns), name=list(names), position=np.asarray(position, float),
        velocity=np.array([], dtype=np.float64), effort=np.asarray(effort, float))
    return bytes(TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))


def _pose(ns: int, xyz):
    msg = T['geometry_msgs/msg/PoseStamped'](header=_header(ns), pose=T[
        'geometry_msgs/msg/Pose'](position=T['geometry_msgs/msg/Point'](
            x=xyz[0], y=xyz[1], z=xyz[2]), orientation=T['geometry_msgs/msg/Quaternion'](
            x=0.0, y=0.0, z=0.0, w=1.0)))
    return bytes(TYPESTORE.serialize_cdr(msg, 'geometry_msgs/msg/PoseStamped'))


def _command(values):
    msg = T['std_msgs/msg/Float64MultiArray'](layout=T['std_msgs/msg/MultiArrayLayout'](
        dim=[], data_offset=0), data=np.asarray(values, float))
    return bytes(TYPESTORE.serialize_cdr(msg, 'std_msgs/msg/Float64MultiArray'))


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('report') / 'bag'
    qos = [QosProfile(history='unknown', depth=0)]
    js = 'sensor_msgs/msg/JointState'
    with BagWriter(path, custom_data={'robot': 'goergen_3wire', 'scenario': 'circle'}) as w:
        for topic, typ in (('/wire_states', js), ('/wire_strain', js), ('/sections', js),
                           ('/sim/sections', js), ('/setpoint/sections', js),
                           ('/tip_pose', 'geometry_msgs/msg/PoseStamped'),
                           ('/sim/tip_pose', 'geometry_msgs/msg/PoseStamped'),
                           ('/current_command', 'std_msgs/msg/Float64MultiArray')):
            w.add_topic(topic, typ, qos)
        for k in range(100):                     # 10 s at 10 Hz
            ns = T0 + k * 100_000_000
            phi = 0.1 * k
            w.write('/wire_states', _joint(ns, WIRES, [12.0, 12.1, 12.2], [0.1, 0.2, 0.3]),
                    ns)
            w.write('/setpoint/sections', _joint(ns, ['s1/kappa', 's1/phi'], [KAPPA_SP, phi]),
                    ns + 1)
            true = KAPPA_SP - ERR_TRUE
            w.write('/sim/sections', _joint(ns + 2, ['s1/kappa', 's1/phi', 's1/length'],
                                            [true, phi, LENGTH]), ns + 2)
            w.write('/sections', _joint(ns + 3, ['s1/kappa', 's1/phi', 's1/length'],
                                        [true + ERR_SENSED, phi, LENGTH]), ns + 3)
            w.write('/wire_strain', _joint(ns + 3, WIRES, [0.021, 0.015, -0.03 * k / 99]),
                    ns + 3)
            w.write('/tip_pose', _pose(ns + 3, (0.01 * math.cos(phi), 0.01 * math.sin(phi),
                                                0.099)), ns + 3)
            w.write('/sim/tip_pose', _pose(ns + 2, (0.01 * math.cos(phi),
                                                    0.01 * math.sin(phi), 0.099)), ns + 2)
            w.write('/current_command', _command([0.2, 0.0, 0.0]), ns + 4)
    return path


def test_hold_interpolate_is_zero_order_with_nan_before_the_first_sample():
    out = hold_interpolate(np.array([1.0, 2.0]), np.array([[10.0], [20.0]]),
                           np.array([0.5, 1.0, 1.5, 2.5]))
    np.testing.assert_array_equal(out[:, 0], [np.nan, 10.0, 10.0, 20.0])


def test_bending_error_is_wrap_free():
    k = np.array([1.0])
    assert bending_error(k, np.array([math.pi - 1e-9]), k, np.array([-math.pi + 1e-9]),
                         1.0)[0] == pytest.approx(0.0, abs=1e-8)
    # 90° apart at equal curvature: |e^{i0} - e^{iπ/2}| = √2
    assert bending_error(k, np.array([0.0]), k, np.array([math.pi / 2]), 2.0)[0] == \
        pytest.approx(2.0 * math.sqrt(2.0))


def test_summary_numbers(bag):
    run = load_run(bag)
    assert run.robot == 'goergen_3wire' and run.scenario == 'circle'
    assert run.wire_ids == tuple(WIRES) and run.section_ids == ('s1',)
    s = summarise(run)
    # setpoint and truth differ by 1° in κ·ℓ at the same φ; the true sample 2 ns after its
    # setpoint sees that setpoint (zero-order hold)
    assert s.tracking_rms_deg == pytest.approx(1.0, rel=1e-9)
    assert s.sensing_rms_deg == pytest.approx(0.5, rel=1e-9)
    assert s.max_wire_strain == pytest.approx(0.03)
    assert s.messages == 800
    assert s.duration_s == pytest.approx(9.9, abs=1e-6)
    table = format_table(run, s)
    assert 'tracking RMS, setpoint vs true [deg]    1.00' in table
    assert 'messages recorded' in table and '800' in table


def test_plots_are_written(bag, tmp_path):
    paths = write_plots(load_run(bag), tmp_path / 'out')
    assert [p.name for p in paths] == ['bending.png', 'currents.png', 'resistance.png',
                                       'tip_path.png']
    for p in paths:
        assert p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and p.stat().st_size > 10_000


def test_cli(bag, tmp_path, capsys):
    assert main([str(bag), '--output', str(tmp_path / 'r')]) == 0
    assert 'self-sensing RMS' in capsys.readouterr().out
    with pytest.raises(SystemExit) as info:
        main([str(tmp_path / 'missing')])
    assert info.value.code == 2


def test_a_bag_without_wire_states_is_refused(tmp_path):
    path = tmp_path / 'empty'
    with BagWriter(path) as w:
        w.add_topic('/chat', 'std_msgs/msg/String', [QosProfile(history='unknown', depth=0)])
    with pytest.raises(ReportError, match='no wire_states'):
        load_run(path)
