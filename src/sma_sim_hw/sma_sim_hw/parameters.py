"""Simulation parameters of a robot, read from the ``physics:`` block.

Every key is SI (temperatures in K). A key missing from the robot description takes the
default below (the simulated electronics and environment: ADC resolution and noise, ambient,
integration step); a key that is present is validated (finite, in range) and an unknown key is
an error, so that a typo cannot silently fall back to a default.

The wire's material (``material:`` block) is the robot description's
(:mod:`sma_description.material`, shared with the driver's overheat guard): it has no
defaults. ``Material`` and ``load_material`` are still found here for one release (with a
``DeprecationWarning``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, fields
from typing import Any, Mapping

from sma_description.material import CELSIUS

from .errors import ParameterError

__all__ = ['Physics', 'load_physics', 'CELSIUS']


@dataclass(frozen=True)
class Physics:
    """Simulation and electronics parameters (one set per robot)."""

    ambient_temperature: float = CELSIUS + 20.0   # K
    max_substep: float = 2.0e-3                   # s, longest internal integration step
    backbone_inertia: float = 1.0e-5              # kg m^2, generalised inertia per bending angle
    damping_ratio: float = 0.7                    # 1, of the straight backbone with its wires
    phase_relaxation_time: float = 0.02           # s, relaxation outside a transformation band
    voltage_lsb: float = 2.0e-3                   # V, ADC resolution of the voltage channel
    current_lsb: float = 0.25e-3                  # A, ADC resolution of the current channel
    voltage_noise: float = 1.0e-3                 # V, standard deviation
    current_noise: float = 0.1e-3                 # A, standard deviation
    voltage_offset: float = 0.0                   # V, constant ADC offset
    sensing_threshold: float = 5.0e-3             # A, below it no resistance is reported
    compliance_voltage: float = 12.0              # V, what an open, driven channel reads
    zone_time_constant: float = 6.0               # s, tendril zone heating/cooling
    zone_temperature_rise: float = 80.0           # K, steady zone rise at the supply current
    zone_resistance: float = 0.5                  # Ohm, tendril channel incl. contacts


_LIMITS: dict[str, tuple[float, float]] = {
    'damping_ratio': (0.0, 100.0),
    'voltage_offset': (-10.0, 10.0),
    'voltage_noise': (0.0, 10.0),
    'current_noise': (0.0, 10.0),
    'voltage_lsb': (0.0, 10.0),
    'current_lsb': (0.0, 10.0),
}


def _build(cls: type, block: Mapping[str, Any], name: str) -> Any:
    known = {f.name: f.default for f in fields(cls)}
    unknown = sorted(set(block) - set(known))
    if unknown:
        raise ParameterError(f'{name}: unknown key(s) {unknown!r}; known: {sorted(known)!r}')
    values: dict[str, float] = {}
    for key, default in known.items():
        raw = block.get(key, default)
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise ParameterError(f'{name}.{key}: must be a number, got {raw!r}')
        value = float(raw)
        lo, hi = _LIMITS.get(key, (0.0, math.inf))
        strict = key not in _LIMITS
        if not math.isfinite(value) or value < lo or value > hi or (strict and value <= 0.0):
            bound = '> 0' if strict else f'in [{lo!r}, {hi!r}]'
            raise ParameterError(f'{name}.{key}: must be finite and {bound}, got {raw!r}')
        values[key] = value
    return cls(**values)


def load_physics(description) -> Physics:
    """The :class:`Physics` of a robot description's ``physics:`` block."""
    return _build(Physics, description.block('physics'), 'physics')


def __getattr__(name: str) -> Any:
    if name in ('Material', 'load_material'):
        warnings.warn(f'sma_sim_hw.parameters.{name} is deprecated: use sma_description.Material '
                      f'and sma_description.require_material', DeprecationWarning, stacklevel=2)
        from sma_description.material import Material, require_material
        if name == 'Material':
            return Material
        return lambda description: require_material(description, 'the physics')
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
