"""Unit tests of sma_driver.driver_loop.DriverLoop without rclpy.

The loop is built as the driver node builds it (a SafetySupervisor of the shipped robot
goergen_3wire: three 0.6 A wires, 0.02 A sensing current, 0.5 s command timeout) on the real
``sim`` backend of sma_sim_hw, in lazy physics mode paced by a plain Python clock the test
advances, with a recording logger and a counting ``on_change`` callback. A small subclass of the
sim backend records its writes and raises BackendError, loses samples or reports a
``channel_cut`` mask on demand.

Covered: the lifecycle labels; the forced first write on open and writes only when the output
changes; the command watchdog and the on-time guard zeroing a channel (logged), and ~/reset of a
trip once the budget has drained; an open circuit (a broken sim wire) cut to 0 A and latched
until ~/reset, and not cut while the backend holds the channel itself; the fault latch from a
failed sample, write or health call (zero written, backend closed, reported once), the
reconnect backoff doubling up to reconnect_max_delay and reset after success; lost samples and
the time step the guard is given; ~/reset of the e-stop and of a backend's latched faults.
"""

import dataclasses

import numpy as np
import pytest
from sma_description import load_robot
from sma_hardware_interface import BackendError, HealthLevel
from sma_sim_hw.sim_backend import SimBackend

from sma_driver.config import (DriverConfig, absolute_limits, driver_defaults,
                               validate_config, wire_thermal_models)
from sma_driver.driver_loop import MAX_TICK_STEP, DriverLoop
from sma_driver.open_circuit import OPEN_CIRCUIT_TIME
from sma_driver.safety import SafetySupervisor, ThermalGuard

SENSING = 0.02


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class Logger:
    def __init__(self):
        self.lines = []

    def _log(self, level, msg, **_kwargs):
        self.lines.append((level, msg))

    def error(self, msg, **kwargs):
        self._log('error', msg, **kwargs)

    def warning(self, msg, **kwargs):
        self._log('warning', msg, **kwargs)

    def info(self, msg, **kwargs):
        self._log('info', msg, **kwargs)

    def of(self, level):
        return [m for lv, m in self.lines if lv == level]


class FaultySim(SimBackend):
    """The real sim backend, recording its writes; faults and a cut mask on demand."""

    def __init__(self, description, clock):
        super().__init__(description, clock=clock)
        self.writes = []
        self.opens = 0
        self.sample_error = None
        self.write_error = None
        self.health_error = None
        self.lose = False
        self.channel_cut = None

    def open(self):
        self.opens += 1
        super().open()

    def set_currents(self, currents):
        if self.write_error is not None:
            raise self.write_error
        super().set_currents(currents)
        self.writes.append(np.array(currents, dtype=float))

    def sample(self):
        if self.sample_error is not None:
            raise self.sample_error
        s = super().sample()
        return dataclasses.replace(s, lost=True) if self.lose else s

    def health(self):
        if self.health_error is not None:
            raise self.health_error
        h = super().health()
        if self.channel_cut is not None:
            h = dataclasses.replace(h, channel_cut=self.channel_cut)
        return h


class LatchingSim(FaultySim):
    """A sim backend that latches wire faults of its own (released by reset_faults)."""

    released = ['w2: short released']

    def reset_faults(self):
        return list(self.released)


