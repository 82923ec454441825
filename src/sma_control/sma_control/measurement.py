"""Plausibility of a ``wire_states`` sample: which measured values a wire can physically give.

The controller's state (PID integrators, measurement and branch filters, the self-sensing heat
state, the learned rest resistances) integrates every sample it is fed, so one impossible
value -- a spoofed ``1e308``, a corrupt frame, a value in the wrong unit -- would stay in it:
``1e308²`` overflows to inf and ``inf - inf`` is NaN, after which the loop never recovers by
itself. :func:`check_sample` says which values of a sample are impossible, per value:

resistance [Ω]
    NaN is *normal*: the topic contract says a wire through which no current flows has no
    measurable resistance (the driver publishes NaN below its sensing threshold, for an open
    wire and for an isolated channel). Anything else must be finite and inside the wire's band
    ``[RESISTANCE_BAND[0], RESISTANCE_BAND[1]] × R_nominal``, with R_nominal = ρ_M·L·strands/A
    from the robot description (martensite resistivity, installed length, strands in series,
    cross-section of the wire's diameter). A 150 µm NiTi wire's resistance moves by about
    ±8 % over its stroke (R = ρL²/V: 4 % contraction, 2·4 %) and by a few per cent with phase
    and temperature; on the simulator the three robots read 0.93-1.09 × R_nominal. A factor
    of two either way is therefore far outside anything a working wire reads, and catches a
    short (R → 0), a wrong unit (mΩ, kΩ) and any spoofed or corrupt number. A wire without
    geometry (the tendril's zones) gets the wide :data:`ABSOLUTE_RESISTANCE` band.
current [A]
    Must lie in ``[-CURRENT_TOLERANCE, max_current·(1 + CURRENT_MARGIN) + CURRENT_TOLERANCE]``
    of the wire's description limit: current sources do not reverse, the driver never applies
    more than ``max_current``, and the margin covers ADC noise (the simulated ADCs read down
    to -2 mA) and gain error. NaN means the channel was not measured (an isolated I2C
    monitor) and is plausible only together with a NaN resistance: a resistance is V/I, so a
    finite resistance with an unknown current is not a measurement.

What the caller does with a fault is its policy; the controller node and
:class:`sma_control.loop.ControlLoop` drop the whole sample (see the sma_control README).
No rclpy here: plain numpy, tested in ``test/test_measurement.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ['RESISTANCE_BAND', 'ABSOLUTE_RESISTANCE', 'CURRENT_TOLERANCE', 'CURRENT_MARGIN',
           'nominal_resistance', 'MeasurementLimits', 'SampleFault', 'check_sample',
           'describe_faults']

#: band of a plausible resistance, as factors of the wire's nominal resistance [1]
RESISTANCE_BAND = (0.5, 2.0)
#: band [Ω] of a plausible resistance for a wire whose nominal resistance is unknown (no
#: diameter, length or resistivity in the description): 1 mΩ (a short) to 10 kΩ (a metre of
#: 25 µm wire is ~2 kΩ)
ABSOLUTE_RESISTANCE = (1.0e-3, 1.0e4)
#: [A] measured current tolerated below zero and above the margin (ADC noise and offset)
CURRENT_TOLERANCE = 0.01
#: fraction of a wire's max_current a measurement may exceed it by (gain error, overshoot)
CURRENT_MARGIN = 0.2


def nominal_resistance(description: Any) -> NDArray[np.float64]:
    """Each wire's nominal resistance [Ω], ρ_M·L·strands/(π d²/4); NaN where unknown.

    ρ_M is ``material.resistivity_martensite`` [Ω m]; L [m] the wire's installed ``length``
    per strand, ``strands`` legs in series, d [m] its ``diameter``.
    """
    rho = description.block('material').get('resistivity_martensite')
    out = np.full(len(description.wires), np.nan)
    try:
        rho = float(rho) if rho is not None else math.nan
    except (TypeError, ValueError):
        return out
    if not (math.isfinite(rho) and rho > 0.0):
        return out
    for j, w in enumerate(description.wires):
        if w.diameter > 0.0 and w.length > 0.0:
            out[j] = rho * w.length * max(int(w.strands), 1) / (math.pi * w.diameter ** 2 / 4.0)
    return out


@dataclass(frozen=True)
class MeasurementLimits:
    """Per-wire bounds of a plausible measurement, in description order.

    ``resistance_min``, ``resistance_max`` [Ω]; ``current_min``, ``current_max`` [A].
    """

    wire_ids: tuple[str, ...]
    resistance_min: NDArray[np.float64]
    resistance_max: NDArray[np.float64]
    current_min: NDArray[np.float64]
    current_max: NDArray[np.float64]

    def __post_init__(self) -> None:
        # (r_min, r_max, i_min, i_max) of every wire as plain floats: check_sample's bands
        object.__setattr__(self, '_bands', list(zip(
            *(np.asarray(b, dtype=float).tolist() for b in (
                self.resistance_min, self.resistance_max, self.current_min,
                self.current_max)))))

    @classmethod
    def from_description(cls, description: Any) -> 'MeasurementLimits':
        """The bands of the module docstring for every wire of ``description``."""
        nominal = nominal_resistance(description)
        known = np.isfinite(nominal)
        r_min = np.where(known, RESISTANCE_BAND[0] * nominal, ABSOLUTE_RESISTANCE[0])
        r_max = np.where(known, RESISTANCE_BAND[1] * nominal, ABSOLUTE_RESISTANCE[1])
        limit = np.array([float(w.max_current) for w in description.wires])
        return cls(tuple(description.wire_ids), r_min, r_max,
                   np.full(limit.shape, -CURRENT_TOLERANCE),
                   limit * (1.0 + CURRENT_MARGIN) + CURRENT_TOLERANCE)


class SampleFault(NamedTuple):
    """One impossible value of a sample: ``quantity`` 'resistance' [Ω] or 'current' [A] of
    ``wire``, its ``value`` and the plausible band ``[low, high]``."""

    wire: str
    quantity: str
    value: float
    low: float
    high: float

    def __str__(self) -> str:
        unit = 'Ohm' if self.quantity == 'resistance' else 'A'
        if self.quantity == 'current' and math.isnan(self.value):
            return f'{self.wire} current nan with a finite resistance'
        return (f'{self.wire} {self.quantity} {self.value:.4g} {unit} outside '
                f'[{self.low:.4g}, {self.high:.4g}] {unit}')


def check_sample(resistance: ArrayLike, current: ArrayLike, limits: MeasurementLimits
                 ) -> tuple[SampleFault, ...]:
    """The impossible values of one sample (empty when every value is plausible).

    Parameters
    ----------
    resistance, current : (n,) array_like
        Measured resistance [Ω] (NaN = not measured) and current [A] per wire, in the order
        of ``limits.wire_ids``.

    Raises
    ------
    ValueError
        If an array does not have one value per wire.
    """
    r = np.asarray(resistance, dtype=float)
    i = np.asarray(current, dtype=float)
    n = len(limits.wire_ids)
    if r.shape != (n,) or i.shape != (n,):
        raise ValueError(f'need one resistance and one current per wire ({n}), got shapes '
                         f'{r.shape!r} and {i.shape!r}')
    faults = []
    samples = zip(r.tolist(), i.tolist(), limits._bands)
    for j, (r_j, i_j, (r_lo, r_hi, i_lo, i_hi)) in enumerate(samples):
        r_nan = math.isnan(r_j)
        # NaN fails every comparison, inf fails the band: only NaN is excused, and only here
        if not (r_nan or r_lo <= r_j <= r_hi):
            faults.append(SampleFault(limits.wire_ids[j], 'resistance', r_j, r_lo, r_hi))
        # a NaN current is plausible only with a NaN resistance
        bad_i = (not r_nan) if math.isnan(i_j) else not (i_lo <= i_j <= i_hi)
        if bad_i:
            faults.append(SampleFault(limits.wire_ids[j], 'current', i_j, i_lo, i_hi))
    return tuple(faults)


def describe_faults(faults: tuple[SampleFault, ...], most: int = 2) -> str:
    """A short text of ``faults``: the first ``most`` of them and how many more."""
    text = '; '.join(str(f) for f in faults[:most])
    if len(faults) > most:
        text += f' (+{len(faults) - most} more)'
    return text
