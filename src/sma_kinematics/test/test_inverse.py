"""Inverse kinematics: Jacobian, closed form, damped least squares with limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sma_kinematics.arc import Arc
from sma_kinematics.errors import UnreachableError
from sma_kinematics.inverse import (default_limits, from_joints, position_jacobian,
                                    single_section_ik, solve_ik, to_joints)
from sma_description import load_robot, parse_robot_description
from sma_kinematics.transforms import arc_transform, tip_transform


def spatial_robot(n: int, total: float = 0.1):
    secs = [{'id': f's{i + 1}', 'kind': 'spatial', 'length': total / n, 'spacers': 11,
             'backbone': {'shape': 'rod', 'diameter': 0.8e-3, 'modulus': 90e9}}
            for i in range(n)]
    wires = [{'id': f's{i + 1}_w{j}', 'section': f's{i + 1}', 'angle_deg': 120.0 * j,
              'offset': 4e-3, 'length': total / n, 'diameter': 150e-6, 'max_current': 0.5}
             for i in range(n) for j in range(3)]
    return parse_robot_description({'id': f'spatial_{n}', 'sections': secs, 'wires': wires})


def random_reachable_targets(desc, limits, rng, count):
    targets = []
    for _ in range(count):
        arcs = []
        for j, sec in enumerate(desc.sections):
            k = math.sqrt(rng.uniform()) * limits.kappa_max[j]
            ln = rng.uniform(limits.length_min[j], limits.length_max[j])
            if sec.planar:
                arcs.append(Arc(rng.choice([-1, 1]) * k, 0.0, ln))
            else:
                arcs.append(Arc(k, rng.uniform(-math.pi, math.pi), ln))
        targets.append(tip_transform(desc, arcs)[:3, 3])
    return targets


def test_jacobian_of_one_arc_matches_analytic_derivative():
    desc = spatial_robot(1)
    k, phi, ln = 7.0, 0.6, 0.1
    jac = position_jacobian(desc, [Arc(k, phi, ln)])
    # Analytic: p = (c (1 - cos kl)/k, s (1 - cos kl)/k, sin(kl)/k), kx = k c, ky = k s.
    dp_dk = np.array([math.cos(phi) * (ln * math.sin(k * ln) / k - (1 - math.cos(k * ln)) / k**2),
                      math.sin(phi) * (ln * math.sin(k * ln) / k - (1 - math.cos(k * ln)) / k**2),
                      ln * math.cos(k * ln) / k - math.sin(k * ln) / k ** 2])
    r = (1 - math.cos(k * ln)) / k
    dp_dphi = np.array([-math.sin(phi) * r, math.cos(phi) * r, 0.0])
    # Chain rule to (kx, ky): d/dkx = cos(phi) d/dk - sin(phi)/k d/dphi, etc.
    expect = np.stack([math.cos(phi) * dp_dk - math.sin(phi) / k * dp_dphi,
                       math.sin(phi) * dp_dk + math.cos(phi) / k * dp_dphi], axis=1)
    np.testing.assert_allclose(jac, expect, rtol=1e-7, atol=1e-12)


def test_jacobian_matches_richardson_differences_multi_section():
    desc = load_robot('atbr_tendril')
    rng = np.random.default_rng(9)
    arcs = [Arc(rng.uniform(0, 60), rng.uniform(-3, 3), s.length * 0.9) for s in desc.sections]
    lim = default_limits(desc)
    q = to_joints(desc, arcs, lim)
    jac = position_jacobian(desc, arcs, lim)

    def tip(qq):
        return tip_transform(desc, from_joints(desc, qq, lim))[:3, 3]

    for i in range(len(q)):
        h = 1e-4 * max(abs(q[i]), 1e-3)
        e = np.zeros_like(q)
        e[i] = h
        d1 = (tip(q + e) - tip(q - e)) / (2 * h)
        d2 = (tip(q + 2 * e) - tip(q - 2 * e)) / (4 * h)
        np.testing.assert_allclose(jac[:, i], (4 * d1 - d2) / 3, rtol=1e-6, atol=1e-10)


def test_closed_form_single_section_round_trip():
    rng = np.random.default_rng(10)
    for _ in range(500):
        arc = Arc(rng.uniform(1e-9, 30), rng.uniform(-math.pi, math.pi), rng.uniform(0.01, 0.2))
        if arc.kappa * arc.length >= 2 * math.pi * 0.99:
            continue
        got = single_section_ik(arc_transform(*arc)[:3, 3])
        assert got.kappa == pytest.approx(arc.kappa, rel=1e-9, abs=1e-9)
        assert got.length == pytest.approx(arc.length, rel=1e-9)
        if arc.kappa > 1e-6:
            assert math.remainder(got.phi - arc.phi, 2 * math.pi) == pytest.approx(0, abs=1e-9)


def test_closed_form_straight_target():
    got = single_section_ik([0.0, 0.0, 0.1])
    assert got == Arc(0.0, 0.0, pytest.approx(0.1))


@pytest.mark.parametrize('n', [1, 2, 3])
def test_dls_success_rate_on_reachable_targets(n):
    desc = spatial_robot(n)
    lim = default_limits(desc, max_bend=math.pi / 2)
    rng = np.random.default_rng(11)
    targets = random_reachable_targets(desc, lim, rng, 100)
    ok = 0
    for t in targets:
        try:
            res = solve_ik(desc, t, limits=lim, tolerance=1e-6)
        except UnreachableError:
            continue
        ok += 1
        reached = tip_transform(desc, res.arcs)[:3, 3]
        assert np.linalg.norm(reached - t) <= 1e-6
        for j, a in enumerate(res.arcs):
            assert abs(a.kappa) <= lim.kappa_max[j] * (1 + 1e-12)
    assert ok >= 99


@pytest.mark.parametrize('robot', ['fish_3segment', 'atbr_tendril'])
def test_dls_on_shipped_multi_section_robots(robot):
    desc = load_robot(robot)
    lim = default_limits(desc, max_bend=math.radians(60))
    rng = np.random.default_rng(12)
    targets = random_reachable_targets(desc, lim, rng, 30)
    ok = 0
    for t in targets:
        try:
            res = solve_ik(desc, t, limits=lim)
        except UnreachableError:
            continue
        ok += 1
        assert res.residual <= 1e-6
        for j, a in enumerate(res.arcs):
            assert lim.length_min[j] - 1e-15 <= a.length <= lim.length_max[j] + 1e-15
    assert ok >= 29


def test_target_beyond_length_is_unreachable():
    with pytest.raises(UnreachableError, match='farther'):
        solve_ik(spatial_robot(2), [0.0, 0.0, 0.2])


def test_target_beyond_curvature_limit_is_unreachable():
    desc = spatial_robot(1)
    lim = default_limits(desc, max_bend=math.radians(30))
    far_bent = tip_transform(desc, [Arc(math.radians(60) / 0.1, 0.0, 0.1)])[:3, 3]
    with pytest.raises(UnreachableError, match='best residual'):
        solve_ik(desc, far_bent, limits=lim)


def test_inextensible_section_cannot_reach_inside_its_arc_surface():
    desc = spatial_robot(1)
    with pytest.raises(UnreachableError):
        solve_ik(desc, [0.0, 0.0, 0.05])


def test_planar_robot_rejects_off_plane_targets():
    with pytest.raises(UnreachableError, match='x-z plane'):
        solve_ik(load_robot('fish_3segment'), [0.01, 0.02, 0.2])
