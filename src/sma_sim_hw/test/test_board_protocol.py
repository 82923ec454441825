"""Codec of the serial board protocol: vectors, round trips, resynchronisation, CRC rejection."""

from __future__ import annotations

import math
import random
import struct
from pathlib import Path

import pytest

from sma_hardware_interface import board_protocol as bp
from sma_sim_hw.virtual_board import BoardCore

# The protocol's test vectors, shared with the firmware's host unit tests
# (firmware/test/test_firmware.c); written by firmware/test/make_vectors.py.
VECTORS = Path(__file__).with_name('vectors')


def _vectors(name: str, kind: str) -> list[list[str]]:
    """The fields of the ``kind`` lines of vector file ``name`` ('-' is empty hex)."""
    rows = []
    for line in (VECTORS / name).read_text().splitlines():
        fields = line.split()
        if fields and fields[0] == kind:
            rows.append(fields[1:])
    return rows


def _unhex(text: str) -> bytes:
    return b'' if text == '-' else bytes.fromhex(text)


def test_codec_vectors_crc_cobs_and_frames() -> None:
    crcs = _vectors('codec.txt', 'crc')
    assert [bp.crc16(_unhex(d)) for d, _ in crcs] == [int(c, 16) for _, c in crcs]
    assert ['313233343536373839', '29b1'] in crcs            # the catalogued check value
    for raw, enc in _vectors('codec.txt', 'cobs'):
        assert bp.cobs_encode(_unhex(raw)) == _unhex(enc)
        assert bp.cobs_decode(_unhex(enc)) == _unhex(raw)
    frames = _vectors('codec.txt', 'frame')
    assert len(frames) >= 7
    for msg_type, seq, body, wire in frames:
        assert bp.encode_frame(int(msg_type, 16), int(seq), _unhex(body)) == _unhex(wire)
        (item,) = bp.FrameParser().feed(_unhex(wire))
        assert (item.type, item.seq, item.body) == (int(msg_type, 16), int(seq), _unhex(body))


class _QuietWires:
    """Wires that carry no current and cannot be sensed (the session needs no physics)."""

    def __init__(self, n: int):
        self.n = n
        self.time = 0.0

    def step(self, currents, dt: float) -> None:
        self.time += dt

    def measure(self):
        nan = [math.nan] * self.n
        return type('M', (), {'current': [0.0] * self.n, 'voltage': nan, 'resistance': nan})


def test_board_session_vectors_replay_byte_for_byte_on_the_emulator() -> None:
    """Every request of version 1, the errors, handshake and watchdog: the emulator's replies
    are the recorded ones (the firmware's host tests replay the same file)."""
    (board,) = _vectors('board_session.txt', 'board')
    n, watchdog, adc_bits, firmware, limits = board
    core = BoardCore(_QuietWires(int(n)), [int(u) * bp.CURRENT_LSB for u in limits.split(',')],
                     watchdog_ms=int(watchdog), adc_bits=int(adc_bits), firmware=firmware)
    steps = _vectors('board_session.txt', 'at')
    assert len(steps) >= 40
    for t_us, request, reply in steps:
        now = int(t_us) * 1e-6
        core.advance(now)
        assert b''.join(core.receive(_unhex(request), now)) == _unhex(reply), t_us
    assert core.counters['watchdog_trips'] == 2 and core.counters['duplicates'] == 1


def test_crc16_is_ccitt_false_check_value() -> None:
    # The catalogued check value of CRC-16/CCITT-FALSE for the ASCII digits 1..9.
    assert bp.crc16(b'123456789') == 0x29B1


def test_crc16_matches_bitwise_reference() -> None:
    # An independent bit-by-bit implementation of poly 0x1021, init 0xFFFF, no reflection.
    def reference(data: bytes) -> int:
        crc = 0xFFFF
        for byte in data:
            crc ^= byte << 8
            for _ in range(8):
                crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
                crc &= 0xFFFF
        return crc

    rng = random.Random(1)
    for n in (0, 1, 7, 64, 300):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert bp.crc16(data) == reference(data)


def test_cobs_round_trips_every_length_around_block_boundaries() -> None:
    rng = random.Random(2)
    for n in list(range(0, 20)) + [253, 254, 255, 256, 508, 509, 1000]:
        data = bytes(rng.choice((0, 0, 1, 255, rng.randrange(256))) for _ in range(n))
        enc = bp.cobs_encode(data)
        assert 0 not in enc
        assert len(enc) <= n + n // 254 + 1
        assert bp.cobs_decode(enc) == data