class Rig:
    def __init__(self, backend_class=FaultySim):
        self.description = d = load_robot('goergen_3wire')
        defaults = driver_defaults(d)
        self.config = validate_config(DriverConfig(
            **{k: v for k, v in defaults.items() if k in DriverConfig.__dataclass_fields__},
        ).replace(reconnect_delay=0.25, reconnect_max_delay=1.0), d)
        c = self.config
        guard = ThermalGuard(wire_thermal_models(d, defaults), c.ambient_temperature,
                             c.max_wire_temperature, c.max_on_time, c.sensing_current,
                             c.on_time_recovery)
        self.supervisor = SafetySupervisor(absolute_limits(d), d.max_channels_on, guard,
                                           c.command_timeout, c.max_current,
                                           c.sensing_current, names=d.wire_ids)
        self.clock = Clock()
        self.logger = Logger()
        self.changes = 0
        self.loop = DriverLoop(self.supervisor, d.wire_ids, lambda: self.config, self.logger,
                               self.on_change, self.clock)
        self.sim = backend_class(d, self.clock)

    def on_change(self):
        self.changes += 1

    def start(self, active=True):
        self.loop.open(self.sim)
        self.loop.active = active
        self.loop.apply(self.clock.t)
        return self

    def command(self, values, t):
        self.clock.t = t
        self.supervisor.command(values, t)
        self.loop.apply(t)

    def tick(self, t):
        self.clock.t = t
        return self.loop.step(t)


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.loop.release()


def test_the_lifecycle_label_follows_open_activation_and_release(rig):
    loop = rig.loop
    assert loop.state_label() == 'unconfigured'
    loop.open(rig.sim)
    assert loop.state_label() == 'inactive'
    loop.active = True
    assert loop.state_label() == 'active'
    loop.active = False
    loop.release()
    assert loop.state_label() == 'unconfigured' and loop.backend is None
    assert rig.sim.writes[-1].tolist() == [0.0, 0.0, 0.0]
    assert rig.sim.health().message == 'closed'
    assert loop.applied.tolist() == [0.0, 0.0, 0.0]
    loop.release()                                 # idempotent


def test_open_forces_the_first_write_of_the_supervisor_output(rig):
    rig.loop.open(rig.sim)
    assert rig.sim.opens == 1
    assert [w.tolist() for w in rig.sim.writes] == [[SENSING] * 3]
    assert rig.loop.applied.tolist() == [SENSING] * 3
    assert rig.sim.applied_currents().tolist() == [SENSING] * 3
    assert rig.loop.health.level == HealthLevel.OK and rig.loop.fault == ''


def test_a_backend_that_fails_to_open_reports_zero_applied_current(rig):
    """Configured while the link is down: the fault is latched, nothing is written, and the
    currents reported as applied are 0 A -- not the internal "force the next write" marker
    (it showed as applied_current -1 on /diagnostics until the reconnect); once the link is
    back the reconnect writes the supervisor's output."""
    rig.sim.link_down = True
    rig.loop.open(rig.sim)
    assert rig.loop.fault == 'sim backend: simulated link down'
    assert rig.sim.writes == []
    assert rig.loop.applied.tolist() == [0.0, 0.0, 0.0]
    applied = [dict(values)['applied_current']
               for values in rig.loop.assess(0.0, 'sim').wire_values]
    assert all(float(a) == 0.0 for a in applied), applied
    rig.sim.link_down = False
    assert rig.tick(1.0) is not None and rig.loop.fault == ''
    assert rig.loop.applied.tolist() == [SENSING] * 3


def test_currents_are_written_only_when_they_change(rig):
    rig.start()
    assert len(rig.sim.writes) == 1                 # activation alone changes nothing
    rig.command([0.3, 0.0, 0.0], 0.0)
    assert [w.tolist() for w in rig.sim.writes[1:]] == [[0.3, SENSING, SENSING]]
    for k in range(1, 20):
        sample = rig.tick(0.005 * k)
    assert len(rig.sim.writes) == 2
    assert sample.current[0] == pytest.approx(0.3, abs=0.01)
    assert rig.loop.last_current is sample.current
    rig.command([0.3, 0.0, 0.0], 0.1)               # the same output: nothing written
    assert len(rig.sim.writes) == 2
    rig.command([0.3, 0.1, 0.0], 0.11)
    assert [w.tolist() for w in rig.sim.writes[2:]] == [[0.3, 0.1, SENSING]]
    rig.loop.active = False                         # deactivated: sensing current only
    rig.loop.apply(0.12)
    assert rig.sim.writes[-1].tolist() == [SENSING] * 3 and len(rig.sim.writes) == 4


