"""The per-robot control law: wire states in, current commands and self-sensed strains out.

:class:`ControlLoop` is everything the controller node does except ROS: given the measured
resistances and currents of every wire (the ``wire_states`` topic), the time since the last
sample and the time now, it returns the currents to command (``current_command``), the
self-sensed strain of every wire (``wire_strain``) and a state record (setpoint, measurement,
error, P/I/D terms and mode per wire) for diagnostics. It never reads a clock.

Closed loop (``goergen_3wire``, ``fish_3segment``)
    One PID per wire (:mod:`sma_control.pid`) on the wire's strain: the self-sensed strain
    (:mod:`sma_control.self_sensing`) for section setpoints, or the resistance scaled by the
    wire's calibrated dε/dR for raw resistance setpoints, so that one set of gains [A per unit
    strain] serves both. Heating shortens a wire, so the PID is reverse acting. Allocation
    (:mod:`sma_control.allocation`) decides which wires pull; the others sit at the pre-heat
    floor (:mod:`sma_control.preheat`), and the pulling wires' current range shrinks when a
    passive wire's sensed strain enters the ε_T margin.
Feed-forward (``atbr_tendril``)
    Section setpoints become zone heating times (:mod:`sma_control.feedforward`), executed one
    zone at a time at the supply current.

Setpoints outside the reachable range are clamped and flagged (the returned
:class:`SetpointResult` says so, so the node can warn); unknown names and NaN/inf raise
:class:`sma_control.errors.SetpointError`. Stale input (a gap longer than ``stale_timeout`` or a
driven wire whose resistance stays unmeasurable that long) puts the affected wires in ``HOLD``
at the floor current; they resume bumplessly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sma_kinematics.arc import Arc
from sma_kinematics.mappings import wire_strains

from .allocation import PairAllocator, clamp_section, passive_limit_factor
from .errors import CalibrationError, ControlConfigError, SetpointError, require_non_negative
from .feedforward import FeedForwardConfig, TendrilModel
from .lead import SetpointLead
from .measurement import MeasurementLimits, check_sample, describe_faults
from .pair_law import SteadyTable, ThermalPairConfig, ThermalPairLaw
from .pid import Pid, PidConfig
from .preheat import PreheatConfig, WirePreheater
from .self_sensing import PairBending, SelfSensing
from .types import Activation, LoopOutput, LoopState, WireMode

__all__ = ['LoopConfig', 'ControlLoop', 'SetpointResult', 'calibration_path']

REST_SAMPLES = 20   # cold readings averaged into a wire's rest resistance
COLD_WAIT = 0.3     # s a wire to be driven stays at the floor for its cold readings, at most


class SetpointResult(NamedTuple):
    """What a setpoint call accepted: the applied values and whether they were clamped."""

    values: tuple[float, ...]
    clamped: bool
    message: str = ''


def calibration_path(name: str) -> Path:
    """A calibration file: a path as given if it exists, else one shipped with sma_control
    (``sma_control/calibrations/<name>``)."""
    path = Path(name).expanduser()
    if path.is_file():
        return path
    return Path(str(resources.files('sma_control') / 'calibrations' / name))


_PID_KEYS = {'kp', 'ti', 'td', 'anti_windup', 'tracking_time', 'integral_min', 'integral_max',
             'derivative_filter', 'setpoint_weight', 'integral_deadband'}


@dataclass(frozen=True)
class LoopConfig:
    """Parameters of :class:`ControlLoop` (the ``control:`` block of a robot description).

    Attributes
    ----------
    pid : PidConfig
        Per-wire gains in A per unit strain (output limits are set per wire from
        ``max_current``).
    pair_pid : PidConfig
        Gains of an antagonistic pair's section PID, in A per rad of bending (central angle).
    resistance_pid : PidConfig or None
        Gains of raw resistance setpoints in A per Ω, the PID acting on the measured resistance
        itself (the fish paper's structure: no map inside the loop). None: ``pid`` on the
        resistance scaled by the wire's calibrated dε/dR.
    pair_resistance_pid : PidConfig or None
        Gains [A/Ω] of the pulling wire of an antagonistic pair, on its measured resistance
        against the resistance its calibrated bending map gives for the target bending. None:
        the pair PID acts on the self-sensed bending (``pair_pid``).
    passive_geometry : bool
        Sense the strain of cold passive wires of spatial sections (current at most
        ``passive_current`` [A]) from R ∝ L² relative to their calibrated rest resistance.
    passive_current : float
        [A], see ``passive_geometry``.
    branch_band : float
        [Ω] a pulling wire's resistance must pass its target by before its feed-forward
        switches between the heating and the cooling branch.
    setpoint_lead : float
        [s] phase lead for moving targets, against the wires' thermal lag; 0 = off
        (:class:`~sma_control.lead.SetpointLead`: rates between successive section
        setpoints, lapsing when no setpoint comes within twice the last interval). An
        antagonistic pair tracks its bending target extrapolated this far at the target's
        low-passed rate (swim patterns: the wires lag their command by ~100 deg at 0.5 Hz),
        clipped to the section's reach. A three-wire section's wire targets are extrapolated
        this far along the rate of its last two section setpoints (the tip circle), by at
        most ``lead_limit``.
    lead_filter : float
        Time constant [s] of the low-pass on a pair target's rate.
    lead_max_rate : float
        [rad/s] a pair target moving faster than this between two setpoints jumped (a step):
        no lead.
    thermal_coefficient : float
        dR/d(I²) [Ω/A²] of a pulling pair wire at a constant bending: its austenite's
        resistance rises with the temperature, which the current sets. The pair's resistance
        loop compares R − k·(Ī² − I_h²) with its target, Ī² the measured current squared
        low-passed with ``thermal_time``, I_h the heating-branch steady current of the
        target (the state its calibration saw); 0 = uncompensated.
    thermal_time : float
        [s] thermal time constant of the wire for Ī².
    branch_filter : float
        Time constant [s] of the low-pass on the resistance that decides the branch (0 = the
        raw sample): the measurement noise (about 6 mΩ at 0.25 A on the fish) must not toggle
        the feed-forward between the branches.
    contraction_current : float
        Current [A] at which a wire is fully contracted; more only heats the austenite and
        raises its resistance again (temperature coefficient), which a loop on resistance or
        self-sensed strain would answer with still more current; no PID drives a wire beyond
        it (the activation pulse may). NaN = the wire's ``max_current``.
    onset_current : float
        Current [A] where a wire starts to transform; a driven wire gets onset + PID output,
        which compensates the dead zone between the floor and the transformation.
    side_hysteresis : float
        Unused by the pair law (kept for configuration compatibility) [A].
    switch_angle : float
        Bending [rad] within which a pair may switch sides; NaN = from the geometry.
    sensing_current : float
        Least current [A] of every wire of a section in use (its resistance must stay
        measurable; matters when pre-heating is off). 20 mA heats a 12 Ω wire by 5 mW.
    passive_deadband : float
        Strain [1] a passive wire of a three-wire section must be stretched beyond its target
        before it pulls back.
    lead_limit : float
        Largest strain [1] the lead may add to a three-wire section's wire target (a setpoint
        step is no trajectory).
    rescale_threshold : float
        A wire whose first cold readings (mean of ``REST_SAMPLES`` at most ``passive_current``)
        differ from its calibrated rest resistance by more than this fraction (a wire of
        another resistivity, another batch, a longer lead) has every reading scaled by
        calibrated/measured before the self-sensing maps see it, with a warning; 0 = off.
        Below the threshold nothing is scaled: the mean of the cold readings carries the
        ADC's noise (~0.1 % of R, ~0.5 deg of the fish's β).
    thermal_pair : ThermalPairConfig or None
        The antagonistic pairs' law (:mod:`sma_control.pair_law`): the pulling wire's current
        from a model of its heat (observer, inversion of the calibrated steady tables, a trim
        on the self-sensed bending). None: the PID laws (``pair_resistance_pid`` or
        ``pair_pid``).
    preheat : PreheatConfig
    feed_forward : FeedForwardConfig
    sensing : SelfSensing or None
        Calibrated maps; without, only raw resistance setpoints with ``nominal_slope`` work.
    measurement_filter : float
        Time constant [s] of the low-pass on the controlled strain.
    deadband : float
        Curvature [1/m] the target must cross before an antagonistic pair switches sides.
    transformation_strain : float
        ε_T [1]: no passive wire stretched beyond it.
    strain_limit : float
        Largest strain a passive wire may reach [1]; NaN = ε_T. A robot whose wires are
        installed at ε_T already (the fish) sets its overload limit here.
    strain_margin : float
        [1] below the limit where the setpoint clamp and the run-time limiter start.
    min_strain : float
        Least strain a heated wire reaches against its backbone [1] (setpoint clamp).
    stale_timeout : float
        [s] of missing or unmeasurable input before the affected wires hold.
    nominal_slope : float
        dε/dR [1/Ω] for raw resistance setpoints of wires without a calibrated map.
    resistance_range : (float, float)
        Fractions of a wire's first measured resistance allowed as raw setpoints when the
        calibration gives no range.
    """

    pid: PidConfig = field(default_factory=lambda: PidConfig(kp=20.0, ti=0.5, td=0.0))
    pair_pid: PidConfig = field(default_factory=lambda: PidConfig(kp=1.0, ti=0.5, td=0.0))
    resistance_pid: PidConfig | None = None
    pair_resistance_pid: PidConfig | None = None
    contraction_current: float = float('nan')
    passive_geometry: bool = False
    passive_current: float = 0.075
    branch_band: float = 0.01
    branch_filter: float = 0.0
    thermal_coefficient: float = 0.0
    thermal_time: float = 0.5
    setpoint_lead: float = 0.0
    lead_filter: float = 0.1
    lead_max_rate: float = 10.0
    onset_current: float = 0.0
    side_hysteresis: float = 0.0
    passive_deadband: float = 0.002
    lead_limit: float = 0.001
    thermal_pair: ThermalPairConfig | None = None
    rescale_threshold: float = 0.0
    switch_angle: float = float('nan')
    sensing_current: float = 0.02
    preheat: PreheatConfig = field(default_factory=PreheatConfig)
    feed_forward: FeedForwardConfig = field(default_factory=FeedForwardConfig)
    sensing: SelfSensing | None = None
    measurement_filter: float = 0.03
    deadband: float = 0.2
    transformation_strain: float = 0.04
    strain_limit: float = float('nan')
    strain_margin: float = 0.003
    min_strain: float = 0.0025
    stale_timeout: float = 0.25
    nominal_slope: float = 0.06
    resistance_range: tuple[float, float] = (0.85, 1.05)

    def __post_init__(self) -> None:
        require_non_negative(self, 'control', (
            'measurement_filter', 'deadband', 'strain_margin', 'min_strain', 'onset_current',
            'side_hysteresis', 'passive_deadband', 'sensing_current', 'branch_filter',
            'thermal_coefficient', 'thermal_time', 'setpoint_lead', 'lead_filter',
            'lead_max_rate', 'lead_limit', 'rescale_threshold'))
        if not (0.0 < self.transformation_strain < 0.2):
            raise ControlConfigError(f'transformation_strain must be in (0, 0.2), got '
                                     f'{self.transformation_strain!r}')
        if not (math.isnan(self.strain_limit) or 0.0 < self.strain_limit < 0.2):
            raise ControlConfigError(f'control.strain_limit must be in (0, 0.2), got '
                                     f'{self.strain_limit!r}')
        if not (math.isnan(self.contraction_current) or self.contraction_current > 0.0):
            raise ControlConfigError(f'control.contraction_current must be > 0 A (NaN = '
                                     f'max_current), got {self.contraction_current!r}')
        if not self.stale_timeout > 0.0:
            raise ControlConfigError(f'control.stale_timeout must be > 0 s, got '
                                     f'{self.stale_timeout!r}')

    @property
    def passive_limit(self) -> float:
        """The passive-wire strain limit in force [1]."""
        return self.transformation_strain if math.isnan(self.strain_limit) else self.strain_limit

    @classmethod
    def from_description(cls, description: Any, *, sensing: SelfSensing | None = None,
                         load_calibration: bool = True, **overrides: Any) -> 'LoopConfig':
        """Read the ``control:`` block (and ε_T from ``material:``); load its calibration.

        Raises
        ------
        ControlConfigError
            On unknown keys or bad values (the message names the key and quotes the value).
        CalibrationError
            If the named calibration file is unusable.
        """
        raw = dict(description.block('control'))
        known = {'pid', 'pair_pid', 'resistance_pid', 'pair_resistance_pid', 'onset_current',
                 'side_hysteresis', 'passive_deadband', 'switch_angle', 'sensing_current',
                 'preheat', 'feed_forward', 'calibration', 'measurement_filter',
                 'deadband', 'strain_margin', 'min_strain', 'stale_timeout', 'nominal_slope',
                 'resistance_range', 'rate', 'strain_limit', 'contraction_current',
                 'branch_band', 'passive_geometry', 'passive_current', 'branch_filter',
                 'thermal_coefficient', 'thermal_time', 'setpoint_lead', 'lead_filter',
                 'lead_max_rate', 'lead_limit', 'thermal_pair', 'rescale_threshold'}
        unknown = set(raw) - known
        if unknown:
            raise ControlConfigError(f'robot {description.id!r}: unknown control keys '
                                     f'{sorted(unknown)!r}; known: {sorted(known)!r}')
        kwargs: dict[str, Any] = {}
        for key, reverse in (('pid', True), ('pair_pid', False), ('resistance_pid', True),
                             ('pair_resistance_pid', True)):
            block = dict(raw.get(key) or {})
            bad = set(block) - _PID_KEYS
            if bad:
                raise ControlConfigError(f'control.{key}: unknown keys {sorted(bad)!r}')
            if block:
                block.setdefault('kp', 1.0)
                kwargs[key] = PidConfig(reverse_acting=reverse, **{
                    k: (v if k == 'anti_windup' else float(v)) for k, v in block.items()})
        kwargs['preheat'] = PreheatConfig.from_mapping(raw.get('preheat'))
        if raw.get('thermal_pair') is not None:
            kwargs['thermal_pair'] = ThermalPairConfig.from_description(
                description, raw['thermal_pair'])
        kwargs['feed_forward'] = FeedForwardConfig.from_mapping(raw.get('feed_forward'))
        for key in ('measurement_filter', 'deadband', 'strain_margin', 'min_strain',
                    'stale_timeout', 'nominal_slope', 'strain_limit', 'onset_current',
                    'side_hysteresis', 'passive_deadband', 'switch_angle', 'sensing_current',
                    'contraction_current', 'branch_band', 'passive_current', 'branch_filter',
                    'thermal_coefficient', 'thermal_time', 'setpoint_lead', 'lead_filter',
                    'lead_max_rate', 'lead_limit', 'rescale_threshold'):
            if key in raw:
                kwargs[key] = float(raw[key])
        if 'passive_geometry' in raw:
            if not isinstance(raw['passive_geometry'], bool):
                raise ControlConfigError(f'control.passive_geometry must be true or false, got '
                                         f'{raw["passive_geometry"]!r}')
            kwargs['passive_geometry'] = raw['passive_geometry']
        if 'resistance_range' in raw:
            lo, hi = raw['resistance_range']
            kwargs['resistance_range'] = (float(lo), float(hi))
        eps_t = description.block('material').get('transformation_strain')
        if eps_t is not None:
            kwargs['transformation_strain'] = float(eps_t)
        if sensing is None and load_calibration and raw.get('calibration'):
            path = calibration_path(str(raw['calibration']))
            if path.is_file():
                sensing = SelfSensing.from_yaml(path, description)
        kwargs['sensing'] = sensing
        kwargs.update(overrides)
        return cls(**kwargs)


def _steady_table(bending_map: Any, current_map: Any, reach: float, onset: float
                  ) -> SteadyTable:
    """Steady power of one branch against |κℓ| [rad] up to ``reach`` or the maps' end."""
    return SteadyTable.from_maps(lambda theta: bending_map.resistance(theta, current=onset),
                                 lambda r: float(current_map.strain(r)), reach)


