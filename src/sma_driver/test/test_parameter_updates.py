"""Unit tests of sma_driver.parameter_updates (check_update, apply_to_supervisor), no rclpy.

The objects are real: the shipped robots goergen_3wire (three 0.6 A wires, sensing 0.02 A,
no on-time rule) and atbr_tendril (on-time rule of 15 s at start), their start DriverConfig
from driver_defaults, and a SafetySupervisor built as the driver node builds it.

Covered: each run-time guard may be lowered (tightened) and restored up to its start value, but
a value that weakens it beyond the start is refused with a DriverConfigError naming the
parameter; max_current may only lower the description's limit and not below the sensing
current; sensing_current is bounded by the start value and the limits in force; use_sim_time
and (off the sim backend) sim_link_down are refused; other names pass; apply_to_supervisor
sets the supervisor's guard values and leaves it alone for other names.
"""

import math

import numpy as np
import pytest
from sma_description import load_robot

from sma_driver.config import (DriverConfig, absolute_limits, driver_defaults,
                               validate_config, wire_thermal_models)
from sma_driver.errors import DriverConfigError
from sma_driver.parameter_updates import apply_to_supervisor, check_update
from sma_driver.safety import SafetySupervisor, ThermalGuard


def build(robot='goergen_3wire', backend='sim'):
    """(description, start config, supervisor) as the driver node makes them."""
    d = load_robot(robot)
    defaults = driver_defaults(d)
    config = validate_config(DriverConfig(
        robot=robot, backend=backend,
        **{k: v for k, v in defaults.items() if k in DriverConfig.__dataclass_fields__}), d)
    guard = ThermalGuard(wire_thermal_models(d, defaults), config.ambient_temperature,
                         config.max_wire_temperature, config.max_on_time,
                         config.sensing_current, config.on_time_recovery)
    supervisor = SafetySupervisor(absolute_limits(d), d.max_channels_on, guard,
                                  config.command_timeout, config.max_current,
                                  config.sensing_current, names=d.wire_ids)
    return d, config, supervisor


@pytest.fixture
def goergen():
    return build()


def check(setup, name, value, backend='sim'):
    d, config, supervisor = setup
    check_update(name, value, supervisor=supervisor, backend=backend, start_config=config,
                 description=d)


def refused(setup, name, value, backend='sim'):
    """The refusal's message; it must name the parameter."""
    with pytest.raises(DriverConfigError) as info:
        check(setup, name, value, backend)
    assert name in str(info.value)
    return str(info.value)


def test_the_start_configuration_of_the_shipped_robot_is_what_the_tests_assume(goergen):
    d, config, supervisor = goergen
    assert config.command_timeout == 0.5 and config.sensing_current == 0.02
    assert config.max_wire_temperature == 473.15 and config.max_on_time == 0.0
    assert config.publish_rate == 200.0 and config.on_time_recovery == 30.0
    assert supervisor.limits.tolist() == [0.6, 0.6, 0.6]


@pytest.mark.parametrize('name, lower, start, above', [
    ('command_timeout', 0.1, 0.5, 0.51),
    ('max_wire_temperature', 400.0, 473.15, 473.2),
    ('sensing_current', 0.0, 0.02, 0.021),
])
def test_a_guard_may_be_lowered_and_restored_to_its_start_value_but_not_raised_above(
        goergen, name, lower, start, above):
    check(goergen, name, lower)
    check(goergen, name, start)
    message = refused(goergen, name, above)
    assert repr(start) in message          # the bound is quoted


@pytest.mark.parametrize('name, higher, start, below', [
    ('on_time_recovery', 120.0, 30.0, 29.9),
    ('publish_rate', 1000.0, 200.0, 199.0),
])
def test_a_guard_bounded_from_below_may_be_raised_and_restored_but_not_lowered_beyond(
        goergen, name, higher, start, below):
    check(goergen, name, higher)
    check(goergen, name, start)
    message = refused(goergen, name, below)
    assert repr(start) in message


def test_the_start_value_bounds_a_restore_not_the_value_in_force(goergen):
    d, config, supervisor = goergen
    check(goergen, 'command_timeout', 0.1)
    apply_to_supervisor(supervisor, 'command_timeout', 0.1)
    check(goergen, 'command_timeout', 0.5)            # restored above the value in force
    refused(goergen, 'command_timeout', 0.6)


@pytest.mark.parametrize('name, value', [
    ('command_timeout', 0.0), ('command_timeout', -0.1), ('command_timeout', math.nan),
    ('command_timeout', math.inf),
    ('max_wire_temperature', 293.15),                 # not above ambient
    ('max_wire_temperature', 250.0), ('max_wire_temperature', math.nan),
    ('sensing_current', -0.001), ('sensing_current', math.nan), ('sensing_current', math.inf),
    ('on_time_recovery', 3601.0), ('on_time_recovery', math.nan),
    ('reconnect_delay', 0.001), ('reconnect_delay', 61.0),
    ('reconnect_max_delay', 0.001), ('reconnect_max_delay', 601.0),
    ('publish_rate', 0.0), ('publish_rate', math.nan),
    ('max_on_time', -1.0),
])
def test_out_of_range_guard_values_are_refused_naming_the_parameter(goergen, name, value):
    refused(goergen, name, value)


@pytest.mark.parametrize('name, value', [
    ('reconnect_delay', 0.01), ('reconnect_delay', 60.0), ('reconnect_max_delay', 600.0),
    ('reconnect_max_delay', 0.01),
])
def test_the_reconnect_delays_may_change_within_their_ranges(goergen, name, value):
    check(goergen, name, value)


def test_max_on_time_is_free_where_the_robot_starts_without_the_rule(goergen):
    for value in (0.0, 5.0, 1000.0):
        check(goergen, 'max_on_time', value)


