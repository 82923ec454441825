"""The bag tools on bags this project did not write.

Two sources: rosbag2's own test bags (jazzy branch, copied under ``resources/rosbag2``, see its
README) and bags written here at test time by ``rosbags.rosbag2.Writer`` (metadata versions 8
and 9, names with and without the leading ``/``, a type that is not installed, a service event
topic, a serialization format that is not CDR, two QoS profiles on one topic). No rosbag2 C++
is on PyPI, so these stand in for what ``ros2 bag record`` and rosbag2_py scripts write.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from pathlib import Path
from typing import Mapping

import pytest
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

RESOURCES = Path(__file__).resolve().parent / 'resources' / 'rosbag2'
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T0 = 1_700_000_000_000_000_000
PERIOD = 10_000_000           # ns between the messages of a topic
INFINITE = QosTime(9223372036, 854775807)
WRITE_SPLIT_DEF = 'string closed_file\nstring opened_file\nstring node_name\n'
WRITE_SPLIT_HASH = 'RIHS01_' + '5e' * 32


def _qos(reliability=QosReliability.RELIABLE, durability=QosDurability.VOLATILE,
         history=QosHistory.UNKNOWN, depth=0):
    return Qos(history, depth, reliability, durability, INFINITE, INFINITE,
               QosLiveliness.AUTOMATIC, INFINITE, False)


def _string(i: int) -> bytes:
    msg = TYPESTORE.types['std_msgs/msg/String'](data=f'hello {i}')
    return bytes(TYPESTORE.serialize_cdr(msg, 'std_msgs/msg/String'))


def _set_bool_event(i: int) -> bytes:
    from rclpy.serialization import serialize_message
    from std_srvs.srv import SetBool_Event, SetBool_Request

    msg = SetBool_Event(request=[SetBool_Request(data=bool(i % 2))])
    msg.info.sequence_number = i
    return serialize_message(msg)


def write_rosbags_bag(path: Path, topics: dict[str, str], n: int = 10, version: int = 9,
                      serialization_format: str = 'cdr',
                      profiles: Mapping[str, list[Qos]] | None = None) -> Path:
    """A bag by rosbags' Writer: ``n`` messages on each topic (name -> type), ``PERIOD`` apart.

    Each topic offers one reliable, volatile profile unless ``profiles`` gives its list.

    Types: std_msgs/msg/String, std_srvs/srv/SetBool_Event, and
    rosbag2_interfaces/msg/WriteSplitEvent (not installed here; no messages, as in a
    ``ros2 bag record -a`` bag that never split).
    """
    with Writer(path, version=version, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {}
        for name, msgtype in topics.items():
            if msgtype == 'std_msgs/msg/String':
                conns[name] = writer.add_connection(
                    name, msgtype, typestore=TYPESTORE,
                    offered_qos_profiles=(profiles or {}).get(name, [_qos()]),
                    serialization_format=serialization_format)
            else:
                definition = WRITE_SPLIT_DEF if 'WriteSplit' in msgtype else 'bool data\n'
                conns[name] = writer.add_connection(
                    name, msgtype, msgdef=definition, rihs01=WRITE_SPLIT_HASH,
                    offered_qos_profiles=[_qos()], serialization_format=serialization_format)
        for i in range(n):
            for k, (name, msgtype) in enumerate(topics.items()):
                stamp = T0 + i * PERIOD + k * 1000
                if msgtype == 'std_msgs/msg/String':
                    writer.write(conns[name], stamp, _string(i))
                elif msgtype == 'std_srvs/srv/SetBool_Event':
                    writer.write(conns[name], stamp, _set_bool_event(i))
    return path


def _exe(name: str) -> str:
    from sma_bringup.runner import executable_path
    return str(executable_path('sma_bringup', name))


def _listen(ros_graph, topics: dict[str, type], best_effort: tuple[str, ...] = (),
            transient_local: tuple[str, ...] = ()):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    node = ros_graph.node('listener')
    got: dict[str, list] = {t: [] for t in topics}
    for topic, msg_type in topics.items():
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT
                         if topic in best_effort else ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL
                         if topic in transient_local else DurabilityPolicy.VOLATILE)
        node.create_subscription(msg_type, topic, lambda m, t=topic: got[t].append(m), qos)
    return got


def _play_until(ros_graph, got, counts: dict[str, int], *argv: str) -> str:
    proc = ros_graph.start('sma_bringup', 'play', *argv, '--wait-for-subscribers', '10')
    ros_graph.spin_until(lambda: all(len(got[t]) >= n for t, n in counts.items())
                         or not proc.alive(), timeout=30)
    ros_graph.spin_for(0.2)
    code = proc.popen.wait(timeout=30)
    out = proc.output()
    assert code == 0, out
    return out


def _fails(ros_graph, argv: list[str]) -> str:
    """Run a tool that must fail: exit 2, one line on stderr, no traceback; return the line."""
    result = ros_graph.run(argv, timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert 'Traceback' not in result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    return lines[0]


# 1. one topic of a type that is not installed ---------------------------------------------
@pytest.mark.graph
@pytest.mark.timeout(90)
def test_unknown_message_type_is_ignored_and_the_rest_plays(ros_graph, tmp_path):
    from std_msgs.msg import String

    bag = write_rosbags_bag(tmp_path / 'record_a', {
        '/events/write_split': 'rosbag2_interfaces/msg/WriteSplitEvent',
        '/chatter': 'std_msgs/msg/String'})
    got = _listen(ros_graph, {'/chatter': String})
    out = _play_until(ros_graph, got, {'/chatter': 10}, str(bag))
    assert [m.data for m in got['/chatter']] == [f'hello {i}' for i in range(10)], out
    assert "Ignoring a topic '/events/write_split'" in out
    assert 'rosbag2_interfaces/msg/WriteSplitEvent' in out
    assert 'published 10 messages' in out


# 2. service event topics ------------------------------------------------------------------
@pytest.mark.graph
@pytest.mark.timeout(90)
def test_service_event_topic_plays(ros_graph, tmp_path):
    from std_srvs.srv import SetBool_Event

    bag = write_rosbags_bag(tmp_path / 'services', {
        '/set_mode/_service_event': 'std_srvs/srv/SetBool_Event'})
    got = _listen(ros_graph, {'/set_mode/_service_event': SetBool_Event})
    out = _play_until(ros_graph, got, {'/set_mode/_service_event': 10}, str(bag))
    events = got['/set_mode/_service_event']
    assert [e.info.sequence_number for e in events] == list(range(10)), out
    assert [e.request[0].data for e in events] == [bool(i % 2) for i in range(10)]


# 3. topic names without the leading '/' ---------------------------------------------------
@pytest.mark.graph
@pytest.mark.timeout(90)
@pytest.mark.parametrize('version', [8, 9], ids=['v8', 'v9'])
def test_relative_topic_names_match_topics_remap_and_qos_override(
        ros_graph, tmp_path, version):
    from std_msgs.msg import String

    bag = write_rosbags_bag(tmp_path / 'relative', {
        'joint_states': 'std_msgs/msg/String', 'AAA': 'std_msgs/msg/String',
        'BBB': 'std_msgs/msg/String'}, version=version)
    # best effort: the publisher's overridden QoS; a reliable subscriber would not match it
    got = _listen(ros_graph, {'/joint_states': String, '/renamed': String, '/AAA': String,
                              '/BBB': String}, best_effort=('/renamed',))
    out = _play_until(ros_graph, got, {'/joint_states': 10, '/renamed': 10},
                      str(bag), '--topics', 'joint_states', '/AAA',
                      '--remap', 'AAA:=renamed', '--qos-override', 'AAA:reliability=best_effort')
    assert len(got['/joint_states']) == 10 and len(got['/renamed']) == 10, out
    assert got['/AAA'] == [] and got['/BBB'] == []
    assert 'AAA -> /renamed [std_msgs/msg/String] (best_effort' in out, out


@pytest.mark.graph
@pytest.mark.timeout(60)
@pytest.mark.parametrize('flag', [
    ['--topics', 'nothing'], ['--remap', 'nothing:=/x'],
    ['--qos-override', 'nothing:depth=5']], ids=['topics', 'remap', 'qos-override'])
def test_flag_that_matches_no_topic_is_an_error(ros_graph, tmp_path, flag):
    bag = write_rosbags_bag(tmp_path / 'relative', {'AAA': 'std_msgs/msg/String'})
    line = _fails(ros_graph, [_exe('play'), str(bag), *flag])
    assert line.startswith('play: error: ') and "'/nothing'" in line, line
    assert 'matches no topic' in line and "'/AAA'" in line, line


# 4. serialization format ------------------------------------------------------------------
def _wrong_format_bags(tmp_path: Path) -> list[Path]:
    real = tmp_path / 'wrong_rmw_test'
    shutil.copytree(RESOURCES / 'rosbag2_tests' / 'wrong_rmw_test', real)
    written = write_rosbags_bag(tmp_path / 'written', {'/chatter': 'std_msgs/msg/String'},
                                serialization_format='wrong_format')
    return [real, written]


@pytest.mark.graph
@pytest.mark.timeout(60)
@pytest.mark.parametrize('which', [0, 1], ids=['rosbag2-test-bag', 'rosbags-writer'])
def test_unsupported_serialization_format_is_refused(ros_graph, tmp_path, which):
    bag = _wrong_format_bags(tmp_path)[which]
    started = time.monotonic()
    line = _fails(ros_graph, [_exe('play'), str(bag)])
    assert "serialization format 'wrong_format'" in line and 'converter' in line, line
    assert time.monotonic() - started < 30


# two QoS profiles on one topic ------------------------------------------------------------
# ``ros2 bag record`` stores one profile per publisher. /mixed: a best-effort and a reliable,
# transient-local publisher; /same: two reliable, transient-local publishers of other depths.
MIXED = [_qos(QosReliability.BEST_EFFORT),
         _qos(durability=QosDurability.TRANSIENT_LOCAL)]
SAME = [_qos(durability=QosDurability.TRANSIENT_LOCAL, history=QosHistory.KEEP_LAST, depth=5),
        _qos(durability=QosDurability.TRANSIENT_LOCAL, history=QosHistory.KEEP_LAST, depth=100)]
MIXED_WARNING = ('[play] warning: /mixed: the recorded publishers offered different QoS '
                 'profiles; playing back with the default profile (reliable, volatile)')


def _two_qos_bag(tmp_path: Path, version: int) -> Path:
    return write_rosbags_bag(tmp_path / f'two_qos_v{version}', {
        '/mixed': 'std_msgs/msg/String', '/same': 'std_msgs/msg/String'}, version=version,
        profiles={'/mixed': MIXED, '/same': SAME})


@pytest.mark.graph
@pytest.mark.timeout(90)
@pytest.mark.parametrize('version', [8, 9], ids=['v8', 'v9'])
def test_two_qos_profiles_on_one_topic_play_as_rosbag2(ros_graph, tmp_path, version):
    """rosbag2's adapt_offer_to_recorded_offers: profiles that differ in a policy that affects
    compatibility give its default publisher (reliable, volatile, keep-last 10) and a warning;
    profiles that differ in history only give their common profile with keep-last 10."""
    from std_msgs.msg import String

    bag = _two_qos_bag(tmp_path, version)
    # a reliable reader matches no best-effort writer, a transient-local one no volatile writer
    got = _listen(ros_graph, {'/mixed': String, '/same': String}, transient_local=('/same',))
    out = _play_until(ros_graph, got, {'/mixed': 10, '/same': 10}, str(bag))
    assert [m.data for m in got['/mixed']] == [f'hello {i}' for i in range(10)], out
    assert [m.data for m in got['/same']] == [f'hello {i}' for i in range(10)], out
    assert out.count(MIXED_WARNING) == 1, out
    assert 'warning: /same' not in out, out
    assert '/mixed -> /mixed [std_msgs/msg/String] (reliable, volatile, depth 10)' in out
    assert '/same -> /same [std_msgs/msg/String] (reliable, transient_local, depth 10)' in out


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_two_qos_profiles_with_a_qos_override_play_the_override(ros_graph, tmp_path):
    """An override replaces the adaptation (rosbag2: "Overriding QoS profile for topic"), so the
    differing recorded profiles are not warned about."""
    bag = _two_qos_bag(tmp_path, 9)
    result = ros_graph.run([_exe('play'), str(bag), '--qos-override',
                            'mixed:reliability=best_effort'], timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'different QoS profiles' not in result.stderr, result.stderr
    assert '/mixed -> /mixed [std_msgs/msg/String] (best_effort, volatile, depth 10)' \
        in result.stdout, result.stdout


@pytest.mark.parametrize('version', [8, 9], ids=['v8', 'v9'])
def test_two_qos_profiles_on_one_topic_info_lists_both(tmp_path, version):
    bag = _two_qos_bag(tmp_path, version)
    # metadata.yaml, and a single storage file (the profiles of its channel metadata)
    for path in (bag, bag / f'{bag.name}.mcap'):
        result = subprocess.run([_exe('info'), '--json', str(path)], capture_output=True,
                                text=True, timeout=60)
        assert result.returncode == 0, result.stderr
        topics = {t['name']: t for t in json.loads(result.stdout)['topics']}
        assert sorted(topics) == ['/mixed', '/same'] and topics['/mixed']['count'] == 10
        assert [(p['reliability'], p['durability'], p['history'], p['depth'])
                for p in topics['/mixed']['offered_qos_profiles']] == [
            ('best_effort', 'volatile', 'unknown', 0), ('reliable', 'transient_local',
                                                        'unknown', 0)]
        assert [p['depth'] for p in topics['/same']['offered_qos_profiles']] == [5, 100]
    result = subprocess.run([_exe('info'), str(bag)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert ('Topic: /mixed | Type: std_msgs/msg/String | Count: 10 | Rate: 111.1 Hz | '
            'Serialization Format: cdr | QoS: best_effort, volatile, unknown 0; '
            'reliable, transient_local, unknown 0') in result.stdout, result.stdout


# 8. metadata.yaml that is not UTF-8 --------------------------------------------------------
@pytest.mark.graph
@pytest.mark.timeout(60)
def test_metadata_not_utf8_is_one_line_and_exit_2(ros_graph, tmp_path):
    from sma_bag.errors import BagFormatError
    from sma_bag.reader import BagReader

    bag = tmp_path / 'talker'
    shutil.copytree(RESOURCES / 'rosbag2_py' / 'talker', bag)
    text = (bag / 'metadata.yaml').read_text()
    (bag / 'metadata.yaml').write_bytes(text.replace('/topic', '/t\u00f6pic').encode('latin-1'))
    with pytest.raises(BagFormatError, match='not UTF-8'):
        BagReader(bag)
    line = _fails(ros_graph, [_exe('play'), str(bag)])
    assert line.startswith('play: error: ') and 'not UTF-8' in line and 'recover' in line


# 9. a single storage file ------------------------------------------------------------------
@pytest.mark.graph
@pytest.mark.timeout(90)
def test_single_storage_file_plays(ros_graph, tmp_path):
    from rcl_interfaces.msg import ParameterEvent

    path = tmp_path / 'only_topics.mcap'
    shutil.copy(RESOURCES / 'rosbag2_cpp' / 'only_topics.mcap', path)
    got = _listen(ros_graph, {'/replayed': ParameterEvent})
    out = _play_until(ros_graph, got, {'/replayed': 7}, str(path),
                      '--remap', '/parameter_events:=/replayed')
    assert len(got['/replayed']) == 7, out
    assert "Ignoring a topic '/events/write_split'" in out
    assert 'published 7 messages' in out


# 10. output ---------------------------------------------------------------------------------
@pytest.mark.graph
@pytest.mark.timeout(90)
def test_starting_time_after_most_messages_is_warned_and_counted(ros_graph, tmp_path):
    bag = tmp_path / 'wbag'
    shutil.copytree(RESOURCES / 'rosbag2_py' / 'wbag', bag)
    start = 2623                                      # the metadata.yaml's starting_time [ns]
    from rosbags.rosbag2 import Reader
    with Reader(bag) as reader:
        stamps = [t for _c, t, _d in reader.messages()]
    before = sum(t < start for t in stamps)
    assert before > len(stamps) // 2
    result = ros_graph.run([_exe('play'), str(bag)], timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    assert f'the {before} of {len(stamps)} messages before it are not played' in result.stderr
    assert f'published {len(stamps) - before} messages' in result.stdout, result.stdout


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_message_compression_is_named_as_such(ros_graph, tmp_path):
    bag = tmp_path / 'talker'
    shutil.copytree(RESOURCES / 'rosbag2_py' / 'talker', bag)
    text = (bag / 'metadata.yaml').read_text()
    (bag / 'metadata.yaml').write_text(text.replace("compression_format: ''",
                                                    'compression_format: zstd').replace(
        "compression_mode: ''", 'compression_mode: MESSAGE'))
    line = _fails(ros_graph, [_exe('play'), str(bag)])
    assert 'message compression' in line and 'file compression' not in line, line


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_empty_bag_reports_no_nan_lateness(ros_graph, tmp_path):
    bag = write_rosbags_bag(tmp_path / 'empty', {'/chatter': 'std_msgs/msg/String'}, n=0)
    result = ros_graph.run([_exe('play'), str(bag)], timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'published 0 messages' in result.stdout and 'nan' not in result.stdout


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_play_into_a_closed_pipe_has_no_traceback(ros_graph, tmp_path):
    bag = write_rosbags_bag(tmp_path / 'b', {'/a': 'std_msgs/msg/String',
                                             '/b': 'std_msgs/msg/String'}, n=50)
    result = ros_graph.run(['bash', '-c', f'"{_exe("play")}" "{bag}" | head -1; '
                            'echo "status ${PIPESTATUS[0]}" >&2'], timeout=60)
    assert 'Traceback' not in result.stderr and 'BrokenPipe' not in result.stderr, result.stderr
    assert 'status 0' in result.stderr
    assert result.stdout.startswith('[play] /a -> /a')


def test_recover_counts_the_files_it_read(tmp_path):
    bag = tmp_path / 'wbag'
    shutil.copytree(RESOURCES / 'rosbag2_py' / 'wbag', bag)
    result = subprocess.run([_exe('recover'), '--force', str(bag)], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'recovered 6074 messages from 5 complete chunk(s) of 5 file(s)' in result.stdout