class _LawTerms(NamedTuple):
    """What ``~/state`` shows of the thermal pair law in the p, i, d fields."""

    p: float     # model target power P* [W]
    i: float     # model gain g [1]
    d: float


class _Plan(NamedTuple):
    """What a section is asked to do: ``kind`` 'shape' or 'wires'."""

    kind: str
    targets: dict[int, float]        # wire index -> strain target ('shape') or R ('wires')
    arc: Arc | None = None
    extra: frozenset = frozenset()   # 'shape' of a spatial section: the pulling wires
    r_targets: Mapping[int, float] | None = None   # resistance of each strain target [Ω]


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
        self.config = config if config is not None else LoopConfig.from_description(description)
        self.wire_ids: tuple[str, ...] = tuple(description.wire_ids)
        self.section_ids: tuple[str, ...] = tuple(description.section_ids)
        self._n = len(self.wire_ids)
        self._wire_index = {w: j for j, w in enumerate(self.wire_ids)}
        self._section_index = {s: i for i, s in enumerate(self.section_ids)}
        self._wires_of = [[self._wire_index[w.id] for w in description.wires_of(s)]
                          for s in self.section_ids]
        self._section_of = np.array([self._section_index[w.section]
                                     for w in description.wires])
        self._max = np.array([w.max_current for w in description.wires])
        self._prestrain = np.array([w.prestrain for w in description.wires])
        #: plausible measurement bands (:mod:`sma_control.measurement`)
        self.measurement_limits = MeasurementLimits.from_description(description)
        self.feed_forward = description.mode == 'feed_forward'
        if self.feed_forward:
            self._tendril = TendrilModel(description, self.config.feed_forward)
        cfg = self.config.pid
        onset = self.config.onset_current
        floor = self.config.preheat.floor
        self._pids = [Pid(replace(cfg, output_min=min(floor - onset, 0.0),
                                  output_max=self._rpid_max(float(m)), reverse_acting=True))
                      for m in self._max]
        rcfg = self.config.resistance_pid
        self._rpids = ([Pid(replace(rcfg, output_min=min(floor - onset, 0.0),
                                    output_max=self._rpid_max(float(m)), reverse_acting=True))
                        for m in self._max] if rcfg is not None else None)
        pcfg = self.config.pair_resistance_pid
        self._prpids = ([Pid(replace(pcfg, output_min=min(floor - onset, 0.0),
                                     output_max=self._rpid_max(float(m)), reverse_acting=True))
                         for m in self._max] if pcfg is not None else None)
        self._pre = [WirePreheater(self.config.preheat, float(m)) for m in self._max]
        self._pairs = [PairAllocator(self.config.deadband) for _ in self.section_ids]
        # antagonistic pairs: planar sections with one wire on each side
        self._is_pair = []
        self._pair_wires: list[tuple[int, int] | None] = []
        for i, sec in enumerate(description.sections):
            idx = self._wires_of[i]
            plus = [j for j in idx if math.cos(description.wires[j].angle) > 0.5]
            minus = [j for j in idx if math.cos(description.wires[j].angle) < -0.5]
            pair = sec.planar and len(idx) == 2 and len(plus) == 1 and len(minus) == 1
            self._is_pair.append(pair)
            self._pair_wires.append((plus[0], minus[0]) if pair else None)
        self._all_pairs = all(self._is_pair)
        lc = self.config
        # a pair leads its bending [rad] (low-passed rate, steps excluded); a three-wire section
        # its wire strain targets (the last interval's rate, clipped to lead_limit on use)
        self._leads = [SetpointLead(lc.setpoint_lead, lc.lead_filter, lc.lead_max_rate)
                       if pair else SetpointLead(lc.setpoint_lead) for pair in self._is_pair]
        self._spatial_wires = np.array([j for i, idx in enumerate(self._wires_of)
                                        if not self._is_pair[i]
                                        and description.sections[i].kind != 'tendril'
                                        for j in idx], dtype=int)
        self._slope_cache: dict[tuple[int, int], float] = {}
        self._pair_bending = PairBending(description)
        self._geo_slope = {}                     # dε/dθ of a pulling pair wire (geometry)
        for i, (plus, minus) in self._pair_bending.pairs.items():
            thetas, e_plus, e_minus = self._pair_bending._tables[i]
            k = thetas > math.radians(10.0)
            self._geo_slope[plus] = float(np.polyfit(thetas[k], e_plus[k], 1)[0])
            self._geo_slope[minus] = float(np.polyfit(thetas[k], e_minus[k], 1)[0])
        self._switch_angle = [self._pair_switch_angle(i) if self._is_pair[i] else 0.0
                              for i in range(len(self.section_ids))]
        strain_max = self.config.passive_limit - self.config.strain_margin
        self._reach = [abs(clamp_section(description, i, 1e3, 0.0, strain_max,
                                         self.config.min_strain)[0]) * sec.length
                       if self._is_pair[i] else 0.0
                       for i, sec in enumerate(description.sections)]   # |κℓ| [rad] of pairs
        top = float(np.max(self._max)) if self._n else 1.0
        spid = self.config.pair_pid
        self._section_pids = [Pid(replace(spid, output_min=-top, output_max=top,
                                          reverse_acting=False)) for _ in self.section_ids]
        self._thermal = [self._thermal_law(i) for i in range(len(self.section_ids))]
        for i, law in enumerate(self._thermal):
            if law is not None:     # the thermal law lags less: its own lead
                self._leads[i] = SetpointLead(law.config.setpoint_lead, lc.lead_filter,
                                              lc.lead_max_rate)
        self.reset()

    def _thermal_law(self, i: int) -> ThermalPairLaw | None:
        """Section i's thermal pair law (``control.thermal_pair``), or None: no such block,
        not a pair, or its wires lack a bending, heating or cooling map."""
        cfg = self.config
        sensing = cfg.sensing
        if cfg.thermal_pair is None or not self._is_pair[i] or sensing is None:
            return None
        tables: dict[str, list[SteadyTable]] = {'heating': [], 'cooling': []}
        for j in self._pair_wires[i]:
            wid = self.wire_ids[j]
            bm = sensing.bending_maps.get(wid)
            for name, maps in (('heating', sensing.heating_currents),
                               ('cooling', sensing.cooling_currents)):
                m = maps.get(wid)
                if bm is None or m is None:
                    return None
                tables[name].append(_steady_table(bm, m, self._reach[i], cfg.onset_current))
        limits = (float(self._max[self._pair_wires[i][0]]),
                  float(self._max[self._pair_wires[i][1]]))
        hold = cfg.contraction_current
        return ThermalPairLaw(cfg.thermal_pair, tuple(tables['heating']),
                              tuple(tables['cooling']), cfg.preheat.floor, limits,
                              max(limits) if math.isnan(hold) else hold)

    def _rpid_max(self, max_current: float) -> float:
        """Output limit [A above the onset] of a wire's PID (``contraction_current``)."""
        cap = self.config.contraction_current
        top = max_current if math.isnan(cap) else min(cap, max_current)
        return max(top - self.config.onset_current, 1e-9)

    def _pair_switch_angle(self, i: int) -> float:
        """Bending angle [rad] on a wire's convex side beyond which its contraction bends the
        section further away: where its path length stops growing with the bending (from
        :func:`sma_kinematics.mappings.wire_strains`); at least 1 deg."""
        if not math.isnan(self.config.switch_angle):
            return self.config.switch_angle
        sec = self.description.sections[i]
        plus = self._pair_wires[i][0]
        thetas = np.radians(np.linspace(0.0, 90.0, 361))
        arcs = np.zeros((thetas.size, len(self.section_ids), 3))
        arcs[:, :, 2] = [s.length for s in self.description.sections]
        arcs[:, i, 0] = -thetas / sec.length     # bending away from the plus wire
        eps = np.asarray(wire_strains(self.description, arcs))[:, plus]
        k = int(np.argmax(eps))
        return max(float(thetas[k]), math.radians(1.0))

    # setpoints -----------------------------------------------------------------------------
    def reset(self) -> None:
        """Clear setpoints, controller and filter state (all wires idle, zero current)."""
        for pid in self._pids + (self._rpids or []) + (self._prpids or []):
            pid.reset()
        for pre in self._pre:
            pre.reset()
        for pair in self._pairs:
            pair.reset()
        for pid in self._section_pids:
            pid.reset()
        self._side = [0] * len(self.section_ids)
        for law in self._thermal:
            if law is not None:
                law.reset()
        for lead in self._leads:
            lead.reset()
        self._branch = [1] * self._n        # +1 heating, -1 cooling branch (feed-forward)
        self._r_target_cache: dict[int, tuple[tuple, float]] = {}
        self._ff_cache: dict[int, tuple[tuple, float]] = {}
        self._heat_cache: dict[int, tuple[tuple, float]] = {}
        self._last_r = np.full(self._n, np.nan)
        self._last_i = np.zeros(self._n)
        self._r_branch = np.full(self._n, np.nan)  # low-passed R deciding the branch [Ω]
        self._i2 = np.zeros(self._n)             # low-passed measured current squared [A²]
        self._pair_theta: dict[int, float] = {}  # sensed bending of the pairs [rad]
        if self.config.sensing is not None:
            self.config.sensing.reset()
        self._plans: list[_Plan | None] = [None] * len(self.section_ids)
        self._filtered = np.full(self._n, np.nan)
        self._unmeasured = np.zeros(self._n)       # s each wire has had no valid reading
        self._last_now: float | None = None
        self._last_currents = np.zeros(self._n)
        self._rest_r = self._calibrated_rest_resistance()
        self._rest_count = np.where(np.isfinite(self._rest_r), REST_SAMPLES, 0.0)
        self._cold_r = np.zeros(self._n)           # mean of the first cold readings [Ω]
        self._cold_count = np.zeros(self._n)
        self._cold_wait = np.zeros(self._n)        # s a driven wire waited for them
        self._scale = np.ones(self._n)             # calibrated / measured rest resistance
        self._pending_flags: list[str] = []
        if self.feed_forward:
            self._pitch = np.zeros(self._n)       # predicted accumulated Δp [m/turn]
            self._planned = np.zeros(self._n)     # including the queued activations
            self._queue: list[Activation] = []
            self._remaining = 0.0
            self._gap = 0.0

    def clear_setpoints(self) -> None:
        """Drop every setpoint (wires go idle at the next update)."""
        self._plans = [None] * len(self.section_ids)
        if self.feed_forward:
            self._queue = []
            self._remaining = 0.0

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
        if self.feed_forward:
            return self._set_tendril(i, kappa, phi)
        cfg = self.config
        k, p, clamped = clamp_section(self.description, i, kappa, phi,
                                      cfg.passive_limit - cfg.strain_margin, cfg.min_strain)
        arc = Arc(k, 0.0 if sec.planar else p, sec.length)
        arcs = [Arc(0.0, 0.0, s.length) for s in self.description.sections]
        arcs[i] = arc
        eps = np.asarray(wire_strains(self.description, arcs))
        idx = self._wires_of[i]
        self._pairs[i].update(k)
        pulling = frozenset(j for j in idx if eps[j] < self._prestrain[j] - 1e-6)
        r_targets = {j: self._target_resistance(j, float(eps[j])) for j in idx}
        targets = {j: float(eps[j]) for j in idx}
        self._set_plan(i, _Plan('shape', targets, arc, pulling, r_targets))
        # a setpoint counts from the last update's time (the sample it is acted on after)
        now = self._last_now if self._last_now is not None else math.nan
        self._leads[i].update([k * sec.length] if self._is_pair[i] else
                              [targets[j] for j in idx], now)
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
        self._set_plan(i, _Plan('wires', targets))
        msg = (f'wire {wire_id!r}: resistance {resistance!r} Ω clamped to {value!r} Ω '
               f'(range [{lo:.4f}, {hi:.4f}] Ω)') if clamped else ''
        return SetpointResult((value,), clamped, msg)

    def set_activation_times(self, times: Mapping[str, float]) -> list[Activation]:
        """Feed-forward: heat zones for given times [s] (e.g. ATBR Table I presets)."""
        if not self.feed_forward:
            raise SetpointError(f'robot {self.description.id!r} is closed loop: no activation '
                                f'times')
        from .feedforward import schedule_activations

        sched = schedule_activations(self._tendril, times)
        self._queue.extend(sched)
        self._planned = np.maximum(self._planned + self._tendril.pitch_change(
            self._tendril.times_array(times)), -self._tendril.config.max_pitch_change)
        return sched

    def _set_plan(self, i: int, plan: _Plan) -> None:
        old = self._plans[i]
        self._plans[i] = plan
        if old is None or old.kind != plan.kind:
            self._leads[i].reset()
            onset = self.config.onset_current
            for j in self._wires_of[i]:
                self._pids[j].set_output(self._last_currents[j] - onset)
                if self._rpids is not None:
                    # from the onset current at least (dead-zone compensation)
                    self._rpids[j].set_output(max(self._last_currents[j] - onset, 0.0))
            if old is None:
                self._section_pids[i].reset()

    def _resistance_range(self, j: int) -> tuple[float, float]:
        sensing = self.config.sensing
        m = sensing.maps.get(self.wire_ids[j]) if sensing is not None else None
        if m is not None and math.isfinite(m.r_range[0]):
            return m.r_range
        ref = self._rest_r[j]
        if not math.isfinite(ref):
            return (0.0, math.inf)
        lo, hi = self.config.resistance_range
        return (lo * ref, hi * ref)

    def _set_tendril(self, i: int, kappa: float, phi: float) -> SetpointResult:
        model = self._tendril
        idx = self._wires_of[i]
        bends = [(0.0, 0.0)] * len(self.section_ids)
        kappa_abs, phi_eff = (abs(kappa), phi + (math.pi if kappa < 0 else 0.0))
        bends[i] = (kappa_abs, phi_eff)
        clamped = False
        want = model.pitch_for_shape(bends)[idx]
        limit = -model.config.max_pitch_change
        if np.any(want < limit):
            want = np.maximum(want, limit)
            clamped = True
        have = self._planned[idx]
        extra = want - have
        if np.any(extra > 1e-12):
            clamped = True                      # one-way: cannot lengthen a zone again
        extra = np.minimum(extra, 0.0)
        full = np.zeros(self._n)
        full[idx] = extra
        # heating time from the present state of each zone (its contraction so far ignored
        # by eq. 4, which starts from a cold zone)
        times = model.heating_time(full)
        sched = {self.wire_ids[j]: float(times[j]) for j in idx if times[j] > 0.0}
        self.set_activation_times(sched)
        arcs = model.shape_from_pitch(self._planned)
        a = arcs[i]
        msg = (f'section {self.section_ids[i]!r}: tendril target ({kappa!r}, {phi!r}) not '
               f'reachable from the present shape (zones only shorten); heading for '
               f'({a.kappa:.4g}, {a.phi:.4g})') if clamped else ''
        return SetpointResult((a.kappa, a.phi), clamped, msg)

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
        faults = check_sample(r, i_meas, self.measurement_limits)
        if faults:
            nan = np.full(self._n, np.nan)
            state = LoopState(now, nan, nan, nan, nan, nan, nan, (WireMode.HOLD,) * self._n,
                              stale=True, flags=(f'sample dropped: {describe_faults(faults)}',),
                              extra={'dropped': faults})
            strains = (self._tendril.strains(self._pitch) if self.feed_forward
                       else self._filtered.copy())
            return LoopOutput(self._last_currents.copy(), strains, state)
        r = np.where(np.isfinite(r) & (r > 0.0), r, np.nan)
        flags = self._pending_flags
        self._pending_flags = []
        stale = False
        if self._last_now is not None and now - self._last_now > self.config.stale_timeout:
            stale = True
            flags.append(f'input gap of {now - self._last_now:.3f} s > stale_timeout')
        self._last_now = now
        if not (dt > 0.0 and math.isfinite(dt)):
            return self._hold_output(now, r, flags + [f'dt {dt!r} <= 0: holding'])
        if stale:
            dt = min(dt, self.config.stale_timeout)
            for j, pid in enumerate(self._pids):
                pid.set_output(self._last_currents[j])
        self._learn_rest_resistance(r, i_meas)
        self._learn_scale(r, i_meas, flags)
        if self.feed_forward:
            return self._update_tendril(dt, now, flags)
        sensing = self.config.sensing
        r_cal = r * self._scale          # as the calibrated wire would read
        eps = (sensing.update(r_cal, i_meas, dt) if sensing is not None
               else np.full(self._n, np.nan))
        eps = self._passive_strains(eps, r, i_meas)
        # a pair's bending from the measured sample; both its wires' strains follow from it
        self._pair_theta = self._pair_bending.sensed_bending(
            r_cal, i_meas, sensing.bending_maps if sensing is not None else None)
        eps = self._pair_bending.pair_strains(eps, self._pair_theta)
        a = dt / (self.config.measurement_filter + dt)
        ok = np.isfinite(eps)
        self._filtered = np.where(ok, np.where(np.isfinite(self._filtered),
                                               self._filtered + a * (eps - self._filtered),
                                               eps), self._filtered)
        self._unmeasured = np.where(np.isfinite(r), 0.0, self._unmeasured + dt)
        g = dt / (self.config.thermal_time + dt)
        i2 = np.where(np.isfinite(i_meas), i_meas * i_meas, self._i2)
        self._i2 = self._i2 + g * (i2 - self._i2)
        c = dt / (self.config.branch_filter + dt)
        self._r_branch = np.where(np.isfinite(r), np.where(
            np.isfinite(self._r_branch), self._r_branch + c * (r - self._r_branch), r), np.nan)
        self._last_r = r
        self._last_i = i_meas
        return self._closed_loop(r, i_meas, dt, now, flags, stale)

    def _calibrated_rest_resistance(self) -> NDArray:
        """Each wire's resistance [Ω] straight and cold (at its prestrain), from the calibration.

        The reference of the passive wires' geometric strain. From the calibrated map rather
        than from readings, so a controller started (or restarted, or fed a replayed bag) while
        the robot is bent senses the same strains as one started on a straight robot. NaN where
        there is no map: the mean of the first cold readings is used there.
        """
        rest = np.full(self._n, np.nan)
        sensing = self.config.sensing
        if sensing is None:
            return rest
        for j, wid in enumerate(self.wire_ids):
            m = sensing.maps.get(wid)
            if m is None:
                continue
            try:
                value = m.resistance(float(self._prestrain[j]), self.config.passive_current)
            except (ValueError, ArithmeticError):
                continue
            if math.isfinite(value) and value > 0.0:
                rest[j] = value
        return rest

    def _learn_rest_resistance(self, r: NDArray, i_meas: NDArray) -> None:
        """Running mean of each wire's first REST_SAMPLES finite readings taken cold.

        One reading carries the ADC's noise (about 0.4 % of R at the sensing current, i.e.
        0.25 % of strain); the mean of REST_SAMPLES brings it below 0.1 % of R, so the strains
        sensed from it do not depend on which sample happened to come first.
        """
        take = (self._rest_count < REST_SAMPLES) & np.isfinite(r) \
            & (np.abs(i_meas) <= self.config.passive_current)
        if not np.any(take):
            return
        n = self._rest_count[take] + 1.0
        prev = np.where(np.isfinite(self._rest_r[take]), self._rest_r[take], 0.0)
        self._rest_r[take] = prev + (r[take] - prev) / n
        self._rest_count[take] = n

    def _learn_scale(self, r: NDArray, i_meas: NDArray, flags: list[str]) -> None:
        """Each wire's resistance scale (``rescale_threshold``) from its first cold readings."""
        threshold = self.config.rescale_threshold
        if threshold <= 0.0:
            return
        take = (self._cold_count < REST_SAMPLES) & np.isfinite(r) & (r > 0.0) \
            & (np.abs(i_meas) <= self.config.passive_current)
        if not np.any(take):
            return
        n = self._cold_count[take] + 1.0
        self._cold_r[take] += (r[take] - self._cold_r[take]) / n
        self._cold_count[take] = n
        for j in np.flatnonzero(take & (self._cold_count >= REST_SAMPLES)):
            cal = self._scale_reference(j)
            ratio = float(self._cold_r[j] / cal) if math.isfinite(cal) else 1.0
            if abs(ratio - 1.0) > threshold:
                self._scale[j] = 1.0 / ratio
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
            return float(self._calibrated_rest_resistance()[j])
        try:
            return float(bm.resistance(0.0, current=self.config.preheat.floor))
        except CalibrationError:
            return math.nan

    def _scale_pending(self, j: int, dt: float) -> bool:
        """Wire j's resistance scale still wants cold readings (for at most COLD_WAIT)."""
        if self.config.rescale_threshold <= 0.0 or self._cold_count[j] >= REST_SAMPLES:
            return False
        self._cold_wait[j] += dt
        return self._cold_wait[j] < COLD_WAIT

    def _passive_strains(self, eps: NDArray, r: NDArray, i_meas: NDArray) -> NDArray:
        """Strain of the cold passive wires of spatial sections from geometry alone.

        A wire at the pre-heat floor stays martensite at a constant temperature, so its
        resistance R = ρ_M L²/V changes with its length only: ε = (1 + ε_pre)·sqrt(R/R_rest)
        − 1 with R_rest the mean of its first cold readings (straight, at prestrain ε_pre). This
        replaces the calibrated map there (``control.passive_geometry``), whose fit is weakest
        at the floor current, where the ADC resolves R coarsely.
        """
        cfg = self.config
        if not cfg.passive_geometry or not self._spatial_wires.size:
            return eps
        j = self._spatial_wires
        cold = (np.abs(i_meas[j]) <= cfg.passive_current) & np.isfinite(r[j]) \
            & np.isfinite(self._rest_r[j])
        if not np.any(cold):
            return eps
        out = eps.copy()
        jc = j[cold]
        geo = (1.0 + self._prestrain[jc]) * np.sqrt(r[jc] / self._rest_r[jc]) - 1.0
        out[jc] = geo
        return out

    def _hold_output(self, now: float, r: NDArray, flags: list[str]) -> LoopOutput:
        nan = np.full(self._n, np.nan)
        state = LoopState(now, nan, r, nan, nan, nan, nan, (WireMode.HOLD,) * self._n,
                          stale=True, flags=tuple(flags))
        return LoopOutput(self._last_currents.copy(), self._filtered.copy(), state)

    def _closed_loop(self, r: NDArray, i_meas: NDArray, dt: float, now: float,
                     flags: list[str], stale: bool) -> LoopOutput:
        n = self._n
        out = np.zeros(n)
        rec = {k: np.full(n, np.nan) for k in ('sp', 'meas', 'p', 'i', 'd')}
        modes = [WireMode.IDLE] * n
        eps_f = self._filtered
        arcs = self._sensed_arcs(eps_f)
        for i, law in enumerate(self._thermal):
            if law is not None:
                # observed from the first sample on: a wire found without current is cold
                plus, minus = self._pair_wires[i]
                law.start((float(i_meas[plus]), float(i_meas[minus])),
                          (float(r[plus]), float(r[minus])))
        for i, plan in enumerate(self._plans):
            idx = self._wires_of[i]
            if plan is None:
                for j in idx:
                    self._pre[j].reset()
                self._side[i] = 0
                self._leads[i].reset()
                continue
            if plan.kind == 'wires':
                self._wire_plan(i, plan, r, dt, out, modes, rec)
            elif self._is_pair[i]:
                self._pair_plan(i, plan, arcs[i], dt, out, modes, rec, flags)
            else:
                self._spatial_plan(i, plan, dt, out, modes, rec, flags)
        # every wire of a section in use carries at least the sensing current, so that its
        # resistance stays measurable even with pre-heating off
        for i, plan in enumerate(self._plans):
            if plan is not None:
                idx = self._wires_of[i]
                out[idx] = np.maximum(out[idx], self.config.sensing_current)
        out = np.clip(out, 0.0, self._max)
        out = self._relay_limit(out, flags)
        self._last_currents = out
        for i, law in enumerate(self._thermal):
            if law is not None:
                plus, minus = self._pair_wires[i]
                law.observe((float(out[plus]), float(out[minus])), dt)
        err = np.where(np.isfinite(rec['sp']), rec['meas'] - rec['sp'], np.nan)
        state = LoopState(now, rec['sp'], rec['meas'], err, rec['p'], rec['i'], rec['d'],
                          tuple(modes), stale=stale, flags=tuple(flags),
                          extra={'sensed_arcs': tuple(arcs)})
        return LoopOutput(out.copy(), eps_f.copy(), state)

    # per-plan control laws -----------------------------------------------------------------
    def _drive(self, j: int, u: float, active: bool, dt: float) -> tuple[float, WireMode]:
        """Current of wire j for PID output u [A above the onset current] via pre-heating."""
        cfg = self.config
        floor = cfg.preheat.floor
        target = min(max(cfg.onset_current + u, floor), float(self._max[j]))
        return self._pre[j].update(active, target, dt, in_use=True)

    def _wire_plan(self, i: int, plan: _Plan, r: NDArray, dt: float, out: NDArray,
                   modes: list, rec: dict) -> None:
        """Raw resistance setpoints: one PID per wire on s·R (strain units)."""
        for j in self._wires_of[i]:
            target = plan.targets.get(j)
            if target is None:
                out[j], modes[j] = self._pre[j].update(False, 0.0, dt, in_use=True)
                continue
            rec['sp'][j], rec['meas'][j] = target, r[j]
            if not math.isfinite(r[j]) and self._unmeasured[j] > self.config.stale_timeout:
                out[j], modes[j] = self._hold(j)
                continue
            if self._rpids is not None:
                res = self._rpids[j].update(target, r[j], dt)
            else:
                s = self._slope(j)
                res = self._pids[j].update(s * target, s * r[j], dt)
            rec['p'][j], rec['i'][j], rec['d'][j] = res.p, res.i, res.d
            out[j], modes[j] = self._drive(j, res.output, True, dt)

    def _pair_plan(self, i: int, plan: _Plan, arc: Arc | None, dt: float, out: NDArray,
                   modes: list, rec: dict, flags: list[str]) -> None:
        """Antagonistic pair: one PID on the bending angle drives the wire on the target's side
        (chosen with the deadband of :class:`PairAllocator`); the other sits at the floor.

        A side change waits until the bending is back within the pair's switch angle: a wire
        guided only at its ends is a chord, and beyond that angle on its convex side its
        contraction would bend the section further away (the chord shortens either way), so
        the pair would fight. Overshoot on the driven side is undone by cooling (the output
        goes down to the floor), not by the antagonist.
        """
        cfg = self.config
        plus, minus = self._pair_wires[i]
        sec = self.description.sections[i]
        theta_sp = plan.arc.kappa * sec.length
        ahead = self._leads[i].offset(self._last_now)
        if ahead is not None:
            reach = self._reach[i]
            theta_sp = float(np.clip(theta_sp + ahead[0], -reach, reach))
        theta = arc.kappa * sec.length if arc is not None else math.nan
        pid = self._section_pids[i]
        if not math.isfinite(theta) and max(self._unmeasured[plus],
                                            self._unmeasured[minus]) > cfg.stale_timeout:
            for j in (plus, minus):
                out[j], modes[j] = self._hold(j)
            self._side[i] = 0
            return
        if self._leads[i].lead > 0.0:
            self._pairs[i].update(theta_sp / sec.length)
        want = self._pairs[i].side or (1 if theta_sp >= 0.0 else -1)
        side = self._side[i]
        if side != want:
            if side == 0 or not math.isfinite(theta) \
                    or want * theta > -self._switch_angle[i]:
                side = want
                pid.set_output(0.0)
                if self._prpids is not None:
                    # the resistance PID of the new pulling wire starts at the onset current
                    # (dead-zone compensation: the floor-to-transformation gap is skipped)
                    j_new = plus if side > 0 else minus
                    self._prpids[j_new].set_output(0.0)
                    self._branch[j_new] = 1
            elif side != 0:
                flags.append(f'section {self.section_ids[i]!r}: waiting for the bending '
                             f'{math.degrees(theta):.1f} deg to relax before switching sides')
                for j in (plus, minus):
                    out[j], modes[j] = self._pre[j].update(False, 0.0, dt, in_use=True)
                return
        self._side[i] = side
        factor = self._limit_factor(i, [plus, minus], flags)
        driven, idle = (plus, minus) if side > 0 else (minus, plus)
        law = self._thermal[i]
        r_sp = (math.nan if law is not None
                else self._pair_resistance_target(driven, abs(theta_sp)))
        if law is not None and self._scale_pending(driven, dt):
            cur, mode = cfg.preheat.floor, WireMode.FLOOR
            res = _LawTerms(math.nan, law.gain, math.nan)
        elif law is not None:
            cur, x_t, gain = law.command(side, abs(theta_sp), side * theta, dt)
            mode = WireMode.ACTIVE
            res = _LawTerms(x_t, gain, math.nan)
        elif math.isfinite(r_sp):
            # PID on the pulling wire's measured resistance (the fish paper's structure): the
            # bending map only turns the target into a resistance, it is not inside the loop;
            # the calibrated steady current of the branch the wire is on is the feed-forward
            shift = self._thermal_shift(driven, r_sp)
            r_now = self._last_r[driven] - shift
            ff = self._branch_feedforward(driven, r_sp, self._r_branch[driven] - shift)
            res = self._prpids[driven].update(r_sp, r_now, dt, feedforward=ff)
            cur, mode = self._drive(driven, res.output, True, dt)
            self._prpids[idle].set_output(cfg.preheat.floor - cfg.onset_current)
        else:
            res = pid.update(theta_sp, theta, dt)
            cur, mode = self._drive(driven, side * res.output, True, dt)
        out[idle], modes[idle] = self._pre[idle].update(False, 0.0, dt, in_use=True)
        if factor < 1.0:
            cap = cfg.preheat.floor + factor * (self._max[driven] - cfg.preheat.floor)
            cur, mode = min(cur, cap), WireMode.LIMITED
        out[driven], modes[driven] = cur, mode
        for j in (plus, minus):
            rec['sp'][j] = (plan.r_targets or {}).get(j, math.nan)
            rec['meas'][j] = self._last_r[j]
        rec['p'][driven], rec['i'][driven], rec['d'][driven] = res.p, res.i, res.d

    def _thermal_shift(self, j: int, r_sp: float) -> float:
        """[Ω] the temperature adds to pulling wire j's resistance against its calibrated
        state at the target ``r_sp`` (``thermal_coefficient``); 0 without a heating map."""
        cfg = self.config
        sensing = cfg.sensing
        heat = sensing.heating_currents.get(self.wire_ids[j]) if sensing is not None else None
        if cfg.thermal_coefficient == 0.0 or heat is None:
            return 0.0
        key = (j, id(heat), r_sp)
        hit = self._heat_cache.get(j)
        if hit is None or hit[0] != key:
            hit = self._heat_cache[j] = (key, float(heat.strain(r_sp)))
        return cfg.thermal_coefficient * (self._i2[j] - hit[1] * hit[1])

    def _branch_feedforward(self, j: int, r_sp: float, r: float) -> float:
        """Feed-forward [A above the onset] of pulling wire j: the calibrated steady current
        holding ``r_sp`` on the heating branch while the wire must contract (R above target
        by more than ``branch_band``) and on the cooling branch once it has overshot (R below
        target by more than ``branch_band``), inside the band the last one's; ``r`` is the
        low-passed resistance (``branch_filter``). 0 without current maps. When a
        feed-forward applies, the PID's integral only trims it."""
        sensing = self.config.sensing
        if sensing is None or not sensing.heating_currents:
            return 0.0
        wid = self.wire_ids[j]
        cfg = self.config
        band = cfg.branch_band
        if math.isfinite(r):
            if r > r_sp + band:
                self._branch[j] = 1
            elif r < r_sp - band:
                self._branch[j] = -1
        maps = sensing.heating_currents if self._branch[j] >= 0 else sensing.cooling_currents
        m = maps.get(wid)
        if m is None:
            return 0.0
        key = (j, id(m), r_sp)
        hit = self._ff_cache.get(j)
        if hit is None or hit[0] != key:
            hit = self._ff_cache[j] = (key, float(m.strain(r_sp)) - cfg.onset_current)
        return hit[1]

    def _pair_resistance_target(self, j: int, theta: float) -> float:
        """Resistance [Ω] of pulling wire j at the bending |κℓ| = ``theta`` [rad] from its
        calibrated bending map; NaN without a resistance PID or a map (the pair PID acts on
        the sensed bending then). The map is read at the onset current: the target depends on
        the setpoint alone, not on the command history (the temperature's share of the
        measured resistance is ``thermal_coefficient``'s)."""
        sensing = self.config.sensing
        if self._prpids is None or sensing is None:
            return math.nan
        bm = sensing.bending_maps.get(self.wire_ids[j])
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

    def _spatial_plan(self, i: int, plan: _Plan, dt: float, out: NDArray, modes: list,
                      rec: dict, flags: list[str]) -> None:
        """Three (or more) wires: a PID per wire on its strain target; the wires that must
        shorten pull, the others are passive unless overstretched beyond the deadband."""
        cfg = self.config
        idx = self._wires_of[i]
        pulling = plan.extra
        factor = self._limit_factor(i, [j for j in idx if j not in pulling], flags)
        ahead = self._leads[i].offset(self._last_now)
        for k, j in enumerate(idx):
            target = plan.targets[j]
            if ahead is not None:
                target += float(np.clip(ahead[k], -cfg.lead_limit, cfg.lead_limit))
            y = self._filtered[j]
            rec['sp'][j] = (plan.r_targets or {}).get(j, math.nan)
            rec['meas'][j] = self._last_r[j]
            if not math.isfinite(y):
                if self._unmeasured[j] > cfg.stale_timeout:
                    out[j], modes[j] = self._hold(j)
                else:
                    out[j], modes[j] = self._last_currents[j], WireMode.HOLD
                continue
            pid = self._pids[j]
            if j in pulling:
                res = pid.update(target, y, dt)
                cur, mode = self._drive(j, res.output, True, dt)
                if factor < 1.0:
                    cap = cfg.preheat.floor + factor * (self._max[j] - cfg.preheat.floor)
                    cur, mode = min(cur, cap), WireMode.LIMITED
            else:
                # passive: pulls back only when stretched beyond its target by the deadband
                res = pid.update(target + cfg.passive_deadband, y, dt)
                active = res.output > cfg.preheat.floor - cfg.onset_current
                cur, mode = self._drive(j, res.output, active, dt)
                if not active:
                    pid.set_output(cfg.preheat.floor - cfg.onset_current)
            rec['p'][j], rec['i'][j], rec['d'][j] = res.p, res.i, res.d
            out[j], modes[j] = cur, mode

    def _limit_factor(self, i: int, passive: list[int], flags: list[str],
                      passive_only: bool = False) -> float:
        cfg = self.config
        worst = max((self._filtered[j] for j in passive if math.isfinite(self._filtered[j])),
                    default=math.nan)
        factor = passive_limit_factor(worst, cfg.passive_limit, cfg.strain_margin)
        if factor < 1.0:
            flags.append(f'section {self.section_ids[i]!r}: passive wire at strain '
                         f'{worst:.4f} near its limit {cfg.passive_limit}: pulling limited to '
                         f'{factor:.2f}')
        return factor

    def _hold(self, j: int) -> tuple[float, WireMode]:
        """Safe hold of a wire without a usable reading: the floor current, PID restarted."""
        floor = self.config.preheat.floor
        self._pids[j].set_output(floor - self.config.onset_current)
        if self._rpids is not None:
            self._rpids[j].set_output(floor - self.config.onset_current)
        self._pre[j].reset()
        return min(floor, self._max[j]), WireMode.HOLD

    def _sensed_arcs(self, eps: NDArray) -> list[Arc | None]:
        """Section arcs from the self-sensed strains (None for a section with a NaN wire)."""
        from sma_kinematics.mappings import arcs_from_strains

        arcs: list[Arc | None] = [None] * len(self.section_ids)
        if not self._all_pairs:
            # the pairs' arcs come from their bending below; the others from the strains
            filled = np.where(np.isfinite(eps), eps, self._prestrain)
            try:
                arcs = list(arcs_from_strains(self.description, filled))
            except ValueError:
                pass
        for i, idx in enumerate(self._wires_of):
            if not np.all(np.isfinite(eps[idx])):
                arcs[i] = None
        # sections with bending maps: from the sample; the others from the strains
        thetas = (dict(self._pair_theta) if len(self._pair_theta) == len(self._pair_bending.pairs)
                  else {**self._pair_bending.bending(eps), **self._pair_theta})
        for i, theta in thetas.items():
            sec = self.description.sections[i]
            arcs[i] = Arc(theta / sec.length, 0.0, sec.length) if math.isfinite(theta) else None
        return arcs

    def _slope(self, j: int) -> float:
        key = (j, id(self.config.sensing))
        hit = self._slope_cache.get(key)
        if hit is None:
            hit = self._slope_cache[key] = self._compute_slope(j)
        return hit

    def _compute_slope(self, j: int) -> float:
        """dε/dR [1/Ω] of wire j for raw resistance setpoints: from its bending map and the
        pair geometry where it has one (the pulling wire's regime), else its strain map."""
        sensing = self.config.sensing
        bm = sensing.bending_maps.get(self.wire_ids[j]) if sensing is not None else None
        if bm is not None and j in self._geo_slope:
            lo, hi = (bm.r_range if math.isfinite(bm.r_range[0])
                      else (bm.r_ref - bm.r_scale, bm.r_ref + bm.r_scale))
            th = bm.strain(np.array([lo, hi]), np.array([0.3, 0.3]))
            dth = float((th[1] - th[0]) / (hi - lo)) if hi > lo else 0.0
            if dth != 0.0:
                return dth * self._geo_slope[j]
        m = sensing.maps.get(self.wire_ids[j]) if sensing is not None else None
        if m is None:
            return self.config.nominal_slope
        lo, hi = m.r_range
        e = m.strain(np.array([lo, hi]), np.array([0.0, 0.0]))
        s = float((e[1] - e[0]) / (hi - lo)) if hi > lo else 0.0
        return s if s != 0.0 else self.config.nominal_slope

    def _target_resistance(self, j: int, strain: float) -> float:
        sensing = self.config.sensing
        m = sensing.maps.get(self.wire_ids[j]) if sensing is not None else None
        if m is None or not math.isfinite(strain):
            return math.nan
        try:
            return m.resistance(strain, current=max(self._last_currents[j],
                                                    self.config.onset_current))
        except CalibrationError:
            return math.nan

    def _relay_limit(self, out: NDArray, flags: list[str]) -> NDArray:
        k = self.description.max_channels_on
        on = np.flatnonzero(out > 0.0)
        if on.size <= k:
            return out
        keep = on[np.argsort(out[on])[::-1][:k]]
        limited = np.zeros_like(out)
        limited[keep] = out[keep]
        flags.append(f'relay limit: {on.size} channels asked, {k} allowed')
        return limited

    def _update_tendril(self, dt: float, now: float, flags: list[str]) -> LoopOutput:
        """Feed-forward tick: run the activation queue, one zone at a time."""
        model = self._tendril
        n = self._n
        out = np.zeros(n)
        modes = [WireMode.IDLE] * n
        # account for the time the previous command was applied
        if self._queue:
            act = self._queue[0]
            j = self._wire_index[act.wire]
            if self._last_currents[j] > 0.0:
                self._remaining -= dt
            elif self._gap > 0.0:
                self._gap -= dt
            if self._remaining <= 0.5 * dt and self._last_currents[j] > 0.0:
                heat = np.zeros(n)
                heat[j] = act.duration
                self._pitch = np.maximum(self._pitch + model.pitch_change(heat),
                                         -model.config.max_pitch_change)
                self._queue.pop(0)
                self._gap = model.config.gap
                self._remaining = 0.0
        if self._queue and self._gap <= 1e-9:
            act = self._queue[0]
            j = self._wire_index[act.wire]
            if self._last_currents[j] == 0.0:
                self._remaining = act.duration
            out[j] = min(act.current, self._max[j])
            modes[j] = WireMode.FEED_FORWARD
        out = self._relay_limit(out, flags)
        self._last_currents = out
        strains = model.strains(self._pitch)
        nan = np.full(n, np.nan)
        state = LoopState(now, nan, nan, nan, nan, nan, nan, tuple(modes), flags=tuple(flags),
                          extra={'queue': tuple(self._queue), 'pitch_change': self._pitch.copy()})
        return LoopOutput(out, strains, state)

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
            if self._rpids is None:
                onset = self.config.onset_current
                floor = self.config.preheat.floor
                self._rpids = [Pid(replace(new, output_min=min(floor - onset, 0.0),
                                           output_max=self._rpid_max(float(m)),
                                           reverse_acting=True))
                               for m in self._max]
            for pid in self._rpids:
                pid.set_config(replace(pid.config, kp=kp, ti=ti, td=td))
            return
        key = 'pair_pid' if pair else 'pid'
        new = replace(getattr(self.config, key), kp=kp, ti=ti, td=td)   # validates
        self.config = replace(self.config, **{key: new})
        for pid in (self._section_pids if pair else self._pids):
            pid.set_config(replace(pid.config, kp=kp, ti=ti, td=td))

    def set_current_limit(self, limit: float) -> None:
        """Lower every wire's current range to ``limit`` [A] (never above its description
        limit; a larger value restores the description limits)."""
        if not (math.isfinite(limit) and limit > 0.0):
            raise ControlConfigError(f'current limit must be > 0 A, got {limit!r}')
        top = np.array([w.max_current for w in self.description.wires])
        self._max = np.minimum(top, limit)
        for j, (pre, m) in enumerate(zip(self._pre, self._max)):
            pre.max_current = float(m)
            pid = self._pids[j]
            pid.config = replace(pid.config, output_max=max(self._rpid_max(float(m)),
                                                            pid.config.output_min + 1e-9))
            for rp in ((self._rpids or [])[j:j + 1] + (self._prpids or [])[j:j + 1]):
                rp.config = replace(rp.config, output_max=max(self._rpid_max(float(m)),
                                                              rp.config.output_min + 1e-9))
        for pid in self._section_pids:
            pid.config = replace(pid.config, output_min=-float(self._max.max()),
                                 output_max=float(self._max.max()))

    def set_preheat(self, preheat: PreheatConfig) -> None:
        """New pre-heating numbers (or the switch) for every wire."""
        self.config = replace(self.config, preheat=preheat)
        for pre in self._pre:
            pre.config = preheat

    def set_sensing(self, sensing: SelfSensing | None) -> None:
        """Swap the self-sensing calibration (branch history restarts)."""
        self.config = replace(self.config, sensing=sensing)
        if sensing is not None:
            sensing.reset()

    # introspection ---------------------------------------------------------------------------
    @property
    def busy(self) -> bool:
        """Feed-forward: activations still queued."""
        return bool(self.feed_forward and self._queue)

    def predicted_arcs(self) -> list[Arc]:
        """Feed-forward: the section shapes the executed activations give (model)."""
        if not self.feed_forward:
            raise SetpointError('predicted_arcs is for feed-forward robots')
        return self._tendril.shape_from_pitch(self._pitch)
