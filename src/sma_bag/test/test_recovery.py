"""Recovery of truncated bags: every complete chunk saved, the incomplete tail measured."""

from __future__ import annotations

import shutil

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from sma_bag.errors import BagFormatError, BagNotFoundError
from sma_bag.recovery import recover_bag, scan_mcap
from sma_bag.writer import BagWriter
from sma_bag.qos import QosProfile

from sma_bag.testing import deserialize, joint_state


def _killed_bag(tmp_path, cut_fraction: float):
    """A bag with 8 chunks of 25 JointStates, cut like a killed recorder leaves it.

    Returns the bag path, the chunk indexes of the complete file (the independent reference
    for where chunks end) and the cut offset.
    """
    full = tmp_path / 'full'
    with BagWriter(full) as writer:
        writer.add_topic('/js', 'sensor_msgs/msg/JointState',
                         [QosProfile(history='unknown', depth=0, durability='volatile')])
        for i in range(200):
            writer.write('/js', joint_state(i), 10**18 + i * 1_000_000)
            if i % 25 == 24:
                writer.flush()
    path = full / 'full_0.mcap'
    with open(path, 'rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert len(chunks) == 8
    data = path.read_bytes()
    data_end = chunks[-1].chunk_start_offset + chunks[-1].chunk_length + \
        chunks[-1].message_index_length
    cut = int(data_end * cut_fraction)
    bag = tmp_path / 'killed'
    bag.mkdir()
    (bag / 'killed_0.mcap').write_bytes(data[:cut])
    return bag, chunks, cut


@pytest.mark.parametrize('fraction', [0.5, 0.77, 0.999], ids=['half', 'three-quarters', 'end'])
def test_recover_saves_every_complete_chunk(tmp_path, fraction):
    bag, chunks, cut = _killed_bag(tmp_path, fraction)
    complete = [c for c in chunks if c.chunk_start_offset + c.chunk_length <= cut]
    report = recover_bag(bag)
    assert report.chunks == len(complete)
    assert report.messages_saved == 25 * len(complete)
    # the tail discarded is everything after the last complete record: the chunk's own
    # message indexes count as complete records when they are whole
    last = complete[-1]
    index_end = last.chunk_start_offset + last.chunk_length + last.message_index_length
    if cut >= index_end:
        assert report.discarded_bytes <= cut - index_end
    else:
        assert report.discarded_bytes < last.message_index_length
    # the result is a valid bag readable by rosbags with the messages in order
    with Reader(bag) as reader:
        secs = [deserialize(raw, c.msgtype).header.stamp.sec for c, _t, raw in reader.messages()]
    assert secs == list(range(25 * len(complete)))
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == report.messages_saved
    assert meta['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles'][0][
        'durability'] == 'volatile'


def test_scan_of_complete_file_discards_nothing(tmp_path):
    bag, chunks, _cut = _killed_bag(tmp_path, 1.0)
    result = scan_mcap(tmp_path / 'full' / 'full_0.mcap')
    assert result.complete and result.discarded_bytes == 0 and len(result.messages) == 200


def test_complete_bag_is_left_alone(tmp_path):
    _killed_bag(tmp_path, 0.5)
    full = tmp_path / 'full'
    before = (full / 'full_0.mcap').read_bytes()
    report = recover_bag(full)
    assert report.already_complete and 'nothing to recover' in report.summary()
    assert (full / 'full_0.mcap').read_bytes() == before


def test_keep_original(tmp_path):
    bag, _chunks, cut = _killed_bag(tmp_path, 0.6)
    recover_bag(bag, keep_original=True)
    assert (bag / 'killed_0.mcap.orig').stat().st_size == cut
    assert (bag / 'killed_0.mcap').exists() and (bag / 'metadata.yaml').exists()


def test_errors(tmp_path):
    with pytest.raises(BagNotFoundError, match='does not exist'):
        recover_bag(tmp_path / 'none')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagNotFoundError, match='no .mcap'):
        recover_bag(tmp_path / 'empty')
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'junk_0.mcap').write_bytes(b'garbage!' * 4)
    with pytest.raises(BagFormatError, match='not an MCAP file'):
        recover_bag(tmp_path / 'junk')
    shutil.rmtree(tmp_path / 'junk')
