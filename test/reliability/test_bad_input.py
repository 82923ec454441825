"""Bad input to every node: each is rejected with a reason, and nothing changes.

* ``current_command`` holding NaN, inf, a negative current, the wrong length, or nothing: the
  driver rejects the command whole, counts it, names the value in ``last_reject_reason`` on
  ``/diagnostics``, and the command in force (measured on ``wire_states``) stays as it was.
  A current above the hard limit is not an error of the message: the driver clamps it to the
  limit (driver README, rule 1) -- asserted here as "no current above the limit".
* Parameter sets out of range or of the wrong type, through rcl_interfaces/SetParameters on the
  driver and on the kinematics node: refused with a reason; the parameter keeps its value.
* Robot description files with missing or inconsistent fields: the node exits with status 2 and
  one line on stderr that names the field.
* A malformed bag: the player exits with status 2 and a one-line reason.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

pytestmark = [pytest.mark.reliability, pytest.mark.graph]

SENSING = 0.02      # A, the driver's default sensing current
ATOL = 0.01         # A, measured vs applied current (ADC LSB 0.25 mA, noise 0.1 mA)
LIMIT = 0.6         # A, goergen_3wire max_current of every wire
ROBOTS = Path(__file__).resolve().parents[2] / 'src/sma_description/sma_description/robots'


# current_command -----------------------------------------------------------------------------
BAD_COMMANDS = [
    ('nan', [math.nan, 0.1, 0.1], 'non-finite'),
    ('inf', [math.inf, 0.1, 0.1], 'non-finite'),
    ('minus_inf', [0.1, -math.inf, 0.1], 'non-finite'),
    ('negative', [0.1, -0.05, 0.1], 'negative'),
    ('short', [0.1, 0.1], 'has 2 values, expected 3'),
    ('long', [0.1, 0.1, 0.1, 0.1], 'has 4 values, expected 3'),
    ('empty', [], 'empty'),
]


@pytest.mark.timeout(90)
def test_bad_current_commands_rejected_with_reason_and_no_state_change(ros_graph, probe):
    """Each bad command: counted, reason names it, the 0.25 A on w1 stays in force."""
    proc = ros_graph.start('sma_driver', 'driver', params={'publish_rate': 200.0,
                                                           'command_timeout': 2.0})
    probe.wait_states()
    good = [0.25, 0.0, 0.0]
    probe.hold(good, 0.5)
    np.testing.assert_allclose(probe.effort(0.1), [0.25, SENSING, SENSING], atol=ATOL)
    for k, (name, bad, reason) in enumerate(BAD_COMMANDS, start=1):
        probe.send(good)                  # feed the watchdog, then one bad message
        ros_graph.spin_for(0.05)
        t0 = probe.hold(bad, 0.3, rate=10.0)
        after = probe.since(t0 + 0.05)
        assert after, f'{name}: no wire_states after the bad command'
        np.testing.assert_allclose(np.mean([m[3] for m in after], axis=0),
                                   [0.25, SENSING, SENSING], atol=ATOL, err_msg=name)
        probe.wait_for(lambda: probe.driver_status() is not None
                       and int(probe.values(probe.driver_status())['rejected_commands']) >= k
                       and reason in probe.values(probe.driver_status())['last_reject_reason'],
                       timeout=10.0, message=f'{name}: rejection in diagnostics')
    assert proc.alive()
    assert 'current_command rejected' in proc.output()
    # above the hard limit: clamped, never applied above it
    t0 = probe.hold([5.0, 1e9, 0.7], 0.5)
    peak = probe.max_effort(t0)
    assert np.all(peak <= LIMIT + ATOL), peak
    np.testing.assert_allclose(probe.effort(0.1), [LIMIT] * 3, atol=ATOL)
    assert 'Traceback' not in proc.output()


# parameters -----------------------------------------------------------------------------------
def _param(name: str, value: Any) -> Any:
    from rclpy.parameter import Parameter
    return Parameter(name, value=value).to_parameter_msg()


DRIVER_BAD_PARAMS = [
    ('max_current', 0.7, 'raise'),             # above the description limit
    ('max_current', -0.1, 'max_current'),
    ('max_current', math.nan, 'max_current'),
    ('max_current', 'lots', ''),               # wrong type
    ('sensing_current', 1.0, 'sensing_current'),
    ('sensing_current', -0.01, 'sensing_current'),
    ('command_timeout', 0.0, 'command_timeout'),
    ('command_timeout', math.inf, 'command_timeout'),
    ('command_timeout', True, ''),
    ('max_wire_temperature', 200.0, 'ambient'),
    ('max_on_time', -1.0, 'max_on_time'),
    ('publish_rate', 5000.0, ''),              # outside the descriptor range 1..2000 Hz
    ('publish_rate', 0.0, ''),
    ('reconnect_delay', -1.0, 'reconnect_delay'),
    ('robot', 'fish_3segment', ''),            # read-only
    ('backend', 'serial', ''),                 # read-only
]


@pytest.mark.timeout(90)
def test_driver_refuses_bad_parameter_sets_and_keeps_values(ros_graph, probe):
    ros_graph.start('sma_driver', 'driver', params={'publish_rate': 100.0})
    probe.wait_states()
    names = sorted({n for n, _, _ in DRIVER_BAD_PARAMS})
    before = probe.get_params('/sma_driver', names)
    for name, value, reason in DRIVER_BAD_PARAMS:
        result = probe.set_param_msgs('/sma_driver', [_param(name, value)])[0]
        assert not result.successful, f'{name} := {value!r} was accepted'
        assert result.reason, f'{name} := {value!r}: refused without a reason'
        assert reason in result.reason, (name, value, result.reason)
    after = probe.get_params('/sma_driver', names)
    for name, b, a in zip(names, before, after):
        assert a == b, f'{name} changed from {b} to {a}'
    # and the hard limit still holds
    probe.hold([5.0, 0.0, 0.0], 0.4)
    assert probe.effort(0.1)[0] == pytest.approx(LIMIT, abs=ATOL)


KINEMATICS_BAD_PARAMS = [
    ('backbone_samples', 1),
    ('backbone_samples', 1000),
    ('backbone_samples', 'ten'),
    ('markers_period', -1.0),
    ('markers_period', 1e6),
    ('diagnostics_period', 0.0),
    ('backbone_period', math.nan),
    ('publish_markers', 'yes'),
    ('base_frame_id', ''),
    ('base_frame_id', 3),
    ('robot', 'fish_3segment'),
    ('executor', 'single'),
]


@pytest.mark.timeout(60)
def test_kinematics_refuses_bad_parameter_sets_and_keeps_values(ros_graph, probe):
    proc = ros_graph.start('sma_kinematics', 'kinematics')
    proc.wait_for_output('listening on', timeout=30.0)
    names = sorted({n for n, _ in KINEMATICS_BAD_PARAMS})
    before = probe.get_params('/sma_kinematics', names)
    for name, value in KINEMATICS_BAD_PARAMS:
        result = probe.set_param_msgs('/sma_kinematics', [_param(name, value)])[0]
        assert not result.successful, f'{name} := {value!r} was accepted'
        assert result.reason, f'{name} := {value!r}: refused without a reason'
    after = probe.get_params('/sma_kinematics', names)
    for name, b, a in zip(names, before, after):
        assert a == b, f'{name} changed from {b} to {a}'
    # still working: a straight robot in, a straight tip out
    deadline = time.monotonic() + 10.0      # the node reads best effort: re-send until seen
    while time.monotonic() < deadline and not probe.tips:
        probe.pub_strain.publish(probe.joint_state(['w1', 'w2', 'w3'], [0.021] * 3))
        ros_graph.spin_for(0.1)
    assert probe.tips, 'no tip_pose for a good wire_strain'
    assert probe.tips[-1].pose.position.z == pytest.approx(0.1, abs=1e-6)
    assert proc.alive()


# robot description files ---------------------------------------------------------------------
def _goergen() -> dict:
    return yaml.safe_load((ROBOTS / 'goergen_3wire.yaml').read_text())


def _mutate(kind: str) -> tuple[dict, str]:
    """A broken copy of goergen_3wire and the field name the error must quote."""
    raw = _goergen()
    if kind == 'no_wires':
        del raw['wires']
        return raw, 'wires'
    if kind == 'wire_no_max_current':
        del raw['wires'][1]['max_current']
        return raw, 'wires[1].max_current'
    if kind == 'negative_max_current':
        raw['wires'][0]['max_current'] = -0.6
        return raw, 'wires[0].max_current'
    if kind == 'unknown_section':
        raw['wires'][2]['section'] = 's9'
        return raw, 'wires[2].section'
    if kind == 'duplicate_wire':
        raw['wires'][1]['id'] = 'w1'
        return raw, 'wires'
    if kind == 'length_text':
        raw['sections'][0]['length'] = 'long'
        return raw, 'sections[0].length'
    if kind == 'too_many_channels_on':
        raw['max_channels_on'] = 7
        return raw, 'max_channels_on'
    if kind == 'one_wire_spatial':
        raw['wires'] = raw['wires'][:1]
        return raw, 'sections[0]'
    raise AssertionError(kind)


DESCRIPTION_FAULTS = ['no_wires', 'wire_no_max_current', 'negative_max_current',
                      'unknown_section', 'duplicate_wire', 'length_text',
                      'too_many_channels_on', 'one_wire_spatial']


@pytest.mark.timeout(120)
@pytest.mark.parametrize('package, executable', [('sma_driver', 'driver'),
                                                 ('sma_kinematics', 'kinematics')],
                         ids=['driver', 'kinematics'])
def test_bad_robot_description_exits_2_naming_the_field(ros_graph, tmp_path, package,
                                                        executable):
    procs = []
    for kind in DESCRIPTION_FAULTS:
        raw, field = _mutate(kind)
        path = tmp_path / f'{kind}.yaml'
        path.write_text(yaml.safe_dump(raw))
        procs.append((kind, field, ros_graph.start(package, executable,
                                                   params={'robot': str(path)})))
    for kind, field, proc in procs:
        proc.popen.wait(timeout=60.0)
        lines = proc.output().strip().splitlines()
        assert proc.popen.returncode == 2, (kind, lines)
        assert len(lines) == 1, (kind, lines)
        assert field in lines[0], (kind, field, lines[0])


@pytest.mark.timeout(60)
@pytest.mark.parametrize('block, field', [
    ({'driver': {'publish_rat': 100.0}}, 'driver.publish_rat'),
    ({'driver': {'command_timeout': -1.0}}, 'driver.command_timeout'),
    ({'material': {'density': 'heavy'}}, 'density'),
], ids=['driver_unknown_key', 'driver_negative', 'material_text'])
def test_driver_rejects_inconsistent_package_blocks(ros_graph, tmp_path, block, field):
    raw = _goergen()
    for key, sub in block.items():
        raw.setdefault(key, {}).update(sub)
    path = tmp_path / 'robot.yaml'
    path.write_text(yaml.safe_dump(raw))
    proc = ros_graph.start('sma_driver', 'driver', params={'robot': str(path)})
    proc.popen.wait(timeout=40.0)
    lines = proc.output().strip().splitlines()
    assert proc.popen.returncode == 2, lines
    assert field in lines[-1] and lines[-1].startswith('sma_driver: error:'), lines
    assert len(lines) == 1, f'README promises one line on stderr, got {lines!r}'


# bags -----------------------------------------------------------------------------------------
@pytest.mark.timeout(60)
@pytest.mark.parametrize('damage', ['missing_dir', 'no_metadata', 'garbage_metadata',
                                    'truncated_mcap', 'garbage_mcap'])
def test_malformed_bag_player_exits_2(ros_graph, tmp_path, damage):
    from ament_index_python.packages import get_package_prefix
    player = str(Path(get_package_prefix('sma_bringup')) / 'lib/sma_bringup/play')
    bag = tmp_path / 'bag'
    if damage != 'missing_dir':
        bag.mkdir()
        (bag / 'bag_0.mcap').write_bytes(b'\x89MCAP0\r\n' + bytes(range(256)) * 4)
    if damage in ('garbage_metadata', 'truncated_mcap', 'garbage_mcap'):
        (bag / 'metadata.yaml').write_text(
            'rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n'
            '  relative_file_paths: [bag_0.mcap]\n  files: []\n  topics_with_message_count: []\n'
            if damage != 'garbage_metadata' else ':: this : is [ not yaml\n')
    if damage == 'truncated_mcap':
        (bag / 'bag_0.mcap').write_bytes(b'\x89MCAP0\r\n\x01')
    result = ros_graph.run([player, str(bag)], timeout=45.0)
    lines = (result.stdout + result.stderr).strip().splitlines()
    assert result.returncode == 2, (damage, lines)
    assert len(lines) == 1 and lines[0].startswith('play: error:'), (damage, lines)
    assert 'Traceback' not in result.stderr


@pytest.mark.timeout(90)
def test_integers_are_taken_for_floating_point_parameters(ros_graph, probe):
    """Numbers as users type them: ``-p publish_rate:=100`` (an integer on the command line)
    starts the nodes with that double; an integer set at run time on a double parameter is
    taken as the double and then validated as any other value."""
    from rcl_interfaces.msg import ParameterType

    ros_graph.start('sma_driver', 'driver', params={'publish_rate': 100})
    ctl = ros_graph.start('sma_control', 'controller', params={'control_rate': 100, 'kp': 3})
    kin = ros_graph.start('sma_kinematics', 'kinematics', params={'markers_period': 1})
    probe.wait_states()
    kin.wait_for_output('listening on', timeout=30.0)
    for node, name, want in (('/sma_driver', 'publish_rate', 100.0),
                             ('/sma_controller', 'control_rate', 100.0),
                             ('/sma_controller', 'kp', 3.0),
                             ('/sma_kinematics', 'markers_period', 1.0)):
        value, = probe.get_params(node, [name])
        assert value.type == ParameterType.PARAMETER_DOUBLE, (node, name, value)
        assert value.double_value == want, (node, name, value)
    assert probe.set_param('/sma_controller', 'kp', 2).successful
    value, = probe.get_params('/sma_controller', ['kp'])
    assert (value.type, value.double_value) == (ParameterType.PARAMETER_DOUBLE, 2.0)
    # coerced, then validated: still no raise of a limit, no zero watchdog
    above = probe.set_param('/sma_driver', 'max_current', 1)
    assert not above.successful and 'raise' in above.reason, above.reason
    assert not probe.set_param('/sma_driver', 'command_timeout', 0).successful
    assert not probe.set_param('/sma_kinematics', 'backbone_samples', 2.5).successful
    assert ctl.alive() and kin.alive()
