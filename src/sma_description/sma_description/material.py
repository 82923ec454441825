"""The SMA wire material of a robot: the ``material:`` block of its description.

One block per robot, shared by everything that needs the wire's material: the physics
(sma_sim_hw: heat, phase transformation, stress, resistance) and the driver's overheat guard
(sma_driver: density, specific heat, convection coefficient). The block is validated once,
when the description is loaded (:func:`parse_material`); a consumer takes it with
:func:`require_material`, which raises if the block is missing. There is no default for a
value that changes the wire's heat, transformation or resistance: a missing or bad one is a
:class:`~sma_description.errors.MaterialError` naming the field, never a fallback (a safety
limit must not move without a word). The only keys that may be left out have a neutral value:
the resistivities' temperature coefficients (0, no temperature dependence), the mixing
exponent (1, the linear rule of mixtures) and the reference temperature of the resistivities
(needed only with a nonzero temperature coefficient).

Every key is SI, temperatures in K. Sources of the shipped values: the robot files under
``robots/`` (the fish paper's Table A1, Flexinol and SAES data, calibrations in
``src/sma_sim_hw/README.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

from .errors import MaterialError

__all__ = ['Material', 'CELSIUS', 'REQUIRED_KEYS', 'NEUTRAL_DEFAULTS', 'THERMAL_KEYS',
           'parse_material', 'require_material']

CELSIUS = 273.15

#: The overheat guard's constants (density, specific heat, convection coefficient).
THERMAL_KEYS = ('density', 'specific_heat', 'convection_coefficient')


@dataclass(frozen=True)
class Material:
    """SMA wire material (one set per robot; SI units, temperatures in K).

    Attributes
    ----------
    density : float
        [kg/m^3].
    specific_heat : float
        [J/(kg K)].
    convection_coefficient : float
        h [W/(m^2 K)] of the wire in still air.
    austenite_start, austenite_finish, martensite_start, martensite_finish : float
        Transformation temperatures A_s < A_f, M_f < M_s [K] at zero stress.
    stress_coefficient_austenite, stress_coefficient_martensite : float
        C_A, C_M [Pa/K].
    austenite_modulus, martensite_modulus : float
        E_A, E_M [Pa].
    transformation_strain : float
        ε_T [1], the maximum recoverable strain.
    detwinning_stress : float
        Stress of the detwinning plateau [Pa].
    resistivity_martensite, resistivity_austenite : float
        ρ_M, ρ_A [Ω m] at ``reference_temperature``.
    resistivity_tc_martensite, resistivity_tc_austenite : float
        Temperature coefficients [1/K] (neutral default 0).
    resistivity_mixing_exponent : float
        n of the austenite weight (1 - ξ)^n [1] (neutral default 1).
    reference_temperature : float
        [K], where the resistivities are given (default 293.15 K; required with a nonzero
        temperature coefficient).
    """

    density: float
    specific_heat: float
    convection_coefficient: float
    austenite_start: float
    austenite_finish: float
    martensite_start: float
    martensite_finish: float
    stress_coefficient_austenite: float
    stress_coefficient_martensite: float
    austenite_modulus: float
    martensite_modulus: float
    transformation_strain: float
    detwinning_stress: float
    resistivity_martensite: float
    resistivity_austenite: float
    resistivity_tc_martensite: float = 0.0
    resistivity_tc_austenite: float = 0.0
    resistivity_mixing_exponent: float = 1.0
    reference_temperature: float = CELSIUS + 20.0


#: Keys with a neutral value, which a block may leave out.
NEUTRAL_DEFAULTS: dict[str, float] = {
    'resistivity_tc_martensite': 0.0, 'resistivity_tc_austenite': 0.0,
    'resistivity_mixing_exponent': 1.0, 'reference_temperature': CELSIUS + 20.0}
#: Keys every material block must give.
REQUIRED_KEYS = tuple(f.name for f in fields(Material) if f.name not in NEUTRAL_DEFAULTS)

#: Closed ranges of the keys that are not simply finite and > 0.
_LIMITS: dict[str, tuple[float, float]] = {
    'transformation_strain': (1e-4, 0.1),
    'resistivity_tc_martensite': (-1e-2, 1e-2),
    'resistivity_tc_austenite': (-1e-2, 1e-2),
    'resistivity_mixing_exponent': (1.0, 4.0),
    'detwinning_stress': (0.0, 1e9),
}


def _fail(source: str, where: str, message: str) -> MaterialError:
    return MaterialError(f'robot description {source!r}: {where}: {message}')


def parse_material(block: Any, source: str = '<memory>') -> Material:
    """Validate a ``material:`` block (a mapping, as parsed from YAML).

    Raises
    ------
    MaterialError
        For a block that is not a mapping, an unknown key, a missing required key
        (:data:`REQUIRED_KEYS`), a value that is not a finite number in its range, or
        transformation temperatures out of order; the message names the field
        (``material.<key>``) and quotes the value.
    """
    if not isinstance(block, Mapping):
        raise _fail(source, 'material', f'must be a mapping, got {block!r}')
    known = [f.name for f in fields(Material)]
    unknown = sorted(set(block) - set(known))
    if unknown:
        raise _fail(source, 'material', f'unknown key(s) {unknown!r}; known: {sorted(known)!r}')
    missing = [k for k in REQUIRED_KEYS if k not in block]
    if missing:
        raise _fail(source, f'material.{missing[0]}',
                    f'missing (no default: required are {list(REQUIRED_KEYS)!r}; '
                    f'missing {missing!r})')
    values: dict[str, float] = {}
    for key in known:
        raw = block.get(key, NEUTRAL_DEFAULTS.get(key))
        where = f'material.{key}'
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise _fail(source, where, f'must be a number, got {raw!r}')
        value = float(raw)
        lo, hi = _LIMITS.get(key, (0.0, math.inf))
        strict = key not in _LIMITS
        if not math.isfinite(value) or value < lo or value > hi or (strict and value <= 0.0):
            bound = '> 0' if strict else f'in [{lo!r}, {hi!r}]'
            raise _fail(source, where, f'must be finite and {bound}, got {raw!r}')
        values[key] = value
    if (values['resistivity_tc_martensite'] or values['resistivity_tc_austenite']) \
            and 'reference_temperature' not in block:
        raise _fail(source, 'material.reference_temperature',
                    'missing (a nonzero resistivity temperature coefficient needs the '
                    'temperature the resistivities are given at)')
    mat = Material(**values)
    if not (mat.martensite_finish < mat.martensite_start and
            mat.austenite_start < mat.austenite_finish):
        raise _fail(source, 'material',
                    'need martensite_finish < martensite_start and austenite_start < '
                    f'austenite_finish, got M_f={mat.martensite_finish!r}, '
                    f'M_s={mat.martensite_start!r}, A_s={mat.austenite_start!r}, '
                    f'A_f={mat.austenite_finish!r}')
    return mat


def require_material(description: Any, consumer: str) -> Material:
    """The validated material of ``description`` (its ``material`` attribute), for
    ``consumer`` (named in the message: "the driver's overheat guard", "the physics").

    Raises
    ------
    MaterialError
        If the description has no ``material:`` block; the message names the wires that need
        it.
    """
    material = getattr(description, 'material', None)
    if material is None:
        wires = [w.id for w in description.wires if w.diameter > 0.0]
        raise _fail(description.source, 'material',
                    f'missing: {consumer} needs it for the wires {wires!r}')
    return material
