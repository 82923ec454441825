"""The serial current-source board, emulated on a pseudo-terminal in front of the physics.

Usage::

    python -m sma_sim_hw.virtual_board --robot goergen_3wire --link /tmp/sma_board [--seed N]
        [--fault garbage:RATE] [--fault drop:RATE] [--fault duplicate:RATE]
        [--fault corrupt:RATE] [--fault delay:SECONDS] [--fault disconnect:AT_S:FOR_S]
        [--watchdog-ms N] [--current-limit A] [--firmware TEXT]
        [--command-latency S] [--measurement-latency S] [--jitter S] [--sample-loss P]

The emulator opens a pty, symlinks its slave at ``--link`` (the path a driver opens with
pyserial), runs the robot's physics (:class:`sma_sim_hw.robot_sim.RobotSim`) in real time at a
steady 1 kHz step and answers frames exactly as the protocol document
``src/sma_hardware_interface/PROTOCOL.md`` specifies (codec:
:mod:`sma_hardware_interface.board_protocol`).

The board can be slow and lossy the way the driver's sim backend is (the same
:class:`sma_sim_hw.link.LinkModel`, seeded from ``--seed``; all zero by default: an ideal board
at no extra cost):

``--command-latency S`` [s]
    A SET_CURRENTS reaches the wires (:attr:`BoardCore.applied`) S after the board received
    it, from the physics step in which it arrives; its SET_ACK (result, clamp mask, the clamped
    currents that will be applied) is sent at once, as a board with a slow output stage
    acknowledges on receipt. The clamp is applied on receipt, so a delayed command never
    exceeds a limit; the watchdog runs on the board clock and is fed on receipt; a watchdog
    trip, a HELLO or a reset discards the commands still on their way.
``--measurement-latency S`` [s]
    A SAMPLE_REPLY shows the wires as they were S ago (its ``time_us`` is the time of that
    reading, and its channel flags are judged against the currents applied then); the board
    flags are the present state. Only then is a reading taken at every physics step.
``--jitter S`` [s]
    Each of those delays is longer by a uniform draw from [0, S]; order is kept.
``--sample-loss P`` [0..1)
    A SAMPLE request is lost on its way with probability P: the board never sees it (no
    reply, not counted, not cached), so the host times out and retransmits with the same seq,
    and the retransmission is answered afresh.

Latencies plus the jitter are at most :data:`sma_sim_hw.link.MAX_LATENCY` (1 s).

:class:`BoardCore` is the board's firmware logic with no I/O and no clock (time is passed in);
:class:`~sma_sim_hw.link_faults.FaultInjector` spoils the link on purpose;
:class:`~sma_sim_hw.pty_link.PtyLink` owns the pty and the symlink; :func:`main` ties them
together.
"""

from __future__ import annotations

import argparse
import math
import select
import sys
import time
from collections import deque
from pathlib import Path
from typing import Any, Callable, NamedTuple, Protocol, Sequence

import numpy as np
from numpy.typing import NDArray

from sma_common import StopSignals
from sma_hardware_interface import board_protocol as bp

from .link import MAX_LATENCY, LinkConfig, LinkModel
from .link_faults import FaultConfig, FaultInjector, parse_fault
from .pty_link import PtyLink

DEFAULT_WATCHDOG_MS = 200
WATCHDOG_RANGE_MS = (10, 60_000)
DEFAULT_ADC_BITS = 12
DEFAULT_FIRMWARE = 'sma-vboard 1.0'
PHYSICS_STEP = 1.0e-3          # s, steady physics step (1 kHz)
MAX_CATCH_UP_STEP = 1.0e-2     # s, largest step when the process was starved of CPU
OPEN_CIRCUIT_FRACTION = 0.1    # measured/applied current ratio below which a channel is open


class Physics(Protocol):
    """What the board needs from the physics (satisfied by RobotSim)."""

    time: float

    def step(self, currents: NDArray[np.float64], dt: float) -> None:
        """Advance by ``dt`` [s] with ``currents`` [A] applied."""

    def measure(self) -> Any:
        """A measurement with ``resistance`` [Ω], ``current`` [A], ``voltage`` [V] arrays."""


