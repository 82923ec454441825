"""Calibrated maps of one wire: its resistance (and current) to a value, one class per kind.

A map reads the wire's resistance R [Ω] -- with its current I [A] and, for some kinds, its
branch or heat state -- as the quantity it was fitted to: the wire's strain [1] (the
self-sensing maps), its section's bending |κℓ| [rad] while it pulls (bending maps), or the
steady current [A] that holds R (the pair law's steady tables). :meth:`WireMap.value` reads
it; :meth:`WireMap.resistance` inverts it. The kinds, by their name in a calibration file:

``linear``
    v = c0 + c1·x, x = (R − r_ref)/r_scale: the fish paper's map R = −0.0245·β + 12.5.
``branches``
    a cubic in x for the heating branch and another for the cooling branch.
``current``
    a polynomial in x and I² (the current sets the temperature the resistivity depends on).
``regimes``
    a cubic in x for the driven wire (current above ``i_split``) and another for the passive
    wire at the pre-heat floor (all martensite: R follows the length alone).
``table``
    bilinear interpolation on a grid of x and I/i_scale (a monotone table has two current
    knots and one column per R knot).
``thermal``
    geometry with a heat correction: ε = (1 + ε_pre)·sqrt(R / (R_rest·(1 + c(h)))) − 1, h the
    wire's heat state (Joule power low-passed with its time constant), c(h) a table.

:data:`MAP_KINDS` is the registry; :func:`make_map` and :meth:`WireMap.from_dict` build a map
of any kind by name. The YAML keys are those of the calibration files already written.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import CalibrationError

__all__ = ['WireMap', 'LinearMap', 'BranchesMap', 'CurrentMap', 'RegimesMap', 'TableMap',
           'ThermalMap', 'MAP_KINDS', 'KINDS', 'make_map', 'features', 'hat_weights',
           'interp_scalar', 'table_features']

_INF_RANGE = (-math.inf, math.inf)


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


class _Knots:
    """Increasing knots as plain floats with their steps: the one-point lookups of the control
    loop's path (:meth:`segment`)."""

    __slots__ = ('knots', 'steps', 'lo', 'hi', 'last')

    def __init__(self, knots: tuple[float, ...]) -> None:
        self.knots = [float(k) for k in knots]
        self.steps = [b - a for a, b in zip(self.knots, self.knots[1:])]
        self.lo, self.hi = self.knots[0], self.knots[-1]
        self.last = len(self.knots) - 2

    def segment(self, x: float) -> tuple[int, float]:
        """Interval index and fraction of ``x`` (not NaN; clamped to the knots), as
        :func:`hat_weights` for one point."""
        if x < self.lo:
            x = self.lo
        elif x > self.hi:
            x = self.hi
        j = bisect_right(self.knots, x) - 1
        if j > self.last:
            j = self.last
        return j, (x - self.knots[j]) / self.steps[j]


def interp_scalar(x: float, xs: list[float], ys: list[float]) -> float:
    """``numpy.interp(x, xs, ys)`` for one float on plain lists (increasing ``xs``): the same
    arithmetic, without the array round trip of a scalar call."""
    if math.isnan(x):
        return math.nan
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    j = bisect_right(xs, x) - 1
    slope = (ys[j + 1] - ys[j]) / (xs[j + 1] - xs[j])
    return slope * (x - xs[j]) + ys[j]


def table_features(r: NDArray[np.float64], i: NDArray[np.float64], r_knots: NDArray[np.float64],
                   i_knots: NDArray[np.float64]) -> NDArray[np.float64]:
    """Bilinear weights (m, nr·ni) of points (r, i) on a knot grid (row-major in r)."""
    wr = hat_weights(r, r_knots)
    wi = hat_weights(i, i_knots)
    return (wr[:, :, None] * wi[:, None, :]).reshape(r.size, -1)


def features(kind: str, r: ArrayLike, i: ArrayLike) -> NDArray[np.float64]:
    """Regressors of a polynomial map kind, shape (m, p), from centred resistance ``r`` and
    scaled current ``i`` (see :class:`WireMap`: ``r_ref``, ``r_scale``, ``i_scale``)."""
    r = np.atleast_1d(np.asarray(r, dtype=float))
    i2 = np.atleast_1d(np.asarray(i, dtype=float)) ** 2
    if kind == 'linear':
        return np.stack([np.ones_like(r), r], axis=-1)
    if kind in ('branches', 'regimes'):
        return np.stack([np.ones_like(r), r, r * r, r ** 3], axis=-1)
    if kind == 'current':
        return np.stack([np.ones_like(r), r, r * r, i2, r * i2, i2 * i2], axis=-1)
    raise CalibrationError(f'no regressors for map kind {kind!r}; polynomial kinds: '
                           f"('linear', 'branches', 'current', 'regimes')")


