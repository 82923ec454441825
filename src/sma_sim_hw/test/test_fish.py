"""The fish paper's mock-up (Fig. 6): bending at 300/500 mA, R-beta relation, step response.

The mock-up description (fixture ``fish_mockup`` of conftest.py, test/config/fish_mockup.yaml)
carries the fish_3segment material and physics blocks, so these tests check the calibration the
shipped robot uses.
Angles: beta = theta / 2 (the paper's Fig. 5), theta = kappa l the central angle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import curve_fit
from sma_kinematics.mappings import wire_path_length
from sma_sim_hw.robot_sim import RobotSim

DT = 2e-3


def run(mockup, current: float, seconds: float = 8.0):
    sim = RobotSim(mockup)
    t, r, beta = [], [], []
    for _ in range(int(seconds / DT)):
        sim.step([current, 0.0], DT)
        tr = sim.truth()
        t.append(sim.time)
        r.append(tr.resistance[0])
        beta.append(math.degrees(tr.arcs[0].kappa * tr.arcs[0].length) / 2.0)
    return np.array(t), np.array(r), np.array(beta)


@pytest.fixture(scope='module')
def at_300ma(fish_mockup):
    return run(fish_mockup, 0.3)


@pytest.fixture(scope='module')
def at_500ma(fish_mockup):
    return run(fish_mockup, 0.5)


def test_straight_cold_mockup_reads_12_5_ohm(fish_mockup):
    sim = RobotSim(fish_mockup)
    assert sim.truth().resistance[0] == pytest.approx(12.5, abs=0.05)    # §2.3, Fig. 6


def test_300ma_bends_to_about_28_deg(at_300ma):
    _, _, beta = at_300ma
    assert beta[-1] == pytest.approx(28.0, abs=3.0)                       # Fig. 7
    assert abs(beta[-1] - beta[-250]) < 0.5                               # settled


def test_500ma_is_faster_and_bends_further_towards_36_deg(at_300ma, at_500ma):
    t, _, b3 = at_300ma
    _, _, b5 = at_500ma
    assert b5[-1] > b3[-1] + 3.0
    assert b5[-1] == pytest.approx(36.0, abs=3.0)                         # §2.2, Fig. 21
    reach = 0.9 * b3[-1]
    assert t[np.argmax(b5 >= reach)] < 0.5 * t[np.argmax(b3 >= reach)]


PAPER_SLOPE = -0.0245          # Ohm/deg, R = -0.0245 beta + 12.5 (Fig. 12, 21a)
PAPER_R0 = 12.5                # Ohm


def record(mockup, current: float, heat: float, total: float):
    """Heat wire 0 of ``mockup`` for ``heat`` s, then let it cool; the true state every step."""
    sim = RobotSim(mockup)
    rows = []
    for k in range(int(total / DT)):
        sim.step([current if k * DT < heat else 0.0, 0.0], DT)
        tr = sim.truth()
        rows.append((sim.time, tr.resistance[0], tr.strain[0], tr.martensite[0],
                     tr.temperature[0], tr.arcs[0].kappa * tr.arcs[0].length))
    t, r, eps, xi, temp, theta = np.array(rows).T
    return t, r, eps, xi, temp, theta, t <= heat


def test_resistance_is_the_chord_geometry_times_the_phase_mixture(fish_mockup):
    """Independent check of R = rho(xi, T) L^2 / V over a 500 mA heating and cooling: L from
    Goergen eq. 8 with n = 1 (the chord, Fig. 5) at the truth bending, rho from the truth xi
    and T with the calibrated contrast, rho_M + (1 - xi)^2 (rho_A(T) - rho_M). The wires step
    at the bending the backbone had at the start of the step, one sample earlier. Tolerance:
    1e-6 relative. The heated wire stays taut, so its material length is its path length."""
    _, r, _, xi, temp, theta, _ = record(fish_mockup, 0.5, 3.0, 6.0)
    d = fish_mockup
    mat = d.block('material')
    w, sec = d.wires[0], d.sections[0]
    path = wire_path_length(theta / sec.length, 0.0, sec.length, w.angle, w.offset, 1)
    rho_m = mat['resistivity_martensite']
    rho_a = mat['resistivity_austenite'] * (
        1.0 + mat['resistivity_tc_austenite'] * (temp - mat['reference_temperature']))
    rho = rho_m + (1.0 - xi) ** 2 * (rho_a - rho_m)
    geometry = (path / sec.length) ** 2
    expected = r[0] / geometry[0] * geometry[:-1] * rho[1:] / rho_m
    np.testing.assert_allclose(r[1:], expected, rtol=1e-6)
    assert mat['resistivity_austenite'] / rho_m == pytest.approx(1.063, rel=1e-3)


@pytest.mark.parametrize('run', ['at_300ma', 'at_500ma'])
def test_resistance_falls_with_beta_at_the_papers_slope(run, request):
    """Fig. 12: R = -0.0245 beta + 12.5, 12.5 Ohm straight, 11.6 Ohm at 36 deg (the
    appendix quotes 11.46 Ohm). Tolerance: slope within 25 % of the paper's (least-squares
    line over the moving part, beta > 0.5 deg), the line at 36 deg within 11.3..11.8 Ohm, and
    every sample within 0.125 Ohm (5 deg of beta) of the paper's line. The chord's contraction
    grows as beta^2, so R(beta) is convex: up to 0.11 Ohm above the line near 11 deg. The chord
    geometry alone would give about -0.049 Ohm/deg (sma_sim_hw README)."""
    _, r, beta = request.getfixturevalue(run)
    assert r[0] == pytest.approx(PAPER_R0, abs=0.05)
    moving = beta > 0.5
    slope, icept = np.polyfit(beta[moving], r[moving], 1)
    assert slope == pytest.approx(PAPER_SLOPE, rel=0.25)
    assert 11.3 <= icept + 36.0 * slope <= 11.8
    assert np.max(np.abs(r - (PAPER_R0 + PAPER_SLOPE * beta))) < 0.125


def _largest_reversal(eps, r):
    """Largest drop of R [Ohm] between two samples ordered by increasing strain."""
    order = np.argsort(eps)
    rr = r[order]
    return float(np.max(np.maximum.accumulate(rr) - rr))


@pytest.mark.parametrize('current, heat', [(0.3, 4.0), (0.5, 4.0), (0.5, 0.3)],
                         ids=['300mA', '500mA', '500mA-partial'])
def test_resistance_is_monotonic_in_strain_on_both_branches(current, heat, fish_mockup):
    """Self-sensing needs R(strain) single-valued on each branch over beta 0..34 deg.

    * No rise before motion: while heating, R never exceeds its straight value by more than
      2 mOhm (one ADC step at 300 mA): the (1 - xi)^2 weight keeps the austenite formed while
      the recovery stress builds (xi 1 -> 0.95) from raising the resistivity.
    * Heating and cooling branches: ordered by strain, R never drops by more than 10 mOhm
      (0.4 deg of beta at the paper's slope) over the stroke, except in the last 5 % at the
      contracted end. There a wire held against its own contraction limit heats on as
      austenite (temperature coefficient 5e-5/K), and R moves at constant strain.
    * The partial cycle (0.3 s at 500 mA: beta 6.6 deg, xi >= 0.88) is a minor loop.
    """
    _, r, eps, xi, _, _, heating = record(fish_mockup, current, heat, heat + 5.0)
    assert np.max(r[heating]) <= r[0] + 2e-3
    lo, hi = eps.min(), eps.max()
    assert hi - lo > 0.003                                       # the wire moved
    body = eps > lo + 0.05 * (hi - lo)
    for branch in (heating, ~heating):
        assert _largest_reversal(eps[branch & body], r[branch & body]) <= 0.01
        assert np.polyfit(eps[branch], r[branch], 1)[0] > 0.0    # R falls on contraction


def test_resistance_step_response_is_first_order_with_tau_about_half_a_second(at_300ma):
    t, r, _ = at_300ma

    def fopdt(t, r0, gain, delay, tau):
        return np.where(t < delay, r0, r0 + gain * (1.0 - np.exp(-(t - delay) / tau)))

    p, _ = curve_fit(fopdt, t, r, p0=[r[0], r[-1] - r[0], 1.0, 0.5],
                     bounds=([0, -5, 0, 0.01], [20, 5, 8, 5]))
    resid = r - fopdt(t, *p)
    r2 = 1.0 - np.sum(resid ** 2) / np.sum((r - r.mean()) ** 2)
    assert 0.3 <= p[3] <= 0.8                                            # eq. 1: tau = 0.52 s
    assert r2 > 0.95
