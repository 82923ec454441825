"""Tests of the wire-length / strain mappings and their inverse."""

from __future__ import annotations

import numpy as np
import pytest

from sma_kinematics.arc import Arc
from sma_kinematics.errors import ConfigurationError, InconsistentStrainsError
from sma_kinematics.mappings import (arc_from_three_lengths, arcs_from_strains,
                                     wire_path_length, wire_strains)
from sma_description import SHIPPED_ROBOTS, load_robot
from sma_kinematics.transforms import arc_transform


def chord_length(kappa, phi, length, angle, offset, n):
    """Independent geometry: sum of straight chords between the wire holes of n + 1 disks."""
    s = np.linspace(0.0, length, n + 1)
    frames = arc_transform(kappa, phi, s)
    hole = np.array([offset * np.cos(angle), offset * np.sin(angle), 0.0, 1.0])
    pts = (frames @ hole)[:, :3]
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def test_path_length_matches_disk_geometry_in_3d():
    rng = np.random.default_rng(5)
    for _ in range(200):
        k, p, psi = rng.uniform(-30, 30), rng.uniform(-np.pi, np.pi), rng.uniform(0, 2 * np.pi)
        ln, d, n = rng.uniform(0.01, 0.2), rng.uniform(1e-3, 8e-3), int(rng.integers(1, 16))
        assert wire_path_length(k, p, ln, psi, d, n) == pytest.approx(
            chord_length(k, p, ln, psi, d, n), rel=1e-12)


def test_path_length_fully_guided_limit_is_webster_jones():
    k, p, ln, psi, d = 9.0, 0.5, 0.1, 2.0, 4e-3
    expect = ln - k * ln * d * np.cos(p - psi)
    assert wire_path_length(k, p, ln, psi, d, np.inf) == pytest.approx(expect, rel=1e-15)
    assert wire_path_length(k, p, ln, psi, d, 10000) == pytest.approx(expect, rel=1e-8)


def test_goergen_eq8_planar_form():
    # Eq. 8: L = (L_NF - alpha d) sinc(alpha / 2n) for the wire in the bending plane.
    alpha, ln, d, n = np.radians(53.7), 0.1, 4.1e-3, 10
    expect = (ln - alpha * d) * np.sin(alpha / (2 * n)) / (alpha / (2 * n))
    assert wire_path_length(alpha / ln, 0.0, ln, 0.0, d, n) == pytest.approx(expect, rel=1e-15)


def test_shortened_wire_sets_bending_direction():
    desc = load_robot('goergen_3wire')
    straight = wire_strains(desc, [Arc(0.0, 0.0, 0.1)])
    np.testing.assert_allclose(straight, 0.021, rtol=1e-13)
    eps = wire_strains(desc, [Arc(5.0, np.radians(120.0), 0.1)])
    assert np.argmin(eps) == 1                                   # w2 at 120 deg is shortest
    (arc,) = arcs_from_strains(desc, eps)
    assert arc.phi == pytest.approx(np.radians(120.0), abs=1e-12)
    assert arc.kappa == pytest.approx(5.0, rel=1e-12)


def test_planar_wire_at_180_deg_gives_negative_kappa():
    desc = load_robot('fish_3segment')
    eps = wire_strains(desc, np.zeros((3, 3)) + [0.0, 0.0, 0.085])
    eps[1] -= 0.01                                                # s1_right shortened
    arcs = arcs_from_strains(desc, eps)
    assert arcs[0].kappa < 0.0 and arcs[0].phi == 0.0
    assert arcs[1].kappa == pytest.approx(0.0, abs=1e-12)


def random_config(desc, rng, tiny: bool):
    arcs = []
    for sec in desc.sections:
        k = rng.uniform(-1, 1) * (10.0 ** rng.uniform(-12, -6) if tiny else
                                  (80.0 if sec.kind == 'tendril' else 15.0))
        if sec.planar:
            arcs.append(Arc(k, 0.0, sec.length))
        else:
            ln = sec.length * (rng.uniform(0.7, 1.0) if sec.kind == 'tendril' else 1.0)
            arcs.append(Arc(abs(k), rng.uniform(-np.pi, np.pi), ln))
    return arcs


