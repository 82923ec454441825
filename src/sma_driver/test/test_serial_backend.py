"""SerialBackend against a real board process on a real pty, with RobotSim physics.

The board is the Python emulator (``sma_sim_hw.virtual_board``) or, for the tests marked
``BOTH_BOARDS``, also the firmware image running in simavr (``sma_sim_hw.avr_board``: the
328P image for goergen_3wire, the 2560 image for larger robots). The image measures with the
AVR's 10-bit ADC behind its analog front end and regulates its current itself, so its
tolerances are its own (``Kind``).
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest
from sma_description import load_robot
from sma_hardware_interface import board_protocol as bp
from sma_sim_hw.avr_board import board_command
from sma_sim_hw.robot_sim import RobotSim

from sma_hardware_interface import Backend, HealthLevel, Sample
from sma_driver.backends.serial import BoardMismatch, SerialBackend
from sma_hardware_interface.errors import BackendError, CommandRejected

GOERGEN = load_robot('goergen_3wire')
pytestmark = pytest.mark.timeout(60)


class Kind:
    """What a test may expect of one kind of board."""

    def __init__(self, name: str, firmware: str, adc_bits: int, current_atol: float,
                 r_median: float, r_p95: float):
        self.name = name
        self.firmware = firmware            # firmware id in the handshake
        self.adc_bits = adc_bits
        self.current_atol = current_atol    # A, a regulated current against its command
        self.r_median = r_median            # Ω, resistance against the physics: median error
        self.r_p95 = r_p95                  # Ω, and 95th percentile


KINDS = {
    # ADC step 0.25 mA + 3 sigma of noise (0.1 mA) + protocol LSB; 2 mV over 0.5 A is 6 mΩ
    'emulator': Kind('emulator', 'fw-under-test', 12, 1e-3, 0.01, 0.03),
    # 10-bit ADC: ~1 mA and ~10 mV a step (0.5 LSB noise, filtered); the wire resistance
    # reaches the board one 1 ms physics step late
    'image': Kind('image', 'sma-avr328p-1.0', 10, 2e-3, 0.03, 0.06),
}
BOTH_BOARDS = pytest.mark.parametrize('board_kind', list(KINDS), indirect=True)


class Board:
    """A board process (``kind`` 'emulator' or 'image'), ended when the test ends."""

    def __init__(self, link: Path, *args: str, kind: str = 'emulator'):
        self.link = link
        self.kind = KINDS[kind]
        try:
            cmd = board_command(kind, link, *args)
        except FileNotFoundError as exc:
            pytest.skip(str(exc))
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, start_new_session=True)
        line = self.proc.stdout.readline()
        assert 'listening on' in line, line + self.proc.stdout.read()

    def stop(self) -> int:
        """End the process; its exit code (its remaining output is kept in ``output``)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        if not self.proc.stdout.closed:
            self.output = self.proc.stdout.read()
            self.proc.stdout.close()
        return self.proc.returncode


@pytest.fixture
def board_kind(request: pytest.FixtureRequest) -> str:
    """'emulator', unless a test is parametrised over ``BOTH_BOARDS``."""
    return getattr(request, 'param', 'emulator')


@pytest.fixture
def board_factory(tmp_path: Path, board_kind: str) -> Iterator:
    boards: list[Board] = []

    def start(*args: str) -> Board:
        board = Board(tmp_path / f'board{len(boards)}', *args, kind=board_kind)
        boards.append(board)
        return board

    yield start
    for board in boards:
        board.stop()


def _open(backend: SerialBackend, within: float = 10.0) -> None:
    """Open, retrying as the driver node does (a faulty link may spoil the handshake)."""
    deadline = time.monotonic() + within
    while True:
        try:
            backend.open()
            return
        except BackendError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)


def _hold(backend: SerialBackend, seconds: float, currents: np.ndarray | None = None) -> list:
    """Sample every 5 ms for ``seconds`` (re-commanding ``currents``), as the node's loop does."""
    out = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if currents is not None:
            backend.set_currents(currents)
        out.append(backend.sample())
        time.sleep(0.005)
    return out


def _advance(sim: RobotSim, t: float, until: float, currents: np.ndarray) -> float:
    """Step ``sim`` from time ``t`` to ``until`` [s] with ``currents``; return the new time."""
    while t < until - 5e-4:
        dt = min(0.01, until - t)
        sim.step(currents, dt)
        t += dt
    return t


