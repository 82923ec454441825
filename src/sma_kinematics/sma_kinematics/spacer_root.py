"""The spacer-disk root of one section's inverse (wire strains -> configuration).

For a section whose wires run through ``n`` + 1 spacer disks (Goergen et al.), the linear
least-squares system of :mod:`sma_kinematics.mappings` holds for a given total bending angle
``t = kappa l`` only through the spacer factor ``S = sinc(t / 2n)``. :func:`spacer_root` makes
them consistent: it finds the bracketed root of ``G(t) = t S(t) - |S (u, v)|`` on
``[0, n pi]`` (below 180 deg per spacer segment) from the section's least-squares term
``q = P L`` and returns ``(kappa [1/m], phi [rad], l [m])``. :class:`SectionPlan` is what the
solver precomputes per section. Plain floats, scipy's compiled Brent core; no ROS.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.optimize._zeros import _brentq

from .errors import InconsistentStrainsError

#: relative tolerance of the spacer root: brentq's smallest (4 eps)
_RTOL = 4.0 * float(np.finfo(float).eps)


class SectionPlan:
    """Precomputed inverse of one section (see :class:`sma_kinematics.mappings.StrainSolver`).

    ``rows`` and ``const`` are set by the solver once it has stacked the sections'
    pseudo-inverses; ``error`` marks a section no strains can determine.
    """

    __slots__ = ('index', 'id', 'wires', 'free', 'planar', 'n_segments', 'length', 'rows',
                 'const', 'error')

    def __init__(self, index: int, section_id: str, wires: NDArray, free: bool, planar: bool,
                 n_segments: float, length: float | None) -> None:
        self.index = index
        self.id = section_id
        self.wires = wires                  # channel indices of the section
        self.free = free                    # length estimated from the strains
        self.planar = planar
        self.n_segments = n_segments        # inf: ideally guided lines
        self.length = length                # fixed length [m] or None
        self.rows = slice(0, 0)             # rows of the section in the stacked pseudo-inverse
        self.const: tuple[float, ...] = ()  # P (l, ..., l) of a fixed-length section
        # (exception class, message) raised on every solve: an undeterminable section.
        self.error: tuple[type[ValueError], str] | None = None

    @property
    def guided(self) -> bool:
        """Whether the section's lines are ideally guided (``n = inf``: no root to find)."""
        return math.isinf(self.n_segments)


def sinc_half(t: float, n_segments: float) -> float:
    """``S = sinc(t / 2n) = sin(x) / x`` with ``x = t / 2n`` (1 at x = 0)."""
    x = t / (2.0 * n_segments)
    return math.sin(x) / x if x != 0.0 else 1.0


def spacer_root(plan: SectionPlan, q: list[float], targets: Sequence[float]) -> tuple:
    """``(kappa, phi, l)`` of a spacer-disk section from ``q = P L`` (module docstring);
    ``targets`` the path lengths of every wire (for the messages)."""
    n = plan.n_segments
    two_n = 2.0 * n
    c = plan.const
    # G(t) with the spacer factor S = sinc(t / 2n) inlined (as sinc_half)
    if plan.free:
        norm = math.hypot(*q[1:])

        def g_fun(t: float) -> float:
            x = t / two_n
            return t * (math.sin(x) / x if x != 0.0 else 1.0) - norm
    elif plan.planar:
        c0, q0 = c[0], q[0]

        def g_fun(t: float) -> float:
            x = t / two_n
            s = math.sin(x) / x if x != 0.0 else 1.0
            return t * s - abs(s * c0 - q0)
    else:
        c0, c1, q0, q1 = c[0], c[1], q[0], q[1]

        def g_fun(t: float) -> float:
            x = t / two_n
            s = math.sin(x) / x if x != 0.0 else 1.0
            return t * s - math.hypot(s * c0 - q0, s * c1 - q1)

    if g_fun(0.0) >= 0.0:
        t = 0.0
    else:
        top = n * math.pi
        if not g_fun(top) > 0.0:
            raise InconsistentStrainsError(
                f'section {plan.id!r}: no configuration with < 180 deg per spacer segment '
                f'gives path lengths {np.asarray(targets)[plan.wires]!r} m')
        # scipy.optimize.brentq's compiled core, the same root: without the wrapper's argument
        # checks and per-evaluation NaN test (G is finite here), a third of a solve's cost
        t = _brentq(g_fun, 0.0, top, 1e-300, _RTOL, 200, (), False, True)
    s = sinc_half(t, n)
    # The solution w = (S w) / S: fixed length S P (l..l) - q, free length -q.
    if plan.free:
        ell, bend = -q[0] / s, [-x / s for x in q[1:]]
    else:
        ell, bend = plan.length, [(s * ci - qi) / s for ci, qi in zip(c, q)]
    if ell <= 0.0:
        raise InconsistentStrainsError(
            f'section {plan.id!r}: path lengths {np.asarray(targets)[plan.wires]!r} m give a '
            f'non-positive length {ell!r} m')
    if plan.planar:
        return bend[0] / ell, 0.0, ell
    u, v = bend
    # Magnitude from the root (consistent with S), direction from the least-squares vector.
    return (t / ell if t > 0.0 else math.hypot(u, v) / ell), math.atan2(v, u), ell
