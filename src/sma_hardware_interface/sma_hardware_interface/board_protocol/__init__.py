"""Codec of the serial current-source board's byte protocol (the single source of truth).

The board's contract, owned by neither side: the board emulator (:mod:`sma_sim_hw.virtual_board`),
the reference firmware's host tests and the driver's serial backend
(:mod:`sma_driver.backends.serial`) encode and decode frames with this package only. The
protocol is specified byte by byte in ``src/sma_hardware_interface/PROTOCOL.md``; this docstring
is a summary. :mod:`.framing` holds the frame layers (CRC, COBS, the streaming parser),
:mod:`.messages` the message types and their bodies.

Frame layers
------------
* **Payload** (before stuffing), little-endian::

      type u8 | seq u16 | len u16 | body (len bytes) | crc u16

  ``crc`` is CRC-16/CCITT-FALSE (polynomial 0x1021, initial value 0xFFFF, not reflected, no
  final XOR; check value ``crc16(b'123456789') == 0x29B1``) over ``type .. body``.
* **Wire**: ``0x00 | COBS(payload) | 0x00``. Consistent Overhead Byte Stuffing removes every
  zero byte from the payload, so 0x00 is a frame delimiter that can never occur inside a frame.
  A receiver that lost synchronisation (garbage, a dropped byte) is back in step at the next
  0x00; because every frame also *starts* with a delimiter, garbage before a frame never spoils
  it. Overhead is 2 delimiters plus 1 byte per 254 payload bytes, independent of content.

Units (fixed point): current 0.1 mA per LSB (u16), voltage 1 mV per LSB (u16), resistance
1 µΩ per LSB (u32, 0xFFFFFFFF = not measurable), board time 1 µs per LSB (u64), watchdog 1 ms
per LSB (u16).

This module imports only the standard library; it never reads a clock.
"""

from __future__ import annotations

from .framing import (CRC_LEN, CURRENT_LSB, FIRMWARE_ID_LEN, HEADER, MAX_CHANNELS,
                      MAX_PAYLOAD, PROTOCOL_VERSION, RESISTANCE_INVALID, RESISTANCE_LSB,
                      SEQ_UNKNOWN, TIME_LSB, VOLTAGE_INVALID, VOLTAGE_LSB, BoardFlags,
                      ChannelFlags, ErrorCode, Frame, FrameError, FrameParser, MsgType,
                      ProtocolError, cobs_decode, cobs_encode, crc16, encode_frame, next_seq)
from .messages import (STATUS_COUNTERS, ChannelReading, ErrorReply, Hello, HelloAck,
                       Keepalive, KeepaliveAck, Message, SampleReply, SampleRequest, SetAck,
                       SetCurrents, StatusReply, StatusRequest, amps_to_units, decode_message,
                       encode_message, frame_message, parse_limits, units_to_amps)

__all__ = [
    'PROTOCOL_VERSION', 'CURRENT_LSB', 'VOLTAGE_LSB', 'RESISTANCE_LSB', 'TIME_LSB',
    'RESISTANCE_INVALID', 'VOLTAGE_INVALID', 'SEQ_UNKNOWN', 'MAX_PAYLOAD', 'MAX_CHANNELS',
    'FIRMWARE_ID_LEN', 'HEADER', 'CRC_LEN', 'MsgType', 'ErrorCode', 'BoardFlags', 'ChannelFlags',
    'ProtocolError', 'crc16', 'cobs_encode', 'cobs_decode', 'encode_frame', 'Frame',
    'FrameError', 'FrameParser', 'Hello', 'HelloAck', 'SetCurrents', 'SetAck', 'SampleRequest',
    'ChannelReading', 'SampleReply', 'Keepalive', 'KeepaliveAck', 'StatusRequest',
    'StatusReply', 'ErrorReply', 'Message', 'encode_message', 'decode_message',
    'amps_to_units', 'units_to_amps', 'next_seq', 'frame_message', 'parse_limits',
    'STATUS_COUNTERS',
]
