"""Unit tests of the driver's safety rules (sma_driver.safety, sma_driver.config)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from sma_driver.config import (COMMAND_TIMEOUT_CEILING, DriverConfig, WireThermal,
                               check_runtime_guard, driver_defaults,
                               material_thermal_constants, validate_config,
                               wire_thermal_models)
from sma_hardware_interface.errors import CommandRejected
from sma_driver.errors import DriverConfigError
from sma_driver.safety import (AMBIENT_FLOOR, ON_MARGIN, RESET_MARGIN, EStopLatch,
                               SafetySupervisor, ThermalGuard, Watchdog, check_relay_topology,
                               clamp, steady_safe_current, validate_command)
from sma_description import load_robot, parse_robot_description
from sma_description.errors import MaterialError, RobotDescriptionError


@pytest.fixture(scope='module')
def goergen():
    return load_robot('goergen_3wire')


@pytest.fixture(scope='module')
def tendril():
    return load_robot('atbr_tendril')


def with_driver_block(description, block):
    """``description`` re-parsed with its ``driver`` block replaced by ``block``."""
    import yaml
    raw = yaml.safe_load(open(description.source))
    raw['driver'] = block
    return parse_robot_description(raw)


def make_supervisor(description, **kw):
    d = driver_defaults(description)
    guard = ThermalGuard(wire_thermal_models(description, d), d['ambient_temperature'],
                         d['max_wire_temperature'], d['max_on_time'])
    return SafetySupervisor([w.max_current for w in description.wires],
                            description.max_channels_on, guard,
                            kw.pop('command_timeout', 0.5), names=description.wire_ids, **kw)


# validation --------------------------------------------------------------------------------
@pytest.mark.parametrize('values, match', [
    ([], 'empty'),
    ([0.1, 0.2], 'has 2 values, expected 3'),
    ([0.1, 0.2, 0.3, 0.4], 'has 4 values'),
    ([0.1, math.nan, 0.0], r'non-finite values at channels \[1\]'),
    ([math.inf, 0.0, 0.0], r'non-finite values at channels \[0\]'),
    ([0.1, 0.0, -0.01], r'negative currents at channels \[2\]'),
    (['a', 0.0, 0.0], 'not numeric'),
], ids=['empty', 'short', 'long', 'nan', 'inf', 'negative', 'text'])
def test_validate_command_rejects_bad_commands_with_reason(values, match):
    with pytest.raises(CommandRejected, match=match):
        validate_command(values, 3)


def test_validate_command_returns_copy():
    src = np.array([0.1, 0.0, 0.2])
    out = validate_command(src, 3)
    out[0] = 9.0
    assert src[0] == 0.1


def test_command_rejected_is_value_error():
    with pytest.raises(ValueError):
        validate_command([], 3)


# clamp -------------------------------------------------------------------------------------
def test_clamp_limits_each_channel_to_its_own_limit():
    out = clamp(np.array([1.0, 0.2, 0.5]), np.array([0.6, 0.6, 0.3]))
    np.testing.assert_allclose(out, [0.6, 0.2, 0.3], rtol=0, atol=0)


def test_supervisor_clamps_to_lowered_max_current(goergen):
    sup = make_supervisor(goergen, max_current=0.25)
    out = sup.command([0.5, 0.1, 0.0], now=0.0)
    np.testing.assert_allclose(out, [0.25, 0.1, 0.0])
    np.testing.assert_allclose(sup.output(0.1, active=True), [0.25, 0.1, 0.0])


def test_supervisor_clamps_to_description_limit(goergen):
    sup = make_supervisor(goergen)
    np.testing.assert_allclose(sup.command([5.0, 0.0, 0.0], 0.0), [0.6, 0.0, 0.0])


@pytest.mark.parametrize('value', [0.61, 1.0, 0.0, -0.1, math.nan])
def test_max_current_can_never_be_raised_above_description(goergen, value):
    sup = make_supervisor(goergen, max_current=0.3)
    with pytest.raises(DriverConfigError, match='max_current'):
        sup.set_max_current(value)
    assert sup.max_current == 0.3
    np.testing.assert_allclose(sup.limits, [0.3] * 3)


def test_max_current_may_be_restored_up_to_description(goergen):
    sup = make_supervisor(goergen, max_current=0.3)
    sup.set_max_current(0.6)
    np.testing.assert_allclose(sup.limits, [0.6] * 3)


def test_lowering_max_current_clamps_a_command_already_in_force(goergen):
    sup = make_supervisor(goergen)
    sup.command([0.5, 0.0, 0.0], 0.0)
    sup.set_max_current(0.2)
    np.testing.assert_allclose(sup.output(0.1, True), [0.2, 0.0, 0.0])


# rejection keeps the last command ----------------------------------------------------------
def test_rejected_command_keeps_last_valid_and_counts(goergen):
    sup = make_supervisor(goergen)
    sup.command([0.3, 0.0, 0.0], 0.0)
    for bad in ([math.nan, 0, 0], [-1, 0, 0], [0.1], []):
        with pytest.raises(CommandRejected):
            sup.command(bad, 0.1)
    assert sup.rejected_count == 4
    assert 'empty' in sup.last_reject_reason
    np.testing.assert_allclose(sup.output(0.2, True), [0.3, 0.0, 0.0])
    # the watchdog still runs from the last *valid* command (t = 0)
    np.testing.assert_allclose(sup.output(0.51, True), [0.0, 0.0, 0.0])


# relay topology ----------------------------------------------------------------------------
def test_relay_topology_rejects_more_channels_than_allowed():
    with pytest.raises(CommandRejected, match=r"2 channels on \['a', 'c'\].*at most 1"):
        check_relay_topology(np.array([0.5, 0.0, 0.1]), 1, ['a', 'b', 'c'])
    check_relay_topology(np.array([0.0, 0.0, 1.0]), 1)
    check_relay_topology(np.zeros(3), 1)


def test_tendril_supervisor_rejects_two_zones_and_keeps_one_zone():
    atbr = load_robot('atbr_tendril')
    sup = make_supervisor(atbr)
    cmd = np.zeros(15)
    cmd[4] = 1.0
    sup.command(cmd, 0.0)
    two = cmd.copy()
    two[7] = 1.0
    with pytest.raises(CommandRejected, match="s2_z2.*s3_z2"):
        sup.command(two, 0.1)
    out = sup.output(0.2, True)
    assert np.count_nonzero(out) == 1 and out[4] == 1.0


def test_sensing_current_only_where_topology_allows_all_channels(goergen):
    sup = make_supervisor(goergen, sensing_current=0.02)
    np.testing.assert_allclose(sup.output(0.0, active=False), [0.02] * 3)
    atbr = load_robot('atbr_tendril')
    sup_t = make_supervisor(atbr, sensing_current=0.02)
    assert np.count_nonzero(sup_t.output(0.0, active=False)) == 0


def test_sensing_current_above_limit_is_rejected(goergen):
    sup = make_supervisor(goergen, max_current=0.1)
    with pytest.raises(DriverConfigError, match='sensing_current 0.2'):
        sup.set_sensing_current(0.2)


def test_limit_below_sensing_current_lowers_the_sensing_current_with_it(goergen):
    sup = make_supervisor(goergen, sensing_current=0.02)
    sup.set_max_current(0.015625)                       # the example hypothesis found
    assert sup.sensing_current == 0.015625
    np.testing.assert_allclose(sup.output(0.0, active=False), [0.015625] * 3)
    sup.command([0.0, 0.0, 0.0], 0.0)
    assert np.all(sup.output(0.0, active=True) <= 0.015625)
    sup.set_max_current(0.6)                            # restored: the requested value again
    assert sup.sensing_current == 0.02
    np.testing.assert_allclose(sup.output(0.0, active=False), [0.02] * 3)


# watchdog ----------------------------------------------------------------------------------
def test_watchdog_expires_after_timeout_and_recovers_on_next_command(goergen):
    sup = make_supervisor(goergen, command_timeout=0.5, sensing_current=0.02)
    sup.command([0.3, 0.1, 0.0], 10.0)
    np.testing.assert_allclose(sup.output(10.49, True), [0.3, 0.1, 0.02])
    np.testing.assert_allclose(sup.output(10.51, True), [0.02, 0.02, 0.02])
    assert sup.state(10.51).watchdog_expired
    sup.command([0.2, 0.0, 0.0], 11.0)
    np.testing.assert_allclose(sup.output(11.01, True), [0.2, 0.02, 0.02])
    assert not sup.state(11.01).watchdog_expired


def test_watchdog_is_idle_before_first_command():
    wd = Watchdog(0.5)
    assert wd.idle and not wd.expired(1e9)
    wd.feed(1.0)
    assert not wd.expired(1.5) and wd.expired(1.5001)
    with pytest.raises(DriverConfigError, match='-1'):
        Watchdog(-1.0)


def test_raising_the_watchdog_timeout_never_revives_an_expired_command():
    """0.2 s timeout, fed at 1.0 s: expired from 1.2 s on; back to 0.5 s at 1.3 s (within 0.5 s
    of the feed) it stays expired; a lower timeout brings the deadline forward; the next feed
    runs under the new timeout."""
    wd = Watchdog(0.2)
    wd.feed(1.0)
    assert wd.expired(1.25)
    wd.timeout = 0.5
    assert wd.expired(1.3) and wd.expired(1.45)
    wd.feed(2.0)
    assert not wd.expired(2.45) and wd.expired(2.51)
    wd.feed(3.0)
    wd.timeout = 0.1
    assert not wd.expired(3.09) and wd.expired(3.11)
    wd.timeout = 0.5
    assert wd.expired(3.11)


def test_supervisor_keeps_a_command_ended_by_the_watchdog_off_when_the_timeout_is_raised(
        goergen):
    sup = make_supervisor(goergen, command_timeout=0.2, sensing_current=0.02)
    sup.command([0.3, 0.0, 0.0], 1.0)
    np.testing.assert_allclose(sup.output(1.1, True), [0.3, 0.02, 0.02])
    np.testing.assert_allclose(sup.output(1.25, True), [0.02, 0.02, 0.02])
    sup.watchdog.timeout = 0.5
    np.testing.assert_allclose(sup.output(1.3, True), [0.02, 0.02, 0.02])


# lifecycle gating, enable, e-stop ----------------------------------------------------------
def test_no_commanded_current_unless_active(goergen):
    sup = make_supervisor(goergen)
    sup.command([0.3, 0.3, 0.3], 0.0)
    np.testing.assert_allclose(sup.output(0.1, active=False), 0.0)


def test_disable_stops_commanded_current_keeps_sensing(goergen):
    sup = make_supervisor(goergen, sensing_current=0.02)
    sup.command([0.3, 0.0, 0.0], 0.0)
    sup.enabled = False
    np.testing.assert_allclose(sup.output(0.1, True), [0.02] * 3)
    sup.enabled = True
    np.testing.assert_allclose(sup.output(0.1, True), [0.3, 0.02, 0.02])


def test_estop_latches_zero_including_sensing_until_reset(goergen):
    sup = make_supervisor(goergen, sensing_current=0.02)
    sup.command([0.3, 0.0, 0.0], 0.0)
    sup.estop.trigger('test')
    sup.command([0.4, 0.0, 0.0], 0.1)        # accepted, but nothing flows
    np.testing.assert_allclose(sup.output(0.2, True), 0.0)
    ok, _ = sup.reset()
    assert ok
    np.testing.assert_allclose(sup.output(0.3, True), [0.4, 0.02, 0.02])


def test_estop_latch_keeps_first_reason():
    latch = EStopLatch()
    latch.trigger('a')
    latch.trigger('b')
    assert latch.latched and latch.reason == 'a'
    latch.reset()
    assert not latch.latched and latch.reason == ''


# thermal guard -----------------------------------------------------------------------------
def test_thermal_constants_from_geometry(goergen):
    (m, *_), d = wire_thermal_models(goergen), 150e-6
    # independent: m c = rho * pi d^2/4 * L * c ; G = 0.8 h pi d L (the guard's share of h)
    np.testing.assert_allclose(m.heat_capacity, 6450 * math.pi * d * d / 4 * 0.1 * 837,
                               rtol=1e-12)
    h = material_thermal_constants(goergen)['convection_coefficient']
    np.testing.assert_allclose(m.conductance, 0.8 * h * math.pi * d * 0.1, rtol=1e-12)
    fish = wire_thermal_models(load_robot('fish_3segment'))[0]
    # V-shaped wire: two legs of 87 mm = 174 mm of wire
    h_fish = material_thermal_constants(load_robot('fish_3segment'))['convection_coefficient']
    np.testing.assert_allclose(fish.conductance, 0.8 * h_fish * math.pi * d * 0.174,
                               rtol=1e-12)
    tendril = wire_thermal_models(load_robot('atbr_tendril'))[0]
    assert math.isnan(tendril.heat_capacity)


def test_thermal_constants_are_the_robot_files_h_never_a_default(goergen):
    """goergen_3wire says h = 250 W/(m^2 K): the guard's conductance is built from it."""
    (m, *_), d = wire_thermal_models(goergen), 150e-6
    assert material_thermal_constants(goergen) == {
        'density': 6450.0, 'specific_heat': 837.0, 'convection_coefficient': 250.0}
    np.testing.assert_allclose(m.conductance, 0.8 * 250.0 * math.pi * d * 0.1, rtol=1e-12)


