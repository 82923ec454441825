"""The board emulator: firmware logic in-process on the real physics, and the pty process."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import serial
from hypothesis import HealthCheck, given, settings, strategies as st
from sma_description import load_robot

from sma_hardware_interface import board_protocol as bp
from sma_sim_hw.link import LinkConfig, LinkModel
from sma_sim_hw.robot_sim import RobotSim
from sma_sim_hw.virtual_board import (BoardCore, FaultConfig, FaultInjector, parse_fault)


def _board(robot: str = 'goergen_3wire', **kw) -> tuple[BoardCore, RobotSim]:
    d = load_robot(robot)
    sim = RobotSim(d, seed=1)
    return BoardCore(sim, [w.max_current for w in d.wires], **kw), sim


def _ask(core: BoardCore, msg: bp.Message, seq: int, now: float) -> list[bp.Message]:
    out = []
    for wire in core.receive(bp.frame_message(msg, seq), now):
        (frame,) = bp.FrameParser().feed(wire)
        assert frame.seq == seq
        out.append(bp.decode_message(frame))
    return out


def test_handshake_reports_capabilities_of_the_description() -> None:
    core, _ = _board('fish_3segment', watchdog_ms=150, firmware='fw-test')
    (ack,) = _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 0), 1, 0.0)
    assert ack == bp.HelloAck(bp.ErrorCode.OK, bp.PROTOCOL_VERSION, 12, 150, 'fw-test',
                              (0.6,) * 6)
    (ack,) = _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 80), 2, 0.0)
    assert ack.watchdog_ms == 80 and core.ready


def test_hello_with_wrong_version_or_watchdog_is_refused() -> None:
    core, _ = _board()
    (ack,) = _ask(core, bp.Hello(99, 100), 1, 0.0)
    assert ack.result == bp.ErrorCode.BAD_VERSION and not core.ready
    (ack,) = _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 5), 2, 0.0)
    assert ack.result == bp.ErrorCode.BAD_VALUE and not core.ready


def test_commands_before_hello_are_not_ready_and_leave_currents_zero() -> None:
    core, _ = _board()
    (err,) = _ask(core, bp.SetCurrents((0.3, 0.3, 0.3)), 1, 0.0)
    assert err == bp.ErrorReply(bp.ErrorCode.NOT_READY, bp.MsgType.SET_CURRENTS)
    (ack,) = _ask(core, bp.Keepalive(), 2, 0.0)
    assert ack.result == bp.ErrorCode.NOT_READY
    np.testing.assert_array_equal(core.applied, 0.0)


def test_over_limit_request_is_clamped_applied_and_reported() -> None:
    core, _ = _board()
    _ask(core, bp.Hello(), 1, 0.0)
    (ack,) = _ask(core, bp.SetCurrents((0.3, 0.9, 0.6)), 2, 0.0)
    assert ack.result == bp.ErrorCode.OVER_LIMIT and ack.clamped == 0b010
    np.testing.assert_allclose(ack.applied, (0.3, 0.6, 0.6), atol=1e-12)
    np.testing.assert_allclose(core.applied, (0.3, 0.6, 0.6), atol=1e-12)
    (sample,) = _ask(core, bp.SampleRequest(), 3, 0.01)
    assert bp.BoardFlags.CLAMPED in sample.flags
    assert bp.ChannelFlags.CLAMPED in sample.channels[1].flags
    assert core.counters['clamps'] == 1


def test_measured_current_and_resistance_follow_the_physics() -> None:
    core, sim = _board()
    _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 5000), 1, 0.0)
    _ask(core, bp.SetCurrents((0.5, 0.0, 0.0)), 2, 0.0)
    (first,) = _ask(core, bp.SampleRequest(), 3, 0.05)
    r_cold = first.channels[0].resistance
    truth_cold = sim.truth().resistance[0]
    # Current within the ADC step (0.25 mA) plus noise; resistance within 0.2 % of the truth
    # (2 mV voltage LSB and 1 mV noise over 3.4 V).
    assert first.channels[0].current == pytest.approx(0.5, abs=1e-3)
    assert r_cold == pytest.approx(truth_cold, rel=2e-3)
    assert np.isnan(first.channels[1].resistance)
    assert bp.ChannelFlags.NO_SENSE in first.channels[1].flags
    assert first.time == pytest.approx(0.05, abs=1e-6)
    (later,) = _ask(core, bp.SampleRequest(), 4, 2.0)
    assert sim.time == pytest.approx(2.0, abs=1e-6) and later.time == pytest.approx(2.0)
    truth_hot = sim.truth().resistance[0]
    assert abs(truth_hot - truth_cold) > 0.02            # the wire transformed
    assert later.channels[0].resistance - r_cold == pytest.approx(truth_hot - truth_cold,
                                                                  abs=0.01)


def test_watchdog_zeroes_every_channel_after_silence() -> None:
    core, sim = _board()
    _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 100), 1, 0.0)
    _ask(core, bp.SetCurrents((0.3, 0.2, 0.1)), 2, 0.0)
    core.advance(0.09)
    assert core.applied.tolist() == [0.3, 0.2, 0.1]
    _ask(core, bp.Keepalive(), 3, 0.09)               # a keepalive feeds the watchdog
    core.advance(0.18)
    assert not core.tripped
    core.advance(0.195)
    assert core.tripped and core.applied.tolist() == [0.0, 0.0, 0.0]
    assert sim.truth().current.tolist() == [0.0, 0.0, 0.0]
    (status,) = _ask(core, bp.StatusRequest(), 4, 0.2)
    assert bp.BoardFlags.WATCHDOG_TRIPPED in status.flags
    assert status.counters['watchdog_trips'] == 1
    _ask(core, bp.SetCurrents((0.1, 0.0, 0.0)), 5, 0.25)
    assert not core.tripped and core.applied[0] == pytest.approx(0.1)


def test_repeated_seq_is_answered_from_cache_without_re_executing() -> None:
    core, _ = _board()
    _ask(core, bp.Hello(), 1, 0.0)
    first = _ask(core, bp.SampleRequest(), 2, 0.01)
    again = _ask(core, bp.SampleRequest(), 2, 0.5)
    assert again == first and core.counters['duplicates'] == 1
    assert _ask(core, bp.SampleRequest(), 3, 0.5)[0].time == pytest.approx(0.5, abs=1e-3)


def test_error_frames_for_bad_crc_length_and_type() -> None:
    core, _ = _board()
    wire = bytearray(bp.frame_message(bp.Hello(), 7))
    wire[3] ^= 0x10
    (reply,) = core.receive(bytes(wire), 0.0)
    (frame,) = bp.FrameParser().feed(reply)
    assert frame.seq == bp.SEQ_UNKNOWN
    assert bp.decode_message(frame).code in (bp.ErrorCode.BAD_CRC, bp.ErrorCode.BAD_FRAMING)
    (err,) = [bp.decode_message(f) for r in core.receive(bp.encode_frame(0x42, 8), 0.0)
              for f in bp.FrameParser().feed(r)]
    assert err == bp.ErrorReply(bp.ErrorCode.UNKNOWN_TYPE, 0x42)
    (err,) = [bp.decode_message(f) for r in core.receive(
        bp.encode_frame(bp.MsgType.HELLO, 9, b'\x01'), 0.0) for f in bp.FrameParser().feed(r)]
    assert err == bp.ErrorReply(bp.ErrorCode.BAD_LENGTH, bp.MsgType.HELLO)
    _ask(core, bp.Hello(), 10, 0.0)
    (err,) = _ask(core, bp.SetCurrents((0.1, 0.1)), 11, 0.0)
    assert err == bp.ErrorReply(bp.ErrorCode.BAD_LENGTH, bp.MsgType.SET_CURRENTS, 2)
    assert core.counters['bad_length'] == 2 and core.counters['unknown_type'] == 1


def test_broken_wire_reads_open_circuit() -> None:
    core, sim = _board()
    _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 5000), 1, 0.0)
    sim.break_wire('w2')
    _ask(core, bp.SetCurrents((0.2, 0.2, 0.0)), 2, 0.0)
    (sample,) = _ask(core, bp.SampleRequest(), 3, 0.02)
    assert bp.ChannelFlags.OPEN in sample.channels[1].flags
    assert np.isnan(sample.channels[1].resistance)
    assert bp.ChannelFlags.OPEN not in sample.channels[0].flags


@pytest.mark.parametrize('spec, field, value', [
    ('garbage:0.5', 'garbage', 0.5), ('drop:0.1', 'drop', 0.1),
    ('duplicate:1', 'duplicate', 1.0), ('corrupt:0.01', 'corrupt', 0.01),
    ('delay:0.02', 'delay', 0.02), ('disconnect:1.5:0.5', 'disconnects', [(1.5, 0.5)])])
def test_fault_specs_parse(spec: str, field: str, value: object) -> None:
    config = FaultConfig()
    parse_fault(spec, config)
    assert getattr(config, field) == value


@pytest.mark.parametrize('spec', ['drop:2', 'drop:x', 'noise:0.1', 'delay:-1',
                                  'disconnect:1', 'disconnect:1:0'])
def test_bad_fault_specs_are_refused(spec: str) -> None:
    with pytest.raises(ValueError, match=repr(spec.split(':')[0]) if spec.startswith('noise')
                       else 'bad fault spec'):
        parse_fault(spec, FaultConfig())


def test_fault_injector_is_seeded_and_spoils_at_the_given_rate() -> None:
    frame = bp.frame_message(bp.SampleRequest(), 1)
    counts = []
    for _ in range(2):
        inj = FaultInjector(FaultConfig(drop=0.3), seed=5)
        for k in range(2000):
            inj.outgoing(frame, 0.0)
        counts.append(len(inj.queue))
    assert counts[0] == counts[1]
    assert counts[0] / 2000 == pytest.approx(0.7, abs=0.04)
    inj = FaultInjector(FaultConfig(delay=0.05), seed=0)
    inj.outgoing(frame, 1.0)
    assert inj.due(1.04) == b'' and inj.due(1.05) == frame


# -- a slow, lossy board (LinkModel) --------------------------------------------------------

def _slow_board(seed: int = 0, **link: float) -> tuple[BoardCore, RobotSim]:
    return _board(link=LinkModel(LinkConfig(**link), seed=seed))


def test_delayed_command_reaches_the_wires_after_the_latency_clamped_and_acked_at_once():
    core, sim = _slow_board(command_latency=0.03)
    _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 5000), 1, 0.0)
    (ack,) = _ask(core, bp.SetCurrents((0.3, 0.9, 0.0)), 2, 0.0105)
    # Acknowledged on receipt, with the clamp already applied to what will reach the wires.
    assert ack.result == bp.ErrorCode.OVER_LIMIT and ack.clamped == 0b010
    np.testing.assert_allclose(ack.applied, (0.3, 0.6, 0.0), atol=1e-12)
    np.testing.assert_array_equal(core.applied, 0.0)
    core.advance(0.0404)
    np.testing.assert_array_equal(core.applied, 0.0)
    np.testing.assert_array_equal(sim.truth().current, 0.0)
    core.advance(0.0405)                                   # arrival: 0.0105 + 0.03
    np.testing.assert_allclose(core.applied, (0.3, 0.6, 0.0), atol=1e-12)
    core.advance(0.042)
    np.testing.assert_allclose(sim.truth().current, (0.3, 0.6, 0.0), atol=1e-12)
    (sample,) = _ask(core, bp.SampleRequest(), 3, 0.042)
    assert bp.ChannelFlags.CLAMPED in sample.channels[1].flags
    assert sample.channels[1].current == pytest.approx(0.6, abs=1e-3)   # never above the limit
    _ask(core, bp.SetCurrents((0.0, 0.0, 0.0)), 4, 0.05)
    core.advance(0.0795)
    assert core.applied[0] == pytest.approx(0.3)
    core.advance(0.08)
    np.testing.assert_array_equal(core.applied, 0.0)


def test_jittered_commands_arrive_within_latency_plus_jitter_and_in_order() -> None:
    core, _ = _slow_board(seed=3, command_latency=0.01, jitter=0.02)
    _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 5000), 1, 0.0)
    sent = []                                              # (time [s], value [A])
    seen = []                                              # (time [s], applied [A])
    for k in range(1, 400):
        now = k * 1e-3
        if k <= 60:                                        # rising commands, one per ms
            value = k * 0.005
            _ask(core, bp.SetCurrents((value, 0.0, 0.0)), k + 1, now)
            sent.append((now, value))
        core.advance(now)
        seen.append((now, float(core.applied[0])))
    times, applied = np.array(seen).T
    assert np.all(np.diff(applied) >= 0.0)                 # order kept: never an older one
    assert applied[-1] == pytest.approx(0.3)
    # A command is in force once it (or a later one) arrived; a later one never arrives first.
    delays = np.array([times[np.argmax(applied >= v - 1e-9)] - t for t, v in sent])
    assert delays.min() >= 0.01 - 1e-9 and delays.max() <= 0.03 + 1e-9
    assert delays.max() - delays.min() > 0.01              # the jitter is there


def test_watchdog_and_hello_discard_commands_still_on_their_way() -> None:
    core, sim = _slow_board(command_latency=0.3)
    _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 100), 1, 0.0)
    _ask(core, bp.SetCurrents((0.3, 0.0, 0.0)), 2, 0.0)    # feeds the watchdog on receipt
    core.advance(0.1)
    assert not core.tripped
    core.advance(0.11)                                     # the board clock runs the watchdog
    assert core.tripped and core.counters['watchdog_trips'] == 1
    core.advance(0.5)                                      # past the arrival: nothing comes
    np.testing.assert_array_equal(core.applied, 0.0)
    np.testing.assert_array_equal(sim.truth().current, 0.0)
    # Keepalives keep a delayed command alive; a HELLO (reset) voids one on its way.
    _ask(core, bp.SetCurrents((0.2, 0.0, 0.0)), 3, 0.5)
    for k, t in enumerate(np.arange(0.55, 0.85, 0.05)):
        _ask(core, bp.Keepalive(), 4 + k, t)
        core.advance(t)
    assert not core.tripped and core.applied[0] == pytest.approx(0.2)
    _ask(core, bp.SetCurrents((0.4, 0.0, 0.0)), 20, 0.9)
    _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 5000), 21, 1.0)
    core.advance(1.5)
    np.testing.assert_array_equal(core.applied, 0.0)


def test_sample_shows_the_wires_as_they_were_measurement_latency_ago() -> None:
    core, sim = _slow_board(measurement_latency=0.05)
    _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 5000), 1, 0.0)
    truth = {}
    for k in range(1, 801):                                # 1 ms steps, as the real-time loop
        core.advance(k * 1e-3)
        truth[k] = sim.truth().resistance[0]
        if k == 30:                                        # nothing that old: power-up reading
            (early,) = _ask(core, bp.SampleRequest(), 2, 0.03)
        elif k == 100:
            _ask(core, bp.SetCurrents((0.5, 0.0, 0.0)), 3, 0.1)
        elif k == 120:
            (before,) = _ask(core, bp.SampleRequest(), 4, 0.12)
    assert early.time == 0.0 and early.channels[0].current == pytest.approx(0.0, abs=1e-3)
    # The reading of 0.07 s: no current yet, and judged against the currents of then (not OPEN).
    assert before.time == pytest.approx(0.07, abs=1.5e-3)
    assert before.channels[0].current == pytest.approx(0.0, abs=1e-3)
    assert bp.ChannelFlags.OPEN not in before.channels[0].flags
    assert bp.BoardFlags.READY in before.flags
    (late,) = _ask(core, bp.SampleRequest(), 5, 0.8)
    assert late.time == pytest.approx(0.75, abs=1.5e-3)
    assert late.channels[0].current == pytest.approx(0.5, abs=1e-3)
    # R falls by about 1 Ω/s here: the sample is the truth of 50 ms ago, not of now.
    r = late.channels[0].resistance
    assert r == pytest.approx(truth[round(late.time * 1e3)], abs=0.01)
    assert r - truth[800] > 0.03


def test_jittered_samples_are_within_latency_plus_jitter_and_never_go_back() -> None:
    core, _ = _slow_board(seed=2, measurement_latency=0.01, jitter=0.02)
    _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 5000), 1, 0.0)
    ages, times = [], []
    for k in range(100, 600):
        now = k * 1e-3
        (s,) = _ask(core, bp.SampleRequest(), k, now)
        ages.append(now - s.time)
        times.append(s.time)
    assert min(ages) >= 0.01 - 1e-6 and max(ages) <= 0.03 + 1e-3
    assert max(ages) - min(ages) > 0.01
    assert np.all(np.diff(times) >= 0.0)


@pytest.mark.parametrize('link', [dict(sample_loss=0.2),
                                  dict(sample_loss=0.2, measurement_latency=0.005)],
                         ids=['loss', 'loss+latency'])
def test_lost_sample_requests_get_no_reply_at_the_seeded_rate(link: dict) -> None:
    counts = []
    for _ in range(2):
        core, _ = _slow_board(seed=11, **link)
        _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 5000), 1, 0.0)
        rx0 = core.counters['rx_frames']
        lost_seqs = []
        for k in range(2000):
            now = 0.01 + k * 1e-3
            if not _ask(core, bp.SampleRequest(), k + 2, now):
                lost_seqs.append(k + 2)
        counts.append(len(lost_seqs))
        # Lost on the way: the board never saw them (not counted, not cached).
        assert core.link.lost == len(lost_seqs)
        assert core.counters['rx_frames'] - rx0 == 2000 - len(lost_seqs)
        # Keepalives and commands are never lost.
        assert _ask(core, bp.Keepalive(), 3000, 2.1) and _ask(core, bp.SetCurrents((0.1,) * 3),
                                                              3001, 2.1)
    assert counts[0] == counts[1]                           # seeded
    assert counts[0] / 2000 == pytest.approx(0.2, abs=0.03)


def test_retransmitted_lost_sample_is_answered_afresh_and_duplicates_from_the_cache() -> None:
    core, _ = _slow_board(seed=5, sample_loss=0.5)
    _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 5000), 1, 0.0)
    now, seq = 0.01, 2
    while _ask(core, bp.SampleRequest(), seq, now):        # until one is lost
        seq += 1
    replies: list = []
    while not replies:                                      # the host retransmits, same seq
        now += 0.05
        replies = _ask(core, bp.SampleRequest(), seq, now)
    assert replies[0].time == pytest.approx(now, abs=1e-3)  # executed when it got through
    assert core.counters['duplicates'] == 0
    again: list = []
    while not again:                                        # a duplicate of an answered one
        again = _ask(core, bp.SampleRequest(), seq, now + 0.5)
    assert again == replies and core.counters['duplicates'] == 1


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(latency=st.floats(0.0, 0.3), jitter=st.floats(0.0, 0.05), seed=st.integers(0, 99),
       commands=st.lists(st.tuples(st.lists(st.floats(0.0, 6.5), min_size=3, max_size=3),
                                   st.floats(0.0, 0.05), st.booleans()), max_size=30))
def test_delayed_commands_never_bypass_the_clamp_or_the_watchdog(latency, jitter, seed,
                                                                 commands) -> None:
    core, sim = _slow_board(seed=seed, command_latency=latency, jitter=jitter)
    limits = np.asarray(core.limits)
    _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 50), 1, 0.0)
    now = 0.0
    for k, (currents, gap, hello) in enumerate(commands):
        now += gap
        core.advance(now)
        msg = bp.Hello(bp.PROTOCOL_VERSION, 50) if hello and k % 5 == 0 else \
            bp.SetCurrents(tuple(currents))
        _ask(core, msg, k + 2, now)
        assert np.all(core.applied <= limits + 1e-12) and np.all(core.applied >= 0.0)
        assert np.all(np.asarray(sim.truth().current) <= limits + 1e-12)
    # Silence: the board's watchdog zeroes every channel, and nothing on its way comes back.
    for t in np.arange(now, now + latency + jitter + 0.1, 1e-3):
        core.advance(t)
        assert np.all(core.applied <= limits + 1e-12)
    np.testing.assert_array_equal(core.applied, 0.0)


class _CountingPhysics:
    """RobotSim, counting its measure() calls."""

    def __init__(self, sim: RobotSim):
        self.sim, self.measures = sim, 0

    @property
    def time(self) -> float:
        return self.sim.time

    def step(self, currents, dt: float) -> None:
        self.sim.step(currents, dt)

    def measure(self):
        self.measures += 1
        return self.sim.measure()


@pytest.mark.parametrize('link, per_step', [
    (LinkConfig(), False), (LinkConfig(command_latency=0.02, sample_loss=0.1), False),
    (LinkConfig(measurement_latency=0.01), True), (LinkConfig(jitter=0.001), True)],
    ids=['ideal', 'command-latency+loss', 'measurement-latency', 'jitter'])
def test_a_reading_per_physics_step_only_when_samples_show_the_past(link, per_step) -> None:
    d = load_robot('goergen_3wire')
    physics = _CountingPhysics(RobotSim(d, seed=1))
    core = BoardCore(physics, [w.max_current for w in d.wires], link=LinkModel(link))
    _ask(core, bp.Hello(bp.PROTOCOL_VERSION, 5000), 1, 0.0)
    for k in range(1, 501):                                # as the real-time loop does
        core.advance(k * 1e-3)
    assert physics.measures == (pytest.approx(500, abs=2) if per_step else 0)


# -- the process ------------------------------------------------------------------------------

def _run(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'sma_sim_hw.virtual_board', *args],
                          capture_output=True, text=True, timeout=timeout)


def test_help_exits_zero() -> None:
    result = _run('--help')
    assert result.returncode == 0 and '--fault' in result.stdout and '--link' in result.stdout
    for option in ('--command-latency', '--measurement-latency', '--jitter', '--sample-loss'):
        assert option in result.stdout


@pytest.mark.parametrize('args, reason', [
    ((), 'required: --link'),
    (('--link', '{tmp}/link', '--fault', 'bogus:1'), "unknown fault 'bogus'"),
    (('--link', '{tmp}/link', '--fault', 'drop:7'), 'bad fault spec'),
    (('--link', '{tmp}/link', '--watchdog-ms', '0'), '--watchdog-ms'),
    (('--link', '/nonexistent_dir/x'), 'directory does not exist'),
    (('--link', '{tmp}/link', '--robot', 'no_such_robot'), 'no_such_robot'),
    (('--link', '{tmp}/link', '--command-latency', '-0.01'),
     '--command-latency must be in [0, 1] s, got -0.01'),
    (('--link', '{tmp}/link', '--measurement-latency', 'nan'),
     '--measurement-latency must be in [0, 1] s, got nan'),
    (('--link', '{tmp}/link', '--jitter', '2'), '--jitter must be in [0, 1] s, got 2.0'),
    (('--link', '{tmp}/link', '--command-latency', '0.8', '--jitter', '0.3'),
     '--command-latency plus --jitter must not exceed 1 s'),
    (('--link', '{tmp}/link', '--sample-loss', '1'), '--sample-loss must be in [0, 1), got 1.0'),
    (('--link', '{tmp}/link', '--sample-loss', 'lots'), "invalid float value: 'lots'"),
], ids=['no-link', 'unknown-fault', 'bad-rate', 'watchdog', 'no-dir', 'bad-robot',
        'command-latency', 'measurement-latency-nan', 'jitter', 'latency-plus-jitter',
        'sample-loss-1', 'sample-loss-text'])
def test_bad_arguments_exit_2_with_a_reason(args: tuple, reason: str, tmp_path: Path) -> None:
    result = _run(*(a.format(tmp=tmp_path) for a in args))
    assert result.returncode == 2
    assert reason in result.stderr
    assert len([line for line in result.stderr.splitlines() if 'error:' in line]) == 1
    assert not os.path.lexists(tmp_path / 'link')


def test_process_serves_a_pty_replaces_stale_link_and_cleans_up(tmp_path: Path) -> None:
    link = tmp_path / 'board'
    os.symlink('/nonexistent/stale', link)
    proc = subprocess.Popen([sys.executable, '-m', 'sma_sim_hw.virtual_board', '--link',
                             str(link), '--seed', '3'], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        line = proc.stdout.readline()
        assert f'listening on {link} -> /dev/pts/' in line
        assert os.readlink(link).startswith('/dev/pts/')
        with serial.Serial(str(link), 1_000_000, timeout=1.0) as port:
            port.write(bp.frame_message(bp.Hello(bp.PROTOCOL_VERSION, 500), 1))
            parser = bp.FrameParser()
            frames: list = []
            deadline = time.monotonic() + 5.0
            while not frames and time.monotonic() < deadline:
                frames = [f for f in parser.feed(port.read(max(port.in_waiting, 1)))
                          if isinstance(f, bp.Frame)]
            ack = bp.decode_message(frames[0])
            assert ack.result == bp.ErrorCode.OK and ack.channel_count == 3
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
        assert not os.path.lexists(link)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def test_process_refuses_a_link_path_that_is_a_regular_file(tmp_path: Path) -> None:
    path = tmp_path / 'file'
    path.write_text('keep me')
    result = _run('--link', str(path))
    assert result.returncode == 2 and 'not a symlink' in result.stderr
    assert path.read_text() == 'keep me'