class Reading(NamedTuple):
    """One reading of every channel, as a SAMPLE_REPLY reports it; arrays of shape (n,)."""

    time: float                         # s, board physics time of the reading
    current: NDArray[np.float64]        # A, measured
    voltage: NDArray[np.float64]        # V, measured
    resistance: NDArray[np.float64]     # Ω, V/I of the measured values (NaN: not measurable)
    applied: NDArray[np.float64]        # A, what the channels drove at that time


class BoardCore:
    """The board firmware: protocol state machine, current limits, watchdog, physics stepping.

    Parameters
    ----------
    physics : Physics
        The wires behind the channels, in channel order.
    limits : sequence of float
        Per-channel current limit [A]; commands above it are clamped.
    watchdog_ms : int
        Watchdog period [ms] until a HELLO sets another.
    adc_bits : int
        ADC resolution the board reports.
    firmware : str
        Firmware id (at most 16 ASCII characters are sent).
    step : float
        Physics step [s].
    link : LinkModel, optional
        Delays and losses between the board's logic and its wires and host (see the module
        docstring); default an ideal link. Its records are :class:`Reading` s.
    """

    def __init__(self, physics: Physics, limits: Sequence[float], *,
                 watchdog_ms: int = DEFAULT_WATCHDOG_MS, adc_bits: int = DEFAULT_ADC_BITS,
                 firmware: str = DEFAULT_FIRMWARE, step: float = PHYSICS_STEP,
                 link: LinkModel[Reading] | None = None):
        if not WATCHDOG_RANGE_MS[0] <= watchdog_ms <= WATCHDOG_RANGE_MS[1]:
            raise ValueError(f'watchdog_ms must be in {WATCHDOG_RANGE_MS}, got {watchdog_ms!r}')
        self.physics = physics
        self.limits = bp.parse_limits(limits)
        self.n = len(self.limits)
        self.default_watchdog_ms = int(watchdog_ms)
        self.adc_bits = int(adc_bits)
        self.firmware = firmware
        self.step_dt = float(step)
        self.parser = bp.FrameParser()
        self.counters = {k: 0 for k in bp.STATUS_COUNTERS}
        self.boot_time = 0.0
        self.physics_time = 0.0
        self.applied = np.zeros(self.n)
        self.link: LinkModel[Reading] = link if link is not None else LinkModel(LinkConfig())
        cfg = self.link.config
        self._delay_commands = cfg.command_latency > 0.0 or cfg.jitter > 0.0
        self._past = cfg.delays_measurements
        self._link_samples = self._past or cfg.sample_loss > 0.0
        self._pending: deque[tuple[float, NDArray[np.float64]]] = deque()  # (arrival, currents)
        self.reset(0.0)
        self._first: Reading | None = None
        if self._past:
            self._first = self._reading()
            self.link.record(self._first.time, self._first)

    # -- state ------------------------------------------------------------------------------
    def reset(self, now: float) -> None:
        """Power-on state: not ready, every channel at zero, default watchdog."""
        self.ready = False
        self.applied = np.zeros(self.n)
        self.clamped_mask = 0
        self.tripped = False
        self.watchdog_ms = self.default_watchdog_ms
        self.last_feed = now
        self._pending.clear()
        self._cache: tuple[tuple[int, int, bytes], list[bytes]] | None = None
        self.parser.reset()

    @property
    def flags(self) -> bp.BoardFlags:
        """Board state bits."""
        f = bp.BoardFlags.NONE
        if self.ready:
            f |= bp.BoardFlags.READY
        if self.tripped:
            f |= bp.BoardFlags.WATCHDOG_TRIPPED
        if self.clamped_mask:
            f |= bp.BoardFlags.CLAMPED
        return f

    def advance(self, now: float) -> None:
        """Step the physics up to board time ``now`` [s] and run the watchdog.

        A delayed command is in force from the step in which it arrives (as an undelayed one is
        from the step in which it is received) and in :attr:`applied` once ``now`` has reached
        its arrival.
        """
        remaining = now - self.physics_time
        while remaining >= self.step_dt - 1e-9:
            dt = self.step_dt if remaining < 20 * self.step_dt else min(MAX_CATCH_UP_STEP,
                                                                        remaining)
            end = self.physics_time + dt
            if self._pending:
                self._deliver(end - 1e-9)
            self._watchdog(end)
            self.physics.step(self.applied.copy(), dt)
            self.physics_time = end
            remaining -= dt
            if self._past:
                self.link.record(end, self._reading())
        if self._pending:
            self._deliver(now)
        self._watchdog(now)

    def _deliver(self, t: float) -> None:
        """Apply the delayed commands that have arrived by time ``t`` [s] (clamped on receipt)."""
        pending = self._pending
        while pending and pending[0][0] <= t:
            self.applied = pending.popleft()[1]

    def _watchdog(self, now: float) -> None:
        if self.ready and not self.tripped and (now - self.last_feed) * 1e3 > self.watchdog_ms:
            self.tripped = True
            self.applied = np.zeros(self.n)
            self._pending.clear()           # commands still on their way are void as well
            self.counters['watchdog_trips'] += 1

    # -- frames -----------------------------------------------------------------------------
    def receive(self, data: bytes, now: float) -> list[bytes]:
        """Consume bytes from the host at board time ``now`` [s]; return frames to send."""
        out: list[bytes] = []
        for item in self.parser.feed(data):
            if isinstance(item, bp.FrameError):
                key = {bp.ErrorCode.BAD_CRC: 'bad_crc', bp.ErrorCode.BAD_LENGTH: 'bad_length',
                       bp.ErrorCode.BAD_FRAMING: 'bad_framing'}[item.code]
                self.counters[key] += 1
                out.append(bp.frame_message(bp.ErrorReply(item.code, item.type), item.seq))
                continue
            key = (item.type, item.seq, item.body)
            cached = self._cache is not None and self._cache[0] == key
            reading: Reading | None = None
            if self._link_samples and item.type == bp.MsgType.SAMPLE and not item.body:
                # The link may lose the request on its way: the board never sees it.
                if cached:
                    if self.link.lose():
                        continue
                else:
                    self.advance(now)
                    reading = self._read_link(now)
                    if reading is None:
                        continue
            self.counters['rx_frames'] += 1
            if cached:
                self.counters['duplicates'] += 1
                out += self._cache[1]
                continue
            replies = self._handle(item, now, reading)
            self._cache = (key, replies)
            out += replies
        return out

    def _read_link(self, now: float) -> Reading | None:
        """The reading a SAMPLE request received at ``now`` [s] reports; None when it is lost.

        Physics advanced to ``now`` already.
        """
        link = self.link
        if not self._past:
            return None if link.lose() else self._reading()
        lost = link.lost
        found = link.sample(now)
        if found is None:
            if link.lost != lost:
                return None
            found = self._first         # nothing that old yet: the reading at power-up
        return found

    def _handle(self, frame: bp.Frame, now: float,
                reading: Reading | None = None) -> list[bytes]:
        seq = frame.seq
        try:
            msg = bp.decode_message(frame)
        except bp.ProtocolError as exc:
            if exc.code == bp.ErrorCode.UNKNOWN_TYPE:
                self.counters['unknown_type'] += 1
            elif exc.code == bp.ErrorCode.BAD_LENGTH:
                self.counters['bad_length'] += 1
            return [bp.frame_message(bp.ErrorReply(exc.code, frame.type), seq)]
        if isinstance(msg, bp.Hello):
            return [bp.frame_message(self._hello(msg, now), seq)]
        if isinstance(msg, bp.SetCurrents):
            return [self._set(msg, seq, now)]
        if isinstance(msg, bp.SampleRequest):
            if reading is None:
                self.advance(now)
                reading = self._reading()
            return [bp.frame_message(self._reply(reading), seq)]
        if isinstance(msg, bp.Keepalive):
            if not self.ready:
                return [bp.frame_message(bp.KeepaliveAck(bp.ErrorCode.NOT_READY), seq)]
            self.last_feed = now
            return [bp.frame_message(bp.KeepaliveAck(bp.ErrorCode.OK), seq)]
        if isinstance(msg, bp.StatusRequest):
            return [bp.frame_message(self.status(now), seq)]
        # A reply type sent to the board.
        self.counters['unknown_type'] += 1
        return [bp.frame_message(bp.ErrorReply(bp.ErrorCode.UNKNOWN_TYPE, frame.type), seq)]

    def _hello(self, msg: bp.Hello, now: float) -> bp.HelloAck:
        result = bp.ErrorCode.OK
        if msg.version != bp.PROTOCOL_VERSION:
            result = bp.ErrorCode.BAD_VERSION
        elif msg.watchdog_ms and not (WATCHDOG_RANGE_MS[0] <= msg.watchdog_ms
                                      <= WATCHDOG_RANGE_MS[1]):
            result = bp.ErrorCode.BAD_VALUE
        if result == bp.ErrorCode.OK:
            self.advance(now)
            self.reset(now)
            self.ready = True
            self.watchdog_ms = msg.watchdog_ms or self.default_watchdog_ms
        return bp.HelloAck(result, bp.PROTOCOL_VERSION, self.adc_bits, self.watchdog_ms,
                           self.firmware, self.limits)

    def _set(self, msg: bp.SetCurrents, seq: int, now: float) -> bytes:
        if not self.ready:
            return bp.frame_message(bp.ErrorReply(bp.ErrorCode.NOT_READY, bp.MsgType.SET_CURRENTS),
                                    seq)
        if len(msg.currents) != self.n:
            self.counters['bad_length'] += 1
            return bp.frame_message(bp.ErrorReply(bp.ErrorCode.BAD_LENGTH,
                                                  bp.MsgType.SET_CURRENTS, len(msg.currents)),
                                    seq)
        self.advance(now)
        requested = np.asarray(msg.currents, dtype=float)
        limits = np.asarray(self.limits)
        over = requested > limits + 0.5 * bp.CURRENT_LSB
        self.clamped_mask = sum(1 << k for k in np.flatnonzero(over))
        if self.clamped_mask:
            self.counters['clamps'] += 1
        clamped = np.minimum(requested, limits)       # on receipt: a delayed command too
        if self._delay_commands:
            self._pending.append((self.link.command_time(now), clamped))
            self._deliver(now)
        else:
            self.applied = clamped
        self.last_feed = now
        self.tripped = False
        result = bp.ErrorCode.OVER_LIMIT if self.clamped_mask else bp.ErrorCode.OK
        return bp.frame_message(bp.SetAck(result, self.clamped_mask, tuple(clamped)), seq)

    def channel_flags(self, current: NDArray[np.float64], resistance: NDArray[np.float64],
                      applied: NDArray[np.float64] | None = None
                      ) -> tuple[bp.ChannelFlags, ...]:
        """Per-channel flags from a measurement and the currents applied when it was taken
        (default: :attr:`applied`, now)."""
        applied = self.applied if applied is None else applied
        out = []
        for k in range(self.n):
            f = bp.ChannelFlags.NONE
            if self.clamped_mask & (1 << k):
                f |= bp.ChannelFlags.CLAMPED
            if applied[k] > 1e-3 and not (current[k] > OPEN_CIRCUIT_FRACTION * applied[k]):
                f |= bp.ChannelFlags.OPEN
            if not math.isfinite(resistance[k]):
                f |= bp.ChannelFlags.NO_SENSE
            out.append(f)
        return tuple(out)

    def _reading(self) -> Reading:
        """Read every channel of the physics now."""
        m = self.physics.measure()
        return Reading(self.physics_time, np.asarray(m.current, dtype=float),
                       np.asarray(m.voltage, dtype=float),
                       np.asarray(m.resistance, dtype=float), self.applied.copy())

    def _reply(self, r: Reading) -> bp.SampleReply:
        flags = self.channel_flags(r.current, r.resistance, r.applied)
        channels = tuple(bp.ChannelReading(float(r.current[k]), float(r.voltage[k]),
                                           float(r.resistance[k]), flags[k])
                         for k in range(self.n))
        return bp.SampleReply(r.time, self.flags, channels)

    def sample(self) -> bp.SampleReply:
        """Read every channel of the physics now (what a SAMPLE gets over an ideal link)."""
        return self._reply(self._reading())

    def status(self, now: float) -> bp.StatusReply:
        """Board state and counters."""
        m = self.physics.measure()
        flags = self.channel_flags(np.asarray(m.current, dtype=float),
                                   np.asarray(m.resistance, dtype=float))
        return bp.StatusReply(self.flags, self.watchdog_ms, now - self.boot_time,
                              dict(self.counters), flags)