def _without_material(description):
    import yaml
    raw = yaml.safe_load(open(description.source))
    del raw['material']
    return raw


def test_thermal_constants_without_material_block_are_an_error_not_a_fallback(goergen):
    bare = parse_robot_description(_without_material(goergen), source='bare.yaml')
    with pytest.raises(MaterialError, match="'bare.yaml': material: missing: the driver's "
                                            "overheat guard needs it"):
        wire_thermal_models(bare, driver_defaults(bare))


def test_driver_block_may_give_the_guard_constants_instead(goergen):
    raw = _without_material(goergen)
    raw['driver'] = {'density': 6000.0, 'specific_heat': 800.0, 'convection_coefficient': 90.0}
    d = parse_robot_description(raw)
    (m, *_) = wire_thermal_models(d, driver_defaults(d))
    np.testing.assert_allclose(m.conductance, 0.8 * 90.0 * math.pi * 150e-6 * 0.1, rtol=1e-12)
    np.testing.assert_allclose(m.heat_capacity,
                               6000.0 * math.pi * 150e-6 ** 2 / 4 * 0.1 * 800.0, rtol=1e-12)


def test_driver_block_overrides_one_constant_of_the_material(goergen):
    d = with_driver_block(goergen, {'convection_coefficient': 120.0})
    (m, *_) = wire_thermal_models(d, driver_defaults(d))
    np.testing.assert_allclose(m.conductance, 0.8 * 120.0 * math.pi * 150e-6 * 0.1, rtol=1e-12)
    np.testing.assert_allclose(m.heat_capacity,
                               6450.0 * math.pi * 150e-6 ** 2 / 4 * 0.1 * 837.0, rtol=1e-12)


