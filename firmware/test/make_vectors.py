"""Write the protocol's shared test vectors from the reference codec and board emulator.

    python firmware/test/make_vectors.py     (from the workspace, with install/ sourced)

Writes ``src/sma_sim_hw/test/vectors/codec.txt`` (CRC, COBS and frame vectors) and
``board_session.txt`` (a scripted host session against :class:`BoardCore`: every request of
protocol version 1, the error replies, the handshake and the watchdog, with the exact reply
bytes). The Python codec tests and the firmware's host unit tests both read these files; the
Python tests also replay the session against BoardCore, so a stale file fails there.

Line formats (hex without spaces, ``-`` for empty)::

    crc   DATA CRC16
    cobs  RAW ENCODED
    frame TYPE SEQ BODY WIRE
    board CHANNELS WATCHDOG_MS ADC_BITS FIRMWARE_ID LIMIT,LIMIT,...   (limits in 0.1 mA)
    at    TIME_US REQUEST_BYTES REPLY_BYTES                            (replies concatenated)
"""

from __future__ import annotations

import importlib.util
import struct
from pathlib import Path

from sma_hardware_interface import board_protocol as bp
from sma_sim_hw.virtual_board import BoardCore

OUT = Path(__file__).resolve().parents[2] / 'src' / 'sma_sim_hw' / 'test' / 'vectors'
# the wires of the session (no current, no sensing): the double the codec tests replay it with
_spec = importlib.util.spec_from_file_location('test_board_protocol',
                                               OUT.parent / 'test_board_protocol.py')
_tests = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_tests)


def _hex(data: bytes) -> str:
    return data.hex() if data else '-'


def codec_lines() -> list[str]:
    lines = ['# CRC-16/CCITT-FALSE: data crc']
    for data in (b'', b'123456789', bytes(range(256)),
                 bytes.fromhex('0207000600b80b00007017')):
        lines.append(f'crc {_hex(data)} {bp.crc16(data):04x}')
    lines.append('# COBS: raw encoded')
    for raw in (b'\x00', b'\x00\x00', bytes.fromhex('11220033'), bytes.fromhex('11223344'),
                bytes.fromhex('11000000'), bytes(range(1, 255)), bytes(range(1, 256)),
                bytes(range(0, 256)), b'\x01' * 508 + b'\x00\x02'):
        lines.append(f'cobs {_hex(raw)} {_hex(bp.cobs_encode(raw))}')
    lines.append('# frames: type seq body wire (the PROTOCOL.md examples first)')
    frames = [(bp.SetCurrents((0.3, 0.0, 0.6)), 7), (bp.Hello(1, 200), 1),
              (bp.SampleRequest(), 3), (bp.ErrorReply(bp.ErrorCode.BAD_CRC), 0xFFFF),
              (bp.SetAck(bp.ErrorCode.OVER_LIMIT, 0b100, (0.3, 0.0, 0.6)), 8),
              (bp.Keepalive(), 65534), (bp.StatusRequest(), 0)]
    for msg, seq in frames:
        t, body = bp.encode_message(msg)
        wire = bp.encode_frame(t, seq, body)
        lines.append(f'frame {int(t):02x} {seq} {_hex(body)} {_hex(wire)}')
    return lines


def session_lines() -> list[str]:
    limits = (0.6, 0.6, 0.6)
    core = BoardCore(_tests._QuietWires(3), limits, watchdog_ms=200, adc_bits=10,
                     firmware='sma-avr-1.0')
    fm = bp.frame_message
    crc_bad = bytearray(fm(bp.SampleRequest(), 9))
    crc_bad[-2] ^= 0x40
    short = b'\x00' + bp.cobs_encode(b'\x03\x01\x00') + b'\x00'
    payload = struct.pack('<BHH', 3, 12, 1) + b'\x00'      # len 1, but no body
    len_bad = b'\x00' + bp.cobs_encode(payload + struct.pack('<H', bp.crc16(payload))) + b'\x00'
    set_frame = fm(bp.SetCurrents((0.3, 0.0, 0.6)), 2)
    half = len(set_frame) // 2
    steps = [
        (1000, fm(bp.SampleRequest(), 0)),
        (2000, fm(bp.SetCurrents((0.1, 0.0, 0.0)), 0)),
        (3000, fm(bp.Keepalive(), 0)),
        (4000, fm(bp.StatusRequest(), 0)),
        (5000, fm(bp.Hello(2, 100), 1)),
        (6000, fm(bp.Hello(1, 5), 1)),
        (7000, fm(bp.Hello(1, 60001), 1)),
        (8000, fm(bp.Hello(1, 100), 1)),
        (9000, set_frame),
        (10000, set_frame),                                  # retransmission: from the cache
        (11000, fm(bp.SetCurrents((0.9, 0.6, 0.0)), 3)),
        (12000, fm(bp.SetCurrents((0.1, 0.1)), 4)),
        (13000, bp.encode_frame(bp.MsgType.SET_CURRENTS, 5, b'\x10\x00\x20')),
        (14000, bp.encode_frame(bp.MsgType.SET_CURRENTS, 6, b'')),
        (15000, bp.encode_frame(bp.MsgType.SAMPLE, 7, b'\x01')),
        (16000, bp.encode_frame(bp.MsgType.HELLO, 8, b'\x01\x64')),
        (17000, bp.encode_frame(0x07, 9, b'\x01\x02')),
        (18000, bytes(crc_bad)),
        (19000, b'\x00\x05\x11\x22\x00'),
        (20000, short),
        (21000, len_bad),
        (22000, b'\x00' + b'\x41' * 1100 + b'\x00'),
        (23000, b'\x13\x37' + fm(bp.Keepalive(), 10)),
        (24000, b'\x00\x00\x00'),
        (25000, fm(bp.SetCurrents((0.2, 0.0, 0.05)), 11)),
        (26000, set_frame[:half]),
        (27000, set_frame[half:]),                           # the same frame, split in two
        (28000, fm(bp.SampleRequest(), 12)),
        (29000, fm(bp.StatusRequest(), 13)),
        (100000, fm(bp.Keepalive(), 14)),
        (199000, fm(bp.SampleRequest(), 15)),                # 99 ms after the last feed
        (202000, fm(bp.SampleRequest(), 16)),                # 102 ms: tripped
        (203000, fm(bp.Keepalive(), 17)),                    # channels stay at zero
        (204000, fm(bp.StatusRequest(), 18)),
        (205000, fm(bp.SetCurrents((0.0, 0.25, 0.0)), 19)),
        (206000, fm(bp.StatusRequest(), 20)),
        (207000, fm(bp.Hello(1, 0), 21)),                   # default watchdog, channels zero
        (208000, fm(bp.SetCurrents((0.0, 0.25, 0.0)), 19)),  # a seq the cache no longer has
        (209000, fm(bp.StatusRequest(), 22)),
        (700000, fm(bp.StatusRequest(), 23)),
    ]
    lim = ','.join(str(bp.amps_to_units(a)) for a in limits)
    lines = ['# a host session: at time_us request reply', f'board 3 200 10 sma-avr-1.0 {lim}']
    for t_us, data in steps:
        now = t_us * 1e-6
        core.advance(now)
        out = b''.join(core.receive(data, now))
        lines.append(f'at {t_us} {_hex(data)} {_hex(out)}')
    return lines


def main() -> None:
    (OUT / 'codec.txt').write_text('\n'.join(codec_lines()) + '\n')
    (OUT / 'board_session.txt').write_text('\n'.join(session_lines()) + '\n')
    print(f'wrote {OUT}/codec.txt and board_session.txt')


if __name__ == '__main__':
    main()
