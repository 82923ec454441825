"""Self-sensing: each wire's strain (and its section's bending) from its resistance.

An SMA wire's resistance R = ρ(ξ, T)·L²/V changes with its length (volume conserved) and with
its phase and temperature, so R alone determines the strain only up to the thermal hysteresis
of ρ(ξ, T). Three per-wire map kinds, all identified from a calibration run
(:mod:`sma_control.calibration`) and stored as YAML:

``linear``
    ε = c0 + c1·R, the structure of the fish paper's map R = −0.0245·β + 12.5 (β = κℓ/2 in
    degrees, half the central angle). The paper's own coefficients are
    :func:`fish_paper_map` (the baseline).
``branches``
    a cubic in R for the heating branch and another for the cooling branch; the branch follows
    the sign of the filtered dR/dt (falling R = heating), with a hysteresis threshold.
``current``
    a polynomial in R and I² (the current sets the temperature the resistivity depends on),
    which separates the branches without tracking a direction.
``regimes``
    a cubic in R for the driven wire (current above ``i_split``) and another for the passive
    wire at the pre-heat floor: a cold passive wire is all martensite, so its R follows its
    length alone, while a driven wire's strain follows its martensite fraction, and the two
    relations differ by the resistivity change of the transformation.

The self-sensed strain feeds the ``wire_strain`` topic and the ε_T guard; the controller's
setpoints for section targets are strains mapped back to resistances with :meth:`resistance`.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from .errors import CalibrationError

__all__ = ['KINDS', 'WireMap', 'SelfSensing', 'features', 'fish_paper_map', 'PairBending',
           'heat_state',
           'paper_bending_maps',
           'FISH_SLOPE', 'FISH_REST_RESISTANCE']

KINDS = ('linear', 'branches', 'current', 'regimes', 'table', 'thermal')
FISH_SLOPE = -0.0245            # Ω/deg of β (fish paper §3.4, Fig. 12)
FISH_REST_RESISTANCE = 12.5     # Ω at β = 0


def hat_weights(x: NDArray[np.float64], knots: NDArray[np.float64]) -> NDArray[np.float64]:
    """Linear-interpolation weights (m, k) of points ``x`` on increasing ``knots`` (clamped)."""
    x = np.clip(np.asarray(x, dtype=float), knots[0], knots[-1])
    j = np.clip(np.searchsorted(knots, x, side='right') - 1, 0, knots.size - 2)
    frac = (x - knots[j]) / (knots[j + 1] - knots[j])
    w = np.zeros((x.size, knots.size))
    rows = np.arange(x.size)
    w[rows, j] = 1.0 - frac
    w[rows, j + 1] += frac
    return w


def _segment(knots: list[float], x: float) -> tuple[int, float]:
    """Interval index and fraction of ``x`` on increasing ``knots`` (clamped), as
    :func:`hat_weights` for one point."""
    x = min(max(x, knots[0]), knots[-1])
    j = min(max(bisect_right(knots, x) - 1, 0), len(knots) - 2)
    return j, (x - knots[j]) / (knots[j + 1] - knots[j])


def heat_state(resistance: ArrayLike, current: ArrayLike, dt: float, time_constant: float
               ) -> NDArray[np.float64]:
    """Heat state h [W] of a wire along a record: its Joule power I²R low-passed with its
    thermal time constant (zero before the first sample; an unmeasurable R repeats the last
    finite one), the series :class:`SelfSensing` computes sample by sample."""
    r = np.asarray(resistance, dtype=float)
    fill = np.where(np.isfinite(r), np.arange(r.size), 0)
    r = r[np.maximum.accumulate(fill)]
    power = np.nan_to_num(np.asarray(current, dtype=float) ** 2 * r, nan=0.0)
    a = -math.expm1(-dt / time_constant)
    return lfilter([a], [1.0, a - 1.0], power)


def table_features(r: NDArray[np.float64], i: NDArray[np.float64], r_knots: NDArray[np.float64],
                   i_knots: NDArray[np.float64]) -> NDArray[np.float64]:
    """Bilinear weights (m, nr·ni) of points (r, i) on a knot grid (row-major in r)."""
    wr = hat_weights(r, r_knots)
    wi = hat_weights(i, i_knots)
    return (wr[:, :, None] * wi[:, None, :]).reshape(r.size, -1)


def features(kind: str, r: ArrayLike, i: ArrayLike) -> NDArray[np.float64]:
    """Regressors of a map kind, shape (m, p), from centred resistance ``r`` and scaled
    current ``i`` (see :class:`WireMap`: ``r_ref``, ``r_scale``, ``i_scale``)."""
    r = np.atleast_1d(np.asarray(r, dtype=float))
    i2 = np.atleast_1d(np.asarray(i, dtype=float)) ** 2
    if kind == 'linear':
        return np.stack([np.ones_like(r), r], axis=-1)
    if kind in ('branches', 'regimes'):
        return np.stack([np.ones_like(r), r, r * r, r ** 3], axis=-1)
    if kind == 'current':
        return np.stack([np.ones_like(r), r, r * r, i2, r * i2, i2 * i2], axis=-1)
    raise CalibrationError(f'unknown map kind {kind!r}; kinds: {KINDS!r}')


@dataclass(frozen=True)
class WireMap:
    """Resistance → strain map of one wire.

    Attributes
    ----------
    wire : str
    kind : str
        One of :data:`KINDS`.
    r_ref, r_scale : float
        Centring of R [Ω]: the regressors use x = (R − r_ref)/r_scale; ``thermal``: r_ref is
        the rest resistance R_rest [Ω] (straight, cold, at ``prestrain``).
    i_scale : float
        Scaling of the current [A] (regressors use I/i_scale).
    coefficients : tuple of float
        ``linear``/``current``: one set; ``branches``: heating set.
    cooling : tuple of float
        ``branches``: cooling set; ``regimes``: passive set.
    i_split : float
        ``regimes``: current [A] above which the wire counts as driven.
    strain_range : (float, float)
        Strain range of the calibration data [1]; outputs are clipped to it (a polynomial must
        not extrapolate).
    r_range : (float, float)
        Resistance range of the calibration data [Ω]; outside it the map extrapolates.
    rms, max_error : float
        Strain error of the fit on its calibration data [1].
    r_knots, i_knots : tuple of float
        ``table``: knots of the centred R and the scaled current; ``thermal``: r_knots are the
        heat-state knots [W] of the correction table c(h) (``coefficients``, [1]).
    prestrain : float
        ``thermal``: the installed strain ε_pre the rest resistance belongs to [1].
    time_constant : float
        ``thermal``: thermal time constant of the wire [s] (the heat-state filter).
    """

    wire: str
    kind: str
    r_ref: float
    r_scale: float
    coefficients: tuple[float, ...]
    cooling: tuple[float, ...] = ()
    i_scale: float = 1.0
    r_range: tuple[float, float] = (-math.inf, math.inf)
    rms: float = float('nan')
    max_error: float = float('nan')
    i_split: float = float('nan')
    strain_range: tuple[float, float] = (-math.inf, math.inf)
    r_knots: tuple[float, ...] = ()
    i_knots: tuple[float, ...] = ()
    prestrain: float = float('nan')
    time_constant: float = float('nan')

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise CalibrationError(f'wire {self.wire!r}: unknown map kind {self.kind!r}')
        if self.kind == 'thermal':
            n = len(self.r_knots)
            if n < 2 or not (math.isfinite(self.prestrain) and self.time_constant > 0.0
                             and self.r_ref > 0.0):
                raise CalibrationError(f'wire {self.wire!r}: thermal map needs >= 2 heat '
                                       f'knots, a prestrain, a time constant > 0 s and a rest '
                                       f'resistance > 0, got {self.r_knots!r}, '
                                       f'{self.prestrain!r}, {self.time_constant!r}, '
                                       f'{self.r_ref!r}')
        elif self.kind == 'table':
            n = len(self.r_knots) * len(self.i_knots)
            if len(self.r_knots) < 2 or len(self.i_knots) < 2:
                raise CalibrationError(f'wire {self.wire!r}: table map needs >= 2 knots per '
                                       f'axis, got {self.r_knots!r} x {self.i_knots!r}')
        else:
            n = features(self.kind, [0.0], [0.0]).shape[1]
        two = self.kind in ('branches', 'regimes')
        if len(self.coefficients) != n or (two and len(self.cooling) != n):
            raise CalibrationError(f'wire {self.wire!r}: {self.kind} map needs {n} '
                                   f'coefficients, got {self.coefficients!r} / {self.cooling!r}')
        if not (self.r_scale > 0.0 and self.i_scale > 0.0):
            raise CalibrationError(f'wire {self.wire!r}: scales must be > 0, got '
                                   f'{self.r_scale!r}, {self.i_scale!r}')
        # plain-float knots and coefficients of the one-sample path (a cache, not a field)
        coef = list(self.coefficients)
        n_i = len(self.i_knots)
        rows = ([coef[k * n_i:(k + 1) * n_i] for k in range(len(self.r_knots))]
                if self.kind == 'table' else coef)
        object.__setattr__(self, '_knots', (list(self.r_knots), list(self.i_knots), rows))

    def strain(self, resistance: ArrayLike, current: ArrayLike = 0.0,
               heating: ArrayLike = True, heat: ArrayLike | None = None
               ) -> NDArray[np.float64]:
        """Strain [1] at resistance [Ω] (and current [A], branch for ``branches``).

        ``heat`` [W]: the heat state of a ``thermal`` map (default: the steady one, I²R).
        """
        r = np.asarray(resistance, dtype=float)
        if r.ndim == 0 and self.kind in ('table', 'linear', 'thermal') \
                and np.ndim(current) == 0 and (heat is None or np.ndim(heat) == 0):
            # one sample (the control loop's case): the same interpolation without the
            # array machinery, ~20x cheaper per call
            return np.array(self.strain_of(float(r), float(current), bool(heating),
                                           None if heat is None else float(heat)))
        if self.kind == 'thermal':
            h = (np.asarray(current, dtype=float) ** 2 * r if heat is None
                 else np.asarray(heat, dtype=float))
            rise = np.interp(h, np.asarray(self.r_knots), np.asarray(self.coefficients))
            # geometry: no clip to the calibration's strain range (the relation holds beyond)
            return (1.0 + self.prestrain) * np.sqrt(r / (self.r_ref * (1.0 + rise))) - 1.0
        x = (r - self.r_ref) / self.r_scale
        i = np.broadcast_to(np.asarray(current, dtype=float), r.shape) / self.i_scale
        if self.kind == 'table':
            f = table_features(x.reshape(-1), np.abs(i.reshape(-1)), np.asarray(self.r_knots),
                               np.asarray(self.i_knots))
        else:
            f = features(self.kind, x.reshape(-1), i.reshape(-1))
        out = f @ np.asarray(self.coefficients)
        if self.kind == 'branches':
            h = np.broadcast_to(np.asarray(heating, dtype=bool), r.shape).reshape(-1)
            out = np.where(h, out, f @ np.asarray(self.cooling))
        elif self.kind == 'regimes':
            driven = np.abs(i.reshape(-1)) * self.i_scale > self.i_split
            out = np.where(driven, out, f @ np.asarray(self.cooling))
        out = np.clip(out, self.strain_range[0], self.strain_range[1])
        return out.reshape(r.shape)

    def strain_of(self, resistance: float, current: float = 0.0, heating: bool = True,
                  heat: float | None = None) -> float:
        """:meth:`strain` [1] of one sample as a float (plain-float arithmetic for the
        ``table``, ``linear`` and ``thermal`` kinds: the control loop's path)."""
        if self.kind in ('table', 'linear', 'thermal'):
            return self._scalar_strain(resistance, current, heat)
        return float(self.strain(resistance, current, heating, heat))

    def _scalar_strain(self, resistance: float, current: float, heat: float | None = None
                       ) -> float:
        """:meth:`strain` of one sample of a ``table``, ``linear`` or ``thermal`` map [1]
        (plain floats)."""
        if self.kind == 'thermal':
            h = current * current * resistance if heat is None else heat
            if math.isnan(h) or math.isnan(resistance):
                return math.nan
            heat_knots, _, rises = self._knots
            j, f = _segment(heat_knots, h)
            rise = (1.0 - f) * rises[j] + f * rises[j + 1]
            ratio = resistance / (self.r_ref * (1.0 + rise))
            return (1.0 + self.prestrain) * math.sqrt(ratio) - 1.0 if ratio >= 0.0 else math.nan
        x = (resistance - self.r_ref) / self.r_scale
        if math.isnan(x):
            return math.nan
        lo, hi = self.strain_range
        if self.kind == 'linear':
            c0, c1 = self.coefficients
            return min(max(c0 + c1 * x, lo), hi)
        r_knots, i_knots, table = self._knots
        i = abs(current) / self.i_scale
        if math.isnan(i):
            return math.nan
        jr, fr = _segment(r_knots, x)
        ji, fi = _segment(i_knots, i)
        row0, row1 = table[jr], table[jr + 1]
        value = ((1.0 - fr) * ((1.0 - fi) * row0[ji] + fi * row0[ji + 1])
                 + fr * ((1.0 - fi) * row1[ji] + fi * row1[ji + 1]))
        return min(max(value, lo), hi)

    def resistance(self, strain: float, current: float = 0.0, heating: bool = True) -> float:
        """Inverse: the resistance [Ω] that reads as ``strain`` (bisection over a wide range).

        Raises
        ------
        CalibrationError
            If the map is not monotone there or the strain is out of its range.
        """
        lo = self.r_ref - 5.0 * self.r_scale
        hi = self.r_ref + 5.0 * self.r_scale
        if math.isfinite(self.r_range[0]):
            span = self.r_range[1] - self.r_range[0]
            lo, hi = self.r_range[0] - 0.5 * span, self.r_range[1] + 0.5 * span
        f_lo = float(self.strain(lo, current, heating)) - strain
        f_hi = float(self.strain(hi, current, heating)) - strain
        if f_lo * f_hi > 0.0:
            raise CalibrationError(f'wire {self.wire!r}: strain {strain!r} is outside the map '
                                   f'range [{f_lo + strain:.5f}, {f_hi + strain:.5f}]')
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            f_mid = float(self.strain(mid, current, heating)) - strain
            if f_mid * f_lo > 0.0:
                lo, f_lo = mid, f_mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    def slope(self, resistance: float, current: float = 0.0) -> float:
        """dε/dR [1/Ω] at a resistance (heating branch)."""
        h = 1e-4 * self.r_scale
        return float((self.strain(resistance + h, current) - self.strain(resistance - h, current))
                     / (2.0 * h))

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {'kind': self.kind, 'r_ref': self.r_ref, 'r_scale': self.r_scale,
                               'i_scale': self.i_scale,
                               'coefficients': [float(c) for c in self.coefficients],
                               'r_range': [float(v) for v in self.r_range],
                               'rms': float(self.rms), 'max_error': float(self.max_error)}
        if self.cooling:
            out['cooling'] = [float(c) for c in self.cooling]
        if math.isfinite(self.i_split):
            out['i_split'] = float(self.i_split)
        if math.isfinite(self.strain_range[0]):
            out['strain_range'] = [float(v) for v in self.strain_range]
        if self.r_knots:
            out['r_knots'] = [float(v) for v in self.r_knots]
        if self.i_knots:
            out['i_knots'] = [float(v) for v in self.i_knots]
        if self.kind == 'thermal':
            out['prestrain'] = float(self.prestrain)
            out['time_constant'] = float(self.time_constant)
        return out

    @classmethod
    def from_dict(cls, wire: str, raw: Mapping[str, Any]) -> 'WireMap':
        try:
            return cls(wire=wire, kind=raw['kind'], r_ref=float(raw['r_ref']),
                       r_scale=float(raw['r_scale']), i_scale=float(raw.get('i_scale', 1.0)),
                       coefficients=tuple(float(c) for c in raw['coefficients']),
                       cooling=tuple(float(c) for c in raw.get('cooling', ())),
                       r_range=tuple(float(v) for v in
                                     raw.get('r_range', (-math.inf, math.inf))),
                       rms=float(raw.get('rms', math.nan)),
                       max_error=float(raw.get('max_error', math.nan)),
                       i_split=float(raw.get('i_split', math.nan)),
                       strain_range=tuple(float(v) for v in
                                          raw.get('strain_range', (-math.inf, math.inf))),
                       r_knots=tuple(float(v) for v in raw.get('r_knots', ())),
                       i_knots=tuple(float(v) for v in raw.get('i_knots', ())),
                       prestrain=float(raw.get('prestrain', math.nan)),
                       time_constant=float(raw.get('time_constant', math.nan)))
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(f'wire {wire!r}: bad map entry {dict(raw)!r}: {exc}') \
                from None


def fish_paper_map(description: Any, wire_id: str) -> 'LinearBendingMap':
    """The fish paper's linear map R = −0.0245·β + 12.5 for one wire (the baseline)."""
    return LinearBendingMap(description, wire_id)


def paper_bending_maps(description: Any, slope: float = FISH_SLOPE,
                       r0: float = FISH_REST_RESISTANCE) -> dict[str, WireMap]:
    """The fish paper's R = slope·β + r0 as bending maps (R → |κℓ| = 2β [rad]) for every
    wire of an antagonistic pair."""
    c1 = 2.0 * math.radians(1.0) / slope              # rad of κℓ per Ω
    pairs = PairBending(description)
    out = {}
    for plus, minus in pairs.pairs.values():
        for j in (plus, minus):
            wid = description.wire_ids[j]
            out[wid] = WireMap(wid, 'linear', r0, 1.0, (0.0, c1), strain_range=(0.0, math.pi))
    return out


class LinearBendingMap:
    """R = slope·β + r0 with β = κℓ/2 [deg] (the fish paper's Fig. 12 map) as a strain map.

    The pulling wire's β maps to its section's κ, then to the wire's strain through
    :func:`sma_kinematics.mappings.wire_strains` (the wire bends its section towards itself).
    """

    def __init__(self, description: Any, wire_id: str, slope: float = FISH_SLOPE,
                 r0: float = FISH_REST_RESISTANCE):
        from sma_kinematics.arc import Arc
        from sma_kinematics.mappings import wire_strains

        self.wire = wire_id
        self.slope = slope
        self.r0 = r0
        wires = description.wire_ids
        j = wires.index(wire_id)
        w = description.wires[j]
        sec_i = description.section_ids.index(w.section)
        sec = description.sections[sec_i]
        self.length = sec.length
        self._sign = 1.0 if math.cos(w.angle) >= 0.0 else -1.0
        betas = np.radians(np.linspace(0.0, 60.0, 241))
        eps = []
        for b in betas:
            arcs = [Arc(0.0, 0.0, s.length) for s in description.sections]
            arcs[sec_i] = Arc(self._sign * 2.0 * b / sec.length, 0.0 if sec.planar else w.angle,
                              sec.length)
            eps.append(float(wire_strains(description, arcs)[j]))
        self._beta_deg = np.degrees(betas)
        self._eps = np.asarray(eps)

    def beta_deg(self, resistance: ArrayLike) -> NDArray[np.float64]:
        """β [deg] (half the central angle) read from R [Ω]."""
        return (np.asarray(resistance, dtype=float) - self.r0) / self.slope

    def strain(self, resistance: ArrayLike, current: ArrayLike = 0.0,
               heating: ArrayLike = True) -> NDArray[np.float64]:
        """The pulling wire's strain [1] at R [Ω]."""
        return np.interp(self.beta_deg(resistance), self._beta_deg, self._eps)

    def resistance(self, strain: float, current: float = 0.0, heating: bool = True) -> float:
        """R [Ω] for a strain of the pulling wire (beyond the chord's crossover angle, where
        the strain falls monotonically with β)."""
        beta = float(np.interp(strain, self._eps[::-1], self._beta_deg[::-1]))
        return self.r0 + self.slope * beta


@dataclass
class SelfSensing:
    """The maps of all wires of a robot, with the per-wire branch state.

    Parameters
    ----------
    wire_ids : sequence of str
        Description order.
    maps : mapping wire id → WireMap
        Missing wires read NaN strain.
    branch_threshold : float
        |dR/dt| [Ω/s] of the filtered resistance beyond which the branch switches.
    filter_time : float
        Time constant [s] of the dR/dt filter.
    bending_maps : mapping wire id → WireMap
        For wires of antagonistic pairs: R (and I) → |κℓ| [rad] of the section while this
        wire is the pulling one (see :class:`PairBending`).
    heating_currents, cooling_currents : mapping wire id → WireMap
        R [Ω] → the steady current [A] that holds that resistance on the heating (cooling)
        branch of the pulling wire: the hysteresis-aware feed-forward of a resistance loop
        (:func:`sma_control.calibration.steady_maps`).
    """

    wire_ids: Sequence[str]
    maps: Mapping[str, WireMap]
    branch_threshold: float = 0.05
    filter_time: float = 0.1
    source: str = ''
    bending_maps: Mapping[str, WireMap] = field(default_factory=dict)
    heating_currents: Mapping[str, WireMap] = field(default_factory=dict)
    cooling_currents: Mapping[str, WireMap] = field(default_factory=dict)
    _state: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        unknown = set(self.maps) - set(self.wire_ids)
        if unknown:
            raise CalibrationError(f'calibration names unknown wires {sorted(unknown)!r}; '
                                   f'robot wires: {list(self.wire_ids)!r}')
        self.reset()

    def reset(self) -> None:
        """Forget branch history (all wires on the heating branch)."""
        n = len(self.wire_ids)
        self._state = {'r': np.full(n, np.nan), 'rate': np.zeros(n),
                       'heating': np.ones(n, dtype=bool), 'heat': np.zeros(n)}

    @property
    def heating(self) -> NDArray[np.bool_]:
        """Branch of every wire (True = heating)."""
        return self._state['heating'].copy()

    def update(self, resistance: ArrayLike, current: ArrayLike, dt: float
               ) -> NDArray[np.float64]:
        """Self-sensed strain [1] of every wire; NaN where R is NaN or the wire has no map."""
        r = np.asarray(resistance, dtype=float)
        i = np.asarray(current, dtype=float)
        st = self._state
        if dt > 0.0:
            ok = np.isfinite(r) & np.isfinite(st['r'])
            rate = np.where(ok, (r - st['r']) / dt, 0.0)
            a = dt / (self.filter_time + dt)
            st['rate'] = np.where(ok, st['rate'] + a * (rate - st['rate']), st['rate'])
            st['heating'] = np.where(st['rate'] < -self.branch_threshold, True,
                                     np.where(st['rate'] > self.branch_threshold, False,
                                              st['heating']))
            st['r'] = np.where(np.isfinite(r), r, st['r'])
        out = np.full(r.shape, np.nan)
        for j, wid in enumerate(self.wire_ids):
            m = self.maps.get(wid)
            if m is None:
                continue
            i_j = i[j] if math.isfinite(i[j]) else 0.0
            if m.kind == 'thermal' and dt > 0.0:
                # first-order heat balance (as heat_state): h follows the Joule power with
                # the wire's time constant; the last finite R stands in while R is unmeasurable
                r_j = r[j] if math.isfinite(r[j]) else st['r'][j]
                power = i_j * i_j * r_j if math.isfinite(r_j) else 0.0
                st['heat'][j] += -math.expm1(-dt / m.time_constant) * (power - st['heat'][j])
            if math.isfinite(r[j]):
                out[j] = m.strain_of(float(r[j]), float(i_j), bool(st['heating'][j]),
                                     float(st['heat'][j]) if m.kind == 'thermal' else None)
        return out

    # persistence ---------------------------------------------------------------------------
    def to_yaml(self, path: Path, robot_id: str, meta: Mapping[str, Any] | None = None) -> None:
        """Write the calibration file the controller loads."""
        doc = {'robot': robot_id, 'branch_threshold': self.branch_threshold,
               'filter_time': self.filter_time, 'meta': dict(meta or {}),
               'wires': {w: self.maps[w].to_dict() for w in self.wire_ids if w in self.maps}}
        if self.bending_maps:
            doc['bending'] = {w: m.to_dict() for w, m in self.bending_maps.items()}
        for key, maps in (('heating_current', self.heating_currents),
                          ('cooling_current', self.cooling_currents)):
            if maps:
                doc[key] = {w: m.to_dict() for w, m in maps.items()}
        Path(path).write_text(yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')

    @classmethod
    def from_yaml(cls, path: Path | str, description: Any) -> 'SelfSensing':
        """Load a calibration file for ``description`` (robot id and wire ids are checked)."""
        try:
            doc = yaml.safe_load(Path(path).read_text(encoding='utf-8'))
        except OSError as exc:
            raise CalibrationError(f'cannot read calibration {str(path)!r}: {exc.strerror}') \
                from None
        except yaml.YAMLError as exc:
            raise CalibrationError(f'calibration {str(path)!r} is not YAML: {exc}') from None
        if not isinstance(doc, Mapping) or 'wires' not in doc:
            raise CalibrationError(f'calibration {str(path)!r}: no wires mapping')
        if doc.get('robot') != description.id:
            raise CalibrationError(f'calibration {str(path)!r} is for robot '
                                   f'{doc.get("robot")!r}, not {description.id!r}')
        maps = {w: WireMap.from_dict(w, raw) for w, raw in doc['wires'].items()}
        bending = {w: WireMap.from_dict(w, raw) for w, raw in (doc.get('bending') or {}).items()}
        heat, cool = ({w: WireMap.from_dict(w, raw) for w, raw in (doc.get(k) or {}).items()}
                      for k in ('heating_current', 'cooling_current'))
        return cls(description.wire_ids, maps, bending_maps=bending, heating_currents=heat,
                   cooling_currents=cool,
                   branch_threshold=float(doc.get('branch_threshold', 0.05)),
                   filter_time=float(doc.get('filter_time', 0.1)), source=str(path))


class PairBending:
    """Bending of antagonistic-pair sections from the pulling wire's sensed strain alone.

    A wire guided only at its ends is a chord of its section: bending shortens it either way
    (chord/arc, the fish paper's Fig. 5), and only its small offset from the neutral fibre
    tells the directions apart. The passive wire of a bent pair is therefore slack or nearly
    so and its resistance says little; the pulling wire -- the one with the lower sensed
    strain -- gives |θ| through its monotone path-length relation (tabulated from
    :func:`sma_kinematics.mappings.wire_strains`), and its side gives the sign.
    """

    def __init__(self, description: Any, max_angle: float = math.radians(120.0)):
        from sma_kinematics.mappings import wire_strains

        self.description = description
        self.pairs: dict[int, tuple[int, int]] = {}
        self._tables: dict[int, tuple[NDArray, NDArray, NDArray]] = {}
        self._convex: dict[int, tuple[NDArray, NDArray]] = {}
        wires = description.wires
        thetas = np.linspace(0.0, max_angle, 481)
        for i, sec in enumerate(description.sections):
            idx = [j for j, w in enumerate(wires) if w.section == sec.id]
            plus = [j for j in idx if math.cos(wires[j].angle) > 0.5]
            minus = [j for j in idx if math.cos(wires[j].angle) < -0.5]
            if not (sec.planar and len(idx) == 2 and len(plus) == 1 and len(minus) == 1):
                continue
            self.pairs[i] = (plus[0], minus[0])
            arcs = np.zeros((thetas.size, len(description.sections), 3))
            arcs[:, :, 2] = [s.length for s in description.sections]
            arcs[:, i, 0] = thetas / sec.length
            e_plus = np.asarray(wire_strains(description, arcs))[:, plus[0]]
            arcs[:, i, 0] = -thetas / sec.length
            e_minus = np.asarray(wire_strains(description, arcs))[:, minus[0]]
            self._tables[i] = (thetas, e_plus, e_minus)
            # the convex-side wire of each direction: the plus wire bent away (-theta) and the
            # minus wire bent away (+theta)
            c_plus = np.asarray(wire_strains(description, arcs))[:, plus[0]]
            arcs[:, i, 0] = thetas / sec.length
            c_minus = np.asarray(wire_strains(description, arcs))[:, minus[0]]
            self._convex[i] = (c_plus, c_minus)

    def section_strains(self, i: int, theta: float) -> tuple[float, float]:
        """Strains [1] of the (plus, minus) wire of pair section i bent to the central angle
        ``theta`` [rad] (signed, towards the plus wire when positive), from the geometry."""
        thetas, e_plus, e_minus = self._tables[i]
        c_plus, c_minus = self._convex[i]
        a = abs(theta)
        if theta >= 0.0:
            return float(np.interp(a, thetas, e_plus)), float(np.interp(a, thetas, c_minus))
        return float(np.interp(a, thetas, c_plus)), float(np.interp(a, thetas, e_minus))

    def sensed_bending(self, resistance: ArrayLike, current: ArrayLike,
                       bending_maps: Mapping[str, WireMap] | None) -> dict[int, float]:
        """Central angle κℓ [rad] (signed; NaN if unknown) of every pair section whose two
        wires have calibrated bending maps, from the measured sample alone: the pulling wire
        is chosen by the measured currents (else the larger map reading, see
        :meth:`bending`) and read through its (R, I) map -- no branch or command history."""
        if not bending_maps:
            return {}
        ids = self.description.wire_ids
        nan = np.full(len(ids), np.nan)
        return {i: theta for i, theta in self.bending(nan, resistance, current,
                                                      bending_maps).items()
                if ids[self.pairs[i][0]] in bending_maps and ids[self.pairs[i][1]] in bending_maps}

    def pair_strains(self, strains: ArrayLike, bending: Mapping[int, float]
                     ) -> NDArray[np.float64]:
        """The strains with both wires of every pair section in ``bending`` (section index →
        central angle [rad], e.g. :meth:`sensed_bending`) replaced by that bending's geometry,
        so that they are consistent with it; NaN angles keep the per-wire strains."""
        out = np.array(strains, dtype=float)
        for i, theta in bending.items():
            if math.isfinite(theta):
                plus, minus = self.pairs[i]
                out[plus], out[minus] = self.section_strains(i, theta)
        return out

    def bending(self, strains: ArrayLike, resistance: ArrayLike | None = None,
                current: ArrayLike | None = None,
                bending_maps: Mapping[str, WireMap] | None = None) -> dict[int, float]:
        """Central angle κℓ [rad] (signed) of every pair section; NaN if unknown.

        With ``bending_maps`` (calibrated R, I → |κℓ| of the pulling wire) and the measured
        resistance and current, the pulling wire -- the one carrying clearly more current,
        else the one whose map reads the larger bending -- gives the angle through its map;
        without maps the strains are used as described in the class docstring.
        """
        eps = np.asarray(strains, dtype=float)
        ids = self.description.wire_ids
        out = {}
        for i, (plus, minus) in self.pairs.items():
            if bending_maps and resistance is not None and current is not None \
                    and ids[plus] in bending_maps and ids[minus] in bending_maps:
                r = np.asarray(resistance, dtype=float)
                c = np.abs(np.asarray(current, dtype=float))
                read = [bending_maps[ids[k]].strain_of(float(r[k]), float(c[k]))
                        if math.isfinite(r[k]) else math.nan for k in (plus, minus)]
                if c[plus] > 1.5 * c[minus]:
                    theta, sign = read[0], 1.0
                elif c[minus] > 1.5 * c[plus]:
                    theta, sign = read[1], -1.0
                elif not (math.isfinite(read[0]) or math.isfinite(read[1])):
                    theta, sign = math.nan, 1.0
                else:
                    # neither pulls (both at the floor, relaxing): the wire on the concave side
                    # is the shorter one for its map, i.e. the one reading the larger bending
                    # (the measured sample decides, not the per-wire strain maps' noise)
                    theta, sign = ((read[0], 1.0) if not read[1] > read[0] else (read[1], -1.0))
                out[i] = sign * max(theta, 0.0) if math.isfinite(theta) else math.nan
                continue
            thetas, e_plus, e_minus = self._tables[i]
            a, b = eps[plus], eps[minus]
            if not (math.isfinite(a) and math.isfinite(b)):
                out[i] = math.nan
            elif a <= b:
                out[i] = float(np.interp(a, e_plus[::-1], thetas[::-1]))
            else:
                out[i] = -float(np.interp(b, e_minus[::-1], thetas[::-1]))
        return out
