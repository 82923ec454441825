"""Tests of the sim backend (sma_sim_hw.sim_backend), as the registry finds it."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from sma_description import load_robot
from sma_hardware_interface import (Backend, BackendConfigError, BackendError, HealthLevel,
                                    Sample, backend_class, create_backend)
from sma_sim_hw.sim_backend import SimBackend


@pytest.fixture(params=['lazy', 'thread'])
def backend(request):
    b = SimBackend(load_robot('goergen_3wire'), physics_rate=1000.0, seed=0,
                   physics_mode=request.param)
    yield b
    b.close()


class FakeClock:
    """A settable monotonic clock [s] for deterministic tests of the lazy physics."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def lazy():
    clock = FakeClock()
    b = SimBackend(load_robot('goergen_3wire'), physics_rate=1000.0, seed=0, clock=clock)
    b.open()
    yield b, clock
    b.close()


def test_sim_is_registered_by_this_package_and_satisfies_the_protocol(backend):
    assert backend_class('sim') is SimBackend
    assert isinstance(backend, Backend)
    assert backend.channel_count == 3


def test_bad_physics_rate_rejected():
    with pytest.raises(BackendConfigError, match='physics_rate'):
        SimBackend(load_robot('goergen_3wire'), physics_rate=10.0)


def test_calls_before_open_raise_backend_error(backend):
    with pytest.raises(BackendError, match='not open'):
        backend.sample()


def test_physics_runs_in_real_time_not_faster(backend):
    backend.open()
    t0, s0 = time.monotonic(), backend.sample().hardware_time
    time.sleep(0.5)
    t1, s1 = time.monotonic(), backend.sample().hardware_time
    # never ahead of the wall clock; lazy: up to date at every sample; thread: behind by what
    # the scheduler withheld from it (a load of 10 on 2 cores costs it a third of the time)
    assert s1 - s0 <= (t1 - t0) + 2e-3
    assert s1 - s0 >= (0.8 if backend.physics_mode == 'lazy' else 0.5) * (t1 - t0)


def test_set_current_is_measured_and_heats_the_wire(backend):
    backend.open()
    backend.set_currents(np.array([0.45, 0.02, 0.0]))
    time.sleep(0.05)
    s = backend.sample()
    assert isinstance(s, Sample)
    np.testing.assert_allclose(s.current, [0.45, 0.02, 0.0], atol=1e-3)
    assert math.isnan(s.resistance[2])           # no current: nothing to measure
    r0, t0 = s.resistance[0], s.hardware_time
    deadline = time.monotonic() + 30.0          # 1.5 s of physics, however busy the machine
    while backend.sample().hardware_time < t0 + 1.5 and time.monotonic() < deadline:
        time.sleep(0.05)
    s = backend.sample()
    # the heated wire's resistance responds (its sign is the calibrated physics' business:
    # resistivity rises with temperature, falls with the phase change) and the backend
    # reports what the physics has, through the ADC
    assert abs(s.resistance[0] / r0 - 1.0) > 0.01
    truth = backend.truth()
    assert truth.temperature[0] > truth.temperature[1] + 10.0
    np.testing.assert_allclose(s.resistance[0], truth.resistance[0], rtol=5e-3)


def test_close_zeroes_and_is_idempotent(backend):
    backend.open()
    backend.set_currents(np.array([0.3, 0.0, 0.0]))
    backend.close()
    backend.close()
    np.testing.assert_allclose(backend.applied_currents(), 0.0)


def test_link_down_raises_and_recovers(backend):
    backend.open()
    backend.link_down = True
    assert backend.health().level == HealthLevel.ERROR
    with pytest.raises(BackendError, match='link down'):
        backend.sample()
    with pytest.raises(BackendError):
        backend.set_currents(np.zeros(3))
    backend.close()
    with pytest.raises(BackendError):
        backend.open()
    backend.link_down = False
    backend.open()
    assert backend.health().level == HealthLevel.OK
    backend.sample()


def test_broken_wire_reads_no_current_and_channel_error(backend):
    backend.open()
    backend.break_wire('w2')
    backend.set_currents(np.array([0.1, 0.1, 0.1]))
    time.sleep(0.05)
    s = backend.sample()
    assert abs(s.current[1]) < 1e-3 and not math.isfinite(s.resistance[1])
    h = backend.health()
    assert h.channel_levels[1] == HealthLevel.ERROR and h.level == HealthLevel.ERROR


def test_create_backend_passes_params():
    b = create_backend('sim', load_robot('fish_3segment'), physics_rate=500.0, seed=3)
    assert b.dt == pytest.approx(2e-3) and b.channel_count == 6
    b.close()


def test_bad_physics_mode_rejected():
    with pytest.raises(BackendConfigError, match="physics_mode .*'turbo'"):
        SimBackend(load_robot('goergen_3wire'), physics_mode='turbo')


