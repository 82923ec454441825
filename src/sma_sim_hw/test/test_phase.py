"""Liang-Rogers kinetics: major loop, minor loops without jumps, the stress-coupled solve, and
the resistance-strain relation that self-sensing relies on."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import example, given, settings, strategies as st
from sma_description import load_robot, parse_robot_description, require_material
from sma_sim_hw.parameters import load_physics
from sma_sim_hw.phase import cooling_shape, heating_shape, solve_forward, solve_reverse
from sma_sim_hw.robot_sim import RobotSim

MAT = load_robot('fish_3segment').material
A_S, A_F = MAT.austenite_start, MAT.austenite_finish
M_S, M_F = MAT.martensite_start, MAT.martensite_finish
OLD_FISH = Path(__file__).parent / 'config' / 'fish_mockup.yaml'


def kinetic_step(xi, h0, g0, theta):
    """One stress-free step of the kinetic law (theta independent of xi)."""
    h, g = heating_shape(theta, A_S, A_F), cooling_shape(theta, M_F, M_S)
    if xi > 0.0 and h < h0:
        xi = solve_reverse(xi, h0, lambda x: theta, A_S, A_F)
    elif xi < 1.0 and g < g0:
        xi = solve_forward(xi, g0, lambda x: theta, M_S, M_F)
    return xi, h, g


def sweep(temps, xi0=1.0):
    """xi along a stress-free temperature path (one step per sample)."""
    xi, h, g = xi0, heating_shape(temps[0], A_S, A_F), cooling_shape(temps[0], M_F, M_S)
    out = [xi0]
    for theta in temps[1:]:
        xi, h, g = kinetic_step(xi, h, g, float(theta))
        out.append(xi)
    return np.array(out)


def test_major_loop_follows_the_cosine_laws_between_the_transformation_temperatures():
    up = np.linspace(M_F - 10, A_F + 10, 801)
    down = up[::-1]
    xi_up = sweep(up)
    xi_down = sweep(down, xi_up[-1])
    np.testing.assert_allclose(xi_up, [heating_shape(t, A_S, A_F) for t in up], atol=1e-12)
    np.testing.assert_allclose(1 - xi_down, [cooling_shape(t, M_F, M_S) for t in down],
                               atol=1e-12)
    # half transformed at the band middles: the loop is A_mid - M_mid = 12 K wide
    t_half_up = np.interp(0.5, xi_up[::-1], up[::-1])
    t_half_down = np.interp(0.5, xi_down, down)
    assert t_half_up - t_half_down == pytest.approx((A_S + A_F - M_S - M_F) / 2, abs=0.05)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(M_F - 15.0, A_F + 15.0), min_size=2, max_size=8))
@example([326.0, 327.0])        # a 1 K segment in 19 steps of 0.0526 K
def test_minor_loops_never_jump(turns):
    # a piecewise-linear temperature history through arbitrary reversal points, 0.05 K steps
    path = np.concatenate([np.linspace(a, b, max(2, int(abs(b - a) / 0.05)))
                           for a, b in zip([M_F - 15.0] + turns[:-1], turns)])
    xi = sweep(path)
    assert np.all((xi >= 0.0) & (xi <= 1.0))
    # |dxi| of each step is bounded by the steepest cosine slope pi/(2 band) times that step's
    # |dT| (about 0.05 K; up to 0.1 K on short segments), plus rounding
    slope = np.pi / 2 / min(A_F - A_S, M_S - M_F)
    assert np.all(np.abs(np.diff(xi)) <= slope * np.abs(np.diff(path)) * 1.001 + 1e-12)


def test_minor_loop_scales_the_branch_from_the_reversal_point():
    # heat into the band, reverse at xi_r, cool a little, heat again: the new heating branch
    # starts at the reversal state and ends at 0 at A_f (xi = xi_r h(T)/h(T_r))
    t_r = 0.5 * (A_S + A_F)
    path = np.concatenate([np.linspace(M_F - 5, t_r, 400), np.linspace(t_r, A_S - 5, 400),
                           np.linspace(A_S - 5, A_F + 1, 400)])
    xi = sweep(path)
    assert xi[399] == pytest.approx(0.5, abs=1e-9)
    assert xi[799] == pytest.approx(0.5, abs=1e-9)          # above M_s: no forward band
    assert xi[-1] == pytest.approx(0.0, abs=1e-9)


def test_coupled_solve_satisfies_the_kinetic_law_at_its_own_stress():
    # a held wire: sigma(x) = E_A eps_T (xi0 - x) raises the stress as martensite recovers
    xi0, temp = 0.8, A_S + 30.0
    h0 = heating_shape(A_S + 1.0, A_S, A_F)

    def theta(x):
        return temp - 75e9 * 0.07 * (xi0 - x) / 10.3e6

    x = solve_reverse(xi0, h0, theta, A_S, A_F)
    assert 0.0 < x < xi0
    assert x == pytest.approx(xi0 * heating_shape(theta(x), A_S, A_F) / h0, abs=1e-11)
    # without the stress feedback the same step would have gone much further
    assert xi0 - x < 0.1 * (xi0 - xi0 * heating_shape(temp, A_S, A_F) / h0 + 1e-3)


def old_fish_mockup():
    """The fish geometry the I2C rig ran when it reported the defect (5 mm, 4 %, 85 mm)."""
    raw = yaml.safe_load(OLD_FISH.read_text())
    fish = load_robot('fish_3segment')
    raw['sections'][0]['length'] = 0.085
    for w in raw['wires']:
        w.update(offset=5.0e-3, prestrain=0.04)
    raw['material'] = dict(fish.block('material'), transformation_strain=0.04)
    raw['physics'] = dict(fish.block('physics'))
    return parse_robot_description(raw, source='old fish mock-up')


def max_phase_rate(description, wire, current, dt, seconds, seed):
    sim = RobotSim(description, seed=seed)
    cur = np.zeros(len(description.wires))
    cur[wire] = current
    prev = sim.truth()
    dxi, dr = 0.0, 0.0
    for _ in range(int(seconds / dt)):
        sim.step(cur, dt)
        tr = sim.truth()
        dxi = max(dxi, float(np.max(np.abs(tr.martensite - prev.martensite))))
        dr = max(dr, float(np.max(np.abs(tr.resistance - prev.resistance))))
        prev = tr
    return dxi, dr


@pytest.mark.parametrize('which', ['shipped', 'old_mockup'])
def test_defect_heating_s1_left_at_0_6_a_no_longer_flips_the_phase(which):
    # reported: xi 0.57 -> 1.0 -> 0.0 and R 12.04 -> 11.42 -> 12.01 Ohm within 40 ms at 0.4 s
    d = load_robot('fish_3segment') if which == 'shipped' else old_fish_mockup()
    dxi, dr = max_phase_rate(d, 0, 0.6, 1e-3, 1.0, seed=5)
    # 0.6 A heats the cold wire at <= ~300 K/s: <= 0.3 K per ms, times pi/(2 * 10 K)
    assert dxi < 0.06
    assert dr < 0.05                      # Ohm per ms (reported: 0.6 Ohm jumps)


@settings(max_examples=15, deadline=None)
@given(robot=st.sampled_from(['fish_3segment', 'goergen_3wire', 'old_mockup']),
       level=st.floats(0.05, 1.0), dt=st.floats(1e-4, 1e-2),
       phases=st.lists(st.floats(0.05, 0.6), min_size=1, max_size=3),
       wire=st.integers(0, 5), seed=st.integers(0, 9))
def test_no_step_changes_xi_faster_than_the_kinetics_allow(
        robot, level, dt, phases, wire, seed):
    """For any current and step, |dxi| <= (pi / 2 band) (|dT| + E_max |d eps| / C_min):
    the stress feedback only slows a transformation, so a step moves xi no further than the
    stress-free kinetics would for its change of temperature and imposed strain."""
    d = old_fish_mockup() if robot == 'old_mockup' else load_robot(robot)
    m, p = require_material(d, 'the test'), load_physics(d)
    slope = math.pi / 2 / min(m.austenite_finish - m.austenite_start,
                              m.martensite_start - m.martensite_finish)
    c_min = min(m.stress_coefficient_austenite, m.stress_coefficient_martensite)
    e_max = max(m.austenite_modulus, m.martensite_modulus)
    relax = 1.0 - math.exp(-dt / p.phase_relaxation_time)
    sim = RobotSim(d, seed=seed)
    wire %= len(d.wires)
    prev = sim.truth()
    for k, seconds in enumerate(phases):          # heat, cool, heat: partial cycles
        cur = np.zeros(len(d.wires))
        cur[wire] = level * d.wires[wire].max_current if k % 2 == 0 else 0.0
        for _ in range(max(1, int(seconds / dt))):
            sim.step(cur, dt)
            tr = sim.truth()
            xi = tr.martensite
            assert np.all((xi >= 0.0) & (xi <= 1.0))
            bound = slope * (np.abs(tr.temperature - prev.temperature)
                             + e_max * np.abs(tr.strain - prev.strain) / c_min) \
                + relax * np.minimum(prev.martensite, 1.0 - prev.martensite) + 1e-9
            assert np.all(np.abs(xi - prev.martensite) <= bound)
            prev = tr


def heat_cool_record(description, wire, current, heat, total, dt=2e-3):
    sim = RobotSim(description)
    cur = np.zeros(len(description.wires))
    rec = []
    for k in range(int(total / dt)):
        cur[wire] = current if k * dt < heat else 0.0
        sim.step(cur, dt)
        tr = sim.truth()
        rec.append((tr.temperature[wire], tr.strain[wire], tr.resistance[wire]))
    heating = np.arange(len(rec)) * dt < heat
    return *np.array(rec).T, heating


def strain_ambiguity(x, eps, heating):
    """Largest strain gap [fraction of the stroke] between the heating and the cooling
    branch at the same value of x: how badly x tells the strain (the loop's width)."""
    gaps = []
    for level in np.linspace(x.min(), x.max(), 41)[1:-1]:
        dh, dc = np.abs(x[heating] - level), np.abs(x[~heating] - level)
        if min(dh.min(), dc.min()) <= 0.01 * np.ptp(x):
            gaps.append(abs(eps[heating][dh.argmin()] - eps[~heating][dc.argmin()]))
    return max(gaps) / np.ptp(eps)


@pytest.mark.parametrize('robot, current', [('fish_mockup', 0.5), ('goergen_3wire', 0.45)])
def test_resistance_strain_hysteresis_is_much_smaller_than_strain_temperature(
        robot, current, fish_mockup):
    # the fish mock-up (§3.1, Fig. 6, 12, 21a): one heating for 4 s, then free cooling
    d = fish_mockup if robot == 'fish_mockup' else load_robot(robot)
    temp, eps, res, heating = heat_cool_record(d, 0, current, 4.0, 10.0)
    assert np.ptp(eps) > 0.015
    t_width = strain_ambiguity(temp, eps, heating)
    r_width = strain_ambiguity(res, eps, heating)
    assert t_width > 0.9                 # temperature: heating and cooling a whole stroke apart
    assert r_width < 0.3 * t_width       # resistance: a nearly single-valued line


@pytest.mark.parametrize('robot, current', [('fish_3segment', 0.3), ('fish_3segment', 0.5),
                                            ('goergen_3wire', 0.45), ('goergen_3wire', 0.6)])
def test_resistance_falls_monotonically_as_the_driven_wire_contracts(robot, current):
    """Self-sensing needs R(eps) single-valued and monotonic over the working range: every
    robot's resistance falls with its strain. Goergen: geometry L^2/V alone (rho_A = rho_M).
    Fish: L^2/V with a (1 - xi)^2 austenite contrast of 6.3 %, smaller than the geometric drop
    at every point of the stroke (test_fish.py checks both branches and the start)."""
    d = load_robot(robot)
    temp, eps, res, heating = heat_cool_record(d, 0, current, 3.0, 8.0)
    lo, hi = eps.min(), eps.max()
    inside = (eps > lo + 0.05 * (hi - lo)) & (eps < hi - 0.05 * (hi - lo))
    for branch in (heating, ~heating):
        e, r = eps[branch & inside], res[branch & inside]
        order = np.argsort(e)
        # tolerance: the temperature coefficient (5e-5/K over the few K between samples)
        assert np.all(np.diff(r[order]) >= -2e-4 * r.max())
        assert np.polyfit(e, r, 1)[0] > 0.0     # Ohm per unit strain: R falls on contraction
    assert res[np.argmin(eps)] < res[0]