def test_the_watchdog_ends_a_command_that_is_not_renewed(rig):
    rig.start()
    rig.command([0.3, 0.0, 0.0], 0.0)
    for k in range(1, 50):
        rig.tick(0.01 * k)
    assert rig.loop.applied.tolist() == [0.3, SENSING, SENSING]
    writes = len(rig.sim.writes)
    rig.tick(0.51)                                  # command_timeout 0.5 s has passed
    assert rig.loop.applied.tolist() == [SENSING] * 3
    assert rig.sim.applied_currents().tolist() == [SENSING] * 3
    for k in range(52, 60):
        rig.tick(0.01 * k)
    assert len(rig.sim.writes) == writes + 1


def test_the_on_time_guard_zeroes_the_channel_and_reset_clears_it_once_drained(rig):
    guard = rig.supervisor.guard
    guard.max_on_time = 0.05
    guard.on_time_recovery = 0.1                    # drains at 0.5 s per s off
    rig.start()
    rig.command([0.3, 0.0, 0.0], 0.0)
    t = 0.0
    while not guard.tripped[0]:
        rig.tick(t)
        assert t < 0.1, 'the on-time budget never tripped'
        t = round(t + 0.01, 6)
    assert 0.05 <= t - 0.01 <= 0.07
    assert guard.tripped.tolist() == [True, False, False]
    assert rig.loop.applied.tolist() == [0.0, SENSING, SENSING]    # not even sensing current
    assert rig.sim.applied_currents()[0] == 0.0
    errors = rig.logger.of('error')
    assert len(errors) == 1 and errors[0].startswith('w1 tripped: on-time budget spent')
    ok, message = rig.loop.reset()                  # the budget has not drained yet
    assert not ok and "['w1']" in message and guard.tripped[0]
    for _ in range(12):                             # 0.12 s off drains 0.06 s of budget
        rig.tick(t)
        t = round(t + 0.01, 6)
    assert guard.on_time[0] <= guard.reset_budget
    ok, message = rig.loop.reset()
    assert ok and message == 'e-stop and trips reset'
    rig.loop.apply(t)
    assert rig.loop.applied.tolist() == [0.3, SENSING, SENSING]    # the command is in force


def test_a_broken_wire_is_cut_to_zero_and_stays_cut_until_reset(rig):
    rig.start()
    rig.sim.break_wire('w1')
    rig.command([0.3, 0.0, 0.0], 0.0)
    t = 0.0
    while not rig.loop.circuits.cut[0]:
        rig.tick(t)
        assert t < 0.2, 'the open circuit was never cut'
        t = round(t + 0.01, 6)
    assert OPEN_CIRCUIT_TIME < t - 0.01 <= OPEN_CIRCUIT_TIME + 0.02
    assert rig.loop.circuits.cut.tolist() == [True, False, False]
    assert rig.loop.applied.tolist() == [0.0, SENSING, SENSING]
    assert rig.sim.applied_currents()[0] == 0.0
    assert rig.logger.of('error') == [
        'w1: commanded 0.300 A does not flow (open circuit); channel cut to 0 A until ~/reset']
    rig.command([0.4, 0.0, 0.0], t)                 # a new command does not revive it
    assert rig.loop.applied[0] == 0.0
    assert rig.loop.circuits.open_circuit.tolist() == [True, False, False]
    ok, message = rig.loop.reset()
    assert ok and message.endswith("; open-circuit channels ['w1'] re-enabled")
    assert not rig.loop.circuits.cut.any()
    rig.loop.apply(t)
    assert rig.loop.applied.tolist() == [0.4, SENSING, SENSING]


