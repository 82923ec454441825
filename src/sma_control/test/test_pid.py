"""Tests of the discrete PID against the fish paper's eq. (3) and independent derivations."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.signal import lfilter

from sma_control.errors import ControlConfigError
from sma_control.pid import Pid, PidConfig, VelocityPid, abc_recursion
from sma_control.types import PidGains

PAPER = PidGains(97.22, 1.05, 0.2625)
T = 0.1


def test_paper_coefficients_follow_the_formulas_and_b_is_a_typo():
    coeff = PAPER.discrete(T)
    assert coeff.a == pytest.approx(97.22, rel=1e-12)
    assert coeff.c == pytest.approx(255.2025, rel=1e-12)       # paper prints 255.202
    assert coeff.b == pytest.approx(9.259048, rel=1e-6)        # paper prints 1.05 (= Ti)
    back = coeff.gains()
    np.testing.assert_allclose(tuple(back), tuple(PAPER), rtol=1e-12)


def test_abc_recursion_equals_the_transfer_function_filtered_by_scipy():
    coeff = PAPER.discrete(T)
    e = np.random.default_rng(1).normal(size=200)
    # U/E = [(a+b+c) - (a+2c) z^-1 + c z^-2] / (1 - z^-1)
    num = [coeff.a + coeff.b + coeff.c, -(coeff.a + 2 * coeff.c), coeff.c]
    np.testing.assert_allclose(abc_recursion(e, coeff), lfilter(num, [1.0, -1.0], e),
                               rtol=1e-12, atol=1e-9)


def test_velocity_form_equals_the_abc_recursion_for_fixed_period():
    coeff = PAPER.discrete(T)
    e = np.random.default_rng(2).normal(size=300)
    vel = VelocityPid(coeff)
    np.testing.assert_allclose([vel.update(x) for x in e], abc_recursion(e, coeff),
                               rtol=1e-12, atol=1e-9)


def test_positional_pid_equals_the_abc_recursion_without_filter_or_limits():
    coeff = PAPER.discrete(T)
    e = np.concatenate([[0.0], np.random.default_rng(3).normal(size=300)])
    pid = Pid(PidConfig(kp=PAPER.kp, ti=PAPER.ti, td=PAPER.td, derivative_filter=math.inf,
                        derivative_on_measurement=False, anti_windup='none'))
    out = [pid.update(x, 0.0, T).output for x in e]     # setpoint e, measurement 0
    np.testing.assert_allclose(out, abc_recursion(e, coeff), rtol=1e-10, atol=1e-8)


def test_pid_uses_the_real_dt():
    pid = Pid(PidConfig(kp=0.0, ti=1.0))
    pid.update(1.0, 0.0, 0.1)
    pid.update(1.0, 0.0, 0.3)
    # integral of error 1 with Kp=0 is zero; use Kp=2: I = Kp/Ti * sum(e dt)
    pid = Pid(PidConfig(kp=2.0, ti=1.0))
    pid.update(1.0, 0.0, 0.1)
    out = pid.update(1.0, 0.0, 0.3)
    assert out.i == pytest.approx(2.0 * (0.1 + 0.3), rel=1e-12)


BAD_SAMPLES = [(0.0, 1.0, 0.0, 0.0), (-0.1, 1.0, 0.0, 0.0), (math.nan, 1.0, 0.0, 0.0),
               (math.inf, 1.0, 0.0, 0.0), (-math.inf, 1.0, 0.0, 0.0),
               (0.1, math.nan, 0.0, 0.0), (0.1, math.inf, 0.0, 0.0), (0.1, 1.0, math.nan, 0.0),
               (0.1, 1.0, 0.0, math.nan), (0.1, 1.0, 0.0, math.inf), (0.1, 1.0, 0.0, -math.inf)]
BAD_IDS = ['zero-dt', 'negative-dt', 'nan-dt', 'inf-dt', 'minus-inf-dt', 'missing-sample',
           'inf-measurement', 'nan-setpoint', 'nan-feedforward', 'inf-feedforward',
           'minus-inf-feedforward']


@pytest.mark.parametrize('dt, meas, sp_offset, ff', BAD_SAMPLES, ids=BAD_IDS)
def test_pid_holds_on_bad_dt_or_missing_sample(dt, meas, sp_offset, ff):
    pid = Pid(PidConfig(kp=1.0, ti=0.5, td=0.2))
    first = pid.update(2.0, 0.0, 0.1)
    held = pid.update(2.0 + sp_offset, meas, dt, feedforward=ff)
    assert held.held and held.output == first.output and pid.integral == first.i


@pytest.mark.parametrize('anti_windup', ['back_calculation', 'conditional', 'none'])
@pytest.mark.parametrize('dt, meas, sp_offset, ff', BAD_SAMPLES, ids=BAD_IDS)
def test_bad_sample_never_enters_the_state(dt, meas, sp_offset, ff, anti_windup):
    # the PID that saw the bad sample continues exactly as one that never saw it, in and out
    # of saturation
    cfg = PidConfig(kp=1.0, ti=0.5, td=0.2, output_min=-1.0, output_max=1.5,
                    anti_windup=anti_windup)
    seen, clean = Pid(cfg), Pid(cfg)
    for pid in (seen, clean):
        pid.update(2.0, 0.0, 0.1)
        pid.update(2.0, 0.3, 0.1)
    assert seen.update(2.0 + sp_offset, meas, dt, feedforward=ff).held
    for k in range(40):
        sp = 2.0 if k < 20 else -2.0
        a, b = seen.update(sp, 0.1 * k, 0.1, 0.2), clean.update(sp, 0.1 * k, 0.1, 0.2)
        assert a == b and math.isfinite(a.output) and math.isfinite(a.i)


@pytest.mark.parametrize('ff', [math.nan, math.inf, -math.inf], ids=['nan', 'inf', 'minus-inf'])
def test_non_finite_feedforward_does_not_poison_the_back_calculated_integral(ff):
    pid = Pid(PidConfig(kp=1.0, ti=1.0, output_min=0.0, output_max=1.0))   # back-calculation
    for _ in range(5):
        pid.update(0.5, 0.0, 0.1)
    before = pid.integral
    assert pid.update(0.5, 0.0, 0.1, feedforward=ff).held
    assert pid.integral == before
    out = pid.update(0.5, 0.0, 0.1)
    assert out.output == pytest.approx(0.5 + before + 0.05, rel=1e-12)


def test_infinite_dt_holds_and_keeps_the_state_finite():
    pid = Pid(PidConfig(kp=2.0, ti=1.0, td=0.1, output_min=-5.0, output_max=5.0))
    first = pid.update(1.0, 0.0, 0.1)
    held = pid.update(1.0, 0.0, math.inf)
    assert held.held and held.output == first.output
    out = pid.update(1.0, 0.0, 0.1)
    assert not out.held and math.isfinite(out.output) and math.isfinite(out.i)
    assert out.i == pytest.approx(2.0 * 0.1 * 2, rel=1e-12)


def test_overflowing_update_holds():
    pid = Pid(PidConfig(kp=1e10, ti=1e-10, anti_windup='none'))
    first = pid.update(1.0, 0.0, 0.1)
    held = pid.update(1e300, 0.0, 1e300)         # finite inputs whose integral overflows
    assert held.held and held.output == first.output and pid.integral == first.i


def test_output_limits_and_back_calculation_limit_windup():
    cfg = dict(kp=1.0, ti=0.2, output_min=0.0, output_max=1.0)
    results = {}
    for aw in ('none', 'back_calculation', 'conditional'):
        pid = Pid(PidConfig(anti_windup=aw, **cfg))
        for _ in range(100):                 # 10 s saturated at a large error
            out = pid.update(5.0, 0.0, 0.1)
        assert out.output == 1.0 and out.saturated
        # error reverses: count steps until the output leaves the upper limit
        steps = 0
        while pid.update(-0.5, 0.0, 0.1).output >= 1.0 and steps < 10000:
            steps += 1
        results[aw] = steps
    assert results['none'] > 100 * results['back_calculation']
    assert results['conditional'] <= 2 and results['back_calculation'] <= 2


@pytest.mark.parametrize('sign', [1.0, -1.0], ids=['upper', 'lower'])
def test_conditional_integration_reaches_the_output_limit(sign):
    pid = Pid(PidConfig(kp=1.0, ti=1.0, output_min=-5.0, output_max=5.0,
                        anti_windup='conditional'))
    outs = [pid.update(sign * 2.0, 0.0, 1.0).output for _ in range(6)]
    np.testing.assert_allclose(outs, sign * np.array([4.0, 5.0, 5.0, 5.0, 5.0, 5.0]),
                               rtol=0, atol=1e-12)
    assert pid.integral == pytest.approx(sign * 3.0)       # up to the limit, not beyond it
    # an error of the other sign integrates back at once
    assert pid.update(-sign * 1.0, 0.0, 1.0).output == pytest.approx(sign * 1.0)


def test_conditional_integration_holds_when_p_alone_saturates():
    pid = Pid(PidConfig(kp=1.0, ti=1.0, output_max=1.0, anti_windup='conditional'))
    for _ in range(10):
        out = pid.update(3.0, 0.0, 0.5)
    assert out.output == 1.0 and out.saturated and pid.integral == 0.0


@pytest.mark.parametrize('late_dt', [1.5, 3.0, 30.0, 1e6])
@pytest.mark.parametrize('sign', [1.0, -1.0], ids=['upper', 'lower'])
def test_late_sample_longer_than_the_tracking_time_keeps_the_output_at_the_limit(late_dt, sign):
    pid = Pid(PidConfig(kp=1.0, ti=1.0, output_min=-1.0 if sign < 0 else 0.0,
                        output_max=1.0 if sign > 0 else 0.0))        # back-calculation, Tt = 1 s
    assert pid.config.effective_tracking_time == 1.0
    for _ in range(200):
        out = pid.update(sign * 5.0, 0.0, 0.1)
    assert out.output == sign * 1.0
    late = pid.update(sign * 5.0, 0.0, late_dt)
    assert late.output == sign * 1.0 and late.saturated
    # and the integral stays near the limit: a reversed error leaves it within one step
    assert abs(pid.update(-sign * 0.5, 0.0, 0.1).output) < 1.0


def test_back_calculation_is_the_implicit_tracking_step():
    cfg = PidConfig(kp=1.0, ti=1.0, output_max=1.0, tracking_time=0.5)
    pid = Pid(cfg)
    out = pid.update(2.0, 0.0, 0.1)       # P 2, I 0.2 before tracking, v 2.2 over the limit 1
    g = 0.1 / (0.5 + 0.1)
    assert out.i == pytest.approx(0.2 + g * (1.0 - 2.2), rel=1e-12)
    assert out.output == 1.0


def test_integral_clamp():
    pid = Pid(PidConfig(kp=1.0, ti=0.1, integral_min=-0.2, integral_max=0.3, anti_windup='none'))
    for _ in range(50):
        out = pid.update(1.0, 0.0, 0.1)
    assert out.i == pytest.approx(0.3)


def test_derivative_on_measurement_has_no_setpoint_kick_and_is_filtered():
    pid = Pid(PidConfig(kp=1.0, td=0.5, derivative_filter=5.0))
    pid.update(0.0, 0.0, 0.01)
    out = pid.update(1.0, 0.0, 0.01)        # setpoint step, measurement unchanged
    assert out.d == 0.0 and out.p == pytest.approx(1.0)
    # measurement step: first-order filtered derivative, tf = Td/N = 0.1 s
    out = pid.update(1.0, 1.0, 0.01)
    alpha = 0.01 / (0.1 + 0.01)
    assert out.d == pytest.approx(-1.0 * 0.5 * alpha / 0.01, rel=1e-12)


def test_feedforward_is_added_before_limits():
    pid = Pid(PidConfig(kp=1.0, output_max=1.0))
    assert pid.update(0.2, 0.0, 0.1, feedforward=0.3).output == pytest.approx(0.5)
    assert pid.update(0.2, 0.0, 0.1, feedforward=3.0).output == 1.0


def test_bumpless_transfer_and_reset():
    pid = Pid(PidConfig(kp=2.0, ti=1.0))
    pid.set_output(0.7)
    out = pid.update(1.0, 0.9, 0.1)         # P = 0.2; output continues from 0.7
    assert out.output == pytest.approx(0.7 + 2.0 * 0.1 * 0.1, rel=1e-12)
    pid.reset()
    assert pid.update(1.0, 0.9, 0.1).i == pytest.approx(2.0 * 0.1 * 0.1)


def test_reverse_acting_pushes_output_up_when_measurement_above_setpoint():
    pid = Pid(PidConfig(kp=3.0, reverse_acting=True))
    assert pid.update(12.0, 12.5, 0.1).output == pytest.approx(1.5)


def test_bumpless_gain_change():
    pid = Pid(PidConfig(kp=1.0, ti=1.0))
    pid.update(1.0, 0.0, 0.1)
    before = pid.update(1.0, 0.0, 0.1).output
    pid.set_config(PidConfig(kp=4.0, ti=1.0))
    after = pid.update(1.0, 0.0, 1e-9).output
    assert after == pytest.approx(before, abs=1e-6)


@pytest.mark.parametrize('change', [dict(kp=4.0), dict(kp=0.25), dict(setpoint_weight=0.5),
                                    dict(kp=3.0, setpoint_weight=0.0)],
                         ids=['kp-up', 'kp-down', 'setpoint-weight', 'kp-and-weight'])
def test_bumpless_gain_change_recomputes_the_proportional_term(change):
    cfg = PidConfig(kp=1.0, ti=1.0)
    pid = Pid(cfg)
    pid.update(1.0, 0.2, 0.1)
    before = pid.update(1.0, 0.2, 0.1).output
    pid.set_config(replace(cfg, **change))
    assert pid.update(1.0, 0.2, 1e-9).output == pytest.approx(before, abs=1e-6)


def test_bumpless_gain_change_from_zero_kp():
    pid = Pid(PidConfig(kp=0.0, ti=1.0))
    assert pid.update(1.0, 0.0, 0.1, feedforward=0.3).output == pytest.approx(0.3)
    pid.set_config(PidConfig(kp=2.0, ti=1.0))
    assert pid.update(1.0, 0.0, 1e-9, feedforward=0.3).output == pytest.approx(0.3, abs=1e-6)


def test_gain_change_on_a_p_only_controller_leaves_no_bias():
    pid = Pid(PidConfig(kp=1.0))                 # ti = inf: P only
    assert pid.update(1.0, 0.0, 0.1).output == 1.0
    pid.set_config(PidConfig(kp=2.0))
    assert pid.update(0.0, 0.0, 0.1).output == 0.0
    assert pid.update(1.0, 0.0, 0.1).output == 2.0
    assert pid.integral == 0.0


def test_switching_the_integral_action_off_drops_the_integral():
    pid = Pid(PidConfig(kp=1.0, ti=0.5))
    for _ in range(10):
        pid.update(1.0, 0.0, 0.1)
    assert pid.integral > 0.0
    pid.set_config(PidConfig(kp=1.0))           # PI -> P
    assert pid.integral == 0.0
    assert pid.update(0.0, 0.0, 0.1).output == 0.0
    pid.set_config(PidConfig(kp=1.0, ti=0.5))   # P -> PI is bumpless: nothing to absorb
    assert pid.update(0.0, 0.0, 0.1).output == 0.0


@pytest.mark.parametrize('kwargs, match', [
    ({'kp': math.nan}, 'kp'), ({'kp': 1.0, 'ti': 0.0}, 'ti'), ({'kp': 1.0, 'td': -1.0}, 'td'),
    ({'kp': 1.0, 'output_min': 1.0, 'output_max': 0.0}, 'output_min'),
    ({'kp': 1.0, 'anti_windup': 'magic'}, 'magic')])
def test_bad_config_is_rejected_with_the_value(kwargs, match):
    with pytest.raises(ControlConfigError, match=match):
        PidConfig(**kwargs)
