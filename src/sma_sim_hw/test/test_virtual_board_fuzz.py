"""Property-based fuzzing of the board firmware: any byte stream, limits always hold."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st
from sma_description import load_robot

from sma_hardware_interface import board_protocol as bp
from sma_sim_hw.robot_sim import RobotSim
from sma_sim_hw.virtual_board import BoardCore

DESCRIPTION = load_robot('goergen_3wire')
LIMITS = np.array([w.max_current for w in DESCRIPTION.wires])

REQUESTS = st.one_of(
    st.builds(bp.Hello, st.integers(0, 2), st.sampled_from([0, 5, 10, 100, 200, 65535])),
    st.builds(bp.SetCurrents, st.lists(st.floats(0.0, 6.5), min_size=1, max_size=5)
              .map(tuple)),
    st.just(bp.SampleRequest()), st.just(bp.Keepalive()), st.just(bp.StatusRequest()))

CHUNKS = st.one_of(
    st.binary(max_size=64),
    st.tuples(REQUESTS, st.integers(0, 0xFFFE)).map(lambda r: bp.frame_message(*r)),
    st.tuples(st.integers(0, 255), st.integers(0, 0xFFFF), st.binary(max_size=40))
    .map(lambda r: bp.encode_frame(*r)))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(CHUNKS, st.floats(0.0, 0.02)), max_size=25))
def test_any_stream_never_raises_never_exceeds_limits_and_replies_validly(stream) -> None:
    core = BoardCore(RobotSim(DESCRIPTION, seed=0), LIMITS, watchdog_ms=50)
    now = 0.0
    for chunk, dt in stream:
        now += dt
        core.advance(now)
        replies = core.receive(chunk, now)
        assert np.all(core.applied <= LIMITS + 1e-12) and np.all(core.applied >= 0.0)
        if not core.ready:
            assert np.all(core.applied == 0.0)
        for wire in replies:
            items = bp.FrameParser().feed(wire)
            assert len(items) == 1 and isinstance(items[0], bp.Frame)
            assert items[0].type & 0x80                    # only replies leave the board
            bp.decode_message(items[0])                      # and they decode
    core.advance(now + 0.21)
    assert np.all(core.applied == 0.0)                       # the watchdog (or not ready)