@BOTH_BOARDS
def test_backend_satisfies_the_protocol_and_handshakes(board_factory) -> None:
    board = board_factory('--robot', 'goergen_3wire', '--firmware', 'fw-under-test')
    backend = SerialBackend(GOERGEN, str(board.link))
    assert isinstance(backend, Backend) and backend.channel_count == 3
    backend.open()
    try:
        caps = backend.capabilities
        assert caps.firmware == board.kind.firmware and caps.version == bp.PROTOCOL_VERSION
        assert caps.limits == (0.6, 0.6, 0.6) and caps.adc_bits == board.kind.adc_bits
        assert caps.watchdog_ms == backend.watchdog_ms
        s = backend.sample()
        np.testing.assert_allclose(s.current, 0.0, atol=board.kind.current_atol)
        assert np.isnan(s.resistance).all() and s.hardware_time > 0.0
        assert backend.health().level == HealthLevel.OK
    finally:
        backend.close()
    backend.close()                                        # idempotent
    assert backend.health().level == HealthLevel.ERROR


@BOTH_BOARDS
def test_board_with_other_channel_count_is_refused(board_factory) -> None:
    board = board_factory('--robot', 'fish_3segment')
    backend = SerialBackend(GOERGEN, str(board.link))
    with pytest.raises(BoardMismatch, match="board has 6 channels but robot 'goergen_3wire' "
                                            'has 3 wires'):
        backend.open()
    assert backend.health().level == HealthLevel.ERROR


@BOTH_BOARDS
def test_board_with_other_current_limit_is_refused(board_factory) -> None:
    board = board_factory('--robot', 'goergen_3wire', '--current-limit', '1.0')
    with pytest.raises(BoardMismatch, match=r"channel 0 \('w1'\) limit 1.0 A differs from "
                                            r"the description's max_current 0.6 A"):
        SerialBackend(GOERGEN, str(board.link)).open()


def test_missing_port_fails_fast_with_backend_error(tmp_path: Path) -> None:
    backend = SerialBackend(GOERGEN, str(tmp_path / 'nothing'))
    t0 = time.monotonic()
    with pytest.raises(BackendError, match='does not exist'):
        backend.open()
    assert time.monotonic() - t0 < 1.0
    with pytest.raises(BackendError):
        backend.sample()


@BOTH_BOARDS
@pytest.mark.parametrize('bad, match', [
    (np.array([0.1, 0.2]), 'expected 3 currents'),
    (np.array([0.1, np.nan, 0.0]), 'finite'),
    (np.array([0.1, -0.2, 0.0]), '>= 0'),
], ids=['length', 'nan', 'negative'])
def test_bad_commands_are_rejected_before_the_wire(board_factory, bad, match) -> None:
    board = board_factory()
    backend = SerialBackend(GOERGEN, str(board.link))
    backend.open()
    try:
        backend.set_currents(np.array([0.2, 0.0, 0.0]))
        with pytest.raises(CommandRejected, match=match):
            backend.set_currents(bad)
        s = _hold(backend, 0.05)[-1]
        assert s.current[0] == pytest.approx(0.2, abs=board.kind.current_atol)  # it stands
    finally:
        backend.close()


