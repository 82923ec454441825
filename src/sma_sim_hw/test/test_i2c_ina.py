"""INA219/INA226 emulators at register level, against the datasheets' worked examples."""

from __future__ import annotations

import errno

import numpy as np
import pytest

from sma_sim_hw.i2c import EmulatedBus, I2cConfigError, Ina219, Ina226


def swap(word: int) -> int:
    return ((word & 0xFF) << 8) | (word >> 8)


def read_reg(bus: EmulatedBus, address: int, register: int) -> int:
    """How host code must read an INA register with smbus2: word read, then byte swap."""
    return swap(bus.read_word_data(address, register))


def write_reg(bus: EmulatedBus, address: int, register: int, value: int) -> None:
    bus.write_word_data(address, register, swap(value))


@pytest.fixture
def ina226() -> tuple[Ina226, EmulatedBus]:
    chip = Ina226(0x40, noise_lsb=0.0)
    return chip, EmulatedBus([chip])


@pytest.fixture
def ina219() -> tuple[Ina219, EmulatedBus]:
    chip = Ina219(0x41, noise_lsb=0.0)
    return chip, EmulatedBus([chip])


def test_ina226_reset_values_and_ids(ina226):
    chip, bus = ina226
    assert read_reg(bus, 0x40, 0x00) == 0x4127
    assert read_reg(bus, 0x40, 0xFE) == 0x5449           # 'TI'
    assert read_reg(bus, 0x40, 0xFF) == 0x2260
    assert read_reg(bus, 0x40, 0x05) == 0x0000


def test_word_read_is_byte_swapped_on_smbus(ina226):
    """The chip sends MSB first; SMBus assembles the first byte as the low byte."""
    _, bus = ina226
    assert bus.read_word_data(0x40, 0xFE) == 0x4954
    assert bus.read_i2c_block_data(0x40, 0xFE, 2) == [0x54, 0x49]
    assert bus.read_byte_data(0x40, 0xFF) == 0x22       # first (most significant) byte


def test_unswapped_word_write_lands_swapped(ina226):
    chip, bus = ina226
    bus.write_word_data(0x40, 0x05, 0x0A00)              # the mistake: no swap
    assert chip.peek(0x05) == 0x000A
    write_reg(bus, 0x40, 0x05, 0x0A00)
    assert chip.peek(0x05) == 0x0A00


def test_ina226_datasheet_example_10A_2mohm_12V(ina226):
    """INA226 datasheet example: 10 A through 2 mΩ at 12 V, Current_LSB = 1 mA.

    CAL = 0.00512 / (1 mA * 2 mΩ) = 2560; shunt 20 mV / 2.5 µV = 8000; bus 12 V / 1.25 mV =
    9600; current 8000 * 2560 / 2048 = 10000 (10 A); power 10000 * 9600 / 20000 = 4800
    (x 25 mW = 120 W).
    """
    chip, bus = ina226
    write_reg(bus, 0x40, 0x05, 2560)
    chip.set_inputs(10.0 * 0.002, 12.0)
    chip.advance(0.01)
    assert read_reg(bus, 0x40, 0x01) == 8000
    assert read_reg(bus, 0x40, 0x02) == 9600
    assert read_reg(bus, 0x40, 0x04) == 10000
    assert read_reg(bus, 0x40, 0x03) == 4800
    assert 4800 * 25e-3 == pytest.approx(120.0)


def test_ina219_datasheet_example_10A_2mohm_12V(ina219):
    """INA219 datasheet example: same load; Current_LSB 1 mA gives CAL = 0.04096/2e-6 = 20480.

    Shunt 20 mV / 10 µV = 2000; bus 12 V / 4 mV = 3000 (register 3000 << 3, CNVR set);
    current 2000 * 20480 / 4096 = 10000; power 10000 * 3000 / 5000 = 6000 (x 20 mW = 120 W).
    """
    chip, bus = ina219
    assert read_reg(bus, 0x41, 0x00) == 0x399F
    write_reg(bus, 0x41, 0x05, 20480)
    chip.set_inputs(0.020, 12.0)
    chip.advance(0.01)
    assert read_reg(bus, 0x41, 0x01) == 2000
    bus_reg = read_reg(bus, 0x41, 0x02)
    assert bus_reg >> 3 == 3000
    assert bus_reg & 0x2                                 # CNVR
    assert not bus_reg & 0x1                             # no overflow
    assert read_reg(bus, 0x41, 0x04) == 10000
    assert read_reg(bus, 0x41, 0x03) == 6000
    assert not read_reg(bus, 0x41, 0x02) & 0x2           # reading power cleared CNVR


