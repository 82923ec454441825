"""Scenarios: section setpoint streams of the three reference robots (pure: no rclpy, no clock).

One scenario drives the wires itself instead: ``calibration`` (goergen_3wire, fish_3segment)
is the open-loop current sequence of the self-sensing calibration
(:func:`sma_control.calibration.calibration_currents`: every wire, or pair of a three-wire
section, in turn at random levels between the pre-heat floor and ``max_current``, with relax
phases), published on ``current_command`` with no controller running, so that a recorder next
to it records the bag ``python -m sma_control.calibration --bag`` fits the maps to, on any
backend (its :attr:`Scenario.currents` is set; its setpoints are empty).

A :class:`Scenario` maps a time ``t`` [s] since its start to a setpoint of every section,
``{section_id: (kappa [1/m], phi [rad])}`` -- what the ``setpoint/sections`` topic carries. The
scenario publisher (:mod:`sma_bringup.scenario_node`) samples it at ``rate`` [Hz], or, for
``rate == 0``, publishes only when the setpoint changes (the tendril's feed-forward turns every
received setpoint into zone activations, so it must not be repeated).

The papers speak in angles; they are converted here, at the edge:

``goergen_3wire`` (Goergen et al.)
    ``circle``: bend to a central angle α = κ·ℓ of 15° (Goergen's bending angle), then turn the
    bending direction φ at 0.05 Hz: the tip draws a circle. ``point_to_point``: a sequence of
    held (α, φ) targets.
``fish_3segment`` (the robotic-fish paper)
    Joint angles q_j = β_j (the paper's β, Fig. 5 and 13: half the central angle, β = θ/2 =
    κ·ℓ/2), so κ_j = 2·q_j/ℓ_j. ``steady_swimming``: eq. 8 with b_j = 0, q_j(t) = a_j·sin(ωt +
    φ_j) on body and tail (§4.1, §5.1), a_tail = 0.49 rad (28.1°: the nominal maximum β of §2.2
    at 4 % contraction; §5.1), a_body = a_tail/2, φ_tail = −π/4, φ_body = 0, 0.5 Hz; the head
    stays straight. ``turning``: eq. 8 with the bias of eq. 9, b_j = L/(n·r) (L = 0.3 m, n = 2,
    §4.2), amplitudes reduced so that |a_j| + |b_j| stays within a_tail (the paper's remark
    that the maximum bias equals the maximum amplitude, §5.3). ``c_start``: all three segments
    in phase (§4.3, §5.4), a 1 s stroke to β = 28°, release to straight, then steady swimming.
``atbr_tendril`` (ATBR, Sonaike et al.)
    ``trial_a`` ... ``trial_f``: the section shapes that the Table I activation times give
    through the identified eq. 4 (:class:`sma_control.feedforward.TendrilModel`), sent once from
    the straight robot. The controller's feed-forward inverts them back into the same zone
    heating times, executed one zone at a time through the relay (the test checks this). Where
    a Table I time is longer than the zone needs to reach its collapse limit
    (``control.feed_forward.max_pitch_change``; trials c, e, f), the shape is the collapsed one
    and the inverse returns the shorter time that reaches it. A trial lasts the schedule
    (Table I times one zone at a time, ``gap`` between them), the feed-forward's after-run (none
    for the ATBR: the pitch holds as soon as the relay opens), then ``TENDRIL_OBSERVE_TIME``
    with the final shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ['Scenario', 'ScenarioError', 'SCENARIOS', 'DEFAULT_SCENARIOS', 'scenario_names',
           'default_scenario', 'make_scenario', 'sample', 'goergen_circle',
           'goergen_point_to_point', 'fish_swimming', 'fish_turning', 'fish_c_start',
           'tendril_trial', 'tendril_after_run', 'calibration_run', 'TENDRIL_OBSERVE_TIME',
           'beta_to_kappa', 'kappa_to_beta', 'FISH_A_TAIL', 'FISH_FREQUENCY']

#: Sections' setpoint: section id -> (kappa [1/m], phi [rad]).
Setpoint = dict[str, tuple[float, float]]

FISH_A_TAIL = 0.49            # rad, a_tail of §5.1 (β, nominal 4 % contraction)
FISH_FREQUENCY = 0.5          # Hz, tail-beat frequency (§5.1, Fig. 15a, 19)
FISH_TURN_LENGTH = 0.3        # m, L of eq. 9 (§4.2)
FISH_TURN_JOINTS = 2          # n of eq. 9
GOERGEN_BEND_DEG = 15.0       # deg, central angle α of the circle
GOERGEN_FREQUENCY = 0.05      # Hz, turns of φ per second
STRAIGHT_ANGLE = 1e-9         # rad, central angle below which a tendril target is straight
#: s, a tendril trial's final shape is observed this long after its last zone stops contracting
#: (the feed-forward schedule runs on the driver's sample stamps, so it may end a little after
#: the scenario clock says; this also covers some diagnostics periods of 1 s)
TENDRIL_OBSERVE_TIME = 5.0


class ScenarioError(ValueError):
    """An unknown scenario, a robot it does not fit, or a bad option (the value is quoted)."""


@dataclass(frozen=True)
class Scenario:
    """A setpoint stream for one robot.

    Attributes
    ----------
    name : str
        Scenario name (``circle``, ``steady_swimming``, ``trial_a``, ...).
    robot : str
        Id of the robot description it was built for.
    duration : float
        Length of the scenario [s]; after it the last setpoint holds.
    setpoint : callable
        ``setpoint(t) -> {section: (kappa [1/m], phi [rad])}`` for ``t`` [s] since the start.
    rate : float
        Publishing rate [Hz]; 0 means publish on change only.
    title : str
        One line saying what it shows, with the paper's numbers.
    info : mapping
        The parameters used (for reports).
    currents : callable or None
        ``currents(t) -> (n_wires,)`` open-loop current [A] per wire (description order) for
        scenarios that drive the wires themselves on ``current_command`` (no controller); None
        for setpoint scenarios.
    """

    name: str
    robot: str
    duration: float
    setpoint: Callable[[float], Setpoint]
    rate: float = 50.0
    title: str = ''
    info: Mapping[str, Any] = field(default_factory=dict)
    currents: Callable[[float], NDArray[np.float64]] | None = None

    def at(self, t: float) -> Setpoint:
        """The setpoint at ``t`` [s], clipped to ``[0, duration]``."""
        if not math.isfinite(t):
            raise ScenarioError(f'scenario time must be finite, got {t!r}')
        return self.setpoint(min(max(t, 0.0), self.duration))


def beta_to_kappa(beta: float, length: float) -> float:
    """Curvature [1/m] of an arc of ``length`` [m] whose chord turns by β [rad] (κ = 2β/ℓ)."""
    return 2.0 * beta / length


def kappa_to_beta(kappa: float, length: float) -> float:
    """The fish paper's β [rad] (half the central angle) of a curvature [1/m]."""
    return 0.5 * kappa * length


