"""The bag writer: rosbag2 layout, MCAP profile/schemas/channels/chunks, metadata.yaml."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader

from sma_bag import msgdef
from sma_bag.errors import BagWriteError
from sma_bag.writer import BagWriter

from sma_bag.testing import T0, deserialize, write_bag


def test_layout_is_dir_metadata_and_dir_0_mcap(tmp_path):
    bag = write_bag(tmp_path / 'run1', n=20)
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'run1_0.mcap']


def test_metadata_yaml_fields_as_rosbag2_writes_them(tmp_path):
    bag = write_bag(tmp_path / 'b', n=20, period_ns=10_000_000)
    doc = yaml.safe_load((bag / 'metadata.yaml').read_text())
    info = doc['rosbag2_bagfile_information']
    assert list(info) == ['version', 'storage_identifier', 'duration', 'starting_time',
                          'message_count', 'topics_with_message_count', 'compression_format',
                          'compression_mode', 'relative_file_paths', 'files', 'custom_data',
                          'ros_distro']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy'
    assert info['message_count'] == 40
    assert info['starting_time'] == {'nanoseconds_since_epoch': T0}
    # last message: /chat number 19 at T0 + 19 * 10 ms + 5 ms
    assert info['duration'] == {'nanoseconds': 19 * 10_000_000 + 5_000_000}
    assert info['relative_file_paths'] == ['b_0.mcap']
    assert info['files'] == [{'path': 'b_0.mcap',
                              'starting_time': {'nanoseconds_since_epoch': T0},
                              'duration': {'nanoseconds': 195_000_000}, 'message_count': 40}]
    assert (info['compression_format'], info['compression_mode']) == ('', '')
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    js = topics['/js']['topic_metadata']
    assert topics['/js']['message_count'] == 20
    assert js['type'] == 'sensor_msgs/msg/JointState' and js['serialization_format'] == 'cdr'
    assert js['type_description_hash'] == msgdef.type_hash('sensor_msgs/msg/JointState')
    assert js['type_description_hash'].startswith('RIHS01_')
    # version 9 stores the profiles as a YAML sequence with policy names
    (qos,) = js['offered_qos_profiles']
    assert qos['history'] == 'unknown' and qos['reliability'] == 'reliable'
    chat = topics['/chat']['topic_metadata']['offered_qos_profiles'][0]
    assert chat['durability'] == 'transient_local'


def test_bag_reads_with_rosbags_and_deserialises(tmp_path):
    bag = write_bag(tmp_path / 'b', n=30)
    with Reader(bag) as reader:
        assert reader.message_count == 60
        assert {c.topic: c.msgcount for c in reader.connections} == {'/js': 30, '/chat': 30}
        stamps = []
        for conn, timestamp, raw in reader.messages():
            msg = deserialize(raw, conn.msgtype)
            if conn.topic == '/js':
                stamps.append((msg.header.stamp.sec, timestamp))
        assert stamps == [(i, T0 + i * 20_000_000) for i in range(30)]
        js = next(c for c in reader.connections if c.topic == '/js')
        assert js.digest == msgdef.type_hash('sensor_msgs/msg/JointState')
        assert js.ext.offered_qos_profiles[0].reliability.name == 'RELIABLE'


def test_mcap_is_ros2_profile_with_ros2msg_schemas_and_indexes(tmp_path):
    bag = write_bag(tmp_path / 'b', n=30)
    with open(bag / 'b_0.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == 60
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {'sensor_msgs/msg/JointState', 'std_msgs/msg/String'}
        assert all(s.encoding == 'ros2msg' for s in schemas.values())
        assert schemas['sensor_msgs/msg/JointState'].data.decode() == msgdef.full_text(
            'sensor_msgs/msg/JointState')
        channels = {c.topic: c for c in summary.channels.values()}
        assert channels['/js'].message_encoding == 'cdr'
        assert set(channels['/js'].metadata) == {'offered_qos_profiles', 'topic_type_hash'}
        assert isinstance(channels['/js'].metadata['offered_qos_profiles'], str)
        assert summary.chunk_indexes and all(c.compression == 'zstd'
                                             for c in summary.chunk_indexes)
        assert all(c.message_index_offsets for c in summary.chunk_indexes)
        assert [m.name for m in reader.iter_metadata()] == ['rosbag2']
        decoded = [(ch.topic, m.log_time, m.publish_time, msg)
                   for _s, ch, m, msg in reader.iter_decoded_messages(topics=['/js'])]
        assert [d[3].header.stamp.sec for d in decoded] == list(range(30))
        # publish_time keeps the sender's stamp (1 µs before receipt in the test data)
        assert all(d[1] - d[2] == 1000 for d in decoded)


@pytest.mark.parametrize('preset, chunked, compression', [
    ('none', True, ''), ('zstd_small', True, 'zstd'), ('fastwrite', False, None)],
    ids=['none', 'zstd_small', 'fastwrite'])
def test_storage_presets(tmp_path, preset, chunked, compression):
    bag = write_bag(tmp_path / 'b', n=10, preset=preset)
    with open(bag / 'b_0.mcap', 'rb') as stream:
        summary = make_reader(stream).get_summary()
        assert bool(summary.chunk_indexes) == chunked
        if chunked:
            assert {c.compression for c in summary.chunk_indexes} == {compression}
    with Reader(bag) as reader:
        assert reader.message_count == 20


def test_split_by_size_gives_numbered_files_and_all_messages(tmp_path):
    bag = write_bag(tmp_path / 'big', n=400, chunk_size=4096, max_file_size=8000)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    files = meta['relative_file_paths']
    assert len(files) >= 3 and files[:2] == ['big_0.mcap', 'big_1.mcap']
    assert sum(f['message_count'] for f in meta['files']) == 800
    with Reader(bag) as reader:
        secs = [deserialize(raw, c.msgtype).header.stamp.sec
                for c, _t, raw in reader.messages() if c.topic == '/js']
    assert secs == list(range(400))


def test_split_by_duration(tmp_path):
    # 100 messages per topic 20 ms apart = 2 s; split every 0.5 s of log time
    bag = write_bag(tmp_path / 'd', n=100, max_file_duration=500_000_000)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert len(meta['files']) == 4
    assert all(f['duration']['nanoseconds'] < 500_000_000 for f in meta['files'])


def test_existing_output_is_refused(tmp_path):
    (tmp_path / 'b').mkdir()
    (tmp_path / 'b' / 'x').write_text('')
    with pytest.raises(BagWriteError, match='already exists'):
        BagWriter(tmp_path / 'b')


def test_undeclared_topic_and_closed_writer_are_errors(tmp_path):
    writer = BagWriter(tmp_path / 'b')
    with pytest.raises(BagWriteError, match="'/nope'"):
        writer.write('/nope', b'\x00\x01\x00\x00', 1)
    writer.close()
    with pytest.raises(BagWriteError, match='closed'):
        writer.add_topic('/a', 'std_msgs/msg/String')


def test_unknown_preset_is_refused(tmp_path):
    with pytest.raises(BagWriteError, match="'fastest'"):
        BagWriter(Path(tmp_path / 'b'), preset='fastest')
