"""The Foxglove bridge: its pure parts, its command line, and graph tests with a real client.

The graph tests run the driver (sim backend), controller and kinematics node and the bridge as
processes, and the Foxglove WebSocket client from npm (``test/foxglove_client``: the protocol
library of the Foxglove app, with ``ws``) as another process; an rclpy subscriber in the test
receives the same topics, and the client's bytes must be those very messages.
"""

from __future__ import annotations

import array
import math
import re
import socket
import subprocess
from pathlib import Path

import pytest

from sma_bag.msgdef import full_text, service_texts
from sma_bringup.foxglove import (BridgeConfig, BridgeConfigError, capabilities, channel_spec,
                                  check_client_channel, select_topics, services,
                                  split_parameter_key, validate_config)
from sma_bringup.foxglove.config import PARAMETER_TEXT, usage
from sma_bringup.foxglove.gating import parameter_key
from sma_bringup.foxglove.testing import ClientRun, client_missing
from sma_bringup.runner import executable_path
from sma_bringup.sim import params_file_for

CLIENT = Path(__file__).resolve().parents[3] / 'test' / 'foxglove_client'
SETPOINT = 'sensor_msgs/msg/JointState'


# --- pure parts ---------------------------------------------------------------------------

def test_defaults_bind_loopback_and_switch_everything_off():
    cfg = validate_config(BridgeConfig())
    assert (cfg.host, cfg.port) == ('127.0.0.1', 8765)
    assert capabilities(cfg) == [] and services(cfg) == []
    assert set(cfg.topics) >= {'wire_states', 'markers', 'backbone', 'tip_pose', 'sections',
                               '/diagnostics'}


@pytest.mark.parametrize('changes, message', [
    ({'host': 'localhost:80'}, "'localhost:80'"),
    ({'port': 70000}, '70000'),
    ({'topics': ()}, 'at least one'),
    ({'topics': ('wire states',)}, "'wire states'"),
    ({'allow_enable_reset': True}, 'allow_estop'),
    ({'allow_parameter_write': True}, 'allow_parameter_read'),
    ({'message_backlog': 1}, 'message_backlog'),
], ids=['host', 'port', 'no-topics', 'bad-topic', 'enable-without-estop',
        'write-without-read', 'backlog'])
def test_bad_parameters_are_refused_naming_the_value(changes, message):
    with pytest.raises(BridgeConfigError, match=re.escape(message)):
        validate_config(BridgeConfig(**changes))


def test_each_switch_opens_only_its_own_capability():
    assert capabilities(BridgeConfig(allow_publish=True)) == ['clientPublish']
    assert capabilities(BridgeConfig(allow_parameter_read=True)) == ['parameters']
    only_estop = BridgeConfig(allow_estop=True)
    assert capabilities(only_estop) == ['services']
    assert [s.name for s in services(only_estop)] == ['estop']
    both = BridgeConfig(allow_estop=True, allow_enable_reset=True)
    assert [s.name for s in services(both)] == ['estop', 'enable', 'reset']


def test_binding_beyond_loopback_is_warned_about_with_what_it_opens():
    from sma_bringup.foxglove.gating import exposure_warning

    assert exposure_warning(BridgeConfig()) == ''
    assert exposure_warning(BridgeConfig(host='::1')) == ''
    text = exposure_warning(BridgeConfig(host='0.0.0.0', allow_estop=True))
    assert "'0.0.0.0'" in text and 'no authentication' in text and 'services' in text


def test_client_channels_only_on_the_setpoint_topics_as_cdr_joint_states():
    ok = frozenset({'/r1/setpoint/sections', '/r1/setpoint/wires'})
    assert check_client_channel('/r1/setpoint/sections', 'cdr', SETPOINT, ok) == ''
    assert check_client_channel('/r1/setpoint/wires', 'cdr', SETPOINT, ok) == ''
    assert "'/r1/current_command'" in check_client_channel('/r1/current_command', 'cdr',
                                                           'std_msgs/msg/Float64MultiArray',
                                                           ok)
    assert "'json'" in check_client_channel('/r1/setpoint/wires', 'json', SETPOINT, ok)
    assert 'std_msgs/msg/String' in check_client_channel('/r1/setpoint/wires', 'cdr',
                                                         'std_msgs/msg/String', ok)


