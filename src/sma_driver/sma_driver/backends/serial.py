"""Serial backend: the SMA current-source board over pyserial.

The byte protocol (COBS framing, CRC-16/CCITT-FALSE, sequence numbers, handshake, watchdog) is
specified in ``src/sma_hardware_interface/PROTOCOL.md`` and implemented by the shared codec
:mod:`sma_hardware_interface.board_protocol`; the same codec runs in the board emulator
(``python -m sma_sim_hw.virtual_board``), against which this backend is tested.

Every request waits for the reply that echoes its sequence number; replies with another seq
(late or duplicated) are discarded and counted. A request that gets no valid reply within
``timeout`` is retransmitted with the *same* seq, so the board answers it from its reply cache
instead of executing it twice. A board that lost its handshake (power cycle) is greeted again.
If the port fails (device gone), the port is closed, :class:`BackendError` is raised and the
next call (at most every ``reconnect_interval``) or :meth:`SerialBackend.open` reconnects. A
reconnected board starts with every channel at zero: :meth:`SerialBackend.open` leaves it so;
a reconnect made by a call re-applies the last commanded currents (they passed the driver's
safety checks, and the board's watchdog still guards them). A board watchdog trip seen in a
SAMPLE reply (the host was late, e.g. a stalled process) is recovered the same way: the last
command goes out again and ``health()`` warns for ``TRIP_REPORT_TIME`` afterwards.
"""

from __future__ import annotations

import math
import os
import select
import threading
import time
from collections import deque
from typing import Any, Callable, TypeVar

import numpy as np
import serial
from numpy.typing import NDArray
from sma_hardware_interface import (BackendError, CommandRejected, Health, HealthLevel, Sample,
                                    board_protocol as bp)

__all__ = ['SerialBackend', 'BoardMismatch']

T = TypeVar('T')

TRIP_REPORT_TIME = 5.0      # s health() warns after a recovered board watchdog trip


class BoardMismatch(BackendError):
    """The board's capabilities do not match the robot description (or its protocol)."""


class _NotReady(BackendError):
    """The board answered NOT_READY: it was reset and needs a HELLO."""


