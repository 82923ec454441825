"""``recover`` on bags that are damaged in ways a killed recorder does not explain.

A flipped byte in a chunk of a complete file (the summary section kept), a metadata.yaml that
is garbage, empty, binary, not UTF-8 or the wrong shape, a file with nothing recoverable, and
topics or QoS profiles that only metadata.yaml knows. The damaged files are made with the
``mcap`` library directly and from the project's reference bags and rosbag2's test bags; the
results are read back with rosbags.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, Writer
from rosbags.rosbag2 import Reader

ROOT = Path(__file__).resolve().parents[1]
ATBR = ROOT / 'bags' / 'atbr_tendril'
RESOURCES = Path(__file__).resolve().parent / 'resources' / 'rosbag2'
QOS_YAML = ('- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline:\n'
            '    sec: 0\n    nsec: 0\n  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n'
            '  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n'
            '  avoid_ros_namespace_conventions: false')


def _recover(*argv: str) -> subprocess.CompletedProcess:
    from sma_bringup.runner import executable_path

    return subprocess.run([str(executable_path('sma_bringup', 'recover')), *argv],
                          capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)


def _chunk_messages(path: Path) -> list[dict[int, int]]:
    """Messages by channel id in each chunk of an undamaged file, read with the mcap library."""
    out = []
    with open(path, 'rb') as stream:
        for index in make_reader(stream).get_summary().chunk_indexes:
            stream.seek(index.chunk_start_offset + 9)      # opcode (1 byte), length (8 bytes)
            chunk = Chunk.read(ReadDataStream(stream))
            counts: dict[int, int] = {}
            for record in breakup_chunk(chunk, validate_crc=True):
                if isinstance(record, Message):
                    counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
            out.append(counts)
    return out


def _flip_in_chunk(path: Path, k: int) -> None:
    """Flip one byte in the middle of chunk ``k``'s data."""
    with open(path, 'rb') as stream:
        index = make_reader(stream).get_summary().chunk_indexes[k]
    data = bytearray(path.read_bytes())
    data[index.chunk_start_offset + index.chunk_length // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def _count(bag: Path) -> dict[str, int]:
    with Reader(bag) as reader:
        return {c.topic: c.msgcount for c in reader.connections}


def write_mcap_bag(directory: Path, n: int = 300, qos_in_channels: bool = True) -> Path:
    """A rosbag2-shaped bag written with the mcap library: three String topics, small chunks.

    Each channel record is written into the first chunk that uses it (and into the summary),
    as libmcap and the mcap Python writer do. With ``qos_in_channels=False`` the QoS profiles
    are only in metadata.yaml; /quiet has no messages.
    """
    from sma_bag.testing import string

    directory.mkdir()
    topics = ['/a', '/b', '/c', '/quiet']
    with open(directory / f'{directory.name}_0.mcap', 'wb') as stream:
        writer = Writer(stream, chunk_size=2048, compression=CompressionType.ZSTD)
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema('std_msgs/msg/String', 'ros2msg', b'string data\n')
        meta = {'offered_qos_profiles': QOS_YAML} if qos_in_channels else {}
        ids = {t: writer.register_channel(t, 'cdr', schema, meta) for t in topics}
        for i in range(n):
            for k, topic in enumerate(topics[:3]):
                t = 10**18 + i * 10_000_000 + k
                writer.add_message(ids[topic], log_time=t, data=string(i), publish_time=t)
        writer.finish()
    info = {'version': 8, 'storage_identifier': 'mcap', 'duration': {'nanoseconds': 0},
            'starting_time': {'nanoseconds_since_epoch': 10**18},
            'message_count': 3 * n, 'topics_with_message_count': [
                {'topic_metadata': {'name': t, 'type': 'std_msgs/msg/String',
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': QOS_YAML,
                                    'type_description_hash': ''},
                 'message_count': 0 if t == '/quiet' else n} for t in topics],
            'compression_format': '', 'compression_mode': '',
            'relative_file_paths': [f'{directory.name}_0.mcap'], 'files': [],
            'custom_data': None, 'ros_distro': 'jazzy'}
    (directory / 'metadata.yaml').write_text(
        yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False))
    return directory


