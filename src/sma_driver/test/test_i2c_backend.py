"""The I2C backend on the emulated bus, with the real robot physics behind the chips."""

from __future__ import annotations

import errno

import numpy as np
import pytest

from sma_hardware_interface import Backend, HealthLevel
from sma_driver.backends.i2c import (ChannelFault, I2cBackend, calibration_value,
                                     nice_current_lsb)
from sma_hardware_interface.errors import BackendError, CommandRejected
from sma_description import load_robot


@pytest.fixture(scope='module')
def goergen():
    return load_robot('goergen_3wire')


@pytest.fixture(params=['ina226', 'ina219'])
def opened(request, goergen):
    """An opened backend whose emulated rig is then stepped by hand (deterministic)."""
    backend = I2cBackend(goergen, bus='emulated', monitor=request.param, seed=4)
    backend.open()
    backend.rig.stop()
    yield backend
    backend.close()


def settle(backend: I2cBackend, seconds: float = 0.02) -> None:
    backend.rig.advance(seconds)


def tolerance(backend: I2cBackend) -> float:
    """Measured vs realised current [A]: current-register truncation (1 LSB), ADC noise
    (0.5 LSB per sample, averaged) and the shunt-register rounding -> 3 Current_LSB."""
    shunt_lsb_as_current = backend.setup.shunt_lsb / backend.shunt_resistance
    return 2 * backend.setup.current_lsb + 2 * shunt_lsb_as_current


# calibration maths -----------------------------------------------------------------------
def test_calibration_datasheet_values():
    """INA226: 1 mA, 2 mΩ -> 2560. INA219: 1 mA, 2 mΩ -> 20480; 100 µA, 0.1 Ω -> 4096."""
    assert calibration_value('ina226', 1e-3, 0.002) == 2560
    assert calibration_value('ina219', 1e-3, 0.002) == 20480
    assert calibration_value('ina219', 100e-6, 0.1) == 4096
    with pytest.raises(ValueError, match='out of range'):
        calibration_value('ina226', 1e-6, 0.002)


@pytest.mark.parametrize('minimum, expected',
                         [(48.8e-6, 50e-6), (50e-6, 50e-6), (61e-6, 100e-6), (0.0011, 0.002)],
                         ids=['48.8u', '50u', '61u', '1.1m'])
def test_nice_current_lsb(minimum, expected):
    assert nice_current_lsb(minimum) == pytest.approx(expected)


def test_default_register_settings(goergen):
    """0.05 Ω shunt. INA226: 81.92 mV / 0.05 Ω / 32768 = 50 µA, CAL 2048, config 0x4000 |
    AVG 4 (001) | 588 µs (011) x2 | mode 7 = 0x42DF. INA219 for 0.6 A: 1.1 x 0.6 A x 0.05 Ω
    = 33 mV fits PG /1 (40 mV); I_LSB = 40 mV / 0.05 Ω / 32768 = 24.4 µA -> 50 µA (1-2-5),
    CAL = 0.04096 / (50 µA 0.05 Ω) = 16384, config 0x2000 (32 V) | PG 00 | BADC = SADC = 1010
    (4 samples) | 7 = 0x2557."""
    ina226 = I2cBackend(goergen, bus='emulated', monitor='ina226')
    assert ina226.setup.current_lsb == pytest.approx(50e-6)
    assert (ina226.setup.calibration, ina226.setup.config) == (2048, 0x42DF)
    assert ina226.setup.cycle == pytest.approx(4 * 2 * 588e-6)
    ina219 = I2cBackend(goergen, bus='emulated', monitor='ina219')
    assert ina219.setup.current_lsb == pytest.approx(50e-6)
    assert (ina219.setup.calibration, ina219.setup.config) == (16384, 0x2557)
    assert ina219.current_step == pytest.approx(0.5 * 2.048 / 4096)


def test_backend_satisfies_the_protocol(goergen):
    assert isinstance(I2cBackend(goergen, bus='emulated'), Backend)