def _floats(raw: Mapping[str, Any], key: str, default: Any = ()) -> tuple[float, ...]:
    return tuple(float(v) for v in raw.get(key, default))


@dataclass(frozen=True)
class WireMap:
    """Resistance (and current) → value map of one wire; one subclass per kind.

    Attributes
    ----------
    wire : str
    r_ref, r_scale : float
        Centring of R [Ω]: the regressors use x = (R − r_ref)/r_scale.
    coefficients : tuple of float
        The kind's coefficients (its docstring says which).
    i_scale : float
        Scaling of the current [A] (regressors use I/i_scale).
    r_range : (float, float)
        Resistance range of the calibration data [Ω]; outside it the map extrapolates.
    rms, max_error : float
        Error of the fit on its calibration data, in the map's unit.
    strain_range : (float, float)
        Value range of the calibration data; outputs are clipped to it (a polynomial must
        not extrapolate).
    """

    kind: ClassVar[str] = ''

    wire: str
    r_ref: float
    r_scale: float
    coefficients: tuple[float, ...]
    i_scale: float = 1.0
    r_range: tuple[float, float] = _INF_RANGE
    rms: float = float('nan')
    max_error: float = float('nan')
    strain_range: tuple[float, float] = _INF_RANGE

    def __post_init__(self) -> None:
        n = self.n_coefficients()
        if len(self.coefficients) != n:
            raise CalibrationError(f'wire {self.wire!r}: {self.kind} map needs {n} '
                                   f'coefficients, got {self.coefficients!r}')
        if not (self.r_scale > 0.0 and self.i_scale > 0.0):
            raise CalibrationError(f'wire {self.wire!r}: scales must be > 0, got '
                                   f'{self.r_scale!r}, {self.i_scale!r}')

    def n_coefficients(self) -> int:
        """How many coefficients the kind has."""
        return features(self.kind, [0.0], [0.0]).shape[1]

    # reading -----------------------------------------------------------------------------
    def value(self, resistance: ArrayLike, current: ArrayLike = 0.0,
              heating: ArrayLike = True, heat: ArrayLike | None = None
              ) -> NDArray[np.float64]:
        """The map's value at resistance [Ω] and current [A] (arrays broadcast).

        ``heating``: the branch of a ``branches`` map; ``heat`` [W]: the heat state of a
        ``thermal`` map (default: the steady one, I²R).
        """
        r = np.asarray(resistance, dtype=float)
        if r.ndim == 0 and np.ndim(current) == 0 and (heat is None or np.ndim(heat) == 0):
            return np.array(self.value_of(float(r), float(current), bool(heating),
                                          None if heat is None else float(heat)))
        i = np.broadcast_to(np.asarray(current, dtype=float), r.shape)
        out = self._values(r.reshape(-1), i.reshape(-1),
                           np.broadcast_to(np.asarray(heating, dtype=bool), r.shape).reshape(-1),
                           None if heat is None else
                           np.broadcast_to(np.asarray(heat, dtype=float), r.shape).reshape(-1))
        return out.reshape(r.shape)

    def value_of(self, resistance: float, current: float = 0.0, heating: bool = True,
                 heat: float | None = None) -> float:
        """:meth:`value` of one sample as a float (the control loop's path)."""
        return float(self._values(np.array([resistance]), np.array([current]),
                                  np.array([heating]),
                                  None if heat is None else np.array([heat]))[0])

    def _x(self, r: NDArray[np.float64]) -> NDArray[np.float64]:
        return (r - self.r_ref) / self.r_scale

    def _values(self, r: NDArray[np.float64], i: NDArray[np.float64],
                heating: NDArray[np.bool_], heat: NDArray[np.float64] | None
                ) -> NDArray[np.float64]:
        """Values of flat arrays of samples, clipped to the calibration's range."""
        f = features(self.kind, self._x(r), i / self.i_scale)
        return np.clip(f @ np.asarray(self.coefficients), *self.strain_range)

    def resistance(self, value: float, current: float = 0.0, heating: bool = True) -> float:
        """Inverse: the resistance [Ω] that reads as ``value`` (bisection over a wide range).

        Raises
        ------
        CalibrationError
            If the map is not monotone there or the value is out of its range.
        """
        lo = self.r_ref - 5.0 * self.r_scale
        hi = self.r_ref + 5.0 * self.r_scale
        if math.isfinite(self.r_range[0]):
            span = self.r_range[1] - self.r_range[0]
            lo, hi = self.r_range[0] - 0.5 * span, self.r_range[1] + 0.5 * span
        f_lo = self.value_of(lo, current, heating) - value
        f_hi = self.value_of(hi, current, heating) - value
        if f_lo * f_hi > 0.0:
            raise CalibrationError(f'wire {self.wire!r}: value {value!r} is outside the map '
                                   f'range [{f_lo + value:.5f}, {f_hi + value:.5f}]')
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            f_mid = self.value_of(mid, current, heating) - value
            if f_mid * f_lo > 0.0:
                lo, f_lo = mid, f_mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    def slope(self, resistance: float, current: float = 0.0) -> float:
        """d(value)/dR [per Ω] at a resistance (heating branch)."""
        h = 1e-4 * self.r_scale
        return (self.value_of(resistance + h, current)
                - self.value_of(resistance - h, current)) / (2.0 * h)

    # persistence -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The map as a calibration file entry."""
        out: dict[str, Any] = {'kind': self.kind, 'r_ref': self.r_ref, 'r_scale': self.r_scale,
                               'i_scale': self.i_scale,
                               'coefficients': [float(c) for c in self.coefficients],
                               'r_range': [float(v) for v in self.r_range],
                               'rms': float(self.rms), 'max_error': float(self.max_error)}
        out.update(self._extra_dict())
        if math.isfinite(self.strain_range[0]):
            out['strain_range'] = [float(v) for v in self.strain_range]
        return out

    def _extra_dict(self) -> dict[str, Any]:
        return {}

    @classmethod
    def _extra_fields(cls, raw: Mapping[str, Any]) -> dict[str, Any]:
        return {}

    @classmethod
    def from_dict(cls, wire: str, raw: Mapping[str, Any]) -> 'WireMap':
        """A map of the kind ``raw['kind']`` from its calibration file entry.

        Raises
        ------
        CalibrationError
            On an unknown kind or a missing or bad value (the message names the wire).
        """
        try:
            kind = MAP_KINDS[raw['kind']]
        except KeyError:
            raise CalibrationError(f'wire {wire!r}: unknown map kind '
                                   f'{dict(raw).get("kind")!r}; kinds: {KINDS!r}') from None
        except TypeError:
            raise CalibrationError(f'wire {wire!r}: bad map entry {raw!r}') from None
        try:
            return kind(wire=wire, r_ref=float(raw['r_ref']), r_scale=float(raw['r_scale']),
                        i_scale=float(raw.get('i_scale', 1.0)),
                        coefficients=_floats(raw, 'coefficients', raw['coefficients']),
                        r_range=_floats(raw, 'r_range', _INF_RANGE),
                        rms=float(raw.get('rms', math.nan)),
                        max_error=float(raw.get('max_error', math.nan)),
                        strain_range=_floats(raw, 'strain_range', _INF_RANGE),
                        **kind._extra_fields(raw))
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(f'wire {wire!r}: bad map entry {dict(raw)!r}: {exc}') \
                from None