def test_tendril_needs_no_material(tendril):
    assert all(math.isnan(m.heat_capacity)
               for m in wire_thermal_models(tendril, driver_defaults(tendril)))


def test_thermal_estimate_matches_first_order_solution():
    model = WireThermal(heat_capacity=0.01, conductance=0.005, nominal_resistance=5.0)
    guard = ThermalGuard([model], 293.15, 1e6)
    i, r, t_end = 0.3, 6.0, 3.0
    for _ in range(3000):
        guard.update(np.array([i]), np.array([r]), 1e-3)
    tau, dt_ss = 0.01 / 0.005, i * i * r / 0.005
    expected = 293.15 + dt_ss * (1 - math.exp(-t_end / tau))
    np.testing.assert_allclose(guard.temperature[0], expected, rtol=1e-9)


def test_thermal_estimate_uses_nominal_resistance_where_unmeasured():
    model = WireThermal(0.01, 0.005, 5.0)
    a, b = ThermalGuard([model], 293.15, 1e6), ThermalGuard([model], 293.15, 1e6)
    a.update(np.array([0.3]), np.array([math.nan]), 1.0)
    b.update(np.array([0.3]), np.array([5.0]), 1.0)
    np.testing.assert_allclose(a.temperature, b.temperature, rtol=1e-12)