def test_topic_selection_keeps_wanted_single_typed_topics_in_name_order():
    graph = [('/r1/wire_states', ['sensor_msgs/msg/JointState']),
             ('/r1/markers', ['visualization_msgs/msg/MarkerArray']),
             ('/other', ['std_msgs/msg/String']),
             ('/r1/sections', ['sensor_msgs/msg/JointState', 'std_msgs/msg/String'])]
    found, warnings = select_topics(graph, {'/r1/wire_states', '/r1/markers', '/r1/sections'})
    assert found == [('/r1/markers', 'visualization_msgs/msg/MarkerArray'),
                     ('/r1/wire_states', 'sensor_msgs/msg/JointState')]
    assert len(warnings) == 1 and "'/r1/sections'" in warnings[0]


def test_channel_schema_is_the_bag_writers_definition_text():
    spec = channel_spec('/markers', 'visualization_msgs/msg/MarkerArray')
    assert spec.schema.decode() == full_text('visualization_msgs/msg/MarkerArray')
    assert (spec.message_encoding, spec.schema_encoding) == ('cdr', 'ros2msg')
    assert 'MSG: geometry_msgs/Pose' in spec.schema.decode()


def test_service_texts_split_request_and_response():
    request, response = service_texts('std_srvs/srv/SetBool')
    assert request.split()[:2] == ['bool', 'data']
    assert 'bool success' in response and 'string message' in response
    assert service_texts('std_srvs/srv/Trigger')[0] == ''


def test_parameter_keys_name_the_node_fully():
    nodes = {'/r1/sma_driver', '/r1/sma_controller'}
    key = parameter_key('/r1/sma_driver', 'max_current')
    assert key == '/r1/sma_driver.max_current'
    assert split_parameter_key(key, nodes) == ('/r1/sma_driver', 'max_current')
    assert split_parameter_key('/r1/sma_controller.pid.kp', nodes) == ('/r1/sma_controller',
                                                                       'pid.kp')
    with pytest.raises(KeyError, match="'/r2/sma_driver.x'"):
        split_parameter_key('/r2/sma_driver.x', nodes)


def _layout_topics_and_panels(node, found, panels):
    if isinstance(node, str):
        panels.append(node)
    elif isinstance(node, dict):
        for key in ('first', 'second'):
            _layout_topics_and_panels(node[key], found, panels)


def test_shipped_layout_shows_only_topics_the_bridge_forwards_with_fields_they_have():
    import json

    from sma_bag.ros import message_class
    from sma_bringup.sim import layout_file

    path = layout_file()
    assert path.name == 'foxglove_layout.json' and path.is_file()
    layout = json.loads(path.read_text())
    panels: list[str] = []
    _layout_topics_and_panels(layout['layout'], set(), panels)
    assert sorted(panels) == sorted(layout['configById'])
    assert {p.split('!')[0] for p in panels} >= {'3D', 'Plot', 'RawMessages'}
    forwarded = {t if t.startswith('/') else '/' + t for t in BridgeConfig().topics}
    types = {**{'/' + t: ty for t, ty in TOPICS.items()},
             '/sim/sections': SETPOINT, '/setpoint/sections': SETPOINT,
             '/sim/tip_pose': 'geometry_msgs/msg/PoseStamped',
             '/current_command': 'std_msgs/msg/Float64MultiArray',
             '/sma_controller/state': SETPOINT, '/diagnostics':
             'diagnostic_msgs/msg/DiagnosticArray'}
    seen = set()
    for panel_id, config in layout['configById'].items():
        paths = [p['value'] for p in config.get('paths', [])]
        paths += [config[k] for k in ('topicPath', 'topicToRender') if k in config]
        paths += list(config.get('topics', {}))
        for value in paths:
            topic, _, field = value.partition('.')
            assert topic in forwarded, (panel_id, value)
            seen.add(topic)
            if field:
                name = re.match(r'(\w+)', field).group(1)
                msg = message_class(types[topic])()
                assert name in msg.get_fields_and_field_types(), (panel_id, value)
    assert {'/markers', '/tip_pose', '/sections', '/wire_states',
            '/sma_controller/state'} <= seen
    # the indices are the publishers' layouts: sections (kappa, phi, length) per section, the
    # controller's state (STATE_FIELDS per wire)
    from sma_control.controller_node import STATE_FIELDS
    for config in layout['configById'].values():
        for series in config.get('paths', []):
            match = re.fullmatch(r'(/[\w/]+)\.(\w+)\[(\d+)\]', series['value'])
            assert match, series['value']
            topic, index = match.group(1), int(match.group(3))
            if topic in ('/sections', '/sim/sections', '/setpoint/sections'):
                assert index % 3 == 0 and 'kappa' in series['label'], series
            if topic == '/sma_controller/state':
                field = STATE_FIELDS[index % len(STATE_FIELDS)]
                assert {'setpoint': 'setpoint', 'measurement': 'measured',
                        'mode': 'mode'}[field] in series['label'], (series, field)
                assert f'wire {index // len(STATE_FIELDS) + 1} ' in series['label'], series
    assert layout['configById']['3D!sma_robot']['followTf'] == 'base_link'


