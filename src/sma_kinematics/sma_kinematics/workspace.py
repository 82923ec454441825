"""Workspace sampling and reachable-volume metrics (ATBR, Sonaike et al., Fig. 4).

ATBR Fig. 4 compares manipulators of one, two and three independent sections with the same total
length, the same maximum curvature and the same change of the curve parameters; more sections
give a larger and denser reachable space. :func:`compare_section_counts` reproduces the
comparison with constant-curvature spatial sections: joint samples are drawn uniformly over each
section's bending disk ``|(kx, ky)| <= kappa_max`` and length range, the tips are computed in one
batched forward-kinematics call, and the reachable volume is measured by counting occupied voxels
(and, as a cross-check, by the convex hull). Voxel counts inflate thin sets and converge slowly
for many sections; :func:`reachable_volume` is the unbiased alternative: points drawn uniformly in
a box around the sampled workspace are tested for reachability by verified inverse kinematics, so
a single inextensible section (a 2-D surface) gets volume 0.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull
from sma_description import RobotDescription, parse_robot_description

from .errors import ConfigurationError
from .errors import UnreachableError
from .inverse import JointLimits, default_limits, solve_ik
from .transforms import robot_transforms

__all__ = ['sample_workspace', 'voxel_volume', 'hull_volume', 'reachable_volume',
           'spatial_robot', 'compare_section_counts']


def spatial_robot(n_sections: int, total_length: float = 0.1, offset: float = 4e-3
                  ) -> RobotDescription:
    """Description of ``n_sections`` equal spatial three-wire sections, ``total_length`` [m]."""
    if isinstance(n_sections, bool) or not isinstance(n_sections, int) or n_sections < 1:
        raise ConfigurationError(f'n_sections must be an integer >= 1, got {n_sections!r}')
    ln = total_length / n_sections
    secs = [{'id': f's{i + 1}', 'kind': 'spatial', 'length': ln, 'spacers': 11,
             'backbone': {'shape': 'rod', 'diameter': 0.8e-3, 'modulus': 90e9}}
            for i in range(n_sections)]
    wires = [{'id': f's{i + 1}_w{j + 1}', 'section': f's{i + 1}', 'angle_deg': 120.0 * j,
              'offset': offset, 'length': ln, 'diameter': 150e-6, 'max_current': 0.5}
             for i in range(n_sections) for j in range(3)]
    return parse_robot_description({'id': f'spatial_{n_sections}', 'sections': secs,
                                    'wires': wires}, source='workspace.spatial_robot')


def sample_workspace(description, n_samples: int, *, limits: JointLimits | None = None,
                     seed: int = 0, coherent: bool = True) -> NDArray:
    """Tip positions [m] of ``n_samples`` random configurations within ``limits``.

    Independent sampling draws each section's curvature vector uniformly over its disk
    ``|(kx, ky)| <= kappa_max`` (planar: uniform in ``[-kappa_max, kappa_max]``) and its length
    uniformly in its bounds. With ``coherent`` (the default) each sample is instead
    ``common + s (independent - common)``: a curvature vector and length fraction shared by all
    sections, spread towards independent ones by ``s ~ U(0, 1)``. Both cover the same joint
    space, but independent draws almost never align all sections, and aligned bending carries the
    outer envelope of the workspace, so independent sampling underestimates the reachable volume
    of many-section robots for a given sample budget.

    Returns
    -------
    NDArray
        Shape ``(n_samples, 3)``.
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, int) or n_samples < 1:
        raise ConfigurationError(f'n_samples must be an integer >= 1, got {n_samples!r}')
    limits = limits or default_limits(description)
    rng = np.random.default_rng(seed)
    n_sec = len(description.sections)
    planar = np.array([s.planar for s in description.sections])
    kmax = np.asarray(limits.kappa_max, dtype=float)

    def draw(width: int, flat: NDArray):
        radius = np.sqrt(rng.uniform(size=(n_samples, width)))
        angle = np.where(flat, np.where(rng.uniform(size=(n_samples, width)) < 0.5, 0.0, np.pi),
                         rng.uniform(-np.pi, np.pi, (n_samples, width)))
        frac = rng.uniform(size=(n_samples, width))
        return radius * np.cos(angle), radius * np.sin(angle), frac

    ux, uy, uf = draw(n_sec, planar)                       # unit-disk vectors, length fractions
    if coherent:
        cx, cy, cf = draw(1, np.array([bool(np.all(planar))]))
        spread = rng.uniform(size=(n_samples, 1))
        ux, uy, uf = (cx + spread * (ux - cx), cy + spread * (uy - cy), cf + spread * (uf - cf))
        uy = np.where(planar, 0.0, uy)
    kx, ky = ux * kmax, uy * kmax
    kappa = np.where(planar, kx, np.hypot(kx, ky))
    phi = np.where(planar, 0.0, np.arctan2(ky, kx))
    length = limits.length_min + uf * (limits.length_max - limits.length_min)
    arcs = np.stack([kappa, phi, length], axis=-1)
    return robot_transforms(description, arcs)[:, -1, :3, 3]