def test_overheat_trips_wire_latched_and_reset_only_after_cooling(goergen):
    sup = make_supervisor(goergen, sensing_current=0.02)
    model = wire_thermal_models(goergen)[0]
    r = 6.85
    # time to reach 473.15 K from 293.15 K at 0.6 A, from the first-order solution
    dt_ss = 0.36 * r / model.conductance
    tau = model.heat_capacity / model.conductance
    t_trip = -tau * math.log(1 - 180.0 / dt_ss)
    sup.command([0.6, 0.0, 0.0], 0.0)
    t, dt, tripped_at = 0.0, 1e-3, None
    while t < 3 * t_trip:
        cur = sup.output(t, True)
        new = sup.observe(cur, np.full(3, r), dt)
        t += dt
        sup.command([0.6, 0.0, 0.0], t)
        if new:
            assert new == [0]
            tripped_at = t
            break
    assert tripped_at == pytest.approx(t_trip, abs=2e-3)
    assert 'overheat' in sup.state(t).trip_reasons[0]
    np.testing.assert_allclose(sup.output(t, True), [0.0, 0.02, 0.02])
    ok, msg = sup.reset()
    assert not ok and "'w1'" in msg and sup.guard.tripped[0]
    # cool with no current until RESET_MARGIN below the limit (analytic cooling time)
    t_cool = tau * math.log((sup.guard.temperature[0] - 293.15)
                            / (180.0 - RESET_MARGIN)) + 0.01
    sup.observe(np.zeros(3), np.full(3, r), t_cool)
    ok, _ = sup.reset()
    assert ok and not sup.guard.tripped[0]
    sup.command([0.6, 0.0, 0.0], t + t_cool)
    np.testing.assert_allclose(sup.output(t + t_cool, True)[0], 0.6)


