"""Each wire's resistance straight and cold: the reference of its geometric strain and of the
scale that maps a wire of another batch onto its calibration.

:class:`RestResistance` takes every sample the control loop accepts and keeps, per wire,

- the rest resistance [Ω]: from the calibrated strain map at the wire's prestrain where there is
  one, else the mean of its first ``REST_SAMPLES`` cold readings (current at most
  ``passive_current``);
- the resistance scale (``control.rescale_threshold``): calibrated / measured rest resistance,
  set once from the first cold readings when they differ from the calibration by more than the
  threshold, so that the self-sensing maps see the resistance the calibrated wire would read;
- the passive wires' strain from geometry alone (``control.passive_geometry``).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from .errors import CalibrationError

__all__ = ['RestResistance', 'REST_SAMPLES', 'COLD_WAIT']

REST_SAMPLES = 20   # cold readings averaged into a wire's rest resistance
COLD_WAIT = 0.3     # s a wire to be driven stays at the floor for its cold readings, at most


class RestResistance:
    """Rest resistance, resistance scale and geometric passive strain of a robot's wires.

    Parameters
    ----------
    wire_ids : sequence of str
    prestrain : (n,) array
        Each wire's installed strain [1].
    config : LoopConfig
        Read for ``sensing``, ``passive_current``, ``rescale_threshold``, ``preheat.floor``
        and ``passive_geometry``; :meth:`reset` takes a new one.
    """

    def __init__(self, wire_ids: tuple[str, ...], prestrain: NDArray, config: Any):
        self.wire_ids = tuple(wire_ids)
        self._prestrain: list[float] = np.asarray(prestrain, dtype=float).tolist()
        self.reset(config)

    def reset(self, config: Any) -> None:
        """Forget every reading; the calibrated rest resistances of ``config`` apply.

        The per-wire state is plain floats (a list per quantity, in wire order): the loop's
        samples are a few wires each."""
        self.config = config
        n = len(self.wire_ids)
        #: each wire's rest resistance [Ω] (NaN: not known yet)
        self.rest: list[float] = self.calibrated().tolist()
        self._rest_count = [float(REST_SAMPLES) if math.isfinite(v) else 0.0 for v in self.rest]
        self._cold_r = [0.0] * n             # mean of the first cold readings [Ω]
        self._cold_count = [0.0] * n
        self._cold_wait = [0.0] * n          # s a driven wire waited for them
        #: calibrated / measured rest resistance of each wire [1]
        self.scale = [1.0] * n

    def calibrated(self) -> NDArray:
        """Each wire's resistance [Ω] straight and cold (at its prestrain), from the calibration.

        The reference of the passive wires' geometric strain. From the calibrated map rather
        than from readings, so a controller started (or restarted, or fed a replayed bag) while
        the robot is bent senses the same strains as one started on a straight robot. NaN where
        there is no map: the mean of the first cold readings is used there.
        """
        rest = np.full(len(self.wire_ids), np.nan)
        sensing = self.config.sensing
        if sensing is None:
            return rest
        for j, wid in enumerate(self.wire_ids):
            m = sensing.maps.get(wid)
            if m is None:
                continue
            try:
                value = m.resistance(self._prestrain[j], self.config.passive_current)
            except (ValueError, ArithmeticError):
                continue
            if math.isfinite(value) and value > 0.0:
                rest[j] = value
        return rest

    def learn(self, r: list[float], i_meas: list[float], flags: list[str]) -> None:
        """Take one accepted sample: resistances [Ω] (NaN: unmeasured) and currents [A] per
        wire; a wire found rescaled appends its warning to ``flags``."""
        if min(self._rest_count, default=REST_SAMPLES) < REST_SAMPLES:
            self._learn_rest(r, i_meas)
        if min(self._cold_count, default=REST_SAMPLES) < REST_SAMPLES:
            self._learn_scale(r, i_meas, flags)

    def _learn_rest(self, r: list[float], i_meas: list[float]) -> None:
        """Running mean of each wire's first REST_SAMPLES finite readings taken cold.

        One reading carries the ADC's noise (about 0.4 % of R at the sensing current, i.e.
        0.25 % of strain); the mean of REST_SAMPLES brings it below 0.1 % of R, so the strains
        sensed from it do not depend on which sample happened to come first.
        """
        passive = self.config.passive_current
        count, rest = self._rest_count, self.rest
        for j, (r_j, i_j) in enumerate(zip(r, i_meas)):
            if count[j] < REST_SAMPLES and math.isfinite(r_j) and abs(i_j) <= passive:
                n = count[j] + 1.0
                prev = rest[j] if math.isfinite(rest[j]) else 0.0
                rest[j] = prev + (r_j - prev) / n
                count[j] = n

    def _learn_scale(self, r: list[float], i_meas: list[float], flags: list[str]) -> None:
        """Each wire's resistance scale (``rescale_threshold``) from its first cold readings."""
        threshold = self.config.rescale_threshold
        if threshold <= 0.0:
            return
        passive = self.config.passive_current
        count, cold = self._cold_count, self._cold_r
        for j, (r_j, i_j) in enumerate(zip(r, i_meas)):
            if not (count[j] < REST_SAMPLES and math.isfinite(r_j) and r_j > 0.0
                    and abs(i_j) <= passive):
                continue
            count[j] += 1.0
            cold[j] += (r_j - cold[j]) / count[j]
            if count[j] < REST_SAMPLES:
                continue
            cal = self._scale_reference(j)
            ratio = cold[j] / cal if math.isfinite(cal) else 1.0
            if abs(ratio - 1.0) > threshold:
                self.scale[j] = 1.0 / ratio
                flags.append(f'wire {self.wire_ids[j]!r} reads {100.0 * (ratio - 1.0):+.1f} % '
                             f'against its calibrated rest resistance {cal:.4g} Ohm: its '
                             f'readings are scaled by {1.0 / ratio:.4f} for the self-sensing '
                             f'maps (recalibrate: python -m sma_control.calibration)')

    def _scale_reference(self, j: int) -> float:
        """Wire j's calibrated resistance [Ω] straight at the sensing current: from its
        bending map where it has one (the map its section is sensed by), else its strain map
        at its prestrain; NaN without either."""
        sensing = self.config.sensing
        bm = sensing.bending_maps.get(self.wire_ids[j]) if sensing is not None else None
        if bm is None:
            return float(self.calibrated()[j])
        try:
            return float(bm.resistance(0.0, current=self.config.preheat.floor))
        except CalibrationError:
            return math.nan

    def scale_pending(self, j: int, dt: float) -> bool:
        """Wire j's resistance scale still wants cold readings (for at most COLD_WAIT)."""
        if self.config.rescale_threshold <= 0.0 or self._cold_count[j] >= REST_SAMPLES:
            return False
        self._cold_wait[j] += dt
        return self._cold_wait[j] < COLD_WAIT

    def passive_strains(self, eps: list[float], r: list[float], i_meas: list[float],
                        wires: Sequence[int]) -> list[float]:
        """The strains [1] with those of the cold passive ``wires`` (indices; the spatial
        sections') from geometry.

        A wire at the pre-heat floor stays martensite at a constant temperature, so its
        resistance R = ρ_M L²/V changes with its length only: ε = (1 + ε_pre)·sqrt(R/R_rest)
        − 1 with R_rest the rest resistance (straight, at prestrain ε_pre). This replaces the
        calibrated map there (``control.passive_geometry``), whose fit is weakest at the floor
        current, where the ADC resolves R coarsely.
        """
        cfg = self.config
        if not cfg.passive_geometry or not wires:
            return eps
        out = list(eps)
        for j in wires:
            rest = self.rest[j]
            if abs(i_meas[j]) <= cfg.passive_current and math.isfinite(r[j]) \
                    and math.isfinite(rest):
                out[j] = (1.0 + self._prestrain[j]) * math.sqrt(r[j] / rest) - 1.0
        return out