def voxel_volume(points: NDArray, voxel: float) -> float:
    """Volume [m^3] of the voxels of edge ``voxel`` [m] that contain at least one point."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or not voxel > 0:
        raise ConfigurationError(f'need points (n, 3) and voxel > 0, got {pts.shape!r}, '
                                 f'{voxel!r}')
    cells = np.unique(np.floor(pts / voxel).astype(np.int64), axis=0)
    return float(len(cells)) * voxel ** 3


def hull_volume(points: NDArray) -> float:
    """Convex-hull volume [m^3] of the points (0 for degenerate sets)."""
    try:
        return float(ConvexHull(np.asarray(points, dtype=float)).volume)
    except Exception:        # qhull raises its own error type for flat sets  # noqa: BLE001
        return 0.0


def reachable_volume(description, n_points: int, *, limits: JointLimits | None = None,
                     seed: int = 0, margin: float = 5e-3, tolerance: float = 1e-6
                     ) -> tuple[float, float]:
    """Monte-Carlo reachable volume [m^3] and its standard error [m^3].

    ``n_points`` points uniform in the bounding box (grown by ``margin`` [m]) of 20000 sampled
    tips; each counts as reachable when :func:`solve_ik` reaches it within ``tolerance`` [m]
    under ``limits`` (an IK miss can only underestimate).
    """
    limits = limits or default_limits(description)
    tips = sample_workspace(description, 20000, limits=limits, seed=seed)
    lo, hi = tips.min(axis=0) - margin, tips.max(axis=0) + margin
    box = float(np.prod(hi - lo))
    rng = np.random.default_rng(seed + 1)
    hits = 0
    for _ in range(n_points):
        try:
            solve_ik(description, rng.uniform(lo, hi), limits=limits, tolerance=tolerance,
                     restarts=3, max_iterations=60, seed=seed)
            hits += 1
        except UnreachableError:
            pass
    frac = hits / n_points
    return box * frac, box * float(np.sqrt(frac * (1.0 - frac) / n_points))


def compare_section_counts(counts=(1, 2, 3), *, total_length: float = 0.1,
                           kappa_max: float = 15.0, length_change: float = 0.0,
                           n_samples: int = 50000, voxel: float = 3e-3,
                           seed: int = 0, coherent: bool = True, mc_points: int = 0
                           ) -> Mapping[int, dict]:
    """ATBR Fig. 4: workspaces of 1, 2, 3 sections with equal length and curvature limits.

    Parameters
    ----------
    counts : iterable of int
        Section counts to compare.
    total_length : float
        Total length [m] of every robot (equal sections).
    kappa_max : float
        Largest curvature [1/m] of every section.
    length_change : float
        Each section may shorten by this fraction of its length (the tendril's axial DOF);
        default 0, inextensible sections as in the Goergen and fish robots.
    n_samples, voxel, seed, coherent
        Samples per robot, voxel edge [m], random seed, sampler (see :func:`sample_workspace`).
    mc_points : int
        If > 0, also the IK Monte-Carlo :func:`reachable_volume` with this many points.

    Returns
    -------
    dict
        ``{n: {'points': (n_samples, 3), 'voxel_volume': m^3, 'hull_volume': m^3}}``, plus
        ``'reachable_volume'`` and ``'reachable_volume_error'`` [m^3] when ``mc_points > 0``.
    """
    out = {}
    for n in counts:
        desc = spatial_robot(n, total_length)
        lengths = np.array([s.length for s in desc.sections])
        limits = JointLimits(kappa_max=np.full(n, float(kappa_max)),
                             length_min=lengths * (1.0 - length_change), length_max=lengths)
        pts = sample_workspace(desc, n_samples, limits=limits, seed=seed, coherent=coherent)
        out[n] = {'points': pts, 'voxel_volume': voxel_volume(pts, voxel),
                  'hull_volume': hull_volume(pts)}
        if mc_points > 0:
            vol, err = reachable_volume(desc, mc_points, limits=limits, seed=seed)
            out[n].update(reachable_volume=vol, reachable_volume_error=err)
    return out