def test_estimate_runs_hotter_than_the_simulated_wire(goergen):
    """0.6 A on w1 of the simulated robot for 8 s (its steady state, ~499 K, is above the
    473.15 K limit): the guard's estimate (from the measured samples at 200 Hz) is above the
    true wire temperature wherever that is within 100 K of the limit, so it crosses the limit
    first (with the physics' own constants it ran 2-3 K below)."""
    from sma_sim_hw.robot_sim import RobotSim
    sim = RobotSim(goergen, seed=0)
    guard = ThermalGuard(wire_thermal_models(goergen, driver_defaults(goergen)), 293.15, 1e6)
    current = np.array([0.6, 0.02, 0.02])
    crossed = {}
    for k in range(8000):
        sim.step(current, 1e-3)
        if k % 5 == 4:
            m = sim.measure()
            guard.update(m.current, m.resistance, 5e-3)
            true = sim.truth().temperature[0]
            if true > 473.15 - 100.0:
                assert guard.temperature[0] > true, k
            for name, value in (('estimate', guard.temperature[0]), ('truth', true)):
                if value > 473.15:
                    crossed.setdefault(name, k)
    assert crossed['estimate'] < crossed['truth'] - 300      # by more than 0.3 s


def test_steady_safe_current_holds_below_the_limit_on_the_simulator(goergen):
    """10 s at the steady safe current on a simulated goergen wire: no trip, and the guard's
    estimate ends more than 20 K below the limit (its own 30 K margin less what the measured
    resistance reads above 1.25 x nominal)."""
    from sma_sim_hw.robot_sim import RobotSim
    models = wire_thermal_models(goergen, driver_defaults(goergen))
    safe = steady_safe_current(models, 293.15, 473.15)
    assert np.all((0.3 < safe) & (safe < 0.6)), safe
    sim = RobotSim(goergen, seed=0)
    guard = ThermalGuard(models, 293.15, 473.15)
    current = np.array([safe[0], 0.02, 0.02])
    for k in range(10000):
        sim.step(current, 1e-3)
        if k % 5 == 4:
            m = sim.measure()
            assert guard.update(m.current, m.resistance, 5e-3) == []
    assert 473.15 - 30.0 - 15.0 < guard.temperature[0] < 473.15 - 20.0
    assert math.isnan(steady_safe_current(wire_thermal_models(load_robot('atbr_tendril')),
                                          293.15, 473.15)[0])


def test_reset_temperature_never_below_ambient():
    model = WireThermal(0.01, 0.005, 5.0)
    assert ThermalGuard([model], 293.15, 473.15).reset_temperature == 473.15 - RESET_MARGIN
    assert ThermalGuard([model], 293.15, 313.15).reset_temperature == pytest.approx(303.15)


def test_on_time_rule_trips_a_zone_held_on_too_long():
    atbr = load_robot('atbr_tendril')
    sup = make_supervisor(atbr)
    limit = sup.guard.max_on_time
    assert limit == 15.0
    cur = np.zeros(15)
    cur[0] = 1.0
    assert sup.observe(cur, np.full(15, math.nan), limit - 0.1) == []
    assert sup.observe(cur, np.full(15, math.nan), 0.2) == [0]
    assert 'max_on_time' in sup.guard.trip_reason[0]
    ok, message = sup.reset()        # the budget has not drained: the trip stays
    assert not ok and 'on-time budget above 7.5 s' in message
    # off, the 15.1 s budget drains at 15 s / 30 s per second: below 7.5 s after 15.2 s
    off = np.zeros(15)
    sup.observe(off, np.full(15, math.nan), 15.0)
    assert not sup.reset()[0]
    sup.observe(off, np.full(15, math.nan), 0.3)
    ok, _ = sup.reset()
    assert ok and not sup.guard.tripped[0]
    assert sup.guard.on_time[0] == pytest.approx(15.1 - 15.3 * 0.5)   # reset keeps the budget


