"""Messages of the board protocol: fixed-point units, one dataclass per message type, and
their bodies' encoding and decoding (see the package docstring).

Standard library only; never reads a clock.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from typing import Sequence, Union

from .framing import (CURRENT_LSB, FIRMWARE_ID_LEN, MAX_CHANNELS, PROTOCOL_VERSION,
                      RESISTANCE_INVALID, RESISTANCE_LSB, TIME_LSB, VOLTAGE_INVALID,
                      VOLTAGE_LSB, BoardFlags, ChannelFlags, ErrorCode, Frame, MsgType,
                      ProtocolError, encode_frame)


def amps_to_units(current: float) -> int:
    """Current [A] to 0.1 mA units (rounded to nearest); raises on NaN, negative, too large."""
    value = float(current)
    if not math.isfinite(value) or value < 0.0:
        raise ProtocolError(f'current must be finite and >= 0 A, got {current!r}')
    units = int(round(value / CURRENT_LSB))
    if units > 0xFFFF:
        raise ProtocolError(f'current {current!r} A exceeds the u16 range '
                            f'({0xFFFF * CURRENT_LSB:.4f} A)')
    return units


def units_to_amps(units: int) -> float:
    """0.1 mA units to current [A]."""
    return int(units) * CURRENT_LSB


def _volts_to_units(voltage: float) -> int:
    if not math.isfinite(voltage):
        return VOLTAGE_INVALID
    return min(max(int(round(voltage / VOLTAGE_LSB)), 0), VOLTAGE_INVALID - 1)


def _ohms_to_units(resistance: float) -> int:
    if not math.isfinite(resistance) or resistance < 0.0:
        return RESISTANCE_INVALID
    return min(int(round(resistance / RESISTANCE_LSB)), RESISTANCE_INVALID - 1)


def _measured_amps_to_units(current: float) -> int:
    if not math.isfinite(current):
        return 0
    return min(max(int(round(current / CURRENT_LSB)), 0), 0xFFFF)


# -- messages ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Hello:
    """HELLO (host -> board): protocol version and watchdog period [ms] (0: board default)."""

    version: int = PROTOCOL_VERSION
    watchdog_ms: int = 0


@dataclass(frozen=True)
class HelloAck:
    """HELLO_ACK (board -> host): capabilities.

    ``limits`` are the per-channel current limits [A] (0.1 mA resolution); ``watchdog_ms`` the
    watchdog period in force [ms]; ``adc_bits`` the resolution of the board's ADCs.
    """

    result: ErrorCode
    version: int
    adc_bits: int
    watchdog_ms: int
    firmware: str
    limits: tuple[float, ...]

    @property
    def channel_count(self) -> int:
        """Number of current-source channels."""
        return len(self.limits)


@dataclass(frozen=True)
class SetCurrents:
    """SET_CURRENTS (host -> board): current [A] of every channel, feeds the watchdog."""

    currents: tuple[float, ...]


@dataclass(frozen=True)
class SetAck:
    """SET_ACK (board -> host): currents applied [A] after clamping; ``clamped`` channel mask."""

    result: ErrorCode
    clamped: int
    applied: tuple[float, ...]


@dataclass(frozen=True)
class SampleRequest:
    """SAMPLE (host -> board): read every channel now."""


@dataclass(frozen=True)
class ChannelReading:
    """One channel of a SAMPLE_REPLY: current [A], voltage [V], resistance [Ω] (NaN: none)."""

    current: float
    voltage: float
    resistance: float
    flags: ChannelFlags = ChannelFlags.NONE


@dataclass(frozen=True)
class SampleReply:
    """SAMPLE_REPLY (board -> host): board time [s], board flags and every channel."""

    time: float
    flags: BoardFlags
    channels: tuple[ChannelReading, ...]


@dataclass(frozen=True)
class Keepalive:
    """KEEPALIVE (host -> board): feeds the watchdog without changing currents."""


@dataclass(frozen=True)
class KeepaliveAck:
    """KEEPALIVE_ACK (board -> host)."""

    result: ErrorCode


@dataclass(frozen=True)
class StatusRequest:
    """STATUS (host -> board)."""


STATUS_COUNTERS = ('rx_frames', 'bad_crc', 'bad_length', 'unknown_type', 'bad_framing',
                   'clamps', 'watchdog_trips', 'duplicates')


@dataclass(frozen=True)
class StatusReply:
    """STATUS_REPLY (board -> host): state, watchdog period [ms], uptime [s], counters."""

    flags: BoardFlags
    watchdog_ms: int
    uptime: float
    counters: dict[str, int] = field(default_factory=dict)
    channel_flags: tuple[ChannelFlags, ...] = ()


@dataclass(frozen=True)
class ErrorReply:
    """ERROR (board -> host): ``code``, the offending frame's type (0: unknown), a detail word."""

    code: ErrorCode
    offending_type: int = 0
    detail: int = 0


