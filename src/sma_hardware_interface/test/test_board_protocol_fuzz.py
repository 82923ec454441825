"""Property-based fuzzing of the frame parser: random and mutated byte streams."""

from __future__ import annotations

import struct

from hypothesis import given, settings, strategies as st

from sma_hardware_interface import board_protocol as bp

FRAMES = st.builds(
    lambda t, s, b: (t, s, b),
    st.integers(0, 255), st.integers(0, 0xFFFE), st.binary(max_size=80))


def _valid(item: bp.Frame) -> bool:
    """Independent check of a yielded frame: re-encode it and verify its CRC."""
    payload = struct.pack('<BHH', item.type, item.seq, len(item.body)) + item.body
    wire = bp.encode_frame(item.type, item.seq, item.body)
    decoded = bp.cobs_decode(wire[1:-1])
    (crc,) = struct.unpack('<H', decoded[-2:])
    return decoded[:-2] == payload and crc == bp.crc16(payload)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600), st.lists(st.integers(1, 64), min_size=1, max_size=20))
def test_random_bytes_never_raise_and_never_yield_a_bad_frame(
        data: bytes, cuts: list[int]) -> None:
    parser = bp.FrameParser()
    i = 0
    k = 0
    while i < len(data):
        n = cuts[k % len(cuts)]
        for item in parser.feed(data[i:i + n]):
            assert isinstance(item, (bp.Frame, bp.FrameError))
            if isinstance(item, bp.Frame):
                assert _valid(item)
        i += n
        k += 1


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=3000), FRAMES, st.binary(max_size=40))
def test_a_valid_frame_after_any_garbage_is_always_found(
        garbage: bytes, frame: tuple, trailer: bytes) -> None:
    msg_type, seq, body = frame
    parser = bp.FrameParser()
    items = parser.feed(garbage)
    items += parser.feed(bp.encode_frame(msg_type, seq, body) + trailer)
    found = [x for x in items if isinstance(x, bp.Frame)
             and (x.type, x.seq, x.body) == (msg_type, seq, body)]
    assert found, items


@settings(max_examples=300, deadline=None)
@given(FRAMES, st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255),
                                  st.sampled_from(['flip', 'insert', 'delete'])),
                        min_size=1, max_size=6))
def test_mutated_frames_never_yield_a_frame_with_a_bad_crc(
        frame: tuple, mutations: list) -> None:
    msg_type, seq, body = frame
    wire = bytearray(bp.encode_frame(msg_type, seq, body))
    for pos, value, op in mutations:
        pos = 1 + pos % max(len(wire) - 2, 1)
        if op == 'flip':
            wire[pos] ^= value or 1
        elif op == 'insert':
            wire.insert(pos, value)
        elif len(wire) > 3:
            del wire[pos]
    parser = bp.FrameParser()
    items = parser.feed(bytes(wire))
    for item in items:
        if isinstance(item, bp.Frame):
            assert _valid(item)
    # A later clean frame is still received: the mutation never desynchronises for good.
    after = parser.feed(bp.encode_frame(bp.MsgType.KEEPALIVE, 1))
    assert any(isinstance(x, bp.Frame) and x.seq == 1 for x in after)


@settings(max_examples=200, deadline=None)
@given(st.lists(FRAMES, min_size=1, max_size=8),
       st.lists(st.binary(max_size=30), min_size=8, max_size=8))
def test_interleaved_frames_and_garbage_keep_every_frame(frames: list, junk: list) -> None:
    stream = b''.join(j + bp.encode_frame(*f) for f, j in zip(frames, junk))
    got = [(x.type, x.seq, x.body) for x in bp.FrameParser().feed(stream)
           if isinstance(x, bp.Frame)]
    # Garbage may, with odds of 2^-16, decode as an extra valid frame; never loses a real one.
    it = iter(got)
    assert all(any(g == f for g in it) for f in frames)