class SerialBackend:
    """The serial current-source board (see the module docstring).

    Parameters
    ----------
    description : RobotDescription
        The robot; its wires are the board's channels in order, and the board's channel
        count and per-channel limits [A] must equal the wires' ``max_current``.
    port : str
        Serial device (or the emulator's symlink), e.g. ``/dev/ttyACM0``.
    baudrate : int
        Line rate [bit/s] (ignored by a pty and by USB CDC boards).
    timeout : float
        Time [s] to wait for each reply before retransmitting.
    retries : int
        Retransmissions of a request before giving up with :class:`BackendError`.
    open_timeout : float
        Time [s] to wait for the handshake reply when opening (HELLO is resent every
        ``timeout``), so :meth:`open` fails within about this long on a silent board.
    watchdog_ms : int
        Board watchdog period [ms] requested in the handshake: the board zeroes every channel
        when no SET_CURRENTS or KEEPALIVE arrives for this long. :meth:`sample` sends a
        KEEPALIVE when no command was sent for a third of it.
    reconnect_interval : float
        Minimum time [s] between automatic reconnection attempts made by calls on a broken
        link (explicit :meth:`open` always tries).
    """

    def __init__(self, description: Any, port: str, baudrate: int = 1_000_000,
                 timeout: float = 0.05, retries: int = 3, open_timeout: float = 0.5,
                 watchdog_ms: int = 200, reconnect_interval: float = 0.1):
        if not isinstance(port, str) or not port:
            raise ValueError(f'port must be a non-empty device path, got {port!r}')
        if isinstance(baudrate, bool) or not isinstance(baudrate, int) or baudrate <= 0:
            raise ValueError(f'baudrate must be a positive integer, got {baudrate!r}')
        for name, value in (('timeout', timeout), ('open_timeout', open_timeout),
                            ('reconnect_interval', reconnect_interval)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a positive number of seconds, got {value!r}')
        if not isinstance(retries, int) or retries < 0:
            raise ValueError(f'retries must be an integer >= 0, got {retries!r}')
        if not isinstance(watchdog_ms, int) or not 10 <= watchdog_ms <= 60_000:
            raise ValueError(f'watchdog_ms must be an integer in 10..60000, got {watchdog_ms!r}')
        self.description = description
        self.port = port
        self.baudrate = baudrate
        self.timeout = float(timeout)
        self.retries = retries
        self.open_timeout = float(open_timeout)
        self.watchdog_ms = watchdog_ms
        self.reconnect_interval = float(reconnect_interval)
        self.channel_count = len(description.wires)
        self._limits = np.array([w.max_current for w in description.wires], dtype=float)
        self._ser: serial.Serial | None = None
        self._parser = bp.FrameParser()
        self._pending: deque[bp.Frame | bp.FrameError] = deque()
        self._seq = 0
        self._lock = threading.RLock()
        self._wanted_open = False
        self._opened_before = False
        self._last_attempt = -math.inf
        self._down_reason = 'not opened'
        self._last_feed = -math.inf
        self._command = np.zeros(self.channel_count)
        self.capabilities: bp.HelloAck | None = None
        self._board_flags = bp.BoardFlags.NONE
        self._channel_flags: tuple[bp.ChannelFlags, ...] = ()
        self._clamped = 0
        self._last_trip = -math.inf
        self.counters = {'requests': 0, 'retransmits': 0, 'stale': 0, 'rx_errors': 0,
                         'board_errors': 0, 'reconnects': 0, 'link_failures': 0,
                         'watchdog_trips': 0}

    # -- Backend protocol ---------------------------------------------------------------------
    def open(self) -> None:
        """Connect, handshake (checking the board against the description), zero every channel.

        Raises
        ------
        BoardMismatch
            If the board's protocol version, channel count or a channel limit differs.
        BackendError
            If the port cannot be opened or the board does not answer within ``open_timeout``.
        """
        with self._lock:
            self._wanted_open = True
            self._command = np.zeros(self.channel_count)
            self._close_port()
            self._connect()
            # a successful open after an earlier one is a reconnect (the driver's fault path
            # closes and reopens the backend after a replug)
            if self._opened_before:
                self.counters['reconnects'] += 1
            self._opened_before = True

    def set_currents(self, currents: NDArray[np.float64]) -> None:
        """Apply ``currents`` [A] (shape (channel_count,)); waits for the board's SET_ACK.

        Raises
        ------
        CommandRejected
            If the shape is wrong or a value is NaN, infinite, negative or beyond 6.5535 A.
        BackendError
            If the link is down or the board does not acknowledge.
        """
        values = np.asarray(currents, dtype=float)
        if values.shape != (self.channel_count,):
            raise CommandRejected(f'expected {self.channel_count} currents, got shape '
                                  f'{values.shape!r}')
        try:
            msg = bp.SetCurrents(tuple(float(v) for v in values))
            bp.encode_message(msg)
        except bp.ProtocolError as exc:
            raise CommandRejected(f'currents {values.tolist()!r}: {exc}') from None
        with self._lock:
            self._command = values.copy()
            ack = self._request(msg, bp.SetAck)
            self._last_feed = time.monotonic()
            self._clamped = ack.clamped

    def sample(self) -> Sample:
        """Read every channel (one SAMPLE round trip, plus a KEEPALIVE if one is due)."""
        with self._lock:
            if time.monotonic() - self._last_feed > self.watchdog_ms / 3e3:
                self._request(bp.Keepalive(), bp.KeepaliveAck)
                self._last_feed = time.monotonic()
            reply = self._request(bp.SampleRequest(), bp.SampleReply)
            if len(reply.channels) != self.channel_count:
                raise BackendError(f'board sent {len(reply.channels)!r} channels, expected '
                                   f'{self.channel_count}')
            self._board_flags = reply.flags
            self._channel_flags = tuple(ch.flags for ch in reply.channels)
            if reply.flags & bp.BoardFlags.WATCHDOG_TRIPPED and np.any(self._command > 0.0):
                # The host was late (a stalled process, a long run of retransmits): the board
                # zeroed its channels. The host is back and still wants its command (the
                # driver's own command watchdog decides that), so apply it again; this sample
                # shows the zeroed channels, the next one the restored current.
                self.counters['watchdog_trips'] += 1
                self._last_trip = time.monotonic()
                self._restore_command()
                self._board_flags &= ~bp.BoardFlags.WATCHDOG_TRIPPED
            return Sample(
                resistance=np.array([ch.resistance for ch in reply.channels]),
                current=np.array([ch.current for ch in reply.channels]),
                voltage=np.array([ch.voltage for ch in reply.channels]),
                hardware_time=reply.time)

    def status(self) -> bp.StatusReply:
        """The board's STATUS_REPLY: state, watchdog period and its error counters."""
        with self._lock:
            return self._request(bp.StatusRequest(), bp.StatusReply)

    def health(self) -> Health:
        """Link state, board flags (watchdog, clamp) and per-channel state; never raises."""
        with self._lock:
            n = self.channel_count
            if self._ser is None:
                return Health(HealthLevel.ERROR, f'serial board {self.port!r}: '
                              f'{self._down_reason}', (HealthLevel.ERROR,) * n,
                              ('link down',) * n)
            levels = []
            texts = []
            flags = self._channel_flags or (bp.ChannelFlags.NONE,) * n
            for k in range(n):
                f = flags[k]
                if f & bp.ChannelFlags.OPEN:
                    levels.append(HealthLevel.ERROR)
                    texts.append('open circuit')
                elif f & bp.ChannelFlags.CLAMPED or self._clamped & (1 << k):
                    levels.append(HealthLevel.WARN)
                    texts.append('clamped to the board limit')
                else:
                    levels.append(HealthLevel.OK)
                    texts.append('ok')
            problems = []
            if self._board_flags & bp.BoardFlags.WATCHDOG_TRIPPED:
                problems.append('board watchdog tripped (channels zeroed)')
            since_trip = time.monotonic() - self._last_trip
            if since_trip < TRIP_REPORT_TIME:
                problems.append(f"board watchdog tripped {self.counters['watchdog_trips']} "
                                f'time(s), last {since_trip:.1f} s ago (host late; command '
                                're-applied)')
            if self._clamped:
                problems.append(f'command clamped (mask 0x{self._clamped:X})')
            c = self.counters
            link = (f"{c['requests']} requests, {c['retransmits']} retransmits, "
                    f"{c['stale']} stale, {c['rx_errors']} bad frames, "
                    f"{c['reconnects']} reconnects")
            level = max([HealthLevel.OK, *levels,
                         HealthLevel.WARN if problems else HealthLevel.OK])
            fw = self.capabilities.firmware if self.capabilities else '?'
            message = '; '.join([f'serial board {self.port!r} ({fw})', *problems, link])
            return Health(HealthLevel(level), message, tuple(levels), tuple(texts))

    def close(self) -> None:
        """Zero every channel (best effort) and release the port; idempotent."""
        with self._lock:
            self._wanted_open = False
            if self._ser is not None:
                try:
                    self._transact(bp.SetCurrents((0.0,) * self.channel_count), bp.SetAck,
                                   self.timeout, attempts=1)
                except BackendError:
                    pass
            self._close_port()
            self._down_reason = 'closed'

    # -- link ---------------------------------------------------------------------------------
    def _connect(self) -> None:
        self._last_attempt = time.monotonic()
        if not os.path.exists(self.port):
            self._down_reason = f'device {self.port!r} does not exist'
            raise BackendError(f'serial board: {self._down_reason}')
        try:
            self._ser = serial.Serial(self.port, self.baudrate, timeout=0, write_timeout=0.5,
                                      exclusive=True)
            self._ser.reset_input_buffer()
        except (serial.SerialException, OSError, ValueError) as exc:
            self._ser = None
            self._down_reason = f'cannot open: {exc}'
            raise BackendError(f'serial board {self.port!r}: cannot open: {exc}') from exc
        self._parser.reset()
        self._pending.clear()
        try:
            self._handshake()
            self._transact(bp.SetCurrents((0.0,) * self.channel_count), bp.SetAck,
                           self.timeout, self.retries + 1)
        except _NotReady:
            self._close_port()
            self._down_reason = 'board refused commands after the handshake'
            raise BackendError(f'serial board {self.port!r}: {self._down_reason}') from None
        except BackendError:
            self._close_port()
            raise
        self._last_feed = time.monotonic()
        self._down_reason = ''

    def _handshake(self) -> None:
        try:
            attempts = max(1, int(math.ceil(self.open_timeout / self.timeout)))
            ack = self._transact(bp.Hello(bp.PROTOCOL_VERSION, self.watchdog_ms), bp.HelloAck,
                                 self.timeout, attempts)
        except _NotReady:
            raise BackendError(f'serial board {self.port!r}: NOT_READY reply to HELLO') from None
        self._check_capabilities(ack)
        self.capabilities = ack
        self._board_flags = bp.BoardFlags.READY
        self._channel_flags = ()
        self._clamped = 0

    def _check_capabilities(self, ack: bp.HelloAck) -> None:
        where = f'serial board {self.port!r} (firmware {ack.firmware!r})'
        if ack.result != bp.ErrorCode.OK or ack.version != bp.PROTOCOL_VERSION:
            raise BoardMismatch(f'{where}: handshake refused ({ack.result.name}); board speaks '
                                f'protocol {ack.version!r}, this driver {bp.PROTOCOL_VERSION}')
        if ack.channel_count != self.channel_count:
            raise BoardMismatch(
                f'{where}: board has {ack.channel_count!r} channels but robot '
                f'{self.description.id!r} has {self.channel_count} wires')
        board = np.array(ack.limits)
        bad = np.flatnonzero(np.abs(board - self._limits) > 0.5 * bp.CURRENT_LSB)
        if bad.size:
            k = int(bad[0])
            raise BoardMismatch(
                f'{where}: channel {k} ({self.description.wires[k].id!r}) limit '
                f'{float(board[k])!r} A differs from the description\'s max_current '
                f'{float(self._limits[k])!r} A')
        if ack.watchdog_ms != self.watchdog_ms:
            raise BoardMismatch(f'{where}: asked for a {self.watchdog_ms} ms watchdog, board '
                                f'runs {ack.watchdog_ms!r} ms')

    def _close_port(self) -> None:
        if self._ser is not None:
            try:
                self._ser.close()
            except (serial.SerialException, OSError):
                pass
        self._ser = None

    def _link_failed(self, exc: BaseException) -> BackendError:
        self.counters['link_failures'] += 1
        self._last_attempt = time.monotonic()
        self._close_port()
        self._down_reason = f'link lost: {exc}'
        return BackendError(f'serial board {self.port!r}: link lost: {exc}')

    def _ensure_link(self) -> None:
        if self._ser is not None:
            return
        if not self._wanted_open:
            raise BackendError(f'serial board {self.port!r}: not open (call open())')
        if time.monotonic() - self._last_attempt < self.reconnect_interval:
            raise BackendError(f'serial board {self.port!r}: {self._down_reason}')
        self._connect()
        self.counters['reconnects'] += 1
        self._restore_command()

    def _restore_command(self) -> None:
        """After an automatic reconnect or a board reset, apply the last command again."""
        if np.any(self._command > 0.0):
            self._transact(bp.SetCurrents(tuple(float(v) for v in self._command)), bp.SetAck,
                           self.timeout, self.retries + 1)
            self._last_feed = time.monotonic()

    # -- requests -----------------------------------------------------------------------------
    def _request(self, msg: bp.Message, expect: type[T]) -> T:
        self._ensure_link()
        try:
            return self._transact(msg, expect, self.timeout, self.retries + 1)
        except _NotReady:
            # The board was reset behind our back: greet it again, then retry once.
            self._handshake()
            self.counters['reconnects'] += 1
            try:
                self._restore_command()
                return self._transact(msg, expect, self.timeout, self.retries + 1)
            except _NotReady:
                raise BackendError(f'serial board {self.port!r}: NOT_READY after a new '
                                   'handshake') from None

    def _transact(self, msg: bp.Message, expect: type[T], timeout: float, attempts: int) -> T:
        """Send ``msg`` and return its reply; retransmit with the same seq on timeout.

        The request is retransmitted when ``timeout`` passes without a reply, and at once when
        a spoiled frame arrives or the board reports one of unknown seq (either may be ours;
        the board answers a repeated seq from its reply cache, so resending is harmless). It
        gives up after ``attempts`` timeouts, or after ``4 * attempts`` transmissions in all.
        """
        self._seq = bp.next_seq(self._seq)
        seq = self._seq
        wire = bp.frame_message(msg, seq)
        name = type(msg).__name__
        self.counters['requests'] += 1
        timeouts = 0
        sent = 0
        while timeouts < attempts and sent < 4 * attempts:
            if sent:
                self.counters['retransmits'] += 1
            self._io(lambda: self._ser.write(wire))
            sent += 1
            deadline = time.monotonic() + timeout
            while True:
                item = self._next_item(deadline)
                if item is None:
                    timeouts += 1
                    break
                if isinstance(item, bp.FrameError):
                    self.counters['rx_errors'] += 1
                    break               # a spoiled frame may have been our reply: resend
                if item.seq != seq:
                    if item.type == bp.MsgType.ERROR and item.seq == bp.SEQ_UNKNOWN:
                        self.counters['board_errors'] += 1
                        break           # the board got a spoiled frame: likely ours, resend
                    self.counters['stale'] += 1
                    continue
                reply = self._decode_reply(item, name, seq)
                if isinstance(reply, expect):
                    return reply
                self.counters['stale'] += 1
        raise BackendError(f'serial board {self.port!r}: no valid reply to {name} (seq {seq}) '
                           f'after {sent} transmission(s), {timeouts} timeout(s) of '
                           f'{timeout * 1e3:.0f} ms')

    def _decode_reply(self, item: bp.Frame, name: str, seq: int) -> bp.Message | None:
        """The message of a reply frame with our seq; raises on a board error."""
        try:
            reply = bp.decode_message(item)
        except bp.ProtocolError:
            self.counters['rx_errors'] += 1
            return None
        if isinstance(reply, bp.ErrorReply):
            self.counters['board_errors'] += 1
            if reply.code == bp.ErrorCode.NOT_READY:
                raise _NotReady(f'serial board {self.port!r}: NOT_READY reply to {name}: the '
                                'board was reset')
            raise BackendError(f'serial board {self.port!r} rejected {name} (seq {seq}): '
                               f'{reply.code.name}')
        if isinstance(reply, bp.KeepaliveAck) and reply.result == bp.ErrorCode.NOT_READY:
            raise _NotReady(f'serial board {self.port!r}: NOT_READY reply to {name}: the board '
                            'was reset')
        return reply

    def _next_item(self, deadline: float) -> bp.Frame | bp.FrameError | None:
        """The next received frame or frame error, or None at ``deadline``."""
        while not self._pending:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            data = self._io(lambda: self._read(remaining))
            if data:
                self._pending.extend(self._parser.feed(data))
        return self._pending.popleft()

    def _read(self, wait: float) -> bytes:
        ser = self._ser
        ready, _, _ = select.select([ser.fileno()], [], [], wait)
        if not ready:
            return b''
        data = ser.read(max(ser.in_waiting, 1))
        if not data:
            raise serial.SerialException('device reports readiness to read but returned no '
                                         'data (device disconnected?)')
        return data

    def _io(self, action: Callable[[], T]) -> T:
        if self._ser is None:
            raise BackendError(f'serial board {self.port!r}: {self._down_reason}')
        try:
            return action()
        except (serial.SerialException, OSError) as exc:
            raise self._link_failed(exc) from exc