# -- main -------------------------------------------------------------------------------------

def run(core: BoardCore, link: PtyLink, faults: FaultInjector,
        should_stop: Callable[[], bool], log: Callable[[str], None],
        clock: Callable[[], float] = time.monotonic) -> None:
    """Serve the board on ``link`` until ``should_stop()``; the real-time loop."""
    t0 = clock()
    link.open()
    log(f'listening on {link.path} -> {link.slave_name}')
    while not should_stop():
        now = clock() - t0
        core.advance(now)
        if link.up and faults.config.disconnected(now):
            link.close()
            faults.queue.clear()
            log(f'disconnect fault: {link.path} removed at t={now:.3f} s')
        elif not link.up and not faults.config.disconnected(now):
            core.reset(now)
            link.open()
            log(f'disconnect fault over: listening on {link.path} -> {link.slave_name} '
                f'at t={now:.3f} s')
        if link.up:
            link.write(faults.due(now))
        wait = core.physics_time + core.step_dt - (clock() - t0)
        release = faults.next_release()
        if release is not None:
            wait = min(wait, release - (clock() - t0))
        wait = min(max(wait, 0.0), core.step_dt)
        if not link.up:
            time.sleep(wait)
            continue
        try:
            readable, _, _ = select.select([link.master], [], [], wait)
        except InterruptedError:
            continue
        if readable:
            data = link.read()
            now = clock() - t0
            for chunk in faults.incoming(data):
                for frame in core.receive(chunk, now):
                    faults.outgoing(frame, now)
            link.write(faults.due(now))
    link.close()


