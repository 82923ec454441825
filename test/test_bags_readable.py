"""Every reference bag in bags/ reads with rosbags and with mcap; counts match metadata.yaml."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

BAGS = Path(__file__).resolve().parents[1] / 'bags'
BAG_DIRS = sorted(p for p in BAGS.iterdir() if (p / 'metadata.yaml').is_file())


def _metadata(bag: Path) -> dict:
    return yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def test_there_is_a_reference_bag_per_shipped_robot():
    from sma_description import SHIPPED_ROBOTS

    assert {p.name for p in BAG_DIRS} >= set(SHIPPED_ROBOTS)


@pytest.mark.parametrize('bag', BAG_DIRS, ids=[p.name for p in BAG_DIRS])
def test_bag_reads_with_rosbags_and_counts_match(bag):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    meta = _metadata(bag)
    expected = {t['topic_metadata']['name']: t['message_count']
                for t in meta['topics_with_message_count'] if t['message_count']}
    counted: dict[str, int] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, _, data in reader.messages(connections=reader.connections):
            reader.deserialize(data, conn.msgtype)          # every message decodes
            counted[conn.topic] = counted.get(conn.topic, 0) + 1
    assert counted == expected
    assert sum(counted.values()) == meta['message_count']
    assert meta['storage_identifier'] == 'mcap'
    assert sum(f.stat().st_size for f in bag.iterdir()) < 5 * 2 ** 20    # a few MB at most


@pytest.mark.parametrize('bag', BAG_DIRS, ids=[p.name for p in BAG_DIRS])
def test_bag_reads_with_mcap_and_counts_match(bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    meta = _metadata(bag)
    expected = {t['topic_metadata']['name']: t['message_count']
                for t in meta['topics_with_message_count'] if t['message_count']}
    counted: dict[str, int] = {}
    for rel in meta['relative_file_paths']:
        with open(bag / rel, 'rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _, channel, _, _ in reader.iter_decoded_messages():
                counted[channel.topic] = counted.get(channel.topic, 0) + 1
    assert counted == expected
