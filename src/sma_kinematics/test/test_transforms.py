"""Tests of the constant-curvature transforms against independent derivations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from sma_kinematics.arc import Arc
from sma_kinematics.errors import ConfigurationError
from sma_description import SHIPPED_ROBOTS, load_robot
from sma_kinematics.transforms import (arc_transform, robot_transforms, sample_backbone,
                                       straight_transform, tip_transform)


def twist_hat(kappa: float, phi: float) -> np.ndarray:
    """se(3) matrix of the unit-speed body twist of an arc: v = e_z, w = kappa(-sin, cos, 0)."""
    w = kappa * np.array([-np.sin(phi), np.cos(phi), 0.0])
    xi = np.zeros((4, 4))
    xi[:3, :3] = [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]]
    xi[:3, 3] = [0.0, 0.0, 1.0]
    return xi


def poe(kappa: float, phi: float, length: float) -> np.ndarray:
    return expm(length * twist_hat(kappa, phi))


def random_arcs(rng, n):
    kappa = rng.uniform(-40.0, 40.0, n)
    kappa[: n // 4] = rng.choice([-1.0, 1.0], n // 4) * 10.0 ** rng.uniform(-12, -6, n // 4)
    return kappa, rng.uniform(-np.pi, np.pi, n), rng.uniform(0.0, 0.12, n)


def test_arc_transform_matches_product_of_exponentials():
    rng = np.random.default_rng(1)
    k, p, ln = random_arcs(rng, 200)
    t = arc_transform(k, p, ln)
    for i in range(len(k)):
        np.testing.assert_allclose(t[i], poe(k[i], p[i], ln[i]), rtol=0, atol=1e-12)


def test_rotations_are_orthonormal_for_any_curvature():
    rng = np.random.default_rng(2)
    k, p, ln = random_arcs(rng, 5000)
    r = arc_transform(k, p, ln)[:, :3, :3]
    eye = np.broadcast_to(np.eye(3), r.shape)
    np.testing.assert_allclose(np.swapaxes(r, -1, -2) @ r, eye, rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, rtol=0, atol=1e-14)


def test_quarter_circle_tip_position():
    length = 0.1
    t = arc_transform(np.pi / 2 / length, 0.0, length)
    radius = length / (np.pi / 2)
    np.testing.assert_allclose(t[:3, 3], [radius, 0.0, radius], atol=1e-15)
    np.testing.assert_allclose(t[:3, 2], [1.0, 0.0, 0.0], atol=1e-15)   # tangent along +x


def test_bending_direction_follows_phi():
    t = arc_transform(5.0, np.radians(120.0), 0.1)
    direction = np.arctan2(t[1, 3], t[0, 3])
    assert direction == pytest.approx(np.radians(120.0), abs=1e-12)


def test_continuous_and_smooth_across_zero_curvature():
    length, phi = 0.1, 0.7
    ks = np.linspace(-1e-6, 1e-6, 2001)
    t = arc_transform(ks, phi, length)
    # Second-order Taylor expansion in kappa, derived independently.
    x = ks * length ** 2 / 2
    expect = np.stack([np.cos(phi) * x, np.sin(phi) * x, length - ks ** 2 * length ** 3 / 6], -1)
    np.testing.assert_allclose(t[:, :2, 3], expect[:, :2], rtol=1e-12, atol=1e-30)
    np.testing.assert_allclose(t[:, 2, 3], expect[:, 2], rtol=0, atol=2e-17)
    assert np.all(np.isfinite(t))
    np.testing.assert_array_equal(arc_transform(0.0, phi, length), straight_transform(length))
    # Monotone, linear x(kappa) through zero: no jump at kappa = 0.
    assert np.all(np.diff(t[:, 0, 3]) > 0)


def test_broadcasting_and_inputs_not_mutated():
    k = np.array([[0.0, 1.0, 2.0]])
    p = np.array([[0.1], [0.2]])
    k0, p0 = k.copy(), p.copy()
    t = arc_transform(k, p, 0.05)
    assert t.shape == (2, 3, 4, 4)
    np.testing.assert_array_equal(k, k0)
    np.testing.assert_array_equal(p, p0)
    np.testing.assert_allclose(t[1, 2], poe(2.0, 0.2, 0.05), atol=1e-12)


@pytest.mark.parametrize('bad', [np.nan, np.inf])
def test_non_finite_parameters_raise(bad):
    with pytest.raises(ConfigurationError, match='finite'):
        arc_transform(bad, 0.0, 0.1)


def test_negative_length_raises():
    with pytest.raises(ConfigurationError, match='length'):
        arc_transform(1.0, 0.0, -0.1)


def test_atbr_printed_matrix_has_a_typo_in_entry_1_2():
    """ATBR eq. 1 as printed is not a rotation; with sin(kappa) -> sin(phi) it equals ours."""
    k, phi, ln = 20.0, 0.4, 0.05
    c, s = np.cos(k * ln), np.sin(k * ln)
    cp, sp = np.cos(phi), np.sin(phi)

    def printed(entry01):
        return np.array([
            [c * cp ** 2 + sp ** 2, entry01, s * cp, -(cp * (c - 1)) / k],
            [c * cp * sp - cp * sp, cp ** 2 + c * sp ** 2, s * sp, -(sp * (c - 1)) / k],
            [-s * cp, -s * sp, c, s / k],
            [0, 0, 0, 1]])

    as_printed = printed(c * cp * sp - cp * np.sin(k))
    r = as_printed[:3, :3]
    assert np.abs(r.T @ r - np.eye(3)).max() > 1e-2
    np.testing.assert_allclose(printed(c * cp * sp - cp * sp), arc_transform(k, phi, ln),
                               atol=1e-14)


@pytest.mark.parametrize('robot', SHIPPED_ROBOTS)
def test_composition_matches_product_of_exponentials(robot):
    desc = load_robot(robot)
    rng = np.random.default_rng(3)
    for _ in range(20):
        arcs = [Arc(rng.uniform(-30, 30), rng.uniform(-np.pi, np.pi), s.length)
                for s in desc.sections]
        expect = np.eye(4)
        tips = []
        for sec, a in zip(desc.sections, arcs):
            expect = expect @ expm(sec.straight_before * twist_hat(0.0, 0.0)) @ poe(*a)
            tips.append(expect)
        np.testing.assert_allclose(robot_transforms(desc, arcs), np.stack(tips), atol=1e-12)
        np.testing.assert_allclose(tip_transform(desc, arcs), expect, atol=1e-12)


def test_straight_tendril_length_is_sum_of_turns():
    desc = load_robot('atbr_tendril')
    arcs = [Arc(0.0, 0.0, s.length) for s in desc.sections]
    total = sum(s.length + s.straight_before for s in desc.sections)
    np.testing.assert_allclose(tip_transform(desc, arcs)[:3, 3], [0, 0, total], atol=1e-15)


def test_straight_segment_is_applied_before_the_arc():
    desc = load_robot('atbr_tendril')
    arcs = [Arc(0.0, 0.0, s.length) for s in desc.sections]
    arcs[0] = Arc(100.0, 0.0, desc.sections[0].length)
    t1 = robot_transforms(desc, arcs)[0]
    sec = desc.sections[0]
    expect = straight_transform(sec.straight_before) @ arc_transform(100.0, 0.0, sec.length)
    np.testing.assert_allclose(t1, expect, atol=1e-15)


def test_batched_robot_transforms_match_single():
    desc = load_robot('fish_3segment')
    rng = np.random.default_rng(4)
    batch = np.stack([rng.uniform(-20, 20, (7, 3)), np.zeros((7, 3)),
                      np.full((7, 3), 0.085)], axis=-1)
    out = robot_transforms(desc, batch)
    assert out.shape == (7, 3, 4, 4)
    for i in range(7):
        np.testing.assert_allclose(out[i], robot_transforms(desc, batch[i]), atol=1e-15)


def test_wrong_number_of_arcs_raises():
    desc = load_robot('fish_3segment')
    with pytest.raises(ConfigurationError, match='3 sections'):
        robot_transforms(desc, [Arc(0.0, 0.0, 0.085)])


def test_sample_backbone_points_lie_on_the_arcs():
    desc = load_robot('goergen_3wire')
    arcs = [Arc(8.0, 0.3, 0.1)]
    poses = sample_backbone(desc, arcs, 10)
    assert poses.shape == (11, 4, 4)
    np.testing.assert_array_equal(poses[0], np.eye(4))
    np.testing.assert_allclose(poses[-1], tip_transform(desc, arcs), atol=1e-15)
    # Distance of every point from the centre of curvature equals the radius.
    centre = np.array([np.cos(0.3), np.sin(0.3), 0.0]) / 8.0
    np.testing.assert_allclose(np.linalg.norm(poses[:, :3, 3] - centre, axis=1), 1 / 8.0,
                               atol=1e-15)


def test_sample_backbone_includes_straight_segments():
    desc = load_robot('atbr_tendril')
    arcs = [Arc(50.0, 1.0, s.length) for s in desc.sections]
    poses = sample_backbone(desc, arcs, 4)
    assert poses.shape == (1 + 5 * 4 + 5, 4, 4)
    np.testing.assert_allclose(poses[1][:3, 3], [0, 0, desc.sections[0].straight_before])
    with pytest.raises(ConfigurationError, match='samples_per_section'):
        sample_backbone(desc, arcs, 0)