def build_parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    p = argparse.ArgumentParser(
        prog='virtual_board',
        description='Emulate the serial SMA current-source board on a pseudo-terminal, with the '
                    "robot's physics behind it (protocol: sma_hardware_interface/PROTOCOL.md).")
    p.add_argument('--robot', default='goergen_3wire',
                   help='shipped robot id or robot description YAML (default %(default)s)')
    p.add_argument('--link', required=True, type=Path,
                   help='path of the symlink to the pty slave (open it with pyserial)')
    p.add_argument('--seed', type=int, default=0, help='seed of physics noise and faults')
    p.add_argument('--fault', action='append', default=[], metavar='SPEC',
                   help='garbage:RATE | drop:RATE | duplicate:RATE | corrupt:RATE (per frame, '
                        '0..1) | delay:SECONDS | disconnect:AT_S:FOR_S; repeatable')
    p.add_argument('--watchdog-ms', type=int, default=DEFAULT_WATCHDOG_MS,
                   help='watchdog period [ms] until a HELLO sets one (default %(default)s)')
    p.add_argument('--current-limit', type=float, default=None, metavar='A',
                   help="per-channel limit [A] (default: each wire's max_current)")
    p.add_argument('--adc-bits', type=int, default=DEFAULT_ADC_BITS,
                   help='ADC resolution reported in the handshake (default %(default)s)')
    p.add_argument('--firmware', default=DEFAULT_FIRMWARE,
                   help='firmware id reported in the handshake (<= 16 ASCII characters)')
    g = p.add_argument_group(
        'slow, lossy board (seeded from --seed; each latency plus the jitter <= '
        f'{MAX_LATENCY:g} s)')
    g.add_argument('--command-latency', type=float, default=0.0, metavar='S',
                   help='a SET_CURRENTS reaches the wires S [s] after receipt; its SET_ACK is '
                        'sent at once (default %(default)s)')
    g.add_argument('--measurement-latency', type=float, default=0.0, metavar='S',
                   help='a SAMPLE_REPLY shows the wires as they were S [s] ago '
                        '(default %(default)s)')
    g.add_argument('--jitter', type=float, default=0.0, metavar='S',
                   help='each of those delays is longer by a uniform draw from [0, S] s, order '
                        'kept (default %(default)s)')
    g.add_argument('--sample-loss', type=float, default=0.0, metavar='P',
                   help='probability in [0, 1) that a SAMPLE request is lost (no reply; the '
                        'host retransmits) (default %(default)s)')
    return p


