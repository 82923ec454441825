"""The controller of a section bent by three (or more) wires around its backbone (Goergen).

A section setpoint gives every wire a strain target (:func:`sma_kinematics.mappings.
wire_strains`); the wires that must shorten pull, each with its own PID on its self-sensed
strain. The others are passive at the pre-heat floor unless stretched beyond their target by
``passive_deadband``, when they pull back. The targets lead along the rate of the last two
section setpoints (``setpoint_lead``, at most ``lead_limit``), against the wires' thermal lag.

A wire that starts to pull, or to pull back, starts from the onset current (its PID output
0): between the floor and the onset the wire only warms, and a PID integrating across that dead
zone on a small strain error held the bending direction for ~1 s where the pulling wires hand
over on the tip circle. With ``onset_boost`` a wire that starts to pull, its heat state still
below its transformation onset, is heated at the pulse current until it gets there (once per
pull: a wire held on the cooling branch below the onset current is the PID's).
"""

from __future__ import annotations

import math
from typing import Any

from sma_kinematics.arc import Arc

from .section_control import Plan, Record, SectionControl, Signals
from .types import WireMode

__all__ = ['SpatialSection']


class SpatialSection(SectionControl):
    """A PID per wire on its strain target (see the module docstring)."""

    def reset(self) -> None:
        super().reset()
        self._heating_up: set[int] = set()     # pulling wires not yet at their onset heat
        self._pulling: frozenset = frozenset()  # the wires that pulled at the last step

    def straight_step(self, plan: Plan, sig: Signals, dt: float, rec: Record) -> None:
        super().straight_step(plan, sig, dt, rec)
        self._pulling = frozenset()      # the next bend starts its pulls afresh
        self._heating_up.clear()

    def shape_step(self, plan: Plan, arc: Arc | None, sig: Signals, dt: float, rec: Record,
                   flags: list[str], rest: Any) -> None:
        cfg = self.config
        pulling = plan.extra
        factor = self.limit_factor([j for j in self.wires if j not in pulling], sig, flags)
        ahead = self.lead.offset(sig.now)
        r = sig.last_r
        r_targets = plan.r_targets or {}
        for k, (j, d) in enumerate(zip(self.wires, self.drives)):
            target = plan.targets[j]
            if ahead is not None:
                target += _clip(ahead[k], -cfg.lead_limit, cfg.lead_limit)
            y = sig.filtered[j]
            rec.sp[j] = r_targets.get(j, math.nan)
            rec.meas[j] = r[j]
            if not math.isfinite(y):
                if sig.unmeasured[j] > cfg.stale_timeout:
                    rec.out[j], rec.modes[j] = d.hold()
                else:
                    rec.out[j], rec.modes[j] = sig.last_currents[j], WireMode.HOLD
                continue
            pid = d.strain
            if j in pulling:
                if not (d.pre.active and j in self._pulling):
                    # starts pulling: from the onset current at least (dead-zone compensation)
                    pid.set_output(max(pid.last_output, 0.0))
                    self._heating_up.add(j)
                res = pid.update(target, y, dt)
                cur, mode = d.drive(res.output, True, dt)
                if j in self._heating_up:
                    if not sig.heat[j] < cfg.onset_boost * d.onset ** 2 * r[j]:
                        self._heating_up.discard(j)      # at its transformation: the PID's
                    elif res.output > 0.0:
                        # still below its transformation: heat at the pulse current
                        cur, mode = (max(cur, min(cfg.preheat.pulse_current, d.max_current)),
                                     WireMode.PULSE)
                cur, mode = self.capped(d, factor, cur, mode)
            else:
                # passive: pulls back only when stretched beyond its target by the deadband
                res = pid.update(target + cfg.passive_deadband, y, dt)
                active = res.output > cfg.preheat.floor - cfg.onset_current
                starting = active and not d.pre.active
                cur, mode = d.drive(res.output, active, dt)
                if not active:
                    pid.set_output(cfg.preheat.floor - cfg.onset_current)
                elif starting:
                    # starts pulling back: on from the onset current at least
                    pid.set_output(max(res.output, 0.0))
            rec.terms(j, res)
            rec.out[j], rec.modes[j] = cur, mode
        self._pulling = pulling


def _clip(x: float, lo: float, hi: float) -> float:
    """``numpy.clip`` of one float (NaN kept), without the array round trip."""
    if x != x:
        return x
    x = x if x > lo else lo
    return x if x < hi else hi
