"""Fits of the self-sensing maps to a calibration record: per-wire maps of every kind, the
pairs' bending maps, monotone tables from steady states.

A :class:`Record` holds what a calibration run measured (resistance, current) beside the
truth (strain, bending); :mod:`sma_control.calibration` produces one on the simulator and
:mod:`sma_control.recorded` reads one from a bag. Nothing here runs a robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import CalibrationError
from .self_sensing import PairBending, SelfSensing, heat_state
from .wire_maps import KINDS, TableMap, WireMap, features, hat_weights, make_map, table_features

__all__ = ['Record', 'fit_maps', 'fit_bending_maps', 'monotone_table']


@dataclass(frozen=True)
class Record:
    """A calibration record; arrays (m, n_wires) except ``t`` (m,) and ``bending`` (m, n_sec).

    ``resistance`` measured [Ω] (NaN where not measurable), ``current`` measured [A],
    ``strain`` true strain [1], ``bending`` true central angle κℓ of each section [rad]
    (signed for planar sections), ``dt`` the sample period [s], ``force`` the true wire
    tension [N] where known (None: every wire counts as taut).
    """

    t: NDArray[np.float64]
    resistance: NDArray[np.float64]
    current: NDArray[np.float64]
    strain: NDArray[np.float64]
    bending: NDArray[np.float64]
    dt: float
    force: NDArray[np.float64] | None = None


def _branches(record: Record, wire_ids: Sequence[str], threshold: float, filter_time: float
              ) -> NDArray[np.bool_]:
    sensing = SelfSensing(wire_ids, {}, threshold, filter_time)
    out = np.empty(record.resistance.shape, dtype=bool)
    for k in range(record.t.size):
        sensing.update(record.resistance[k], record.current[k], record.dt)
        out[k] = sensing.heating
    return out


def fit_maps(description: Any, record: Record, kind: str, *, threshold: float = 0.05,
             filter_time: float = 0.1, settle: float = 1.0, floor: float = 0.05
             ) -> dict[str, WireMap]:
    """Least-squares fit of one map kind for every wire of a record.

    ``settle`` [s] of the record's start is skipped (initial transient); ``floor`` [A] is the
    pre-heat floor of the record (``regimes`` splits at 1.5 x floor).
    """
    if kind not in KINDS:
        raise CalibrationError(f'unknown map kind {kind!r}; kinds: {KINDS!r}')
    wires = description.wire_ids
    heating = _branches(record, wires, threshold, filter_time)
    skip = int(round(settle / record.dt))
    maps = {}
    for j, wid in enumerate(wires):
        r = record.resistance[skip:, j]
        i = record.current[skip:, j]
        e = record.strain[skip:, j]
        h = heating[skip:, j]
        ok = np.isfinite(r) & np.isfinite(i)
        if np.count_nonzero(ok) < 20:
            raise CalibrationError(f'wire {wid!r}: only {np.count_nonzero(ok)} measurable '
                                   f'samples in the calibration record')
        r, i, e, h = r[ok], i[ok], e[ok], h[ok]
        r_ref = float(np.median(r))
        r_scale = float(max(np.ptp(r) / 2.0, 1e-6))
        i_scale = float(max(np.max(np.abs(i)), 1e-6))
        x = (r - r_ref) / r_scale
        f = features('linear' if kind in ('table', 'thermal') else kind, x, i / i_scale)

        def solve(mask: NDArray[np.bool_]) -> NDArray[np.float64]:
            if np.count_nonzero(mask) < f.shape[1] * 5:
                mask = np.ones_like(mask)
            coef, *_ = np.linalg.lstsq(f[mask], e[mask], rcond=None)
            return coef

        if kind == 'thermal':
            r_ref, extra, pred = _fit_thermal(record, j, skip, ok,
                                              float(description.wires[j].prestrain))
        elif kind == 'table':
            r_knots = np.linspace(x.min(), x.max(), 25)
            i_knots = np.linspace(0.0, 1.0, 9)
            f = table_features(x, np.abs(i) / i_scale, r_knots, i_knots)
            coef = _ridge_table(f, e, r_knots.size, i_knots.size, smooth=1e-3)
            pred = f @ coef
            extra = {'coefficients': tuple(coef), 'r_knots': tuple(r_knots),
                     'i_knots': tuple(i_knots)}
        elif kind == 'branches':
            heat, cool = solve(h), solve(~h)
            pred = np.where(h, f @ heat, f @ cool)
            extra = {'coefficients': tuple(heat), 'cooling': tuple(cool)}
        elif kind == 'regimes':
            split = 1.5 * floor
            driven = np.abs(i) > split
            act, pas = solve(driven), solve(~driven)
            pred = np.where(driven, f @ act, f @ pas)
            extra = {'coefficients': tuple(act), 'cooling': tuple(pas), 'i_split': split}
        else:
            coef = solve(np.ones_like(h))
            pred = f @ coef
            extra = {'coefficients': tuple(coef)}
        err = pred - e
        maps[wid] = make_map(kind, wid, r_ref=r_ref, r_scale=r_scale, i_scale=i_scale,
                             r_range=(float(r.min()), float(r.max())),
                             strain_range=(float(e.min()), float(e.max())),
                             rms=float(np.sqrt(np.mean(err ** 2))),
                             max_error=float(np.max(np.abs(err))), **extra)
    return maps


THERMAL_TIME_CONSTANTS = np.geomspace(0.2, 3.0, 25)   # s, candidates of a thermal map
THERMAL_KNOTS = 9                                      # heat-state knots of its correction


def _fit_thermal(record: Record, j: int, skip: int, ok: NDArray[np.bool_], prestrain: float
                 ) -> tuple[float, dict[str, Any], NDArray[np.float64]]:
    """Identify a ``thermal`` map of wire j: rest resistance, time constant, correction.

    With the true strain ε of the record, y = R·((1 + ε_pre)/(1 + ε))² is the resistance the
    wire would have straight at its temperature, R_rest·(1 + c(h)): linear in the values of y
    on the heat-state knots (their value at h = 0 is R_rest). Fitted by least squares for every
    candidate time constant; samples whose strain residual exceeds 4 robust standard
    deviations are dropped and the fit repeated; so are slack samples (no tension in the
    record: a slack wire reads its own length, not the path's). The time constant with the
    least strain RMS of the inliers is kept.

    Returns (r_ref, map fields, predicted strain of the ``ok`` samples).
    """
    r_all = record.resistance[:, j]
    r = r_all[skip:][ok]
    e = record.strain[skip:, j][ok]
    taut = (np.ones(r.size, dtype=bool) if record.force is None
            else record.force[skip:, j][ok] > 0.0)
    y = r * ((1.0 + prestrain) / (1.0 + e)) ** 2
    best = None
    for tau in THERMAL_TIME_CONSTANTS:
        h = heat_state(r_all, record.current[:, j], record.dt, float(tau))[skip:][ok]
        knots = np.linspace(0.0, max(float(h.max()), 1e-6), THERMAL_KNOTS)
        f = hat_weights(h, knots)
        keep = taut.copy()
        for _ in range(2):
            values = _ridge_table(f[keep], y[keep], knots.size, 1, smooth=1e-4)
            pred = (1.0 + prestrain) * np.sqrt(r / (f @ values)) - 1.0
            err = pred - e
            mad = float(np.median(np.abs(err - np.median(err))))
            keep = taut & (np.abs(err) <= 4.0 * 1.4826 * max(mad, 1e-6))
        score = float(np.sqrt(np.mean(err[keep] ** 2)))
        if best is None or score < best[0]:
            best = (score, float(tau), knots, values, pred)
    _, tau, knots, values, pred = best
    extra = {'coefficients': tuple(values / values[0] - 1.0), 'heat_knots': tuple(knots),
             'prestrain': prestrain, 'time_constant': tau}
    return float(values[0]), extra, pred


def fit_bending_maps(description: Any, record: Record, kind: str = 'table', *,
                     floor: float = 0.05, settle: float = 1.0,
                     steady_rate: float = math.radians(5.0)) -> dict[str, WireMap]:
    """R (and I) → |κℓ| [rad] maps of antagonistic-pair wires, fitted on the samples where
    the wire is the pulling one (more current than its partner, above 1.5 × floor) and the
    section is nearly still (|dθ/dt| < ``steady_rate`` [rad/s]), the states a controller
    holds."""
    pairs = PairBending(description)
    skip = int(round(settle / record.dt))
    maps: dict[str, WireMap] = {}
    for i, (plus, minus) in pairs.pairs.items():
        for j, other in ((plus, minus), (minus, plus)):
            wid = description.wire_ids[j]
            r, c = record.resistance[skip:, j], record.current[skip:, j]
            theta = np.abs(record.bending[skip:, i])
            rate = np.abs(np.gradient(record.bending[:, i], record.dt))[skip:]
            pulling = (c > 1.5 * floor) & (c > record.current[skip:, other]) & np.isfinite(r)
            driven = pulling & (rate < steady_rate)
            if np.count_nonzero(driven) < 50:         # short run: take the moving samples too
                driven = pulling
            if np.count_nonzero(driven) < 20:
                raise CalibrationError(f'wire {wid!r}: only {np.count_nonzero(driven)} driven '
                                       f'samples for its bending map')
            sub = Record(record.t[skip:][driven], r[driven][:, None], c[driven][:, None],
                         theta[driven][:, None], theta[driven][:, None], record.dt)

            class _One:
                wire_ids = (wid,)
                wires = (description.wires[j],)
                sections = description.sections

            maps[wid] = fit_maps(_One, sub, kind, settle=0.0, floor=floor)[wid]
    return maps


def monotone_table(wire: str, resistance: ArrayLike, value: ArrayLike) -> WireMap:
    """A piecewise-linear R [Ω] → value ``table`` map through points made non-increasing in R
    (a running maximum from high to low R), knots at least 0.1 mΩ apart."""
    rr = np.asarray(resistance, dtype=float)
    vv = np.asarray(value, dtype=float)
    ok = np.isfinite(rr) & np.isfinite(vv)
    order = np.argsort(rr[ok])
    rr, vv = rr[ok][order], vv[ok][order]
    vv = np.maximum.accumulate(vv[::-1])[::-1]
    knots: list[float] = []
    values: list[float] = []
    for x, y in zip(rr, vv):
        if knots and x - knots[-1] < 1e-4:
            values[-1] = max(values[-1], float(y))
            continue
        knots.append(float(x))
        values.append(float(y))
    if len(knots) < 2:
        raise CalibrationError(f'wire {wire!r}: only {len(knots)} distinct steady '
                               f'resistances for a table map')
    r_ref, r_scale = knots[0], max(knots[-1] - knots[0], 1e-6)
    x = tuple((k - r_ref) / r_scale for k in knots)
    coeffs = tuple(v for v in values for _ in range(2))
    return TableMap(wire, r_ref, r_scale, coeffs, r_range=(knots[0], knots[-1]),
                    strain_range=(min(values), max(values)), r_knots=x, i_knots=(0.0, 1.0))


def _ridge_table(f: NDArray[np.float64], e: NDArray[np.float64], nr: int, ni: int,
                 smooth: float) -> NDArray[np.float64]:
    """Least squares on a knot grid with a second-difference penalty along both axes (cells
    without data take the smooth continuation of their neighbours)."""
    def d2(n: int) -> NDArray[np.float64]:
        d = np.zeros((max(n - 2, 0), n))
        for k in range(n - 2):
            d[k, k:k + 3] = (1.0, -2.0, 1.0)
        return d
    pen_r = np.kron(d2(nr), np.eye(ni))
    pen_i = np.kron(np.eye(nr), d2(ni))
    scale = math.sqrt(smooth * f.shape[0])
    a = np.vstack([f, scale * pen_r, scale * pen_i])
    b = np.concatenate([e, np.zeros(pen_r.shape[0] + pen_i.shape[0])])
    coef, *_ = np.linalg.lstsq(a, b, rcond=None)
    return coef
