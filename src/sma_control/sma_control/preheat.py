"""Pre-heating of SMA wires, exactly as the fish paper's §3.2 and Fig. 9 describe it.

While a section is in use, no wire's current drops below a floor (10 % of the maximum applied
current, 50 mA of 500 mA in the paper), so the passive wire of an antagonistic pair stays warm
and taut (no slack from the two-way effect) and can start pulling at once. When a wire becomes
the active one, it gets a short high pulse (500 mA for 150 ms), then a ramp from 10 % to 100 %
of the current the PID asks for. Every number is a parameter; ``enabled=False`` turns all of
it off (floor 0, no pulse, no ramp): the PID output then goes to the wire unchanged.

The paper does not give the ramp's duration; ``ramp_time`` defaults to 0.2 s (two control
periods of its 10 Hz loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Mapping

from .errors import ControlConfigError
from .types import WireMode

__all__ = ['PreheatConfig', 'WirePreheater', 'cooling_limited_frequency',
           'floor_temperature_rise']


@dataclass(frozen=True)
class PreheatConfig:
    """Pre-heating parameters (fish paper §3.2).

    Attributes
    ----------
    enabled : bool
        Master switch.
    reference_current : float
        The maximum applied current the fractions refer to [A] (0.5 A in the paper).
    floor_fraction : float
        Floor of every wire of an active section, as a fraction of ``reference_current`` (0.1).
    pulse_current : float
        Current of the activation pulse [A] (0.5).
    pulse_time : float
        Duration of the activation pulse [s] (0.15).
    ramp_start_fraction : float
        Start of the ramp as a fraction of the PID target (0.1); it ends at 1.
    ramp_time : float
        Duration of the ramp [s] (not given by the paper; 0.2).
    """

    enabled: bool = True
    reference_current: float = 0.5
    floor_fraction: float = 0.1
    pulse_current: float = 0.5
    pulse_time: float = 0.15
    ramp_start_fraction: float = 0.1
    ramp_time: float = 0.2

    def __post_init__(self) -> None:
        checks = (('reference_current', self.reference_current, 0.0, math.inf),
                  ('floor_fraction', self.floor_fraction, 0.0, 1.0),
                  ('pulse_current', self.pulse_current, 0.0, math.inf),
                  ('pulse_time', self.pulse_time, 0.0, math.inf),
                  ('ramp_start_fraction', self.ramp_start_fraction, 0.0, 1.0),
                  ('ramp_time', self.ramp_time, 0.0, math.inf))
        for name, value, low, high in checks:
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not (low <= value <= high) or math.isnan(value):
                raise ControlConfigError(
                    f'preheat.{name} must be a number in [{low}, {high}], got {value!r}')

    @cached_property
    def floor(self) -> float:
        """The floor current [A] (0 when disabled)."""
        return self.floor_fraction * self.reference_current if self.enabled else 0.0

    @classmethod
    def from_mapping(cls, raw: Mapping[str, Any] | None) -> 'PreheatConfig':
        """From the ``control.preheat`` block of a robot description (unknown keys rejected)."""
        raw = dict(raw or {})
        known = set(cls.__dataclass_fields__)
        unknown = set(raw) - known
        if unknown:
            raise ControlConfigError(f'control.preheat: unknown keys {sorted(unknown)!r}; '
                                     f'known: {sorted(known)!r}')
        return cls(**raw)


class WirePreheater:
    """Pre-heating state machine of one wire: passive (floor) → pulse → ramp → active.

    Parameters
    ----------
    config : PreheatConfig
    max_current : float
        The wire's hard limit [A]; pulse and floor are clipped to it.
    """

    def __init__(self, config: PreheatConfig, max_current: float):
        self.config = config
        self.max_current = max_current
        self.reset()

    def reset(self) -> None:
        """Back to passive (the next activation gets a pulse again)."""
        self._active = False
        self._elapsed = 0.0

    @property
    def active(self) -> bool:
        """True while the wire is the driving wire of its section."""
        return self._active

    def update(self, active: bool, target: float, dt: float, in_use: bool = True
               ) -> tuple[float, WireMode]:
        """The current to apply this tick.

        Parameters
        ----------
        active : bool
            The wire is the one that must pull (allocation's decision).
        target : float
            The PID's current for it [A] (ignored when passive).
        dt : float
            Time since the previous tick [s] (<= 0 leaves the phase where it is).
        in_use : bool
            Its section is being controlled; if not, the wire gets no floor.

        Returns
        -------
        current : float
            [A], in [0, max_current].
        mode : WireMode
        """
        cfg = self.config
        floor = min(cfg.floor, self.max_current) if in_use else 0.0
        if not active:
            self._active = False
            self._elapsed = 0.0
            return floor, (WireMode.FLOOR if floor > 0.0 else WireMode.IDLE)
        target = min(max(target, 0.0), self.max_current)
        if not self._active:
            self._active = True
            self._elapsed = 0.0
        else:
            self._elapsed += max(dt, 0.0)
        if not cfg.enabled:
            return target, WireMode.ACTIVE
        t = self._elapsed
        if t < cfg.pulse_time:
            return min(cfg.pulse_current, self.max_current), WireMode.PULSE
        t -= cfg.pulse_time
        if t < cfg.ramp_time:
            frac = cfg.ramp_start_fraction + (1.0 - cfg.ramp_start_fraction) * t / cfg.ramp_time
            return max(frac * target, floor), WireMode.RAMP
        return max(target, floor), WireMode.ACTIVE


def floor_temperature_rise(current: float, resistance: float, convection: float,
                           diameter: float, length: float) -> float:
    """Steady warming [K] of a wire held at ``current`` [A]: I²R over its convective
    conductance h·π·d·ℓ (``resistance`` [Ω], ``convection`` h [W/(m² K)], ``diameter`` d [m],
    ``length`` ℓ [m] the installed length of all its strands together)."""
    conductance = convection * math.pi * diameter * length
    if not conductance > 0.0:
        raise ControlConfigError(f'a wire needs convection, diameter and length > 0, got '
                                 f'{convection!r}, {diameter!r}, {length!r}')
    return current * current * resistance / conductance


def cooling_limited_frequency(peak_temperature: float, martensite_start: float,
                              ambient: float, time_constant: float,
                              floor_rise: float = 0.0) -> float:
    """Highest frequency [Hz] an antagonistic pair can follow, bounded by passive cooling.

    Each wire has half a period, while the other pulls, to cool from its ``peak_temperature``
    [K] back to ``martensite_start`` M_s [K], where it gives way to the antagonist: first
    order towards ambient + ``floor_rise`` [K] (the pre-heat floor keeps it that much warmer)
    with ``time_constant`` τ [s], t = τ ln((T_peak − T_∞)/(M_s − T_∞)), f = 1 / (2 t).
    Pre-heating cannot shorten it (its floor lengthens it); only a lower peak does.
    inf if the peak is not above M_s; 0 if the floor keeps the wire above M_s.
    """
    t_inf = ambient + floor_rise
    if peak_temperature <= martensite_start:
        return math.inf
    if martensite_start <= t_inf:
        return 0.0
    t_cool = time_constant * math.log((peak_temperature - t_inf) / (martensite_start - t_inf))
    return 1.0 / (2.0 * t_cool)
