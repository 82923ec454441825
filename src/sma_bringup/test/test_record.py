"""The recorder as a real process: discovery, QoS adaptation, complete bags on SIGINT/SIGTERM."""

from __future__ import annotations

import signal

import pytest
import yaml
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from sma_bag.testing import TYPESTORE

N = 40


def _publishers(node):
    return {
        '/js': node.create_publisher(JointState, 'js', 10),
        '/chat': node.create_publisher(
            String, 'chat', QoSProfile(depth=50, durability=DurabilityPolicy.TRANSIENT_LOCAL)),
        '/pose': node.create_publisher(
            PoseStamped, 'pose', QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)),
        '/cmd': node.create_publisher(Float64MultiArray, 'cmd', 10),
    }


def _publish_all(ros_graph, pubs, n):
    for i in range(n):
        js = JointState(name=[f'w{k}' for k in range(6)], position=[float(i)] * 6)
        js.header.stamp.sec = i
        pubs['/js'].publish(js)
        pubs['/chat'].publish(String(data=str(i)))
        pose = PoseStamped()
        pose.header.stamp.sec = i
        pose.pose.position.x = float(i)
        pubs['/pose'].publish(pose)
        pubs['/cmd'].publish(Float64MultiArray(data=[float(i), 2.0 * i]))
        ros_graph.spin_for(0.004)


def _record(ros_graph, bag, *extra):
    return ros_graph.start('sma_bringup', 'record', '-o', str(bag), *extra)


@pytest.mark.graph
@pytest.mark.timeout(60)
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['sigint', 'sigterm'])
def test_record_several_types_gives_complete_bag(ros_graph, tmp_path, sig):
    node = ros_graph.node('talker')
    pubs = _publishers(node)   # publishers exist before the recorder starts discovering
    bag = tmp_path / 'bag'
    proc = _record(ros_graph, bag, '--topics', 'js', 'chat', 'pose', 'cmd')
    proc.wait_for_output(r'ready: recording 4 topic', timeout=30)
    _publish_all(ros_graph, pubs, N)      # the first message right after "ready"
    ros_graph.spin_for(0.5)
    code = proc.stop(sig=sig)
    out = proc.log_path.read_text()
    assert code == 0, out
    assert 'total: received 160, written 160, dropped 0' in out, out
    for topic in ('/js', '/chat', '/pose', '/cmd'):
        assert any(line.split()[1:2] == [topic] and 'written       40' in line
                   for line in out.splitlines()), out

    # metadata.yaml as rosbag2 writes it
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['bag_0.mcap'] and info['message_count'] == 4 * N
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert {k: v['message_count'] for k, v in topics.items()} == {
        '/js': N, '/chat': N, '/pose': N, '/cmd': N}
    infos = node.get_publishers_info_by_topic('/js')
    js_meta = topics['/js']['topic_metadata']
    assert js_meta['type'] == 'sensor_msgs/msg/JointState'
    assert js_meta['type_description_hash'] == str(infos[0].topic_type_hash)
    assert js_meta['offered_qos_profiles'][0]['reliability'] == 'reliable'
    chat_qos = topics['/chat']['topic_metadata']['offered_qos_profiles'][0]
    assert chat_qos['durability'] == 'transient_local'
    pose_qos = topics['/pose']['topic_metadata']['offered_qos_profiles'][0]
    assert pose_qos['reliability'] == 'best_effort'
    assert 'best_effort' in out and 'transient_local' in out   # requested QoS adapted

    # rosbags reads and deserialises; nothing lost, first message included
    with Reader(bag) as reader:
        assert reader.message_count == 4 * N
        got = {}
        for conn, _t, raw in reader.messages():
            got.setdefault(conn.topic, []).append(TYPESTORE.deserialize_cdr(raw, conn.msgtype))
    assert [m.header.stamp.sec for m in got['/js']] == list(range(N))
    assert [m.data for m in got['/chat']] == [str(i) for i in range(N)]
    assert [m.pose.position.x for m in got['/pose']] == [float(i) for i in range(N)]
    assert [list(m.data) for m in got['/cmd']][-1] == [N - 1.0, 2.0 * (N - 1)]

    # mcap + mcap_ros2 decode; log_time = receive time >= publish_time = sender's time
    with open(bag / 'bag_0.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        decoded = list(reader.iter_decoded_messages(topics=['/js']))
    assert [d.decoded_message.header.stamp.sec for d in decoded] == list(range(N))
    assert all(0 <= d.message.log_time - d.message.publish_time < 10**9 for d in decoded)


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_all_discovers_topics_that_appear_later(ros_graph, tmp_path):
    node = ros_graph.node('talker')
    first = node.create_publisher(String, 'early', 10)
    bag = tmp_path / 'all'
    proc = _record(ros_graph, bag, '--all', '--stop-after', '30')
    proc.wait_for_output(r'ready: recording', timeout=30)
    late = node.create_publisher(String, 'late', 10)
    proc.wait_for_output(r'subscribed to /late', timeout=15)
    ros_graph.spin_for(0.5)
    for i in range(5):
        first.publish(String(data=f'e{i}'))
        late.publish(String(data=f'l{i}'))
        ros_graph.spin_for(0.01)
    ros_graph.spin_for(0.3)
    assert proc.stop() == 0, proc.log_path.read_text()
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts['/early'] == 5 and counts['/late'] == 5


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_matched_line_before_the_last_topic_has_a_publisher(ros_graph, tmp_path):
    """Every message of the topics that have publishers is recorded from the 'matched' line
    on, and 'ready' follows once the missing topic's publisher appears (the sim runner starts
    its scenario, the publisher of setpoint/sections, on that line)."""
    node = ros_graph.node('talker')
    early = node.create_publisher(String, 'early', 10)
    bag = tmp_path / 'partial'
    proc = _record(ros_graph, bag, '--topics', 'early', 'late')
    proc.wait_for_output(r'(?m)\[record\] matched: recording 1 topic\(s\); still without '
                         r'publishers: /late$', timeout=30)
    assert '[record] ready' not in proc.output()
    for i in range(5):
        early.publish(String(data=f'e{i}'))
        ros_graph.spin_for(0.01)
    late = node.create_publisher(String, 'late', 10)
    proc.wait_for_output(r'\[record\] ready: recording 2 topic', timeout=30)
    late.publish(String(data='l0'))
    ros_graph.spin_for(0.3)
    assert proc.stop() == 0, proc.log_path.read_text()
    with Reader(bag) as reader:
        got = {}
        for conn, _t, raw in reader.messages():
            got.setdefault(conn.topic, []).append(TYPESTORE.deserialize_cdr(raw, conn.msgtype))
    assert [m.data for m in got['/early']] == [f'e{i}' for i in range(5)]
    assert [m.data for m in got['/late']] == ['l0']


@pytest.mark.graph
@pytest.mark.timeout(30)
def test_existing_output_exits_2(ros_graph, tmp_path):
    bag = tmp_path / 'taken'
    bag.mkdir()
    (bag / 'file').write_text('x')
    result = ros_graph.run([str(_exe()), '-o', str(bag), '--all'], timeout=30)
    assert result.returncode == 2
    assert 'already exists' in result.stderr and 'Traceback' not in result.stderr


def _exe():
    from sma_bringup.runner import executable_path
    return executable_path('sma_bringup', 'record')