def _positive(name: str, value: float) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
        raise ScenarioError(f'{name} must be a finite number > 0, got {value!r}')
    return float(value)


def _kinds(description: Any) -> set[str]:
    return {s.kind for s in description.sections}


def _need(description: Any, ok: bool, what: str, name: str) -> None:
    if not ok:
        raise ScenarioError(f'scenario {name!r} needs {what}; robot {description.id!r} has '
                            f'sections {[(s.id, s.kind) for s in description.sections]!r}')


# --- goergen_3wire ---------------------------------------------------------------------------

def goergen_circle(description: Any, *, bend_deg: float = GOERGEN_BEND_DEG,
                   frequency: float = GOERGEN_FREQUENCY, turns: float = 1.0,
                   ramp: float = 2.0, rate: float = 50.0) -> Scenario:
    """Tip circle: ramp the central angle to ``bend_deg`` at φ = 0, then turn φ.

    Parameters
    ----------
    bend_deg : float
        Central angle α = κ·ℓ [deg] (Goergen's bending angle).
    frequency : float
        Turns of the bending direction per second [Hz] (0.05 Hz: 20 s per circle).
    turns : float
        Number of circles.
    ramp : float
        Time [s] of the linear bend from straight at φ = 0.
    """
    _need(description, _kinds(description) == {'spatial'}, 'spatial sections', 'circle')
    _positive('bend_deg', bend_deg)
    _positive('frequency', frequency)
    _positive('turns', turns)
    if not (math.isfinite(ramp) and ramp >= 0.0):
        raise ScenarioError(f'ramp must be >= 0 s, got {ramp!r}')
    sections = description.sections
    angle = math.radians(bend_deg)

    def setpoint(t: float) -> Setpoint:
        u = 1.0 if ramp == 0.0 else min(t / ramp, 1.0)
        phi = 2.0 * math.pi * frequency * max(t - ramp, 0.0)
        phi = math.remainder(phi, 2.0 * math.pi)
        return {s.id: (u * angle / s.length, phi) for s in sections}

    return Scenario('circle', description.id, ramp + turns / frequency, setpoint, rate,
                    f'tip circle at a {bend_deg:g}° central angle, {frequency:g} Hz',
                    {'bend_deg': bend_deg, 'frequency': frequency, 'turns': turns,
                     'ramp': ramp})