@dataclass(frozen=True)
class LinearMap(WireMap):
    """v = c0 + c1·x (``coefficients`` = (c0, c1))."""

    kind: ClassVar[str] = 'linear'

    def value_of(self, resistance: float, current: float = 0.0, heating: bool = True,
                 heat: float | None = None) -> float:
        x = (resistance - self.r_ref) / self.r_scale
        if math.isnan(x):
            return math.nan
        c0, c1 = self.coefficients
        value = c0 + c1 * x
        lo, hi = self.strain_range
        return lo if value < lo else hi if value > hi else value     # min(max(v, lo), hi)


@dataclass(frozen=True)
class CurrentMap(WireMap):
    """v = polynomial in x and (I/i_scale)² (6 coefficients: 1, x, x², i², x·i², i⁴)."""

    kind: ClassVar[str] = 'current'


@dataclass(frozen=True, kw_only=True)
class BranchesMap(WireMap):
    """A cubic in x for the heating branch (``coefficients``) and one for the cooling branch
    (``cooling``); the caller tracks the branch."""

    kind: ClassVar[str] = 'branches'
    cooling: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        if len(self.cooling) != len(self.coefficients):
            raise CalibrationError(f'wire {self.wire!r}: {self.kind} map needs '
                                   f'{len(self.coefficients)} cooling coefficients, got '
                                   f'{self.cooling!r}')

    def _select(self, i: NDArray[np.float64], heating: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """Which samples use ``coefficients`` (the others ``cooling``)."""
        return heating

    def _values(self, r: NDArray[np.float64], i: NDArray[np.float64],
                heating: NDArray[np.bool_], heat: NDArray[np.float64] | None
                ) -> NDArray[np.float64]:
        f = features(self.kind, self._x(r), i / self.i_scale)
        out = np.where(self._select(i, heating), f @ np.asarray(self.coefficients),
                       f @ np.asarray(self.cooling))
        return np.clip(out, *self.strain_range)

    def _extra_dict(self) -> dict[str, Any]:
        return {'cooling': [float(c) for c in self.cooling]}

    @classmethod
    def _extra_fields(cls, raw: Mapping[str, Any]) -> dict[str, Any]:
        return {'cooling': _floats(raw, 'cooling')}


@dataclass(frozen=True, kw_only=True)
class RegimesMap(BranchesMap):
    """A cubic in x for the driven wire (``coefficients``, |I| > ``i_split`` [A]) and one for
    the passive wire (``cooling``: the passive set)."""

    kind: ClassVar[str] = 'regimes'
    i_split: float = float('nan')

    def __post_init__(self) -> None:
        super().__post_init__()
        if not math.isfinite(self.i_split):
            raise CalibrationError(f'wire {self.wire!r}: regimes map needs i_split [A], got '
                                   f'{self.i_split!r}')

    def _select(self, i: NDArray[np.float64], heating: NDArray[np.bool_]) -> NDArray[np.bool_]:
        return np.abs(i) > self.i_split

    def _extra_dict(self) -> dict[str, Any]:
        return {**super()._extra_dict(), 'i_split': float(self.i_split)}

    @classmethod
    def _extra_fields(cls, raw: Mapping[str, Any]) -> dict[str, Any]:
        return {**super()._extra_fields(raw), 'i_split': float(raw.get('i_split', math.nan))}


@dataclass(frozen=True, kw_only=True)
class TableMap(WireMap):
    """Bilinear interpolation on knots ``r_knots`` of x and ``i_knots`` of |I|/i_scale;
    ``coefficients`` are the values, row-major in x."""

    kind: ClassVar[str] = 'table'
    r_knots: tuple[float, ...] = ()
    i_knots: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if len(self.r_knots) < 2 or len(self.i_knots) < 2:
            raise CalibrationError(f'wire {self.wire!r}: table map needs >= 2 knots per '
                                   f'axis, got {self.r_knots!r} x {self.i_knots!r}')
        super().__post_init__()
        coef = list(self.coefficients)
        n_i = len(self.i_knots)
        # plain-float knots and rows of the one-sample path (a cache, not a field)
        object.__setattr__(self, '_grid', (_Knots(self.r_knots), _Knots(self.i_knots),
                                           [coef[k * n_i:(k + 1) * n_i]
                                            for k in range(len(self.r_knots))]))

    def n_coefficients(self) -> int:
        return len(self.r_knots) * len(self.i_knots)

    def _values(self, r: NDArray[np.float64], i: NDArray[np.float64],
                heating: NDArray[np.bool_], heat: NDArray[np.float64] | None
                ) -> NDArray[np.float64]:
        f = table_features(self._x(r), np.abs(i) / self.i_scale, np.asarray(self.r_knots),
                           np.asarray(self.i_knots))
        return np.clip(f @ np.asarray(self.coefficients), *self.strain_range)

    def value_of(self, resistance: float, current: float = 0.0, heating: bool = True,
                 heat: float | None = None) -> float:
        x = (resistance - self.r_ref) / self.r_scale
        i = abs(current) / self.i_scale
        if math.isnan(x) or math.isnan(i):
            return math.nan
        r_knots, i_knots, table = self._grid
        jr, fr = r_knots.segment(x)
        ji, fi = i_knots.segment(i)
        row0, row1 = table[jr], table[jr + 1]
        value = ((1.0 - fr) * ((1.0 - fi) * row0[ji] + fi * row0[ji + 1])
                 + fr * ((1.0 - fi) * row1[ji] + fi * row1[ji + 1]))
        lo, hi = self.strain_range
        return lo if value < lo else hi if value > hi else value     # min(max(v, lo), hi)

    def _extra_dict(self) -> dict[str, Any]:
        return {'r_knots': [float(v) for v in self.r_knots],
                'i_knots': [float(v) for v in self.i_knots]}

    @classmethod
    def _extra_fields(cls, raw: Mapping[str, Any]) -> dict[str, Any]:
        return {'r_knots': _floats(raw, 'r_knots'), 'i_knots': _floats(raw, 'i_knots')}


@dataclass(frozen=True, kw_only=True)
class ThermalMap(WireMap):
    """Strain from geometry with a heat correction (module docstring): ``r_ref`` is the rest
    resistance R_rest [Ω] (straight, cold, at ``prestrain`` [1]), ``heat_knots`` [W] and
    ``coefficients`` [1] the correction table c(h), ``time_constant`` [s] the heat-state
    filter's. Not clipped: the geometry holds beyond the calibration's range."""

    kind: ClassVar[str] = 'thermal'
    heat_knots: tuple[float, ...] = ()
    prestrain: float = float('nan')
    time_constant: float = float('nan')

    def __post_init__(self) -> None:
        if len(self.heat_knots) < 2 or not (math.isfinite(self.prestrain)
                                            and self.time_constant > 0.0 and self.r_ref > 0.0):
            raise CalibrationError(f'wire {self.wire!r}: thermal map needs >= 2 heat '
                                   f'knots, a prestrain, a time constant > 0 s and a rest '
                                   f'resistance > 0, got {self.heat_knots!r}, '
                                   f'{self.prestrain!r}, {self.time_constant!r}, '
                                   f'{self.r_ref!r}')
        super().__post_init__()
        object.__setattr__(self, '_table', (_Knots(self.heat_knots), list(self.coefficients)))

    def n_coefficients(self) -> int:
        return len(self.heat_knots)

    def _values(self, r: NDArray[np.float64], i: NDArray[np.float64],
                heating: NDArray[np.bool_], heat: NDArray[np.float64] | None
                ) -> NDArray[np.float64]:
        h = i ** 2 * r if heat is None else heat
        rise = np.interp(h, np.asarray(self.heat_knots), np.asarray(self.coefficients))
        return (1.0 + self.prestrain) * np.sqrt(r / (self.r_ref * (1.0 + rise))) - 1.0

    def value_of(self, resistance: float, current: float = 0.0, heating: bool = True,
                 heat: float | None = None) -> float:
        h = current * current * resistance if heat is None else heat
        if math.isnan(h) or math.isnan(resistance):
            return math.nan
        heat_knots, rises = self._table
        j, f = heat_knots.segment(h)
        rise = (1.0 - f) * rises[j] + f * rises[j + 1]
        ratio = resistance / (self.r_ref * (1.0 + rise))
        return (1.0 + self.prestrain) * math.sqrt(ratio) - 1.0 if ratio >= 0.0 else math.nan

    def _extra_dict(self) -> dict[str, Any]:
        return {'r_knots': [float(v) for v in self.heat_knots],
                'prestrain': float(self.prestrain), 'time_constant': float(self.time_constant)}

    @classmethod
    def _extra_fields(cls, raw: Mapping[str, Any]) -> dict[str, Any]:
        return {'heat_knots': _floats(raw, 'r_knots'),
                'prestrain': float(raw.get('prestrain', math.nan)),
                'time_constant': float(raw.get('time_constant', math.nan))}


#: map kinds by their name in calibration files
MAP_KINDS: dict[str, type[WireMap]] = {
    cls.kind: cls for cls in (LinearMap, BranchesMap, CurrentMap, RegimesMap, TableMap,
                              ThermalMap)}
KINDS = tuple(MAP_KINDS)


def make_map(kind: str, wire: str, **fields: Any) -> WireMap:
    """A map of kind ``kind`` (a name of :data:`MAP_KINDS`) with the given fields.

    Raises
    ------
    CalibrationError
        On an unknown kind or fields the kind does not accept.
    """
    try:
        cls = MAP_KINDS[kind]
    except KeyError:
        raise CalibrationError(f'wire {wire!r}: unknown map kind {kind!r}; kinds: '
                               f'{KINDS!r}') from None
    try:
        return cls(wire=wire, **fields)
    except TypeError as exc:
        raise CalibrationError(f'wire {wire!r}: {kind} map: {exc}') from None