def test_on_time_budget_is_not_reset_by_short_gaps():
    """A 15 ms gap every 2.5 s (97 % duty) trips within one budget (issue: the stopwatch
    restarted at every gap and never tripped)."""
    atbr = load_robot('atbr_tendril')
    sup = make_supervisor(atbr)
    on, off = np.zeros(15), np.zeros(15)
    on[0] = 1.0
    nan = np.full(15, math.nan)
    t, dt, tripped_at = 0.0, 0.005, None
    while t < 30.0 and tripped_at is None:
        gap = (t % 2.5) > 2.5 - 0.015
        if sup.observe(off if gap else on, nan, dt):
            tripped_at = t
        t += dt
    # on 2.485 s of every 2.5 s, each gap drains 15 ms * 0.5: the budget reaches 15 s at
    # about 15.1 s (the stopwatch rule allowed it forever)
    assert tripped_at is not None and 15.0 < tripped_at < 15.3, tripped_at


def test_on_time_budget_sustained_duty_is_r_over_one_plus_r():
    """max_on_time 15 s, recovery 30 s (r = 0.5): 33 % duty holds, 36 % duty trips."""
    atbr = load_robot('atbr_tendril')
    nan = np.full(15, math.nan)
    for duty, trips in ((0.32, False), (0.36, True)):
        sup = make_supervisor(atbr)
        on, off = np.zeros(15), np.zeros(15)
        on[0] = 1.0
        period, dt, tripped = 10.0, 0.01, False
        for k in range(int(600.0 / dt)):
            phase = (k * dt) % period
            tripped |= bool(sup.observe(on if phase < duty * period else off, nan, dt))
        assert tripped is trips, (duty, sup.guard.on_time[0])


def test_estimate_ambient_is_never_below_the_floor(goergen):
    models = wire_thermal_models(goergen)
    assert ThermalGuard(models, 240.0, 473.15).ambient == AMBIENT_FLOOR
    assert ThermalGuard(models, 310.0, 473.15).ambient == 310.0
    cold = ThermalGuard(models, 240.0, 473.15)
    room = ThermalGuard(models, AMBIENT_FLOOR, 473.15)
    for g in (cold, room):
        g.update(np.full(3, 0.6), np.full(3, 5.0), 1.0)
    np.testing.assert_array_equal(cold.temperature, room.temperature)


def test_rejection_of_a_huge_command_quotes_a_few_values():
    huge = np.full(1_000_000, math.nan)
    with pytest.raises(CommandRejected) as err:
        validate_command(huge, 3)
    assert len(str(err.value)) < 200 and '1000000 values' in str(err.value)
    with pytest.raises(CommandRejected) as err:
        validate_command([math.nan, 1.0, -1.0], 3)
    assert 'nan' in str(err.value)
    values = [math.nan] * 40
    with pytest.raises(CommandRejected) as err:
        validate_command(values, 40)
    assert '36 more' in str(err.value) and len(str(err.value)) < 200


def test_on_time_counts_only_above_sensing_margin(goergen):
    guard = ThermalGuard(wire_thermal_models(goergen), 293.15, 1e6, max_on_time=1.0,
                         sensing_current=0.02)
    assert guard.update(np.full(3, 0.02 + ON_MARGIN / 2), np.full(3, 5.0), 10.0) == []


# config ------------------------------------------------------------------------------------
@pytest.mark.parametrize('field, value, match', [
    ('ambient_temperature', 1.0, r'ambient_temperature must be in \[233.15, 333.15\] K, got 1.0'),
    ('ambient_temperature', 400.0, r'ambient_temperature must be in \[233.15, 333.15\] K'),
    ('reconnect_delay', 5e-324, r'reconnect_delay must be in \[0.01, 60\] s'),
    ('reconnect_max_delay', 1e308, r'reconnect_max_delay must be in \[0.01, 600\] s'),
    ('on_time_recovery', 0.0, r'on_time_recovery must be in \[1, 3600\] s'),
])
def test_config_bounds_the_parameters_that_feed_a_guard(goergen, field, value, match):
    with pytest.raises(DriverConfigError, match=match):
        validate_config(DriverConfig(**{field: value}), goergen)


