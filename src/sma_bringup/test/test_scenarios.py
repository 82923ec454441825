"""Scenarios against the papers' equations, with independently written expressions."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sma_bringup.scenarios import (SCENARIOS, TENDRIL_OBSERVE_TIME, ScenarioError,
                                   beta_to_kappa, default_scenario, kappa_to_beta,
                                   make_scenario, sample, scenario_names)
from sma_control.feedforward import TendrilModel, preset_times
from sma_description import load_robot
from sma_kinematics.transforms import tip_transform
from sma_kinematics.arc import Arc

GOERGEN = load_robot('goergen_3wire')
FISH = load_robot('fish_3segment')
ATBR = load_robot('atbr_tendril')


def test_defaults_per_robot():
    assert default_scenario(GOERGEN) == 'circle'
    assert default_scenario(FISH) == 'steady_swimming'
    assert default_scenario(ATBR) == 'trial_a'
    assert set(scenario_names(ATBR)) == {f'trial_{c}' for c in 'abcdef'}
    assert set(scenario_names(FISH)) == {'steady_swimming', 'turning', 'c_start', 'calibration'}
    assert set(scenario_names(GOERGEN)) == {'circle', 'point_to_point', 'calibration'}


def test_unknown_scenario_and_wrong_robot_raise_with_the_value():
    with pytest.raises(ScenarioError, match="'spiral'"):
        make_scenario(GOERGEN, 'spiral')
    with pytest.raises(ScenarioError, match='spatial'):
        SCENARIOS['spatial']['circle'](FISH)
    with pytest.raises(ScenarioError, match='frequency'):
        make_scenario(GOERGEN, 'circle', frequency=-1.0)
    with pytest.raises(ScenarioError, match='bad options'):
        make_scenario(GOERGEN, 'circle', colour='red')
    with pytest.raises(ScenarioError, match='finite'):
        make_scenario(GOERGEN).at(math.nan)


def test_goergen_circle_holds_15_degrees_and_turns_at_0_05_hz():
    sc = make_scenario(GOERGEN, 'circle')
    assert sc.duration == pytest.approx(2.0 + 20.0)       # ramp + one 20 s circle
    length = GOERGEN.sections[0].length
    for t in (2.0, 7.0, 12.0, 17.0, 21.9):
        kappa, phi = sc.at(t)['s1']
        assert kappa * length == pytest.approx(math.radians(15.0), rel=1e-12)
        expected = 2 * math.pi * 0.05 * (t - 2.0)
        assert math.cos(phi) == pytest.approx(math.cos(expected), abs=1e-12)
        assert math.sin(phi) == pytest.approx(math.sin(expected), abs=1e-12)
    assert sc.at(1.0)['s1'] == pytest.approx((0.5 * math.radians(15.0) / length, 0.0))
    # the tip draws a circle: constant height and radius about the z axis
    tips = np.array([tip_transform(GOERGEN, [Arc(*sc.at(t)['s1'], length)])[:3, 3]
                     for t in np.linspace(2.0, 22.0, 41)])
    radius = np.hypot(tips[:, 0], tips[:, 1])
    alpha = math.radians(15.0)
    np.testing.assert_allclose(radius, length * (1 - math.cos(alpha)) / alpha, rtol=1e-9)
    np.testing.assert_allclose(tips[:, 2], length * math.sin(alpha) / alpha, rtol=1e-9)


def test_goergen_circle_can_be_shortened_for_tests():
    sc = make_scenario(GOERGEN, 'circle', frequency=0.5, ramp=0.5, turns=2)
    assert sc.duration == pytest.approx(4.5)
    assert sc.rate == 50.0


def test_point_to_point_steps_and_holds():
    sc = make_scenario(GOERGEN, 'point_to_point', targets=[(10, 0), (15, 90)], dwell=2.0)
    length = GOERGEN.sections[0].length
    assert sc.at(0.5)['s1'] == pytest.approx((math.radians(10) / length, 0.0))
    assert sc.at(3.0)['s1'] == pytest.approx((math.radians(15) / length, math.pi / 2))
    assert sc.at(99.0) == sc.at(sc.duration)


def test_beta_is_half_the_central_angle():
    length = FISH.sections[0].length
    kappa = beta_to_kappa(math.radians(28.0), length)
    assert kappa * length == pytest.approx(math.radians(56.0))   # Fig. 5: θ ≈ 56°, β ≈ 28°
    assert kappa_to_beta(kappa, length) == pytest.approx(math.radians(28.0))


def test_fish_steady_swimming_is_eq_6_on_body_and_tail():
    sc = make_scenario(FISH, 'steady_swimming')
    assert sc.duration == pytest.approx(4.0)                   # two beats at 0.5 Hz
    length = FISH.sections[0].length
    t = np.linspace(0.0, 4.0, 81)
    arr = sample(sc, t)                                        # (81, 3, 2)
    beta = arr[:, :, 0] * length / 2.0
    np.testing.assert_allclose(beta[:, 0], 0.0, atol=1e-15)    # head straight
    np.testing.assert_allclose(beta[:, 2], 0.49 * np.sin(np.pi * t - np.pi / 4), atol=1e-12)
    np.testing.assert_allclose(beta[:, 1], 0.245 * np.sin(np.pi * t), atol=1e-12)
    np.testing.assert_allclose(arr[:, :, 1], 0.0)              # planar: phi = 0
    assert math.degrees(0.49) == pytest.approx(28.07, abs=0.01)   # the nominal 28° of §2.2


def test_fish_turning_bias_is_eq_9():
    for radius, b in ((4.0, 0.0375), (2.0, 0.075), (1.0, 0.15), (0.5, 0.3)):  # Fig. 16
        sc = make_scenario(FISH, 'turning', radius=radius)
        assert sc.info['bias'] == pytest.approx(b)
        length = FISH.sections[0].length
        t = np.linspace(0.0, sc.duration, 401)
        beta = sample(sc, t)[:, :, 0] * length / 2.0
        assert beta[:, 2].mean() == pytest.approx(b, abs=0.02 * b + 1e-3)   # mean = the bias
        assert np.abs(beta).max() <= 0.49 + 1e-12                            # stays reachable
    right = make_scenario(FISH, 'turning', radius=1.0, direction=-1)
    assert right.info['bias'] == pytest.approx(-0.15)
    with pytest.raises(ScenarioError, match='minimum radius'):
        make_scenario(FISH, 'turning', radius=0.2)


def test_fish_c_start_bends_all_three_in_phase_then_swims():
    sc = make_scenario(FISH, 'c_start')
    length = FISH.sections[0].length
    peak = sc.at(1.0)
    for sid in ('s1', 's2', 's3'):
        assert peak[sid][0] * length / 2.0 == pytest.approx(math.radians(28.0), rel=1e-12)
    half = [v[0] * length / 2.0 for v in sc.at(1.25).values()]    # halfway through release
    np.testing.assert_allclose(half, math.radians(14.0), rtol=1e-12)
    later = sc.at(1.5 + 1.0)                                   # steady swimming, t' = 1 s
    assert later['s1'][0] == 0.0
    assert later['s3'][0] * length / 2 == pytest.approx(0.49 * math.sin(math.pi * 0.75))
    assert sc.duration == pytest.approx(1.5 + 4.0)


@pytest.mark.parametrize('trial', list('abcdef'), ids=[f'trial_{c}' for c in 'abcdef'])
def test_tendril_trial_inverts_to_table_I_times(trial):
    sc = make_scenario(ATBR, f'trial_{trial}')
    assert sc.rate == 0.0                                      # sent once: feed-forward
    model = TendrilModel(ATBR)
    target = sc.at(0.0)
    times = model.times_for_shape([target[s] for s in ATBR.section_ids])
    table = preset_times(trial)
    onset = dict(zip(ATBR.wire_ids, model.onset()))
    cap = model.config.max_pitch_change
    for zone, t_table in table.items():
        dp_table = model.pitch_change(model.times_array({zone: t_table}))[
            ATBR.wire_ids.index(zone)]
        if -dp_table < cap * (1 - 1e-9):
            assert times[zone] == pytest.approx(t_table, rel=1e-6), zone
        else:                       # collapsed zone: the shortest time that collapses it
            assert onset[zone] < times[zone] <= t_table + 1e-9, zone
    for zone, t in times.items():   # anything else only reaches the onset (no contraction)
        if zone not in table:
            assert t == pytest.approx(onset[zone], abs=1e-6), zone
    untouched = {w.section for w in ATBR.wires} - {z.split('_')[0] for z in table}
    for sid in untouched:
        assert target[sid] == (0.0, 0.0)
    end = sc.info['schedule_end']
    assert end == pytest.approx(sum(table.values()) + 0.5 * (len(table) - 1))
    # the ATBR pitch holds when the relay opens (after_run_time 0): only the observation time
    assert model.config.after_run_time == 0.0
    assert sc.info['settle'] == pytest.approx(TENDRIL_OBSERVE_TIME)
    assert sc.duration == pytest.approx(end + TENDRIL_OBSERVE_TIME)


def test_tendril_trial_waits_for_a_thermal_after_run(tmp_path):
    """With an after-run τ the trial lasts until the last zone cools below activation.

    Independent derivation: a zone heated from ambient follows θ(t) = θ∞(1 − e^(−t/τ)) and
    activates at θ(L), L = t0 + C3; after h seconds of heating it cools as θ(h)·e^(−s/τ) and
    stays active for s = τ·ln[(1 − e^(−h/τ)) / (1 − e^(−L/τ))].
    """
    tau = 6.0
    text = Path(ATBR.source).read_text()
    assert 'after_run_time: 0.0' in text
    path = tmp_path / 'atbr_after_run.yaml'
    path.write_text(text.replace('after_run_time: 0.0', f'after_run_time: {tau}'))
    robot = load_robot(str(path))
    sc = make_scenario(robot, 'trial_a')
    zones = {w.id: w for w in robot.wires}
    lag = robot.block('tendril')['thermal_lag']
    final, start = 0.0, 0.0
    for zone, h in preset_times('a').items():          # base to tip, one at a time
        onset = lag + zones[zone].extra['c3']
        active = tau * math.log(-math.expm1(-h / tau) / -math.expm1(-onset / tau))
        final = max(final, start + h + active)
        start += h + 0.5
    end = sc.info['schedule_end']
    assert end == pytest.approx(start - 0.5)
    assert final - end == pytest.approx(6.0 * math.log(-math.expm1(-5 / 6) / -math.expm1(-0.5)))
    assert sc.duration == pytest.approx(final + TENDRIL_OBSERVE_TIME, rel=1e-12)
    assert make_scenario(robot, 'trial_a', settle=1.0).duration == pytest.approx(end + 1.0)
    with pytest.raises(ScenarioError, match='settle'):
        make_scenario(robot, 'trial_a', settle=-1.0)


def test_sample_shape_and_clipping():
    sc = make_scenario(FISH, 'steady_swimming', beats=1)
    arr = sample(sc, [-1.0, 0.0, 10.0])
    assert arr.shape == (3, 3, 2)
    np.testing.assert_array_equal(arr[0], arr[1])
    np.testing.assert_array_equal(arr[2], sample(sc, [sc.duration])[0])


def test_calibration_scenario_is_the_calibration_sequence_as_currents():
    from sma_bringup.scenarios import make_scenario
    from sma_control.calibration import calibration_currents, preheat_floor
    for robot in ('goergen_3wire', 'fish_3segment'):
        d = load_robot(robot)
        sc = make_scenario(d, 'calibration', duration=20.0, seed=3)
        top = sc.info['max_level']
        assert 0.3 < top < min(w.max_current for w in d.wires)     # below the guard's trip
        profile = calibration_currents(d, 20.0, 0.02, 3, preheat_floor(d), max_level=top)
        assert sc.currents is not None and sc.rate == 50.0 and sc.at(1.0) == {}
        for k in (0, 10, 333, profile.shape[0] - 1):
            np.testing.assert_array_equal(sc.currents(0.02 * k + 1e-6), profile[k])
        np.testing.assert_array_equal(sc.currents(1e3), profile[-1])
    with pytest.raises(ScenarioError, match='calibration'):
        make_scenario(load_robot('atbr_tendril'), 'calibration')
    with pytest.raises(ScenarioError, match='duration >= 10 s'):
        make_scenario(load_robot('goergen_3wire'), 'calibration', duration=5.0)
