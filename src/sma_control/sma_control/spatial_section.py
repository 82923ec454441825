"""The controller of a section bent by three (or more) wires around its backbone (Goergen).

A section setpoint gives every wire a strain target (:func:`sma_kinematics.mappings.
wire_strains`); the wires that must shorten pull, each with its own PID on its self-sensed
strain. The others are passive at the pre-heat floor unless stretched beyond their target by
``passive_deadband``, when they pull back. The targets lead along the rate of the last two
section setpoints (``setpoint_lead``, at most ``lead_limit``), against the wires' thermal lag.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sma_kinematics.arc import Arc

from .section_control import Plan, Record, SectionControl, Signals
from .types import WireMode

__all__ = ['SpatialSection']


class SpatialSection(SectionControl):
    """A PID per wire on its strain target (see the module docstring)."""

    def shape_step(self, plan: Plan, arc: Arc | None, sig: Signals, dt: float, rec: Record,
                   flags: list[str], rest: Any) -> None:
        cfg = self.config
        pulling = plan.extra
        factor = self.limit_factor([j for j in self.wires if j not in pulling], sig, flags)
        ahead = self.lead.offset(sig.now)
        for k, (j, d) in enumerate(zip(self.wires, self.drives)):
            target = plan.targets[j]
            if ahead is not None:
                target += float(np.clip(ahead[k], -cfg.lead_limit, cfg.lead_limit))
            y = sig.filtered[j]
            rec.sp[j] = (plan.r_targets or {}).get(j, math.nan)
            rec.meas[j] = sig.last_r[j]
            if not math.isfinite(y):
                if sig.unmeasured[j] > cfg.stale_timeout:
                    rec.out[j], rec.modes[j] = d.hold()
                else:
                    rec.out[j], rec.modes[j] = sig.last_currents[j], WireMode.HOLD
                continue
            pid = d.strain
            if j in pulling:
                res = pid.update(target, y, dt)
                cur, mode = self.capped(d, factor, *d.drive(res.output, True, dt))
            else:
                # passive: pulls back only when stretched beyond its target by the deadband
                res = pid.update(target + cfg.passive_deadband, y, dt)
                active = res.output > cfg.preheat.floor - cfg.onset_current
                cur, mode = d.drive(res.output, active, dt)
                if not active:
                    pid.set_output(cfg.preheat.floor - cfg.onset_current)
            rec.terms(j, res)
            rec.out[j], rec.modes[j] = cur, mode