def test_help_lists_every_parameter():
    text = usage()
    for name in PARAMETER_TEXT:
        assert f'  {name} (default' in text
    exe = str(executable_path('sma_bringup', 'foxglove'))
    ok = subprocess.run([exe, '--help'], capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and 'allow_publish' in ok.stdout


@pytest.mark.graph
@pytest.mark.timeout(120)
def test_bad_parameters_and_a_taken_port_exit_2_with_one_line(ros_graph):
    exe = str(executable_path('sma_bringup', 'foxglove'))
    bad = ros_graph.run([exe, '--ros-args', '-p', 'allow_enable_reset:=true'])
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines()[-1].startswith('sma_foxglove: error: ')
    assert 'allow_estop' in bad.stderr
    wrong = ros_graph.run([exe, '--ros-args', '-p', 'port:=abc'])
    assert wrong.returncode == 2 and "'port'" in wrong.stderr
    with socket.socket() as taken:              # a port another server holds
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        busy = ros_graph.run([exe, '--ros-args', '-p', f'port:={taken.getsockname()[1]}'])
    assert busy.returncode == 2 and 'Address already in use' in busy.stderr, busy.stderr


@pytest.mark.parametrize('argv, message', [
    (['--foxglove-wait', '5'], 'need --foxglove'),
    (['--foxglove', '--foxglove-port', '0'], '--foxglove-port must be within 1..65535'),
    (['--foxglove', '--foxglove-wait', '-1'], '--foxglove-wait must be >= 0 s'),
], ids=['wait-without-foxglove', 'port', 'wait'])
def test_sim_foxglove_options_are_checked(argv, message, capsys):
    from sma_bringup.sim import parse_args

    with pytest.raises(SystemExit) as info:
        parse_args(argv)
    assert info.value.code == 2
    assert message in capsys.readouterr().err.strip().splitlines()[-1]
    opts = parse_args(['--foxglove', '--foxglove-port', '8766', '--foxglove-wait', '30'])
    assert (opts.foxglove, opts.foxglove_port, opts.foxglove_wait) == (True, 8766, 30.0)


# --- graph tests --------------------------------------------------------------------------

def _client_or_skip() -> None:
    import shutil

    if shutil.which('node') is None:
        pytest.skip('node is not installed: the Foxglove client tests need node and npm')
    reason = client_missing(CLIENT)
    assert not reason, reason          # node is there: a missing install is a failure


def _start_graph(ros_graph, namespace: str | None = None, **bridges):
    """Driver, controller, kinematics; then one bridge per keyword (name -> parameters).
    Returns {bridge name: port}."""
    params = str(params_file_for('goergen_3wire'))
    for pkg, exe in (('sma_driver', 'driver'), ('sma_control', 'controller'),
                     ('sma_kinematics', 'kinematics')):
        ros_graph.start(pkg, exe, '--ros-args', '--params-file', params, namespace=namespace)
    ports = {}
    for name, extra in bridges.items():
        proc = ros_graph.start('sma_bringup', 'foxglove', params={'port': 0, **extra},
                               namespace=namespace, name=name)
        match = proc.wait_for_output(r'serving on ws://127\.0\.0\.1:(\d+)', timeout=60)
        ports[name] = int(match.group(1))
    return ports


def _raw_collector(ros_graph, topics):
    """An rclpy subscriber (raw) per topic; returns {topic: [bytes, ...]}."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sma_bag.ros import message_class

    node = ros_graph.node('foxglove_probe')
    got: dict[str, list[bytes]] = {}
    for topic, type_name in topics.items():
        box = got.setdefault(topic, [])
        node.create_subscription(message_class(type_name), topic, box.append,
                                 QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
                                 raw=True)
    return node, got


def _same_values(decoded, msg, path=''):
    """The client's decoded message equals the rclpy message, field by field."""
    import numpy as np

    if hasattr(msg, 'get_fields_and_field_types'):
        for field in msg.get_fields_and_field_types():
            _same_values(decoded[field], getattr(msg, field), f'{path}.{field}')
        return
    if isinstance(msg, (list, tuple, array.array, np.ndarray)):
        assert len(decoded) == len(msg), path
        for i, (d, m) in enumerate(zip(decoded, list(msg))):
            _same_values(d, m.item() if isinstance(m, np.generic) else m, f'{path}[{i}]')
        return
    if isinstance(msg, float) and math.isnan(msg):
        assert decoded == 'NaN', path
    elif isinstance(msg, bytes):                # uint8[] / a byte field (rclpy: 1 byte)
        assert ([decoded] if isinstance(decoded, int) else list(decoded)) == list(msg), path
    else:
        assert decoded == msg, (path, decoded, msg)


TOPICS = {'wire_states': 'sensor_msgs/msg/JointState', 'sections': 'sensor_msgs/msg/JointState',
          'tip_pose': 'geometry_msgs/msg/PoseStamped', 'backbone': 'nav_msgs/msg/Path',
          'markers': 'visualization_msgs/msg/MarkerArray'}


@pytest.mark.graph
@pytest.mark.timeout(300)
def test_client_receives_the_graphs_cdr_bytes_and_its_setpoint_moves_the_robot(ros_graph):
    """Namespace /robot1; the client subscribes to the display topics, decodes them from the
    advertised schema text, and publishes a bending setpoint that the controller follows
    (truth on sim/sections)."""
    from rclpy.qos import qos_profile_sensor_data
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from sma_bag.ros import message_class

    _client_or_skip()
    ns = '/robot1'
    ports = _start_graph(ros_graph, namespace=ns, sma_foxglove={'allow_publish': True})
    full = {f'{ns}/{t}': ty for t, ty in TOPICS.items()}
    node, got = _raw_collector(ros_graph, full)
    truth: list = []
    node.create_subscription(JointState, f'{ns}/sim/sections', truth.append,
                             qos_profile_sensor_data)
    ros_graph.spin_until(lambda: all(len(b) > 2 for b in got.values()), timeout=90,
                         message='every display topic from the graph')
    kappa = 2.0                                     # 1/m: 11.5 deg central angle on 100 mm
    plan = {'url': f'ws://127.0.0.1:{ports["sma_foxglove"]}', 'subscribe': sorted(full),
            'wait_for_channels': [f'{ns}/current_command'], 'seconds': 6, 'keep': 30,
            'publish': [
                # the currents themselves are not a client's to command: refused
                {'topic': f'{ns}/current_command', 'schemaName': 'std_msgs/msg/Float64MultiArray',
                 'message': {'layout': {'dim': [], 'data_offset': 0}, 'data': [0.3, 0.3, 0.3]},
                 'count': 5},
                {'topic': f'{ns}/setpoint/sections', 'schemaName': SETPOINT,
                 'message': {'header': {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': ''},
                             'name': ['s1/kappa', 's1/phi'],
                             'position': [kappa, 0.0], 'velocity': [], 'effort': []},
                 'count': 150, 'interval_ms': 40}]}
    client = ClientRun(CLIENT, plan, ros_graph.workdir)
    ros_graph.spin_until(lambda: client.proc.poll() is not None, timeout=120,
                         message='the Foxglove client to finish')
    result = client.result(timeout=10)
    ros_graph.spin_for(3.0)         # the rclpy side has every message the client could have
    assert result['errors'] == [], result['errors']
    assert result['serverInfo']['capabilities'] == ['clientPublish']
    channels = {c['topic']: c for c in result['channels']}
    for topic, type_name in full.items():
        ch = channels[topic]
        assert (ch['encoding'], ch['schemaEncoding'], ch['schemaName']) == ('cdr', 'ros2msg',
                                                                            type_name)
        assert ch['schema'] == full_text(type_name)
    assert f'{ns}/setpoint/sections' in channels and f'{ns}/sim/sections' in channels
    assert not any(t.startswith('/wire_states') for t in channels)    # nothing outside ns
    for topic, type_name in full.items():
        kept = result['messages'].get(topic, [])
        assert len(kept) >= 3, (topic, result['counts'])
        ours = {b.hex(): b for b in got[topic]}
        for item in kept:
            assert item['hex'] in ours, f'{topic}: the client got bytes rclpy never saw'
            msg = deserialize_message(ours[item['hex']], message_class(type_name))
            _same_values(item['decoded'], msg, topic)
    # the 200 Hz wire_states arrive whole: the client's count is the rclpy count over its
    # subscription (within the subscription's start and end, 10 % of slack)
    assert result['counts'][f'{ns}/wire_states'] >= 0.9 * 200 * 6 * 0.5
    assert result['published'] == 155
    texts = [st['message'] for st in result['statuses']]
    assert any(f"publishing on '{ns}/current_command' is not allowed" in t for t in texts), texts
    assert 'sma_foxglove' not in {i.node_name for i in
                                  node.get_publishers_info_by_topic(f'{ns}/current_command')}
    assert 'sma_foxglove' in {i.node_name for i in
                              node.get_publishers_info_by_topic(f'{ns}/setpoint/sections')}
    assert truth, 'no sim/sections'
    bend = [m.position[0] for m in truth[-25:]]
    print(f'sim kappa after the client setpoint {kappa} 1/m: {bend[-1]:.2f} 1/m')
    assert min(bend) > 0.5 * kappa, bend       # the robot bent towards the client's setpoint


@pytest.mark.graph
@pytest.mark.timeout(300)
def test_switches_gate_publish_services_and_parameters_and_no_limit_is_raised(ros_graph):
    """A bridge with every switch off refuses to be published to and offers no service; a
    second one with e-stop and parameter writes: reads parameters, sets only what the driver
    accepts (a lower current limit, never a higher one, never a read-only parameter), and
    latches the driver's e-stop; enable and reset stay unoffered without their switch, and a
    third bridge with it releases the latch."""
    from rcl_interfaces.msg import Parameter as RosParameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    _client_or_skip()
    ports = _start_graph(ros_graph, sma_foxglove={},
                         sma_foxglove_ops={'allow_estop': True, 'allow_parameter_read': True,
                                           'allow_parameter_write': True},
                         sma_foxglove_reset={'allow_estop': True, 'allow_enable_reset': True})
    node = ros_graph.node('foxglove_probe')
    states: list = []
    truth: list = []
    node.create_subscription(JointState, 'wire_states', states.append, qos_profile_sensor_data)
    node.create_subscription(JointState, 'sim/sections', truth.append, qos_profile_sensor_data)
    ros_graph.spin_until(lambda: len(states) > 10 and len(truth) > 5, timeout=90,
                         message='wire_states and sim/sections')
    setpoint = {'topic': '/setpoint/sections', 'schemaName': SETPOINT,
                'message': {'header': {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': ''},
                            'name': ['s1/kappa', 's1/phi'], 'position': [3.0, 0.0],
                            'velocity': [], 'effort': []}, 'count': 50, 'interval_ms': 40}
    closed = ClientRun(CLIENT, {'url': f'ws://127.0.0.1:{ports["sma_foxglove"]}',
                                'wait_for_channels': ['/wire_states'], 'publish': setpoint,
                                'services': [{'name': '/sma_driver/estop'}],
                                'seconds': 3}, ros_graph.workdir, 'closed')
    ros_graph.spin_until(lambda: closed.proc.poll() is not None, timeout=120,
                         message='the client of the closed bridge')
    off = closed.result(timeout=10)
    assert off['serverInfo']['capabilities'] == []
    assert off['services'] == [{'name': '/sma_driver/estop', 'advertised': False}]
    assert any(s['level'] == 2 for s in off['statuses']), off['statuses']   # refused
    assert max(abs(m.position[0]) for m in truth[-10:]) < 0.5     # still straight [1/m]
    assert 'sma_foxglove' not in {i.node_name for i in
                                  node.get_publishers_info_by_topic('/setpoint/sections')}

    key = '/sma_driver.max_current'
    ops = ClientRun(CLIENT, {'url': f'ws://127.0.0.1:{ports["sma_foxglove_ops"]}',
                             'get_parameters': [],
                             'subscribe_parameters': ['/sma_driver.sensing_current'],
                             'set_parameters': [{'name': key, 'value': 5.0},
                                                {'name': '/sma_driver.robot', 'value': 'x'},
                                                {'name': '/sma_driver.sensing_current',
                                                 'value': 0.015}],
                             'services': [{'name': '/sma_driver/enable',
                                           'request': {'data': True}},
                                          {'name': '/sma_driver/estop'}]},
                    ros_graph.workdir, 'ops')
    ros_graph.spin_until(lambda: ops.proc.poll() is not None, timeout=120,
                         message='the client of the operations bridge')
    res = ops.result(timeout=10)
    assert res['errors'] == [], res['errors']
    assert sorted(res['serverInfo']['capabilities'])[:2] == ['parameters', 'parametersSubscribe']
    params = {p['name']: p['value'] for p in res['parameters']}
    limit = params[key]
    assert 0.0 < limit < 5.0 and params['/sma_driver.robot'] == 'goergen_3wire'
    assert '/sma_controller.robot' in params and '/sma_kinematics.robot' in params
    after = {p['name']: p['value'] for p in res['parametersAfterSet']}
    assert after[key] == limit                           # the driver refused to raise it
    assert after['/sma_driver.robot'] == 'goergen_3wire'
    assert after['/sma_driver.sensing_current'] == pytest.approx(0.015)   # accepted
    assert res['parameterUpdates'] and all(
        (u['name'], u['value']) == ('/sma_driver.sensing_current', pytest.approx(0.015))
        for u in res['parameterUpdates']), res['parameterUpdates']
    # a change made by anyone else (here over ROS) reaches a subscribed client as it happens
    watcher = ClientRun(CLIENT, {'url': f'ws://127.0.0.1:{ports["sma_foxglove_ops"]}',
                                 'subscribe_parameters': ['/sma_driver.command_timeout'],
                                 'seconds': 6}, ros_graph.workdir, 'watcher')
    ros_graph.spin_for(3.0)
    setter = node.create_client(SetParameters, '/sma_driver/set_parameters')
    assert setter.wait_for_service(timeout_sec=10)
    future = setter.call_async(SetParameters.Request(parameters=[RosParameter(
        name='command_timeout', value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                     double_value=0.4))]))
    ros_graph.spin_until(future.done, timeout=10, message='set command_timeout over ROS')
    assert future.result().results[0].successful
    ros_graph.spin_until(lambda: watcher.proc.poll() is not None, timeout=60,
                         message='the parameter watcher')
    updates = watcher.result(timeout=10)['parameterUpdates']
    assert [(u['name'], u['value']) for u in updates] == [
        ('/sma_driver.command_timeout', pytest.approx(0.4))], updates
    texts = ' | '.join(s['message'] for s in res['statuses'])
    assert 'refused by /sma_driver: /sma_driver.max_current' in texts
    assert '/sma_driver.robot is read-only' in texts
    assert res['services'][0] == {'name': '/sma_driver/enable', 'advertised': False}
    estop = res['services'][1]
    assert estop['advertised'] and estop['response']['success'] is True, estop
    count = len(states)
    ros_graph.spin_until(lambda: len(states) > count + 100, timeout=30,
                         message='wire_states after the e-stop')
    assert max(max(m.effort) for m in states[-50:]) < 0.005      # A: every channel at zero
    # the second switch: enable and reset are offered, and reset releases the latch
    reset = ClientRun(CLIENT, {'url': f'ws://127.0.0.1:{ports["sma_foxglove_reset"]}',
                               'services': [{'name': '/sma_driver/reset'},
                                            {'name': '/sma_driver/enable',
                                             'request': {'data': True}}]},
                      ros_graph.workdir, 'reset')
    ros_graph.spin_until(lambda: reset.proc.poll() is not None, timeout=120,
                         message='the client of the reset bridge')
    answers = reset.result(timeout=10)['services']
    assert [a['name'] for a in answers] == ['/sma_driver/reset', '/sma_driver/enable']
    assert all(a['advertised'] and a['response']['success'] for a in answers), answers
    count = len(states)
    ros_graph.spin_until(lambda: len(states) > count + 200, timeout=30,
                         message='wire_states after the reset')
    assert min(max(m.effort) for m in states[-50:]) > 0.005     # A: sensing current again


def _rss_mib(pid: int) -> float:
    import os

    return int(Path(f'/proc/{pid}/statm').read_text().split()[1]) * os.sysconf(
        'SC_PAGE_SIZE') / 2**20


@pytest.mark.graph
@pytest.mark.slow
@pytest.mark.timeout(300)
def test_load_forwards_30_s_of_wire_states_whole_and_a_slow_client_holds_nothing_up(ros_graph):
    """The driver publishes wire_states at 1 kHz (what it reaches on a loaded machine is
    printed) besides the display topics. One client receives wire_states and the display
    topics for 30 s: of the messages a direct rclpy subscriber got in the same span, it misses
    at most 0.1 % (none expected). Then a client that stops reading for 15 s: the bridge's
    memory stays within 64 MiB of where it was (the SDK's per-client queue is bounded:
    message_backlog messages), and the direct subscriber keeps receiving at >= 50 % of the
    rate before: the graph is not held up (the load of a shared machine moves the driver's
    rate by tens of percent; a bridge that stopped taking from its reliable reader would cut
    it to a few Hz, each publish waiting for the reader's queue)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from sma_bringup.foxglove.testing import missing_in_span

    _client_or_skip()
    params = str(params_file_for('goergen_3wire'))
    ros_graph.start('sma_driver', 'driver', '--ros-args', '--params-file', params,
                    params={'publish_rate': 1000.0})
    for pkg, exe in (('sma_control', 'controller'), ('sma_kinematics', 'kinematics')):
        ros_graph.start(pkg, exe, '--ros-args', '--params-file', params)
    bridge = ros_graph.start('sma_bringup', 'foxglove', params={'port': 0})
    port = int(bridge.wait_for_output(r'serving on ws://127\.0\.0\.1:(\d+)', 60).group(1))
    node = ros_graph.node('foxglove_reference')
    ref: list[bytes] = []
    node.create_subscription(JointState, 'wire_states', ref.append,
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
                             raw=True)
    bridge.wait_for_output(r'advertised /markers', 90)
    ros_graph.spin_until(lambda: len(ref) > 500, timeout=60, message='wire_states')
    display = ['/sections', '/tip_pose', '/backbone', '/markers', '/sim/sections']
    start = len(ref)
    client = ClientRun(CLIENT, {'url': f'ws://127.0.0.1:{port}',
                                'subscribe': ['/wire_states'] + display, 'seconds': 30,
                                'keep': 1, 'record_all': ['/wire_states']},
                       ros_graph.workdir, 'load')
    ros_graph.spin_until(lambda: client.proc.poll() is not None, timeout=120,
                         message='the 30 s client')
    res = client.result(timeout=10)
    got = res['all']['/wire_states']['hex']
    missing, span, foreign = missing_in_span(got, ref[start:])
    rate = span / 30.0
    print(f'load: wire_states {rate:.0f} Hz for 30 s, client missed {missing} of {span}, '
          f'{foreign} not seen by the reference; display '
          + ', '.join(f'{t} {res["counts"].get(t, 0) / 30:.0f} Hz' for t in display))
    assert res['errors'] == [], res['errors']
    assert span > 30 * 150                 # Hz: even a loaded machine publishes this much
    assert missing <= 0.001 * span, (missing, span)
    assert all(res['counts'].get(t, 0) > 30 for t in display), res['counts']

    rss0 = _rss_mib(bridge.popen.pid)
    slow = ClientRun(CLIENT, {'url': f'ws://127.0.0.1:{port}',
                              'subscribe': ['/wire_states'] + display, 'seconds': 19,
                              'keep': 1, 'stall_after_s': 2, 'stall_seconds': 15},
                     ros_graph.workdir, 'slow')
    ros_graph.spin_for(3.0)
    before = len(ref)
    rss = []
    for _ in range(12):
        ros_graph.spin_for(1.0)
        rss.append(_rss_mib(bridge.popen.pid))
    during = (len(ref) - before) / 12.0
    ros_graph.spin_until(lambda: slow.proc.poll() is not None, timeout=60,
                         message='the slow client')
    slow_res = slow.result(timeout=10)
    print(f'slow client: bridge RSS {rss0:.0f} -> max {max(rss):.0f} MiB; reference '
          f'{during:.0f} Hz during the stall against {rate:.0f} Hz before; the client got '
          f'{slow_res["counts"].get("/wire_states", 0)} wire_states')
    assert max(rss) - rss0 < 64.0, rss
    assert during >= 0.5 * rate, (during, rate)
    assert slow_res['counts'].get('/wire_states', 0) > 0


@pytest.mark.graph
@pytest.mark.timeout(300)
def test_sim_foxglove_prints_where_to_connect_and_starts_the_task_once_a_client_watches(
        ros_graph):
    """``sim --foxglove --foxglove-wait``: the one command of the live demo. The printed
    address serves the graph, the printed layout file exists, and the scenario starts only
    after the client subscribed; the client then sees the setpoints and the robot's markers."""
    _client_or_skip()
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        port = probe.getsockname()[1]
    proc = ros_graph.start('sma_bringup', 'sim', '--robot', 'goergen_3wire', '--scenario',
                           'circle', '--set', 'ramp=0.5', '--foxglove', '--foxglove-port',
                           str(port), '--foxglove-wait', '120', '--duration', '12')
    match = proc.wait_for_output(r'\[sim\] Foxglove: open (ws://\S+) .* Import (\S+)',
                                 timeout=180)
    assert match.group(1) == f'ws://127.0.0.1:{port}'
    assert Path(match.group(2)).is_file()
    proc.wait_for_output(r'waiting up to 120 s for a Foxglove client', timeout=10)
    assert "scenario 'circle'" not in proc.output()
    client = ClientRun(CLIENT, {'url': match.group(1), 'seconds': 8, 'keep': 3,
                                'subscribe': ['/markers', '/setpoint/sections'],
                                'wait_for_channels': ['/markers']},
                       ros_graph.workdir, 'live')
    res = client.result(timeout=120)
    code = proc.popen.wait(timeout=120)
    out = proc.output()
    assert code == 0, out[-3000:]
    assert res['errors'] == [], res['errors']
    assert res['counts'].get('/markers', 0) > 20                 # 10 Hz for ~8 s
    assert res['counts'].get('/setpoint/sections', 0) > 50       # the scenario ran, 50 Hz
    assert out.index('forwarding /') < out.index("scenario 'circle'")


@pytest.mark.parametrize('robot', ['goergen_3wire', 'fish_3segment', 'atbr_tendril'])
def test_shipped_bags_read_and_decode_with_the_foxglove_apps_libraries(robot):
    """What Foxglove's *Open local file* does with our bags: ``read_bag.js`` reads the MCAP
    file with @mcap/core (zstd chunks through @foxglove/wasm-zstd), parses every ros2msg schema
    and decodes every message with @foxglove/rosmsg2-serialization. Counts per topic equal our
    reader's, and the first messages are the same bytes, decoded to the values rclpy gives."""
    import json
    import shutil

    from rclpy.serialization import deserialize_message
    from sma_bag import BagReader
    from sma_bag.ros import message_class

    if shutil.which('node') is None:
        pytest.skip('node is not installed: the Foxglove library tests need node and npm')
    reason = client_missing(CLIENT)
    assert not reason, reason
    bag = Path(__file__).resolve().parents[3] / 'bags' / robot
    (mcap,) = sorted(bag.glob('*.mcap'))
    run = subprocess.run(['node', str(CLIENT / 'read_bag.js'), str(mcap), '2'],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:] + run.stdout[-2000:]
    result = json.loads(run.stdout)
    assert result['done'] and result['errors'] == []
    reader = BagReader(bag)
    infos = reader.topics
    ours: dict[str, list[bytes]] = {}
    for msg in reader.messages():
        ours.setdefault(msg.topic, []).append(msg.data)
    assert set(result['topics']) == set(ours)
    for topic, entry in result['topics'].items():
        assert entry['count'] == len(ours[topic]), topic
        assert (entry['messageEncoding'], entry['schemaEncoding']) == ('cdr', 'ros2msg')
        assert entry['schemaName'] == infos[topic].type
        for item, data in zip(entry['first'], ours[topic]):
            assert item['hex'] == data.hex(), topic
            _same_values(item['decoded'], deserialize_message(
                data, message_class(infos[topic].type)), topic)
