"""Section topology: how each section of a robot is actuated, derived once from its wires.

=================  ============================================================================
``PAIR``           a planar section with one wire on each side (ψ = 0 and ψ = 180°): an
                   antagonistic pair, one wire pulls while the other is held at a floor
``SPATIAL``        a spatial section with two or more wires around the backbone (the
                   three-wire section of Goergen): (κ, φ) mapped to wire-strain targets
``PLANAR``         any other planar section (for example a single wire against the backbone)
``TENDRIL``        the activation zones of a tendril section (open loop, one zone at a time)
=================  ============================================================================

Pure Python; :func:`section_layouts` is called by the loader, and the result is the
description's ``topology`` attribute.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import Any, NamedTuple, Sequence

__all__ = ['SectionTopology', 'SectionLayout', 'section_layouts']


class SectionTopology(str, Enum):
    """How a section is actuated (module docstring)."""

    PAIR = 'pair'
    SPATIAL = 'spatial'
    PLANAR = 'planar'
    TENDRIL = 'tendril'


class SectionLayout(NamedTuple):
    """One section's topology.

    Attributes
    ----------
    index : int
        The section's index, base to tip.
    id : str
        Its id.
    topology : SectionTopology
        How it is actuated.
    wires : tuple of int
        Indices (description order) of its wires.
    pair : tuple of int, or None
        For a ``PAIR``: the indices of its (plus, minus) wires, the wire at ψ = 0 (bends the
        section towards +x, κ > 0) first; ``None`` otherwise.
    """

    index: int
    id: str
    topology: SectionTopology
    wires: tuple[int, ...]
    pair: tuple[int, int] | None = None


def section_layouts(sections: Sequence[Any], wires: Sequence[Any]) -> tuple[SectionLayout, ...]:
    """The :class:`SectionLayout` of every section (``sections`` and ``wires`` as in a
    :class:`~sma_description.model.RobotDescription`)."""
    out = []
    for i, sec in enumerate(sections):
        idx = tuple(j for j, w in enumerate(wires) if w.section == sec.id)
        pair = None
        if sec.kind == 'tendril':
            kind = SectionTopology.TENDRIL
        elif sec.kind == 'spatial':
            kind = SectionTopology.SPATIAL
        else:
            plus = [j for j in idx if math.cos(wires[j].angle) > 0.5]
            minus = [j for j in idx if math.cos(wires[j].angle) < -0.5]
            if len(idx) == 2 and len(plus) == 1 and len(minus) == 1:
                kind, pair = SectionTopology.PAIR, (plus[0], minus[0])
            else:
                kind = SectionTopology.PLANAR
        out.append(SectionLayout(i, sec.id, kind, idx, pair))
    return tuple(out)
