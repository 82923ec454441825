"""Workspace sampling and the ATBR Fig. 4 comparison (more sections -> bigger workspace)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sma_kinematics.arc import Arc
from sma_kinematics.errors import ConfigurationError
from sma_kinematics.inverse import JointLimits, solve_ik
from sma_description import load_robot
from sma_kinematics.transforms import tip_transform
from sma_kinematics.workspace import (compare_section_counts, hull_volume, reachable_volume,
                                      sample_workspace, spatial_robot, voxel_volume)


@pytest.fixture(scope='module')
def comparison():
    return compare_section_counts((1, 2, 3), n_samples=30000, voxel=3e-3, seed=1)


def test_more_sections_reach_a_bigger_volume(comparison):
    v = {n: comparison[n]['voxel_volume'] for n in (1, 2, 3)}
    assert v[2] > 1.1 * v[1]
    assert v[3] > 1.1 * v[1]
    assert comparison[3]['hull_volume'] > comparison[1]['hull_volume']


def test_single_section_workspace_is_a_surface(comparison):
    """One inextensible arc has 2 DOF: its voxel count scales with the voxel edge (area),
    whereas two sections fill a volume."""
    pts1, pts2 = comparison[1]['points'], comparison[2]['points']
    ratio1 = voxel_volume(pts1, 1.5e-3) / voxel_volume(pts1, 3e-3)
    ratio2 = voxel_volume(pts2, 1.5e-3) / voxel_volume(pts2, 3e-3)
    assert ratio1 < 0.6
    assert ratio2 > ratio1


def test_points_respect_length_and_curvature_limits(comparison):
    for n in (1, 2, 3):
        pts = comparison[n]['points']
        assert np.all(np.linalg.norm(pts, axis=1) <= 0.1 + 1e-12)
        # Same max bend everywhere: no tip below the base plane for kappa_max L = 1.5 rad.
        assert np.all(pts[:, 2] > 0.0)


def test_single_section_points_are_reachable_by_three_sections():
    one, three = spatial_robot(1), spatial_robot(3)
    rng = np.random.default_rng(2)
    lim = JointLimits(np.full(3, 15.0), np.full(3, 0.1 / 3), np.full(3, 0.1 / 3))
    for _ in range(10):
        arc = Arc(15.0 * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi), 0.1)
        target = tip_transform(one, [arc])[:3, 3]
        assert solve_ik(three, target, limits=lim).residual <= 1e-6


def test_planar_robot_samples_stay_in_plane():
    pts = sample_workspace(load_robot('fish_3segment'), 2000, seed=3)
    assert pts.shape == (2000, 3)
    np.testing.assert_array_equal(pts[:, 1], 0.0)


def test_voxel_volume_counts_occupied_cells():
    pts = np.array([[0.0005, 0.0005, 0.0005], [0.0006, 0.0004, 0.0001], [0.0025, 0.0, 0.0]])
    assert voxel_volume(pts, 1e-3) == pytest.approx(2e-9)
    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    assert hull_volume(cube) == pytest.approx(1.0)
    with pytest.raises(ConfigurationError):
        voxel_volume(pts, 0.0)
    with pytest.raises(ConfigurationError):
        sample_workspace(spatial_robot(1), 0)


def test_reachable_volume_is_zero_for_one_arc_and_positive_for_three():
    """One inextensible arc reaches only a surface; three sections reach a volume."""
    one, three = spatial_robot(1), spatial_robot(3)
    lim1 = JointLimits(np.full(1, 15.0), np.full(1, 0.1), np.full(1, 0.1))
    lim3 = JointLimits(np.full(3, 15.0), np.full(3, 0.1 / 3), np.full(3, 0.1 / 3))
    v1, e1 = reachable_volume(one, 40, limits=lim1, seed=4)
    v3, e3 = reachable_volume(three, 150, limits=lim3, seed=4)
    assert v1 == 0.0 and e1 == 0.0
    assert v3 > 2 * e3 > 0.0
