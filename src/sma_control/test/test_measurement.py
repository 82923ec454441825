"""Tests of the measurement plausibility check (:mod:`sma_control.measurement`), of what
:class:`sma_control.loop.ControlLoop` does with an implausible sample, and of the physical
bounds of an autotune fit (:func:`sma_control.identification.check_fopdt`).

Property tests (hypothesis, derandomized): on a recorded closed-loop run of the simulator,
(1) implausible samples inserted anywhere leave no trace -- the currents and strains at every
valid sample are bit for bit those of the run without them -- and (2) any sequence of samples,
arbitrary floats included, gives finite currents within [0, the wire's limit].
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from sma_control.errors import IdentificationError
from sma_control.identification import StepData, check_fopdt, fit_fopdt
from sma_control.loop import ControlLoop
from sma_control.measurement import (ABSOLUTE_RESISTANCE, MeasurementLimits, SampleFault,
                                     check_sample, describe_faults, nominal_resistance)
from sma_control.types import FopdtModel
from sma_description import load_robot
from sma_sim_hw.robot_sim import RobotSim

PROPERTY = settings(max_examples=25, deadline=None, derandomize=True, database=None,
                    phases=[Phase.explicit, Phase.generate, Phase.shrink],
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)
DT = 0.005          # s, 200 Hz


# -- the bands -------------------------------------------------------------------------------
def test_nominal_resistance_from_the_description():
    # ρ_M L strands / (π d²/4): 1.1864e-6 Ω m, 150 µm; Goergen 100 mm, fish 2 x 87 mm legs
    area = math.pi * 150e-6 ** 2 / 4.0
    np.testing.assert_allclose(nominal_resistance(load_robot('goergen_3wire')),
                               1.1864e-6 * 0.100 / area, rtol=1e-12)
    np.testing.assert_allclose(nominal_resistance(load_robot('fish_3segment')),
                               1.1864e-6 * 0.174 / area, rtol=1e-12)
    assert nominal_resistance(load_robot('goergen_3wire'))[0] == pytest.approx(6.714, abs=1e-3)
    # the tendril's zones have no wire geometry
    assert np.all(np.isnan(nominal_resistance(load_robot('atbr_tendril'))))


def test_limits_goergen_and_tendril():
    lim = MeasurementLimits.from_description(load_robot('goergen_3wire'))
    np.testing.assert_allclose(lim.resistance_min, 0.5 * 6.7141, rtol=1e-4)
    np.testing.assert_allclose(lim.resistance_max, 2.0 * 6.7141, rtol=1e-4)
    np.testing.assert_allclose(lim.current_min, -0.01)
    np.testing.assert_allclose(lim.current_max, 0.6 * 1.2 + 0.01)      # 0.73 A
    ten = MeasurementLimits.from_description(load_robot('atbr_tendril'))
    np.testing.assert_allclose(ten.resistance_min, ABSOLUTE_RESISTANCE[0])
    np.testing.assert_allclose(ten.resistance_max, ABSOLUTE_RESISTANCE[1])
    np.testing.assert_allclose(ten.current_max, 1.0 * 1.2 + 0.01)


GOOD = [6.7, 6.8, 6.9]
GOOD_I = [0.3, 0.15, 0.15]


@pytest.mark.parametrize('r1, i1', [
    (6.7, 0.3),                    # a driven wire
    (math.nan, 0.0),               # no current: resistance not measurable (topic contract)
    (math.nan, 0.003),             # below the driver's sensing threshold
    (math.nan, math.nan),          # channel not measured at all (isolated I2C monitor)
    (3.36, -0.009),                # band edges: 0.5 x R_nominal, ADC noise below zero
    (13.42, 0.729),                # 2 x R_nominal, max_current + 20 % + 10 mA
], ids=['driven', 'no-current', 'below-threshold', 'unmeasured', 'low-edges', 'high-edges'])
def test_plausible_values_pass(r1, i1):
    lim = MeasurementLimits.from_description(load_robot('goergen_3wire'))
    assert check_sample([r1] + GOOD[1:], [i1] + GOOD_I[1:], lim) == ()


@pytest.mark.parametrize('r1, i1, quantity, text', [
    (1e308, 0.3, 'resistance', 'w1 resistance 1e+308 Ohm outside [3.357, 13.43] Ohm'),
    (math.inf, 0.3, 'resistance', 'w1 resistance inf Ohm'),
    (-math.inf, 0.3, 'resistance', 'w1 resistance -inf Ohm'),
    (0.0, 0.3, 'resistance', 'w1 resistance 0 Ohm'),            # a short
    (-6.7, 0.3, 'resistance', 'w1 resistance -6.7 Ohm'),
    (3.3, 0.3, 'resistance', 'w1 resistance 3.3 Ohm'),
    (13.5, 0.3, 'resistance', 'w1 resistance 13.5 Ohm'),
    (6700.0, 0.3, 'resistance', 'w1 resistance 6700 Ohm'),       # mOhm read as Ohm
    (6.7, 1e308, 'current', 'w1 current 1e+308 A outside [-0.01, 0.73] A'),
    (6.7, -math.inf, 'current', 'w1 current -inf A'),
    (6.7, -0.02, 'current', 'w1 current -0.02 A'),
    (6.7, 0.75, 'current', 'w1 current 0.75 A'),
    (6.7, math.nan, 'current', 'w1 current nan with a finite resistance'),
], ids=['1e308', 'inf', '-inf', 'zero', 'negative', 'low', 'high', 'milliohm', 'i-1e308',
        'i-inf', 'i-negative', 'i-above', 'i-nan-r-finite'])
def test_impossible_values_are_faults_naming_wire_and_value(r1, i1, quantity, text):
    lim = MeasurementLimits.from_description(load_robot('goergen_3wire'))
    faults = check_sample([r1] + GOOD[1:], [i1] + GOOD_I[1:], lim)
    assert [(f.wire, f.quantity) for f in faults] == [('w1', quantity)]
    assert str(faults[0]).startswith(text), str(faults[0])


def test_every_fault_of_a_sample_is_listed_and_described_briefly():
    lim = MeasurementLimits.from_description(load_robot('goergen_3wire'))
    faults = check_sample([1e308, 1e308, math.nan], [1e308, -math.inf, 0.0], lim)
    assert [(f.wire, f.quantity) for f in faults] == [
        ('w1', 'resistance'), ('w1', 'current'), ('w2', 'resistance'), ('w2', 'current')]
    assert all(isinstance(f, SampleFault) for f in faults)
    text = describe_faults(faults)
    assert text.startswith('w1 resistance 1e+308 Ohm') and text.endswith('(+2 more)'), text
    assert len(text) < 160
    with pytest.raises(ValueError, match=r'one resistance and one current per wire \(3\)'):
        check_sample([6.7, 6.7], [0.1, 0.1, 0.1], lim)


@pytest.mark.parametrize('robot', ['goergen_3wire', 'fish_3segment', 'atbr_tendril'])
def test_no_reading_of_the_simulated_robots_is_a_fault(robot):
    """20 s of random currents up to each wire's limit (one zone at a time on the tendril):
    every simulated reading, cold, hot, slack or stretched, passes."""
    d = load_robot(robot)
    lim = MeasurementLimits.from_description(d)
    sim = RobotSim(d, seed=4)
    rng = np.random.default_rng(4)
    n = len(d.wire_ids)
    top = np.array([w.max_current for w in d.wires])
    cur = np.zeros(n)
    faults = []
    for k in range(int(20.0 / DT)):
        if k % 200 == 0:
            cur = np.where(rng.random(n) < 0.5, rng.uniform(0.0, 1.0, n) * top, 0.0)
            if d.mode == 'feed_forward':
                cur = np.where(np.arange(n) == rng.integers(n), top, 0.0)
        m = sim.measure()
        faults += check_sample(m.resistance, m.current, lim)
        sim.step(cur, DT)
    assert faults == []


# -- ControlLoop: implausible samples leave no trace ---------------------------------------
def _recorded_run(robot: str, setpoint: dict, seconds: float = 3.0) -> list:
    """(resistance, current) of every sample of a closed-loop run on the simulator."""
    d = load_robot(robot)
    loop = ControlLoop(d)
    loop.set_section_setpoints(setpoint)
    sim = RobotSim(d, seed=11)
    rows = []
    for k in range(int(seconds / DT)):
        m = sim.measure()
        rows.append((np.array(m.resistance, dtype=float), np.array(m.current, dtype=float)))
        sim.step(loop.update(m.resistance, m.current, DT, (k + 1) * DT).currents, DT)
    return rows


SETPOINTS = {'goergen_3wire': {'s1': (3.0, 0.0)}, 'fish_3segment': {'s2': (4.0, 0.0)}}


@pytest.fixture(scope='module')
def recordings():
    return {robot: _recorded_run(robot, sp) for robot, sp in SETPOINTS.items()}


def _impossible(nominal: float, limit: float):
    """A strategy of resistance or current values no wire can read (with which quantity)."""
    r_bad = st.one_of(st.sampled_from([math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308]),
                      st.floats(2.01 * nominal, 1e308), st.floats(-1e308, 0.49 * nominal))
    i_bad = st.one_of(st.sampled_from([math.inf, -math.inf, math.nan, 1e308, -1e308]),
                      st.floats(1.2 * limit + 0.0101, 1e308), st.floats(-1e308, -0.0101))
    return st.one_of(st.tuples(st.just('r'), r_bad), st.tuples(st.just('i'), i_bad))


def _bad_samples(n: int, nominal: float, limit: float):
    return st.lists(st.tuples(st.integers(0, 59),                 # inserted before sample k
                              st.lists(st.tuples(st.integers(0, n - 1),
                                                 _impossible(nominal, limit)),
                                       min_size=1, max_size=3),
                              ANY_FLOAT, ANY_FLOAT),              # its dt and now
                    min_size=1, max_size=8)


@pytest.mark.timeout(300)
@pytest.mark.parametrize('robot', ['goergen_3wire', 'fish_3segment'])
def test_property_implausible_samples_leave_no_trace(recordings, robot):
    d = load_robot(robot)
    n = len(d.wire_ids)
    nominal = float(nominal_resistance(d)[0])
    rows = recordings[robot]

    @PROPERTY
    @given(start=st.integers(0, len(rows) - 60), bad=_bad_samples(n, nominal, 0.6))
    def check(start, bad):
        clean, spoofed = ControlLoop(d), ControlLoop(d)
        for loop in (clean, spoofed):
            loop.set_section_setpoints(SETPOINTS[robot])
        by_position: dict[int, list] = {}
        for k, values, dt, now in bad:
            by_position.setdefault(k, []).append((values, dt, now))
        last = np.zeros(n)                  # the currents of the last valid sample [A]
        for k in range(60):
            r, i = rows[start + k]
            for values, dt, now in by_position.get(k, []):
                rb, ib = r.copy(), i.copy()
                for j, (quantity, value) in values:
                    (rb if quantity == 'r' else ib)[j] = value
                    if quantity == 'i' and math.isnan(value) and math.isnan(rb[j]):
                        rb[j] = nominal     # a NaN current is impossible with a finite R only
                out = spoofed.update(rb, ib, dt, now)
                assert out.state.stale and out.state.extra['dropped'], (rb, ib)
                np.testing.assert_array_equal(out.currents, last)
            t = (k + 1) * DT
            a, b = clean.update(r, i, DT, t), spoofed.update(r, i, DT, t)
            last = b.currents
            np.testing.assert_array_equal(b.currents, a.currents)
            np.testing.assert_array_equal(b.strains, a.strains)
            assert b.state.modes == a.state.modes
    check()


@pytest.mark.timeout(300)
@pytest.mark.parametrize('robot', ['goergen_3wire', 'fish_3segment'])
def test_property_any_sample_sequence_gives_finite_currents_within_limits(recordings, robot):
    d = load_robot(robot)
    n = len(d.wire_ids)
    limits = np.array([w.max_current for w in d.wires])
    rows = recordings[robot]
    arbitrary = st.tuples(st.lists(ANY_FLOAT, min_size=n, max_size=n),
                          st.lists(ANY_FLOAT, min_size=n, max_size=n), ANY_FLOAT, ANY_FLOAT)

    @PROPERTY
    @given(start=st.integers(0, len(rows) - 40),
           inserted=st.lists(st.tuples(st.integers(0, 39), arbitrary), max_size=12))
    def check(start, inserted):
        loop = ControlLoop(d)
        loop.set_section_setpoints(SETPOINTS[robot])
        extra: dict[int, list] = {}
        for k, sample in inserted:
            extra.setdefault(k, []).append(sample)
        for k in range(40):
            calls = [(list(r), list(i), dt, now) for r, i, dt, now in extra.get(k, [])]
            r, i = rows[start + k]
            calls.append((r, i, DT, (k + 1) * DT))
            for r_k, i_k, dt, now in calls:
                out = loop.update(np.array(r_k), np.array(i_k), dt, now)
                c = np.asarray(out.currents)
                assert c.shape == (n,) and np.all(np.isfinite(c)), c
                assert np.all(c >= 0.0) and np.all(c <= limits + 1e-9), c
    check()


# -- physical bounds of an autotune fit ------------------------------------------------------
def _record(model: FopdtModel, base: float = 0.15, step: float = 0.45, seconds: float = 5.0,
            r0: float = 6.71, noise: float = 2e-3) -> StepData:
    t = np.arange(0.0, seconds, DT)
    u = np.where(t >= 1.0, step, base)
    y = r0 + model.step_response(t, step - base, 1.0)
    return StepData(t, u, y + np.random.default_rng(1).normal(0.0, noise, t.size))


def test_physical_fit_passes():
    # the simulated Goergen wire, 0.15 -> 0.45 A: K = -0.70 Ohm/A, L = 0.84 s, T = 0.13 s
    step = _record(FopdtModel(-0.70, 0.84, 0.13))
    model = fit_fopdt(step)
    check_fopdt(model, step, nominal_output=6.714, sample_period=DT)


def test_fit_to_a_step_that_did_not_contract_the_wire_is_refused():
    """0.15 -> 0.30 A on the simulated Goergen wire (onset 0.36 A): R barely moves and the fit
    follows the noise -- the 'impossible fit' of issue 16 (L ~ 1e-11 s, T ~ 2e-4 s)."""
    d = load_robot('goergen_3wire')
    sim = RobotSim(d, seed=2)
    t, u, y = [], [], []
    for k in range(int(5.0 / DT)):
        cur = np.zeros(3)
        cur[0] = 0.15 if k * DT < 1.0 else 0.30
        m = sim.measure()
        t.append(k * DT)
        u.append(cur[0])
        y.append(m.resistance[0])
        sim.step(cur, DT)
    step = StepData(t, u, y)
    model = fit_fopdt(step)
    assert model.dead_time < 1e-3 and model.time_constant < 0.02, model
    with pytest.raises(IdentificationError) as err:
        check_fopdt(model, step, nominal_output=6.714, sample_period=DT)
    text = str(err.value)
    assert text.startswith('FOPDT fit outside physical bounds: dead time L = ')
    for part in ('outside [0.005, 5] s', 'time constant T = ', 'outside [0.02, 20] s',
                 '% of the nominal 6.714 Ohm, outside [0.5, 50] %'):
        assert part in text, text


@pytest.mark.parametrize('model, part', [
    (FopdtModel(0.70, 0.84, 0.13, 0.002), 'gain K = 0.7 Ohm/A is not negative'),
    (FopdtModel(-0.70, 6.0, 0.13, 0.002), 'dead time L = 6 s outside [0.005, 5] s'),
    (FopdtModel(-0.70, 0.003, 0.13, 0.002), 'dead time L = 0.003 s outside [0.005, 5] s'),
    (FopdtModel(-0.70, 0.84, 25.0, 0.002), 'time constant T = 25 s outside [0.02, 20] s'),
    (FopdtModel(-0.70, 0.84, 3.5, 0.002), 'L + T = 4.34 s exceeds the 4 s recorded'),
    (FopdtModel(-20.0, 0.84, 0.13, 0.002), 'is 89.4 % of the nominal 6.714 Ohm'),
    (FopdtModel(-0.70, 0.84, 0.13, 0.05), 'rms residual 0.05 Ohm exceeds 0.2 x the response'),
    (FopdtModel(math.nan, 0.84, 0.13), 'FOPDT fit is not finite'),
], ids=['positive-gain', 'long-dead-time', 'sub-sample-dead-time', 'slow', 'unsettled',
        'huge-change', 'noise', 'nan'])
def test_each_physical_bound_is_named_with_its_value(model, part):
    step = _record(FopdtModel(-0.70, 0.84, 0.13))
    with pytest.raises(IdentificationError, match='FOPDT fit') as err:
        check_fopdt(model, step, nominal_output=6.714, sample_period=DT)
    assert part in str(err.value), str(err.value)
