"""Tests of the self-sensing maps: the fish paper's linear map, fitted maps, YAML, branches."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sma_control.errors import CalibrationError
from sma_control.map_fitting import Record, fit_maps
from sma_control.self_sensing import FISH_SLOPE, LinearBendingMap, PairBending, SelfSensing
from sma_control.wire_maps import (KINDS, MAP_KINDS, BranchesMap, WireMap, interp_scalar,
                                   make_map)
from sma_kinematics.arc import Arc
from sma_kinematics.mappings import wire_strains
from sma_description import load_robot

FISH = load_robot('fish_3segment')


@pytest.mark.parametrize('r, beta', [(12.5, 0.0), (12.14, 14.694), (11.88, 25.306)],
                         ids=['rest', 'table1-row1', 'table1-row2'])
def test_fish_paper_map_reads_beta_from_resistance(r, beta):
    # R = -0.0245 beta + 12.5 (beta in degrees, half the central angle); Table 1 lists
    # 14.64 and 25.22 deg for these targets, 0.4 % off the printed slope
    m = LinearBendingMap(FISH, 's1_left')
    assert float(m.beta_deg(r)) == pytest.approx(beta, abs=1e-3)
    # its strain is the wire's strain at central angle 2 beta, bending towards it
    sec = FISH.sections[0]
    arcs = [Arc(2 * math.radians(beta) / sec.length, 0.0, sec.length)] + \
        [Arc(0.0, 0.0, s.length) for s in FISH.sections[1:]]
    assert float(m.value(r)) == pytest.approx(wire_strains(FISH, arcs)[0], abs=2e-6)
    if beta > 5.0:    # below the chord's crossover (a few degrees) strain(beta) is not monotone
        assert m.resistance(float(m.value(r))) == pytest.approx(r, abs=1e-3)
    assert FISH_SLOPE == -0.0245


def synthetic_record(fn, n: int = 3000) -> Record:
    rng = np.random.default_rng(0)
    r = rng.uniform(11.5, 12.5, (n, 1))
    i = rng.uniform(0.05, 0.5, (n, 1))
    eps = fn(r, i)
    return Record(np.arange(n) * 0.01, r, i, eps, np.zeros((n, 1)), 0.01)


class _One:
    wire_ids = ('w',)
    sections = ()


@pytest.mark.parametrize('kind', ['linear', 'current', 'table'])
def test_fits_recover_a_known_map(kind):
    if kind == 'linear':
        def fn(r, i):
            return 0.07 - 0.08 * (12.5 - r)
    else:
        def fn(r, i):
            return 0.07 - 0.08 * (12.5 - r) + 0.02 * i ** 2
    rec = synthetic_record(fn)
    m = fit_maps(_One, rec, kind, settle=0.0)['w']
    r, i = np.array([11.7, 12.0, 12.3]), np.array([0.1, 0.3, 0.45])
    np.testing.assert_allclose(m.value(r, i), fn(r, i), atol=2e-4)
    assert m.rms < 2e-4


def test_maps_round_trip_through_yaml(tmp_path):
    rec = synthetic_record(lambda r, i: 0.07 - 0.08 * (12.5 - r) + 0.02 * i ** 2)
    maps = {w: fit_maps(_One, rec, 'table', settle=0.0)['w'] for w in ('s1_left',)}
    maps = {'s1_left': WireMap.from_dict('s1_left', maps['s1_left'].to_dict())}
    sensing = SelfSensing(FISH.wire_ids, maps)
    path = tmp_path / 'cal.yaml'
    sensing.to_yaml(path, FISH.id)
    back = SelfSensing.from_yaml(path, FISH)
    r = np.full(6, 12.1)
    i = np.full(6, 0.3)
    np.testing.assert_allclose(back.update(r, i, 0.01)[0], sensing.update(r, i, 0.01)[0])
    assert np.all(np.isnan(back.update(r, i, 0.01)[1:]))        # wires without a map
    with pytest.raises(CalibrationError, match="'goergen_3wire'"):
        SelfSensing.from_yaml(path, load_robot('goergen_3wire'))


def test_branch_follows_the_sign_of_the_resistance_rate():
    maps = {'s1_left': BranchesMap('s1_left', 12.0, 1.0, (0.03, 0.0, 0.0, 0.0),
                                   cooling=(0.05, 0.0, 0.0, 0.0))}
    s = SelfSensing(FISH.wire_ids, maps, branch_threshold=0.05, filter_time=0.05)
    i = np.full(6, 0.3)
    for r in np.linspace(12.4, 12.0, 20):                # falling R: heating
        eps = s.update(np.full(6, r), i, 0.01)
    assert eps[0] == pytest.approx(0.03)
    for r in np.linspace(12.0, 12.4, 20):                # rising R: cooling
        eps = s.update(np.full(6, r), i, 0.01)
    assert eps[0] == pytest.approx(0.05)


def test_plain_float_path_keeps_the_array_path_state():
    """SelfSensing.strains_of (the loop's plain floats) and update (arrays) give the same
    strains, branches and heat states, sample by sample (thermal maps: goergen's; a
    branches map and an unmapped wire: the fish's); NaN readings and currents included."""
    from sma_control.loop import calibration_path
    goergen = load_robot('goergen_3wire')
    cases = [(goergen, SelfSensing.from_yaml(calibration_path('goergen_3wire.yaml'), goergen),
              6.9),
             (FISH, SelfSensing(FISH.wire_ids, {'s1_left': BranchesMap(
                 's1_left', 12.0, 1.0, (0.03, 0.01, 0.0, 0.0), cooling=(0.05, 0.0, 0.0, 0.0))}),
              12.2)]
    rng = np.random.default_rng(5)
    for desc, sensing, r0 in cases:
        twin = SelfSensing(sensing.wire_ids, sensing.maps, sensing.branch_threshold,
                           sensing.filter_time)
        n = len(desc.wires)
        for k in range(300):
            r = r0 + 0.3 * np.sin(0.05 * k + np.arange(n)) + rng.normal(0.0, 0.005, n)
            i = rng.uniform(0.0, 0.5, n)
            if k % 17 == 0:
                r[k % n] = math.nan
            if k % 23 == 0:
                i[(k + 1) % n] = math.nan
            dt = 0.0 if k % 50 == 49 else 0.01
            a = sensing.update(r, i, dt)
            b = twin.strains_of(r.tolist(), i.tolist(), dt)
            assert np.array_equal(a, b, equal_nan=True)
            assert np.array_equal(sensing.heating, twin.heating)
            assert np.array_equal(sensing.heat, np.array(twin.heat_of()), equal_nan=True)
        thermal = [isinstance(sensing.maps.get(w), MAP_KINDS['thermal']) for w in desc.wire_ids]
        assert np.array_equal(np.isfinite(sensing.heat), thermal)


def test_pair_bending_inverts_the_chord_geometry():
    pairs = PairBending(FISH)
    assert set(pairs.pairs) == {0, 1, 2}
    sec = FISH.sections[0]
    for deg in (-40.0, -10.0, 5.0, 30.0):
        arcs = [Arc(math.radians(deg) / sec.length, 0.0, sec.length)] + \
            [Arc(0.0, 0.0, s.length) for s in FISH.sections[1:]]
        theta = pairs.bending(wire_strains(FISH, arcs))[0]
        assert math.degrees(theta) == pytest.approx(deg, abs=0.05)


def test_bad_map_entries_raise():
    with pytest.raises(CalibrationError, match='coefficients'):
        make_map('linear', 'w', r_ref=12.0, r_scale=1.0, coefficients=(1.0,))
    with pytest.raises(CalibrationError, match="'spline'"):
        make_map('spline', 'w', r_ref=12.0, r_scale=1.0, coefficients=(1.0, 2.0))
    with pytest.raises(CalibrationError, match="'spline'"):
        WireMap.from_dict('w', {'kind': 'spline', 'r_ref': 12.0, 'r_scale': 1.0,
                                'coefficients': [1.0, 2.0]})
    with pytest.raises(CalibrationError, match='cooling'):
        make_map('branches', 'w', r_ref=12.0, r_scale=1.0, coefficients=(1.0, 0, 0, 0))
    with pytest.raises(CalibrationError, match='i_split'):
        make_map('regimes', 'w', r_ref=12.0, r_scale=1.0, coefficients=(1.0, 0, 0, 0),
                 cooling=(1.0, 0, 0, 0))
    with pytest.raises(CalibrationError, match='heat_knots'):
        make_map('linear', 'w', r_ref=12.0, r_scale=1.0, coefficients=(1.0, 0.0),
                 heat_knots=(0.0, 1.0))


def test_every_map_kind_is_registered_by_its_file_name():
    assert KINDS == ('linear', 'branches', 'current', 'regimes', 'table', 'thermal')
    assert all(MAP_KINDS[k].kind == k for k in KINDS)


@pytest.mark.parametrize('robot', ['fish_3segment', 'goergen_3wire'])
def test_one_sample_reads_as_the_array_path(robot):
    """A map evaluated at one (R, I[, heat]) sample (the control loop's plain-float path)
    gives the array path's value to 1e-12 for every shipped map of the table, linear and
    thermal kinds: inside and 30 % beyond the calibrated resistance range, at currents from
    -0.1 to 0.7 A (|I| is read), and NaN for a NaN resistance."""
    from sma_control.loop import calibration_path
    d = load_robot(robot)
    sensing = SelfSensing.from_yaml(calibration_path(f'{robot}.yaml'), d)
    maps = [m for group in (sensing.maps, sensing.bending_maps, sensing.heating_currents,
                            sensing.cooling_currents) for m in group.values()]
    rng = np.random.default_rng(7)
    kinds = set()
    for m in maps:
        kinds.add(m.kind)
        lo, hi = (m.r_range if math.isfinite(m.r_range[0]) else
                  (m.r_ref - 3.0 * m.r_scale, m.r_ref + 3.0 * m.r_scale))
        span = hi - lo
        r = rng.uniform(lo - 0.3 * span, hi + 0.3 * span, 200)
        i = rng.uniform(-0.1, 0.7, 200)
        heat = rng.uniform(0.0, 3.0, 200) if m.kind == 'thermal' else None
        array = m.value(r, i, heat=heat)
        one = [float(m.value(r[k], i[k], heat=None if heat is None else heat[k]))
               for k in range(r.size)]
        assert np.allclose(one, array, rtol=0.0, atol=1e-12, equal_nan=True), m.wire
        assert math.isnan(float(m.value(math.nan, 0.2)))
    assert kinds <= {'table', 'linear', 'thermal'} and kinds, kinds


def test_scalar_interpolation_equals_numpy_interp_bit_for_bit():
    """The one-sample path's interpolation gives numpy.interp's values exactly: inside, on
    the knots, clamped outside, NaN for NaN."""
    rng = np.random.default_rng(3)
    xs = np.sort(rng.uniform(0.0, 2.0, 40))
    ys = rng.normal(size=40)
    x = np.concatenate([rng.uniform(-0.5, 2.5, 2000), xs, [-np.inf, np.inf, np.nan]])
    got = np.array([interp_scalar(float(v), xs.tolist(), ys.tolist()) for v in x])
    want = np.array([np.interp(float(v), xs, ys) for v in x])
    assert np.array_equal(got, want, equal_nan=True)


def test_pair_section_strains_follow_the_geometry_tables():
    """PairBending.section_strains reads the (plus, minus) strains of a bent pair section
    from its geometry tables (numpy.interp on them, the concave wire on the bending side)."""
    fish = load_robot('fish_3segment')
    pairs = PairBending(fish)
    i = next(iter(pairs.pairs))
    thetas, e_plus, e_minus = pairs.tables[i]
    for theta in (0.0, 0.13, 0.71, -0.4, 5.0):
        plus, minus = pairs.section_strains(i, theta)
        concave = e_plus if theta >= 0.0 else e_minus
        assert (plus if theta >= 0.0 else minus) == np.interp(abs(theta), thetas, concave)
    # a chord-guided pair: bending shortens both wires, the concave one (on the bending side)
    # more; the two directions mirror each other
    straight = pairs.section_strains(i, 0.0)
    plus, minus = pairs.section_strains(i, 0.5)
    assert straight[0] == straight[1] and plus < minus < straight[0]
    assert pairs.section_strains(i, -0.5) == (minus, plus)
