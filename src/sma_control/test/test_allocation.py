"""Tests of wire allocation: pair side selection, pulling wires, the ε_T clamp and limiter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sma_control.allocation import (PairAllocator, clamp_section, max_kappa,
                                    passive_limit_factor, pulling_wires, target_strains)
from sma_kinematics.arc import Arc
from sma_description import load_robot

GOERGEN = load_robot('goergen_3wire')
L = GOERGEN.sections[0].length


def test_pair_switches_sides_only_beyond_the_deadband():
    pair = PairAllocator(deadband=0.2)
    assert pair.update(1.0) == 1
    assert pair.update(-0.1) == 1          # inside the deadband: no switch
    assert pair.update(0.15) == 1
    assert pair.update(-0.3) == -1
    assert pair.update(0.1) == -1
    assert pair.update(0.25) == 1


@pytest.mark.parametrize('phi_deg, expected', [(0.0, {'w1'}), (60.0, {'w1', 'w2'}),
                                               (180.0, {'w2', 'w3'}), (240.0, {'w3'})],
                         ids=['towards-w1', 'between-w1-w2', 'away-from-w1', 'towards-w3'])
def test_the_wires_that_must_shorten_pull(phi_deg, expected):
    arcs = [Arc(math.radians(15.0) / L, math.radians(phi_deg), L)]
    pull = pulling_wires(GOERGEN, arcs)
    assert {w for w, p in zip(GOERGEN.wire_ids, pull) if p} == expected


def test_clamp_keeps_every_passive_wire_below_eps_t_minus_margin():
    # Goergen Fig. 19: pulling two wires equally stretches the third beyond eps_T = 4 % at
    # about 23 deg; the clamp must stop short of that
    hi, lo = 0.04 - 0.003, 0.0025
    kappa, phi, clamped = clamp_section(GOERGEN, 0, math.radians(40.0) / L, math.pi, hi, lo)
    assert clamped
    eps = target_strains(GOERGEN, [Arc(kappa, phi, L)])
    assert eps.max() == pytest.approx(hi, abs=1e-6) or eps.min() == pytest.approx(lo, abs=1e-6)
    assert np.all(eps <= hi + 1e-9) and np.all(eps >= lo - 1e-9)
    assert math.degrees(kappa * L) < 23.0
    # a small target is untouched
    assert clamp_section(GOERGEN, 0, math.radians(5.0) / L, 0.3, hi, lo) == \
        pytest.approx((math.radians(5.0) / L, 0.3, False))


def test_max_kappa_is_the_boundary_of_the_strain_window():
    k = max_kappa(GOERGEN, 0, 0.0, 0.037, 0.0025)
    inside = target_strains(GOERGEN, [Arc(0.999 * k, 0.0, L)])
    outside = target_strains(GOERGEN, [Arc(1.001 * k, 0.0, L)])
    assert inside.min() >= 0.0025 and inside.max() <= 0.037
    assert outside.min() < 0.0025 or outside.max() > 0.037


@pytest.mark.parametrize('robot', ['goergen_3wire', 'atbr_tendril'])
def test_max_kappa_is_the_window_edge_to_1e12_inside_it_in_every_direction(robot):
    """Against an independent derivation: the strains of all wires on a dense κ grid (one
    vectorised ``wire_strains`` call), the edge located between the last grid point inside
    and the first outside, then checked at ±2e-12 of 180°; the answer is always inside."""
    d = load_robot(robot)
    hi_strain, lo_strain = 0.037, 0.0025
    for i, sec in enumerate(d.sections):
        full = math.pi / sec.length
        grid = np.linspace(0.0, full, 4001)
        for phi in np.radians([0.0, 37.0, 90.0, 155.0, 210.0, 300.0]):
            if sec.planar and phi != 0.0:
                continue
            k = max_kappa(d, i, float(phi), hi_strain, lo_strain)
            arcs = np.zeros((grid.size, len(d.sections), 3))
            arcs[:, :, 2] = [s.length for s in d.sections]
            arcs[:, i, 0], arcs[:, i, 1] = grid, phi
            eps = target_strains(d, arcs)[:, [j for j, w in enumerate(d.wires)
                                              if w.section == sec.id]]
            ok = np.all((eps <= hi_strain) & (eps >= lo_strain), axis=1)
            if not ok[0]:
                assert k == 0.0
                continue
            last = int(np.argmin(ok)) - 1 if not ok.all() else grid.size - 1
            assert grid[last] <= k <= (grid[last + 1] if last + 1 < grid.size else full)

            def inside(kappa):
                arc = [Arc(0.0, 0.0, s.length) for s in d.sections]
                arc[i] = Arc(kappa, float(phi), sec.length)
                e = target_strains(d, arc)[[j for j, w in enumerate(d.wires)
                                            if w.section == sec.id]]
                return bool(np.all(e <= hi_strain) and np.all(e >= lo_strain))

            assert inside(k)
            assert k == full or not inside(k + 2e-12 * full)
            # the same question again is answered alike (the cached path)
            assert max_kappa(d, i, float(phi), hi_strain, lo_strain) == k


def test_negative_kappa_of_a_spatial_section_is_a_half_turn_of_phi():
    k, phi, _ = clamp_section(GOERGEN, 0, -1.0, 0.0, 0.037, 0.0025)
    assert k == pytest.approx(1.0) and math.cos(phi) == pytest.approx(-1.0)


def test_passive_limit_factor():
    assert passive_limit_factor(0.030, 0.04, 0.003) == 1.0
    assert passive_limit_factor(0.0385, 0.04, 0.003) == pytest.approx(0.5)
    assert passive_limit_factor(0.041, 0.04, 0.003) == 0.0
    assert passive_limit_factor(math.nan, 0.04, 0.003) == 1.0
