"""Identification of a first-order-plus-dead-time model from an open-loop step, and tuning rules.

The fish paper (§3.1-3.2, Fig. 8) identifies its wire from one step of the current: a first
order model R(s)/U(s) = K/(1 + τ s) (eq. 1), and a reaction curve read off the plot with the
step at t0, the tangent's crossing of the initial level at t1 and of the final level at t2:
dead time L = t1 − t0, time constant T = t2 − t1, gain K = Δy/Δu. Its Ziegler-Nichols rules are
Kp = 1.2·T/(K·L), Ti = 2L, Td = 0.5L (the printed "Td = 0.5" dropped the L: 0.5·0.525 = 0.2625
is the Td it uses; and its "τ0 = t1 − t0" is the dead time, not the time constant of eq. 1).
With L = 0.525 s and T = 1.275 s from Fig. 8, its Kp = 97.22 needs K = 0.0300, not the printed
K0 = 0.011 (which would give Kp = 265): the paper's identification numbers are inconsistent and
only its PID parameters are used here.

Here the model is fitted to the whole record by least squares (scipy), the tangent method is
offered for comparison, and three rules map the model to PID parameters: Ziegler-Nichols
(reaction curve), SIMC (Skogestad 2003, PI with τc = L by default) and Cohen-Coon (PID).

A least-squares fit always returns numbers, also for a step that did not move the wire (a
current below its transformation onset only warms it: the fit then follows the noise, e.g.
L = 8e-12 s, T = 1.7e-4 s). :func:`check_fopdt` refuses a model outside the physical bounds of
an SMA wire (:class:`FopdtBounds`) before any tuning rule turns it into gains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from .errors import IdentificationError
from .types import FopdtModel, PidGains

__all__ = ['StepData', 'step_from_record', 'fit_fopdt', 'tangent_method', 'ziegler_nichols',
           'simc', 'cohen_coon', 'RULES', 'tune', 'FopdtBounds', 'WIRE_FOPDT_BOUNDS',
           'check_fopdt']


class StepData:
    """One open-loop step: times [s], input u and output y, with the step found in u.

    Parameters
    ----------
    t, u, y : array_like (m,)
        Sample times [s] (increasing), input (e.g. current [A]) and output (e.g. resistance
        [Ω]); NaN samples of y are dropped.
    """

    def __init__(self, t: ArrayLike, u: ArrayLike, y: ArrayLike):
        t = np.asarray(t, dtype=float)
        u = np.asarray(u, dtype=float)
        y = np.asarray(y, dtype=float)
        if not (t.ndim == u.ndim == y.ndim == 1 and t.shape == u.shape == y.shape):
            raise IdentificationError(
                f't, u, y must be 1-D of equal length, got shapes {t.shape!r}, {u.shape!r}, '
                f'{y.shape!r}')
        if t.size < 10:
            raise IdentificationError(f'need at least 10 samples, got {t.size!r}')
        if np.any(np.diff(t) <= 0.0):
            raise IdentificationError('sample times must be strictly increasing')
        du = np.abs(np.diff(u))
        span = float(np.nanmax(u) - np.nanmin(u))
        if not span > 0.0:
            raise IdentificationError(f'the input has no step (constant at {float(u[0])!r})')
        k = int(np.argmax(du > 0.5 * span))
        self.t_step = float(t[k + 1])
        self.u0 = float(np.mean(u[:k + 1]))
        self.u1 = float(np.median(u[k + 1:]))
        keep = np.isfinite(y)
        self.t, self.y = t[keep], y[keep]
        before = self.t < self.t_step
        if not np.any(self.t >= self.t_step) or np.count_nonzero(~before) < 5:
            raise IdentificationError('too few valid output samples after the step')
        # the output before the step may be unmeasurable (no current): take the first valid
        self.y0 = float(np.mean(self.y[before])) if np.any(before) else float(self.y[0])

    @property
    def du(self) -> float:
        """Input step size."""
        return self.u1 - self.u0


def step_from_record(t: ArrayLike, u: ArrayLike, y: ArrayLike) -> StepData:
    """A :class:`StepData` from arrays (validates them)."""
    return StepData(t, u, y)


def fit_fopdt(step: StepData) -> FopdtModel:
    """Least-squares fit of K, L, T of a FOPDT model to a step record.

    Raises
    ------
    IdentificationError
        When the output does not move or the fit fails.
    """
    t = step.t - step.t_step
    after = t >= 0.0
    y = step.y[after] - step.y0
    t = t[after]
    y_final = float(np.mean(y[-max(3, y.size // 10):]))
    if not abs(y_final) > 0.0:
        raise IdentificationError('the output did not respond to the step')
    k0 = y_final / step.du
    # two-point initial guess (Smith): 28.3 % and 63.2 % of the final change
    frac = y / y_final
    t28 = float(t[np.argmax(frac >= 0.283)])
    t63 = float(t[np.argmax(frac >= 0.632)])
    tau0 = max(1.5 * (t63 - t28), 1e-3)
    l0 = max(t63 - tau0, 0.0)
    horizon = float(t[-1])

    def residual(x: NDArray[np.float64]) -> NDArray[np.float64]:
        model = FopdtModel(x[0], x[1], x[2])
        return model.step_response(t, step.du) - y

    try:
        sol = least_squares(residual, [k0, l0, tau0],
                            bounds=([-np.inf, 0.0, 1e-4], [np.inf, horizon, 10.0 * horizon]))
    except ValueError as exc:
        raise IdentificationError(f'FOPDT fit failed: {exc}') from exc
    if not sol.success:
        raise IdentificationError(f'FOPDT fit did not converge: {sol.message!r}')
    gain, dead, tau = (float(v) for v in sol.x)
    rms = float(np.sqrt(np.mean(sol.fun ** 2)))
    return FopdtModel(gain, dead, tau, rms)


def tangent_method(step: StepData) -> FopdtModel:
    """The reaction-curve construction of the fish paper's Fig. 8.

    The tangent at the steepest point of the (lightly smoothed) response crosses the initial
    level at t1 and the final level at t2: L = t1 − t_step, T = t2 − t1, K = Δy/Δu.
    """
    t = step.t - step.t_step
    after = t >= 0.0
    t, y = t[after], step.y[after] - step.y0
    y_final = float(np.mean(y[-max(3, y.size // 10):]))
    if not abs(y_final) > 0.0:
        raise IdentificationError('the output did not respond to the step')
    width = max(1, y.size // 200)
    kernel = np.ones(width) / width
    ys = np.convolve(y, kernel, mode='same') if width > 1 else y
    slope = np.gradient(ys, t)
    k = int(np.argmax(slope * np.sign(y_final)))
    s = float(slope[k])
    if s == 0.0:
        raise IdentificationError('no slope in the step response')
    t1 = float(t[k] - ys[k] / s)
    t2 = float(t[k] + (y_final - ys[k]) / s)
    return FopdtModel(y_final / step.du, max(t1, 0.0), max(t2 - t1, 1e-6))


def _check(model: FopdtModel) -> tuple[float, float, float]:
    k, l, tau = abs(model.gain), model.dead_time, model.time_constant
    if not (k > 0.0 and math.isfinite(k)):
        raise IdentificationError(f'model gain must be non-zero and finite, got {model.gain!r}')
    if not (l > 0.0 and math.isfinite(l)):
        raise IdentificationError(
            f'the tuning rules need a dead time > 0 s, got {model.dead_time!r}')
    if not (tau > 0.0 and math.isfinite(tau)):
        raise IdentificationError(f'time constant must be > 0 s, got {model.time_constant!r}')
    return k, l, tau


def ziegler_nichols(model: FopdtModel) -> PidGains:
    """Ziegler-Nichols reaction-curve PID: Kp = 1.2·T/(|K|·L), Ti = 2L, Td = 0.5L."""
    k, l, tau = _check(model)
    return PidGains(1.2 * tau / (k * l), 2.0 * l, 0.5 * l)


def simc(model: FopdtModel, tau_c: float | None = None) -> PidGains:
    """Skogestad's SIMC PI for a FOPDT model: Kc = T/(|K|(τc + L)), Ti = min(T, 4(τc + L)).

    ``tau_c`` [s] is the closed-loop time constant, default τc = L ("tight control").
    """
    k, l, tau = _check(model)
    tc = l if tau_c is None else tau_c
    if not tc > 0.0:
        raise IdentificationError(f'tau_c must be > 0 s, got {tau_c!r}')
    return PidGains(tau / (k * (tc + l)), min(tau, 4.0 * (tc + l)), 0.0)


def cohen_coon(model: FopdtModel) -> PidGains:
    """Cohen-Coon PID: Kp = (T/(|K|L))(4/3 + L/(4T)), Ti = L(32 + 6L/T)/(13 + 8L/T),
    Td = 4L/(11 + 2L/T)."""
    k, l, tau = _check(model)
    r = l / tau
    return PidGains(tau / (k * l) * (4.0 / 3.0 + r / 4.0), l * (32.0 + 6.0 * r) / (13.0 + 8.0 * r),
                    4.0 * l / (11.0 + 2.0 * r))


RULES = {'zn': ziegler_nichols, 'simc': simc, 'cohen-coon': cohen_coon}


def tune(model: FopdtModel, rule: str = 'zn') -> PidGains:
    """PID parameters of ``model`` by ``rule`` (``zn``, ``simc`` or ``cohen-coon``)."""
    try:
        fn = RULES[rule]
    except KeyError:
        raise IdentificationError(f'unknown tuning rule {rule!r}; known: {sorted(RULES)!r}') \
            from None
    return fn(model)


@dataclass(frozen=True)
class FopdtBounds:
    """Physical bounds of a FOPDT model of an SMA wire's resistance step response (SI units).

    The defaults (:data:`WIRE_FOPDT_BOUNDS`) are those of the 150 µm NiTi wires of the three
    robots:

    ``dead_time`` [s]
        The fish paper's wire has L = 0.525 s (§3.2, Fig. 8); the simulated wires 0.38-1.4 s
        between a 0.6 A and a 0.3 A step. Below one sample period (the floor is the larger of
        the two) the record cannot resolve it, and Ziegler-Nichols' Kp = 1.2·T/(K·L) grows
        without bound as L → 0. Above 5 s the wire has not been heated into its transformation.
    ``time_constant`` [s]
        The fastest response is adiabatic heating through the 10 K transformation band at the
        wire's 0.6 A limit: m·c·ΔT/(I²R) = 9.5 mJ/K · 10 K / 2.4 W = 0.04 s (latent heat makes
        it slower); half of that is the floor. The slowest is convective cooling in still air,
        ρ·c·d/(4h) = 0.8 s at h = 250 W/(m² K) (the fish paper's γ0 = 1.275 s); 20 s is 25
        times that.
    ``relative_change`` [1]
        |K·Δu| against the wire's nominal resistance: R = ρL²/V falls by about 2ε over a
        contraction ε (4 % stroke: 8 %); the simulated Goergen wire moves 3 %, the fish wire
        6-7 %. Below 0.5 % the step did not contract the wire (the ADC noise is ~0.1 % of R
        per sample); above 50 % no wire can change.
    ``residual_ratio`` [1]
        The fit's rms residual may be at most this fraction of |K·Δu| (a fit to noise has
        residuals larger than its step).
    """

    dead_time: tuple[float, float] = (1.0e-3, 5.0)
    time_constant: tuple[float, float] = (0.02, 20.0)
    relative_change: tuple[float, float] = (0.005, 0.5)
    residual_ratio: float = 0.2


#: the bounds of a 150 µm NiTi wire (see :class:`FopdtBounds`)
WIRE_FOPDT_BOUNDS = FopdtBounds()


def check_fopdt(model: FopdtModel, step: StepData, *, nominal_output: float = math.nan,
                sample_period: float = 0.0, output_falls: bool = True,
                bounds: FopdtBounds = WIRE_FOPDT_BOUNDS) -> None:
    """Refuse a fitted model outside the physical bounds of an SMA wire.

    Parameters
    ----------
    model : FopdtModel
        The fit of ``step`` (gain [Ω/A], dead time and time constant [s]).
    step : StepData
        The record it was fitted to (its step size and length after the step).
    nominal_output : float
        The wire's nominal resistance [Ω] (:func:`sma_control.measurement.nominal_resistance`);
        NaN skips the ``relative_change`` bound.
    sample_period : float
        [s] of the record: the dead time's floor when longer than ``bounds.dead_time[0]``.
    output_falls : bool
        The output must fall as the input rises (K < 0): the resistance of a contracting wire.

    Raises
    ------
    IdentificationError
        Naming every bound the model violates, with its value.
    """
    k, dead, tau = model.gain, model.dead_time, model.time_constant
    problems = []
    if not all(math.isfinite(v) for v in (k, dead, tau)):
        raise IdentificationError(f'FOPDT fit is not finite: K = {k!r}, L = {dead!r} s, '
                                  f'T = {tau!r} s')
    floor = max(bounds.dead_time[0], sample_period)
    if not floor <= dead <= bounds.dead_time[1]:
        problems.append(f'dead time L = {dead:.3g} s outside [{floor:.3g}, '
                        f'{bounds.dead_time[1]:.3g}] s')
    if not bounds.time_constant[0] <= tau <= bounds.time_constant[1]:
        problems.append(f'time constant T = {tau:.3g} s outside [{bounds.time_constant[0]:.3g}, '
                        f'{bounds.time_constant[1]:.3g}] s')
    if output_falls and not k < 0.0:
        problems.append(f'gain K = {k:.3g} Ohm/A is not negative: the resistance did not fall '
                        f'with the current step, so the wire did not contract (a step below '
                        f'its transformation onset?)')
    change = abs(k * step.du)
    if math.isfinite(nominal_output) and nominal_output > 0.0:
        rel = change / nominal_output
        low, high = bounds.relative_change
        if not low <= rel <= high:
            problems.append(f'response |K du| = {change:.3g} Ohm is {100.0 * rel:.3g} % of the '
                            f'nominal {nominal_output:.4g} Ohm, outside [{100.0 * low:.3g}, '
                            f'{100.0 * high:.3g}] %')
    if math.isfinite(model.rms_residual) and model.rms_residual > bounds.residual_ratio * change:
        problems.append(f'rms residual {model.rms_residual:.3g} Ohm exceeds '
                        f'{bounds.residual_ratio:g} x the response {change:.3g} Ohm')
    record = float(step.t[-1] - step.t_step)
    if dead + tau > record:
        problems.append(f'L + T = {dead + tau:.3g} s exceeds the {record:.3g} s recorded after '
                        f'the step: the response did not settle in the record')
    if problems:
        raise IdentificationError('FOPDT fit outside physical bounds: ' + '; '.join(problems))
