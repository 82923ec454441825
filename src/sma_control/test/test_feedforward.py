"""Tests of the tendril feed-forward: ATBR eq. 4, Table I presets, forward/inverse consistency."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sma_control.errors import ScheduleError
from sma_control.feedforward import (TABLE_I_TRIALS, FeedForwardConfig, TendrilModel,
                                     currents_at, preset_times, schedule_activations)
from sma_description import load_robot


@pytest.fixture(scope='module')
def model() -> TendrilModel:
    return TendrilModel(load_robot('atbr_tendril'))


def test_eq4_numbers_for_one_zone():
    model = TendrilModel(load_robot('atbr_tendril'), FeedForwardConfig())   # eq. 4 alone
    j = model.wire_ids.index('s2_z3')               # C1 = 2.008, C3 = -16.1
    t = np.zeros(15)
    t[j] = 5.0
    dp = model.pitch_change(t)
    assert dp[j] == pytest.approx(-0.3573e-3 * 2.008 * (5.0 - 17.1 + 16.1), rel=1e-12)
    assert np.count_nonzero(dp) == 1
    t[j] = 0.9                                       # inside the thermal lag (1.0 s)
    assert model.pitch_change(t)[j] == 0.0


@pytest.mark.parametrize('after_run', [0.0, 6.0], ids=['eq4', 'after-run'])
def test_heating_time_inverts_the_pitch_model(after_run):
    unlimited = TendrilModel(load_robot('atbr_tendril'), FeedForwardConfig(
        after_run_time=after_run))
    t = np.linspace(3.5, 20.0, 15)
    np.testing.assert_allclose(unlimited.heating_time(unlimited.pitch_change(t)), t,
                               rtol=1e-9)


def test_after_run_extends_contraction_by_the_time_above_activation():
    model = TendrilModel(load_robot('atbr_tendril'), FeedForwardConfig(after_run_time=6.0))
    j = model.wire_ids.index('s1_z1')               # lag 17.1 - 15.1 = 2 s
    t = np.zeros(15)
    t[j] = 5.0
    # zone rise 1 - exp(-t/tau) of its final value; activation reached at 2 s: the zone stays
    # above activation 6 ln((1 - e^-5/6)/(1 - e^-2/6)) = 4.14 s after switch-off
    extra = 6.0 * math.log((1 - math.exp(-5 / 6)) / (1 - math.exp(-2 / 6)))
    assert model.effective_time(t)[j] == pytest.approx(3.0 + extra, rel=1e-12)
    assert extra == pytest.approx(4.14, abs=0.01)


def test_pitch_change_saturates_when_the_turns_touch(model):
    # 141.5 mm / 6.741 mm = 21 turns, 80 mm fully collapsed: 3.81 mm/turn; a zone's line
    # (a third of a turn) shortens by at most 2.93 mm, i.e. |dp| <= 3 x 2.93 mm
    assert model.config.max_pitch_change == pytest.approx(3 * (6.741e-3 - 80e-3 / 21),
                                                          rel=1e-3)
    dp = model.pitch_change(np.full(15, 60.0))
    np.testing.assert_allclose(dp, -model.config.max_pitch_change)
    with pytest.raises(ScheduleError, match='max_pitch_change'):
        model.heating_time(np.full(15, -9.0e-3))
    with pytest.raises(ScheduleError, match='one-way'):
        model.heating_time(np.full(15, 1e-4))


def test_table_i_presets_match_the_paper():
    assert sorted(TABLE_I_TRIALS) == list('abcdef')
    assert preset_times('c') == {'s1_z1': 25.0, 's2_z1': 10.0, 's3_z1': 5.0, 's4_z1': 10.0}
    assert sum(len(v) for v in TABLE_I_TRIALS.values()) == 4 + 3 + 4 + 4 + 4 + 6
    with pytest.raises(ScheduleError, match="'g'"):
        preset_times('g')


def test_heated_zone_bends_its_section_away_from_it(model):
    arcs = model.shape_from_times({'s1_z1': 8.0})    # zone at psi = 0
    assert arcs[0].kappa > 0.0
    assert math.cos(arcs[0].phi - math.pi) == pytest.approx(1.0, abs=1e-9)
    assert all(a.kappa == pytest.approx(0.0, abs=1e-9) for a in arcs[1:])


@pytest.mark.parametrize('trial', sorted(TABLE_I_TRIALS))
def test_inverse_of_forward_reproduces_the_shape(model, trial):
    arcs = model.shape_from_times(preset_times(trial))
    times = model.times_for_shape([(a.kappa, a.phi) for a in arcs])
    again = model.shape_from_times(times)
    for a, b in zip(arcs, again):
        assert b.kappa == pytest.approx(a.kappa, rel=1e-6, abs=1e-6)
        if a.kappa > 1e-6:
            assert math.cos(b.phi - a.phi) == pytest.approx(1.0, abs=1e-9)


def test_schedule_is_one_zone_at_a_time_with_gaps(model):
    sched = schedule_activations(model, preset_times('f'), start=2.0)
    assert [a.wire for a in sched] == ['s1_z1', 's2_z1', 's3_z2', 's3_z3', 's4_z3', 's5_z2']
    for a, b in zip(sched, sched[1:]):
        assert b.start == pytest.approx(a.start + a.duration + model.config.gap)
    for t in np.arange(0.0, 80.0, 0.05):
        assert np.count_nonzero(currents_at(model, sched, t)) <= 1
    assert currents_at(model, sched, 2.0)[model.wire_ids.index('s1_z1')] == 1.0


def test_unknown_zone_and_bad_times_are_rejected(model):
    with pytest.raises(ScheduleError, match='s9_z1'):
        model.shape_from_times({'s9_z1': 3.0})
    with pytest.raises(ScheduleError, match='-1.0'):
        model.shape_from_times({'s1_z1': -1.0})