def test_negative_shunt_voltage_is_twos_complement(ina226):
    chip, bus = ina226
    write_reg(bus, 0x40, 0x05, 2560)
    chip.set_inputs(-0.010, 5.0)
    chip.advance(0.01)
    assert read_reg(bus, 0x40, 0x01) == 0x10000 - 4000
    assert read_reg(bus, 0x40, 0x04) == 0x10000 - 5000


def test_ina226_read_before_conversion_completes_returns_previous_value(ina226):
    """AVG = 4, VBUSCT = VSHCT = 588 µs: one cycle = 4 * (588 + 588) µs = 4.704 ms."""
    chip, bus = ina226
    config = 0x4000 | 0b001 << 9 | 0b011 << 6 | 0b011 << 3 | 0b111
    write_reg(bus, 0x40, 0x00, config)
    assert chip.conversion_cycle() == pytest.approx(4.704e-3)
    chip.set_inputs(0.010, 3.0)
    chip.advance(4.6e-3)
    assert read_reg(bus, 0x40, 0x01) == 0
    assert not read_reg(bus, 0x40, 0x06) & 0x8           # CVRF not yet
    chip.advance(0.2e-3)
    assert read_reg(bus, 0x40, 0x01) == 4000
    assert read_reg(bus, 0x40, 0x02) == 2400
    assert read_reg(bus, 0x40, 0x06) & 0x8               # CVRF set ...
    assert not read_reg(bus, 0x40, 0x06) & 0x8           # ... and cleared by that read


def test_config_write_restarts_the_conversion(ina226):
    chip, bus = ina226                                   # default cycle 2 * 1.1 ms
    chip.set_inputs(0.010, 3.0)
    chip.advance(2.0e-3)
    write_reg(bus, 0x40, 0x00, 0x4127)
    chip.advance(2.0e-3)
    assert read_reg(bus, 0x40, 0x01) == 0
    chip.advance(0.2e-3)
    assert read_reg(bus, 0x40, 0x01) == 4000


def test_shunt_is_converted_before_bus(ina226):
    """Reset config: one 1.1 ms shunt sample, then one 1.1 ms bus sample (SBOS547 8.3.1)."""
    chip, _ = ina226
    chip.set_inputs(0.010, 1.0)
    chip.advance(1.1e-3)
    assert chip.conversion_phase == pytest.approx(0.5)
    chip.set_inputs(0.030, 3.0)
    chip.advance(1.1e-3)
    assert chip.peek(0x01) == 4000                       # 10 mV: before the step
    assert chip.peek(0x02) == 2400                       # 3 V: after it


def test_averaging_integrates_a_changing_input(ina226):
    """AVG = 4 x (588 + 588) µs; a step after two shunt-bus pairs halves both averages."""
    chip, bus = ina226
    write_reg(bus, 0x40, 0x00, 0x4000 | 0b001 << 9 | 0b011 << 6 | 0b011 << 3 | 0b111)
    chip.set_inputs(0.010, 1.0)
    chip.advance(4 * 588e-6)
    chip.set_inputs(0.030, 3.0)
    chip.advance(4 * 588e-6)
    assert chip.peek(0x01) == 8000                       # mean 20 mV
    assert chip.peek(0x02) == 1600                       # mean 2 V