def link_config(args: argparse.Namespace) -> LinkConfig:
    """The :class:`LinkConfig` of the parsed options; raises ValueError naming the option."""
    for option in ('command_latency', 'measurement_latency', 'jitter'):
        value = getattr(args, option)
        if not (math.isfinite(value) and 0.0 <= value <= MAX_LATENCY):
            raise ValueError(f"--{option.replace('_', '-')} must be in [0, {MAX_LATENCY:g}] s, "
                             f'got {value!r}')
    if not 0.0 <= args.sample_loss < 1.0:           # False for NaN too
        raise ValueError(f'--sample-loss must be in [0, 1), got {args.sample_loss!r}')
    for option in ('command_latency', 'measurement_latency'):
        total = getattr(args, option) + args.jitter
        if total > MAX_LATENCY:
            raise ValueError(f"--{option.replace('_', '-')} plus --jitter must not exceed "
                             f'{MAX_LATENCY:g} s, got {total!r}')
    return LinkConfig(args.command_latency, args.measurement_latency, args.jitter,
                      args.sample_loss)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code (2 on bad arguments)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    faults = FaultConfig()
    for spec in args.fault:
        try:
            parse_fault(spec, faults)
        except ValueError as exc:
            parser.error(str(exc))
    if not WATCHDOG_RANGE_MS[0] <= args.watchdog_ms <= WATCHDOG_RANGE_MS[1]:
        parser.error(f'--watchdog-ms must be in {WATCHDOG_RANGE_MS}, got {args.watchdog_ms!r}')
    if args.current_limit is not None and not 0.0 < args.current_limit <= 6.5:
        parser.error(f'--current-limit must be in (0, 6.5] A, got {args.current_limit!r}')
    if not 1 <= args.adc_bits <= 32:
        parser.error(f'--adc-bits must be in 1..32, got {args.adc_bits!r}')
    if len(args.firmware.encode('ascii', 'replace')) > bp.FIRMWARE_ID_LEN:
        parser.error(f'--firmware must be <= 16 ASCII characters, got {args.firmware!r}')
    if not args.link.parent.is_dir():
        parser.error(f'--link directory does not exist: {str(args.link.parent)!r}')
    if args.link.exists() and not args.link.is_symlink():
        parser.error(f'--link exists and is not a symlink: {str(args.link)!r}')
    try:
        link_cfg = link_config(args)
    except ValueError as exc:
        parser.error(str(exc))

    from sma_description import load_robot

    from .robot_sim import RobotSim

    try:
        description = load_robot(args.robot)
    except (ValueError, OSError) as exc:
        parser.error(str(exc))
    if len(description.wires) > bp.MAX_CHANNELS:
        parser.error(f'robot {args.robot!r} has {len(description.wires)} channels; the board '
                     f'supports at most {bp.MAX_CHANNELS}')
    limits = [args.current_limit or w.max_current for w in description.wires]
    try:
        physics = RobotSim(description, seed=args.seed)
    except ValueError as exc:
        parser.error(f'robot {args.robot!r}: {exc}')
    core = BoardCore(physics, limits, watchdog_ms=args.watchdog_ms, adc_bits=args.adc_bits,
                     firmware=args.firmware, link=LinkModel(link_cfg, seed=args.seed + 1))
    stop = StopSignals().install()

    def log(text: str) -> None:
        print(f'virtual_board [{description.id}, {core.n} channels]: {text}', flush=True)

    try:
        run(core, PtyLink(args.link), FaultInjector(faults, args.seed),
            stop.is_set, log)
    except OSError as exc:
        print(f'virtual_board: {exc}', file=sys.stderr)
        return 1
    log('stopped' if link_cfg.ideal else
        f'stopped ({core.link.lost} SAMPLE request(s) lost on the link)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
