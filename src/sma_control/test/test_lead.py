"""SetpointLead: rates between setpoints, low-pass, steps, lapse."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sma_control.lead import SetpointLead


def test_a_streamed_ramp_gives_its_slope_whatever_the_control_rate():
    lead = SetpointLead(0.4)
    for k in range(10):                       # 50 Hz setpoints of a 0.3 /s ramp
        lead.update([0.3 * 0.02 * k, -0.1 * 0.02 * k], 0.02 * k)
    for now in (0.18, 0.185, 0.19, 0.2, 0.21):    # control steps between and after them
        np.testing.assert_allclose(lead.rates(now), [0.3, -0.1], rtol=1e-12)
        np.testing.assert_allclose(lead.offset(now), [0.12, -0.04], rtol=1e-12)


def test_no_lead_before_two_setpoints_when_off_and_once_the_stream_stops():
    lead = SetpointLead(0.4)
    assert lead.offset(0.0) is None
    lead.update([1.0], 0.0)
    assert lead.offset(0.01) is None           # one setpoint: no rate yet
    lead.update([1.1], 0.02)
    assert lead.offset(0.06) == pytest.approx([0.4 * 5.0])   # within two intervals
    assert lead.offset(0.0601) is None         # lapsed: the target holds
    off = SetpointLead(0.0)
    off.update([1.0], 0.0)
    off.update([2.0], 0.02)
    assert off.offset(0.03) is None


def test_the_rate_is_low_passed_with_the_filter_time():
    lead = SetpointLead(1.0, filter_time=0.1)
    lead.update([0.0], 0.0)
    lead.update([0.02], 0.02)                  # raw rate 1 /s
    alpha = 0.02 / (0.1 + 0.02)
    assert lead.rates(0.03)[0] == pytest.approx(alpha)
    lead.update([0.04], 0.04)
    assert lead.rates(0.05)[0] == pytest.approx(alpha + alpha * (1.0 - alpha))


def test_a_step_faster_than_max_rate_clears_the_rate():
    lead = SetpointLead(0.5, max_rate=10.0)
    lead.update([0.0], 0.0)
    lead.update([0.1], 0.02)                   # 5 /s: a trajectory
    assert lead.rates(0.03)[0] == pytest.approx(5.0)
    lead.update([0.5], 0.04)                   # 20 /s: a step
    assert lead.rates(0.05)[0] == 0.0
    lead.update([0.6], 0.06)
    assert lead.rates(0.07)[0] == pytest.approx(5.0)


def test_two_setpoints_in_one_sample_keep_the_rate_and_time():
    lead = SetpointLead(0.4)
    lead.update([0.0], 0.0)
    lead.update([0.1], 0.1)                    # 1 /s
    lead.update([0.15], 0.1)                   # same sample: values replaced, rate kept
    assert lead.rates(0.15)[0] == pytest.approx(1.0)
    lead.update([0.35], 0.2)                   # (0.35 - 0.15) / 0.1
    assert lead.rates(0.25)[0] == pytest.approx(2.0)


def test_reset_and_a_new_shape_start_over():
    lead = SetpointLead(0.4)
    lead.update([0.0, 0.0], 0.0)
    lead.update([0.1, 0.1], 0.1)
    lead.reset()
    assert lead.offset(0.15) is None
    lead.update([0.0, 0.0], 0.0)
    lead.update([0.1, 0.1], 0.1)
    lead.update([0.1, 0.1, 0.1], 0.2)          # another section layout: no rate from it
    assert lead.offset(0.25) is None
    lead.update([0.1, 0.1, 0.1], math.nan)     # no time: no rate
    assert lead.offset(0.3) is None