def test_documented_examples_are_in_the_vectors() -> None:
    # PROTOCOL.md: SET_CURRENTS seq 7 with 0.3 A, 0 A, 0.6 A, and the COBS examples.
    wire = '00030207020603b80b01057017139800'
    assert ['02', '7', 'b80b00007017', wire] in _vectors('codec.txt', 'frame')
    assert bp.frame_message(bp.SetCurrents((0.3, 0.0, 0.6)), 7) == bytes.fromhex(wire)
    cobs = _vectors('codec.txt', 'cobs')
    for example in (['00', '0101'], ['11220033', '0311220233'], ['11223344', '0511223344']):
        assert example in cobs


MESSAGES = [
    bp.Hello(bp.PROTOCOL_VERSION, 250),
    bp.HelloAck(bp.ErrorCode.OK, 1, 12, 250, 'smaboard-1.0', (0.6, 0.6, 1.0)),
    bp.SetCurrents((0.0, 0.1234, 0.6)),
    bp.SetAck(bp.ErrorCode.OVER_LIMIT, 0b100, (0.0, 0.1234, 0.6)),
    bp.SampleRequest(),
    bp.SampleReply(12.345678, bp.BoardFlags.READY | bp.BoardFlags.CLAMPED, (
        bp.ChannelReading(0.3, 1.692, 5.640123, bp.ChannelFlags.NONE),
        bp.ChannelReading(0.0, 0.0, math.nan, bp.ChannelFlags.NO_SENSE),
        bp.ChannelReading(0.0, math.nan, math.nan, bp.ChannelFlags.OPEN))),
    bp.Keepalive(),
    bp.KeepaliveAck(bp.ErrorCode.NOT_READY),
    bp.StatusRequest(),
    bp.StatusReply(bp.BoardFlags.READY | bp.BoardFlags.WATCHDOG_TRIPPED, 100, 3600.5,
                   {k: i * 1000 for i, k in enumerate(bp.STATUS_COUNTERS)},
                   (bp.ChannelFlags.NONE, bp.ChannelFlags.OPEN)),
    bp.ErrorReply(bp.ErrorCode.BAD_CRC, 0, 0x1234),
]


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, abs=1e-9)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if hasattr(a, '__dataclass_fields__'):
        return type(a) is type(b) and all(
            _same(getattr(a, f), getattr(b, f)) for f in a.__dataclass_fields__)
    return a == b


@pytest.mark.parametrize('msg', MESSAGES, ids=[type(m).__name__ for m in MESSAGES])
def test_message_round_trip_through_the_wire(msg: bp.Message) -> None:
    seq = 4242
    wire = bp.frame_message(msg, seq)
    assert wire[0] == 0 and wire[-1] == 0 and 0 not in wire[1:-1]
    items = bp.FrameParser().feed(wire)
    assert len(items) == 1 and isinstance(items[0], bp.Frame)
    assert items[0].seq == seq
    assert _same(bp.decode_message(items[0]), msg)


def test_fixed_point_resolution_and_rounding() -> None:
    assert bp.amps_to_units(0.3) == 3000
    assert bp.amps_to_units(0.00005) in (0, 1)     # half an LSB rounds to nearest
    assert bp.amps_to_units(0.000051) == 1
    assert bp.units_to_amps(6000) == pytest.approx(0.6, abs=1e-12)
    sample = bp.SampleReply(0.0, bp.BoardFlags.NONE,
                            (bp.ChannelReading(0.29996, 1.6924, 5.6412345),))
    items = bp.FrameParser().feed(bp.frame_message(sample, 1))
    ch = bp.decode_message(items[0]).channels[0]
    assert ch.current == pytest.approx(0.3, abs=bp.CURRENT_LSB / 2)
    assert ch.voltage == pytest.approx(1.692, abs=bp.VOLTAGE_LSB / 2)
    assert ch.resistance == pytest.approx(5.641235, abs=bp.RESISTANCE_LSB / 2)


@pytest.mark.parametrize('bad', [-0.001, math.nan, math.inf, 7.0])
def test_command_current_out_of_wire_range_is_refused(bad: float) -> None:
    with pytest.raises(bp.ProtocolError, match='current'):
        bp.encode_message(bp.SetCurrents((0.1, bad)))