@BOTH_BOARDS
def test_commanded_current_is_measured_and_resistance_follows_the_physics(board_factory):
    board = board_factory('--robot', 'goergen_3wire', '--seed', '4')
    backend = SerialBackend(GOERGEN, str(board.link))
    backend.open()
    try:
        command = np.array([0.5, 0.0, 0.0])
        t_cmd = backend.sample().hardware_time
        backend.set_currents(command)
        samples = _hold(backend, 1.6)
    finally:
        backend.close()
    # Independent reference: the same physics run open loop in this process.
    ref = RobotSim(GOERGEN, seed=0)
    t = _advance(ref, 0.0, t_cmd, np.zeros(3))
    settled = [s for s in samples if s.hardware_time > t_cmd + 0.01]
    currents = np.array([s.current for s in settled])
    # Current: 0.5 A within the board's measurement tolerance, 50 ms after the command (the
    # image's regulator and filter settle in about 30 ms).
    atol = board.kind.current_atol
    settled_i = currents[[s.hardware_time > t_cmd + 0.05 for s in settled]]
    np.testing.assert_allclose(settled_i[:, 0], 0.5, atol=atol)
    np.testing.assert_allclose(currents[:, 1:], 0.0, atol=atol)
    assert np.isnan(np.array([s.resistance[1:] for s in settled])).all()
    # Resistance: compare with the reference at the same board times (1 ms physics step).
    r_ref = []
    for s in settled:
        t = _advance(ref, t, s.hardware_time, command)
        r_ref.append(ref.truth().resistance[0])
    r_meas = np.array([s.resistance[0] for s in settled])
    r_ref = np.array(r_ref)
    assert abs(r_ref[-1] - r_ref[0]) > 0.05                # the wire transforms in this run
    # The board's measurement tolerance; 1 ms timing slack near the transformation.
    err = np.abs(r_meas - r_ref)
    assert np.median(err) < board.kind.r_median, np.median(err)
    assert np.percentile(err, 95) < board.kind.r_p95, np.percentile(err, 95)
    # The change over the run, from the first reading after the current settled (50 ms).
    i0 = next(i for i, s in enumerate(settled) if s.hardware_time > t_cmd + 0.05)
    assert np.sign(r_meas[-1] - r_meas[i0]) == np.sign(r_ref[-1] - r_ref[i0])
    assert r_meas[-1] - r_meas[i0] == pytest.approx(r_ref[-1] - r_ref[i0], abs=0.02)
    assert 1.0 < r_meas.min() and r_meas.max() < 20.0         # a 150 µm, 100 mm NiTi wire


@BOTH_BOARDS
def test_board_watchdog_zeroes_currents_when_the_host_goes_silent_and_sample_restores(
        board_factory) -> None:
    board = board_factory()
    backend = SerialBackend(GOERGEN, str(board.link), watchdog_ms=100)
    backend.open()
    try:
        atol = board.kind.current_atol
        backend.set_currents(np.array([0.3, 0.3, 0.0]))
        assert _hold(backend, 0.05)[-1].current[0] == pytest.approx(0.3, abs=atol)
        time.sleep(0.4)                                   # host silent: no frames at all
        status = backend.status()
        assert bp.BoardFlags.WATCHDOG_TRIPPED in status.flags
        assert status.counters['watchdog_trips'] == 1 and status.watchdog_ms == 100
        s = backend.sample()
        np.testing.assert_allclose(s.current, 0.0, atol=atol)
        # The host is back: the trip is reported, and the command it still holds applied again.
        health = backend.health()
        assert health.level == HealthLevel.WARN and 'watchdog tripped 1 time' in health.message
        assert backend.counters['watchdog_trips'] == 1
        # the board's physics steps every 1 ms: the restored current shows a step later
        np.testing.assert_allclose(_hold(backend, 0.05)[-1].current, [0.3, 0.3, 0.0],
                                   atol=atol)
        assert bp.BoardFlags.WATCHDOG_TRIPPED not in backend.status().flags
        # While the host keeps sampling, KEEPALIVEs keep the command alive past the period.
        backend.set_currents(np.array([0.0, 0.2, 0.0]))
        samples = _hold(backend, 0.4)
        assert samples[-1].current[1] == pytest.approx(0.2, abs=atol)
        assert backend.counters['watchdog_trips'] == 1 and backend.status().counters[
            'watchdog_trips'] == 1
    finally:
        backend.close()


@BOTH_BOARDS
def test_over_limit_command_is_clamped_by_the_board_and_reported(board_factory) -> None:
    board = board_factory()
    description = load_robot('goergen_3wire')
    backend = SerialBackend(description, str(board.link))
    backend.open()
    try:
        backend.set_currents(np.array([0.0, 0.0, 0.9]))     # beyond the 0.6 A channel limit
        s = _hold(backend, 0.05)[-1]
        assert s.current[2] == pytest.approx(0.6, abs=board.kind.current_atol)
        health = backend.health()
        assert health.level == HealthLevel.WARN and 'clamped' in health.message
        assert health.channel_levels[2] == HealthLevel.WARN
    finally:
        backend.close()


# Fault specs, and the host counters that must show the fault was met (and handled).
FAULTS = {
    'garbage': (('garbage:0.3',), ('rx_errors',)),
    'drop': (('drop:0.1',), ('retransmits',)),
    'duplicate': (('duplicate:0.3',), ('stale',)),
    'corrupt': (('corrupt:0.2',), ('rx_errors', 'retransmits')),
    'delay': (('delay:0.08',), ('retransmits', 'stale')),
    'all': (('garbage:0.1', 'drop:0.05', 'duplicate:0.1', 'corrupt:0.05'),
            ('rx_errors', 'retransmits', 'stale')),
}