def test_a_channel_the_backend_holds_at_zero_is_not_cut_until_it_revives_it(rig):
    rig.start()
    rig.sim.break_wire('w1')
    rig.sim.channel_cut = (True, False, False)
    rig.command([0.3, 0.0, 0.0], 0.0)
    t = 0.0
    for _ in range(50):                             # 0.5 s held: not judged
        rig.command([0.3, 0.0, 0.0], t)
        rig.tick(t)
        t = round(t + 0.01, 6)
    assert not rig.loop.circuits.cut.any() and not rig.loop.circuits.open_circuit.any()
    assert rig.loop.circuits.backend_cut.tolist() == [True, False, False]
    assert rig.loop.applied[0] == 0.3
    rig.sim.channel_cut = ()                        # revived, but the wire is still broken
    t_revived = t
    while not rig.loop.circuits.cut[0]:
        rig.command([0.3, 0.0, 0.0], t)
        rig.tick(t)
        assert t < t_revived + 0.5, 'the open circuit was never cut after the revival'
        t = round(t + 0.01, 6)
    assert t - 0.01 - t_revived > OPEN_CIRCUIT_TIME
    assert rig.loop.applied[0] == 0.0


def test_a_failed_sample_latches_the_fault_zeroes_closes_and_reports_once(rig):
    rig.start()
    rig.command([0.3, 0.0, 0.0], 0.0)
    rig.tick(0.01)
    before = rig.loop.levels(0.01)
    rig.sim.sample_error = BackendError('adc timeout')
    assert rig.tick(0.02) is None
    assert rig.loop.fault == 'adc timeout'
    assert rig.loop.levels(0.02) != before and rig.loop.levels(0.02)[0] is True
    assert rig.changes == 1
    assert rig.logger.of('error') == ['hardware fault: adc timeout; reconnecting']
    assert rig.sim.writes[-1].tolist() == [0.0, 0.0, 0.0]
    assert rig.sim.health().message == 'closed'
    assert rig.loop.applied.tolist() == [0.0, 0.0, 0.0]
    writes = len(rig.sim.writes)
    assert rig.tick(0.1) is None                    # before reconnect_delay: nothing tried
    rig.command([0.5, 0.0, 0.0], 0.1)               # nothing is written under a fault
    assert rig.loop.last_tick == 0.1
    assert rig.loop.reconnect_attempts == 0 and rig.sim.opens == 1
    assert len(rig.sim.writes) == writes and rig.changes == 1
    assert len(rig.logger.of('error')) == 1


def test_a_failed_write_and_a_failed_health_call_latch_the_fault(rig):
    rig.start()
    rig.sim.write_error = BackendError('i2c NACK')
    rig.command([0.3, 0.0, 0.0], 0.0)
    assert rig.loop.fault == 'i2c NACK' and rig.changes == 1
    assert rig.loop.applied.tolist() == [0.0, 0.0, 0.0]
    other = Rig()
    other.start()
    other.sim.health_error = BackendError()
    assert other.loop.refresh_backend_cut().tolist() == [False, False, False]
    assert other.loop.fault == 'BackendError'        # an empty message: named by its type
    assert other.changes == 1
    other.loop.release()


