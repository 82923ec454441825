"""What every section's controller shares: its plan, its wires' drives, the per-sample signals,
raw resistance setpoints and the passive-strain limiter.

A section is asked for a shape (``Plan.kind == 'shape'``: strain targets of its wires from a
section setpoint) or for raw wire resistances (``'wires'``: the self-sensing experiment, one
PID per wire on its resistance). :class:`SectionControl` runs the ``'wires'`` plan for every
section kind; :class:`~sma_control.pair_section.PairSection` and
:class:`~sma_control.spatial_section.SpatialSection` add their own ``'shape'`` law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np

from sma_kinematics.arc import Arc

from .allocation import passive_limit_factor
from .lead import SetpointLead
from .self_sensing import PairBending
from .types import WireMode
from .wire_drive import WireDrive

__all__ = ['Plan', 'Signals', 'Record', 'ResistanceSlopes', 'SectionControl', 'STRAIGHT']

#: [rad] a section target of less bending |κℓ| is straight; held for :data:`STRAIGHT_HOLD`
#: it leaves every wire of the section at the pre-heat floor.
STRAIGHT = 1e-6
#: [s] a straight target held this long is a straight section, not a setpoint trajectory
#: passing through zero (a swim stroke's zero crossing keeps its wires' heating going).
STRAIGHT_HOLD = 0.25


class Plan(NamedTuple):
    """What a section is asked to do: ``kind`` 'shape' or 'wires'."""

    kind: str
    targets: dict[int, float]        # wire index -> strain target ('shape') or R ('wires')
    arc: Arc | None = None
    extra: frozenset = frozenset()   # 'shape' of a spatial section: the pulling wires
    r_targets: Mapping[int, float] | None = None   # resistance of each strain target [Ω]


@dataclass
class Signals:
    """The loop's per-wire signals after the present sample (plain floats, a list per
    quantity indexed by wire: a robot has a few wires, a sample is a few floats)."""

    filtered: list[float]        # low-passed controlled strain [1] (NaN: none yet)
    last_r: list[float]          # measured resistance [Ω]
    r_branch: list[float]        # low-passed resistance deciding a feed-forward branch [Ω]
    i2: list[float]              # low-passed measured current squared [A²]
    unmeasured: list[float]      # s each wire has had no valid reading
    last_currents: list[float]   # the previous command [A]
    heat: list[float]            # heat state [W] (the steady power of its temperature; NaN: none)
    now: float | None = None     # time of the present sample [s]

    @classmethod
    def empty(cls, n: int) -> 'Signals':
        nan = [math.nan] * n
        return cls(list(nan), list(nan), list(nan), [0.0] * n, [0.0] * n, [0.0] * n, list(nan))


@dataclass
class Record:
    """Per-wire setpoint, measurement and P/I/D terms of one tick, and the commands (lists
    indexed by wire)."""

    out: list[float]
    modes: list[WireMode]
    sp: list[float]
    meas: list[float]
    p: list[float]
    i: list[float]
    d: list[float]

    @classmethod
    def empty(cls, n: int) -> 'Record':
        nan = [math.nan] * n
        return cls([0.0] * n, [WireMode.IDLE] * n, nan, list(nan), list(nan), list(nan),
                   list(nan))

    def terms(self, j: int, res: Any) -> None:
        """Wire j's P, I and D terms from a PID result (or a record of the same fields)."""
        self.p[j], self.i[j], self.d[j] = res.p, res.i, res.d


class ResistanceSlopes:
    """dε/dR [1/Ω] of each wire for raw resistance setpoints, cached per calibration.

    From a wire's bending map and the pair geometry where it has one (the pulling wire's
    regime), else from its strain map, else ``nominal_slope``.
    """

    def __init__(self, wire_ids: tuple[str, ...], pair_bending: PairBending, nominal: float):
        self.wire_ids = tuple(wire_ids)
        self.nominal = nominal
        self._cache: dict[tuple[int, int], float] = {}
        self._geo: dict[int, float] = {}          # dε/dθ of a pulling pair wire (geometry)
        for i, (plus, minus) in pair_bending.pairs.items():
            thetas, e_plus, e_minus = pair_bending.tables[i]
            k = thetas > math.radians(10.0)
            self._geo[plus] = float(np.polyfit(thetas[k], e_plus[k], 1)[0])
            self._geo[minus] = float(np.polyfit(thetas[k], e_minus[k], 1)[0])

    def __call__(self, j: int, sensing: Any) -> float:
        key = (j, id(sensing))
        hit = self._cache.get(key)
        if hit is None:
            hit = self._cache[key] = self._compute(j, sensing)
        return hit

    def _compute(self, j: int, sensing: Any) -> float:
        bm = sensing.bending_maps.get(self.wire_ids[j]) if sensing is not None else None
        if bm is not None and j in self._geo:
            lo, hi = (bm.r_range if math.isfinite(bm.r_range[0])
                      else (bm.r_ref - bm.r_scale, bm.r_ref + bm.r_scale))
            th = bm.value(np.array([lo, hi]), np.array([0.3, 0.3]))
            dth = float((th[1] - th[0]) / (hi - lo)) if hi > lo else 0.0
            if dth != 0.0:
                return dth * self._geo[j]
        m = sensing.maps.get(self.wire_ids[j]) if sensing is not None else None
        if m is None:
            return self.nominal
        lo, hi = m.r_range
        e = m.value(np.array([lo, hi]), np.array([0.0, 0.0]))
        s = float((e[1] - e[0]) / (hi - lo)) if hi > lo else 0.0
        return s if s != 0.0 else self.nominal