def bending_vector(arcs):
    return np.array([[a.kappa * np.cos(a.phi), a.kappa * np.sin(a.phi), a.length] for a in arcs])


@pytest.mark.parametrize('robot', SHIPPED_ROBOTS)
@pytest.mark.parametrize('tiny', [False, True], ids=['finite', 'kappa_1e-12_to_1e-6'])
def test_round_trip_config_strains_config(robot, tiny):
    desc = load_robot(robot)
    rng = np.random.default_rng(6)
    for _ in range(100):
        arcs = random_config(desc, rng, tiny)
        back = arcs_from_strains(desc, wire_strains(desc, arcs))
        np.testing.assert_allclose(bending_vector(back), bending_vector(arcs), rtol=0, atol=1e-9)
        for a, b in zip(arcs, back):
            if abs(a.kappa) > 1e-3:
                assert np.angle(np.exp(1j * (a.phi - b.phi))) == pytest.approx(0.0, abs=1e-9)


def test_round_trip_with_free_length_on_three_wires():
    desc = load_robot('goergen_3wire')
    rng = np.random.default_rng(7)
    for _ in range(100):
        arc = Arc(rng.uniform(0, 15), rng.uniform(-np.pi, np.pi), rng.uniform(0.09, 0.1))
        (back,) = arcs_from_strains(desc, wire_strains(desc, [arc]), free_length=True)
        np.testing.assert_allclose(back, arc, rtol=0, atol=1e-12)


def test_tendril_zone_heating_bends_away_from_zone():
    desc = load_robot('atbr_tendril')
    eps = np.zeros(15)
    eps[1] = -0.1                                                 # s1_z2 at 120 deg heated
    arcs = arcs_from_strains(desc, eps)
    assert np.degrees(arcs[0].phi) == pytest.approx(120.0 - 180.0, abs=1e-9)
    assert arcs[0].kappa > 0
    assert arcs[0].length == pytest.approx(desc.sections[0].length * (1 - 0.1 / 3), rel=1e-12)


def test_tendril_matches_atbr_eq3_with_mean_length():
    desc = load_robot('atbr_tendril')
    rng = np.random.default_rng(8)
    eps = rng.uniform(-0.3, 0.0, 15)
    arcs = arcs_from_strains(desc, eps)
    p, r = 6.741e-3, 2.325e-3
    for i, arc in enumerate(arcs):
        lines = p * (1.0 + eps[3 * i: 3 * i + 3])
        # Lines lie at psi + 180 deg: relabel to 0/120/240 by rotating the result by 180 deg.
        ref = arc_from_three_lengths(*lines, offset=r)
        assert arc.length == pytest.approx(np.mean(lines), rel=1e-12)
        assert arc.length != pytest.approx(np.sum(lines))         # eq. 3's sum is a typo
        assert arc.kappa == pytest.approx(ref.kappa, rel=1e-10)
        assert np.angle(np.exp(1j * (arc.phi - ref.phi - np.pi))) == pytest.approx(0, abs=1e-10)


def test_strains_batch_shape():
    desc = load_robot('fish_3segment')
    batch = np.zeros((5, 3, 3))
    batch[..., 2] = 0.085
    assert wire_strains(desc, batch).shape == (5, 6)


@pytest.mark.parametrize('bad, match', [
    ([0.0, 0.0], 'has 3 wires'),
    ([np.nan, 0.0, 0.0], 'finite'),
    ([-1.5, 0.0, 0.0], '> -1'),
])
def test_bad_strains_raise(bad, match):
    with pytest.raises(ConfigurationError, match=match):
        arcs_from_strains(load_robot('goergen_3wire'), bad)


def test_unachievable_strains_raise():
    desc = load_robot('fish_3segment')
    eps = np.zeros(6)
    eps[0] = -0.9                                                  # 90 % shorter: impossible
    with pytest.raises(InconsistentStrainsError, match='s1'):
        arcs_from_strains(desc, eps)