def test_max_on_time_of_the_tendril_may_only_be_lowered_and_never_switched_off():
    tendril = build('atbr_tendril')
    assert tendril[1].max_on_time == 15.0
    check(tendril, 'max_on_time', 5.0)
    check(tendril, 'max_on_time', 15.0)
    assert '15.0' in refused(tendril, 'max_on_time', 15.5)
    assert 'off' in refused(tendril, 'max_on_time', 0.0)


def test_max_current_may_lower_and_restore_the_description_limit_but_never_raise_it(goergen):
    for value in (0.1, 0.3, 0.6, math.inf):
        check(goergen, 'max_current', value)
    assert '0.6' in refused(goergen, 'max_current', 0.61)
    for value in (0.0, -0.3, math.nan, -math.inf):
        refused(goergen, 'max_current', value)


def test_max_current_below_the_sensing_current_is_refused(goergen):
    check(goergen, 'max_current', 0.02)                   # equal to sensing: allowed
    message = refused(goergen, 'max_current', 0.019)
    assert 'sensing_current' in message


def test_max_current_below_a_lowered_sensing_current_is_allowed(goergen):
    d, config, supervisor = goergen
    apply_to_supervisor(supervisor, 'sensing_current', 0.005)
    check(goergen, 'max_current', 0.01)
    refused(goergen, 'max_current', 0.004)


def test_sensing_current_is_bounded_by_the_limits_in_force(goergen):
    d, config, supervisor = goergen
    apply_to_supervisor(supervisor, 'sensing_current', 0.0)
    apply_to_supervisor(supervisor, 'max_current', 0.015)
    check(goergen, 'sensing_current', 0.015)
    message = refused(goergen, 'sensing_current', 0.016)   # below the start value, above 0.015
    assert '0.015' in message


def test_use_sim_time_is_refused_whatever_the_value(goergen):
    for value in (True, False):
        assert 'steady clock' in refused(goergen, 'use_sim_time', value)


def test_sim_link_down_applies_to_the_sim_backend_only(goergen):
    check(goergen, 'sim_link_down', True, backend='sim')
    check(goergen, 'sim_link_down', False, backend='sim')
    for backend in ('serial', 'i2c'):
        refused(goergen, 'sim_link_down', True, backend=backend)


def test_other_parameters_pass_unchecked(goergen):
    for name, value in (('sim_truth_rate', 10.0), ('ambient_temperature', 400.0),
                        ('some_other_parameter', 'anything')):
        check(goergen, name, value)


# apply_to_supervisor -------------------------------------------------------------------------
def test_apply_max_current_lowers_the_limits_and_the_output(goergen):
    d, config, supervisor = goergen
    apply_to_supervisor(supervisor, 'max_current', 0.3)
    assert supervisor.max_current == 0.3
    assert supervisor.limits.tolist() == [0.3, 0.3, 0.3]
    supervisor.command([0.5, 0.2, 0.0], now=0.0)
    assert supervisor.output(0.1, True).tolist() == [0.3, 0.2, 0.02]
    apply_to_supervisor(supervisor, 'max_current', math.inf)      # restored
    assert supervisor.limits.tolist() == [0.6, 0.6, 0.6]
    supervisor.command([0.5, 0.2, 0.0], now=0.2)
    assert supervisor.output(0.3, True).tolist() == [0.5, 0.2, 0.02]


def test_apply_sensing_current_sets_the_idle_current_and_the_guard_threshold(goergen):
    d, config, supervisor = goergen
    apply_to_supervisor(supervisor, 'sensing_current', 0.01)
    assert supervisor.sensing_current == 0.01
    assert supervisor.guard.sensing_current == 0.01
    assert supervisor.output(0.0, False).tolist() == [0.01, 0.01, 0.01]


def test_apply_command_timeout_sets_the_watchdog(goergen):
    d, config, supervisor = goergen
    supervisor.command([0.3, 0.0, 0.0], now=10.0)
    apply_to_supervisor(supervisor, 'command_timeout', 0.25)
    assert supervisor.watchdog.timeout == 0.25
    assert supervisor.output(10.25, True).tolist() == [0.3, 0.02, 0.02]
    assert supervisor.output(10.26, True).tolist() == [0.02, 0.02, 0.02]   # expired


def test_apply_thermal_guard_values(goergen):
    d, config, supervisor = goergen
    guard = supervisor.guard
    apply_to_supervisor(supervisor, 'max_wire_temperature', 400)
    apply_to_supervisor(supervisor, 'max_on_time', 4)
    apply_to_supervisor(supervisor, 'on_time_recovery', 60)
    assert guard.max_temperature == 400.0 and isinstance(guard.max_temperature, float)
    assert guard.max_on_time == 4.0 and isinstance(guard.max_on_time, float)
    assert guard.on_time_recovery == 60.0 and isinstance(guard.on_time_recovery, float)
    assert guard.drain_rate == pytest.approx(4.0 / 60.0)


def test_apply_leaves_the_supervisor_alone_for_other_names(goergen):
    d, config, supervisor = goergen
    guard = supervisor.guard

    def snapshot():
        return (supervisor.max_current, supervisor.limits.tolist(), supervisor.sensing_current,
                supervisor.watchdog.timeout, guard.max_temperature, guard.max_on_time,
                guard.on_time_recovery, guard.sensing_current)

    before = snapshot()
    for name, value in (('publish_rate', 1000.0), ('reconnect_delay', 1.0),
                        ('reconnect_max_delay', 10.0), ('sim_link_down', True),
                        ('use_sim_time', True), ('ambient_temperature', 300.0)):
        apply_to_supervisor(supervisor, name, value)
    assert snapshot() == before
    assert np.isfinite(guard.temperature).all()