# 5. a damaged first chunk -------------------------------------------------------------------
@pytest.mark.parametrize('source', ['mcap-writer', 'atbr-reference-bag'])
def test_damaged_first_chunk_keeps_every_other_chunk_with_the_summary_channels(
        tmp_path, source):
    bag = tmp_path / 'bag'
    if source == 'atbr-reference-bag':
        shutil.copytree(ATBR, bag)
        path = bag / 'atbr_tendril_0.mcap'
    else:
        write_mcap_bag(bag)
        path = bag / 'bag_0.mcap'
    per_chunk = _chunk_messages(path)
    assert len(per_chunk) > 3
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    total = summary.statistics.message_count
    lost = sum(per_chunk[0].values())
    _flip_in_chunk(path, 0)
    original = path.read_bytes()

    result = _recover('--force', str(bag))
    assert result.returncode == 0, result.stdout + result.stderr
    assert f'recovered {total - lost} messages' in result.stdout, result.stdout
    assert f'lost {lost} messages to damage' in result.stdout
    lines = [x for x in result.stdout.splitlines() if 'lost: damaged chunk' in x]
    assert len(lines) == 1, result.stdout
    for channel_id, count in per_chunk[0].items():
        assert f'{summary.channels[channel_id].topic} {count}' in lines[0], lines[0]
    counts = _count(bag)
    assert sum(counts.values()) == total - lost
    # something was lost: the damaged original is kept beside the result
    assert (bag / (path.name + '.orig')).read_bytes() == original


# 6. metadata.yaml that does not read; nothing recoverable ------------------------------------
@pytest.mark.parametrize('content', [
    b'this is not a bag\n', b'', bytes(range(256)) * 4, b'- a\n- list\n',
    b'rosbag2_bagfile_information: 7\n', 'version: 9 \u00e9'.encode('latin-1')],
    ids=['garbage', 'empty', 'binary', 'list', 'wrong-shape', 'not-utf8'])
def test_unreadable_metadata_is_rebuilt_from_complete_files(tmp_path, content):
    from sma_bag.reader import BagReader

    bag = tmp_path / 'talker'
    shutil.copytree(RESOURCES / 'rosbag2_py' / 'talker', bag)
    storage = (bag / 'talker.mcap').read_bytes()
    (bag / 'metadata.yaml').write_bytes(content)
    result = _recover(str(bag))
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'rebuilt metadata.yaml' in result.stdout and 'nothing to recover' not in result.stdout
    assert (bag / 'talker.mcap').read_bytes() == storage            # not rewritten
    assert (bag / 'metadata.yaml.orig').read_bytes() == content     # the old one kept
    reader = BagReader(bag)
    assert reader.metadata.message_count == 20
    assert {t.name: t.message_count for t in reader.metadata.topics} == {
        '/parameter_events': 0, '/rosout': 10, '/topic': 10}


@pytest.mark.parametrize('cut', ['magic-only', 'one-percent'])
def test_nothing_recoverable_exits_2_and_keeps_the_input(tmp_path, cut):
    bag = tmp_path / 'bag'
    shutil.copytree(RESOURCES / 'rosbag2_py' / 'talker', bag)
    path = bag / 'talker.mcap'
    data = path.read_bytes()
    data = data[:8] if cut == 'magic-only' else data[:len(data) // 100]
    path.write_bytes(data)
    (bag / 'metadata.yaml').unlink()
    result = _recover(str(bag))
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('recover: error: nothing to recover'), \
        result.stderr
    assert 'Traceback' not in result.stderr
    assert path.read_bytes() == data
    assert sorted(p.name for p in bag.iterdir()) == ['talker.mcap']


# 7. topics without messages and QoS that only metadata.yaml had --------------------------------
def test_recovery_keeps_topics_without_messages_and_qos_from_metadata(tmp_path):
    bag = write_mcap_bag(tmp_path / 'bag', qos_in_channels=False)
    path = bag / 'bag_0.mcap'
    path.write_bytes(path.read_bytes()[:-3000])          # a killed recorder: no summary
    result = _recover(str(bag))
    assert result.returncode == 0, result.stdout + result.stderr
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert set(topics) == {'/a', '/b', '/c', '/quiet'}
    assert topics['/quiet']['message_count'] == 0
    for item in topics.values():
        profile = item['topic_metadata']['offered_qos_profiles'][0]
        assert profile['durability'] == 'transient_local', item


def test_recovery_of_rosbag2_bag_keeps_the_topic_without_messages(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(RESOURCES / 'rosbag2_tests' / 'bag_with_topics_and_service_events', bag)
    result = _recover('--force', str(bag))
    assert result.returncode == 0, result.stdout + result.stderr
    counts = _count(bag)
    assert counts['/events/write_split'] == 0 and sum(counts.values()) == 10
