"""The per-robot control law: wire states in, current commands and self-sensed strains out.

:class:`ControlLoop` is everything the controller node does except ROS: given the measured
resistances and currents of every wire (the ``wire_states`` topic), the time since the last
sample and the time now, it returns the currents to command (``current_command``), the
self-sensed strain of every wire (``wire_strain``) and a state record (setpoint, measurement,
error, P/I/D terms and mode per wire) for diagnostics. It never reads a clock.

The loop turns each sample into signals (rest resistance and scale, self-sensed strains and
their filters) and hands them to one controller per section, which owns its wires' PIDs and
pre-heaters (:mod:`sma_control.wire_drive`):

Antagonistic pairs (``fish_3segment``): :mod:`sma_control.pair_section`
    One wire pulls, the other sits at the pre-heat floor; the thermal pair law
    (:mod:`sma_control.pair_law`), a PID on the pulling wire's resistance or a PID on the
    sensed bending sets its current.
Three-wire sections (``goergen_3wire``): :mod:`sma_control.spatial_section`
    One PID per wire on its self-sensed strain target; the wires that must lengthen are
    passive unless overstretched.
Raw resistance setpoints (any closed-loop section): :mod:`sma_control.section_control`
    One PID per wire on its resistance, the fish paper's self-sensing experiment.
Feed-forward (``atbr_tendril``): :mod:`sma_control.activation_queue`
    Section setpoints become zone heating times (:mod:`sma_control.feedforward`), executed one
    zone at a time at the supply current.

The pulling wires' current range shrinks when a passive wire's sensed strain enters the ε_T
margin; every wire of a section in use carries at least the sensing current.

Setpoints outside the reachable range are clamped and flagged (the returned
:class:`SetpointResult` says so, so the node can warn); unknown names and NaN/inf raise
:class:`sma_control.errors.SetpointError`. Stale input (a gap longer than ``stale_timeout`` or a
driven wire whose resistance stays unmeasurable that long) puts the affected wires in ``HOLD``
at the floor current; they resume bumplessly.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Mapping, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sma_kinematics.arc import Arc
from sma_kinematics.mappings import strain_solver, wire_strains

from .activation_queue import ActivationQueue
from .allocation import clamp_section
from .errors import CalibrationError, ControlConfigError, SetpointError
from .feedforward import TendrilModel
from .lead import SetpointLead
from .link_delay import LinkDelay
from .loop_config import LoopConfig, calibration_path
from .measurement import MeasurementLimits, check_sample, describe_faults
from .pair_section import PairSection
from .preheat import PreheatConfig
from .rest_resistance import RestResistance
from .section_control import Plan, Record, ResistanceSlopes, SectionControl, Signals
from .self_sensing import PairBending, SelfSensing
from .spatial_section import SpatialSection
from .types import Activation, LoopOutput, LoopState, WireMode
from .wire_drive import WireDrive

__all__ = ['LoopConfig', 'ControlLoop', 'SetpointResult', 'calibration_path']


class SetpointResult(NamedTuple):
    """What a setpoint call accepted: the applied values and whether they were clamped."""

    values: tuple[float, ...]
    clamped: bool
    message: str = ''


class ControlLoop:
    """The control law of one robot (see the module docstring).

    Parameters
    ----------
    description : RobotDescription
    config : LoopConfig, optional
        Default: :meth:`LoopConfig.from_description`.
    """

    def __init__(self, description: Any, config: LoopConfig | None = None):
        self.description = description
        config = config if config is not None else LoopConfig.from_description(description)
        self.wire_ids: tuple[str, ...] = tuple(description.wire_ids)
        self.section_ids: tuple[str, ...] = tuple(description.section_ids)
        self._n = len(self.wire_ids)
        self._wire_index = {w: j for j, w in enumerate(self.wire_ids)}
        self._section_index = {s: i for i, s in enumerate(self.section_ids)}
        self._wires_of = [[self._wire_index[w.id] for w in description.wires_of(s)]
                          for s in self.section_ids]
        self._section_of = np.array([self._section_index[w.section]
                                     for w in description.wires])
        self._max = [float(w.max_current) for w in description.wires]
        self._prestrain = [float(w.prestrain) for w in description.wires]
        self._lengths = [float(s.length) for s in description.sections]
        self._solver = strain_solver(description)
        #: plausible measurement bands (:mod:`sma_control.measurement`)
        self.measurement_limits = MeasurementLimits.from_description(description)
        self.feed_forward = description.mode == 'feed_forward'
        self._queue = (ActivationQueue(TendrilModel(description, config.feed_forward),
                                       self.wire_ids) if self.feed_forward else None)
        self._drives = [WireDrive(m, config) for m in self._max]
        self._rest = RestResistance(self.wire_ids, self._prestrain, config)
        self._pair_bending = PairBending(description)
        self._sections: list[SectionControl] = []
        slopes = ResistanceSlopes(self.wire_ids, self._pair_bending, config.nominal_slope)
        top = max(self._max, default=1.0)
        for i, sid in enumerate(self.section_ids):
            idx = self._wires_of[i]
            pair = self._pair_bending.pairs.get(i)
            if pair is not None:
                section: SectionControl = PairSection(
                    description, i, pair, (self._drives[pair[0]], self._drives[pair[1]]),
                    config, slopes, top)
            else:
                section = SpatialSection(sid, idx, [self._drives[j] for j in idx],
                                         SetpointLead(config.setpoint_lead), config, slopes)
            self._sections.append(section)
        self._pairs = [s for s in self._sections if isinstance(s, PairSection)]
        #: the pairs with a thermal law, their wires (plus, minus, pair after pair) and the
        #: lags of their commands behind the measured currents
        self._law_pairs = [p for p in self._pairs if p.law is not None]
        self._law_wires = [j for p in self._law_pairs for j in p.pair]
        self._link = LinkDelay(len(self._law_pairs)) if self._law_pairs else None
        self._all_pairs = len(self._pairs) == len(self._sections)
        self._spatial_wires = tuple(
            j for s, sec in zip(self._sections, description.sections)
            if isinstance(s, SpatialSection) and sec.kind != 'tendril' for j in s.wires)
        self.config = config
        self.reset()

    @property
    def config(self) -> LoopConfig:
        """The configuration in force (run-time changes replace it)."""
        return self._config

    @config.setter
    def config(self, value: LoopConfig) -> None:
        self._config = value
        self._rest.config = value
        for section in self._sections:
            section.config = value

    # setpoints -----------------------------------------------------------------------------
    def reset(self) -> None:
        """Clear setpoints, controller and filter state (all wires idle, zero current)."""
        for drive in self._drives:
            drive.reset()
        for section in self._sections:
            section.reset()
        if self._link is not None:
            self._link.reset()
        self._sig = Signals.empty(self._n)
        self._pair_theta: dict[int, float] = {}  # sensed bending of the pairs [rad]
        if self.config.sensing is not None:
            self.config.sensing.reset()
        self._plans: list[Plan | None] = [None] * len(self.section_ids)
        self._rest.reset(self.config)
        self._pending_flags: list[str] = []
        if self._queue is not None:
            self._queue.reset()

    def clear_setpoints(self) -> None:
        """Drop every setpoint (wires go idle at the next update)."""
        self._plans = [None] * len(self.section_ids)
        if self._queue is not None:
            self._queue.clear()

    @property
    def idle(self) -> bool:
        """Whether no section has a setpoint (a closed-loop robot; a feed-forward one runs its
        schedule and is never idle here)."""
        return not self.feed_forward and all(plan is None for plan in self._plans)

    def _section(self, section_id: str) -> int:
        try:
            return self._section_index[section_id]
        except KeyError:
            raise SetpointError(f'unknown section {section_id!r}; sections: '
                                f'{list(self.section_ids)!r}') from None

    def set_section_setpoint(self, section_id: str, kappa: float, phi: float = 0.0
                             ) -> SetpointResult:
        """Target curvature [1/m] and bending direction [rad] of a section.

        Planar sections take a signed κ and ignore φ. Out-of-reach targets are clamped (no
        wire beyond ε_T − margin, no pulling wire below ``min_strain``; tendril zones only
        shorten).

        Raises
        ------
        SetpointError
            Unknown section or a non-finite value.
        """
        i = self._section(section_id)
        if not (math.isfinite(kappa) and math.isfinite(phi)):
            raise SetpointError(f'section {section_id!r}: kappa and phi must be finite, got '
                                f'{(kappa, phi)!r}')
        sec = self.description.sections[i]
        if self._queue is not None:
            k, p, clamped = self._queue.target(i, self._wires_of[i], kappa, phi)
            msg = (f'section {section_id!r}: tendril target ({kappa!r}, {phi!r}) not '
                   f'reachable from the present shape (zones only shorten); heading for '
                   f'({k:.4g}, {p:.4g})') if clamped else ''
            return SetpointResult((k, p), clamped, msg)
        cfg = self.config
        k, p, clamped = clamp_section(self.description, i, kappa, phi,
                                      cfg.passive_limit - cfg.strain_margin, cfg.min_strain)
        arc = Arc(k, 0.0 if sec.planar else p, sec.length)
        arcs = [Arc(0.0, 0.0, s.length) for s in self.description.sections]
        arcs[i] = arc
        eps = np.asarray(wire_strains(self.description, arcs))
        idx = self._wires_of[i]
        section = self._sections[i]
        pulling = frozenset(j for j in idx if eps[j] < self._prestrain[j] - 1e-6)
        r_targets = {j: self._target_resistance(j, float(eps[j])) for j in idx}
        targets = {j: float(eps[j]) for j in idx}
        self._set_plan(i, Plan('shape', targets, arc, pulling, r_targets))
        # a setpoint counts from the last update's time (the sample it is acted on after)
        now = self._sig.now if self._sig.now is not None else math.nan
        if isinstance(section, PairSection):
            section.target(k)
            section.lead.update([k * sec.length], now)
        else:
            section.lead.update([targets[j] for j in idx], now)
        msg = (f'section {section_id!r}: target ({kappa!r}, {phi!r}) clamped to '
               f'({k!r}, {arc.phi!r}) to keep the wires within [{cfg.min_strain}, '
               f'{cfg.passive_limit - cfg.strain_margin}]') if clamped else ''
        return SetpointResult((k, arc.phi), clamped, msg)

    def set_section_setpoints(self, targets: Mapping[str, tuple[float, float]]
                              ) -> dict[str, SetpointResult]:
        """Several sections at once: ``{section: (kappa, phi)}`` (validated before applying)."""
        for sid, value in targets.items():
            self._section(sid)
            if len(value) != 2 or not all(math.isfinite(v) for v in value):
                raise SetpointError(f'section {sid!r}: need finite (kappa, phi), got {value!r}')
        return {sid: self.set_section_setpoint(sid, *value) for sid, value in targets.items()}

    def set_wire_setpoint(self, wire_id: str, resistance: float) -> SetpointResult:
        """Raw self-sensing experiment: target resistance [Ω] of one wire (closed loop only).

        The wire's section switches to wire mode; its other wires sit at the floor unless they
        get their own resistance setpoint.
        """
        try:
            j = self._wire_index[wire_id]
        except KeyError:
            raise SetpointError(f'unknown wire {wire_id!r}; wires: {list(self.wire_ids)!r}') \
                from None
        if not math.isfinite(resistance) or resistance <= 0.0:
            raise SetpointError(f'wire {wire_id!r}: resistance must be finite and > 0 Ω, got '
                                f'{resistance!r}')
        if self.feed_forward:
            raise SetpointError(f'robot {self.description.id!r} is feed-forward: tendril zones '
                                f'have no resistance setpoints')
        lo, hi = self._resistance_range(j)
        value = float(np.clip(resistance, lo, hi))
        clamped = value != resistance
        i = int(self._section_of[j])
        plan = self._plans[i]
        targets = dict(plan.targets) if plan is not None and plan.kind == 'wires' else {}
        targets[j] = value
        self._set_plan(i, Plan('wires', targets))
        msg = (f'wire {wire_id!r}: resistance {resistance!r} Ω clamped to {value!r} Ω '
               f'(range [{lo:.4f}, {hi:.4f}] Ω)') if clamped else ''
        return SetpointResult((value,), clamped, msg)

    def set_activation_times(self, times: Mapping[str, float]) -> list[Activation]:
        """Feed-forward: heat zones for given times [s] (e.g. ATBR Table I presets)."""
        if self._queue is None:
            raise SetpointError(f'robot {self.description.id!r} is closed loop: no activation '
                                f'times')
        return self._queue.add(times)

    def _set_plan(self, i: int, plan: Plan) -> None:
        old = self._plans[i]
        self._plans[i] = plan
        self._sections[i].set_plan(old, plan, self._sig.last_currents)

    def _resistance_range(self, j: int) -> tuple[float, float]:
        sensing = self.config.sensing
        m = sensing.maps.get(self.wire_ids[j]) if sensing is not None else None
        if m is not None and math.isfinite(m.r_range[0]):
            return m.r_range
        ref = self._rest.rest[j]
        if not math.isfinite(ref):
            return (0.0, math.inf)
        lo, hi = self.config.resistance_range
        return (lo * ref, hi * ref)

    def _target_resistance(self, j: int, strain: float) -> float:
        sensing = self.config.sensing
        m = sensing.maps.get(self.wire_ids[j]) if sensing is not None else None
        if m is None or not math.isfinite(strain):
            return math.nan
        try:
            return m.resistance(strain, current=max(self._sig.last_currents[j],
                                                    self.config.onset_current))
        except CalibrationError:
            return math.nan

    # update --------------------------------------------------------------------------------
    def update(self, resistance: ArrayLike, current: ArrayLike, dt: float, now: float
               ) -> LoopOutput:
        """One control tick.

        Parameters
        ----------
        resistance : (n,) array_like
            Measured resistance [Ω] per wire (NaN where not measurable).
        current : (n,) array_like
            Measured current [A] per wire.
        dt : float
            Time since the previous sample [s]; <= 0 holds the previous command.
        now : float
            Time of this sample [s] (recorded; gaps beyond ``stale_timeout`` are stale).

        A sample with a physically impossible value (:func:`sma_control.measurement.
        check_sample`: a resistance or current outside the wire's plausible band, inf, a
        finite resistance with a NaN current; a NaN resistance alone is a wire not measured,
        not a fault) is dropped: nothing of it enters any filter, integrator or timing state,
        the previous currents are returned with ``state.stale`` set and the faults in
        ``state.extra['dropped']``, and the next valid sample continues as after a lost one.

        Raises
        ------
        ValueError
            If an array has the wrong shape.
        """
        r = np.array(resistance, dtype=float).reshape(-1)
        i_meas = np.array(current, dtype=float).reshape(-1)
        if r.shape != (self._n,) or i_meas.shape != (self._n,):
            raise ValueError(f'resistance and current need shape ({self._n},) for wires '
                             f'{list(self.wire_ids)!r}, got {np.shape(resistance)!r} and '
                             f'{np.shape(current)!r}')
        sig = self._sig
        faults = check_sample(r, i_meas, self.measurement_limits)
        if faults:
            nan = np.full(self._n, np.nan)
            state = LoopState(now, nan, nan, nan, nan, nan, nan, (WireMode.HOLD,) * self._n,
                              stale=True, flags=(f'sample dropped: {describe_faults(faults)}',),
                              extra={'dropped': faults})
            strains = (self._queue.strains() if self._queue is not None
                       else self._sensed_strains())
            return LoopOutput(np.array(sig.last_currents), strains, state)
        # the sample as plain floats (a few wires: no array round trips from here on); NaN
        # where the resistance is not a positive finite number
        rs = [x if 0.0 < x < math.inf else math.nan for x in r.tolist()]
        cs = i_meas.tolist()
        flags = self._pending_flags
        self._pending_flags = []
        stale = False
        cfg = self.config
        if sig.now is not None and now - sig.now > cfg.stale_timeout:
            stale = True
            flags.append(f'input gap of {now - sig.now:.3f} s > stale_timeout')
        sig.now = now
        if not (dt > 0.0 and math.isfinite(dt)):
            return self._hold_output(now, rs, flags + [f'dt {dt!r} <= 0: holding'])
        if stale:
            dt = min(dt, cfg.stale_timeout)
            for j, drive in enumerate(self._drives):
                drive.strain.set_output(sig.last_currents[j])
        self._rest.learn(rs, cs, flags)
        if self._queue is not None:
            return self._update_tendril(dt, now, flags)
        sensing = cfg.sensing
        # as the calibrated wire would read
        r_cal = [x * k for x, k in zip(rs, self._rest.scale)]
        # a pair's bending from the measured sample; both its wires' strains follow from it
        self._pair_theta = self._pair_bending.sensed_bending(
            r_cal, cs, sensing.bending_maps if sensing is not None else None)
        if sensing is not None:
            # a sensed pair's wires skip their strain maps (their strains follow from the
            # bending, below); the maps' branch and heat state go on
            bent = {j for i, theta in self._pair_theta.items() if math.isfinite(theta)
                    for j in self._pair_bending.pairs[i]}
            eps = sensing.strains_of(r_cal, cs, dt, skip=bent)
            sig.heat = sensing.heat_of()
        else:
            eps = [math.nan] * self._n
        eps = self._rest.passive_strains(eps, rs, cs, self._spatial_wires)
        eps = self._pair_bending.pair_strains(eps, self._pair_theta)
        a = dt / (cfg.measurement_filter + dt)
        g = dt / (cfg.thermal_time + dt)
        c = dt / (cfg.branch_filter + dt)
        filtered, unmeasured, i2, branch = sig.filtered, sig.unmeasured, sig.i2, sig.r_branch
        for j, (e, r_j, i_j) in enumerate(zip(eps, rs, cs)):
            if math.isfinite(e):
                f = filtered[j]
                filtered[j] = f + a * (e - f) if math.isfinite(f) else e
            if math.isfinite(r_j):
                unmeasured[j] = 0.0
                b = branch[j]
                branch[j] = b + c * (r_j - b) if math.isfinite(b) else r_j
            else:
                unmeasured[j] += dt
                branch[j] = math.nan
            sq = i_j * i_j if math.isfinite(i_j) else i2[j]
            i2[j] += g * (sq - i2[j])
        sig.last_r = rs
        return self._closed_loop(rs, cs, dt, now, flags, stale)

    def _hold_output(self, now: float, r: list[float], flags: list[str]) -> LoopOutput:
        nan = np.full(self._n, np.nan)
        state = LoopState(now, nan, np.array(r), nan, nan, nan, nan,
                          (WireMode.HOLD,) * self._n, stale=True, flags=tuple(flags))
        return LoopOutput(np.array(self._sig.last_currents), self._sensed_strains(), state)

    def _closed_loop(self, r: list[float], i_meas: list[float], dt: float, now: float,
                     flags: list[str], stale: bool) -> LoopOutput:
        sig = self._sig
        rec = Record.empty(self._n)
        arcs = self._sensed_arcs(sig.filtered)
        if self._link is not None:
            lags = self._link.measure([i_meas[j] for j in self._law_wires], dt)
            for pair, lag in zip(self._law_pairs, lags):
                pair.start(i_meas, r, dt, lag)
        for i, (plan, section) in enumerate(zip(self._plans, self._sections)):
            if plan is None:
                section.idle()
            else:
                section.step(plan, arcs[i], sig, dt, rec, flags, self._rest)
        out = rec.out
        # every wire of a section in use carries at least the sensing current, so that its
        # resistance stays measurable even with pre-heating off
        floor = self.config.sensing_current
        for plan, idx in zip(self._plans, self._wires_of):
            if plan is not None:
                for j in idx:
                    out[j] = max(out[j], floor)
        # into [0, the wire's limit], NaN kept (as numpy.clip)
        for j, top in enumerate(self._max):
            x = out[j]
            if x <= 0.0:
                x = 0.0
            out[j] = top if x > top else x
        out = self._relay_limit(out, flags)
        sig.last_currents = out
        if self._link is not None:
            self._link.command([out[j] for j in self._law_wires])
            for pair in self._law_pairs:
                pair.observe(out, dt)
        err = [m - s if math.isfinite(s) else math.nan for m, s in zip(rec.meas, rec.sp)]
        sp, meas, err, p, i, d = np.array(rec.sp + rec.meas + err + rec.p + rec.i + rec.d
                                          ).reshape(6, self._n)
        state = LoopState(now, sp, meas, err, p, i, d, tuple(rec.modes), stale=stale,
                          flags=tuple(flags), extra={'sensed_arcs': tuple(arcs)})
        return LoopOutput(np.array(out), self._sensed_strains(), state)

    def _sensed_strains(self) -> NDArray:
        """The self-sensed strains [1] to publish: NaN for a wire without a reading for more
        than ``stale_timeout`` (no sensing current: its section's shape is unknown, not the
        last one sensed)."""
        sig = self._sig
        timeout = self.config.stale_timeout
        return np.array([math.nan if u > timeout else f
                         for u, f in zip(sig.unmeasured, sig.filtered)])

    def _sensed_arcs(self, eps: list[float]) -> list[Arc | None]:
        """Section arcs from the self-sensed strains (None for a section with a NaN wire)."""
        arcs: list[Arc | None] = [None] * len(self.section_ids)
        if not self._all_pairs:
            # the pairs' arcs come from their bending below; the others from the strains
            filled = [e if math.isfinite(e) else p for e, p in zip(eps, self._prestrain)]
            try:
                arcs = self._solver(filled)
            except ValueError:
                pass
        finite = [math.isfinite(e) for e in eps]
        for i, idx in enumerate(self._wires_of):
            for j in idx:
                if not finite[j]:
                    arcs[i] = None
                    break
        # sections with bending maps: from the sample; the others from the strains
        thetas = (self._pair_theta if len(self._pair_theta) == len(self._pair_bending.pairs)
                  else {**self._pair_bending.bending(eps), **self._pair_theta})
        for i, theta in thetas.items():
            length = self._lengths[i]
            arcs[i] = Arc(theta / length, 0.0, length) if math.isfinite(theta) else None
        return arcs

    def _relay_limit(self, out: list[float], flags: list[str]) -> list[float]:
        k = self.description.max_channels_on
        if k >= len(out) or sum(x > 0.0 for x in out) <= k:
            return out
        cur = np.array(out)
        on = np.flatnonzero(cur > 0.0)
        keep = on[np.argsort(cur[on])[::-1][:k]]
        limited = np.zeros_like(cur)
        limited[keep] = cur[keep]
        flags.append(f'relay limit: {on.size} channels asked, {k} allowed')
        return limited.tolist()

    def _update_tendril(self, dt: float, now: float, flags: list[str]) -> LoopOutput:
        """Feed-forward tick: run the activation queue, one zone at a time."""
        out, modes = self._queue.update(dt, self._sig.last_currents, self._max)
        out = self._relay_limit(out.tolist(), flags)
        self._sig.last_currents = out
        nan = np.full(self._n, np.nan)
        state = LoopState(now, nan, nan, nan, nan, nan, nan, tuple(modes), flags=tuple(flags),
                          extra={'queue': tuple(self._queue.queue),
                                 'pitch_change': self._queue.pitch.copy()})
        return LoopOutput(np.array(out), self._queue.strains(), state)

    # run-time changes ----------------------------------------------------------------------
    def set_gains(self, kp: float, ti: float, td: float, *, pair: bool = False,
                  resistance: bool = False) -> None:
        """New gains, bumpless (the integral absorbs the change): the per-wire PIDs [A per
        unit strain]; with ``pair`` the antagonistic pairs' section PIDs [A/rad]; with
        ``resistance`` the PIDs of raw resistance setpoints [A/Ω] (a robot without a
        ``resistance_pid`` block gets one with these gains)."""
        if resistance:
            base = self.config.resistance_pid or replace(self.config.pid, integral_deadband=0.0)
            new = replace(base, kp=kp, ti=ti, td=td)
            self.config = replace(self.config, resistance_pid=new)
            for drive in self._drives:
                if drive.resistance is None:
                    drive.add_resistance_pid(new)
                drive.resistance.set_config(replace(drive.resistance.config, kp=kp, ti=ti,
                                                    td=td))
            return
        key = 'pair_pid' if pair else 'pid'
        new = replace(getattr(self.config, key), kp=kp, ti=ti, td=td)   # validates
        self.config = replace(self.config, **{key: new})
        pids = [p.pid for p in self._pairs] if pair else [d.strain for d in self._drives]
        for pid in pids:
            pid.set_config(replace(pid.config, kp=kp, ti=ti, td=td))

    def set_current_limit(self, limit: float) -> None:
        """Lower every wire's current range to ``limit`` [A] (never above its description
        limit; a larger value restores the description limits)."""
        if not (math.isfinite(limit) and limit > 0.0):
            raise ControlConfigError(f'current limit must be > 0 A, got {limit!r}')
        self._max = [min(float(w.max_current), float(limit)) for w in self.description.wires]
        for drive, m in zip(self._drives, self._max):
            drive.set_max_current(m)
        for pair in self._pairs:
            pair.set_output_range(max(self._max))

    def set_preheat(self, preheat: PreheatConfig) -> None:
        """New pre-heating numbers (or the switch) for every wire."""
        self.config = replace(self.config, preheat=preheat)
        for drive in self._drives:
            drive.set_preheat(preheat)

    def set_sensing(self, sensing: SelfSensing | None) -> None:
        """Swap the self-sensing calibration (branch history restarts)."""
        self.config = replace(self.config, sensing=sensing)
        if sensing is not None:
            sensing.reset()

    # introspection ---------------------------------------------------------------------------
    @property
    def busy(self) -> bool:
        """Feed-forward: activations still queued."""
        return bool(self._queue is not None and self._queue.queue)

    def predicted_arcs(self) -> list[Arc]:
        """Feed-forward: the section shapes the executed activations give (model)."""
        if self._queue is None:
            raise SetpointError('predicted_arcs is for feed-forward robots')
        return self._queue.arcs()
