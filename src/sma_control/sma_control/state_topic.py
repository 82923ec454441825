"""The layout of the controller's ``~/state`` topic (sensor_msgs/JointState for plotting).

One entry ``<wire>/<field>`` per wire and field of :data:`STATE_FIELDS`, in that order, the
value in ``position``: setpoint, measurement, error [Ω] (error = measurement − setpoint); p, i,
d [A] the PID terms; command [A]; strain [1] self-sensed; mode: the index into
:data:`MODE_CODES`. :class:`StateRate` picks the control steps that publish it
(``state_rate``).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from .types import LoopOutput, WireMode

__all__ = ['STATE_FIELDS', 'MODE_CODES', 'StateRate', 'state_names', 'state_values']

STATE_FIELDS = ('setpoint', 'measurement', 'error', 'p', 'i', 'd', 'command', 'strain', 'mode')
#: ``mode`` codes, in this order: 0 idle, 1 floor, 2 pulse, 3 ramp, 4 active, 5 limited,
#: 6 feed_forward, 7 hold, 8 autotune (open-loop identification step).
MODE_CODES = tuple(m.value for m in WireMode) + ('autotune',)


def state_names(wire_ids: Sequence[str]) -> list[str]:
    """The entry names of ``~/state`` for ``wire_ids``."""
    return [f'{w}/{f}' for w in wire_ids for f in STATE_FIELDS]


def state_values(out: LoopOutput, currents: NDArray[np.float64], autotune_wire: int | None
                 ) -> NDArray[np.float64]:
    """The ``position`` values of ``~/state`` for one control step's output ``out`` and the
    commanded ``currents`` [A]; ``autotune_wire`` (index) is in its identification step."""
    st = out.state
    modes = np.array([MODE_CODES.index(m.value) for m in st.modes], dtype=float)
    if autotune_wire is not None:
        modes[autotune_wire] = MODE_CODES.index('autotune')
    return np.stack([st.setpoint, st.measurement, st.error, st.p, st.i, st.d, currents,
                     out.strains, modes], axis=1).reshape(-1)


class StateRate:
    """Which control steps publish ``~/state`` at its rate."""

    def __init__(self) -> None:
        self._last = -math.inf                  # s, stamp of the last publication

    def due(self, stamp: float, rate: float) -> bool:
        """Whether the step stamped ``stamp`` [s] publishes at ``rate`` [Hz] (0: every
        step; a stamp before the last one, a clock reset, publishes)."""
        if rate == 0.0 or stamp - self._last >= 1.0 / rate or stamp < self._last:
            self._last = stamp
            return True
        return False