#: Held targets of ``point_to_point``: (central angle α [deg], bending direction φ [deg]).
POINT_TO_POINT_TARGETS: tuple[tuple[float, float], ...] = (
    (10.0, 0.0), (15.0, 90.0), (15.0, 210.0), (8.0, 300.0), (0.0, 0.0))


def goergen_point_to_point(description: Any, *,
                           targets: Sequence[tuple[float, float]] = POINT_TO_POINT_TARGETS,
                           dwell: float = 5.0, rate: float = 50.0) -> Scenario:
    """Step from one held (α [deg], φ [deg]) target to the next every ``dwell`` s."""
    _need(description, _kinds(description) == {'spatial'}, 'spatial sections',
          'point_to_point')
    _positive('dwell', dwell)
    if not targets:
        raise ScenarioError('point_to_point needs at least one target')
    for a, p in targets:
        if not (math.isfinite(a) and math.isfinite(p) and a >= 0.0):
            raise ScenarioError(f'target (alpha, phi) must be finite with alpha >= 0 deg, '
                                f'got {(a, p)!r}')
    sections = description.sections
    pts = tuple((math.radians(a), math.remainder(math.radians(p), 2.0 * math.pi))
                for a, p in targets)

    def setpoint(t: float) -> Setpoint:
        a, p = pts[min(int(t // dwell), len(pts) - 1)]
        return {s.id: (a / s.length, p) for s in sections}

    return Scenario('point_to_point', description.id, dwell * len(pts), setpoint, rate,
                    f'{len(pts)} held targets, {dwell:g} s each',
                    {'targets_deg': tuple(targets), 'dwell': dwell})


def calibration_run(description: Any, *, duration: float = 60.0, seed: int = 1,
                    rate: float = 50.0, max_level: float | None = None) -> Scenario:
    """The self-sensing calibration sequence as open-loop currents (module docstring).

    ``max_level`` [A] is the highest level of the sequence; by default the largest current the
    driver's overheat guard lets every wire carry indefinitely
    (:func:`sma_driver.safety.steady_safe_current`, 30 K below the trip): the sequence holds
    its levels for seconds, and a trip would cut a wire for the rest of the run.
    """
    from sma_control.calibration import calibration_currents, preheat_floor
    from sma_driver.config import driver_defaults, wire_thermal_models
    from sma_driver.safety import steady_safe_current

    _need(description, bool(_kinds(description) & {'spatial', 'planar'})
          and 'tendril' not in _kinds(description), 'self-sensing wires', 'calibration')
    _positive('duration', duration)
    _positive('rate', rate)
    if duration < 10.0:
        raise ScenarioError(f'calibration needs duration >= 10 s, got {duration!r}')
    dt = 1.0 / rate
    floor = preheat_floor(description)
    if max_level is None:
        defaults = driver_defaults(description)
        safe = steady_safe_current(wire_thermal_models(description, defaults),
                                   defaults['ambient_temperature'],
                                   defaults['max_wire_temperature'])
        limits = [w.max_current for w in description.wires]
        max_level = float(np.nanmin(np.fmin(safe, limits)))
    _positive('max_level', max_level)
    if max_level <= floor:
        raise ScenarioError(f'calibration max_level {max_level!r} A must be above the '
                            f'{floor!r} A floor')
    profile = calibration_currents(description, duration, dt, int(seed), floor,
                                   max_level=max_level)

    def currents(t: float) -> NDArray[np.float64]:
        return profile[min(max(int(t / dt), 0), profile.shape[0] - 1)]

    return Scenario('calibration', description.id, duration, lambda t: {}, rate,
                    f'open-loop calibration currents, every wire in turn between the '
                    f'{floor:g} A floor and {max_level:.3f} A',
                    {'duration': duration, 'seed': seed, 'floor': floor,
                     'max_level': max_level},
                    currents=currents)


# --- fish_3segment ---------------------------------------------------------------------------

def _fish_sections(description: Any, name: str) -> tuple[Any, ...]:
    _need(description, _kinds(description) == {'planar'} and len(description.sections) >= 2,
          'two or more planar sections (..., body, tail)', name)
    return tuple(description.sections)


def _swim(sections: Sequence[Any], t: float, a_tail: float, omega: float, phase_tail: float,
          phase_body: float, bias: float) -> Setpoint:
    """Eq. 8 on the last two sections (body, tail), the others straight."""
    out: Setpoint = {s.id: (0.0, 0.0) for s in sections}
    body, tail = sections[-2], sections[-1]
    for sec, a, ph in ((body, 0.5 * a_tail, phase_body), (tail, a_tail, phase_tail)):
        q = a * math.sin(omega * t + ph) + bias
        out[sec.id] = (beta_to_kappa(q, sec.length), 0.0)
    return out


def fish_swimming(description: Any, *, a_tail: float = FISH_A_TAIL,
                  frequency: float = FISH_FREQUENCY, beats: float = 2.0,
                  phase_tail: float = -math.pi / 4.0, phase_body: float = 0.0,
                  rate: float = 50.0) -> Scenario:
    """Steady swimming, eq. 6/8 with b_j = 0 (module docstring); a_body = a_tail/2.

    Parameters
    ----------
    a_tail : float
        Tail amplitude [rad] of the joint angle β (half the central angle).
    frequency : float
        Tail-beat frequency [Hz].
    beats : float
        Number of tail beats (duration = beats / frequency).
    """
    sections = _fish_sections(description, 'steady_swimming')
    _positive('a_tail', a_tail)
    _positive('frequency', frequency)
    _positive('beats', beats)
    omega = 2.0 * math.pi * frequency

    def setpoint(t: float) -> Setpoint:
        return _swim(sections, t, a_tail, omega, phase_tail, phase_body, 0.0)

    return Scenario('steady_swimming', description.id, beats / frequency, setpoint, rate,
                    f'steady swimming, a_tail = {a_tail:g} rad (β), {frequency:g} Hz',
                    {'a_tail': a_tail, 'a_body': a_tail / 2.0, 'frequency': frequency,
                     'phase_tail': phase_tail, 'phase_body': phase_body, 'beats': beats})


def fish_turning(description: Any, *, radius: float = 1.0, direction: int = 1,
                 a_max: float = FISH_A_TAIL, frequency: float = FISH_FREQUENCY,
                 beats: float = 2.0, turn_length: float = FISH_TURN_LENGTH,
                 joints: int = FISH_TURN_JOINTS, rate: float = 50.0) -> Scenario:
    """In-cruise turning: eq. 8 with b_j = L/(n·r) (eq. 9) on body and tail.

    Parameters
    ----------
    radius : float
        Turning radius r [m]; the paper's Fig. 16 uses 4, 3, 2, 1 and 0.5 m (b = 0.0375 ...
        0.3 rad).
    direction : {1, -1}
        +1 biases towards the ``*_left`` wires (+x, positive κ), -1 towards the right.
    a_max : float
        Largest joint angle |β| [rad]; the tail amplitude is a_max − |b| so that the biased
        oscillation stays reachable, the body's is half of it.
    """
    sections = _fish_sections(description, 'turning')
    _positive('radius', radius)
    _positive('a_max', a_max)
    _positive('frequency', frequency)
    _positive('beats', beats)
    _positive('turn_length', turn_length)
    if direction not in (1, -1):
        raise ScenarioError(f'direction must be 1 or -1, got {direction!r}')
    if not (isinstance(joints, int) and joints >= 1):
        raise ScenarioError(f'joints must be an integer >= 1, got {joints!r}')
    bias = turn_length / (joints * radius)
    if bias >= a_max:
        raise ScenarioError(f'radius {radius!r} m needs a bias of {bias:.4g} rad, not below '
                            f'a_max {a_max!r} rad (minimum radius '
                            f'{turn_length / (joints * a_max):.4g} m)')
    a_tail = a_max - bias
    omega = 2.0 * math.pi * frequency

    def setpoint(t: float) -> Setpoint:
        return _swim(sections, t, a_tail, omega, -math.pi / 4.0, 0.0, direction * bias)

    return Scenario('turning', description.id, beats / frequency, setpoint, rate,
                    f'in-cruise turn, r = {radius:g} m (b = {bias:.4g} rad), '
                    f'a_tail = {a_tail:.3g} rad',
                    {'radius': radius, 'bias': direction * bias, 'a_tail': a_tail,
                     'a_body': a_tail / 2.0, 'frequency': frequency, 'beats': beats})


def fish_c_start(description: Any, *, stroke_beta: float = math.radians(28.0),
                 stroke_time: float = 1.0, release_time: float = 0.5, beats: float = 2.0,
                 a_tail: float = FISH_A_TAIL, frequency: float = FISH_FREQUENCY,
                 direction: int = 1, rate: float = 50.0) -> Scenario:
    """C-start (§4.3, §5.4): every segment in phase to β = ``stroke_beta`` in ``stroke_time``.

    The stroke rises as a half cosine, the body then straightens over ``release_time`` and
    swims steadily for ``beats`` tail beats.
    """
    sections = _fish_sections(description, 'c_start')
    for name, v in (('stroke_beta', stroke_beta), ('stroke_time', stroke_time),
                    ('release_time', release_time), ('a_tail', a_tail),
                    ('frequency', frequency)):
        _positive(name, v)
    if not (math.isfinite(beats) and beats >= 0.0):
        raise ScenarioError(f'beats must be >= 0, got {beats!r}')
    if direction not in (1, -1):
        raise ScenarioError(f'direction must be 1 or -1, got {direction!r}')
    omega = 2.0 * math.pi * frequency
    swim_start = stroke_time + release_time

    def setpoint(t: float) -> Setpoint:
        if t < swim_start:
            if t < stroke_time:
                u = 0.5 * (1.0 - math.cos(math.pi * t / stroke_time))
            else:
                u = 0.5 * (1.0 + math.cos(math.pi * (t - stroke_time) / release_time))
            q = direction * stroke_beta * u
            return {s.id: (beta_to_kappa(q, s.length), 0.0) for s in sections}
        return _swim(sections, t - swim_start, a_tail, omega, -math.pi / 4.0, 0.0, 0.0)

    return Scenario('c_start', description.id, swim_start + beats / frequency, setpoint, rate,
                    f'C-start: {math.degrees(stroke_beta):.3g}° (β) stroke in '
                    f'{stroke_time:g} s, then {beats:g} tail beats',
                    {'stroke_beta': stroke_beta, 'stroke_time': stroke_time,
                     'release_time': release_time, 'beats': beats})


# --- atbr_tendril ----------------------------------------------------------------------------

def tendril_after_run(model: Any, schedule: Sequence[Any], end: float) -> float:
    """Time [s] after ``end`` until the last zone of ``schedule`` stops contracting.

    A zone heated from ambient for t seconds past its lag L stays above its activation
    temperature, and keeps contracting, for a(t) − (t − L) seconds after its relay opens
    (:meth:`sma_control.feedforward.TendrilModel.effective_time`; 0 without after-run).

    Parameters
    ----------
    model : sma_control.feedforward.TendrilModel
    schedule : sequence of Activation
        The activations (``wire``, ``start`` [s], ``duration`` [s]).
    end : float
        End of the last activation [s].

    Returns
    -------
    float
        Seconds >= 0 from ``end`` until the shape is final.
    """
    final = end
    for act in schedule:
        heat = model.times_array({act.wire: act.duration})
        j = model.wire_ids.index(act.wire)
        contracting = model.effective_time(heat)[j] - max(act.duration - model.onset()[j], 0.0)
        final = max(final, act.start + act.duration + float(contracting))
    return final - end


def tendril_trial(description: Any, trial: str = 'a', *, settle: float | None = None
                  ) -> Scenario:
    """ATBR Table I trial: the shape its activation times give, sent once (rate 0).

    Parameters
    ----------
    trial : str
        ``a`` ... ``f``.
    settle : float, optional
        Time [s] after the last activation ends before the scenario ends. Default: the
        feed-forward's after-run (:func:`tendril_after_run`, 0 s for the ATBR, whose pitch
        holds as soon as the relay opens) plus :data:`TENDRIL_OBSERVE_TIME`, during which the
        final shape is observed.
    """
    _need(description, _kinds(description) == {'tendril'}, 'tendril sections',
          f'trial_{trial}')
    from sma_control.errors import ScheduleError
    from sma_control.feedforward import TendrilModel, preset_times, schedule_activations

    try:
        times = preset_times(trial)
    except ScheduleError as exc:
        raise ScenarioError(str(exc)) from None
    model = TendrilModel(description)
    try:
        arcs = model.shape_from_times(times)
        schedule = schedule_activations(model, times)
    except ScheduleError as exc:
        raise ScenarioError(f'trial {trial!r} does not fit robot {description.id!r}: '
                            f'{exc}') from None
    end = max((a.start + a.duration for a in schedule), default=0.0)
    if settle is None:
        settle = tendril_after_run(model, schedule, end) + TENDRIL_OBSERVE_TIME
    if not (math.isfinite(settle) and settle >= 0.0):
        raise ScenarioError(f'settle must be >= 0 s, got {settle!r}')
    target: Setpoint = {}
    for s, a in zip(description.sections, arcs):
        kappa, phi = float(a.kappa), float(a.phi)
        if kappa < 0.0:
            kappa, phi = -kappa, phi + math.pi
        if kappa * s.length < STRAIGHT_ANGLE:       # an untouched section: exactly straight
            kappa, phi = 0.0, 0.0
        target[s.id] = (kappa, math.remainder(phi, 2.0 * math.pi))

    def setpoint(t: float) -> Setpoint:
        return dict(target)

    return Scenario(f'trial_{trial}', description.id, end + settle, setpoint, 0.0,
                    f'ATBR Table I trial {trial}: ' + ', '.join(
                        f'{z} {v:g} s' for z, v in times.items()),
                    {'times': times, 'schedule_end': end, 'settle': settle})


# --- registry --------------------------------------------------------------------------------

def _trial(letter: str) -> Callable[..., Scenario]:
    def build(description: Any, **options: Any) -> Scenario:
        return tendril_trial(description, letter, **options)
    build.__doc__ = f'ATBR Table I trial {letter} (see :func:`tendril_trial`).'
    return build


#: Scenarios by robot kind, then name. Kinds: spatial (goergen_3wire), planar (fish_3segment),
#: tendril (atbr_tendril).
SCENARIOS: dict[str, dict[str, Callable[..., Scenario]]] = {
    'spatial': {'circle': goergen_circle, 'point_to_point': goergen_point_to_point,
                'calibration': calibration_run},
    'planar': {'steady_swimming': fish_swimming, 'turning': fish_turning,
               'c_start': fish_c_start, 'calibration': calibration_run},
    'tendril': {f'trial_{c}': _trial(c) for c in 'abcdef'},
}
DEFAULT_SCENARIOS = {'spatial': 'circle', 'planar': 'steady_swimming', 'tendril': 'trial_a'}


def _kind(description: Any) -> str:
    kinds = _kinds(description)
    if len(kinds) != 1:
        raise ScenarioError(f'robot {description.id!r} mixes section kinds {sorted(kinds)!r}; '
                            f'no scenario fits')
    return next(iter(kinds))


def scenario_names(description: Any) -> tuple[str, ...]:
    """Names of the scenarios that fit the robot."""
    return tuple(SCENARIOS[_kind(description)])


def default_scenario(description: Any) -> str:
    """The robot's default scenario name (goergen: circle, fish: steady_swimming, tendril:
    trial_a)."""
    return DEFAULT_SCENARIOS[_kind(description)]


def make_scenario(description: Any, name: str | None = None, **options: Any) -> Scenario:
    """Build scenario ``name`` (default: the robot's default) with keyword ``options``.

    Raises
    ------
    ScenarioError
        Unknown name for this robot, unknown option, or a bad option value.
    """
    kind = _kind(description)
    name = name or DEFAULT_SCENARIOS[kind]
    table = SCENARIOS[kind]
    if name not in table:
        raise ScenarioError(f'unknown scenario {name!r} for robot {description.id!r}; '
                            f'choose from {sorted(table)!r}')
    try:
        return table[name](description, **options)
    except TypeError as exc:
        raise ScenarioError(f'scenario {name!r}: bad options {options!r}: {exc}') from None


def sample(scenario: Scenario, times: Sequence[float] | NDArray) -> NDArray[np.float64]:
    """Setpoints at ``times`` [s] as an array (m, n_sections, 2) of (kappa, phi)."""
    rows = []
    for t in np.asarray(times, dtype=float).reshape(-1):
        sp = scenario.at(float(t))
        rows.append([sp[k] for k in sp])
    return np.asarray(rows, dtype=float).reshape(len(rows), -1, 2)
