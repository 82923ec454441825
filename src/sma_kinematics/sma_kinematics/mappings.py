"""Robot-specific mapping: section configuration <-> wire path lengths and strains.

Wire path length (Goergen et al., eq. 8, generalised to 3-D)
    A wire at angle ``psi`` around the backbone and distance ``d`` from the neutral fibre runs
    through holes of ``n`` + 1 equally spaced spacer disks perpendicular to the backbone and is
    straight between them. Each hole sits at distance ``rho = 1/kappa - d cos(phi - psi)`` from
    the axis of curvature and at constant height ``d sin(phi - psi)`` along it, so the chord
    between two disks a central angle ``t / n`` apart (``t = kappa l``) is
    ``2 rho sin(t / 2n)``. Summed over the n segments::

        L(kappa, phi, l) = (l - kappa l d cos(phi - psi)) sinc(kappa l / 2n)

    which is eq. 8 with ``alpha = kappa l`` for a wire in the bending plane (``phi = psi``).
    ``n -> inf`` (``n_segments = numpy.inf``) is the fully guided wire of Webster & Jones.

Strain
    Relative to the wire's austenite (zero-strain) length, with the wire installed at
    ``prestrain`` on the straight section::

        eps = (1 + prestrain) L(config) / L(straight) - 1

Tendril zones (ATBR, Sonaike et al., §II-A, §III)
    A zone at ``psi`` is a channel; its strain is the relative length change of the imaginary
    actuation line of one turn (straight length = pitch = the section length) on the coil circle
    of radius ``coil_radius`` at ``psi + pi``, ideally guided. Heating a zone shortens the pitch
    opposite and bends the section away from the zone. ATBR eq. 3 writes the section length as the
    *sum* of the three line lengths; it is their *mean* (the kappa of the same equation, with
    ``l1 + l2 + l3`` in its denominator, is only consistent with the mean).

Inverse (``arcs_from_strains``)
    For every section the target path lengths ``L_i`` give, with ``S = sinc(t / 2n)``::

        d_i (u cos psi_i + v sin psi_i) = l - L_i / S,      (u, v) = t (cos phi, sin phi)

    linear in the bending vector ``(u, v)`` (and in ``l`` when the length is free) for a given
    ``t``. It is solved in the least-squares sense for any n >= 2 wires at any angles and offsets
    (one unknown ``u`` for planar sections, signed kappa), and the spacer-disk factor is made
    consistent by a bracketed root (``scipy.optimize.brentq``) of ``G(t) = t S(t) - |S (u, v)|``
    on ``[0, n pi]`` (:mod:`sma_kinematics.spacer_root`). For three equal wires at 120 deg and
    ``n -> inf`` this is the closed form of Webster & Jones / ATBR eq. 3 (see
    :func:`arc_from_three_lengths`). The matrix of the linear system depends on the geometry
    only: :class:`StrainSolver` pseudo-inverts it once per robot, and
    :func:`arcs_from_strains` is a cached solver.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .arc import Arc, arcs_to_array
from .errors import ConfigurationError, InconsistentStrainsError
from .spacer_root import SectionPlan, spacer_root

__all__ = ['wire_path_length', 'wire_strains', 'arcs_from_strains', 'wire_geometry',
           'arc_from_three_lengths', 'WireGeometry', 'StrainSolver', 'strain_solver']


def wire_path_length(kappa: ArrayLike, phi: ArrayLike, length: ArrayLike, angle: ArrayLike,
                     offset: ArrayLike, n_segments: ArrayLike) -> float | NDArray:
    """Length [m] of a wire guided by spacer disks along a constant-curvature section.

    Parameters
    ----------
    kappa : array_like
        Section curvature [1/m].
    phi : array_like
        Bending-plane angle [rad].
    length : array_like
        Neutral-fibre arc length [m].
    angle : array_like
        Wire angle psi around the backbone [rad].
    offset : array_like
        Distance of the wire from the neutral fibre [m].
    n_segments : array_like
        Number of straight wire segments between spacer disks (disks - 1); ``numpy.inf`` for a
        fully guided wire.

    Returns
    -------
    float or NDArray
        ``(l - kappa l d cos(phi - psi)) * sinc(kappa l / (2 n))``, broadcast over the inputs.
    """
    k = np.asarray(kappa, dtype=float)
    ln = np.asarray(length, dtype=float)
    n = np.asarray(n_segments, dtype=float)
    if np.any(n < 1):
        raise ConfigurationError(f'n_segments must be >= 1, got {n_segments!r}')
    t = k * ln
    cos_rel = np.cos(np.asarray(phi, dtype=float) - np.asarray(angle, dtype=float))
    out = (ln - t * np.asarray(offset, dtype=float) * cos_rel) * np.sinc(t / (2.0 * n) / np.pi)
    return float(out) if out.ndim == 0 else out


class WireGeometry:
    """Per-channel geometry of a robot as arrays in description order.

    Attributes
    ----------
    section_index : NDArray[int]
        Index of the section each channel acts on.
    angle : NDArray
        Angle [rad] of the line whose length the channel's strain measures (``psi`` for wires,
        ``psi + pi`` for tendril zones).
    offset : NDArray
        Distance [m] of that line from the neutral fibre.
    n_segments : NDArray
        Guided segments (``inf`` for tendril lines).
    prestrain : NDArray
        Strain on the straight section.
    straight_length : NDArray
        Path length [m] on the straight section at the description's section length.
    """

    def __init__(self, description) -> None:
        sec_index = {s.id: i for i, s in enumerate(description.sections)}
        tendril = description.block('tendril')
        coil_radius = float(tendril.get('coil_radius', 0.0)) if tendril else 0.0
        n = len(description.wires)
        self.section_index = np.empty(n, dtype=int)
        self.angle = np.empty(n)
        self.offset = np.empty(n)
        self.n_segments = np.empty(n)
        self.prestrain = np.empty(n)
        self.straight_length = np.empty(n)
        for j, w in enumerate(description.wires):
            i = sec_index[w.section]
            sec = description.sections[i]
            self.section_index[j] = i
            if sec.kind == 'tendril':
                self.angle[j] = w.angle + math.pi
                self.offset[j] = w.offset if w.offset > 0.0 else coil_radius
                self.n_segments[j] = np.inf
                if self.offset[j] <= 0.0:
                    raise ConfigurationError(
                        f'tendril zone {w.id!r} needs tendril.coil_radius > 0, got '
                        f'{coil_radius!r}')
            else:
                self.angle[j] = w.angle
                self.offset[j] = w.offset
                self.n_segments[j] = sec.guided_segments
            self.prestrain[j] = w.prestrain
            self.straight_length[j] = sec.length


_GEOMETRY_CACHE: dict[int, tuple[object, WireGeometry]] = {}


def wire_geometry(description) -> WireGeometry:
    """The :class:`WireGeometry` of ``description`` (cached per description object)."""
    hit = _GEOMETRY_CACHE.get(id(description))
    if hit is not None and hit[0] is description:
        return hit[1]
    geo = WireGeometry(description)
    if len(_GEOMETRY_CACHE) > 64:
        _GEOMETRY_CACHE.clear()
    _GEOMETRY_CACHE[id(description)] = (description, geo)
    return geo


def wire_strains(description, arcs: Sequence[Arc] | ArrayLike) -> NDArray:
    """Strain of every wire (channel) for a configuration.

    Parameters
    ----------
    description : RobotDescription
    arcs : sequence of Arc or array_like, shape ``(..., n_sections, 3)``

    Returns
    -------
    NDArray
        Shape ``(..., n_wires)``, description order:
        ``eps = (1 + prestrain) L(config) / L(straight) - 1`` [1].
    """
    arr = arcs_to_array(arcs)
    n_sec = len(description.sections)
    if arr.shape[-2] != n_sec:
        raise ConfigurationError(
            f'robot {description.id!r} has {n_sec} sections, got {arr.shape[-2]} arcs: {arcs!r}')
    g = wire_geometry(description)
    per = arr[..., g.section_index, :]
    lengths = wire_path_length(per[..., 0], per[..., 1], per[..., 2], g.angle, g.offset,
                               g.n_segments)
    return (1.0 + g.prestrain) * np.asarray(lengths) / g.straight_length - 1.0


def arc_from_three_lengths(l1: float, l2: float, l3: float, offset: float) -> Arc:
    """Closed form of Webster & Jones for three fully guided lines at psi = 0, 120, 240 deg.

    Parameters
    ----------
    l1, l2, l3 : float
        Line lengths [m] at psi = 0, 120 and 240 deg.
    offset : float
        Their distance from the neutral fibre [m].

    Returns
    -------
    Arc
        ``l = (l1 + l2 + l3) / 3`` (the mean; ATBR eq. 3 misprints it as the sum),
        ``phi = atan2(sqrt(3) (l3 - l2), l2 + l3 - 2 l1)`` (the section bends towards the
        shortest line) and ``kappa = 2 sqrt(l1^2 + l2^2 + l3^2 - l1 l2 - l1 l3 - l2 l3) /
        (offset (l1 + l2 + l3))``.
    """
    total = l1 + l2 + l3
    q = l1 * l1 + l2 * l2 + l3 * l3 - l1 * l2 - l1 * l3 - l2 * l3
    kappa = 2.0 * math.sqrt(max(q, 0.0)) / (offset * total)
    phi = math.atan2(math.sqrt(3.0) * (l3 - l2), l2 + l3 - 2.0 * l1)
    return Arc(kappa, phi, total / 3.0)


class _GuidedGroup:
    """Ideally guided sections of one kind (free/fixed length, planar/spatial), vectorised."""

    __slots__ = ('free', 'planar', 'sections', 'rows', 'lengths')

    def __init__(self, plans: list[SectionPlan]) -> None:
        self.free = plans[0].free
        self.planar = plans[0].planar
        self.sections = np.array([p.index for p in plans])
        self.rows = np.array([np.arange(p.rows.start, p.rows.stop) for p in plans])
        self.lengths = None if self.free else np.array([p.length for p in plans])


class StrainSolver:
    """Inverse of :func:`wire_strains` with the geometry of a robot precomputed.

    Per section (module docstring) the unknowns ``w = (l, u, v)`` (``l`` only when the length
    is free, ``v`` only for spatial sections) satisfy ``A w S = rhs`` with a matrix ``A`` of the
    wire angles and offsets alone; its pseudo-inverse ``P`` is computed once here, the sections'
    ``P`` stacked into one block matrix so that a single product gives every section's
    least-squares term ``q = P L`` of the target path lengths ``L``:

    * fixed length: ``S w = S P (l, ..., l) - q``; free length: ``S w = -q``;
    * ideally guided lines (``S = 1``, tendril sections): the solution directly, vectorised over
      the sections and over a batch of strain vectors;
    * spacer disks (finite ``n``): ``q`` and ``P (l, ..., l)`` enter the scalar root
      ``G(t) = t S(t) - |S (u, v)|`` on ``[0, n pi]`` (``scipy.optimize.brentq``).

    Calls cost a few tens of microseconds instead of rebuilding and pseudo-inverting ``A``
    (figures in the package README). :func:`arcs_from_strains` is this solver, cached per
    description.

    Parameters
    ----------
    description : RobotDescription
    free_length : bool, optional
        As in :func:`arcs_from_strains`: default free for tendril sections, fixed otherwise.

    Notes
    -----
    A section whose wires cannot determine its configuration (rank-deficient ``A``) or whose
    wires are guided differently does not fail the construction: every solve raises the same
    error as :func:`arcs_from_strains` always did, after the checks of the strain vector.
    """

    def __init__(self, description, *, free_length: bool | None = None) -> None:
        self.description = description
        self.free_length = None if free_length is None else bool(free_length)
        g = wire_geometry(description)
        self._geometry = g
        self._unstrained = 1.0 + g.prestrain              # L(straight) / austenite length
        self._straight: NDArray | None = None             # strains of the straight robot
        n_w = len(description.wires)
        self._n_wires = n_w
        self._n_sections = len(description.sections)
        plans: list[SectionPlan] = []
        blocks: list[tuple[slice, NDArray, NDArray]] = []
        consts: list[NDArray] = []
        row = 0
        for i, sec in enumerate(description.sections):
            idx = np.flatnonzero(g.section_index == i)
            free = (sec.kind == 'tendril') if free_length is None else bool(free_length)
            n_seg = g.n_segments[idx]
            plan = SectionPlan(i, sec.id, idx, free, sec.planar,
                               float(n_seg[0]) if idx.size else math.inf,
                               None if free else float(sec.length))
            plans.append(plan)
            if idx.size == 0:
                plan.error = (InconsistentStrainsError, f'section {sec.id!r} has no wires')
                continue
            if not np.all(n_seg == n_seg[0]):
                plan.error = (ConfigurationError,
                              f'section {sec.id!r}: wires with different guidance')
                continue
            angles, offsets = g.angle[idx], g.offset[idx]
            cols = [offsets * np.cos(angles)]
            if not sec.planar:
                cols.append(offsets * np.sin(angles))
            a = np.stack(cols, axis=1)                    # (m, 1|2)
            if free:
                a = np.concatenate([-np.ones((idx.size, 1)), a], axis=1)
            if np.linalg.matrix_rank(a) < a.shape[1]:
                plan.error = (InconsistentStrainsError,
                              f'section {sec.id!r}: wires at angles {np.degrees(angles)!r} deg '
                              f'do not determine its configuration')
                continue
            pinv = np.linalg.pinv(a)                      # (k, m)
            k = pinv.shape[0]
            plan.rows = slice(row, row + k)
            row += k
            const = np.zeros(k) if free else pinv @ np.full(idx.size, plan.length)
            plan.const = tuple(const.tolist())
            blocks.append((plan.rows, idx, pinv))
            consts.append(const)
        stacked = np.zeros((row, n_w))
        for rows, idx, pinv in blocks:
            stacked[rows, idx] = pinv
        self._pinv_t = np.ascontiguousarray(stacked.T)    # (n_wires, rows): L @ P^T
        # the one-vector path's plain floats: the rows of P, and per wire its straight length
        # [m] and 1 + prestrain (the factors of its path length)
        self._rows = stacked.tolist()
        self._scales = list(zip(g.straight_length.tolist(), self._unstrained.tolist()))
        self._const = np.concatenate(consts) if consts else np.zeros(0)
        self._plans = plans
        kinds: dict[tuple[bool, bool], list[SectionPlan]] = {}
        for p in plans:
            if p.error is None and p.guided:
                kinds.setdefault((p.free, p.planar), []).append(p)
        self._groups = [_GuidedGroup(ps) for ps in kinds.values()]
        # The ordered pass runs when a section needs a root or always fails.
        self._ordered = any(p.error is not None or not p.guided for p in plans)

    @property
    def n_wires(self) -> int:
        """Number of channels (length of a strain vector)."""
        return self._n_wires

    def __call__(self, strains: ArrayLike) -> list[Arc]:
        """Configuration of every section from one strain vector (see :func:`arcs_from_strains`).

        Parameters
        ----------
        strains : array_like, shape ``(n_wires,)``
            Strain of every wire (channel) in description order [1].

        Returns
        -------
        list of Arc
            One per section, base to tip.

        Raises
        ------
        ConfigurationError, InconsistentStrainsError
            As :func:`arcs_from_strains`.
        """
        eps = np.array(strains, dtype=float).reshape(-1)
        if eps.shape != (self._n_wires,):
            raise ConfigurationError(
                f'robot {self.description.id!r} has {self._n_wires} wires, got strains of '
                f'shape {np.shape(strains)!r}')
        if self._groups:
            return list(map(Arc._make, self._solve(eps).tolist()))
        # no ideally guided section: every section is a root (or a failure), solved on plain
        # floats without the batch bookkeeping of _solve (the control loop's path)
        values = eps.tolist()
        if not (all(map(math.isfinite, values)) and min(values, default=0.0) > -1.0):
            self._check(eps)                              # raises
        targets = [ln * (1.0 + e) / u for e, (ln, u) in zip(values, self._scales)]
        q = [_dot(row, targets) for row in self._rows]
        arcs = []
        for plan in self._plans:
            if plan.error is not None:
                cls, text = plan.error
                raise cls(text)
            arcs.append(Arc._make(spacer_root(plan, q[plan.rows], targets)))
        return arcs

    def partial(self, strains: ArrayLike) -> tuple[list[Arc], tuple[int, ...]]:
        """Configuration of every section whose wires are all measured.

        A NaN strain is a wire that is not measured (no sensing current flows through it:
        e-stop, a driver that is not active, a fault). Its section's configuration is unknown
        and returned as ``Arc(nan, nan, nan)``; the other sections are solved as by
        :meth:`__call__` (sections are independent of each other's wires).

        Returns
        -------
        (list of Arc, tuple of int)
            One arc per section, base to tip, and the indices of the unknown sections.

        Raises
        ------
        ConfigurationError, InconsistentStrainsError
            As :meth:`__call__`, for the measured sections (and for an infinite strain).
        """
        eps = np.array(strains, dtype=float).reshape(-1)
        missing = np.isnan(eps)
        if eps.shape != (self._n_wires,) or not missing.any():
            return self(eps), ()
        if self._straight is None:
            self._straight = wire_strains(
                self.description, [Arc(0.0, 0.0, s.length) for s in self.description.sections])
        unknown = tuple(sorted(set(self._geometry.section_index[missing].tolist())))
        arcs = self(np.where(missing, self._straight, eps))
        for i in unknown:
            arcs[i] = Arc(math.nan, math.nan, math.nan)
        return arcs, unknown

    def solve(self, strains: ArrayLike) -> NDArray:
        """Configurations of a batch of strain vectors.

        Parameters
        ----------
        strains : array_like, shape ``(..., n_wires)``
            Strains [1] in description order.

        Returns
        -------
        NDArray
            Shape ``(..., n_sections, 3)``: ``(kappa [1/m], phi [rad], length [m])`` per
            section, as :func:`sma_kinematics.arc.arcs_to_array` lays them out.

        Raises
        ------
        ConfigurationError
            If the last axis is not ``n_wires`` long, or a strain is not finite or <= -1.
        InconsistentStrainsError
            If any strain vector of the batch has no configuration (the message names the
            section and, for a batch, the vector's index).
        """
        eps = np.asarray(strains, dtype=float)
        if eps.ndim == 0 or eps.shape[-1] != self._n_wires:
            raise ConfigurationError(
                f'robot {self.description.id!r} has {self._n_wires} wires, got strains of '
                f'shape {np.shape(strains)!r}')
        return self._solve(eps)

    @staticmethod
    def _check(eps: NDArray) -> None:
        if not np.isfinite(eps).all():
            raise ConfigurationError(f'strains must be finite, got {eps!r}')
        if (eps <= -1.0).any():
            raise ConfigurationError(f'strains must be > -1, got {eps!r}')

    def _solve(self, eps: NDArray) -> NDArray:
        self._check(eps)
        targets = self._geometry.straight_length * (1.0 + eps) / self._unstrained
        q = targets @ self._pinv_t                        # (..., rows)
        w = self._const - q                               # guided solution (S = 1)
        out = np.empty(eps.shape[:-1] + (self._n_sections, 3))
        failed = False
        for grp in self._groups:
            wg = w[..., grp.rows]                         # (..., n, k)
            if grp.free:
                ell, bend = wg[..., 0], wg[..., 1:]
                if not (ell > 0.0).all():
                    failed = True                         # reported in section order below
                    continue
            else:
                ell, bend = grp.lengths, wg
            if grp.planar:
                out[..., grp.sections, 0] = bend[..., 0] / ell
                out[..., grp.sections, 1] = 0.0
            else:
                u, v = bend[..., 0], bend[..., 1]
                out[..., grp.sections, 0] = np.hypot(u, v) / ell
                out[..., grp.sections, 1] = np.arctan2(v, u)
            out[..., grp.sections, 2] = ell
        if failed or self._ordered:
            self._ordered_pass(targets, q, w, out)
        return out

    def _ordered_pass(self, targets: NDArray, q: NDArray, w: NDArray, out: NDArray) -> None:
        """Spacer-disk roots and every failure, base to tip (the first failing section wins)."""
        batch = targets.ndim > 1
        n = math.prod(targets.shape[:-1])
        flat_t = targets.reshape(n, targets.shape[-1])
        flat_q = q.reshape(n, q.shape[-1])
        flat_w = w.reshape(n, w.shape[-1])
        flat_out = out.reshape(n, self._n_sections, 3)
        for plan in self._plans:
            if plan.error is not None:
                cls, text = plan.error
                raise cls(text)
            if plan.guided:
                if plan.free:
                    ell = flat_w[:, plan.rows.start]
                    bad = np.flatnonzero(~(ell > 0.0))
                    if bad.size:
                        r = int(bad[0])
                        raise InconsistentStrainsError(
                            f'section {plan.id!r}: path lengths {flat_t[r, plan.wires]!r} m give '
                            f'a non-positive length {float(ell[r])!r} m'
                            + (f' (strain vector {r})' if batch else ''))
                continue
            for r in range(flat_t.shape[0]):
                try:
                    flat_out[r, plan.index] = spacer_root(plan, flat_q[r, plan.rows].tolist(),
                                                          flat_t[r])
                except InconsistentStrainsError as exc:
                    if not batch:
                        raise
                    raise InconsistentStrainsError(f'{exc} (strain vector {r})') from None


def _dot(row: list[float], values: list[float]) -> float:
    """Σ row_j·values_j on plain floats, accumulated in order (as numpy's product of these
    small shapes)."""
    acc = 0.0
    for a, b in zip(row, values):
        acc += a * b
    return acc


_SOLVER_CACHE: dict[tuple[int, bool | None], tuple[object, StrainSolver]] = {}


def strain_solver(description, *, free_length: bool | None = None) -> StrainSolver:
    """The :class:`StrainSolver` of ``description`` (cached per description object)."""
    key = (id(description), None if free_length is None else bool(free_length))
    hit = _SOLVER_CACHE.get(key)
    if hit is not None and hit[0] is description:
        return hit[1]
    solver = StrainSolver(description, free_length=free_length)
    if len(_SOLVER_CACHE) > 64:
        _SOLVER_CACHE.clear()
    _SOLVER_CACHE[key] = (description, solver)
    return solver


def arcs_from_strains(description, strains: ArrayLike, *,
                      free_length: bool | None = None) -> list[Arc]:
    """Configuration of every section from the wire strains (inverse of :func:`wire_strains`).

    Parameters
    ----------
    description : RobotDescription
    strains : array_like, shape ``(n_wires,)``
        Strain of every wire (channel) in description order [1].
    free_length : bool, optional
        Whether each section's arc length is estimated from the strains (needs >= 3 wires on a
        spatial section, >= 2 on a planar one) or fixed at the description's length (an
        inextensible backbone). Default: free for tendril sections (the tendril shortens
        axially), fixed for the others.

    Returns
    -------
    list of Arc
        One per section, base to tip; planar sections have ``phi = 0`` and signed kappa.

    Raises
    ------
    ConfigurationError
        If ``strains`` has the wrong length or is not finite.
    InconsistentStrainsError
        If the wires of a section cannot determine its configuration or no configuration fits.

    Notes
    -----
    This is ``strain_solver(description, free_length=free_length)(strains)``: the geometry is
    pseudo-inverted once per description object. Callers that hold a solver (or need batches,
    :meth:`StrainSolver.solve`) can use it directly.
    """
    return strain_solver(description, free_length=free_length)(strains)
