"""The whole robot's physics: wires, backbones and tendril zones under commanded currents.

:class:`RobotSim` is the simulated hardware that the driver's sim backend, the serial board
emulator and the I2C chip emulators run. It holds no clock: time advances only by
:meth:`RobotSim.step`. Given the same description, seed and sequence of calls it produces the
same truth and the same measurements.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sma_kinematics.arc import Arc
from sma_description.material import require_material
from sma_kinematics.mappings import arcs_from_strains

from .backbone import BackboneModel
from .errors import SimulationError, UnknownWireError
from .measurement import MeasurementModel
from .parameters import load_physics
from .tendril import TendrilModel
from .types import Measurement, SimTruth
from .wire import WireBank

__all__ = ['RobotSim']

MAX_STEP = 10.0                 # s, longest single call of step (substepped internally)


class RobotSim:
    """Physics of one robot.

    Parameters
    ----------
    description : RobotDescription
        The robot (``sma_description.load_robot``); its material (``material:`` block,
        :class:`sma_description.Material`) and its ``physics:`` block
        (:mod:`sma_sim_hw.parameters`) give the parameters.
    seed : int
        Seed of the measurement noise.

    Raises
    ------
    ParameterError
        If a physics parameter is bad.
    sma_description.MaterialError
        If the robot has wire-driven sections but no ``material:`` block.
    """

    def __init__(self, description, *, seed: int = 0) -> None:
        self.description = description
        self.physics = load_physics(description)
        self.wire_ids: tuple[str, ...] = tuple(description.wire_ids)
        n = len(self.wire_ids)
        self._n = n
        kinds = {s.id: s.kind for s in description.sections}
        self._zone_idx = np.array([j for j, w in enumerate(description.wires)
                                   if kinds[w.section] == 'tendril'], dtype=int)
        self._wire_idx = np.array([j for j, w in enumerate(description.wires)
                                   if kinds[w.section] != 'tendril'], dtype=int)
        p = self.physics
        self._wires = None
        self._backbone = None
        self._wire_list = [int(j) for j in self._wire_idx]
        self._zone_list = [int(j) for j in self._zone_idx]
        #: the wires' material (None for a robot without wire-driven sections)
        self.material = (require_material(description, 'the physics') if self._wire_list
                         else None)
        if self._wire_list:
            wires = [description.wires[j] for j in self._wire_list]
            self._wires = WireBank(wires, self.material, p.ambient_temperature,
                                   p.phase_relaxation_time)
            self._backbone = BackboneModel(description, self._wire_list,
                                           self._wires.axial_stiffness, p.backbone_inertia,
                                           p.damping_ratio)
            self._wires.strain = list(self._backbone.strain)
        self._tendril = None
        if self._zone_list:
            zones = [description.wires[j] for j in self._zone_list]
            self._tendril = TendrilModel(zones, description.block('tendril'),
                                         p.ambient_temperature, p.zone_time_constant,
                                         p.zone_temperature_rise)
        self._max_current = np.array([w.max_current for w in description.wires], dtype=float)
        self._broken = [False] * n
        self._any_broken = False
        self._current = [0.0] * n
        self._commanded = [0.0] * n
        self._time = 0.0
        self._tendril_arcs = self._solve_tendril()
        self._meter = MeasurementModel(p, np.random.default_rng(seed))

    # ------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time since construction [s]."""
        return self._time

    @property
    def max_current(self) -> NDArray[np.float64]:
        """Each channel's hard current limit from the description [A] (a copy)."""
        return self._max_current.copy()

    def step(self, currents: ArrayLike, dt: float) -> None:
        """Apply ``currents`` [A] (description order) for ``dt`` [s].

        The step is split into substeps of at most ``physics.max_substep``. Currents are
        applied as given (limits are the driver's job); a broken wire carries none.

        Raises
        ------
        SimulationError
            If ``currents`` has the wrong shape or a non-finite value, or ``dt`` is not in
            (0, 10] s; the state is then unchanged.
        """
        seq = currents.reshape(-1).tolist() if isinstance(currents, np.ndarray) else currents
        try:
            cur = [float(c) for c in seq]
        except (TypeError, ValueError):
            cur = None
        if cur is None or len(cur) != self._n:
            raise SimulationError(f'currents must have shape ({self._n},) for wires '
                                  f'{self.wire_ids!r}, got {currents!r}')
        if not all(map(math.isfinite, cur)):
            raise SimulationError(f'currents must be finite, got {cur!r}')
        if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating)) \
                or not math.isfinite(dt) or not 0.0 < dt <= MAX_STEP:
            raise SimulationError(f'dt must be a number in (0, {MAX_STEP}] s, got {dt!r}')
        self._commanded = cur
        if self._any_broken:
            cur = [0.0 if b else c for c, b in zip(cur, self._broken)]
        self._current = cur
        dt = float(dt)
        if self._wires is not None:
            # wires and backbones are substepped; the tendril zone model is exact
            steps = max(1, int(math.ceil(dt / self.physics.max_substep - 1e-9)))
            h = dt / steps
            wires, backbone = self._wires, self._backbone
            wire_cur = [cur[j] for j in self._wire_list]
            for _ in range(steps):
                wires.step(wire_cur, backbone.strain, h)
                backbone.step(wires.forces(), h)
        if self._tendril is not None:
            zone_cur = np.array([cur[j] for j in self._zone_list])
            if self._tendril.step(zone_cur, dt):
                self._tendril_arcs = self._solve_tendril()
        self._time += dt

    def break_wire(self, wire_id: str) -> None:
        """Make ``wire_id`` an open circuit: no current flows, its resistance reads NaN.

        Raises
        ------
        UnknownWireError
            If the robot has no such wire.
        """
        if wire_id not in self.wire_ids:
            raise UnknownWireError(f'unknown wire {wire_id!r}; wires: {self.wire_ids!r}')
        self._broken[self.wire_ids.index(wire_id)] = True
        self._any_broken = True

    def truth(self) -> SimTruth:
        """The true state now (new arrays)."""
        n = self._n
        temp = np.zeros(n)
        xi = np.zeros(n)
        strain = np.zeros(n)
        force = np.zeros(n)
        res = np.zeros(n)
        if self._wires is not None:
            w, j = self._wires, self._wire_idx
            temp[j] = w.temperature
            xi[j] = w.xi
            strain[j] = w.strain
            force[j] = w.forces()
            res[j] = w.resistances
        if self._tendril is not None:
            t, j = self._tendril, self._zone_idx
            temp[j] = t.temperature
            xi[j] = 1.0 - t.transformed()
            strain[j] = t.strains()
            res[j] = self.physics.zone_resistance
        broken = np.array(self._broken)
        res = np.where(broken, np.inf, res)
        return SimTruth(arcs=self._arcs(), temperature=temp, martensite=xi, strain=strain,
                        force=force, resistance=res, current=np.array(self._current))

    def measure(self) -> Measurement:
        """Read every channel through the ADC model (advances the noise generator)."""
        res = np.zeros(self._n)
        if self._wires is not None:
            res[self._wire_idx] = self._wires.resistances
        if self._tendril is not None:
            res[self._zone_idx] = self.physics.zone_resistance
        broken = np.array(self._broken)
        res = np.where(broken, np.inf, res)
        return self._meter.measure(np.array(self._current), res, np.array(self._commanded),
                                   broken)

    # ------------------------------------------------------------------------------------
    def _arcs(self) -> list[Arc]:
        arcs: list[Arc | None] = [None] * len(self.description.sections)
        if self._backbone is not None:
            for k, arc in zip(self._backbone.section_index, self._backbone.arcs()):
                arcs[k] = arc
        for k, arc in self._tendril_arcs.items():
            arcs[k] = arc
        return [a if a is not None else Arc(0.0, 0.0, s.length)
                for a, s in zip(arcs, self.description.sections)]

    def _solve_tendril(self) -> dict[int, Arc]:
        if self._tendril is None:
            return {}
        strains = np.zeros(self._n)
        if self._wires is not None:
            strains[self._wire_idx] = self._wires.strain
        strains[self._zone_idx] = self._tendril.strains()
        arcs = arcs_from_strains(self.description, strains)
        return {k: arcs[k] for k, s in enumerate(self.description.sections)
                if s.kind == 'tendril'}
