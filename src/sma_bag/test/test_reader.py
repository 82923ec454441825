"""The bag reader: messages in order, and clear errors for missing, truncated, corrupt bags."""

from __future__ import annotations

import pytest
from mcap.reader import make_reader

from sma_bag.errors import BagError, BagFormatError, BagNotFoundError
from sma_bag.reader import BagReader

from sma_bag.testing import T0, write_bag


def test_messages_in_log_time_order_with_filters(tmp_path):
    reader = BagReader(write_bag(tmp_path / 'b', n=10))
    items = list(reader.messages())
    assert len(items) == 20
    assert [m.log_time for m in items] == sorted(m.log_time for m in items)
    only = list(reader.messages(topics=['/chat'], start_time=T0 + 100_000_000))
    # /chat i is at T0 + i * 20 ms + 10 ms; i >= 5 remain
    assert [m.log_time for m in only] == [T0 + i * 20_000_000 + 10_000_000 for i in range(5, 10)]
    assert reader.start_time == T0 and reader.end_time == T0 + 9 * 20_000_000 + 10_000_000


def test_missing_bag(tmp_path):
    with pytest.raises(BagNotFoundError, match='does not exist'):
        BagReader(tmp_path / 'nothing')


def test_directory_without_metadata_but_mcap_suggests_recover(tmp_path):
    bag = write_bag(tmp_path / 'b', n=5)
    (bag / 'metadata.yaml').unlink()
    with pytest.raises(BagFormatError, match='recover'):
        BagReader(bag)


def test_truncated_storage_file(tmp_path):
    bag = write_bag(tmp_path / 'b', n=50)
    path = bag / 'b_0.mcap'
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(BagFormatError, match='truncated'):
        BagReader(bag)


def test_not_an_mcap_file(tmp_path):
    bag = write_bag(tmp_path / 'b', n=5)
    (bag / 'b_0.mcap').write_bytes(b'this is not mcap data at all' * 10)
    with pytest.raises(BagFormatError, match='not an MCAP file'):
        BagReader(bag)


def test_corrupt_chunk_is_reported_while_reading(tmp_path):
    bag = write_bag(tmp_path / 'b', n=200)
    path = bag / 'b_0.mcap'
    with open(path, 'rb') as stream:
        chunk = make_reader(stream).get_summary().chunk_indexes[0]
    data = bytearray(path.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle:middle + 16] = bytes(16)
    path.write_bytes(bytes(data))
    with pytest.raises(BagFormatError, match='corrupt'):
        list(BagReader(bag).messages())


def test_bad_metadata_yaml(tmp_path):
    bag = write_bag(tmp_path / 'b', n=5)
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 9}\n')
    with pytest.raises(BagFormatError, match='bad or missing field'):
        BagReader(bag)
    (bag / 'metadata.yaml').write_text(': : :\n')
    with pytest.raises(BagError, match='not valid YAML'):
        BagReader(bag)


def test_listed_file_missing(tmp_path):
    bag = write_bag(tmp_path / 'b', n=5)
    (bag / 'b_0.mcap').unlink()
    with pytest.raises(BagNotFoundError, match='b_0.mcap'):
        BagReader(bag)
