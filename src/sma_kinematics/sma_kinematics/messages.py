"""Conversions between the kinematics node's messages and numpy arrays.

Pure functions and small reusable message buffers: nothing here imports rclpy or reads a clock,
so the conversions are tested at full speed without DDS. The buffers keep one message object
each and overwrite its fields in place, which is several times cheaper than building a new
message per input (the node publishes at the controller's rate, up to 1 kHz).

Conventions: quaternions are ``(x, y, z, w)`` as in ``geometry_msgs/Quaternion``, normalised,
with ``w >= 0``; transforms are ``(..., 4, 4)`` homogeneous matrices in metres.
"""

from __future__ import annotations

import array
import math
from typing import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from sensor_msgs.msg import JointState

#: Why an input message was dropped; the keys of the node's diagnostic counters.
REJECT_REASONS = ('missing_names', 'unknown_names', 'duplicate_names', 'wrong_length',
                  'non_finite', 'inconsistent')

#: The three configuration entries published per section, in order, with their units.
SECTION_FIELDS = (('kappa', '1/m'), ('phi', 'rad'), ('length', 'm'))


class InputRejected(ValueError):
    """An input message cannot be used; ``reason`` is one of :data:`REJECT_REASONS`."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


# --- geometry -------------------------------------------------------------------------------

def quaternions_from_matrices(rotations: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternions of rotation matrices (Shepperd's method, vectorised).

    Parameters
    ----------
    rotations : array_like, shape (..., 3, 3)
        Proper rotation matrices (orthonormal, det = +1).

    Returns
    -------
    NDArray, shape (..., 4)
        ``(x, y, z, w)``, normalised, with ``w >= 0`` (the one of ``q`` and ``-q`` whose scalar
        part is not negative, so equal rotations give equal quaternions).
    """
    r = np.asarray(rotations, dtype=float)
    if r.shape[-2:] != (3, 3):
        raise ValueError(f'rotations must have shape (..., 3, 3), got {r.shape!r}')
    r00, r01, r02 = r[..., 0, 0], r[..., 0, 1], r[..., 0, 2]
    r10, r11, r12 = r[..., 1, 0], r[..., 1, 1], r[..., 1, 2]
    r20, r21, r22 = r[..., 2, 0], r[..., 2, 1], r[..., 2, 2]
    # Four candidate solutions, each well conditioned when its pivot is the largest of
    # (trace, r00, r11, r22); each row is 4 * pivot * (x, y, z, w).
    cand = np.stack([
        np.stack([r21 - r12, r02 - r20, r10 - r01, 1.0 + r00 + r11 + r22], axis=-1),
        np.stack([1.0 + r00 - r11 - r22, r01 + r10, r02 + r20, r21 - r12], axis=-1),
        np.stack([r01 + r10, 1.0 - r00 + r11 - r22, r12 + r21, r02 - r20], axis=-1),
        np.stack([r02 + r20, r12 + r21, 1.0 - r00 - r11 + r22, r10 - r01], axis=-1),
    ], axis=-2)
    pivot = np.argmax(np.stack([r00 + r11 + r22, r00, r11, r22], axis=-1), axis=-1)
    q = np.take_along_axis(cand, pivot[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0.0, -q, q)


def quaternion_from_matrix(rotation: NDArray[np.float64]) -> tuple[float, float, float, float]:
    """One rotation matrix's quaternion ``(x, y, z, w)``, as :func:`quaternions_from_matrices`.

    Plain-float Shepperd method: for a single matrix about twenty times faster than the
    vectorised form (which pays numpy's per-call overhead), so the tip pose costs microseconds.
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation[:3, :3].tolist()
    trace = r00 + r11 + r22
    pivot = max(trace, r00, r11, r22)
    if pivot == trace:
        q = (r21 - r12, r02 - r20, r10 - r01, 1.0 + trace)
    elif pivot == r00:
        q = (1.0 + r00 - r11 - r22, r01 + r10, r02 + r20, r21 - r12)
    elif pivot == r11:
        q = (r01 + r10, 1.0 - r00 + r11 - r22, r12 + r21, r02 - r20)
    else:
        q = (r02 + r20, r12 + r21, 1.0 - r00 - r11 + r22, r10 - r01)
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if q[3] < 0.0:
        norm = -norm
    return q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm


def poses_from_transforms(transforms: ArrayLike) -> tuple[NDArray[np.float64],
                                                          NDArray[np.float64]]:
    """Positions [m] and quaternions of homogeneous transforms.

    Parameters
    ----------
    transforms : array_like, shape (..., 4, 4)

    Returns
    -------
    positions : NDArray, shape (..., 3)
        Translation [m].
    quaternions : NDArray, shape (..., 4)
        ``(x, y, z, w)`` as :func:`quaternions_from_matrices`.
    """
    t = np.asarray(transforms, dtype=float)
    if t.shape[-2:] != (4, 4):
        raise ValueError(f'transforms must have shape (..., 4, 4), got {t.shape!r}')
    return t[..., :3, 3].copy(), quaternions_from_matrices(t[..., :3, :3])


# --- input ----------------------------------------------------------------------------------

class WireStrainDecoder:
    """Turns a ``wire_strain`` JointState's (name, position) into strains in description order.

    Names may come in any order (the last permutation is cached); every wire of the
    description must appear exactly once and no other name may appear.

    Parameters
    ----------
    wire_ids : sequence of str
        Channel ids in description order.
    """

    def __init__(self, wire_ids: Sequence[str]):
        self.wire_ids = tuple(wire_ids)
        self._ordered = list(self.wire_ids)
        self._index = {w: i for i, w in enumerate(self.wire_ids)}
        self._cached_names: list[str] | None = None
        self._cached_order: NDArray[np.intp] | None = None

    def decode(self, names: Sequence[str], positions: Sequence[float]) -> NDArray[np.float64]:
        """Strains [1] of all wires, in description order (NaN: a wire not measured).

        Raises
        ------
        InputRejected
            With the reason and the offending names or values.
        """
        values = np.array(positions, dtype=float)
        if len(names) != len(values):
            raise InputRejected('wrong_length',
                                f'{len(names)} names but {len(values)} positions')
        if names == self._ordered:
            strains = values
        elif names == self._cached_names:
            strains = values[self._cached_order]
        else:
            order = self._order(list(names))
            strains = values[order]
        if np.isinf(strains).any():
            bad = {self.wire_ids[i]: float(strains[i]) for i in np.flatnonzero(np.isinf(strains))}
            raise InputRejected('non_finite', f'infinite strain {bad!r}')
        return strains

    def _order(self, names: list[str]) -> NDArray[np.intp]:
        unknown = [n for n in names if n not in self._index]
        if unknown:
            raise InputRejected('unknown_names',
                                f'unknown wire names {unknown!r} (expected {self._ordered!r})')
        if len(set(names)) != len(names):
            dupes = sorted({n for n in names if names.count(n) > 1})
            raise InputRejected('duplicate_names', f'duplicate wire names {dupes!r}')
        missing = [w for w in self.wire_ids if w not in names]
        if missing:
            raise InputRejected('missing_names', f'missing wire names {missing!r}')
        position_of = {n: i for i, n in enumerate(names)}
        order = np.array([position_of[w] for w in self.wire_ids], dtype=np.intp)
        self._cached_names, self._cached_order = names, order
        return order


# --- output ---------------------------------------------------------------------------------

def section_joint_names(section_ids: Iterable[str]) -> list[str]:
    """``<section>/kappa``, ``<section>/phi``, ``<section>/length`` for every section."""
    return [f'{s}/{field}' for s in section_ids for field, _ in SECTION_FIELDS]


def section_positions(arcs: Iterable[Sequence[float]]) -> NDArray[np.float64]:
    """Flat ``(kappa [1/m], phi [rad], length [m])`` per section, base to tip, shape (3 n,)."""
    return np.asarray([tuple(a) for a in arcs], dtype=float).reshape(-1)


def float_array(values: ArrayLike) -> array.array:
    """``array('d')`` of ``values``: what sequence<float64> message fields hold, built cheaply."""
    return array.array('d', np.ascontiguousarray(values, dtype=float).tobytes())


class SectionsBuffer:
    """One reusable ``sections`` JointState (names fixed by the description)."""

    def __init__(self, section_ids: Iterable[str]):
        self.msg = JointState()
        self.msg.name = section_joint_names(section_ids)

    def fill(self, stamp, arcs: Iterable[Sequence[float]]) -> JointState:
        """Set the stamp and the (kappa, phi, length) entries; return the message."""
        self.msg.header.stamp = stamp
        self.msg.position = float_array(section_positions(arcs))
        return self.msg


class PoseBuffer:
    """One reusable PoseStamped."""

    def __init__(self, frame_id: str):
        self.msg = PoseStamped()
        self.msg.header.frame_id = frame_id

    def fill(self, stamp, transform: NDArray[np.float64]) -> PoseStamped:
        """Set the stamp and the pose of a (4, 4) transform [m]; return the message."""
        self.msg.header.stamp = stamp
        set_pose(self.msg.pose, transform[:3, 3].tolist(), quaternion_from_matrix(transform))
        return self.msg


class PathBuffer:
    """One reusable Path with a fixed number of poses (rebuilt when the count changes)."""

    def __init__(self, frame_id: str, count: int):
        self.msg = Path()
        self.msg.header.frame_id = frame_id
        poses = []
        for _ in range(count):
            p = PoseStamped()
            p.header.frame_id = frame_id
            poses.append(p)
        self.msg.poses = poses
        self.count = count

    def fields(self) -> list[tuple[object, str]]:
        """The fields an update changes, as (message object, attribute), in the order of
        :meth:`values`: per pose, position x, y, z and orientation x, y, z, w."""
        return [(obj, a) for ps in self.msg.poses
                for obj, names in ((ps.pose.position, 'xyz'), (ps.pose.orientation, 'xyzw'))
                for a in names]

    def headers(self) -> list:
        """The path's header and every pose's header (all carry the same stamp)."""
        return [self.msg.header] + [ps.header for ps in self.msg.poses]

    def values(self, transforms: NDArray[np.float64]) -> NDArray[np.float64]:
        """New values of :meth:`fields` for ``(count, 4, 4)`` transforms [m], flat, shape
        ``(7 count,)``.

        Raises
        ------
        ValueError
            If the number of transforms is not ``count``.
        """
        if len(transforms) != self.count:
            raise ValueError(f'expected {self.count} transforms, got {len(transforms)!r}')
        positions, quats = poses_from_transforms(transforms)
        return np.concatenate([positions, quats], axis=1).reshape(-1)

    def fill(self, stamp, transforms: NDArray[np.float64]) -> Path:
        """Set the stamp and the poses of ``(count, 4, 4)`` transforms [m]; return the message.

        Raises
        ------
        ValueError
            If the number of transforms is not ``count``.
        """
        for (obj, attr), value in zip(self.fields(), self.values(transforms).tolist()):
            setattr(obj, attr, value)
        for header in self.headers():
            header.stamp = stamp
        return self.msg


def set_pose(pose, position: Sequence[float], quaternion: Sequence[float]) -> None:
    """Write a position [m] and an ``(x, y, z, w)`` quaternion into a geometry_msgs/Pose."""
    pt, o = pose.position, pose.orientation
    pt.x, pt.y, pt.z = float(position[0]), float(position[1]), float(position[2])
    o.x, o.y = float(quaternion[0]), float(quaternion[1])
    o.z, o.w = float(quaternion[2]), float(quaternion[3])
