"""The physics-backed I2C rig: current sources, monitors and DACs wired to the wires."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from sma_description import load_robot
from sma_sim_hw.i2c import BusClock, I2cConfigError, I2cRig, default_wiring
from sma_sim_hw.robot_sim import RobotSim


class Resistors:
    """Fixed resistors as the 'physics': an independent reference for the electrical model."""

    def __init__(self, ohms):
        self.resistance = np.array(ohms, dtype=float)
        self.applied = np.zeros_like(self.resistance)
        self.wire_ids = ()

    def step(self, currents, dt):
        self.applied = np.array(currents, dtype=float)

    def truth(self):
        return SimpleNamespace(resistance=self.resistance.copy())


def set_codes(rig: I2cRig, codes: list[int]) -> None:
    """Multi-write (UDAC = 0, internal reference, gain 1) of the codes to DAC 0x60."""
    data = []
    for channel, code in enumerate(codes):
        data += [0x40 | channel << 1, 0x80 | code >> 8, code & 0xFF]
    rig.bus.write_i2c_block_data(0x60, data[0], data[1:])


@pytest.fixture
def goergen():
    return load_robot('goergen_3wire')


def test_default_wiring_addresses():
    wiring = default_wiring([f'z{k}' for k in range(15)])
    assert [c.monitor_address for c in wiring] == list(range(0x40, 0x4F))
    assert [c.dac_address for c in wiring] == [0x60] * 4 + [0x61] * 4 + [0x62] * 4 + [0x63] * 3
    assert [c.dac_channel for c in wiring][:6] == [0, 1, 2, 3, 0, 1]
    with pytest.raises(I2cConfigError, match='0x50|80'):
        default_wiring(['a'], monitor_addresses=[0x50])


def test_source_current_is_transconductance_times_dac_voltage(goergen):
    """I = g V = 0.5 A/V * 2.048 V * D / 4096; shunt voltage I R_sh, bus voltage I R_wire."""
    physics = Resistors([6.0, 8.0, 10.0])
    rig = I2cRig(goergen, physics=physics, noise_lsb=0.0)
    set_codes(rig, [1000, 2000, 0])
    source, through, bus = rig.electrical()
    expected = 0.5 * 2.048 * np.array([1000, 2000, 0]) / 4096
    np.testing.assert_allclose(source, expected, rtol=1e-12)
    np.testing.assert_allclose(bus, expected * [6.0, 8.0, 10.0], rtol=1e-12)
    rig.advance(0.02)
    np.testing.assert_allclose(physics.applied, expected, rtol=1e-12)
    chip = rig.monitors[1]
    assert np.int16(chip.peek(0x01)) == round(expected[1] * 0.05 / 2.5e-6)
    assert chip.peek(0x02) == round(expected[1] * 8.0 / 1.25e-3)


def test_source_saturates_at_compliance_voltage(goergen):
    rig = I2cRig(goergen, physics=Resistors([100.0, 6.0, 6.0]), compliance_voltage=24.0)
    set_codes(rig, [4000, 0, 0])
    source, _, bus = rig.electrical()
    assert source[0] == pytest.approx(24.0 / 100.05)
    assert bus[0] == pytest.approx(24.0 * 100.0 / 100.05)


def test_open_wire_reads_zero_current_at_full_voltage(goergen):
    physics = Resistors([6.0, 6.0, 6.0])
    rig = I2cRig(goergen, physics=physics)
    set_codes(rig, [2000, 2000, 2000])
    rig.open_wire('w2')
    source, through, bus = rig.electrical()
    assert source[1] == 0.0 and through[1] == 0.0
    assert bus[1] == pytest.approx(12.0)
    assert source[0] > 0.0


def test_short_reads_current_at_zero_voltage_and_spares_the_wire(goergen):
    physics = Resistors([6.0, 6.0, 6.0])
    rig = I2cRig(goergen, physics=physics)
    set_codes(rig, [2000, 2000, 2000])
    rig.short_wire('w3')
    source, through, bus = rig.electrical()
    assert source[2] == pytest.approx(0.5 * 2.048 * 2000 / 4096)
    assert bus[2] == 0.0 and through[2] == 0.0


def test_broken_wire_in_physics_is_an_open_circuit(goergen):
    sim = RobotSim(goergen, seed=1)
    rig = I2cRig(goergen, physics=sim)
    set_codes(rig, [2000, 2000, 2000])
    sim.break_wire('w1')
    rig.advance(0.01)
    source, _, bus = rig.electrical()
    assert source[0] == 0.0 and bus[0] == pytest.approx(12.0)


def test_heating_through_the_dac_transforms_the_wire(goergen):
    """Max current on w1 through the DAC: the physics heats it through its transformation."""
    rig = I2cRig(goergen, seed=2)
    set_codes(rig, [round(0.6 / (0.5 * 2.048 / 4096)), 0, 0])
    rig.advance(0.8)
    truth = rig.truth()
    assert truth.current[0] == pytest.approx(0.6, abs=0.5 * 0.5 * 2.048 / 4096)
    assert truth.temperature[0] > truth.temperature[1] + 50.0
    assert truth.martensite[0] < 0.1 < truth.martensite[1]


def test_real_time_mode_follows_the_clock(goergen):
    now = [100.0]
    rig = I2cRig(goergen, physics=Resistors([6.0, 6.0, 6.0]))
    rig.start(clock=lambda: now[0], period=0.001)
    try:
        now[0] += 0.5
        rig.bus.read_word_data(0x40, 0xFE)            # a transfer syncs the rig first
        assert rig.time == pytest.approx(0.5)
        now[0] += 0.0005
        rig.bus.read_word_data(0x40, 0xFE)            # below the sync resolution: no step
        assert rig.time == pytest.approx(0.5)
        now[0] += 0.25
        deadline = time.monotonic() + 5.0
        while rig.time < 0.75 - 1e-9 and time.monotonic() < deadline:
            time.sleep(0.005)                         # the thread catches up on its own
        assert rig.time == pytest.approx(0.7505)
    finally:
        rig.stop()
    assert rig.bus.before_transfer is None


def test_bus_clock_runs_the_rig_in_simulated_time_without_a_thread(goergen):
    """A word read is 5 bytes (address, register, address, 2 data) = 45 bit times."""
    rig = I2cRig(goergen, physics=Resistors([6.0, 6.0, 6.0]), sync_resolution=0.0)
    clock = BusClock(rig.bus)
    rig.start(clock=clock, period=None)
    try:
        assert 'i2c-rig-physics' not in [t.name for t in threading.enumerate()]
        rig.bus.read_word_data(0x40, 0xFE)
        assert clock() == pytest.approx(45 / 400e3)
        clock.wait(0.01)
        rig.bus.read_word_data(0x40, 0xFE)               # synced at the transfer's start
        assert rig.time == pytest.approx(0.01 + 45 / 400e3)
    finally:
        rig.stop()
    assert rig.bus.before_transfer is None


def test_bad_parameters(goergen):
    with pytest.raises(I2cConfigError, match="'ina3'"):
        I2cRig(goergen, physics=Resistors([1, 1, 1]), monitor='ina3')
    with pytest.raises(I2cConfigError, match='-1.0'):
        I2cRig(goergen, physics=Resistors([1, 1, 1]), shunt_resistance=-1.0)
