"""Message conversion of the kinematics node (sma_kinematics.messages), without DDS."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from builtin_interfaces.msg import Time

from sma_kinematics.arc import Arc
from sma_kinematics.messages import (InputRejected, PathBuffer, PoseBuffer, SectionsBuffer,
                                     WireStrainDecoder, poses_from_transforms,
                                     quaternion_from_matrix,
                                     quaternions_from_matrices, section_joint_names)
from sma_description import load_robot
from sma_kinematics.transforms import robot_transforms, sample_backbone

IDS = ('w1', 'w2', 'w3')


def _canonical(q: np.ndarray) -> np.ndarray:
    return np.where(q[..., 3:4] < 0.0, -q, q)


def test_quaternions_match_scipy_for_random_rotations() -> None:
    rot = Rotation.random(500, random_state=7)
    got = quaternions_from_matrices(rot.as_matrix())
    np.testing.assert_allclose(got, _canonical(rot.as_quat()), rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-15)
    assert np.all(got[:, 3] >= 0.0)


@pytest.mark.parametrize('axis', [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, 1, 1)],
                         ids=['x', 'y', 'z', 'xy', 'xyz'])
def test_quaternions_of_half_turns_use_the_stable_pivot(axis) -> None:
    # A half turn has trace -1: the w pivot is zero and another pivot must be taken.
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    rot = Rotation.from_rotvec(math.pi * a)
    q = quaternions_from_matrices(rot.as_matrix())
    np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), rot.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(abs(q[3]), 0.0, atol=1e-12)


def test_single_matrix_quaternion_equals_the_vectorised_one() -> None:
    rots = Rotation.random(300, random_state=3).as_matrix()
    half_turns = Rotation.from_rotvec(math.pi * np.eye(3)).as_matrix()
    for r in np.concatenate([rots, half_turns, np.eye(3)[None]]):
        np.testing.assert_allclose(quaternion_from_matrix(r), quaternions_from_matrices(r),
                                   rtol=0.0, atol=1e-15)


def test_quaternions_keep_leading_shape_and_reject_bad_shape() -> None:
    rots = Rotation.random(6, random_state=1).as_matrix().reshape(2, 3, 3, 3)
    assert quaternions_from_matrices(rots).shape == (2, 3, 4)
    with pytest.raises(ValueError, match=r'\(\.\.\., 3, 3\)'):
        quaternions_from_matrices(np.eye(4))


def test_poses_from_transforms_splits_translation_and_rotation() -> None:
    t = np.eye(4)
    t[:3, :3] = Rotation.from_euler('zyx', [0.3, -0.2, 1.1]).as_matrix()
    t[:3, 3] = (0.01, -0.02, 0.1)
    before = t.copy()
    p, q = poses_from_transforms(t)
    np.testing.assert_array_equal(p, [0.01, -0.02, 0.1])
    np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), t[:3, :3], atol=1e-12)
    np.testing.assert_array_equal(t, before)   # input untouched


def test_decoder_passes_description_order_through() -> None:
    dec = WireStrainDecoder(IDS)
    np.testing.assert_array_equal(dec.decode(list(IDS), [0.01, 0.02, 0.03]), [0.01, 0.02, 0.03])


def test_decoder_reorders_names_into_description_order() -> None:
    dec = WireStrainDecoder(IDS)
    positions = [0.3, 0.1, 0.2]
    out = dec.decode(['w3', 'w1', 'w2'], positions)
    np.testing.assert_array_equal(out, [0.1, 0.2, 0.3])
    assert positions == [0.3, 0.1, 0.2]
    # Second call with the same order takes the cached permutation: same answer.
    np.testing.assert_array_equal(dec.decode(['w3', 'w1', 'w2'], [3.0, 1.0, 2.0]), [1, 2, 3])


@pytest.mark.parametrize('names, positions, reason, quoted', [
    (['w1', 'w2', 'w9'], [0.0, 0.0, 0.0], 'unknown_names', "'w9'"),
    (['w1', 'w2'], [0.0, 0.0], 'missing_names', "'w3'"),
    (['w1', 'w2', 'w2', 'w3'], [0.0] * 4, 'duplicate_names', "'w2'"),
    (['w1', 'w2', 'w3'], [0.0, 0.0], 'wrong_length', '2 positions'),
    ([], [], 'missing_names', "'w1'"),
    (['w1', 'w2', 'w3'], [0.0, -math.inf, 0.0], 'non_finite', "'w2'"),
    (['w3', 'w1', 'w2'], [math.inf, 0.0, 0.0], 'non_finite', "'w3'"),
], ids=['unknown', 'missing', 'duplicate', 'length', 'empty', '-inf', 'inf-reordered'])
def test_decoder_rejects_bad_input_with_reason(names, positions, reason, quoted) -> None:
    with pytest.raises(InputRejected, match=quoted) as info:
        WireStrainDecoder(IDS).decode(names, positions)
    assert info.value.reason == reason
    assert isinstance(info.value, ValueError)


def test_decoder_passes_an_unmeasured_wire_through_as_nan() -> None:
    strains = WireStrainDecoder(IDS).decode(['w3', 'w1', 'w2'], [0.3, math.nan, 0.2])
    np.testing.assert_array_equal(strains, [math.nan, 0.2, 0.3])


def test_sections_buffer_names_and_values() -> None:
    assert section_joint_names(['s1', 's2']) == ['s1/kappa', 's1/phi', 's1/length',
                                                 's2/kappa', 's2/phi', 's2/length']
    buf = SectionsBuffer(['s1', 's2'])
    stamp = Time(sec=5, nanosec=7)
    msg = buf.fill(stamp, [Arc(1.5, 0.25, 0.1), Arc(-2.0, 0.0, 0.085)])
    assert msg.header.stamp == stamp
    np.testing.assert_array_equal(list(msg.position), [1.5, 0.25, 0.1, -2.0, 0.0, 0.085])
    assert list(msg.velocity) == [] and list(msg.effort) == []


def test_pose_and_path_buffers_match_transforms() -> None:
    d = load_robot('atbr_tendril')
    arcs = [Arc(60.0, 0.3, 6.5e-3), Arc(40.0, 2.0, 6.6e-3), Arc(25.0, -2.5, 6.7e-3),
            Arc(80.0, -1.0, 6.3e-3), Arc(30.0, 1.0, 6.6e-3)]
    tips = robot_transforms(d, arcs)
    frames = sample_backbone(d, arcs, 4)
    stamp = Time(sec=1, nanosec=2)
    pose = PoseBuffer('base_link').fill(stamp, tips[-1])
    assert pose.header.frame_id == 'base_link' and pose.header.stamp == stamp
    p = pose.pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], tips[-1][:3, 3], atol=1e-15)
    path = PathBuffer('base_link', len(frames)).fill(stamp, frames)
    assert len(path.poses) == len(frames) == 1 + 5 * 4 + 5
    for ps, f in zip(path.poses, frames):
        o = ps.pose.orientation
        np.testing.assert_allclose(Rotation.from_quat([o.x, o.y, o.z, o.w]).as_matrix(),
                                   f[:3, :3], atol=1e-12)
        assert ps.header.frame_id == 'base_link'
    last = path.poses[-1].pose.position
    np.testing.assert_allclose([last.x, last.y, last.z], tips[-1][:3, 3], atol=1e-15)
    with pytest.raises(ValueError, match='expected 26 transforms, got 3'):
        PathBuffer('base_link', 26).fill(stamp, frames[:3])


def test_conversion_modules_do_not_import_rclpy() -> None:
    code = ('import sys, sma_kinematics.messages, sma_kinematics.markers; '
            "print([m for m in sys.modules if m.split('.')[0] == 'rclpy'])")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60, check=True).stdout.strip()
    assert out == '[]'
