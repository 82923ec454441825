"""Frame layers of the board protocol: CRC-16/CCITT-FALSE, COBS stuffing, frames and the
streaming parser, and the protocol's constants and code tables (see the package docstring).

Standard library only; never reads a clock.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass
from enum import IntEnum, IntFlag

PROTOCOL_VERSION = 1
CURRENT_LSB = 1.0e-4        # A per LSB (0.1 mA)
VOLTAGE_LSB = 1.0e-3        # V per LSB (1 mV)
RESISTANCE_LSB = 1.0e-6     # Ω per LSB (1 µΩ)
TIME_LSB = 1.0e-6           # s per LSB (1 µs)
RESISTANCE_INVALID = 0xFFFFFFFF
VOLTAGE_INVALID = 0xFFFF
SEQ_UNKNOWN = 0xFFFF        # seq of an error about a frame whose seq cannot be trusted
MAX_PAYLOAD = 1024          # bytes of payload (header + body + crc) a receiver accepts
MAX_CHANNELS = 32           # channels fit the 32-bit clamp mask
FIRMWARE_ID_LEN = 16
HEADER = struct.Struct('<BHH')
CRC_LEN = 2
_MAX_ENCODED = MAX_PAYLOAD + MAX_PAYLOAD // 254 + 2


class MsgType(IntEnum):
    """Frame types; a reply's type is the request's type with bit 7 set."""

    HELLO = 0x01
    SET_CURRENTS = 0x02
    SAMPLE = 0x03
    KEEPALIVE = 0x04
    STATUS = 0x05
    HELLO_ACK = 0x81
    SET_ACK = 0x82
    SAMPLE_REPLY = 0x83
    KEEPALIVE_ACK = 0x84
    STATUS_REPLY = 0x85
    ERROR = 0xFF


class ErrorCode(IntEnum):
    """Result and error codes (``result`` fields and ERROR frames)."""

    OK = 0
    BAD_CRC = 1          # frame decoded but its CRC does not match
    BAD_LENGTH = 2       # len field disagrees with the frame, or wrong body size for the type
    UNKNOWN_TYPE = 3     # type byte not in the table
    OVER_LIMIT = 4       # a requested current exceeded the channel limit: clamped, applied
    NOT_READY = 5        # command before a successful HELLO
    BAD_VERSION = 6      # HELLO asked for a protocol version the board does not speak
    BAD_VALUE = 7        # a field is out of range (e.g. watchdog period)
    BAD_FRAMING = 8      # COBS decoding failed or the frame is longer than MAX_PAYLOAD


class BoardFlags(IntFlag):
    """Board state bits (SAMPLE_REPLY and STATUS_REPLY)."""

    NONE = 0
    READY = 0x01             # a HELLO succeeded; commands are accepted
    WATCHDOG_TRIPPED = 0x02  # channels were zeroed by the watchdog since the last SET_CURRENTS
    CLAMPED = 0x04           # the last SET_CURRENTS was clamped to the limits


class ChannelFlags(IntFlag):
    """Per-channel state bits."""

    NONE = 0
    OPEN = 0x01       # open circuit: no current can flow (broken wire, connector off)
    CLAMPED = 0x02    # the commanded current was above the channel limit and was clamped
    NO_SENSE = 0x04   # current below the sensing threshold: resistance not measurable


class ProtocolError(ValueError):
    """A frame or message is malformed; ``code`` is the :class:`ErrorCode` a board reports."""

    def __init__(self, message: str, code: ErrorCode = ErrorCode.BAD_VALUE):
        super().__init__(message)
        self.code = ErrorCode(code)


# -- CRC and COBS -----------------------------------------------------------------------------

def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (poly 0x1021, init 0xFFFF, no reflection, xorout 0)."""
    return binascii.crc_hqx(data, 0xFFFF)


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing: the result contains no zero byte."""
    out = bytearray()
    block = bytearray()
    for byte in data:
        if byte == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
        else:
            block.append(byte)
            if len(block) == 254:
                out.append(255)
                out += block
                block.clear()
    out.append(len(block) + 1)
    out += block
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    """Inverse of :func:`cobs_encode`; raises :class:`ProtocolError` on invalid input."""
    out = bytearray()
    i = 0
    n = len(data)
    while i < n:
        code = data[i]
        if code == 0:
            raise ProtocolError(f'COBS: zero byte at offset {i}', ErrorCode.BAD_FRAMING)
        end = i + code
        if end > n:
            raise ProtocolError(f'COBS: block of {code!r} at offset {i} overruns {n} bytes',
                                ErrorCode.BAD_FRAMING)
        block = data[i + 1:end]
        if 0 in block:
            raise ProtocolError(f'COBS: zero byte inside block at offset {i}',
                                ErrorCode.BAD_FRAMING)
        out += block
        i = end
        if code != 255 and i < n:
            out.append(0)
    return bytes(out)


# -- frames -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Frame:
    """A received frame that passed framing, CRC and length checks."""

    type: int
    seq: int
    body: bytes


@dataclass(frozen=True)
class FrameError:
    """A chunk between delimiters that is not a valid frame.

    ``seq`` is the header's seq when it could be trusted (CRC good), else :data:`SEQ_UNKNOWN`;
    ``type`` likewise, else 0.
    """

    code: ErrorCode
    seq: int = SEQ_UNKNOWN
    type: int = 0
    detail: str = ''


def encode_frame(msg_type: int, seq: int, body: bytes = b'') -> bytes:
    """The bytes on the wire for one frame: ``00 COBS(type seq len body crc) 00``.

    Raises
    ------
    ProtocolError
        If ``msg_type`` or ``seq`` is out of range or the frame would exceed MAX_PAYLOAD.
    """
    if not 0 <= int(msg_type) <= 0xFF:
        raise ProtocolError(f'frame type must be 0..255, got {msg_type!r}')
    if not 0 <= int(seq) <= 0xFFFF:
        raise ProtocolError(f'seq must be 0..65535, got {seq!r}')
    if HEADER.size + len(body) + CRC_LEN > MAX_PAYLOAD:
        raise ProtocolError(f'body of {len(body)!r} bytes exceeds MAX_PAYLOAD {MAX_PAYLOAD}',
                            ErrorCode.BAD_LENGTH)
    payload = HEADER.pack(int(msg_type), int(seq), len(body)) + bytes(body)
    payload += struct.pack('<H', crc16(payload))
    return b'\x00' + cobs_encode(payload) + b'\x00'


def _parse_chunk(chunk: bytes) -> Frame | FrameError:
    try:
        payload = cobs_decode(chunk)
    except ProtocolError as exc:
        return FrameError(ErrorCode.BAD_FRAMING, detail=str(exc))
    if len(payload) < HEADER.size + CRC_LEN:
        return FrameError(ErrorCode.BAD_LENGTH, detail=f'{len(payload)} payload bytes')
    (crc,) = struct.unpack_from('<H', payload, len(payload) - CRC_LEN)
    if crc16(payload[:-CRC_LEN]) != crc:
        return FrameError(ErrorCode.BAD_CRC, detail=f'crc 0x{crc:04X}')
    msg_type, seq, length = HEADER.unpack_from(payload)
    body = payload[HEADER.size:-CRC_LEN]
    if length != len(body):
        return FrameError(ErrorCode.BAD_LENGTH, seq, msg_type,
                          f'len field {length} but {len(body)} body bytes')
    return Frame(msg_type, seq, bytes(body))


class FrameParser:
    """Streaming receiver: feed it bytes as they arrive, get frames and errors back.

    It never raises on any input, keeps at most MAX_PAYLOAD (+ stuffing) bytes buffered, and is
    back in synchronisation at the first 0x00 after any garbage. Empty chunks (two adjacent
    delimiters) are not errors. Counters of what was seen are kept in :attr:`counters`.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._overflow = False
        self.counters: dict[str, int] = {'frames': 0, 'errors': 0, 'bytes': 0}

    def reset(self) -> None:
        """Forget a partially received frame."""
        self._buf.clear()
        self._overflow = False

    def feed(self, data: bytes) -> list[Frame | FrameError]:
        """Consume ``data``; return the frames and errors completed by it, in order."""
        out: list[Frame | FrameError] = []
        self.counters['bytes'] += len(data)
        start = 0
        while True:
            end = data.find(b'\x00', start)
            if end < 0:
                self._append(data[start:])
                break
            self._append(data[start:end])
            if self._overflow:
                out.append(FrameError(ErrorCode.BAD_FRAMING,
                                      detail=f'frame longer than {_MAX_ENCODED} bytes'))
            elif self._buf:
                out.append(_parse_chunk(bytes(self._buf)))
            self.reset()
            start = end + 1
        for item in out:
            self.counters['frames' if isinstance(item, Frame) else 'errors'] += 1
        return out

    def _append(self, part: bytes) -> None:
        if self._overflow or not part:
            return
        if len(self._buf) + len(part) > _MAX_ENCODED:
            self._overflow = True
            self._buf.clear()
            return
        self._buf += part


def next_seq(seq: int) -> int:
    """The sequence number after ``seq``: 0..65534 cyclically (0xFFFF is reserved)."""
    return (int(seq) + 1) % SEQ_UNKNOWN


# -- fixed point ------------------------------------------------------------------------------