def test_lazy_physics_steps_only_what_is_due_never_ahead(lazy):
    b, clock = lazy
    clock.t += 0.0099                           # 9.9 ms: nine 1 ms steps are complete
    assert b.sample().hardware_time == pytest.approx(0.009, abs=1e-12)
    assert b.steps == 9
    s = b.sample()                              # no time passed: same sample, no step
    assert b.steps == 9 and s is b.sample()
    clock.t += 0.0001
    assert b.sample().hardware_time == pytest.approx(0.010, abs=1e-12)


def test_lazy_command_applies_from_the_next_step_that_starts_after_it(lazy):
    """Exactly as RobotSim stepped by hand: 11 steps at the old, 9 at the new currents."""
    from sma_sim_hw.robot_sim import RobotSim
    b, clock = lazy
    on = np.array([0.4, 0.02, 0.02])
    clock.t += 0.0105                           # mid-step 11 (0-based 10)
    b.set_currents(on)
    clock.t += 0.0100                           # sampled late: 20 steps due
    b.sample()
    ref = RobotSim(load_robot('goergen_3wire'), seed=0)
    for k in range(20):
        ref.step(np.zeros(3) if k < 11 else on, 1e-3)
    got, want = b.truth(), ref.truth()
    assert b.steps == 20
    np.testing.assert_allclose(got.temperature, want.temperature, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.current, on, atol=1e-12)
    assert want.temperature[0] > 293.15     # the reference did heat: the check has teeth


def test_lazy_catch_up_is_capped_and_dropped_time_counted(lazy):
    b, clock = lazy
    clock.t += 5.0
    b.sample()
    assert b.steps == 1000                      # LAZY_MAX_CATCH_UP = 1 s at 1 kHz
    assert b.dropped_time == pytest.approx(4.0, abs=1e-9)
    clock.t += 0.002
    b.sample()
    assert b.steps == 1002


def test_lazy_close_freezes_physics_and_open_resumes_from_its_state(lazy):
    b, clock = lazy
    clock.t += 0.05
    b.sample()
    b.close()
    clock.t += 10.0                             # closed: no physics, nothing dropped
    b.open()
    clock.t += 0.003
    assert b.sample().hardware_time == pytest.approx(0.053, abs=1e-12)
    assert b.dropped_time == 0.0


# the link: delay, jitter, loss --------------------------------------------------------------
def _linked(clock: FakeClock, **link: float) -> SimBackend:
    b = SimBackend(load_robot('goergen_3wire'), physics_rate=1000.0, seed=0, clock=clock,
                   **link)
    b.open()
    return b


def test_command_latency_delays_the_current_at_the_wires():
    clock = FakeClock()
    b = _linked(clock, command_latency=0.02)
    try:
        clock.t += 0.1
        b.sample()
        b.set_currents(np.array([0.3, 0.0, 0.0]))       # sent at 0.100 s: arrives at 0.120 s
        for dt, expected in ((0.0195, 0.0), (0.0025, 0.3)):
            clock.t += dt
            assert b.truth().current[0] == pytest.approx(expected, abs=1e-12), dt
    finally:
        b.close()


def test_measurement_latency_shows_the_wires_as_they_were():
    clock = FakeClock()
    b = _linked(clock, measurement_latency=0.03)
    try:
        clock.t += 0.1
        b.set_currents(np.array([0.3, 0.0, 0.0]))
        clock.t += 0.02
        assert b.truth().current[0] == pytest.approx(0.3)
        assert b.sample().current[0] == pytest.approx(0.0, abs=0.005)   # the past: no current
        clock.t += 0.015
        assert b.sample().current[0] == pytest.approx(0.3, abs=0.005)
    finally:
        b.close()


def test_sample_loss_marks_lost_samples_and_repeats_the_last():
    clock = FakeClock()
    b = _linked(clock, sample_loss=0.25)
    try:
        lost, last = 0, None
        for _ in range(2000):
            clock.t += 0.005
            s = b.sample()
            if s.lost:
                lost += 1
                assert last is not None and s.current is last.current
            else:
                last = s
        assert 0.22 < lost / 2000 < 0.28 and b.link.lost == lost
    finally:
        b.close()


def test_thread_physics_applies_a_delayed_command_late():
    b = SimBackend(load_robot('goergen_3wire'), physics_rate=1000.0, seed=0,
                   physics_mode='thread', command_latency=0.05)
    b.open()
    try:
        t0 = time.monotonic()
        b.set_currents(np.array([0.3, 0.0, 0.0]))
        assert b.applied_currents()[0] == 0.0
        while b.applied_currents()[0] == 0.0 and time.monotonic() - t0 < 2.0:
            time.sleep(0.001)
        assert 0.05 <= time.monotonic() - t0 < 0.5
    finally:
        b.close()


@pytest.mark.parametrize('link', [{'command_latency': -1.0}, {'jitter': 5.0},
                                  {'sample_loss': 1.0}])
def test_bad_link_settings_are_config_errors(link):
    with pytest.raises(BackendConfigError, match='sim backend link'):
        SimBackend(load_robot('goergen_3wire'), **link)