Message = Union[Hello, HelloAck, SetCurrents, SetAck, SampleRequest, SampleReply, Keepalive,
                KeepaliveAck, StatusRequest, StatusReply, ErrorReply]

_HELLO = struct.Struct('<BH')
_HELLO_ACK = struct.Struct(f'<BBBBH{FIRMWARE_ID_LEN}s')
_SET_ACK = struct.Struct('<BI')
_SAMPLE_HEAD = struct.Struct('<QB')
_SAMPLE_CH = struct.Struct('<HHIB')
_STATUS_HEAD = struct.Struct(f'<BHQ{len(STATUS_COUNTERS)}I')
_ERROR = struct.Struct('<BBH')


def _check_channels(n: int) -> None:
    if not 1 <= n <= MAX_CHANNELS:
        raise ProtocolError(f'channel count must be 1..{MAX_CHANNELS}, got {n!r}')


def encode_message(msg: Message) -> tuple[int, bytes]:
    """``(type, body)`` of ``msg``; pass them to :func:`encode_frame` with a seq.

    Raises
    ------
    ProtocolError
        If a field does not fit its wire format (the message names it).
    """
    if isinstance(msg, Hello):
        if not 0 <= msg.watchdog_ms <= 0xFFFF:
            raise ProtocolError(f'watchdog_ms must be 0..65535, got {msg.watchdog_ms!r}')
        return MsgType.HELLO, _HELLO.pack(msg.version, msg.watchdog_ms)
    if isinstance(msg, HelloAck):
        _check_channels(len(msg.limits))
        fw = msg.firmware.encode('ascii', 'replace')[:FIRMWARE_ID_LEN]
        body = _HELLO_ACK.pack(int(msg.result), msg.version, len(msg.limits), msg.adc_bits,
                               msg.watchdog_ms, fw)
        body += struct.pack(f'<{len(msg.limits)}H', *(amps_to_units(a) for a in msg.limits))
        return MsgType.HELLO_ACK, body
    if isinstance(msg, SetCurrents):
        _check_channels(len(msg.currents))
        units = [amps_to_units(a) for a in msg.currents]
        return MsgType.SET_CURRENTS, struct.pack(f'<{len(units)}H', *units)
    if isinstance(msg, SetAck):
        _check_channels(len(msg.applied))
        body = _SET_ACK.pack(int(msg.result), msg.clamped)
        body += struct.pack(f'<{len(msg.applied)}H', *(amps_to_units(a) for a in msg.applied))
        return MsgType.SET_ACK, body
    if isinstance(msg, SampleRequest):
        return MsgType.SAMPLE, b''
    if isinstance(msg, SampleReply):
        _check_channels(len(msg.channels))
        body = bytearray(_SAMPLE_HEAD.pack(max(int(round(msg.time / TIME_LSB)), 0),
                                           int(msg.flags)))
        for ch in msg.channels:
            body += _SAMPLE_CH.pack(_measured_amps_to_units(ch.current),
                                    _volts_to_units(ch.voltage),
                                    _ohms_to_units(ch.resistance), int(ch.flags))
        return MsgType.SAMPLE_REPLY, bytes(body)
    if isinstance(msg, Keepalive):
        return MsgType.KEEPALIVE, b''
    if isinstance(msg, KeepaliveAck):
        return MsgType.KEEPALIVE_ACK, bytes([int(msg.result)])
    if isinstance(msg, StatusRequest):
        return MsgType.STATUS, b''
    if isinstance(msg, StatusReply):
        counts = [min(int(msg.counters.get(k, 0)), 0xFFFFFFFF) for k in STATUS_COUNTERS]
        body = _STATUS_HEAD.pack(int(msg.flags), msg.watchdog_ms,
                                 max(int(round(msg.uptime / TIME_LSB)), 0), *counts)
        body += bytes(int(f) for f in msg.channel_flags)
        return MsgType.STATUS_REPLY, body
    if isinstance(msg, ErrorReply):
        return MsgType.ERROR, _ERROR.pack(int(msg.code), msg.offending_type & 0xFF,
                                          msg.detail & 0xFFFF)
    raise ProtocolError(f'not a protocol message: {msg!r}')


def _bad_length(kind: MsgType, got: int, want: str) -> ProtocolError:
    return ProtocolError(f'{kind.name} body of {got!r} bytes, expected {want}',
                         ErrorCode.BAD_LENGTH)


def _code(value: int) -> ErrorCode:
    try:
        return ErrorCode(value)
    except ValueError:
        raise ProtocolError(f'unknown result code {value!r}') from None


def _per_channel(kind: MsgType, body: bytes, head: int, size: int) -> int:
    rest = len(body) - head
    if rest < size or rest % size:
        raise _bad_length(kind, len(body), f'{head} + {size} x channels')
    n = rest // size
    if n > MAX_CHANNELS:
        raise _bad_length(kind, len(body), f'at most {MAX_CHANNELS} channels')
    return n