@pytest.mark.parametrize('faults, evidence', FAULTS.values(), ids=FAULTS.keys())
def test_link_faults_are_survived(board_factory, faults: tuple, evidence: tuple) -> None:
    args = [a for f in faults for a in ('--fault', f)]
    board = board_factory('--seed', '7', *args)
    backend = SerialBackend(GOERGEN, str(board.link))
    _open(backend)
    ok = failed = 0
    seen = []
    commands = [np.array([0.2, 0.0, 0.1]), np.array([0.0, 0.3, 0.0])]
    try:
        end = time.monotonic() + 1.2
        k = 0
        while time.monotonic() < end:
            command = commands[(k // 20) % 2]
            k += 1
            try:                     # only BackendError may escape the backend
                backend.set_currents(command)
                s = backend.sample()
            except BackendError:
                failed += 1
                continue
            ok += 1
            seen.append((command, s))
    finally:
        backend.close()
    assert ok >= 5 and ok >= 10 * failed, (ok, failed, backend.counters)
    # Never a reading above what was commanded (no decoded garbage, currents safe), and the
    # measured currents follow the commands.
    measured = np.array([s.current for _, s in seen])
    assert np.all(measured <= 0.3 + 1e-3) and np.all(np.isfinite(measured))
    follows = [np.allclose(s.current, c, atol=2e-3) for c, s in seen]
    assert np.mean(follows) > 0.8
    for counter in evidence:
        assert backend.counters[counter] > 0, (counter, backend.counters)


@BOTH_BOARDS
def test_disconnect_raises_backend_error_then_reconnects_and_restores(board_factory):
    board = board_factory('--fault', 'disconnect:0.8:0.7')
    backend = SerialBackend(GOERGEN, str(board.link))
    backend.open()
    backend.set_currents(np.array([0.25, 0.0, 0.0]))
    t0 = time.monotonic()
    errors = []
    states = []
    try:
        while time.monotonic() - t0 < 3.0:
            try:
                s = backend.sample()
                states.append('up')
                # Either the command or zero (the board away or reset): never anything else,
                # but the image's regulator on its way between them (never above).
                atol = board.kind.current_atol
                if board.kind.name == 'emulator':
                    assert s.current[0] == pytest.approx(0.25, abs=atol) or s.current[0] < atol
                else:
                    assert s.current[0] <= 0.25 + atol
            except BackendError as exc:
                errors.append(str(exc))
                states.append('down')
                assert backend.health().level == HealthLevel.ERROR
                time.sleep(0.05)         # the node's backoff
        assert errors and any('link lost' in e or 'does not exist' in e for e in errors)
        first_down = states.index('down')
        assert 'up' in states[first_down:]                      # it came back
        assert backend.counters['reconnects'] >= 1
        # The reconnect made by a call re-applied the last command to the reset board.
        assert _hold(backend, 0.05)[-1].current[0] == pytest.approx(0.25, abs=atol)
        assert backend.health().level == HealthLevel.OK
    finally:
        backend.close()


@BOTH_BOARDS
def test_explicit_reopen_after_the_board_restarts(board_factory, tmp_path: Path) -> None:
    """The driver's replug path (close, open) is counted in health() as a reconnect."""
    board = board_factory('--seed', '1')
    backend = SerialBackend(GOERGEN, str(board.link))
    backend.open()
    assert backend.counters['reconnects'] == 0 and '0 reconnects' in backend.health().message
    backend.set_currents(np.array([0.1, 0.0, 0.0]))
    assert board.stop() == 0 and not board.link.exists()
    with pytest.raises(BackendError):
        for _ in range(3):
            backend.sample()
    assert backend.health().level == HealthLevel.ERROR
    again = Board(board.link, '--seed', '2', kind=board.kind.name)
    try:
        backend.open()
        s = backend.sample()
        np.testing.assert_allclose(s.current, 0.0, atol=board.kind.current_atol)  # starts at 0
        assert backend.counters['reconnects'] == 1
        assert '1 reconnects' in backend.health().message
        backend.close()
    finally:
        again.stop()


# a slow, lossy board (--command-latency, --sample-loss) -----------------------------------
STEP = 1e-3                  # s, the board's physics step


def _step_response(backend: SerialBackend, command: np.ndarray, channel: int,
                   level: float) -> tuple[float, float, float, float, list[Sample]]:
    """Command, then sample until channel ``channel`` crosses ``level`` [A].

    Returns the board times [s] of the last sample before the command, of the first sample
    after its SET_ACK, of the last sample on the old side and of the first on the new side,
    and the samples after the command.
    """
    rising = command[channel] > level
    t_before = backend.sample().hardware_time
    backend.set_currents(command)
    samples = [backend.sample()]
    deadline = time.monotonic() + 1.0
    while (samples[-1].current[channel] > level) != rising and time.monotonic() < deadline:
        time.sleep(2e-4)
        samples.append(backend.sample())
    assert (samples[-1].current[channel] > level) == rising, 'the command never showed'
    return (t_before, samples[0].hardware_time, samples[-2].hardware_time if len(samples) > 1
            else t_before, samples[-1].hardware_time, samples)


def test_measured_current_follows_a_command_command_latency_later(board_factory) -> None:
    board = board_factory('--command-latency', '0.03', '--seed', '2')
    backend = SerialBackend(GOERGEN, str(board.link))
    backend.open()
    delays, acked_before = [], []
    try:
        for _ in range(3):
            for command in (np.array([0.3, 0.0, 0.0]), np.zeros(3)):
                t_before, t_ack, t_old, t_new, samples = _step_response(backend, command, 0,
                                                                        0.15)
                # The command was received between the sample before it and the one after its
                # SET_ACK (to a physics step), and is in force from the step it arrives in:
                # so it arrived in (t_old - STEP, t_new]. Exact, whatever the machine's load.
                assert t_new > t_before + 0.03 - 1e-6, (t_before, t_new)
                assert t_old - STEP < t_ack + STEP + 0.03 + 1e-6, (t_ack, t_old)
                delays.append(t_new - t_before)
                # Acknowledged at once: the first sample after the SET_ACK still shows the old
                # current (unless the host stalled for the whole latency in between).
                acked_before.append((samples[0].current[0] > 0.15) != (command[0] > 0.15))
                assert np.all(np.array([s.current[0] for s in samples]) <= 0.3 + 1e-3)
    finally:
        backend.close()
    # about 30 ms: + the ~1 ms physics step and the host's round trips
    assert 0.03 < float(np.median(delays)) < 0.045, delays
    assert sum(acked_before) >= 4, acked_before
    assert backend.counters['retransmits'] == 0, backend.counters    # replies were not late


def test_backend_keeps_sampling_through_lost_samples(board_factory) -> None:
    board = board_factory('--sample-loss', '0.2', '--seed', '7')
    backend = SerialBackend(GOERGEN, str(board.link))
    backend.open()
    commands = [np.array([0.2, 0.0, 0.1]), np.array([0.0, 0.3, 0.0])]
    ok = failed = 0
    seen = []
    try:
        for k in range(150):
            command = commands[(k // 20) % 2]
            try:                     # only BackendError may escape the backend
                backend.set_currents(command)
                s = backend.sample()
            except BackendError:     # four losses in a row (p = 0.2**4 per sample)
                failed += 1
                continue
            ok += 1
            seen.append((command, s))
        assert board.proc.poll() is None
    finally:
        backend.close()
    board.stop()
    output = board.output
    assert ok >= 10 * failed, (ok, failed, backend.counters)
    # Each lost SAMPLE timed out and went out again (the same seq); about 0.2 / 0.8 per sample.
    retransmits = backend.counters['retransmits']
    assert 0.1 * 150 <= retransmits <= 0.45 * 150, backend.counters
    lost = int(output.split('stopped (')[1].split()[0])
    assert abs(retransmits - (lost - failed)) <= 5, (retransmits, lost, failed, output)
    # The samples that got through are fresh and follow the commands.
    follows = [np.allclose(s.current, c, atol=2e-3) for c, s in seen]
    assert np.mean(follows) > 0.8
    times = [s.hardware_time for _, s in seen]
    assert np.all(np.diff(times) >= 0.0)


# garbage, truncated frames and a reset, at the byte level -----------------------------------
class _RawLink:
    """The board's pty opened directly: frames out, parsed replies back."""

    def __init__(self, path: Path):
        import serial
        self.port = serial.Serial(str(path), timeout=0.05)
        self.parser = bp.FrameParser()

    def exchange(self, data: bytes, replies: int, within: float = 5.0) -> list:
        """Send ``data``; the first ``replies`` frames or frame errors that come back."""
        self.port.write(data)
        out: list = []
        deadline = time.monotonic() + within
        while len(out) < replies and time.monotonic() < deadline:
            out += self.parser.feed(self.port.read(4096))
        assert len(out) >= replies, (data.hex(), out)
        return out

    def close(self) -> None:
        self.port.close()


def _decoded(items: list) -> list:
    return [bp.decode_message(i) for i in items]


@BOTH_BOARDS
def test_garbage_and_truncated_frames_are_answered_and_spoil_nothing_after_them(board_factory):
    board = board_factory()
    link = _RawLink(board.link)
    try:
        ack = None
        for _ in range(50):             # a board still starting up misses the first HELLOs
            try:
                ack, = _decoded(link.exchange(bp.frame_message(bp.Hello(1, 500), 1), 1, 0.2))
                break
            except AssertionError:
                continue
        assert ack is not None and ack.result == bp.ErrorCode.OK
        # garbage before a frame: one error for the garbage chunk, then the frame's reply
        err, reply = _decoded(link.exchange(b'\x13\x37\x99' + bp.frame_message(
            bp.SetCurrents((0.2, 0.0, 0.0)), 2), 2))
        assert isinstance(err, bp.ErrorReply) and err.code == bp.ErrorCode.BAD_FRAMING
        assert isinstance(reply, bp.SetAck) and reply.result == bp.ErrorCode.OK
        # a truncated SET_CURRENTS (no end delimiter) is ended by the next frame's delimiter:
        # it is rejected and never applied; the next frame is answered normally
        cut = bp.frame_message(bp.SetCurrents((0.6, 0.6, 0.6)), 3)[:-6]
        err, keep = _decoded(link.exchange(cut + bp.frame_message(bp.Keepalive(), 4), 2))
        assert isinstance(err, bp.ErrorReply) and err.code in (
            bp.ErrorCode.BAD_FRAMING, bp.ErrorCode.BAD_CRC, bp.ErrorCode.BAD_LENGTH)
        assert isinstance(keep, bp.KeepaliveAck) and keep.result == bp.ErrorCode.OK
        # a flipped bit: BAD_CRC with the unknown seq
        spoiled = bytearray(bp.frame_message(bp.SetCurrents((0.6, 0.6, 0.6)), 5))
        spoiled[5] ^= 0x10
        err, = _decoded(link.exchange(bytes(spoiled), 1))
        assert err.code == bp.ErrorCode.BAD_CRC and link.parser.counters['frames'] >= 5
        time.sleep(0.1)
        sample, = _decoded(link.exchange(bp.frame_message(bp.SampleRequest(), 6), 1))
        currents = [ch.current for ch in sample.channels]
        np.testing.assert_allclose(currents, [0.2, 0.0, 0.0], atol=board.kind.current_atol)
        status, = _decoded(link.exchange(bp.frame_message(bp.StatusRequest(), 7), 1))
        assert status.counters['bad_crc'] >= 1 and status.counters['bad_framing'] >= 1
        assert status.counters['rx_frames'] == 5     # HELLO SET KEEPALIVE SAMPLE STATUS
    finally:
        link.close()


@pytest.mark.parametrize('board_kind', ['image'], indirect=True)
def test_board_reset_mid_run_is_greeted_again_and_the_command_restored(board_factory) -> None:
    """The MCU resets at board time 1.5 s (its link stays): NOT_READY, a new handshake, the
    last command applied again; the current never exceeds it."""
    board = board_factory('--reset-at', '1.5')
    backend = SerialBackend(GOERGEN, str(board.link))
    backend.open()
    atol = board.kind.current_atol
    try:
        backend.set_currents(np.array([0.25, 0.0, 0.0]))
        times, currents = [], []
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            s = backend.sample()
            times.append(s.hardware_time)
            currents.append(s.current[0])
            if len(times) > 1 and times[-1] < times[-2]:
                break                               # the board clock restarted
            time.sleep(0.005)
        assert times[-1] < times[-2], 'no reset seen'
        restored = _hold(backend, 0.3)
        assert restored[-1].current[0] == pytest.approx(0.25, abs=atol)
        assert max(currents + [s.current[0] for s in restored]) <= 0.25 + atol
        assert backend.counters['reconnects'] == 1, backend.counters
        assert backend.health().level == HealthLevel.OK
    finally:
        backend.close()


# closed loops through the image ------------------------------------------------------------
def _goergen_loop(robot):
    """Goergen: 15 deg of central angle towards φ = 0, the shipped controller."""
    from sma_control.loop import ControlLoop

    loop = ControlLoop(robot)
    loop.set_section_setpoint('s1', math.radians(15.0) / robot.sections[0].length, 0.0)
    return loop, math.radians(15.0), 0.0


def _fish_loop(robot):
    """The fish: the head segment's 20 deg step with the shipped calibration (thermal pair
    law), as sma_control's test_fish_step_and_preheat_floor runs it on the simulator."""
    from sma_control.loop import ControlLoop, LoopConfig, calibration_path
    from sma_control.self_sensing import SelfSensing

    sensing = SelfSensing.from_yaml(calibration_path('fish_3segment.yaml'), robot)
    loop = ControlLoop(robot, LoopConfig.from_description(robot, sensing=sensing))
    loop.set_section_setpoint('s1', math.radians(20.0) / robot.sections[0].length)
    return loop, math.radians(20.0), None


# robot: (controller setup, seconds of board time, RMS bound over the last 3 s [deg], largest
# true wire strain [1]: Goergen's ε_T is 4 %; the fish's wires are prestrained 7 % and the
# passive one is stretched by the bending by less than 0.2 %). The fish's bound is wider: at
# its 50 mA floor a voltage step of the 10-bit ADC (10 V scale) is 1.6 % of the wire voltage,
# and through the image the head settles 1.5-1.7 deg above its setpoint (firmware/README.md).
LOOPS = {'goergen_3wire': (_goergen_loop, 10.0, 1.5, 0.035),
         'fish_3segment': (_fish_loop, 8.0, 3.5, 0.072)}


@pytest.mark.timeout(150)
@pytest.mark.parametrize('board_kind', ['image'], indirect=True)
@pytest.mark.parametrize('robot_id', list(LOOPS))
def test_closed_loop_through_the_image_bends_the_true_robot(board_factory, tmp_path, robot_id):
    """sma_control's self-sensing controller, at 50 Hz on the board's samples, drives the
    robot through the firmware image (Goergen: the 328P, the fish: the 2560): the simulator's
    true bending of the first section reaches the setpoint (and its direction) and holds it,
    no wire strained too far. Measured: Goergen 15.2-15.3 deg for 15, RMS 0.21-0.33 deg; the
    fish 21.5-21.7 deg for 20, RMS 1.5-1.75 deg (on the simulator's own 12-bit ADC model
    sma_control's fish test settles within 0.4 deg)."""
    robot = load_robot(robot_id)
    setup, seconds, bound, strain_bound = LOOPS[robot_id]
    truth_path = tmp_path / 'truth.csv'
    board = board_factory('--robot', robot_id, '--truth-log', str(truth_path), '--seed', '7')
    loop, alpha, phi_target = setup(robot)
    backend = SerialBackend(robot, str(board.link))
    _open(backend)
    limits = np.array([w.max_current for w in robot.wires])
    t_last = None
    try:
        s = backend.sample()
        t_end = s.hardware_time + seconds
        while s.hardware_time < t_end:
            s = backend.sample()
            if t_last is not None and s.hardware_time - t_last < 0.02:
                time.sleep(0.002)
                continue
            dt = 0.02 if t_last is None else s.hardware_time - t_last
            t_last = s.hardware_time
            out = loop.update(s.resistance, s.current, dt, s.hardware_time)
            assert np.all(out.currents <= limits + 1e-9)
            backend.set_currents(out.currents)
    finally:
        backend.close()
    board.stop()
    rows = np.loadtxt(truth_path, delimiter=',', ndmin=2)
    t, theta, phi, strain = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, -1]
    held = t > t_last - 3.0                              # the last 3 s of control
    if phi_target is None:                               # a planar section: the angle
        err = np.degrees(np.abs(theta[held]) - alpha)
    else:
        err = np.degrees(np.hypot(theta[held] * np.cos(phi[held]) - alpha * np.cos(phi_target),
                                  theta[held] * np.sin(phi[held]) - alpha * np.sin(phi_target)))
    rms = float(np.sqrt(np.mean(err ** 2)))
    print(f'{robot_id} through the image: bending {np.degrees(np.abs(theta[held])).mean():.2f}'
          f' deg (setpoint {np.degrees(alpha):.1f}), RMS error {rms:.2f} deg, max strain '
          f'{strain.max():.4f}')
    assert rms < bound
    assert strain.max() < strain_bound
