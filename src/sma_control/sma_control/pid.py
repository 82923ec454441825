"""Discrete PID in the fish paper's structure, with what a production PID needs.

The fish paper (§3.2, eqs. 2-3) writes the controller as

    U(z)/E(z) = a + b/(1 − z⁻¹) + c(1 − z⁻¹),   a = Kp,  b = Kp·T/Ti,  c = Kp·Td/T,

i.e. a proportional term, a backward-Euler (rectangular) integral and a backward difference as
derivative. :class:`Pid` is that controller in positional form, evaluated with the real sample
period of every update (so a late or early tick integrates the right amount), plus the
features of ros2_control's ``control_toolbox::Pid``: output limits, anti-windup (back-calculation
or conditional integration), an integral clamp, a derivative on the low-pass-filtered
measurement (no derivative kick on setpoint changes), a feed-forward term, bumpless start and
transfer, and reset. With the filter off, the derivative on the error, no limits and a fixed
period it reproduces the a, b, c recursion exactly (see :func:`abc_recursion`, tested).

One update with sample period T_k [s], error e_k and feed-forward f_k::

    P_k = Kp·(β·r_k − y_k)                      (β = setpoint_weight; e_k = r_k − y_k)
    D_k = Kp·Td·(s_k − s_{k−1})/T_k             (s: low-passed −y, or e)
    I_k = I_{k−1} + Kp·T_k/Ti·e_k               (backward Euler: b·e_k at T_k = T)
    v_k = P_k + I_k + D_k + f_k,   u_k = sat(v_k) = min(max(v_k, u_min), u_max)

Anti-windup acts on I_k before it is kept (then the integral clamp applies):

- ``back_calculation``: I_k ← I_k + T_k/(Tt + T_k)·(u_k − v_k), the backward-Euler (implicit)
  step of dI/dt = Kp·e/Ti + (u − v)/Tt, whose correction uses the corrected v. The corrected
  v lies between the limit and the uncorrected v for every T_k, so a late sample can never
  push the output off the limit; the explicit gain T_k/Tt did so once T_k > Tt (kp 1, Ti 1,
  limits 0..1, a 3 s sample after a saturated run: output 0). For T_k ≪ Tt the two agree
  to O((T_k/Tt)²).
- ``conditional``: an increment that would carry v beyond a limit is cut where v reaches the
  limit, and once v is at or beyond it the integral does not move further that way (it
  follows an error of the other sign at once). Rejecting the whole increment, as before,
  parked the output one increment below the limit for good.

Bad input never enters the state: dt that is not a finite number > 0 (0, negative, NaN,
±inf), a non-finite setpoint, measurement or feed-forward, or an update whose arithmetic
overflows returns the previous output with ``held=True`` and leaves the integral, the
derivative history and the bumpless bookkeeping as they were; the next good sample
continues from there with its own dt. A long but finite gap is integrated in full (the
caller bounds it: ``ControlLoop`` counts at most ``stale_timeout``).

Gain changes (:meth:`Pid.set_config`) are bumpless through the integral, which takes up the
change of the proportional term at the last sample. A controller without integral action
(Ti = inf, or Kp = 0) has no integral to do that with: its integral is zero, so a new Kp acts
at once and never leaves a bias, and switching the integral action off drops the integral.

The paper's printed value b = 1.05 is a typo (it is Ti); its own formula gives
b = 97.22·0.1/1.05 = 9.259. a = 97.22 and c = 97.22·0.2625/0.1 = 255.2 agree with the formulas.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ControlConfigError
from .types import AntiWindup, DiscreteCoefficients, PidGains, PidOutput

__all__ = ['PidConfig', 'Pid', 'VelocityPid', 'abc_recursion']


@dataclass(frozen=True)
class PidConfig:
    """Parameters of :class:`Pid`.

    Attributes
    ----------
    kp : float
        Proportional gain [output unit / error unit].
    ti : float
        Integral time [s]; ``math.inf`` disables the integral action.
    td : float
        Derivative time [s] (0 disables the derivative).
    output_min, output_max : float
        Output limits [output unit].
    anti_windup : AntiWindup or str
        ``back_calculation`` (integral corrected by (u_sat − u)/Tt), ``conditional`` (the
        integral stops while saturated and the error would drive it further) or ``none``.
    tracking_time : float
        Tt [s] of back-calculation; NaN picks sqrt(Ti·Td) (Åström-Hägglund), or Ti without Td.
    integral_min, integral_max : float
        Clamp of the integral term [output unit].
    derivative_filter : float
        N of the derivative low-pass, time constant Td/N [s]; ``math.inf`` = unfiltered.
    derivative_on_measurement : bool
        Differentiate −measurement (no kick on setpoint steps) instead of the error.
    setpoint_weight : float
        β of the proportional term Kp·(β·r − y); 1 = error feedback.
    reverse_acting : bool
        True for a process whose output falls when the controller output rises (an SMA wire's
        resistance falls when heated): the error is taken as measurement − setpoint.
    integral_deadband : float
        |error| [error unit] below which the integral is frozen. A hysteretic actuator (an SMA
        wire inside its minor loop) sticks like a valve with stiction; integrating a small
        error across the hysteresis gap only makes a limit cycle.
    """

    kp: float
    ti: float = math.inf
    td: float = 0.0
    output_min: float = -math.inf
    output_max: float = math.inf
    anti_windup: AntiWindup | str = AntiWindup.BACK_CALCULATION
    tracking_time: float = float('nan')
    integral_min: float = -math.inf
    integral_max: float = math.inf
    derivative_filter: float = 10.0
    derivative_on_measurement: bool = True
    setpoint_weight: float = 1.0
    reverse_acting: bool = False
    integral_deadband: float = 0.0

    def __post_init__(self) -> None:
        def bad(name: str, value: object, why: str) -> ControlConfigError:
            return ControlConfigError(f'PID {name} {why}, got {value!r}')

        for name in ('kp', 'td', 'setpoint_weight', 'integral_deadband'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise bad(name, value, 'must be a finite number')
        if self.td < 0.0:
            raise bad('td', self.td, 'must be >= 0 s')
        if self.integral_deadband < 0.0:
            raise bad('integral_deadband', self.integral_deadband, 'must be >= 0')
        if not (self.ti > 0.0):
            raise bad('ti', self.ti, 'must be > 0 s (inf disables the integral)')
        if not (self.output_min < self.output_max):
            raise ControlConfigError(f'PID output_min {self.output_min!r} must be below '
                                     f'output_max {self.output_max!r}')
        if not (self.integral_min <= self.integral_max):
            raise ControlConfigError(f'PID integral_min {self.integral_min!r} must not exceed '
                                     f'integral_max {self.integral_max!r}')
        if not (self.derivative_filter > 0.0):
            raise bad('derivative_filter', self.derivative_filter, 'must be > 0 (inf = off)')
        try:
            object.__setattr__(self, 'anti_windup', AntiWindup(self.anti_windup))
        except ValueError:
            raise bad('anti_windup', self.anti_windup,
                      f'must be one of {[a.value for a in AntiWindup]}') from None
        if not math.isnan(self.tracking_time) and not self.tracking_time > 0.0:
            raise bad('tracking_time', self.tracking_time, 'must be > 0 s (NaN = automatic)')
        # what every update derives from the config alone, once (the config is immutable)
        sign = -1.0 if self.reverse_acting else 1.0
        object.__setattr__(self, '_derived', _Derived(
            sign, self.kp * sign, _integrates(self), self.td > 0.0,
            self.td > 0.0 and math.isfinite(self.derivative_filter),
            self.td / self.derivative_filter, self.kp * self.td,
            self.anti_windup is AntiWindup.CONDITIONAL,
            self.anti_windup is AntiWindup.BACK_CALCULATION, self.effective_tracking_time))

    @classmethod
    def from_coefficients(cls, coefficients: DiscreteCoefficients, **kwargs: object
                          ) -> 'PidConfig':
        """A config from the paper's a, b, c at their period (other fields as keywords)."""
        gains = coefficients.gains()
        return cls(kp=gains.kp, ti=gains.ti, td=gains.td, **kwargs)

    @property
    def gains(self) -> PidGains:
        """(Kp, Ti, Td)."""
        return PidGains(self.kp, self.ti, self.td)

    @property
    def effective_tracking_time(self) -> float:
        """Tt [s] used by back-calculation."""
        if not math.isnan(self.tracking_time):
            return self.tracking_time
        if math.isinf(self.ti):
            return 1.0
        return math.sqrt(self.ti * self.td) if self.td > 0.0 else self.ti