def test_parser_resynchronises_after_garbage_prefix_and_infix() -> None:
    rng = random.Random(3)
    frames = [bp.frame_message(bp.SetCurrents((0.01 * k, 0.2)), k) for k in range(50)]
    stream = bytearray()
    for f in frames:
        stream += bytes(rng.randrange(256) for _ in range(rng.randrange(0, 40)))
        stream += f
    parser = bp.FrameParser()
    got = []
    # Feed in random chunk sizes, as a serial port delivers them.
    i = 0
    while i < len(stream):
        n = rng.randrange(1, 30)
        got += parser.feed(bytes(stream[i:i + n]))
        i += n
    seqs = [x.seq for x in got if isinstance(x, bp.Frame)]
    assert seqs == list(range(50))


def test_every_single_bit_flip_of_a_frame_is_rejected() -> None:
    wire = bp.frame_message(bp.SetCurrents((0.3, 0.0, 0.6)), 7)
    for pos in range(1, len(wire) - 1):
        for bit in range(8):
            bad = bytearray(wire)
            bad[pos] ^= 1 << bit
            items = bp.FrameParser().feed(bytes(bad))
            assert not any(isinstance(x, bp.Frame) for x in items), (pos, bit)
            assert any(isinstance(x, bp.FrameError) for x in items)


def test_random_corruption_is_caught_by_crc_or_framing() -> None:
    rng = random.Random(4)
    wire = bp.frame_message(bp.SampleReply(1.0, bp.BoardFlags.READY, tuple(
        bp.ChannelReading(0.1 * k, 0.5 * k, 5.0 + k) for k in range(6))), 99)
    for _ in range(2000):
        bad = bytearray(wire)
        for _ in range(rng.randrange(1, 4)):
            bad[rng.randrange(1, len(wire) - 1)] = rng.randrange(1, 256)
        if bytes(bad) == wire:
            continue
        items = bp.FrameParser().feed(bytes(bad))
        assert not any(isinstance(x, bp.Frame) for x in items)


def test_parser_reports_bad_length_with_trusted_seq() -> None:
    payload = struct.pack('<BHH', bp.MsgType.SAMPLE, 321, 5) + b'\x01\x02'
    payload += struct.pack('<H', bp.crc16(payload))
    items = bp.FrameParser().feed(b'\x00' + bp.cobs_encode(payload) + b'\x00')
    assert items == [bp.FrameError(bp.ErrorCode.BAD_LENGTH, 321, bp.MsgType.SAMPLE,
                                   'len field 5 but 2 body bytes')]


def test_bad_crc_error_has_unknown_seq() -> None:
    wire = bytearray(bp.frame_message(bp.SampleRequest(), 5))
    wire[-2] ^= 0x01
    (item,) = bp.FrameParser().feed(bytes(wire))
    assert item.code == bp.ErrorCode.BAD_CRC and item.seq == bp.SEQ_UNKNOWN


def test_overlong_frame_is_dropped_and_parser_recovers() -> None:
    parser = bp.FrameParser()
    items = parser.feed(b'\x00' + b'\x55' * 5000)
    items += parser.feed(b'\x00' + bp.frame_message(bp.Keepalive(), 1))
    assert [type(x) for x in items] == [bp.FrameError, bp.Frame]
    assert items[0].code == bp.ErrorCode.BAD_FRAMING


def test_decode_rejects_unknown_type_and_wrong_body_size() -> None:
    with pytest.raises(bp.ProtocolError, match='unknown frame type 0x42') as info:
        bp.decode_message(bp.Frame(0x42, 1, b''))
    assert info.value.code == bp.ErrorCode.UNKNOWN_TYPE
    with pytest.raises(bp.ProtocolError, match='SET_CURRENTS body of 3 bytes') as info:
        bp.decode_message(bp.Frame(bp.MsgType.SET_CURRENTS, 1, b'\x01\x02\x03'))
    assert info.value.code == bp.ErrorCode.BAD_LENGTH
    with pytest.raises(bp.ProtocolError, match='SAMPLE body of 1 bytes'):
        bp.decode_message(bp.Frame(bp.MsgType.SAMPLE, 1, b'\x00'))


def test_seq_wraps_and_skips_the_reserved_value() -> None:
    assert bp.next_seq(0) == 1
    assert bp.next_seq(0xFFFE) == 0
    assert bp.next_seq(0xFFFD) == 0xFFFE
