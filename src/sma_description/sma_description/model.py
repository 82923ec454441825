"""The robot model: sections, wires, backbones and the description that holds them.

A description fixes the topology every node agrees on: the ids and order of sections and wires
(channels), their geometry and the hard current limits. Package-specific blocks (``physics``,
``control``, ``driver``, ``tendril``) are kept as plain mappings for the package that owns them
to validate; the ``material`` block is validated by this package (:mod:`.material`), since the
physics and the driver's overheat guard share it. Units are SI throughout; angles in radians.

Frozen dataclasses, no behaviour beyond lookups; :mod:`sma_description.loader` builds them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from .material import Material
from .topology import SectionLayout, SectionTopology

__all__ = ['Backbone', 'Section', 'Wire', 'RobotDescription', 'MAX_WIRE_TEMPERATURE_CEILING',
           'SECTION_KINDS', 'MODES']

SECTION_KINDS = ('spatial', 'planar', 'tendril')
MODES = ('closed_loop', 'feed_forward')
#: K, default of ``driver.max_wire_temperature_ceiling``: 200 °C, well above A_f and below
#: where NiTi degrades. No runtime parameter may set the driver's overheat limit above it.
MAX_WIRE_TEMPERATURE_CEILING = 473.15


@dataclass(frozen=True)
class Backbone:
    """Elastic backbone of one section.

    ``shape`` is ``rod`` (``diameter`` [m]) or ``strip`` (``width`` x ``thickness`` [m], bending
    about the thin axis); ``modulus`` is Young's modulus [Pa].
    """

    shape: str
    modulus: float
    diameter: float = 0.0
    width: float = 0.0
    thickness: float = 0.0

    @property
    def second_moment(self) -> float:
        """Second moment of area I [m^4] about the bending axis."""
        if self.shape == 'rod':
            return math.pi * self.diameter ** 4 / 64.0
        return self.width * self.thickness ** 3 / 12.0

    @property
    def bending_stiffness(self) -> float:
        """Flexural rigidity E*I [N m^2]."""
        return self.modulus * self.second_moment


@dataclass(frozen=True)
class Section:
    """One constant-curvature section.

    ``length`` [m] is the neutral-fibre length; ``straight_before`` [m] an inactive straight
    segment between the previous section's tip and this section's base; ``spacers`` the number of
    spacer disks including base and tip (``spacers - 1`` guided segments, Goergen eq. 8).
    """

    id: str
    kind: str
    length: float
    straight_before: float = 0.0
    spacers: int = 2
    backbone: Backbone | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    @property
    def planar(self) -> bool:
        """True for a section that bends in the x-z plane only (signed kappa, phi = 0)."""
        return self.kind == 'planar'

    @property
    def guided_segments(self) -> int:
        """Number of wire segments between consecutive spacer disks (n of Goergen eq. 8)."""
        return max(self.spacers - 1, 1)


@dataclass(frozen=True)
class Wire:
    """One channel: an SMA wire (or a tendril activation zone).

    ``angle`` [rad] is ψ around the backbone from base x towards y; ``offset`` [m] the distance
    from the neutral fibre; ``length`` [m] the wire's installed (prestrained) length along the
    section; ``strands`` parallel legs (2 for the V-shaped wire); ``max_current`` [A] the absolute
    limit no topic or parameter may raise.
    """

    id: str
    section: str
    angle: float
    max_current: float
    offset: float = 0.0
    length: float = 0.0
    diameter: float = 0.0
    strands: int = 1
    prestrain: float = 0.0
    extra: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class RobotDescription:
    """A validated robot description (see the module docstring).

    ``max_wire_temperature_ceiling`` [K] (``driver.max_wire_temperature_ceiling``, default
    :data:`MAX_WIRE_TEMPERATURE_CEILING`) is, like each wire's ``max_current``, a hard limit
    of the robot: the driver's ``max_wire_temperature`` may not be set above it.
    ``material`` is the validated ``material:`` block (None when the file has none; see
    :func:`sma_description.material.require_material`); ``topology`` the layout of every
    section, base to tip (:mod:`sma_description.topology`), derived once by the loader.
    """

    id: str
    base_frame: str
    mode: str
    max_channels_on: int
    sections: tuple[Section, ...]
    wires: tuple[Wire, ...]
    source: str
    description: str = ''
    blocks: Mapping[str, Any] = field(default_factory=dict)
    max_wire_temperature_ceiling: float = MAX_WIRE_TEMPERATURE_CEILING
    material: Material | None = None
    topology: tuple[SectionLayout, ...] = ()

    @property
    def wire_ids(self) -> tuple[str, ...]:
        """Channel ids in description order (the order of ``current_command``)."""
        return tuple(w.id for w in self.wires)

    @property
    def section_ids(self) -> tuple[str, ...]:
        """Section ids, base to tip."""
        return tuple(s.id for s in self.sections)

    def section(self, section_id: str) -> Section:
        """The section called ``section_id``."""
        for s in self.sections:
            if s.id == section_id:
                return s
        raise KeyError(section_id)

    def wires_of(self, section_id: str) -> tuple[Wire, ...]:
        """The wires (channels) acting on ``section_id``, in description order."""
        return tuple(w for w in self.wires if w.section == section_id)

    @property
    def pairs(self) -> dict[int, tuple[int, int]]:
        """The antagonistic pairs: section index -> (plus, minus) wire indices."""
        return {s.index: s.pair for s in self.topology
                if s.topology is SectionTopology.PAIR and s.pair is not None}

    def block(self, name: str) -> Mapping[str, Any]:
        """A package-specific block (``material``, ``physics``, ``control``, ...), or ``{}``."""
        return self.blocks.get(name, {}) or {}