# open ------------------------------------------------------------------------------------
def test_open_programs_chips_through_the_byte_swap(opened):
    for chip in opened.rig.monitors:
        assert chip.peek(0x00) == opened.setup.config
        assert chip.peek(0x05) == opened.setup.calibration
    dac = opened.rig.dacs[0x60]
    settle(opened, 0.06)                                 # EEPROM write completes
    assert all(e.code == 0 and e.pd == 1 and e.vref == 1 for e in dac.eeprom)
    assert dac.output_voltages() == [0.0] * 4
    assert opened.health().level == HealthLevel.OK


def test_reopen_does_not_rewrite_eeprom(goergen):
    backend = I2cBackend(goergen, bus='emulated')
    backend.open()
    backend.close()
    backend.open()
    try:
        assert backend.rig.dacs[0x60].eeprom_writes == 1
    finally:
        backend.close()


# currents and resistance -----------------------------------------------------------------
@pytest.mark.parametrize('amps', [0.1, 0.25, 0.45, 0.6], ids=['0.1A', '0.25A', '0.45A', '0.6A'])
def test_commanded_current_is_measured_within_lsb_tolerance(opened, amps):
    opened.set_currents(np.array([amps, amps / 2, 0.0]))
    settle(opened)
    sample = opened.sample()
    realised = np.rint(np.array([amps, amps / 2, 0.0]) / opened.current_step) * \
        opened.current_step
    assert abs(realised[0] - amps) <= opened.current_step / 2
    np.testing.assert_allclose(sample.current, realised, atol=tolerance(opened))
    np.testing.assert_allclose(opened.rig.truth().current, realised, atol=1e-12)


def test_resistance_matches_the_physics(opened):
    opened.set_currents(np.array([0.2, 0.3, 0.4]))
    settle(opened)
    sample = opened.sample()
    truth = opened.rig.truth().resistance
    # bus voltage (1.25/4 mV LSB at ~2 V) and current (3 LSB at 0.2 A) give < 0.3 %
    np.testing.assert_allclose(sample.resistance, truth, rtol=3e-3)
    np.testing.assert_allclose(sample.voltage, truth * sample.current, rtol=3e-3)


def test_resistance_is_nan_below_the_shunt_resolution(opened):
    opened.set_currents(np.array([0.0, 0.5 * opened.min_sense_current, 0.2]))
    settle(opened)
    sample = opened.sample()
    assert np.isnan(sample.resistance[:2]).all()
    assert np.isfinite(sample.resistance[2])
    assert abs(sample.current[0]) <= tolerance(opened)


@pytest.mark.parametrize('monitor', ['ina226', 'ina219'])
def test_resistance_follows_heating_as_the_truth_says(monitor):
    """Fish wire s1_left at max current for 1 s, sampled every 20 ms.

    The physics is advanced in 1 ms steps (the emulated analog inputs are held over a step)
    and its true resistance recorded. A reading is the average over the last completed
    conversion cycle, which lies within the last two cycles; so every measured resistance
    must lie within the range of the true one over the last two cycles plus 1 ms, widened by
    the resolution (bus LSB / V + 3 Current_LSB / I, relative).
    """
    fish = load_robot('fish_3segment')
    backend = I2cBackend(fish, bus='emulated', monitor=monitor, seed=5)
    backend.open()
    try:
        backend.rig.stop()
        currents = np.full(6, 0.05)
        currents[0] = 0.6
        backend.set_currents(currents)
        settle(backend)
        window = int(np.ceil(2 * backend.setup.cycle / 1e-3)) + 1
        history = [backend.rig.truth().resistance[0]]
        resolutions = []
        for _ in range(50):
            for _ in range(20):
                settle(backend, 1e-3)
                history.append(backend.rig.truth().resistance[0])
            sample = backend.sample()
            recent = history[-window - 1:]
            resolution = history[-1] * (backend.setup.bus_lsb / sample.voltage[0]
                                        + 3 * backend.setup.current_lsb / sample.current[0])
            resolutions.append(resolution)
            assert min(recent) - resolution <= sample.resistance[0] <= max(recent) + resolution
        assert max(history) - min(history) > 5 * max(resolutions)     # the wire did respond
        assert backend.rig.truth().temperature[0] > 350.0
    finally:
        backend.close()