class SectionControl:
    """One section's controller: its wires' drives, its setpoint lead, the 'wires' plan.

    Parameters
    ----------
    section_id : str
    wires : list of int
        Indices of the section's wires in the robot's wire order.
    drives : list of WireDrive
        Their drives (owned by this section).
    lead : SetpointLead
    config : LoopConfig
        The loop's configuration in force (the loop replaces it on run-time changes).
    slopes : ResistanceSlopes
    """

    def __init__(self, section_id: str, wires: list[int], drives: list[WireDrive],
                 lead: SetpointLead, config: Any, slopes: ResistanceSlopes):
        self.section_id = section_id
        self.wires = list(wires)
        self.drives = list(drives)
        self.lead = lead
        self.config = config
        self.slopes = slopes
        self.reset()

    def reset(self) -> None:
        """Forget controller state (the drives are reset by the loop, which owns them all)."""
        self.lead.reset()
        self._straight_since: float | None = None    # s: since when the target is straight

    def idle(self) -> None:
        """No plan: the pre-heaters restart, the lead forgets its target."""
        for d in self.drives:
            d.pre.reset()
        self.lead.reset()
        self._straight_since = None

    def set_plan(self, old: Plan | None, plan: Plan, last_currents: Sequence[float]
                 ) -> None:
        """A new plan replaces ``old``: a new kind continues bumplessly from the currents."""
        if old is None or old.kind != plan.kind:
            self.lead.reset()
            for j, d in zip(self.wires, self.drives):
                d.resume(float(last_currents[j]))

    def step(self, plan: Plan, arc: Arc | None, sig: Signals, dt: float, rec: Record,
             flags: list[str], rest: Any) -> None:
        """One tick of ``plan``: writes the section's commands and terms into ``rec``."""
        if plan.kind == 'wires':
            self._wires_step(plan, sig, dt, rec)
        elif self._held_straight(plan, sig.now):
            self.straight_step(plan, sig, dt, rec)
        else:
            self.shape_step(plan, arc, sig, dt, rec, flags, rest)

    def _held_straight(self, plan: Plan, now: float | None) -> bool:
        """Whether the section's target has been straight for :data:`STRAIGHT_HOLD`."""
        if plan.arc is None or not abs(plan.arc.kappa * plan.arc.length) < STRAIGHT \
                or now is None:
            self._straight_since = None
            return False
        if self._straight_since is None or now < self._straight_since:
            self._straight_since = now
        return now - self._straight_since >= STRAIGHT_HOLD

    def straight_step(self, plan: Plan, sig: Signals, dt: float, rec: Record) -> None:
        """A straight target: nothing pulls, every wire at the pre-heat floor -- the backbone
        holds the section straight, and warming a wire towards its transformation (or two
        against each other) would only heat the robot. The PIDs wait at the floor."""
        for j, d in zip(self.wires, self.drives):
            rec.sp[j] = (plan.r_targets or {}).get(j, math.nan)
            rec.meas[j] = sig.last_r[j]
            d.strain.set_output(d.floor - d.onset)
            if d.pair_resistance is not None:
                d.pair_resistance.set_output(d.floor - d.onset)
            rec.out[j], rec.modes[j] = d.idle(dt)

    def shape_step(self, plan: Plan, arc: Arc | None, sig: Signals, dt: float, rec: Record,
                   flags: list[str], rest: Any) -> None:
        raise NotImplementedError

    def _wires_step(self, plan: Plan, sig: Signals, dt: float, rec: Record) -> None:
        """Raw resistance setpoints: one PID per wire on R (``resistance_pid``) or on s·R
        (strain units, s = dε/dR)."""
        r = sig.last_r
        for j, d in zip(self.wires, self.drives):
            target = plan.targets.get(j)
            if target is None:
                rec.out[j], rec.modes[j] = d.idle(dt)
                continue
            rec.sp[j], rec.meas[j] = target, r[j]
            if not math.isfinite(r[j]) and sig.unmeasured[j] > self.config.stale_timeout:
                rec.out[j], rec.modes[j] = d.hold()
                continue
            if d.resistance is not None:
                res = d.resistance.update(target, r[j], dt)
            else:
                s = self.slopes(j, self.config.sensing)
                res = d.strain.update(s * target, s * r[j], dt)
            rec.terms(j, res)
            rec.out[j], rec.modes[j] = d.drive(res.output, True, dt)

    def limit_factor(self, passive: list[int], sig: Signals, flags: list[str]) -> float:
        """Share [0, 1] of the pulling wires' range left while a passive wire's sensed
        strain is within ``strain_margin`` of its limit (flagged)."""
        cfg = self.config
        worst = math.nan          # the most stretched passive wire's strain
        for j in passive:
            e = sig.filtered[j]
            if math.isfinite(e) and not e <= worst:
                worst = e
        factor = passive_limit_factor(worst, cfg.passive_limit, cfg.strain_margin)
        if factor < 1.0:
            flags.append(f'section {self.section_id!r}: passive wire at strain '
                         f'{worst:.4f} near its limit {cfg.passive_limit}: pulling limited to '
                         f'{factor:.2f}')
        return factor

    def capped(self, d: WireDrive, factor: float, cur: float, mode: WireMode
               ) -> tuple[float, WireMode]:
        """A pulling wire's current under the passive-strain limiter's ``factor``."""
        if factor < 1.0:
            floor = self.config.preheat.floor
            return min(cur, floor + factor * (d.max_current - floor)), WireMode.LIMITED
        return cur, mode