def test_ina226_interleaves_shunt_and_bus_samples(ina226):
    """A step between the second shunt and the second bus sample: shunt 2 of 4 old, bus 1."""
    chip, bus = ina226
    write_reg(bus, 0x40, 0x00, 0x4000 | 0b001 << 9 | 0b011 << 6 | 0b011 << 3 | 0b111)
    chip.set_inputs(0.010, 1.0)
    chip.advance(3 * 588e-6)
    chip.set_inputs(0.030, 3.0)
    chip.advance(5 * 588e-6)
    assert chip.peek(0x01) == 8000                       # (10 + 10 + 30 + 30) / 4 mV
    assert chip.peek(0x02) == 2000                       # (1 + 3 + 3 + 3) / 4 V


def test_ina219_converts_all_shunt_samples_then_all_bus_samples(ina219):
    """SADC = BADC = 4 samples (2.13 ms each block); a step between the blocks (SBOS448 8.3.1:
    current and bus voltage are converted at different points in time)."""
    chip, bus = ina219
    write_reg(bus, 0x41, 0x00, 0x2000 | 0b11 << 11 | 0b1010 << 7 | 0b1010 << 3 | 0b111)
    chip.set_inputs(0.010, 1.0)
    chip.advance(2.13e-3)
    chip.set_inputs(0.030, 3.0)
    chip.advance(2.13e-3)
    assert chip.peek(0x01) == 1000                       # 10 mV at 10 µV
    assert chip.peek(0x02) >> 3 == 750                   # 3 V at 4 mV


def test_ina226_noise_falls_with_averaging():
    """Per-sample noise 2 LSB; averaging 16 samples gives sigma = 0.5 LSB (+-25 %)."""
    chip = Ina226(0x40, noise_lsb=2.0, seed=3)
    bus = EmulatedBus([chip])
    write_reg(bus, 0x40, 0x00, 0x4000 | 0b010 << 9 | 0b000 << 6 | 0b000 << 3 | 0b111)
    chip.set_inputs(0.05, 10.0)
    values = []
    for _ in range(400):
        chip.advance(chip.conversion_cycle())
        values.append(np.int16(chip.peek(0x01)))
    assert np.mean(values) == pytest.approx(20000, abs=0.2)
    assert np.std(values) == pytest.approx(0.5, rel=0.25)


def test_triggered_mode_converts_once(ina226):
    chip, bus = ina226
    chip.set_inputs(0.010, 3.0)
    write_reg(bus, 0x40, 0x00, 0x4123)                   # shunt and bus, triggered
    chip.advance(0.1)
    assert chip.conversions == 1
    chip.set_inputs(0.020, 3.0)
    chip.advance(0.1)
    assert read_reg(bus, 0x40, 0x01) == 4000             # idle: old value kept
    write_reg(bus, 0x40, 0x00, 0x4123)                   # trigger again
    chip.advance(0.1)
    assert read_reg(bus, 0x40, 0x01) == 8000


def test_power_down_stops_conversions(ina226):
    chip, bus = ina226
    write_reg(bus, 0x40, 0x00, 0x4120)
    chip.set_inputs(0.010, 3.0)
    chip.advance(0.1)
    assert chip.conversions == 0


def test_shunt_only_mode_keeps_bus_register(ina226):
    chip, bus = ina226
    chip.set_inputs(0.010, 3.0)
    chip.advance(0.01)
    write_reg(bus, 0x40, 0x00, 0x4125)                   # shunt continuous
    chip.set_inputs(0.020, 6.0)
    chip.advance(0.01)
    assert read_reg(bus, 0x40, 0x01) == 8000
    assert read_reg(bus, 0x40, 0x02) == 2400


def test_reset_bit_restores_defaults(ina226):
    chip, bus = ina226
    write_reg(bus, 0x40, 0x05, 1234)
    write_reg(bus, 0x40, 0x00, 0x4527)
    write_reg(bus, 0x40, 0x00, 0x8000)
    assert read_reg(bus, 0x40, 0x00) == 0x4127
    assert read_reg(bus, 0x40, 0x05) == 0


