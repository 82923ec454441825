"""SIGKILL a real recorder mid-run, then recover: a valid bag that lost at most the last chunk."""

from __future__ import annotations

import time

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState

from sma_bag.testing import TYPESTORE


def _exe(name):
    from sma_bringup.runner import executable_path
    return str(executable_path('sma_bringup', name))


@pytest.mark.graph
@pytest.mark.timeout(90)
def test_sigkilled_recorder_is_recovered(ros_graph, tmp_path):
    node = ros_graph.node('talker')
    pub = node.create_publisher(JointState, 'js', 100)
    bag = tmp_path / 'killed'
    proc = ros_graph.start('sma_bringup', 'record', '-o', str(bag), '--topics', 'js',
                           '--flush-interval', '0.3')
    proc.wait_for_output(r'ready: recording 1 topic', timeout=30)
    path = bag / 'killed_0.mcap'
    size0 = path.stat().st_size
    sent = 0

    def publish(n):
        nonlocal sent
        for _ in range(n):
            msg = JointState(name=[f'w{k}' for k in range(6)], position=[float(sent)] * 6)
            msg.header.stamp.sec = sent
            pub.publish(msg)
            sent += 1
            ros_graph.spin_for(0.002)

    publish(100)
    flushed_before = sent
    # the recorder ends its chunk within the flush interval: wait until it is on disk
    deadline = time.monotonic() + 10.0
    while path.stat().st_size <= size0 and time.monotonic() < deadline:
        ros_graph.spin_for(0.05)
    assert path.stat().st_size > size0, 'no chunk was written within 10 s'
    ros_graph.spin_for(0.7)    # > flush interval + queue poll: the rest of the 100 is flushed
    publish(60)                # these may sit in the chunk in progress, lost with it
    proc.kill()

    assert not (bag / 'metadata.yaml').exists()
    play = ros_graph.run([_exe('play'), str(bag)], timeout=30)
    assert play.returncode == 2 and 'recover' in play.stderr and 'Traceback' not in play.stderr

    result = ros_graph.run([_exe('recover'), str(bag)], timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    saved = int(result.stdout.split('recovered ')[1].split()[0])
    assert 'bytes of an incomplete tail' in result.stdout
    assert flushed_before <= saved <= sent

    with Reader(bag) as reader:
        assert reader.message_count == saved
        secs = [TYPESTORE.deserialize_cdr(raw, c.msgtype).header.stamp.sec
                for c, _t, raw in reader.messages()]
    assert secs == list(range(saved))      # a prefix: nothing missing before the lost chunk
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_summary().statistics.message_count == saved
        decoded = [d.decoded_message.header.stamp.sec for d in reader.iter_decoded_messages()]
    assert decoded == list(range(saved))
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == saved and info['version'] == 9
