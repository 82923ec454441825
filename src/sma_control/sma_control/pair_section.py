"""The controller of an antagonistic pair: a planar section bent by one wire on each side (fish).

One wire pulls, chosen by the target's side with the deadband of
:class:`~sma_control.allocation.PairAllocator`; the other sits at the pre-heat floor. The
pulling wire's current comes from one of three laws, by the robot description:

- the thermal pair law (``control.thermal_pair``, :mod:`sma_control.pair_law`): a model of the
  wire's heat inverted through the calibrated steady tables, trimmed on the sensed bending;
- a PID on the pulling wire's measured resistance against the resistance its calibrated bending
  map gives for the target (``control.pair_resistance_pid``; the fish paper's structure), with
  the calibrated steady current of the branch the wire is on as feed-forward;
- a PID on the self-sensed bending angle (``control.pair_pid``).

A side change waits until the bending is back within the pair's switch angle: a wire guided
only at its ends is a chord, and beyond that angle on its convex side its contraction would bend
the section further away (the chord shortens either way), so the pair would fight. Overshoot on
the driven side is undone by cooling (the output goes down to the floor), not by the antagonist.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, NamedTuple

import numpy as np

from sma_kinematics.arc import Arc
from sma_kinematics.mappings import wire_strains

from .allocation import PairAllocator, clamp_section
from .errors import CalibrationError
from .lead import SetpointLead
from .pair_law import SteadyTable, ThermalPairLaw
from .pid import Pid
from .section_control import Plan, Record, ResistanceSlopes, SectionControl, Signals
from .types import WireMode
from .wire_drive import WireDrive

__all__ = ['PairSection']


class _LawTerms(NamedTuple):
    """What ``~/state`` shows of the thermal pair law in the p, i, d fields."""

    p: float     # model target power P* [W]
    i: float     # model gain g [1]
    d: float


def _steady_table(bending_map: Any, current_map: Any, reach: float, onset: float
                  ) -> SteadyTable:
    """Steady power of one branch against |κℓ| [rad] up to ``reach`` or the maps' end."""
    return SteadyTable.from_maps(lambda theta: bending_map.resistance(theta, current=onset),
                                 lambda r: float(current_map.value(r)), reach)


def switch_angle(description: Any, i: int, plus: int) -> float:
    """Bending angle [rad] on a wire's convex side beyond which its contraction bends section
    i further away: where the path length of its ``plus`` wire stops growing with the bending
    (from :func:`sma_kinematics.mappings.wire_strains`); at least 1 deg."""
    sec = description.sections[i]
    thetas = np.radians(np.linspace(0.0, 90.0, 361))
    arcs = np.zeros((thetas.size, len(description.sections), 3))
    arcs[:, :, 2] = [s.length for s in description.sections]
    arcs[:, i, 0] = -thetas / sec.length     # bending away from the plus wire
    eps = np.asarray(wire_strains(description, arcs))[:, plus]
    k = int(np.argmax(eps))
    return max(float(thetas[k]), math.radians(1.0))