def test_config_rejects_max_current_above_description(goergen):
    with pytest.raises(DriverConfigError, match=r'max_current 0.7 A would raise'):
        validate_config(DriverConfig(max_current=0.7), goergen)


def test_config_cross_rules_name_both_values(goergen):
    with pytest.raises(DriverConfigError, match='reconnect_delay 2.0 s.*max_delay 1.0'):
        validate_config(DriverConfig(reconnect_delay=2.0, reconnect_max_delay=1.0), goergen)
    with pytest.raises(DriverConfigError, match='sensing_current 0.2 A.*0.1'):
        validate_config(DriverConfig(max_current=0.1, sensing_current=0.2), goergen)
    with pytest.raises(DriverConfigError, match=r"backend must be one of .* 'can'"):
        validate_config(DriverConfig(backend='can'), goergen)
    with pytest.raises(DriverConfigError, match='publish_rate'):
        validate_config(DriverConfig(publish_rate=5000.0), goergen)
    assert validate_config(DriverConfig(), goergen) == DriverConfig()


def test_driver_block_overrides_defaults_and_unknown_keys_fail(goergen):
    from sma_description import parse_robot_description
    import yaml
    raw = yaml.safe_load(open(goergen.source))
    raw['driver'] = {'sensing_current': 0.03}
    assert driver_defaults(parse_robot_description(raw))['sensing_current'] == 0.03
    raw['driver'] = {'sensing_curent': 0.03}
    with pytest.raises(DriverConfigError, match='driver.sensing_curent: unknown key'):
        driver_defaults(parse_robot_description(raw))


# hard limits and runtime bounds of the guards ---------------------------------------------
def test_description_temperature_ceiling_defaults_to_473_k_and_sets_the_default(goergen):
    assert goergen.max_wire_temperature_ceiling == 473.15
    assert driver_defaults(goergen)['max_wire_temperature'] == 473.15
    cooler = with_driver_block(goergen, {'max_wire_temperature_ceiling': 423.15})
    assert cooler.max_wire_temperature_ceiling == 423.15
    # the default follows a lower ceiling, so the robot starts without a parameter
    assert driver_defaults(cooler)['max_wire_temperature'] == 423.15
    assert validate_config(DriverConfig(max_wire_temperature=423.15), cooler)
    with pytest.raises(DriverConfigError,
                       match=r"max_wire_temperature 423.2 K is above the ceiling of robot "
                             r"'goergen_3wire' \(driver.max_wire_temperature_ceiling\) 423.15 K"):
        validate_config(DriverConfig(max_wire_temperature=423.2), cooler)


@pytest.mark.parametrize('block, match', [
    (5, 'driver: must be a mapping, got 5'),
    ({'max_wire_temperature_ceiling': 'hot'},
     "driver.max_wire_temperature_ceiling: must be a number, got 'hot'"),
    ({'max_wire_temperature_ceiling': math.inf},
     'driver.max_wire_temperature_ceiling: must be finite, got inf'),
    ({'max_wire_temperature_ceiling': 200.0}, r'driver.max_wire_temperature_ceiling: must be a '
     r'temperature in K above 273.15 \(0 degC\), got 200.0'),
], ids=['not_mapping', 'text', 'inf', 'celsius'])
def test_description_rejects_a_bad_temperature_ceiling(goergen, block, match):
    with pytest.raises(RobotDescriptionError, match=match):
        with_driver_block(goergen, block)


def test_config_bounds_command_timeout_and_temperature_at_start(goergen):
    assert COMMAND_TIMEOUT_CEILING == 2.0
    validate_config(DriverConfig(command_timeout=2.0), goergen)
    with pytest.raises(DriverConfigError,
                       match=r'command_timeout 2.01 s is above the hard ceiling 2.0 s: .* '
                             r'weaken the command watchdog'):
        validate_config(DriverConfig(command_timeout=2.01), goergen)
    with pytest.raises(DriverConfigError, match=r'max_wire_temperature 473.2 K is above the '
                       r'ceiling of robot .* 473.15 K: a higher limit would weaken'):
        validate_config(DriverConfig(max_wire_temperature=473.2), goergen)
    with pytest.raises(DriverConfigError, match='driver.command_timeout'):
        driver_defaults(with_driver_block(goergen, {'command_timeout': -1.0}))


GOERGEN_START = DriverConfig(command_timeout=0.5, max_wire_temperature=450.0,
                             max_on_time=0.0, sensing_current=0.02)
