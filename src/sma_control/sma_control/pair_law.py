"""The thermal pair law: an antagonistic pair's pulling wire driven through a model of its heat.

An SMA wire's bending follows its temperature, and its temperature follows the heating power
I²R through one time constant τ = ρ c d / (4 h (1 + ε_pre)) (energy balance of a thin wire,
convection only). Held at a constant current, a wire of the fish settles on the bending its
calibration's steady tables give for that current: the *heating* table while it contracts, the
*cooling* table (~75 mA lower on the fish) once it has come from a larger bending. The law
uses exactly that, in three parts:

1. **Observer.** P̂ follows the heating power I²R the wire was given through τ:
   τ dP̂/dt = I²R − P̂, the model's estimate of the wire's thermal state in W (the steady
   power that would hold the present temperature). "Given" is a Smith predictor
   (:meth:`ThermalPairLaw.measure`): the heat of the currents the driver measured, which
   reached the wire one link delay late, advanced by what was commanded since.
2. **Inversion.** The state wanted is P* = g · P_table(θ*), the steady power of the branch the
   target is reached on (heating when the target grew, cooling when it shrank). The command
   I² R = P̂ + (P* − P̂) · τ / τ_r moves the model state to P* with the response time τ_r < τ
   instead of τ (its own τ_r for a step and for a moving target): a boost while the wire
   is far from its target, the steady current once there,
   saturated between the pre-heat floor and the wire's limit. It needs no feedback and reacts to
   no delay: the delay between the command and the wire only shifts the response in time.
3. **Corrections** against the self-sensed bending θ, once the model state is near its
   target (the sensed bending of a cold wire is noise): a *catch* holds the present thermal
   state when θ is about to cross θ* while moving (the hysteresis keeps the wire there); a
   wire settled far from θ* gives the branch's gain g in one bounded step (state over the
   table's power at the sensed bending) and, beyond its target on the branch it came by,
   changes branch; near the target an integral trim, scheduled by the operating point. A
   wire that has overshot a little is held by its hysteresis rather than switched across it,
   which is what made the earlier law limit-cycle once 20-50 ms of transport were in the loop.

Margins (the observer's loop): with the command I²R = k P* − (k − 1) P̂, k = τ/τ_r, and P̂ the
Smith predictor of :meth:`ThermalPairLaw.measure`, the loop is
L(s) = (k − 1)/(τ s + 1) · (1 + e^(−sT) − e^(−sT̂)), T the link delay and T̂ the lag recognised:
with T̂ = T the delay leaves the loop (the inversion's own first-order loop remains), with T̂ = 0
(the measured currents alone) it is the delayed loop whose gain margin falls to ~2 at 100 ms;
:func:`observer_margins` computes them.

Margins (the trim loop): the inverted plant from g to θ is θ_g/(τ_r s + 1)·e^(−sT), θ_g the
bending gained per unit of g at the target; the trim's rate ω_t/θ_g makes the loop gain
ω_t/(s (τ_r s + 1)) e^(−sT) at every bending: :func:`trim_margins` computes its phase and
gain margins.

Pure numpy, no ROS. One :class:`ThermalPairLaw` per antagonistic section.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .errors import ControlConfigError, require_non_negative
from .link_delay import LAG_SAMPLES

RATE_FILTER = 0.1     # s, low-pass of the sensed bending and of its rate
CATCH_HOLD = 0.1      # s a target must have been held for a catch (not a moving target)
NEAR = 0.1            # the model state within this fraction of its target: feedback on
SETTLED = 0.02        # the model state within this fraction of its target: settled
GAIN_STEP = 0.1       # largest relative change of a model gain learned from one settled state

__all__ = ['ThermalPairConfig', 'SteadyTable', 'ThermalPairLaw', 'observer_margins',
           'trim_margins', 'wire_time_constant']


def wire_time_constant(density: float, specific_heat: float, diameter: float,
                       convection: float, prestrain: float = 0.0) -> float:
    """τ [s] of a thin wire cooled by convection: ρ c d / (4 h (1 + ε_pre)).

    ρ [kg/m³], c [J/(kg K)], d [m] the wire's nominal diameter, h [W/(m² K)], ε_pre [1] the
    prestrain: the heat capacity of the wire over its convective conductance, with the surface
    of the prestrained length (the energy balance ``sma_sim_hw`` integrates)."""
    for name, v in (('density', density), ('specific_heat', specific_heat),
                    ('diameter', diameter), ('convection', convection)):
        if not (math.isfinite(v) and v > 0.0):
            raise ControlConfigError(f'{name} must be > 0 for the wire time constant, got {v!r}')
    return density * specific_heat * diameter / (4.0 * convection * (1.0 + prestrain))


@dataclass(frozen=True)
class ThermalPairConfig:
    """Parameters of the thermal pair law (``control.thermal_pair`` block).

    Attributes
    ----------
    time_constant : float
        τ [s] of the wire; NaN = from the ``material`` block and the wire diameter.
    response_time : float
        τ_r [s]: the model state reaches its target with this time constant while the target
        moves (it changed again within ``CATCH_HOLD`` of its last change: tracking).
    hold_response_time : float
        τ_r [s] for a step (a target changed after being held) and a held target; NaN = the
        same as ``response_time``. Before the observer was a Smith predictor on the measured
        currents, a jittered link made this gentler: commands travelling in bursts held the
        falling boost longer than an observer of the commands assumed, and the extra heat was
        an overshoot the hysteresis kept.
    trim_bandwidth : float
        ω_t [rad/s]: crossover of the trim loop; the trim's rate per radian of bending error
        is ω_t / θ_g at the target's operating point (θ_g = P / (dP/dθ), the bending per unit
        of g), so its margins are the same at every bending (0 = no trim).
    trim_deadband : float
        [rad] of κℓ within which the trim rests (sensing noise, the hysteresis holding).
    trim_delay : float
        [s] after a change of target or side before the trim runs: the transient is the
        model's (the wire follows the model's state with its transport delay, the sensing
        filter and the transformation's slow tail).
    setpoint_lead : float
        [s] a moving target is tracked this far ahead (replaces ``control.setpoint_lead`` for
        the sections of this law: the model lags its target far less than the PID did).
    straight : float
        [rad] a target of less |κℓ| is straight: the pulling wire stays at the floor.
    catch_lead : float
        [s] the wire is caught (its present thermal state held) when its bending, run ahead
        this long at its present rate, crosses the target: the transport delay and the wire's
        lag carry it on by about that much.
    catch_rate : float
        [rad/s] least rate of the sensed bending for a catch (a wire held in its hysteresis
        gap seems to move a little while its current changes: the maps are steady ones).
    settle_rate : float
        [rad/s] a sensed bending closing on its target faster than this is left alone.
    branch_error : float
        [rad] beyond the target on the branch it came by (above it heating, below it cooling),
        the wire is held by its hysteresis: the law changes branch instead of trimming.
    trim_range : (float, float)
        Limits of g.
    """

    time_constant: float = float('nan')
    response_time: float = 0.15
    hold_response_time: float = float('nan')
    trim_bandwidth: float = 2.0
    trim_deadband: float = 0.004
    trim_delay: float = 0.8
    setpoint_lead: float = 0.1
    straight: float = 0.01
    catch_lead: float = 0.1
    catch_rate: float = 0.1
    settle_rate: float = 0.03
    branch_error: float = 0.07
    trim_range: tuple[float, float] = (0.5, 1.6)

    def __post_init__(self) -> None:
        if not (math.isnan(self.time_constant) or self.time_constant > 0.0):
            raise ControlConfigError(f'thermal_pair.time_constant must be > 0 s, got '
                                     f'{self.time_constant!r}')
        require_non_negative(self, 'thermal_pair', (
            'response_time', 'trim_bandwidth', 'trim_deadband', 'trim_delay', 'settle_rate',
            'branch_error', 'catch_lead', 'straight', 'catch_rate', 'setpoint_lead'))
        if not self.response_time > 0.0:
            raise ControlConfigError('thermal_pair.response_time must be > 0 s')
        if not (math.isnan(self.hold_response_time) or self.hold_response_time > 0.0):
            raise ControlConfigError(f'thermal_pair.hold_response_time must be > 0 s (or NaN: '
                                     f'response_time), got {self.hold_response_time!r}')
        lo, hi = self.trim_range
        if not (0.0 < lo <= 1.0 <= hi < math.inf):
            raise ControlConfigError(f'thermal_pair.trim_range must hold 1 within (0, inf), got '
                                     f'{self.trim_range!r}')

    @property
    def held_response_time(self) -> float:
        """τ_r [s] at a held target (the trim loop's, for its margins)."""
        return (self.response_time if math.isnan(self.hold_response_time)
                else self.hold_response_time)

    @classmethod
    def from_description(cls, description: Any, raw: Mapping[str, Any] | None
                         ) -> 'ThermalPairConfig':
        """From the ``control.thermal_pair`` block; τ from ``material`` and the first wire
        unless the block gives ``time_constant``.

        Raises
        ------
        ControlConfigError
            On unknown keys, bad values, or material constants missing for τ.
        """
        raw = dict(raw or {})
        unknown = set(raw) - set(cls.__dataclass_fields__)
        if unknown:
            raise ControlConfigError(f'control.thermal_pair: unknown keys {sorted(unknown)!r}; '
                                     f'known: {sorted(cls.__dataclass_fields__)!r}')
        kwargs: dict[str, Any] = {}
        for key, value in raw.items():
            try:
                kwargs[key] = (tuple(float(v) for v in value) if key == 'trim_range'
                               else float(value))
            except (TypeError, ValueError):
                raise ControlConfigError(f'control.thermal_pair.{key} must be a number, got '
                                         f'{value!r}') from None
        if 'time_constant' not in kwargs:
            material = description.block('material')
            missing = [k for k in ('density', 'specific_heat', 'convection_coefficient')
                       if k not in material]
            if missing or not description.wires:
                raise ControlConfigError(f'control.thermal_pair: the wire time constant needs '
                                         f'material {missing!r} (or give time_constant)')
            wire = description.wires[0]
            kwargs['time_constant'] = wire_time_constant(
                float(material['density']), float(material['specific_heat']),
                float(wire.diameter), float(material['convection_coefficient']),
                float(wire.prestrain))
        return cls(**kwargs)


class SteadyTable:
    """A wire's steady heating power [W] as a function of its section's bending |κℓ| [rad].

    Tabulated once from two calibrated maps: bending → resistance R, resistance → current I;
    the power is I² R.
    """

    def __init__(self, theta: Sequence[float], current: Sequence[float],
                 resistance: Sequence[float]):
        th = np.asarray(theta, dtype=float)
        cur = np.asarray(current, dtype=float)
        res = np.asarray(resistance, dtype=float)
        if th.ndim != 1 or th.shape != cur.shape or th.shape != res.shape or th.size < 2 \
                or np.any(np.diff(th) <= 0.0) or not np.all(np.isfinite(cur * res)):
            raise ControlConfigError('a steady table needs increasing bendings and a finite '
                                     'current and resistance each')
        self._theta = th.tolist()
        self._x = (cur * cur * res).tolist()
        self.reach = float(th[-1])

    @classmethod
    def from_maps(cls, resistance_of: Callable[[float], float],
                  current_of: Callable[[float], float], reach: float, n: int = 49
                  ) -> 'SteadyTable':
        """Sample R = ``resistance_of(θ)``, I = ``current_of(R)`` on n bendings in [0, reach]
        [rad], up to the first bending the maps do not cover."""
        theta, current, resistance = [], [], []
        for t in np.linspace(0.0, reach, n):
            try:
                r = float(resistance_of(float(t)))
            except (ValueError, ArithmeticError):
                break
            theta.append(float(t))
            resistance.append(r)
            current.append(float(current_of(r)))
        return cls(theta, current, resistance)

    def power(self, theta: float) -> float:
        """The steady power [W] at |κℓ| = ``theta`` (clamped to the table)."""
        th = self._theta
        if theta <= th[0]:
            return self._x[0]
        if theta >= th[-1]:
            return self._x[-1]
        if math.isnan(theta):
            return math.nan
        lo = bisect_right(th, theta) - 1        # th[lo] <= theta < th[lo + 1]
        hi = lo + 1
        w = (theta - th[lo]) / (th[hi] - th[lo])
        return self._x[lo] + w * (self._x[hi] - self._x[lo])

    def slope(self, theta: float, step: float = 0.01) -> float:
        """d P / d θ [W/rad] at ``theta`` (central difference)."""
        return (self.power(theta + step) - self.power(theta - step)) / (2.0 * step)


class ThermalPairLaw:
    """The pulling-wire current of one antagonistic section (see the module docstring).

    Parameters
    ----------
    config : ThermalPairConfig
        With a finite ``time_constant``.
    heating, cooling : (SteadyTable, SteadyTable)
        Steady power against bending of each branch; index 0 the + wire, 1 the − wire.
    floor : float
        [A] least current of a wire in use (pre-heat floor).
    limits : (float, float)
        [A] largest current of each wire (the boost may reach it).
    hold_limit : float
        [A] largest steady current (the contraction current: more only heats the austenite).
    """

    def __init__(self, config: ThermalPairConfig, heating: tuple[SteadyTable, SteadyTable],
                 cooling: tuple[SteadyTable, SteadyTable], floor: float,
                 limits: tuple[float, float], hold_limit: float):
        if not config.time_constant > 0.0:
            raise ControlConfigError('the thermal pair law needs the wire time constant')
        self.config = config
        self._heating = heating
        self._cooling = cooling
        self._floor = float(floor)
        self._limits = (float(limits[0]), float(limits[1]))
        self._hold = float(hold_limit)
        self._ratios = (config.time_constant / config.response_time,
                        config.time_constant / config.held_response_time)
        self.reset()

    def reset(self) -> None:
        """Forget the thermal state, the branch and the trim."""
        self.state: list[float] = [math.nan, math.nan]          # P̂ per wire [W]
        self._r = [math.nan, math.nan]                          # last finite R [Ω]
        self._gains = [1.0, 1.0]    # model gain g of the heating and the cooling branch
        self._last_err = math.nan
        self.heating_branch = True
        self._last_target = math.nan
        self._side = 0
        self._held = 0.0           # s since the target, the side or a correction changed
        self._age = math.inf       # s since the target or the side changed
        self._moving = False       # the target changed again within CATCH_HOLD
        self._theta_f = math.nan   # low-passed sensed bending [rad]
        self._rate = 0.0           # its low-passed rate [rad/s]
        # the delay-compensated observer (:meth:`measure`)
        self._pred = [math.nan, math.nan]       # P̂ of the commanded currents [W]
        self._meas = [math.nan, math.nan]       # P̂ of the measured currents [W]
        # newest first: per command, _pred after it [W] and the command [A], of both wires
        self._hist: deque[tuple[float, float, float, float]] = deque(maxlen=LAG_SAMPLES)

    def start(self, currents: tuple[float, float], resistances: tuple[float, float]) -> None:
        """Start the observer of a wire not yet observed at the measured I² R [W] (a wire found
        carrying a current is taken as settled at it)."""
        for k in (0, 1):
            if math.isfinite(resistances[k]):
                self._r[k] = resistances[k]
            if math.isnan(self.state[k]):
                c, r = currents[k], self._r[k]
                self.state[k] = c * c * r if math.isfinite(c * c * r) else 0.0
                self._pred[k] = self._meas[k] = self.state[k]

    def observe(self, currents: tuple[float, float], dt: float) -> None:
        """Advance the observer by the currents [A] commanded for the next dt [s] (heating
        power from the last measured resistance): the prediction, ahead of the link delay."""
        if not dt > 0.0 or math.isnan(self.state[0]) or math.isnan(self.state[1]):
            return
        a = -math.expm1(-dt / self.config.time_constant)
        for k in (0, 1):
            r = self._r[k]
            if math.isfinite(r):
                step = a * (currents[k] * currents[k] * r - self._pred[k])
                self._pred[k] += step
                self.state[k] += step
        self._hist.appendleft((self._pred[0], self._pred[1], currents[0], currents[1]))

    def measure(self, currents: tuple[float, float], dt: float, lag: int) -> None:
        """The currents [A] measured at this sample (they flowed over the last dt [s]), and
        the link's ``lag`` [samples] (:class:`~sma_control.link_delay.LinkDelay`).

        The measured currents are what reached the wires -- late by the link's delay, with
        commands lost or merged by a bursty link. A second observer integrates them, and the
        state the law uses is that one advanced by what was commanded since (a Smith
        predictor): P̂ = P̂_meas + P̂_pred(now) − P̂_pred(now − lag). On an ideal link P̂ is
        the commanded prediction; when the currents that flow differ from the commands (lost
        or merged in bursts, clipped, a source off its calibration) the difference enters
        the state one lag late, with no command inside that loop. A current not measured
        (NaN) counts as the one commanded ``lag`` samples ago."""
        hist = self._hist
        if not dt > 0.0 or not hist or math.isnan(self._meas[0]) or math.isnan(self._meas[1]):
            return
        a = -math.expm1(-dt / self.config.time_constant)
        newest = hist[0]
        then = hist[min(lag, len(hist) - 1)]
        for k in (0, 1):
            r = self._r[k]
            c = currents[k]
            if not math.isfinite(c):
                c = then[2 + k]
            if math.isfinite(r):
                self._meas[k] += a * (c * c * r - self._meas[k])
            self.state[k] = self._meas[k] + (newest[k] - then[k])

    def _track(self, theta: float, dt: float) -> float:
        """Low-passed rate [rad/s] of the sensed bending (0 until known)."""
        if not (math.isfinite(theta) and dt > 0.0):
            return self._rate
        if math.isnan(self._theta_f):
            self._theta_f = theta
            return self._rate
        prev = self._theta_f
        self._theta_f += -math.expm1(-dt / RATE_FILTER) * (theta - prev)
        self._rate += -math.expm1(-dt / RATE_FILTER) * ((self._theta_f - prev) / dt - self._rate)
        return self._rate

    def _table(self, k: int) -> SteadyTable:
        return (self._heating if self.heating_branch else self._cooling)[k]

    def theta_gain(self, side: int, theta_sp: float) -> float:
        """θ_g [rad]: bending gained per unit of the model gain g at ``theta_sp`` on the
        present branch, P / (dP/dθ) (at least 0.01 rad: the onset's step in the table)."""
        table = self._table(0 if side > 0 else 1)
        slope = table.slope(theta_sp, step=0.02)
        p = table.power(theta_sp)
        return max(p / slope, 0.01) if slope > 0.0 else 10.0

    @property
    def gain(self) -> float:
        """The model gain g of the present branch [1]."""
        return self._gains[0 if self.heating_branch else 1]

    def _set_gain(self, value: float) -> None:
        lo, hi = self.config.trim_range
        self._gains[0 if self.heating_branch else 1] = min(max(value, lo), hi)

    def command(self, side: int, theta_sp: float, theta: float, dt: float
                ) -> tuple[float, float, float]:
        """Current [A] of the pulling wire of ``side``, the model target P* [W] and the gain.

        ``theta_sp`` and ``theta`` are the target and the sensed |κℓ| [rad] on that side (θ
        NaN: no correction this tick). Call :meth:`start` first. A new side starts on the
        heating branch; a target above the last one selects the heating branch, below it the
        cooling branch.
        """
        cfg = self.config
        theta_sp = max(theta_sp, 0.0)
        changed = side != self._side or theta_sp != self._last_target
        if side != self._side:
            self._side = side
            self.heating_branch = True
        elif changed and not math.isnan(self._last_target):
            self.heating_branch = theta_sp > self._last_target
        self._last_target = theta_sp
        if changed:
            self._moving = self._age <= CATCH_HOLD
            self._held = self._age = 0.0
        else:
            self._held += max(dt, 0.0)
            self._age += max(dt, 0.0)
        k = 0 if side > 0 else 1
        p_hat = self.state[k]
        r = self._r[k]
        if theta_sp < cfg.straight:
            # held straight: the wire below its transformation, at the floor (warming it to
            # the onset would only heat the robot, and its slack is what the floor is for)
            self._last_err = math.nan
            return self._floor, math.nan, self.gain
        err = theta - theta_sp
        moving = self._track(theta, dt)
        if math.isfinite(err) and math.isfinite(p_hat) and dt > 0.0:
            self._correct(side, theta_sp, err, moving, p_hat, changed, dt)
        p_t = self.gain * self._table(k).power(theta_sp)
        if not (math.isfinite(r) and r > 0.0 and math.isfinite(p_hat)):
            return self._floor, p_t, self.gain
        p_t = min(p_t, self._hold * self._hold * r)
        tracking = self._moving and self._age <= CATCH_HOLD
        u2 = (p_hat + (p_t - p_hat) * self._ratios[0 if tracking else 1]) / r
        lo = self._floor
        hi = self._limits[k]
        return math.sqrt(min(max(u2, lo * lo), hi * hi)), p_t, self.gain

    def _correct(self, side: int, theta_sp: float, err: float, moving: float, p_hat: float,
                 changed: bool, dt: float) -> None:
        """The feedback on the sensed bending: catch, branch change, trim."""
        cfg = self.config
        k = 0 if side > 0 else 1
        prev = self._last_err
        ahead = err + moving * cfg.catch_lead
        self._last_err = ahead
        p_t = self.gain * self._table(k).power(theta_sp)
        if p_hat < (1.0 - NEAR) * p_t:
            # far below its thermal target the wire is cold or warming: its sensed bending
            # (noisy at a low current) tells nothing the model does not know
            self._last_err = math.nan
            return
        if self._held > CATCH_HOLD and math.isfinite(prev) and prev * ahead < 0.0 \
                and (ahead > 0.0) == (moving > 0.0) and abs(moving) > cfg.catch_rate:
            # the wire is about to cross its target: hold the thermal state it has now, where
            # the hysteresis keeps it (the branch's gain learns that state)
            self._set_gain(p_hat / max(self._table(k).power(theta_sp), 1e-12))
            self._held = 0.0
            return
        band = cfg.trim_deadband
        if self._held <= cfg.trim_delay or abs(err) <= band:
            return
        if abs(moving) > cfg.settle_rate:
            return              # still moving: the model's transient or the slow tail
        if abs(err) > cfg.branch_error:
            if abs(p_hat - p_t) >= SETTLED * p_t:
                return          # the model state is still on its way
            # settled far from the target: the wire sits on the present branch at the state
            # the model holds, so that branch's gain is the ratio of that state to the table's
            # power at the sensed bending (the mismatch of convection, resistivity or
            # transformation temperatures scales both branches alike)
            table_power = self._table(k).power(max(err + theta_sp, 0.0))
            g = self.gain
            self._set_gain(min(max(p_hat / max(table_power, 1e-12), g * (1.0 - GAIN_STEP)),
                               g * (1.0 + GAIN_STEP)))
            self._held = 0.0
            if (err > 0.0) == self.heating_branch:
                # beyond the target on the branch it came by: only the other branch's steady
                # state gets it back across the hysteresis
                learned = self.gain
                self.heating_branch = not self.heating_branch
                self._set_gain(learned)
            return
        # integral on the bending error outside the band, at the rate that gives the trim loop
        # the crossover ω_t at this operating point
        rate = cfg.trim_bandwidth / self.theta_gain(side, theta_sp)
        self._set_gain(self.gain - rate * (err - math.copysign(band, err)) * dt)


def observer_margins(time_constant: float, response_time: float, delay: float, lag: float
                     ) -> tuple[float, float]:
    """Phase margin [deg] and gain margin [1] of the observer's loop (module docstring).

    L(s) = (k − 1)/(τ s + 1) · (1 + e^(−sT) − e^(−sT̂)), k = τ/τ_r: ``time_constant`` τ [s],
    ``response_time`` τ_r [s], ``delay`` T [s] (link and sampling), ``lag`` T̂ [s] (the lag
    the predictor assumes). Evaluated on a dense logarithmic frequency grid, the phase
    unwrapped; the lowest phase margin over every gain crossover, inf when the phase never
    reaches −180°.
    """
    k = time_constant / response_time
    w = np.logspace(-3.0, 4.0, 200001)
    s = 1j * w
    loop = (k - 1.0) / (time_constant * s + 1.0) * (1.0 + np.exp(-s * delay) - np.exp(-s * lag))
    mag = np.abs(loop)
    phase = np.unwrap(np.angle(loop))
    cross = np.flatnonzero(np.diff(np.sign(mag - 1.0)))
    pm = min((180.0 + math.degrees(phase[i]) for i in cross), default=math.inf)
    down = np.flatnonzero(np.diff(np.sign(phase + math.pi)))
    gm = 1.0 / mag[down[0]] if down.size else math.inf
    return pm, float(gm)


def trim_margins(bandwidth: float, response_time: float, delay: float
                 ) -> tuple[float, float, float]:
    """Phase margin [deg], gain margin [1] and crossover [rad/s] of the trim loop.

    L(s) = ω_t e^(−sT) / (s (τ_r s + 1)): ``bandwidth`` ω_t [rad/s] (the trim's rate times
    θ_g), ``response_time`` τ_r [s], ``delay`` T [s] (transport plus sensing filter).
    """
    from scipy.optimize import brentq

    kg = bandwidth

    def mag(w: float) -> float:
        return kg / (w * math.hypot(1.0, w * response_time)) - 1.0

    def phase(w: float) -> float:
        return -math.pi / 2 - math.atan(w * response_time) - w * delay

    wc = brentq(mag, 1e-6, 1e4)
    pm = math.degrees(math.pi + phase(wc))
    if delay <= 0.0:
        return pm, math.inf, wc          # the phase reaches -180 deg only at infinity
    w180 = brentq(lambda w: phase(w) + math.pi, 1e-6, 1e4)
    gm = 1.0 / (mag(w180) + 1.0)
    return pm, gm, wc