class PairSection(SectionControl):
    """One antagonistic pair (see the module docstring).

    Parameters
    ----------
    description : RobotDescription
    index : int
        The section's index.
    pair : (int, int)
        Its plus and minus wires (indices).
    drives : (WireDrive, WireDrive)
    config : LoopConfig
    slopes : ResistanceSlopes
    top : float
        Output range [A] of the section PID (the robot's largest wire limit).
    """

    def __init__(self, description: Any, index: int, pair: tuple[int, int],
                 drives: tuple[WireDrive, WireDrive], config: Any, slopes: ResistanceSlopes,
                 top: float):
        self.index = index
        self.pair = pair
        sec = description.sections[index]
        self.length = sec.length
        self.wire_ids = (description.wires[pair[0]].id, description.wires[pair[1]].id)
        self.allocator = PairAllocator(config.deadband)
        self.pid = Pid(replace(config.pair_pid, output_min=-top, output_max=top,
                               reverse_acting=False))
        self.switch_angle = (config.switch_angle if not math.isnan(config.switch_angle)
                             else switch_angle(description, index, pair[0]))
        strain_max = config.passive_limit - config.strain_margin
        #: largest |κℓ| [rad] a setpoint reaches
        self.reach = abs(clamp_section(description, index, 1e3, 0.0, strain_max,
                                       config.min_strain)[0]) * sec.length
        self.law = self._thermal_law(config, [d.max_current for d in drives])
        lead = (config.setpoint_lead if self.law is None
                else self.law.config.setpoint_lead)   # the thermal law lags less: its own
        super().__init__(sec.id, list(pair), list(drives),
                         SetpointLead(lead, config.lead_filter, config.lead_max_rate),
                         config, slopes)

    def _thermal_law(self, cfg: Any, limits: list[float]) -> ThermalPairLaw | None:
        """The thermal pair law (``control.thermal_pair``), or None: no such block, or a wire
        lacks a bending, heating or cooling map."""
        sensing = cfg.sensing
        if cfg.thermal_pair is None or sensing is None:
            return None
        tables: dict[str, list[SteadyTable]] = {'heating': [], 'cooling': []}
        for wid in self.wire_ids:
            bm = sensing.bending_maps.get(wid)
            for name, maps in (('heating', sensing.heating_currents),
                               ('cooling', sensing.cooling_currents)):
                m = maps.get(wid)
                if bm is None or m is None:
                    return None
                tables[name].append(_steady_table(bm, m, self.reach, cfg.onset_current))
        hold = cfg.contraction_current
        return ThermalPairLaw(cfg.thermal_pair, tuple(tables['heating']),
                              tuple(tables['cooling']), cfg.preheat.floor,
                              (limits[0], limits[1]), max(limits) if math.isnan(hold) else hold)

    def reset(self) -> None:
        super().reset()
        self.allocator.reset()
        self.pid.reset()
        self.side = 0
        if self.law is not None:
            self.law.reset()
        self._branch = {j: 1 for j in self.pair}   # +1 heating, -1 cooling branch
        self._r_target_cache: dict[int, tuple[tuple, float]] = {}
        self._ff_cache: dict[int, tuple[tuple, float]] = {}
        self._heat_cache: dict[int, tuple[tuple, float]] = {}

    def idle(self) -> None:
        super().idle()
        self.side = 0

    def set_plan(self, old: Plan | None, plan: Plan, last_currents: Any) -> None:
        super().set_plan(old, plan, last_currents)
        if old is None:
            self.pid.reset()

    def target(self, kappa: float) -> None:
        """A section setpoint of curvature ``kappa`` [1/m] came: the side it asks for."""
        self.allocator.update(kappa)

    def set_output_range(self, top: float) -> None:
        """The section PID's output range ±``top`` [A] (the robot's largest wire limit)."""
        self.pid.config = replace(self.pid.config, output_min=-top, output_max=top)

    # the thermal law's observer runs on every sample, planned or not -----------------------
    def start(self, i_meas: Any, r: Any, dt: float, lag: int) -> None:
        """Observed from the first sample on (a wire found without current is cold); the
        sample's measured currents, which flowed over the last ``dt`` [s] and are ``lag``
        samples behind the pair's commands (:class:`~sma_control.link_delay.LinkDelay`),
        correct it."""
        if self.law is not None:
            plus, minus = self.pair
            currents = (float(i_meas[plus]), float(i_meas[minus]))
            self.law.start(currents, (float(r[plus]), float(r[minus])))
            self.law.measure(currents, dt, lag)

    def observe(self, out: Any, dt: float) -> None:
        """The currents commanded for the next ``dt`` [s]."""
        if self.law is not None:
            plus, minus = self.pair
            self.law.observe((float(out[plus]), float(out[minus])), dt)

    # the shape law -----------------------------------------------------------------------
    def shape_step(self, plan: Plan, arc: Arc | None, sig: Signals, dt: float, rec: Record,
                   flags: list[str], rest: Any) -> None:
        cfg = self.config
        plus, minus = self.pair
        d_plus, d_minus = self.drives
        theta_sp = plan.arc.kappa * self.length
        ahead = self.lead.offset(sig.now)
        if ahead is not None:
            theta_sp = float(np.clip(theta_sp + ahead[0], -self.reach, self.reach))
        theta = arc.kappa * self.length if arc is not None else math.nan
        if not math.isfinite(theta) and max(sig.unmeasured[plus],
                                            sig.unmeasured[minus]) > cfg.stale_timeout:
            for j, d in zip(self.pair, self.drives):
                rec.out[j], rec.modes[j] = d.hold()
            self.side = 0
            return
        if self.lead.lead > 0.0:
            self.allocator.update(theta_sp / self.length)
        want = self.allocator.side or (1 if theta_sp >= 0.0 else -1)
        side = self.side
        if side != want:
            if side == 0 or not math.isfinite(theta) or want * theta > -self.switch_angle:
                side = want
                self.pid.set_output(0.0)
                d_new = d_plus if side > 0 else d_minus
                if d_new.pair_resistance is not None:
                    # the resistance PID of the new pulling wire starts at the onset current
                    # (dead-zone compensation: the floor-to-transformation gap is skipped)
                    d_new.pair_resistance.set_output(0.0)
                    self._branch[plus if side > 0 else minus] = 1
            elif side != 0:
                flags.append(f'section {self.section_id!r}: waiting for the bending '
                             f'{math.degrees(theta):.1f} deg to relax before switching sides')
                for j, d in zip(self.pair, self.drives):
                    rec.out[j], rec.modes[j] = d.idle(dt)
                return
        self.side = side
        factor = self.limit_factor([plus, minus], sig, flags)
        driven, idle = (plus, minus) if side > 0 else (minus, plus)
        d_driven, d_idle = (d_plus, d_minus) if side > 0 else (d_minus, d_plus)
        law = self.law
        r_sp = math.nan if law is not None else self._resistance_target(driven, abs(theta_sp))
        if law is not None and rest.scale_pending(driven, dt):
            cur, mode = cfg.preheat.floor, WireMode.FLOOR
            res: Any = _LawTerms(math.nan, law.gain, math.nan)
        elif law is not None:
            cur, x_t, gain = law.command(side, abs(theta_sp), side * theta, dt)
            mode = WireMode.ACTIVE
            res = _LawTerms(x_t, gain, math.nan)
        elif math.isfinite(r_sp):
            # PID on the pulling wire's measured resistance (the fish paper's structure): the
            # bending map only turns the target into a resistance, it is not inside the loop;
            # the calibrated steady current of the branch the wire is on is the feed-forward
            shift = self._thermal_shift(driven, r_sp, sig)
            r_now = sig.last_r[driven] - shift
            ff = self._branch_feedforward(driven, r_sp, sig.r_branch[driven] - shift)
            res = d_driven.pair_resistance.update(r_sp, r_now, dt, feedforward=ff)
            cur, mode = d_driven.drive(res.output, True, dt)
            d_idle.pair_resistance.set_output(cfg.preheat.floor - cfg.onset_current)
        else:
            res = self.pid.update(theta_sp, theta, dt)
            cur, mode = d_driven.drive(side * res.output, True, dt)
        rec.out[idle], rec.modes[idle] = d_idle.idle(dt)
        rec.out[driven], rec.modes[driven] = self.capped(d_driven, factor, cur, mode)
        for j in (plus, minus):
            rec.sp[j] = (plan.r_targets or {}).get(j, math.nan)
            rec.meas[j] = sig.last_r[j]
        rec.terms(driven, res)

    def _wire_id(self, j: int) -> str:
        return self.wire_ids[self.pair.index(j)]

    def _thermal_shift(self, j: int, r_sp: float, sig: Signals) -> float:
        """[Ω] the temperature adds to pulling wire j's resistance against its calibrated
        state at the target ``r_sp`` (``thermal_coefficient``); 0 without a heating map."""
        cfg = self.config
        sensing = cfg.sensing
        heat = sensing.heating_currents.get(self._wire_id(j)) if sensing is not None else None
        if cfg.thermal_coefficient == 0.0 or heat is None:
            return 0.0
        key = (j, id(heat), r_sp)
        hit = self._heat_cache.get(j)
        if hit is None or hit[0] != key:
            hit = self._heat_cache[j] = (key, float(heat.value(r_sp)))
        return cfg.thermal_coefficient * (sig.i2[j] - hit[1] * hit[1])

    def _branch_feedforward(self, j: int, r_sp: float, r: float) -> float:
        """Feed-forward [A above the onset] of pulling wire j: the calibrated steady current
        holding ``r_sp`` on the heating branch while the wire must contract (R above target
        by more than ``branch_band``) and on the cooling branch once it has overshot (R below
        target by more than ``branch_band``), inside the band the last one's; ``r`` is the
        low-passed resistance (``branch_filter``). 0 without current maps. When a
        feed-forward applies, the PID's integral only trims it."""
        cfg = self.config
        sensing = cfg.sensing
        if sensing is None or not sensing.heating_currents:
            return 0.0
        band = cfg.branch_band
        if math.isfinite(r):
            if r > r_sp + band:
                self._branch[j] = 1
            elif r < r_sp - band:
                self._branch[j] = -1
        maps = sensing.heating_currents if self._branch[j] >= 0 else sensing.cooling_currents
        m = maps.get(self._wire_id(j))
        if m is None:
            return 0.0
        key = (j, id(m), r_sp)
        hit = self._ff_cache.get(j)
        if hit is None or hit[0] != key:
            hit = self._ff_cache[j] = (key, float(m.value(r_sp)) - cfg.onset_current)
        return hit[1]

    def _resistance_target(self, j: int, theta: float) -> float:
        """Resistance [Ω] of pulling wire j at the bending |κℓ| = ``theta``
        [rad] from its calibrated bending map; NaN without a resistance PID or a map (the
        pair PID acts on the sensed bending then). The map is read at the onset current: the
        target depends on the setpoint alone, not on the command history (the temperature's
        share of the measured resistance is ``thermal_coefficient``'s)."""
        sensing = self.config.sensing
        if self.drives[self.pair.index(j)].pair_resistance is None or sensing is None:
            return math.nan
        bm = sensing.bending_maps.get(self._wire_id(j))
        if bm is None:
            return math.nan
        key = (j, id(bm), theta)
        hit = self._r_target_cache.get(j)
        if hit is not None and hit[0] == key:
            return hit[1]
        try:
            # the inverse is a bisection, so it is computed once per target
            value = float(bm.resistance(theta, current=self.config.onset_current))
        except CalibrationError:
            value = math.nan
        self._r_target_cache[j] = (key, value)
        return value
