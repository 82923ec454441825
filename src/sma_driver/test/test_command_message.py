"""command_values against rclpy's own serializer, for every layout a publisher can send."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sma_driver.command_message import command_values
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout


@pytest.mark.parametrize('data', [[], [0.1], [0.1, 0.0, 0.25], [math.nan, -1.0, math.inf],
                                  list(np.linspace(0.0, 1.0, 1001))])
@pytest.mark.parametrize('labels', [[], ['w'], ['wires', 'x'], ['a' * 7, 'bb', 'ccc']])
def test_values_match_the_message(data, labels):
    layout = MultiArrayLayout(
        dim=[MultiArrayDimension(label=lab, size=len(data), stride=len(data)) for lab in labels],
        data_offset=3)
    raw = serialize_message(Float64MultiArray(layout=layout, data=data))
    np.testing.assert_array_equal(command_values(raw), np.array(data, dtype=float))


def test_length_of_a_huge_command_without_a_copy():
    raw = serialize_message(Float64MultiArray(data=np.zeros(1_000_000)))
    values = command_values(raw)
    assert values.size == 1_000_000 and not values.flags.owndata


@pytest.mark.parametrize('cut', [0, 3, 6, 10, 20, 43])
def test_truncated_or_foreign_bytes_are_refused(cut):
    raw = serialize_message(Float64MultiArray(data=[0.1, 0.2, 0.3]))
    assert len(raw) == 44
    with pytest.raises(ValueError):
        command_values(raw[:cut])


def test_big_endian_is_refused():
    raw = bytearray(serialize_message(Float64MultiArray(data=[0.1])))
    raw[1] = 0
    with pytest.raises(ValueError, match='not little-endian CDR'):
        command_values(bytes(raw))


def test_a_count_beyond_the_bytes_is_refused():
    raw = bytearray(serialize_message(Float64MultiArray(data=[0.1, 0.2])))
    raw[12:16] = (1_000_000_000).to_bytes(4, 'little')
    with pytest.raises(ValueError, match='announces 1000000000 values'):
        command_values(bytes(raw))


def test_empty_data_without_trailing_padding():
    """An empty sequence at the end needs no padding: a writer may end the message there."""
    raw = b'\x00\x01\x00\x00' + bytes(12)       # no dims, data_offset 0, 0 values
    assert command_values(raw).size == 0
