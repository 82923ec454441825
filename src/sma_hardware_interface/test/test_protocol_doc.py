"""PROTOCOL.md and the codec agree: every example frame in the document is what the codec emits."""

from __future__ import annotations

import math
import re
import struct
from pathlib import Path

import pytest
from sma_hardware_interface import board_protocol as bp

DOC = (Path(__file__).resolve().parents[1] / 'PROTOCOL.md').read_text(encoding='utf-8')

EXAMPLES = [
    (bp.SetCurrents((0.3, 0.0, 0.6)), 7, '00 03 02 07 02 06 03 B8 0B 01 05 70 17 13 98 00'),
    (bp.Hello(1, 200), 1, '00 03 01 01 02 03 03 01 C8 03 93 88 00'),
    (bp.SampleRequest(), 3, '00 03 03 03 01 01 03 02 64 00'),
    (bp.ErrorReply(bp.ErrorCode.BAD_CRC, 0, 0), 0xFFFF,
     '00 05 FF FF FF 04 02 01 01 01 03 64 D5 00'),
    (bp.SetAck(bp.ErrorCode.OVER_LIMIT, 0b100, (0.3, 0.0, 0.6)), 8,
     '00 03 82 08 02 0B 03 04 04 01 01 03 B8 0B 01 05 70 17 44 4D 00'),
]


@pytest.mark.parametrize('msg, seq, wire', EXAMPLES,
                         ids=[type(m).__name__ for m, _, _ in EXAMPLES])
def test_documented_frames_are_what_the_codec_emits(msg, seq, wire) -> None:
    assert f'`{wire}`' in DOC
    assert bp.frame_message(msg, seq) == bytes.fromhex(wire)


def test_documented_crc_check_value_and_body_sizes() -> None:
    assert '`0x29B1`' in DOC and bp.crc16(b'123456789') == 0x29B1
    n = 3
    sizes = {
        'HELLO_ACK': (22 + 2 * n, bp.HelloAck(bp.ErrorCode.OK, 1, 12, 200, 'x', (0.6,) * n)),
        'SET_ACK': (5 + 2 * n, bp.SetAck(bp.ErrorCode.OK, 0, (0.0,) * n)),
        'SAMPLE_REPLY': (9 + 9 * n, bp.SampleReply(0.0, bp.BoardFlags.NONE, (
            bp.ChannelReading(0.0, 0.0, math.nan),) * n)),
        'STATUS_REPLY': (43 + n, bp.StatusReply(bp.BoardFlags.NONE, 200, 0.0, {},
                                                (bp.ChannelFlags.NONE,) * n)),
    }
    for name, (size, msg) in sizes.items():
        assert len(bp.encode_message(msg)[1]) == size, name
    for text in ('22 + 2·n bytes', '5 + 2·n', '9 + 9·n', '43 + n bytes'):
        assert text in DOC


def test_documented_error_codes_and_types_match_the_enums() -> None:
    for code in bp.ErrorCode:
        assert re.search(rf'\| {int(code)} \| {code.name} \|', DOC), code
    for kind in bp.MsgType:
        assert f'`0x{int(kind):02X}`' in DOC, kind
    assert struct.calcsize('<BHH') == 5 and bp.HEADER.size == 5
