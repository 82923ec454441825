"""The player as a real process: recorded timing, rate, topic filter, remap, /clock, errors."""

from __future__ import annotations

import statistics
import time

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from sma_bag.testing import T0, write_bag

PERIOD_NS = 20_000_000   # the test bag: /js i at T0 + i * 20 ms, /chat i at T0 + i * 20 ms + 10 ms


def _exe(name):
    from sma_bringup.runner import executable_path
    return str(executable_path('sma_bringup', name))


def _listen(ros_graph, topics):
    node = ros_graph.node('listener')
    got = {t: [] for t in topics}
    for topic, msg_type in topics.items():
        node.create_subscription(
            msg_type, topic,
            lambda m, t=topic: got[t].append((time.perf_counter(), m)), 200)
    return node, got


def _play(ros_graph, bag, *extra):
    return ros_graph.start('sma_bringup', 'play', str(bag), '--wait-for-subscribers', '10',
                           *extra)


def _finish(proc):
    code = proc.popen.wait(timeout=30)
    text = proc.log_path.read_text()
    assert code == 0, text
    return text


@pytest.mark.graph
@pytest.mark.timeout(60)
@pytest.mark.parametrize('rate', [1.0, 2.5], ids=['rate-1', 'rate-2.5'])
def test_play_reproduces_recorded_timing(ros_graph, tmp_path, rate):
    bag = write_bag(tmp_path / 'b', n=40, period_ns=PERIOD_NS)
    _node, got = _listen(ros_graph, {'/js': JointState})
    proc = _play(ros_graph, bag, '--rate', str(rate))
    ros_graph.spin_until(lambda: len(got['/js']) == 40 or not proc.alive(), timeout=30)
    ros_graph.spin_for(0.2)
    out = _finish(proc)
    assert [m.header.stamp.sec for _t, m in got['/js']] == list(range(40)), out
    times = [t for t, _m in got['/js']]
    intervals = [b - a for a, b in zip(times, times[1:])]
    expected = PERIOD_NS * 1e-9 / rate
    # tolerances for a shared 2-core machine: the median interval within 2 ms, the whole span
    # (39 intervals) within 10 %
    assert statistics.median(intervals) == pytest.approx(expected, abs=2e-3)
    assert times[-1] - times[0] == pytest.approx(39 * expected, rel=0.10)
    assert 'published 80 messages' in out


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_topics_filter_and_remap(ros_graph, tmp_path):
    bag = write_bag(tmp_path / 'b', n=10)
    _node, got = _listen(ros_graph, {'/js': JointState, '/moved': JointState, '/chat': String})
    proc = ros_graph.start('sma_bringup', 'play', str(bag), '--topics', '/js',
                           '--remap', '/js:=/moved', '--wait-for-subscribers', '3')
    ros_graph.spin_until(lambda: len(got['/moved']) == 10 or not proc.alive(), timeout=30)
    ros_graph.spin_for(0.3)
    out = _finish(proc)
    assert [m.header.stamp.sec for _t, m in got['/moved']] == list(range(10)), out
    assert got['/js'] == [] and got['/chat'] == []
    assert 'published 10 messages' in out


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_start_offset_skips_the_beginning(ros_graph, tmp_path):
    bag = write_bag(tmp_path / 'b', n=20)
    _node, got = _listen(ros_graph, {'/js': JointState})
    proc = _play(ros_graph, bag, '--start-offset', '0.2', '--topics', 'js')
    ros_graph.spin_until(lambda: len(got['/js']) == 10 or not proc.alive(), timeout=30)
    ros_graph.spin_for(0.2)
    _finish(proc)
    # /js i is at i * 20 ms: 0.2 s in starts at i = 10
    assert [m.header.stamp.sec for _t, m in got['/js']] == list(range(10, 20))


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_clock_publishes_bag_time(ros_graph, tmp_path):
    bag = write_bag(tmp_path / 'b', n=40)     # 0.79 s of bag time
    node = ros_graph.node('clock_listener')
    clocks = []
    node.create_subscription(
        Clock, '/clock', lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    node.create_subscription(JointState, '/js', lambda m: None, 100)
    proc = ros_graph.start('sma_bringup', 'play', str(bag), '--clock', '50', '--topics', '/js',
                           '--wait-for-subscribers', '10')
    ros_graph.spin_until(lambda: not proc.alive(), timeout=30)
    ros_graph.spin_for(0.2)
    _finish(proc)
    assert len(clocks) >= 20, clocks       # 50 Hz over 0.79 s: about 40
    assert clocks == sorted(clocks)
    assert T0 <= clocks[0] and clocks[-1] <= T0 + 39 * PERIOD_NS + PERIOD_NS
    steps = [b - a for a, b in zip(clocks, clocks[1:])]
    assert statistics.median(steps) == pytest.approx(20_000_000, rel=0.25)


def _corrupt(bag):
    from mcap.reader import make_reader
    path = bag / 'b_0.mcap'
    with open(path, 'rb') as stream:
        chunk = make_reader(stream).get_summary().chunk_indexes[0]
    data = bytearray(path.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle:middle + 16] = bytes(16)
    path.write_bytes(bytes(data))


def _truncate(bag):
    path = bag / 'b_0.mcap'
    path.write_bytes(path.read_bytes()[:-200])


@pytest.mark.graph
@pytest.mark.timeout(60)
@pytest.mark.parametrize('damage, message', [
    ('missing', 'does not exist'),
    ('truncated', 'truncated'),
    ('corrupt', 'corrupt'),
    ('no-metadata', 'recover'),
], ids=['missing', 'truncated', 'corrupt', 'no-metadata'])
def test_bad_bag_exits_2_with_one_line(ros_graph, tmp_path, damage, message):
    bag = write_bag(tmp_path / 'b', n=30)
    if damage == 'missing':
        bag = tmp_path / 'nothing_here'
    elif damage == 'truncated':
        _truncate(bag)
    elif damage == 'corrupt':
        _corrupt(bag)
    else:
        (bag / 'metadata.yaml').unlink()
    result = ros_graph.run([_exe('play'), str(bag)], timeout=30)
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('play: error: ') and message in lines[0], \
        result.stderr
    assert 'Traceback' not in result.stderr + result.stdout