def test_currents_are_clamped_to_12_bits(goergen):
    backend = I2cBackend(goergen, bus='emulated', dac_gain=1, transconductance=0.3)
    backend.open()
    try:
        backend.rig.stop()
        backend.set_currents(np.array([5.0, 0.0, 0.0]))
        assert backend.rig.dacs[0x60].output[0].code == 4095
    finally:
        backend.close()


@pytest.mark.parametrize('bad', [np.zeros(2), np.array([0.1, np.nan, 0.0]),
                                 np.array([-0.1, 0.0, 0.0])], ids=['length', 'nan', 'negative'])
def test_bad_commands_are_rejected(opened, bad):
    with pytest.raises(CommandRejected):
        opened.set_currents(bad)


# faults ----------------------------------------------------------------------------------
def test_nacked_monitor_isolates_its_wire_only(opened):
    opened.set_currents(np.array([0.3, 0.3, 0.3]))
    settle(opened)
    opened.rig.bus.set_nack(0x41)
    sample = opened.sample()
    assert np.isnan(sample.resistance[1]) and np.isnan(sample.current[1])
    assert np.isfinite(sample.resistance[[0, 2]]).all()
    assert opened.rig.dacs[0x60].output[1].code == 0            # its current set to zero
    assert opened.rig.dacs[0x60].output[0].code > 0
    health = opened.health()
    assert health.level == HealthLevel.ERROR
    assert health.channel_levels == (HealthLevel.OK, HealthLevel.ERROR, HealthLevel.OK)
    assert '0x41' in health.channel_messages[1]
    opened.set_currents(np.array([0.3, 0.3, 0.3]))
    assert opened.rig.dacs[0x60].output[1].code == 0            # stays isolated
    settle(opened)
    np.testing.assert_allclose(opened.sample().current[[0, 2]], 0.3, atol=0.001)


def test_isolated_wire_recovers_when_its_chip_answers_again(opened):
    opened.rig.bus.set_nack(0x42)
    opened.sample()
    assert opened.health().channel_levels[2] == HealthLevel.ERROR
    opened.rig.bus.set_nack(0x42, False)
    for _ in range(opened.retry_samples):
        opened.sample()
    assert opened.health().level == HealthLevel.OK
    opened.set_currents(np.array([0.0, 0.0, 0.2]))
    settle(opened)
    assert opened.sample().current[2] == pytest.approx(0.2, abs=0.001)


def test_isolations_name_the_chip_fault_not_a_text(opened):
    assert opened.isolations == (None, None, None)
    opened.rig.bus.set_nack(0x41)
    opened.sample()
    fault = opened.isolations[1]
    assert fault.fault is ChannelFault.MONITOR_SILENT and not fault.on_dac
    assert '0x41' in str(fault) and opened.isolations[0] is None


def test_a_silent_dac_isolates_its_channels_as_a_dac_fault():
    tendril = load_robot('atbr_tendril')
    backend = I2cBackend(tendril, bus='emulated')
    backend.open()
    try:
        backend.rig.stop()
        backend.rig.bus.set_nack(0x61)                           # channels 4..7
        backend.set_currents(np.full(15, 0.5))
        kinds = {k: i.fault for k, i in enumerate(backend.isolations) if i is not None}
        assert kinds == {k: ChannelFault.DAC_SILENT for k in (4, 5, 6, 7)}
        assert all(backend.isolations[k].on_dac for k in kinds)
    finally:
        backend.close()


