"""Allocation of section targets to wires: who pulls, to what strain, and who must be spared.

Antagonistic pair (planar section, fish)
    One wire pulls at a time; the other is held at the pre-heat floor. The driving side follows
    the sign of the target curvature with a deadband (hysteresis): the side only changes when
    the target crosses zero by more than ``deadband`` [1/m], so a target hovering around the
    straight pose does not make the two wires fight.

Three-wire section (Goergen)
    The target (κ, φ) gives every wire's strain through
    :func:`sma_kinematics.mappings.wire_strains` (spacer disks included); the wires that must
    shorten below their installed prestrain are heated, the others are passive (floor). A
    passive wire is stretched by the bending; beyond the transformation strain ε_T it carries
    stress plastically and its life shortens (Goergen §3.4, Fig. 19: with two wires pulling,
    the third passes ε_T = 4 % at a bending of 23°). Two layers keep it below ε_T: setpoints are
    clamped so that no wire's *target* strain exceeds ε_T − margin (:func:`clamp_section`), and
    at run time :func:`passive_limit_factor` scales the pulling wires' current range down as a
    passive wire's self-sensed strain enters the margin.

Compared with Teh & Featherstone's antagonistic SMA controller ("An architecture for fast and
accurate control of shape memory alloy actuators", IJRR 2008): their *anti-slack* keeps a small
heating current in the inactive wire so that it does not go slack -- the pre-heat floor here;
their *rapid heating* drives a large current into a wire that starts to heat, until it is
warm, -- the activation pulse of :mod:`sma_control.preheat`; their *anti-overload* cuts heating
when the wire's stress would exceed a safe value -- here the limit is on the passive wire's
strain (ε_T), which the self-sensing map observes, instead of on force, which the wire does not
measure.
"""

from __future__ import annotations

import functools
import math
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import brentq

from sma_kinematics.arc import Arc
from sma_kinematics.mappings import wire_geometry, wire_path_length, wire_strains

__all__ = ['PairAllocator', 'target_strains', 'pulling_wires', 'clamp_section',
           'passive_limit_factor', 'max_kappa']


class PairAllocator:
    """Side selection of an antagonistic pair with a deadband.

    Parameters
    ----------
    deadband : float
        |κ| [1/m] the target must exceed on the other side before the driving wire switches.
    """

    def __init__(self, deadband: float):
        if not deadband >= 0.0:
            raise ValueError(f'deadband must be >= 0 1/m, got {deadband!r}')
        self.deadband = deadband
        self.side = 0

    def reset(self) -> None:
        """No side chosen."""
        self.side = 0

    def update(self, kappa: float) -> int:
        """+1 when the +x wire (ψ = 0) pulls, −1 when the −x wire pulls, 0 for none yet."""
        if kappa > self.deadband:
            self.side = 1
        elif kappa < -self.deadband:
            self.side = -1
        elif self.side == 0 and kappa != 0.0:
            self.side = 1 if kappa > 0.0 else -1
        return self.side


def target_strains(description: Any, arcs: Sequence[Arc]) -> NDArray[np.float64]:
    """Strain target of every wire [1] for the section arcs (description order)."""
    return np.asarray(wire_strains(description, arcs), dtype=float)


def pulling_wires(description: Any, arcs: Sequence[Arc], tolerance: float = 1e-5
                  ) -> NDArray[np.bool_]:
    """Wires that must shorten below their installed prestrain (those to heat)."""
    eps = target_strains(description, arcs)
    pre = np.array([w.prestrain for w in description.wires])
    return eps < pre - tolerance


def max_kappa(description: Any, section_index: int, phi: float, strain_max: float,
              strain_min: float, sign: float = 1.0) -> float:
    """Largest |κ| [1/m] along direction φ (sign for planar) keeping every wire of the section
    within [strain_min, strain_max], to 1e-12 of 180° of bending and on the inside of the
    window. A wire's strain depends on its own section's arc only (:func:`wire_strains`), so
    the answer is a function of the section's geometry, cached: a setpoint re-sent at 20 Hz
    costs a lookup."""
    g = wire_geometry(description)
    idx = np.flatnonzero(g.section_index == section_index)
    wires = tuple(zip(g.angle[idx].tolist(), g.offset[idx].tolist(),
                      g.n_segments[idx].tolist(), g.prestrain[idx].tolist(),
                      g.straight_length[idx].tolist()))
    return _reach(float(description.sections[section_index].length), wires, float(phi),
                  float(strain_max), float(strain_min), float(sign))


@functools.lru_cache(maxsize=4096)
def _reach(length: float, wires: tuple[tuple[float, float, float, float, float], ...],
           phi: float, strain_max: float, strain_min: float, sign: float) -> float:
    """:func:`max_kappa` of a section of ``length`` [m] with ``wires`` (angle [rad], offset
    [m], guided segments, prestrain, straight path length [m]): the root of the wires' worst
    excess over the window (monotone in |κ|) by Brent's method (``scipy.optimize.brentq``,
    about ten strain evaluations where a bisection takes fifty)."""
    angle, offset, n_segments, prestrain, straight = (np.array(c) for c in zip(*wires))

    def excess(k: float) -> float:
        path = wire_path_length(sign * k, phi, length, angle, offset, n_segments)
        eps = (1.0 + prestrain) * path / straight - 1.0
        return float(max(np.max(eps) - strain_max, strain_min - np.min(eps)))

    if excess(0.0) > 0.0:
        return 0.0
    hi = math.pi / length             # 180° of bending: beyond any SMA robot here
    if excess(hi) <= 0.0:
        return hi
    xtol = 1e-12 * hi
    k = brentq(excess, 0.0, hi, xtol=xtol)
    while k > 0.0 and excess(k) > 0.0:   # brentq's root may lie up to xtol outside
        k = max(k - xtol, 0.0)
    return k


def clamp_section(description: Any, section_index: int, kappa: float, phi: float,
                  strain_max: float, strain_min: float) -> tuple[float, float, bool]:
    """Clamp a section target to the wires' strain window; returns (κ, φ, clamped).

    ``strain_max`` is ε_T − margin (no passive wire stretched beyond it); ``strain_min`` the
    least strain a heated wire reaches against the backbone (Goergen eq. 16/19's ε_min).
    Planar sections keep φ = 0 and a signed κ.
    """
    s = description.sections[section_index]
    if s.planar:
        sign = 1.0 if kappa >= 0.0 else -1.0
        limit = max_kappa(description, section_index, 0.0, strain_max, strain_min, sign)
        if abs(kappa) > limit:
            return sign * limit, 0.0, True
        return kappa, 0.0, False
    if kappa < 0.0:                   # (−κ, φ) is (κ, φ + π)
        kappa, phi = -kappa, phi + math.pi
    phi = math.atan2(math.sin(phi), math.cos(phi))
    limit = max_kappa(description, section_index, phi, strain_max, strain_min)
    if kappa > limit:
        return limit, phi, True
    return kappa, phi, False


def passive_limit_factor(passive_strain: float, strain_limit: float, margin: float) -> float:
    """Share [0, 1] of the pulling wires' current range still allowed.

    1 while the most stretched passive wire is below ``strain_limit − margin``, falling
    linearly to 0 at ``strain_limit`` (ε_T); NaN strain (not measurable) gives 1.
    """
    if not math.isfinite(passive_strain):
        return 1.0
    if margin <= 0.0:
        return 1.0 if passive_strain < strain_limit else 0.0
    return min(max((strain_limit - passive_strain) / margin, 0.0), 1.0)
