"""The ``control:`` block of a robot description as :class:`LoopConfig`, and where calibration
files are found."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import ControlConfigError, require_non_negative
from .feedforward import FeedForwardConfig
from .pair_law import ThermalPairConfig
from .pid import PidConfig
from .preheat import PreheatConfig
from .self_sensing import SelfSensing

__all__ = ['LoopConfig', 'calibration_path']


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
    onset_boost : float
        A pulling wire of a three-wire section whose heat state (:attr:`SelfSensing.heat`,
        needs a ``thermal`` map) is below this fraction of the steady heat of its
        transformation onset (``onset_current``² R) while its PID asks for more than the onset
        current gets the pulse current instead: a wire at the floor must heat to A_s before
        it contracts, which at the onset current takes ~1.8 time constants and at the pulse
        current ~0.6. 0 = off.
    lead_limit : float
        Largest strain [1] the lead may add to a three-wire section's wire target (a setpoint
        step is no trajectory).
    rescale_threshold : float
        A wire whose first cold readings (the mean of ``rest_resistance.REST_SAMPLES`` at
        most ``passive_current``) differ from its calibrated rest resistance by more than
        this fraction (a wire of another resistivity, another batch, a longer lead) has
        every reading scaled by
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
    onset_boost: float = 0.0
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
            'lead_max_rate', 'lead_limit', 'rescale_threshold', 'onset_boost'))
        if not self.onset_boost < 1.0:
            raise ControlConfigError(f'control.onset_boost must be in [0, 1), got '
                                     f'{self.onset_boost!r}')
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
                 'lead_max_rate', 'lead_limit', 'thermal_pair', 'rescale_threshold',
                 'onset_boost'}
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
                    'lead_max_rate', 'lead_limit', 'rescale_threshold', 'onset_boost'):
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