class Pid:
    """Positional discrete PID (see the module docstring); one scalar loop.

    Parameters
    ----------
    config : PidConfig
        Gains, limits and options.
    """

    def __init__(self, config: PidConfig):
        self.config = config
        self.reset()

    # state ---------------------------------------------------------------------------------
    def reset(self, output: float | None = None) -> None:
        """Forget the history.

        With ``output`` given, the next update continues bumpless from it (the integral takes
        up the difference; not possible without integral action); without, the integral
        restarts at zero. Either way the first update has no derivative kick (its derivative
        history is the first sample).
        """
        self._integral = 0.0
        self._filtered = math.nan       # filtered derivative signal (NaN: no history yet)
        start = 0.0 if output is None else output
        self._last_output = min(max(float(start), self.config.output_min),
                                self.config.output_max)
        self._initial_output = None if output is None else self._last_output
        self._started = False
        self._last_setpoint = math.nan
        self._last_measurement = math.nan
        self._last_p = math.nan

    def set_config(self, config: PidConfig) -> None:
        """New gains/limits without a bump: the integral absorbs the proportional change.

        The proportional term of the last sample is recomputed with ``config`` (its Kp,
        setpoint weight and acting direction) and the integral takes up the difference, so
        the next output continues from the last one. Without integral action in ``config``
        (Ti = inf or Kp = 0) the integral is set to zero instead: nothing could ever remove
        an absorbed difference, it would stay a bias for good.
        """
        self.config = config
        if not _integrates(config):
            self._integral = 0.0
            return
        if self._started and math.isfinite(self._last_p):
            new_p = _proportional(config, self._last_setpoint, self._last_measurement)
            integral = self._integral + self._last_p - new_p
            if math.isfinite(integral):
                self._integral = min(max(integral, config.integral_min), config.integral_max)
            self._last_p = new_p

    def set_output(self, output: float) -> None:
        """Bumpless transfer: make the next output continue from ``output``."""
        self.reset(output)

    @property
    def integral(self) -> float:
        """The integral term [output unit]."""
        return self._integral

    @property
    def last_output(self) -> float:
        """The last (saturated) output [output unit]."""
        return self._last_output

    # update --------------------------------------------------------------------------------
    def update(self, setpoint: float, measurement: float, dt: float,
               feedforward: float = 0.0) -> PidOutput:
        """One control step.

        Parameters
        ----------
        setpoint, measurement : float
            Reference and measured value (process units); a non-finite one (a missing
            sample) holds.
        dt : float
            Time since the previous update [s]; anything but a finite number > 0 (0,
            negative, NaN, inf) holds.
        feedforward : float
            Added to the output before the limits [output unit]; a non-finite one holds.

        Returns
        -------
        PidOutput
            ``held`` True when the update was refused: the previous output is repeated and
            the state is unchanged (``p`` and ``d`` NaN).
        """
        cfg = self.config
        if not (0.0 < dt < math.inf and math.isfinite(measurement)
                and math.isfinite(setpoint) and math.isfinite(feedforward)):
            return self._held(feedforward)
        k = cfg._derived
        sign = k.sign
        error = sign * (setpoint - measurement)
        p = k.kp_sign * (cfg.setpoint_weight * setpoint - measurement)   # _proportional
        signal = -sign * measurement if cfg.derivative_on_measurement else error
        integrates = k.integrates
        integral = self._integral if integrates else 0.0
        if not self._started:
            prev = filtered = signal
            if self._initial_output is not None and integrates:
                # bumpless transfer: the integral takes up the output we continue from
                integral = min(max(self._initial_output - p - feedforward, cfg.integral_min),
                               cfg.integral_max)
        else:
            prev = self._filtered
            if k.filtered:
                filtered = prev + dt / (k.filter_time + dt) * (signal - prev)
            else:
                filtered = signal
        d = k.kp_td * (filtered - prev) / dt if k.derivative else 0.0
        lo, hi = cfg.output_min, cfg.output_max
        rest = p + d + feedforward
        if integrates:
            increment = cfg.kp * dt / cfg.ti * error
            if abs(error) < cfg.integral_deadband:
                increment = 0.0
            candidate = integral + increment
            if k.conditional:
                # integrate up to the limit, never beyond it
                if increment > 0.0 and rest + candidate > hi:
                    candidate = max(integral, hi - rest)
                elif increment < 0.0 and rest + candidate < lo:
                    candidate = min(integral, lo - rest)
            elif k.back_calculation:
                unsat = rest + candidate
                sat = lo if unsat < lo else hi if unsat > hi else unsat    # min(max(., lo), hi)
                if sat != unsat:
                    tt = k.tracking_time
                    candidate += dt / (tt + dt) * (sat - unsat)
            i_lo, i_hi = cfg.integral_min, cfg.integral_max
            integral = i_lo if candidate < i_lo else i_hi if candidate > i_hi else candidate
        unsat = rest + integral
        if not (math.isfinite(unsat) and math.isfinite(integral) and math.isfinite(filtered)):
            return self._held(feedforward)      # overflow: keep the last good state
        out = float(lo if unsat < lo else hi if unsat > hi else unsat)
        self._integral = integral
        self._filtered = filtered
        self._started = True
        self._last_output = out
        self._last_p = p
        self._last_setpoint = setpoint
        self._last_measurement = measurement
        return PidOutput(out, p, integral, d, feedforward, out != unsat, False)

    def _held(self, feedforward: float) -> PidOutput:
        """The refused update: last output, state untouched."""
        return PidOutput(self._last_output, math.nan, self._integral, math.nan, feedforward,
                         False, True)