def test_nacked_dac_isolates_its_four_channels_only():
    tendril = load_robot('atbr_tendril')
    backend = I2cBackend(tendril, bus='emulated')
    backend.open()
    try:
        backend.rig.stop()
        backend.rig.bus.set_nack(0x61)                           # channels 4..7
        backend.set_currents(np.full(15, 0.5))
        levels = backend.health().channel_levels
        assert [k for k, lv in enumerate(levels) if lv] == [4, 5, 6, 7]
        settle(backend)
        sample = backend.sample()
        np.testing.assert_allclose(sample.current[:4], 0.5, atol=0.002)
        np.testing.assert_allclose(sample.current[8:], 0.5, atol=0.002)
    finally:
        backend.close()


@pytest.mark.parametrize('code', [errno.EBUSY, errno.ETIMEDOUT], ids=['EBUSY', 'ETIMEDOUT'])
def test_stuck_bus_raises_backend_error(opened, code):
    opened.rig.bus.set_stuck(code)
    with pytest.raises(BackendError, match='stuck'):
        opened.sample()
    with pytest.raises(BackendError):
        opened.set_currents(np.zeros(3))
    health = opened.health()
    assert health.level == HealthLevel.ERROR and 'stuck' in health.message
    opened.rig.bus.set_stuck(None)
    opened.sample()
    assert opened.health().level == HealthLevel.OK


def test_all_chips_silent_is_a_backend_error(opened):
    for address in (0x40, 0x41, 0x42):
        opened.rig.bus.set_nack(address)
    with pytest.raises(BackendError, match='no channel'):
        opened.sample()


def test_open_wire_is_flagged_after_debounce(opened):
    opened.set_currents(np.array([0.3, 0.3, 0.3]))
    settle(opened)
    opened.rig.open_wire('w3')
    settle(opened)
    for _ in range(3):
        sample = opened.sample()
    assert np.isnan(sample.resistance[2])
    assert sample.voltage[2] == pytest.approx(opened.compliance_voltage, rel=0.01)
    health = opened.health()
    assert health.channel_levels[2] == HealthLevel.ERROR
    assert 'open circuit' in health.channel_messages[2]
    assert health.channel_levels[:2] == (HealthLevel.OK, HealthLevel.OK)


def test_broken_wire_in_the_physics_is_flagged_open(opened):
    opened.set_currents(np.array([0.3, 0.3, 0.3]))
    opened.rig.physics.break_wire('w1')
    settle(opened)
    for _ in range(3):
        opened.sample()
    assert 'open circuit' in opened.health().channel_messages[0]


def test_short_is_flagged(opened):
    opened.set_currents(np.array([0.3, 0.3, 0.3]))
    opened.rig.short_wire('w2')
    settle(opened)
    for _ in range(3):
        sample = opened.sample()
    assert sample.current[1] == pytest.approx(0.3, abs=0.001)
    assert 'short circuit' in opened.health().channel_messages[1]


def test_short_is_cut_to_zero_and_latched_until_reset_faults(opened):
    opened.set_currents(np.array([0.3, 0.3, 0.3]))
    opened.rig.short_wire('w2')
    settle(opened)
    for _ in range(3):                                  # DEBOUNCE implausible samples
        opened.sample()
    assert opened.rig.dac_voltages()[1] == pytest.approx(0.0, abs=1e-9)
    health = opened.health()
    assert health.channel_cut == (False, True, False)
    assert 'until ~/reset' in health.channel_messages[1]
    opened.set_currents(np.array([0.3, 0.3, 0.3]))     # latched: a new command stays cut
    settle(opened)
    sample = opened.sample()
    assert opened.rig.dac_voltages()[1] == pytest.approx(0.0, abs=1e-9)
    assert abs(sample.current[1]) < 0.001
    np.testing.assert_allclose(sample.current[[0, 2]], 0.3, atol=0.001)
    opened.rig.short_wire('w2', False)
    assert opened.reset_faults() == [f'w2: {health.channel_messages[1].split("; ")[0]}']
    opened.set_currents(np.array([0.3, 0.3, 0.3]))
    settle(opened)
    assert opened.sample().current[1] == pytest.approx(0.3, abs=0.001)
    assert opened.health().channel_cut == (False, False, False)
    assert opened.reset_faults() == []