def test_reserved_bits(ina226, ina219):
    chip, bus = ina226
    write_reg(bus, 0x40, 0x05, 0xFFFF)
    assert chip.peek(0x05) == 0x7FFF                     # INA226 CAL bit 15 reserved
    write_reg(bus, 0x40, 0x00, 0x0127)
    assert chip.peek(0x00) == 0x4127                     # bits 14..12 read 100
    chip219, bus219 = ina219
    write_reg(bus219, 0x41, 0x05, 0x1235)
    assert chip219.peek(0x05) == 0x1234                  # INA219 CAL bit 0 (FS0) is 0


def test_read_only_registers_ignore_writes(ina226):
    chip, bus = ina226
    write_reg(bus, 0x40, 0x01, 0x1234)
    write_reg(bus, 0x40, 0xFE, 0x0000)
    assert chip.peek(0x01) == 0
    assert chip.peek(0xFE) == 0x5449


def test_ina219_conversion_times_from_adc_codes(ina219):
    chip, bus = ina219
    assert chip.conversion_cycle() == pytest.approx(2 * 532e-6)   # reset: 12-bit, 1 sample
    write_reg(bus, 0x41, 0x00, 0x3800 | 0b1011 << 7 | 0b1010 << 3 | 7)  # 8 and 4 samples
    assert chip.conversion_cycle() == pytest.approx(4.26e-3 + 2.13e-3)
    write_reg(bus, 0x41, 0x00, 0x3800 | 0b0000 << 7 | 0b0001 << 3 | 7)  # 9 and 10 bit
    assert chip.conversion_cycle() == pytest.approx(84e-6 + 148e-6)


def test_ina219_pga_range_clips_and_flags_overflow(ina219):
    chip, bus = ina219
    write_reg(bus, 0x41, 0x00, 0x2000 | 0b0011 << 7 | 0b0011 << 3 | 7)  # PG /1: +-40 mV
    write_reg(bus, 0x41, 0x05, 4096)
    chip.set_inputs(0.050, 5.0)
    chip.advance(0.01)
    assert read_reg(bus, 0x41, 0x01) == 4000
    assert read_reg(bus, 0x41, 0x02) & 0x1               # OVF


def test_ina219_low_resolution_mode_quantises(ina219):
    chip, bus = ina219
    write_reg(bus, 0x41, 0x00, 0x3800 | 0b0011 << 7 | 0b0000 << 3 | 7)  # shunt 9-bit
    chip.set_inputs(0.01234, 5.0)
    chip.advance(0.01)
    assert chip.peek(0x01) == 1232                       # multiple of 2**3 LSB of 10 µV


def test_ina226_alert_shunt_over_limit_latched(ina226):
    chip, bus = ina226
    write_reg(bus, 0x40, 0x07, 4000)                     # 10 mV
    write_reg(bus, 0x40, 0x06, 0x8001)                   # SOL, latched
    chip.set_inputs(0.012, 3.0)
    chip.advance(0.01)
    assert chip.alert_asserted and chip.alert_pin_low
    chip.set_inputs(0.005, 3.0)
    chip.advance(0.01)
    assert chip.alert_asserted                           # latched until mask/enable is read
    assert read_reg(bus, 0x40, 0x06) & 0x10              # AFF
    assert not chip.alert_asserted


def test_ina226_conversion_ready_alert(ina226):
    chip, bus = ina226
    write_reg(bus, 0x40, 0x06, 0x0400)                   # CNVR alert
    chip.advance(0.01)
    assert chip.alert_asserted
    read_reg(bus, 0x40, 0x06)
    assert not chip.alert_asserted


def test_unknown_register_is_nacked(ina226):
    _, bus = ina226
    with pytest.raises(OSError) as info:
        bus.read_word_data(0x40, 0x08)
    assert info.value.errno == errno.EREMOTEIO


@pytest.mark.parametrize('address', [0x3F, 0x50, -1], ids=['below', 'above', 'negative'])
def test_address_out_of_range_is_rejected(address):
    with pytest.raises(I2cConfigError, match=repr(address)):
        Ina226(address)