class _Derived(NamedTuple):
    """The constants :meth:`Pid.update` derives from a :class:`PidConfig`."""

    sign: float              # -1 reverse acting, else +1
    kp_sign: float           # Kp·sign
    integrates: bool         # _integrates
    derivative: bool         # Td > 0
    filtered: bool           # ... with a finite derivative filter N
    filter_time: float       # Td/N [s]
    kp_td: float             # Kp·Td
    conditional: bool        # anti-windup kinds
    back_calculation: bool
    tracking_time: float     # effective_tracking_time [s]


def _integrates(config: PidConfig) -> bool:
    """Whether ``config`` has integral action (finite Ti and non-zero Kp)."""
    return config.kp != 0.0 and not math.isinf(config.ti)


def _proportional(config: PidConfig, setpoint: float, measurement: float) -> float:
    """P = Kp·(β·r − y), sign-reversed for a reverse-acting process [output unit]."""
    sign = -1.0 if config.reverse_acting else 1.0
    return config.kp * sign * (config.setpoint_weight * setpoint - measurement)


class VelocityPid:
    """The paper's eq. (3) in velocity (incremental) form at a fixed period.

    Δu_k = a·(e_k − e_{k−1}) + b·e_k + c·(e_k − 2e_{k−1} + e_{k−2}); the output is clamped to
    the limits after each increment, which is the classic anti-windup of the velocity form.
    """

    def __init__(self, coefficients: DiscreteCoefficients, output_min: float = -math.inf,
                 output_max: float = math.inf):
        self.coefficients = coefficients
        self.output_min = output_min
        self.output_max = output_max
        self.reset()

    def reset(self, output: float = 0.0) -> None:
        """Start again from ``output`` with zero error history."""
        self._u = output
        self._e1 = 0.0
        self._e2 = 0.0

    def update(self, error: float) -> float:
        """One step with error e_k; returns u_k."""
        a, b, c, _ = self.coefficients
        du = a * (error - self._e1) + b * error + c * (error - 2.0 * self._e1 + self._e2)
        self._u = min(max(self._u + du, self.output_min), self.output_max)
        self._e2, self._e1 = self._e1, error
        return self._u


def abc_recursion(errors: ArrayLike, coefficients: DiscreteCoefficients) -> NDArray[np.float64]:
    """Output of U/E = a + b/(1 − z⁻¹) + c(1 − z⁻¹) for an error sequence (zero history).

    The direct difference equation u_k = u_{k−1} + (a+b+c)e_k − (a+2c)e_{k−1} + c e_{k−2},
    obtained by multiplying eq. (3) by (1 − z⁻¹).
    """
    e = np.asarray(errors, dtype=float)
    a, b, c, _ = coefficients
    u = np.zeros_like(e)
    prev_u = e1 = e2 = 0.0
    for k, ek in enumerate(e):
        prev_u = prev_u + (a + b + c) * ek - (a + 2.0 * c) * e1 + c * e2
        u[k] = prev_u
        e2, e1 = e1, ek
    return u


def with_limits(config: PidConfig, output_min: float, output_max: float) -> PidConfig:
    """A copy of ``config`` with other output limits."""
    return replace(config, output_min=output_min, output_max=output_max)