TENDRIL_START = DriverConfig(robot='atbr_tendril', max_on_time=15.0, sensing_current=0.0)


@pytest.mark.parametrize('start, name, value, match', [
    # weakening: refused, the message names the parameter, the bound and why
    (GOERGEN_START, 'command_timeout', 0.51, r'command_timeout 0.51 s is above its start '
     r'value 0.5 s: a longer timeout would weaken the command watchdog'),
    (GOERGEN_START, 'command_timeout', 1e9, 'above its start value 0.5 s'),
    (GOERGEN_START, 'command_timeout', math.inf, 'command_timeout must be finite'),
    (GOERGEN_START, 'command_timeout', 0.0, r'command_timeout must be finite and > 0'),
    (GOERGEN_START, 'max_wire_temperature', 450.01, r'max_wire_temperature 450.01 K is above '
     r'its start value 450.0 K: a higher limit would weaken the overheat guard'),
    (GOERGEN_START, 'max_wire_temperature', math.nan, 'max_wire_temperature must be finite'),
    (GOERGEN_START, 'max_wire_temperature', 293.15, 'must be above ambient_temperature'),
    (GOERGEN_START, 'max_on_time', -1.0, r'max_on_time must be finite and >= 0'),
    (TENDRIL_START, 'max_on_time', 0.0, r"max_on_time 0 would turn the on-time rule off; "
     r"robot 'atbr_tendril' started with max_on_time 15.0 s"),
    (TENDRIL_START, 'max_on_time', 15.5, r'max_on_time 15.5 s is above its start value 15.0 s'),
    (TENDRIL_START, 'max_on_time', math.inf, 'max_on_time must be finite'),
    (GOERGEN_START, 'sensing_current', 0.03, r'sensing_current 0.03 A is above its start '
     r'value 0.02 A: it flows even after the command watchdog'),
    (TENDRIL_START, 'sensing_current', 0.001, 'above its start value 0.0 A'),
    # tightening, or restoring the start value: accepted
    (GOERGEN_START, 'command_timeout', 0.5, None),
    (GOERGEN_START, 'command_timeout', 0.05, None),
    (GOERGEN_START, 'max_wire_temperature', 330.0, None),
    (GOERGEN_START, 'max_wire_temperature', 450.0, None),
    (GOERGEN_START, 'max_on_time', 3.0, None),       # 0 at start = no limit: any is tighter
    (GOERGEN_START, 'max_on_time', 0.0, None),
    (TENDRIL_START, 'max_on_time', 15.0, None),
    (TENDRIL_START, 'max_on_time', 0.5, None),
    (GOERGEN_START, 'sensing_current', 0.0, None),
    (GOERGEN_START, 'publish_rate', 199.0, r'publish_rate 199.0 Hz is below its start value '
     r'200.0 Hz: the watchdog and the thermal guard run once per tick'),
    (GOERGEN_START, 'publish_rate', math.nan, 'publish_rate must be finite'),
    (GOERGEN_START, 'publish_rate', 200.0, None),
    (GOERGEN_START, 'publish_rate', 1e9, None),      # its upper bound is the node's descriptor
    (GOERGEN_START, 'reconnect_delay', 1.0, None),
    (GOERGEN_START, 'reconnect_delay', 1e308, r'reconnect_delay must be in \[0.01, 60\] s'),
    (GOERGEN_START, 'reconnect_max_delay', 5e-324, r'reconnect_max_delay must be in \[0.01, 600'),
    (GOERGEN_START, 'reconnect_max_delay', math.nan, 'reconnect_max_delay must be in'),
    (TENDRIL_START, 'on_time_recovery', 10.0, r'on_time_recovery 10.0 s is below its start'),
    (TENDRIL_START, 'on_time_recovery', 60.0, None),
])
def test_runtime_guard_change_may_tighten_never_weaken(goergen, tendril, start, name, value,
                                                       match):
    description = tendril if start is TENDRIL_START else goergen
    if match is None:
        check_runtime_guard(name, value, start, description)
    else:
        with pytest.raises(DriverConfigError, match=match):
            check_runtime_guard(name, value, start, description)


def test_core_modules_do_not_import_rclpy():
    code = ('import sys, sma_driver.safety, sma_driver.config, sma_hardware_interface; '
            'sys.exit(1 if "rclpy" in sys.modules else 0)')
    assert subprocess.run([sys.executable, '-c', code]).returncode == 0