def test_the_reconnect_delay_doubles_up_to_its_cap_and_restarts_after_success(rig):
    rig.start()
    rig.sim.link_down = True
    assert rig.tick(1.0) is None
    assert rig.loop.fault == 'sim backend: simulated link down'
    attempts = []
    t = 1.0
    while t < 5.0:
        t += 0.0625
        before = rig.loop.reconnect_attempts
        assert rig.tick(t) is None
        if rig.loop.reconnect_attempts > before:
            attempts.append(t)
    # reconnect_delay 0.25 s, doubled after each failed attempt, capped at 1.0 s
    assert attempts == [1.25, 1.75, 2.75, 3.75, 4.75]
    assert rig.changes == 1 and len(rig.logger.of('error')) == 1
    rig.sim.link_down = False
    assert rig.tick(5.5) is None                    # not before the next attempt is due
    sample = rig.tick(5.75)
    assert sample is not None and rig.loop.fault == ''
    assert rig.loop.reconnect_attempts == 0 and rig.changes == 2
    assert rig.logger.of('info') == [
        'hardware back after 6 attempt(s): sim backend: simulated link down']
    assert rig.sim.writes[-1].tolist() == [SENSING] * 3      # the output written again
    assert rig.loop.applied.tolist() == [SENSING] * 3
    rig.sim.sample_error = BackendError('again')
    rig.tick(6.0)
    rig.sim.sample_error = None
    assert rig.tick(6.1875) is None and rig.loop.fault == 'again'
    assert rig.tick(6.25) is not None and rig.loop.fault == ''   # the delay is 0.25 s again


def test_the_cap_of_the_backoff_is_read_from_the_configuration_in_force(rig):
    rig.start()
    rig.sim.link_down = True
    rig.tick(1.0)
    rig.config = rig.config.replace(reconnect_max_delay=0.375)
    attempts = []
    t = 1.0
    while t < 3.0:
        t += 0.0625
        before = rig.loop.reconnect_attempts
        rig.tick(t)
        if rig.loop.reconnect_attempts > before:
            attempts.append(t)
    assert attempts[:4] == [1.25, 1.625, 2.0, 2.375]


def test_a_lost_sample_publishes_nothing_and_the_next_sample_covers_the_gap(rig):
    guard = rig.supervisor.guard
    guard.max_on_time = 10.0                        # the on-time budget counts the time steps
    rig.start()
    rig.command([0.3, 0.0, 0.0], 0.0)
    rig.tick(0.0)
    assert guard.on_time[0] == 0.0                  # the first sample has no time step
    rig.tick(0.01)
    assert guard.on_time[0] == pytest.approx(0.01)
    last_current = rig.loop.last_current
    rig.sim.lose = True
    assert rig.tick(0.02) is None
    assert rig.loop.last_tick == 0.01 and rig.loop.last_current is last_current
    assert guard.on_time[0] == pytest.approx(0.01)
    rig.sim.lose = False
    assert rig.tick(0.04) is not None
    assert guard.on_time[0] == pytest.approx(0.04)
    assert guard.on_time[1] == 0.0                  # sensing current is not "on"
    rig.tick(0.3)                                   # a 0.26 s gap counts MAX_TICK_STEP
    assert guard.on_time[0] == pytest.approx(0.04 + MAX_TICK_STEP)


def test_reset_releases_the_estop(rig):
    rig.start()
    rig.supervisor.estop.trigger('test')
    rig.loop.apply(0.0)
    assert rig.loop.applied.tolist() == [0.0, 0.0, 0.0]
    assert rig.sim.applied_currents().tolist() == [0.0, 0.0, 0.0]
    assert rig.loop.reset() == (True, 'e-stop and trips reset')
    rig.loop.apply(0.01)
    assert rig.loop.applied.tolist() == [SENSING] * 3


def test_reset_releases_the_latched_faults_of_a_backend_that_has_them():
    r = Rig(LatchingSim)
    r.start()
    ok, message = r.loop.reset()
    assert ok
    assert message == "e-stop and trips reset; backend faults released ['w2: short released']"
    r.loop.release()


def test_refresh_backend_cut_takes_the_mask_and_returns_the_revived_channels(rig):
    rig.start()
    rig.sim.channel_cut = (False, True)
    assert rig.loop.refresh_backend_cut().tolist() == [False, False, False]
    assert rig.loop.circuits.backend_cut.tolist() == [False, True, False]
    assert rig.loop.health.channel_cut == (False, True)
    rig.sim.channel_cut = ()
    assert rig.loop.refresh_backend_cut().tolist() == [False, True, False]
    assert not rig.loop.circuits.backend_cut.any()