def decode_message(frame: Frame) -> Message:
    """The message carried by ``frame``.

    Channel counts are inferred from the body size. Raises :class:`ProtocolError` with code
    UNKNOWN_TYPE or BAD_LENGTH (or BAD_VALUE for an unknown result code).
    """
    try:
        kind = MsgType(frame.type)
    except ValueError:
        raise ProtocolError(f'unknown frame type 0x{frame.type:02X}',
                            ErrorCode.UNKNOWN_TYPE) from None
    body = frame.body
    empty = {MsgType.SAMPLE: SampleRequest, MsgType.KEEPALIVE: Keepalive,
             MsgType.STATUS: StatusRequest}
    if kind in empty:
        if body:
            raise _bad_length(kind, len(body), '0')
        return empty[kind]()
    if kind == MsgType.HELLO:
        if len(body) != _HELLO.size:
            raise _bad_length(kind, len(body), str(_HELLO.size))
        return Hello(*_HELLO.unpack(body))
    if kind == MsgType.HELLO_ACK:
        if len(body) < _HELLO_ACK.size:
            raise _bad_length(kind, len(body), f'>= {_HELLO_ACK.size}')
        result, version, n, adc_bits, wd, fw = _HELLO_ACK.unpack_from(body)
        if n < 1 or n > MAX_CHANNELS or len(body) != _HELLO_ACK.size + 2 * n:
            raise _bad_length(kind, len(body), f'{_HELLO_ACK.size} + 2 x {n} channels')
        limits = struct.unpack_from(f'<{n}H', body, _HELLO_ACK.size)
        return HelloAck(_code(result), version, adc_bits, wd,
                        fw.rstrip(b'\x00').decode('ascii', 'replace'),
                        tuple(units_to_amps(u) for u in limits))
    if kind == MsgType.SET_CURRENTS:
        n = _per_channel(kind, body, 0, 2)
        return SetCurrents(tuple(units_to_amps(u) for u in struct.unpack(f'<{n}H', body)))
    if kind == MsgType.SET_ACK:
        n = _per_channel(kind, body, _SET_ACK.size, 2)
        result, mask = _SET_ACK.unpack_from(body)
        applied = struct.unpack_from(f'<{n}H', body, _SET_ACK.size)
        return SetAck(_code(result), mask, tuple(units_to_amps(u) for u in applied))
    if kind == MsgType.SAMPLE_REPLY:
        n = _per_channel(kind, body, _SAMPLE_HEAD.size, _SAMPLE_CH.size)
        t_us, flags = _SAMPLE_HEAD.unpack_from(body)
        channels = []
        for k in range(n):
            i, v, r, f = _SAMPLE_CH.unpack_from(body, _SAMPLE_HEAD.size + k * _SAMPLE_CH.size)
            channels.append(ChannelReading(
                units_to_amps(i),
                math.nan if v == VOLTAGE_INVALID else v * VOLTAGE_LSB,
                math.nan if r == RESISTANCE_INVALID else r * RESISTANCE_LSB,
                ChannelFlags(f & 0x07)))
        return SampleReply(t_us * TIME_LSB, BoardFlags(flags & 0x07), tuple(channels))
    if kind == MsgType.KEEPALIVE_ACK:
        if len(body) != 1:
            raise _bad_length(kind, len(body), '1')
        return KeepaliveAck(_code(body[0]))
    if kind == MsgType.STATUS_REPLY:
        if len(body) < _STATUS_HEAD.size or len(body) > _STATUS_HEAD.size + MAX_CHANNELS:
            raise _bad_length(kind, len(body), f'{_STATUS_HEAD.size} + channels')
        flags, wd, up, *counts = _STATUS_HEAD.unpack_from(body)
        return StatusReply(BoardFlags(flags & 0x07), wd, up * TIME_LSB,
                           dict(zip(STATUS_COUNTERS, counts)),
                           tuple(ChannelFlags(b & 0x07) for b in body[_STATUS_HEAD.size:]))
    if len(body) != _ERROR.size:          # MsgType.ERROR
        raise _bad_length(kind, len(body), str(_ERROR.size))
    code, offending, detail = _ERROR.unpack(body)
    return ErrorReply(_code(code), offending, detail)


def frame_message(msg: Message, seq: int) -> bytes:
    """Shorthand: the wire bytes of ``msg`` with sequence number ``seq``."""
    msg_type, body = encode_message(msg)
    return encode_frame(msg_type, seq, body)


def parse_limits(limits: Sequence[float]) -> tuple[float, ...]:
    """Limits [A] as the board reports them: rounded to the 0.1 mA LSB."""
    return tuple(units_to_amps(amps_to_units(a)) for a in limits)