def test_revived_channel_takes_the_current_last_commanded(opened):
    opened.set_currents(np.array([0.3, 0.3, 0.3]))
    opened.rig.bus.set_nack(0x41)
    opened.sample()
    assert opened.health().channel_cut == (False, True, False)
    opened.rig.bus.set_nack(0x41, False)
    for _ in range(opened.retry_samples):               # no new set_currents in between
        opened.sample()
    settle(opened)
    assert opened.sample().current[1] == pytest.approx(0.3, abs=0.001)


# parameters and lifecycle ----------------------------------------------------------------
@pytest.mark.parametrize('kwargs, match', [
    ({'monitor': 'ina999'}, 'ina999'),
    ({'shunt_resistance': -0.1}, '-0.1'),
    ({'monitor_addresses': [0x40, 0x41, 0x50]}, '80'),
    ({'dac_addresses': [0x70]}, '112'),
    ({'averaging': 3}, '3'),
    ({'conversion_time': 1e-3}, '0.001'),
    ({'frequency': 1}, 'frequency'),
    ({'transconductance': 0.1}, 'full scale'),
], ids=['monitor', 'shunt', 'monitor-address', 'dac-address', 'averaging', 'ct', 'unknown',
        'dac-range'])
def test_bad_parameters_are_rejected(goergen, kwargs, match):
    with pytest.raises(ValueError, match=match):
        I2cBackend(goergen, bus='emulated', **kwargs)


def test_missing_bus_device_is_a_backend_error(goergen):
    backend = I2cBackend(goergen, bus='/dev/i2c-nonexistent-99')
    with pytest.raises(BackendError, match='cannot open'):
        backend.open()


def test_calls_before_open_raise(goergen):
    backend = I2cBackend(goergen, bus='emulated')
    with pytest.raises(BackendError, match='not open'):
        backend.sample()
    assert backend.health().level == HealthLevel.ERROR


def test_close_zeroes_and_powers_down_and_is_idempotent(goergen):
    backend = I2cBackend(goergen, bus='emulated')
    backend.open()
    backend.set_currents(np.array([0.3, 0.3, 0.3]))
    dac = backend.rig.dacs[0x60]
    backend.close()
    backend.close()
    assert all(r.code == 0 and r.pd == 1 for r in dac.output[:3])
    assert dac.output_voltages() == [0.0] * 4


def test_wrong_chip_type_is_refused_at_open(goergen):
    """INA226 chips configured as INA219: config after reset reads 0x4127, not 0x399F."""
    from sma_sim_hw.i2c import I2cRig

    backend = I2cBackend(goergen, bus='emulated', monitor='ina219')
    backend.rig = I2cRig(goergen, monitor='ina226')      # the board carries INA226s
    with pytest.raises(BackendError, match='not an INA219 at 0x40'):
        backend.open()


def _with_driver_block(block):
    import yaml
    from sma_description import parse_robot_description, robot_description_path

    raw = yaml.safe_load(robot_description_path('goergen_3wire').read_text())
    raw['driver'] = block
    return parse_robot_description(raw, source='test')


def test_driver_i2c_block_supplies_defaults_and_kwargs_win():
    description = _with_driver_block({'i2c': {'shunt_resistance': 0.1, 'averaging': 16}})
    backend = I2cBackend(description, bus='emulated')
    assert backend.shunt_resistance == 0.1
    # 81.92 mV / 0.1 Ω / 2^15 = 25 µA -> 50 µA (1-2-5); CAL = 0.00512 / (50 µA 0.1 Ω) = 1024
    assert backend.setup.calibration == 1024
    assert backend.setup.config >> 9 & 0x7 == 0b010
    assert I2cBackend(description, bus='emulated', shunt_resistance=0.05).shunt_resistance == 0.05


def test_driver_i2c_block_cannot_set_node_parameters():
    from sma_driver.errors import DriverConfigError

    with pytest.raises(DriverConfigError, match="'monitor'"):
        I2cBackend(_with_driver_block({'i2c': {'monitor': 'ina219'}}), bus='emulated')
