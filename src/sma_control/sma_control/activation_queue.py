"""The feed-forward robot's control (ATBR tendril): zone activations run one at a time.

Section setpoints become zone heating times through the tendril model's inverse
(:class:`~sma_control.feedforward.TendrilModel`, the ATBR paper's eqs. 3-4); each activation
heats one zone at the supply current for its time, with the model's gap between activations.
The executed activations accumulate into the predicted pitch change of every zone, from which
the strains and shapes are reported. Zones only shorten: a target that needs a zone longer
again is clamped to what the present shape allows.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray

from .feedforward import TendrilModel, schedule_activations
from .types import Activation, WireMode

__all__ = ['ActivationQueue']


class ActivationQueue:
    """Queued zone activations and the pitch change they predict.

    Parameters
    ----------
    model : TendrilModel
    wire_ids : tuple of str
        The zones' wire ids in the robot's order.
    """

    def __init__(self, model: TendrilModel, wire_ids: tuple[str, ...]):
        self.model = model
        self.wire_ids = tuple(wire_ids)
        self._index = {w: j for j, w in enumerate(self.wire_ids)}
        self.reset()

    def reset(self) -> None:
        """Nothing queued, nothing executed."""
        n = len(self.wire_ids)
        self.pitch = np.zeros(n)       # predicted accumulated Δp [m/turn]
        self.planned = np.zeros(n)     # including the queued activations
        self.queue: list[Activation] = []
        self._remaining = 0.0
        self._gap = 0.0

    def clear(self) -> None:
        """Drop the queued activations (the executed ones stay)."""
        self.queue = []
        self._remaining = 0.0

    def add(self, times: Mapping[str, float]) -> list[Activation]:
        """Heat zones for given times [s] (e.g. ATBR Table I presets)."""
        model = self.model
        sched = schedule_activations(model, times)
        self.queue.extend(sched)
        self.planned = np.maximum(self.planned + model.pitch_change(model.times_array(times)),
                                  -model.config.max_pitch_change)
        return sched

    def target(self, i: int, wires: list[int], kappa: float, phi: float
               ) -> tuple[float, float, bool]:
        """Queue the activations that bend section i (its zones ``wires``) towards curvature
        ``kappa`` [1/m] in direction ``phi`` [rad]; returns the predicted (κ, φ) and whether
        the target was out of reach."""
        model = self.model
        bends = [(0.0, 0.0)] * len(model.description.sections)
        kappa_abs, phi_eff = (abs(kappa), phi + (math.pi if kappa < 0 else 0.0))
        bends[i] = (kappa_abs, phi_eff)
        clamped = False
        want = model.pitch_for_shape(bends)[wires]
        limit = -model.config.max_pitch_change
        if np.any(want < limit):
            want = np.maximum(want, limit)
            clamped = True
        extra = want - self.planned[wires]
        if np.any(extra > 1e-12):
            clamped = True                      # one-way: cannot lengthen a zone again
        full = np.zeros(len(self.wire_ids))
        full[wires] = np.minimum(extra, 0.0)
        # heating time from the present state of each zone (its contraction so far ignored
        # by eq. 4, which starts from a cold zone)
        times = model.heating_time(full)
        self.add({self.wire_ids[j]: float(times[j]) for j in wires if times[j] > 0.0})
        a = model.shape_from_pitch(self.planned)[i]
        return a.kappa, a.phi, clamped

    def update(self, dt: float, last_currents: NDArray, max_current: NDArray
               ) -> tuple[NDArray, list[WireMode]]:
        """One tick: account for the ``dt`` [s] the previous command ``last_currents`` was
        applied, start the next activation; returns the currents [A] and modes."""
        model = self.model
        n = len(self.wire_ids)
        out = np.zeros(n)
        modes = [WireMode.IDLE] * n
        if self.queue:
            act = self.queue[0]
            j = self._index[act.wire]
            if last_currents[j] > 0.0:
                self._remaining -= dt
            elif self._gap > 0.0:
                self._gap -= dt
            if self._remaining <= 0.5 * dt and last_currents[j] > 0.0:
                heat = np.zeros(n)
                heat[j] = act.duration
                self.pitch = np.maximum(self.pitch + model.pitch_change(heat),
                                        -model.config.max_pitch_change)
                self.queue.pop(0)
                self._gap = model.config.gap
                self._remaining = 0.0
        if self.queue and self._gap <= 1e-9:
            act = self.queue[0]
            j = self._index[act.wire]
            if last_currents[j] == 0.0:
                self._remaining = act.duration
            out[j] = min(act.current, max_current[j])
            modes[j] = WireMode.FEED_FORWARD
        return out, modes

    def strains(self) -> NDArray:
        """Each zone's strain [1] from the executed activations (model)."""
        return self.model.strains(self.pitch)

    def arcs(self) -> list[Any]:
        """The section shapes the executed activations give (model)."""
        return self.model.shape_from_pitch(self.pitch)
