"""Tests of the per-robot control law: API validation, safe states, and closed loops on the
simulator (sma_sim_hw.robot_sim.RobotSim in-process at the control rate).

Closed-loop tolerances are those this control law reaches on the simulator; where they are
looser than the fish paper's Table 1 or the project brief, the README says so and why (the
simulated wires' minor-loop hysteresis and the resistance's temperature dependence).
"""

from __future__ import annotations

import ast
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sma_control.calibration import calibration_currents, run_sequence
from sma_control.errors import SetpointError
from sma_control.feedforward import preset_times
from sma_control.loop import ControlLoop, LoopConfig, calibration_path
from sma_control.map_fitting import fit_bending_maps, fit_maps
from sma_control.pair_law import wire_time_constant
from sma_control.preheat import PreheatConfig, cooling_limited_frequency, floor_temperature_rise
from sma_control.self_sensing import (FISH_REST_RESISTANCE, SelfSensing, heat_state,
                                      paper_bending_maps)
from sma_control.types import WireMode
from sma_control.wire_maps import WireMap
from sma_description import load_robot
from sma_sim_hw.robot_sim import RobotSim

DT = 0.02          # s, 50 Hz control


@pytest.fixture(scope='module')
def fish():
    return load_robot('fish_3segment')


@pytest.fixture(scope='module')
def fish_steady_sensing(fish):
    """The shipped calibration: strain maps from a 60 s random sequence, bending maps and
    heating/cooling steady-current tables from a quasi-static staircase
    (``python -m sma_control.calibration --robot fish_3segment --kind linear``); it is checked
    against an independent staircase below."""
    return SelfSensing.from_yaml(calibration_path('fish_3segment.yaml'), fish)


@pytest.fixture(scope='module')
def fish_sensing(fish):
    """A fresh calibration on the simulator (40 s), so the test follows the physics."""
    rec = run_sequence(fish, calibration_currents(fish, 40.0, DT, 3, 0.05), DT, 3)
    fitted = fit_bending_maps(fish, rec, 'linear')
    assert set(fitted) == set(fish.wire_ids)
    # the closed-loop tests estimate the bending with the fish paper's R-beta map (the
    # baseline the simulator's fish was calibrated to, independent of the fit); the fitted
    # bending maps are compared with it in benchmarks/bench_control.py
    return SelfSensing(fish.wire_ids, fit_maps(fish, rec, 'linear'),
                       bending_maps=paper_bending_maps(fish))


def closed_loop(loop: ControlLoop, sim: RobotSim, seconds: float, record=None):
    out = None
    for _ in range(int(round(seconds / DT))):
        m = sim.measure()
        out = loop.update(m.resistance, m.current, DT, sim.time)
        sim.step(out.currents, DT)
        if record is not None:
            record(sim, out)
    return out


# API -----------------------------------------------------------------------------------------
def test_unknown_names_and_nan_raise(fish):
    loop = ControlLoop(fish, LoopConfig.from_description(fish, load_calibration=False))
    with pytest.raises(SetpointError, match="'s9'"):
        loop.set_section_setpoint('s9', 1.0)
    with pytest.raises(SetpointError, match='nan'):
        loop.set_section_setpoint('s1', math.nan)
    with pytest.raises(SetpointError, match="'tail'"):
        loop.set_wire_setpoint('tail', 12.0)
    with pytest.raises(SetpointError, match='inf'):
        loop.set_wire_setpoint('s1_left', math.inf)
    with pytest.raises(ValueError, match=r'\(6,\)'):
        loop.update(np.ones(5), np.ones(6), DT, 0.0)


def test_out_of_range_setpoint_is_clamped_with_a_flag(fish):
    loop = ControlLoop(fish, LoopConfig.from_description(fish, load_calibration=False))
    res = loop.set_section_setpoint('s1', 100.0)           # 500 deg: far beyond the wires
    assert res.clamped and 0.0 < res.values[0] < 100.0 and 'clamped' in res.message
    assert not loop.set_section_setpoint('s1', 2.0).clamped


def test_idle_robot_commands_zero_and_dt_zero_holds(fish):
    loop = ControlLoop(fish, LoopConfig.from_description(fish, load_calibration=False))
    out = loop.update(np.full(6, 12.5), np.full(6, 0.05), DT, 0.0)
    assert np.all(out.currents == 0.0) and all(m is WireMode.IDLE for m in out.state.modes)
    loop.set_section_setpoint('s1', 2.0)
    first = loop.update(np.full(6, 12.5), np.full(6, 0.05), DT, DT)
    held = loop.update(np.full(6, 12.5), np.full(6, 0.05), 0.0, DT)
    np.testing.assert_array_equal(held.currents, first.currents)
    assert held.state.stale


def test_driven_wire_without_a_reading_holds_at_the_floor(fish, fish_sensing):
    loop = ControlLoop(fish, LoopConfig.from_description(fish, sensing=fish_sensing))
    loop.set_section_setpoint('s1', math.radians(20.0) / fish.sections[0].length)
    r = np.full(6, 12.45)
    i = np.full(6, 0.05)
    for k in range(5):
        out = loop.update(r, i, DT, k * DT)
    assert out.currents[0] > 0.05                           # pulling
    r[:2] = np.nan                                           # pair unmeasurable
    for k in range(5, 30):
        out = loop.update(r, i, DT, k * DT)
    assert out.state.modes[0] is WireMode.HOLD and out.currents[0] == pytest.approx(0.05)
    gap = loop.update(np.full(6, 12.45), i, DT, 5.0)         # 4.4 s without input
    assert gap.state.stale and any('gap' in f for f in gap.state.flags)


def test_core_modules_do_not_import_rclpy():
    pkg = Path(__file__).resolve().parents[1] / 'sma_control'
    for path in pkg.glob('*.py'):
        if path.name in ('controller_node.py', 'controller_main.py'):     # the ROS adapter
            continue
        tree = ast.parse(path.read_text())
        names = {a.name.split('.')[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
                 for a in n.names}
        names |= {(n.module or '').split('.')[0] for n in ast.walk(tree)
                  if isinstance(n, ast.ImportFrom)}
        assert 'rclpy' not in names, path.name


# fish, closed loop ------------------------------------------------------------------------
@pytest.mark.timeout(60)
def test_fish_table1_target_resistances(fish, fish_sensing):
    """Fish paper Table 1: target resistances of one wire (raw self-sensing experiment)."""
    loop = ControlLoop(fish, LoopConfig.from_description(fish, sensing=fish_sensing))
    sim = RobotSim(fish, seed=4)
    results = []
    for target in (12.14, 11.88, 11.77, 11.48):
        res = loop.set_wire_setpoint('s1_left', target)
        samples = []
        closed_loop(loop, sim, 5.0, lambda s, o: samples.append(s.measure().resistance[0]))
        r = float(np.mean(samples[-50:]))
        beta = math.degrees(sim.truth().arcs[0].kappa * fish.sections[0].length) / 2.0
        results.append((target, res.values[0], r, beta))
    print('Table 1 on the simulator (target, applied, reached R, true beta deg, error %):',
          [(*row, 100.0 * (row[2] - row[1]) / row[1]) for row in results])
    # PI on the measured resistance: measured 0.06 / 0.01 / 0.01 % (paper 0.2-0.8 %)
    for target, applied, reached, beta in results[:3]:
        assert applied == target
        assert abs(reached - applied) / applied < 0.002
        assert beta > 5.0                                       # the wire is pulling
    # 11.48 Ω (the paper's 36 deg row) is below the simulated wire's reach: fully contracted
    # (beta 33.8 deg) it reads 11.69 Ω at 0.32-0.34 A, and more current only heats the
    # austenite (R rises); the contraction_current cap holds it at that least resistance
    target, applied, reached, beta = results[3]
    assert applied > target and reached == pytest.approx(11.69, abs=0.02)
    betas = [b for *_, b in results]
    assert betas[0] < betas[1] < betas[2] < betas[3]            # lower R, more bending


@pytest.mark.timeout(60)
@pytest.mark.parametrize('seed', [5, 6])
def test_fish_step_and_preheat_floor(fish, fish_steady_sensing, seed):
    """A 20 deg step of the central angle κℓ (β = 10 deg) of the head segment, from cold, with
    the shipped thermal pair law; the other wire stays at the floor."""
    loop = ControlLoop(fish, LoopConfig.from_description(fish, sensing=fish_steady_sensing))
    sim = RobotSim(fish, seed=seed)
    length = fish.sections[0].length
    loop.set_section_setpoint('s1', math.radians(20.0) / length)
    trace = []
    out = closed_loop(loop, sim, 6.0, lambda s, o: trace.append(
        (math.degrees(s.truth().arcs[0].kappa * length), o.currents[1])))
    bend = np.array([b for b, _ in trace])
    t = DT * np.arange(1, bend.size + 1)

    def settling(band: float) -> float:
        outside = np.flatnonzero(np.abs(bend - 20.0) > band)
        return float(t[outside[-1]]) if outside.size else 0.0

    settle, settle_1deg = settling(0.4), settling(1.0)
    print(f'20 deg step (seed {seed}): final {bend[-25:].mean():.2f} deg, peak '
          f'{bend.max():.2f} deg, settling 2 % {settle:.2f} s, 1 deg {settle_1deg:.2f} s')
    # measured: final 19.86 / 19.97 deg, peak 19.88 / 19.97 deg, settling 2 % 2.18 / 2.14 s,
    # 1 deg 1.82 s (seed 5 / 6): the model's approach from below (hold_response_time 0.25 s),
    # no overshoot; 0.1 s of it is the wait for the cold readings of the resistance scale
    assert settle < 2.5 and settle_1deg < 2.0
    assert abs(bend[-25:].mean() - 20.0) < 0.4
    assert bend.max() < 20.4
    assert all(c == pytest.approx(0.05) for _, c in trace)     # antagonist at the 10 % floor
    assert out.state.modes[1] is WireMode.FLOOR


def swim_report(fish, config: LoopConfig, seed: int = 6) -> dict[str, tuple[float, ...]]:
    """Amplitude ratio, phase [deg] and RMS error [deg] of β of the body and the tail for the
    fish paper's swim pattern q_j = a_j sin(wt + phi_j): a_tail = 0.49 rad and a_body =
    a_tail/2 are β (half the central angle, Fig. 13); phi_tail = -pi/4, 0.5 Hz; fitted from
    4 s to 8 s."""
    loop = ControlLoop(fish, config)
    sim = RobotSim(fish, seed=seed)
    w = 2 * math.pi * 0.5
    a = {'s2': 0.49 / 2, 's3': 0.49}
    ph = {'s2': 0.0, 's3': -math.pi / 4}
    ts, got = [], {'s2': [], 's3': []}
    for k in range(int(8.0 / DT)):
        t = k * DT
        for sid in a:
            beta = a[sid] * math.sin(w * t + ph[sid])
            loop.set_section_setpoint(sid, 2 * beta / fish.section(sid).length)
        m = sim.measure()
        out = loop.update(m.resistance, m.current, DT, sim.time)
        sim.step(out.currents, DT)
        truth = sim.truth().arcs
        ts.append(t)
        for sid in a:
            i = fish.section_ids.index(sid)
            got[sid].append(truth[i].kappa * truth[i].length / 2)
    t = np.array(ts)
    keep = t >= 4.0
    report = {}
    for sid in a:
        y = np.array(got[sid])[keep]
        basis = np.stack([np.sin(w * t[keep]), np.cos(w * t[keep]), np.ones(keep.sum())], 1)
        c, *_ = np.linalg.lstsq(basis, y, rcond=None)
        amp = math.hypot(c[0], c[1])
        phase = math.atan2(c[1], c[0]) - ph[sid]
        ref = a[sid] * np.sin(w * t[keep] + ph[sid])
        rms = math.degrees(math.sqrt(np.mean((y - ref) ** 2)))
        report[sid] = (amp / a[sid], math.degrees(math.atan2(math.sin(phase), math.cos(phase))),
                       rms)
    return report


@pytest.mark.timeout(90)
def test_swim_pattern_is_tracked(fish, fish_steady_sensing):
    """The swim pattern (:func:`swim_report`) in the paper's structure: the resistance PID with
    its branch feed-forward and pre-heating (``thermal_pair`` off, the reference mode)."""
    report = swim_report(fish, LoopConfig.from_description(fish, sensing=fish_steady_sensing,
                                                           thermal_pair=None))
    print('swim pattern, reference mode (amplitude ratio, phase deg, RMS error of beta deg):',
          report)
    # measured: body 0.683, -71.9 deg, RMS 13.2 deg; tail 0.420, -79.6 deg, 22.9 deg (seeds 1,
    # 2, 3: body 0.63-0.68, -69..-73 deg; tail 0.41-0.42, -80 deg). Before the setpoint lead
    # and the sample-based choice of the pulling wire: body 0.53, -103 deg; tail 0.35,
    # -112 deg. 0.5 Hz is above the pair's bandwidth (0.48 Hz at ±20 deg, test below) and the
    # tail's ±56 deg is its whole stroke: a wire cools back through its hysteresis in ~0.6 s
    assert 0.55 < report['s2'][0] < 0.8 and -85.0 < report['s2'][1] < -60.0
    assert 0.35 < report['s3'][0] < 0.5 and -92.0 < report['s3'][1] < -68.0
    assert report['s2'][2] < 14.0 and report['s3'][2] < 24.0


@pytest.mark.timeout(180)
def test_swim_pattern_with_the_thermal_pair_law(fish, fish_steady_sensing):
    """The swim pattern (:func:`swim_report`) with the shipped thermal pair law and its 0.1 s
    lead, on three noise seeds: less tracking error than the reference mode on body and tail,
    less amplitude on the tail (the reference mode's 0.4 s lead drove the tail into its whole
    reach and back). The tail is judged on the median of the seeds: its side change waits for
    the sensed bending to come within the switch angle, a threshold that one seed in five
    crosses a sample early, after which that stroke lags by ~50°."""
    config = LoopConfig.from_description(fish, sensing=fish_steady_sensing)
    reports = [swim_report(fish, config, seed=seed) for seed in (5, 6, 7)]
    print('swim pattern, thermal pair law (amplitude ratio, phase deg, RMS error of beta deg):',
          reports)
    # measured (seeds 5, 6, 7): body 0.35/0.38/0.38, -46/-43/-44 deg, RMS 8.0/7.7/7.7 deg;
    # tail 0.24/0.18/0.29, -61/-95/-48 deg, RMS 18.4/20.9/17.1 deg (with the reference mode's
    # 0.4 s lead: body 0.49, -24 deg, 5.9 deg; tail 0.60, -56 deg, 28.4 deg)
    for report in reports:
        assert 0.3 < report['s2'][0] < 0.5 and -55.0 < report['s2'][1] < -30.0
        assert report['s2'][2] < 10.0 and report['s3'][2] < 22.0
    tail = np.median([r['s3'] for r in reports], axis=0)
    assert 0.15 < tail[0] < 0.35 and -65.0 < tail[1] < -30.0
    assert tail[2] < 20.0


def test_fish_pair_strains_follow_the_measured_sample(fish, fish_steady_sensing):
    """The pair's sensed bending and strains are a function of the sample (R, I) alone: the
    per-wire strain estimates play no part, the measured current picks the pulling wire (both
    wires at the floor: the one whose map reads the larger bending), and the strains invert
    (kinematics) to the sensed bending."""
    from sma_kinematics.mappings import arcs_from_strains

    from sma_control.self_sensing import PairBending

    pairs = PairBending(fish)
    maps = fish_steady_sensing.bending_maps
    r = np.full(6, 12.49)
    r[[0, 3]] = 12.30, 12.40                 # s1_left shorter than s1_right; s2_right pulls
    i = np.full(6, 0.05)
    i[3] = 0.27
    theta = pairs.sensed_bending(r, i, maps)
    a = pairs.pair_strains(np.full(6, 0.06), theta)
    b = pairs.pair_strains(np.full(6, 0.07), theta)
    assert np.array_equal(a, b)
    assert theta == pairs.bending(a, r, i, maps)              # the strains play no part
    s1 = float(maps['s1_left'].value(12.30, 0.05))
    s2 = float(maps['s2_right'].value(12.40, 0.27))
    assert theta[0] == pytest.approx(s1, abs=1e-12) and s1 > math.radians(20.0)
    assert theta[1] == pytest.approx(-s2, abs=1e-12) and s2 > math.radians(5.0)
    arcs = arcs_from_strains(fish, a)
    for k, want in ((0, s1), (1, -s2)):
        assert arcs[k].kappa * arcs[k].length == pytest.approx(want, abs=1e-3)   # rad


def sine_amplitude_ratio(fish, sensing, preheat: PreheatConfig, frequency: float,
                         amplitude: float, seed: int = 3) -> tuple[float, float]:
    """Amplitude ratio of the head segment's true central angle to a sinusoidal command
    κℓ = amplitude·sin(2πft) [rad] (both wires take turns), fitted over three periods after
    max(2 s, one period) of settling, and the hottest temperature [K] its wires reached
    there."""
    cfg = replace(LoopConfig.from_description(fish, sensing=sensing, thermal_pair=None),
                  preheat=preheat)
    loop = ControlLoop(fish, cfg)
    sim = RobotSim(fish, seed=seed)
    length = fish.sections[0].length
    w = 2.0 * math.pi * frequency
    settle = max(2.0, 1.0 / frequency)
    ts, ys = [], []
    peak = -math.inf
    for k in range(int(round((settle + 3.0 / frequency) / DT))):
        t = k * DT
        loop.set_section_setpoint('s1', amplitude * math.sin(w * t) / length)
        m = sim.measure()
        out = loop.update(m.resistance, m.current, DT, sim.time)
        sim.step(out.currents, DT)
        if t >= settle:
            truth = sim.truth()
            ts.append(t)
            ys.append(truth.arcs[0].kappa * length)
            peak = max(peak, float(np.max(truth.temperature[:2])))
    t = np.array(ts)
    basis = np.stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)], 1)
    c, *_ = np.linalg.lstsq(basis, np.array(ys), rcond=None)
    return math.hypot(c[0], c[1]) / amplitude, peak


@pytest.mark.timeout(240)
def test_fish_tracking_bandwidth_with_and_without_preheating(fish, fish_steady_sensing):
    """Amplitude ratio of a ±20° sinusoidal central-angle command of the head segment, swept
    on the simulator with the fish's pre-heating and with ``PreheatConfig(enabled=False)``, in
    the reference mode (the resistance PID; the thermal pair law has no pre-heating pulse).

    The fish paper reports that pre-heating doubles the bandwidth; the brief asks for 1.5x.
    This physics gives less. What bounds the band is the antagonist cooling back through its
    hysteresis (~0.9 s from 68 °C to M_s = 37 °C) before the pair may switch sides, which
    pre-heating cannot shorten; the 50 mA floor warms a wire by about 1.5 K (31 mW against
    ~21 mW/K of convection), far from A_s - 20 °C = 29 K, so it neither pre-warms the next
    pulling wire nor keeps the two-way effect off (the simulator has no slack from it). What
    pre-heating does give is the pulse: 0.5 A for 0.15 s heats the next wire by ~28 K at
    once, so above 0.5 Hz, where the PID alone starts every half period late, the wire still
    follows.

    Asserted: the -3 dB band (first crossing of 0.707) is the same either way; the upper edge
    of the band (last frequency at 0.707 or above) is higher with pre-heating; at 0.6 Hz the
    amplitude with pre-heating is more than twice that without; with pre-heating the band
    ends within 10 % of the cooling limit (half a period of passive cooling from the wires'
    peak temperature to M_s), without it short of that by more than 10 %."""
    freqs = np.array([0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65])   # Hz
    amplitude = math.radians(20.0)
    preheat = LoopConfig.from_description(fish, load_calibration=False).preheat
    half = 1.0 / math.sqrt(2.0)
    ratios, first, upper, bound = {}, {}, {}, {}
    material = fish.block('material')
    wire = fish.wires[0]
    tau = wire_time_constant(material['density'], material['specific_heat'], wire.diameter,
                             material['convection_coefficient'], wire.prestrain)
    for name, cfg in (('preheat', preheat), ('off', PreheatConfig(enabled=False))):
        runs = [sine_amplitude_ratio(fish, fish_steady_sensing, cfg, f, amplitude)
                for f in freqs]
        ratio = np.array([r for r, _ in runs])
        ratios[name] = ratio
        # the cooling bound at the hottest the wires got near the band's end (0.55-0.65 Hz)
        floor = (cfg.floor_fraction * cfg.reference_current if cfg.enabled
                 else LoopConfig.from_description(fish, load_calibration=False).sensing_current)
        rise = floor_temperature_rise(floor, FISH_REST_RESISTANCE,
                                      material['convection_coefficient'],
                                      wire.diameter, wire.length * wire.strands)
        peak = max(p for f, (_, p) in zip(freqs, runs) if f >= 0.55)
        bound[name] = (cooling_limited_frequency(peak, material['martensite_start'],
                                                 fish.block('physics')['ambient_temperature'],
                                                 tau, rise), peak, rise)
        below = np.flatnonzero(ratio < half)
        above = np.flatnonzero(ratio >= half)
        assert below.size and below[0] > 0 and above[-1] < freqs.size - 1, (name, ratio)
        k, m = int(below[0]), int(above[-1])
        first[name] = float(np.interp(half, ratio[[k, k - 1]], freqs[[k, k - 1]]))
        upper[name] = float(np.interp(half, ratio[[m + 1, m]], freqs[[m + 1, m]]))
        print(f'amplitude ratio ({name}):', dict(zip(freqs.tolist(), np.round(ratio, 3).tolist())))
    print('-3 dB bandwidth, first crossing [Hz]:', first,
          'ratio', first['preheat'] / first['off'])
    print('upper edge of the band [Hz]:', upper, 'ratio', upper['preheat'] / upper['off'])
    print('cooling bound [Hz] (peak K, floor rise K):', bound)
    # measured (seed 3): with pre-heating 0.96 (0.35 Hz) .. 0.74, 0.65 (0.5 Hz), 0.80, 0.70
    # (0.6 Hz), 0.53; without 1.13 .. 0.89, 0.61 (0.5 Hz), 0.56, 0.25 (0.6 Hz), 0.02. First
    # crossing 0.469 / 0.483 Hz (ratio 0.97); upper edge 0.595 / 0.483 Hz (ratio 1.23). The
    # dip at 0.5 Hz with pre-heating: the antagonist relaxes just as the lead target turns,
    # and one half period in two is lost
    assert 0.42 < first['preheat'] < 0.53 and 0.42 < first['off'] < 0.53
    assert first['preheat'] / first['off'] > 0.9
    assert upper['preheat'] / upper['off'] > 1.15
    at_06 = int(np.flatnonzero(np.isclose(freqs, 0.6))[0])
    assert ratios['preheat'][at_06] > 2.0 * ratios['off'][at_06]
    # the cooling limit (preheat.cooling_limited_frequency at the wires' own peak temperature,
    # M_s unstressed): measured 0.573 Hz from 343.7 K with the 1.5 K floor, 0.599 Hz from
    # 343.9 K without. Pre-heated, the band ends at it (0.596 Hz: 4 % past it, the
    # antagonist's pull raises M_s by sigma/C_M); without pre-heating 20 % short of it
    assert abs(upper['preheat'] / bound['preheat'][0] - 1.0) < 0.1, (upper, bound)
    assert upper['off'] < 0.9 * bound['off'][0], (upper, bound)


# tendril, feed-forward ----------------------------------------------------------------------
@pytest.mark.timeout(60)
@pytest.mark.parametrize('trial', ['a', 'c', 'f'])
def test_tendril_table1_trials_give_the_model_shapes_on_the_simulator(trial):
    robot = load_robot('atbr_tendril')
    loop = ControlLoop(robot)
    sched = loop.set_activation_times(preset_times(trial))
    sim = RobotSim(robot)
    dt = 0.1
    end = sched[-1].start + sched[-1].duration + 20.0
    t = 0.0
    nan = np.full(15, np.nan)
    while t < end:
        out = loop.update(nan, np.zeros(15), dt, t)
        assert np.count_nonzero(out.currents) <= robot.max_channels_on
        sim.step(out.currents, dt)
        t += dt
    assert not loop.busy
    for got, want in zip(sim.truth().arcs, loop.predicted_arcs()):
        assert math.degrees(got.kappa * got.length) == pytest.approx(
            math.degrees(want.kappa * want.length), abs=1.0)
        if want.kappa * want.length > math.radians(2.0):
            assert math.cos(got.phi - want.phi) > math.cos(math.radians(3.0))


def test_tendril_section_setpoint_schedules_the_inverse_times():
    robot = load_robot('atbr_tendril')
    loop = ControlLoop(robot)
    res = loop.set_section_setpoint('s2', 6.0, math.radians(30.0))
    assert not res.clamped
    assert res.values == pytest.approx((6.0, math.radians(30.0)), rel=1e-6)
    again = loop.set_section_setpoint('s2', 1.0, math.radians(30.0))    # would need lengthening
    assert again.clamped and 'one-way' in again.message.replace('only shorten', 'one-way')
    with pytest.raises(SetpointError, match='feed-forward'):
        loop.set_wire_setpoint('s1_z1', 0.5)


def test_preheat_switch_turns_the_floor_off(fish, fish_sensing):
    cfg = LoopConfig.from_description(fish, sensing=fish_sensing,
                                      preheat=PreheatConfig(enabled=False))
    loop = ControlLoop(fish, cfg)
    loop.set_section_setpoint('s1', 2.0)
    out = loop.update(np.full(6, 12.5), np.full(6, 0.05), DT, 0.0)
    assert out.currents[1] == pytest.approx(cfg.sensing_current)   # no floor, only sensing


# Goergen, three wires -------------------------------------------------------------------------
def goergen_circle(delay: bool, seed: int = 7, hold: float = 3.0, start: float = 2.0,
                   seconds: float = 20.0):
    """Bending 15 deg (central angle) held at φ = 0 for ``hold`` [s], then the direction turns
    at 0.05 Hz; measured over ``seconds`` (20 s: the whole circle, every wire through pulling
    and passive) after ``start`` [s] of turning (the wire that takes over from the hold needs
    ~1 s to heat into its transformation). With ``delay`` every command reaches the simulator
    one sample late (the node runs the loop on the driver's samples, a command takes effect at
    the next one). Returns the RMS error of the true bending vector over the circle [deg], the
    same including the start, the largest true wire strain [1] from the start of turning and
    the mean cos of the true minus the target direction where bent beyond 5 deg."""
    robot = load_robot('goergen_3wire')
    loop = ControlLoop(robot)
    sim = RobotSim(robot, seed=seed)
    length = robot.sections[0].length
    alpha = math.radians(15.0)
    limits = [w.max_current for w in robot.wires]
    errs, strain_max, cos_dir = [], 0.0, []
    pending = np.zeros(3)
    for k in range(int(round((hold + start + seconds) / DT))):
        t = k * DT - hold
        phi = 2 * math.pi * 0.05 * max(t, 0.0)
        if k % 5 == 0:
            loop.set_section_setpoint('s1', alpha / length, phi)
        m = sim.measure()
        out = loop.update(m.resistance, m.current, DT, sim.time)
        assert np.all(out.currents <= limits)
        command, pending = (pending, out.currents.copy()) if delay else (out.currents, None)
        sim.step(command, DT)
        truth = sim.truth()
        if t >= 0.0:
            a = truth.arcs[0]
            theta = a.kappa * length
            errs.append(math.hypot(theta * math.cos(a.phi) - alpha * math.cos(phi),
                                   theta * math.sin(a.phi) - alpha * math.sin(phi)))
            strain_max = max(strain_max, float(truth.strain.max()))
            if theta > math.radians(5.0):
                cos_dir.append(math.cos(a.phi - phi))
    errs = np.degrees(errs)
    rms = float(np.sqrt(np.mean(np.square(errs[int(round(start / DT)):]))))
    rms_all = float(np.sqrt(np.mean(np.square(errs))))
    return rms, rms_all, strain_max, float(np.mean(cos_dir))


@pytest.mark.timeout(120)
@pytest.mark.parametrize('delay', [False, True], ids=['direct', 'one_sample_delay'])
def test_goergen_tip_circle(delay):
    """The tip circle of issue #5 (RMS < 1 deg, no wire beyond ε_T = 4 %) with the shipped
    calibration and control block, the command applied at once and one sample late.
    Measured (seed 7, direct / delayed): RMS 0.72 / 0.76 deg over the whole circle after 2 s
    of turning (0.76 / 0.81 deg counting those 2 s), max true strain 3.22 / 3.24 %, direction
    cos 0.999; before the wires starting to pull started from the onset current: 0.94 / 0.79
    deg (1.12 / 1.04), seeds 8-13 0.71-0.87 deg, strain <= 3.28 %. Before the 'thermal'
    self-sensing map (a table in R and I) and this control block: 4.3 deg over 8 s from
    t = 2 s, 4.07 % (the table read a cooling wire 0.2-0.3 % long; the 50 mA floor's noise and
    a passive wire's slack fired 0.5 A activation pulses into passive wires)."""
    rms, rms_all, strain_max, cos_dir = goergen_circle(delay)
    print(f'Goergen circle (delay {delay}): RMS bending error {rms:.2f} deg ({rms_all:.2f} with '
          f'the start), max true strain {strain_max:.4f}, direction cos {cos_dir:.3f}')
    assert rms < 1.0
    assert strain_max < 0.035                                 # eps_T 0.04 (Goergen §3.4)
    assert cos_dir > 0.99                                     # direction followed


def goergen_demo_circle(delay: bool, seed: int) -> float:
    """``make demo``'s circle (sma_bringup's ``circle`` scenario): from straight, the central
    angle ramped to 15° at φ = 0 over 2 s, then one turn at 0.05 Hz, a setpoint every 60 ms; the
    RMS [deg] of the true bending-vector error over the whole run (ramp and hand-overs
    included), the command one sample late with ``delay``."""
    robot = load_robot('goergen_3wire')
    loop = ControlLoop(robot)
    sim = RobotSim(robot, seed=seed)
    length = robot.sections[0].length
    alpha = math.radians(15.0)
    pending = np.zeros(3)
    errs = []
    for k in range(int(round(22.0 / DT))):
        t = k * DT
        bend = alpha * min(t / 2.0, 1.0)
        phi = 2 * math.pi * 0.05 * max(t - 2.0, 0.0)
        if k % 3 == 0:
            loop.set_section_setpoint('s1', bend / length, phi)
        m = sim.measure()
        out = loop.update(m.resistance, m.current, DT, sim.time)
        command, pending = (pending, out.currents.copy()) if delay else (out.currents, None)
        sim.step(command, DT)
        a = sim.truth().arcs[0]
        theta = a.kappa * length
        errs.append(math.hypot(theta * math.cos(a.phi) - bend * math.cos(phi),
                               theta * math.sin(a.phi) - bend * math.sin(phi)))
    return math.degrees(float(np.sqrt(np.mean(np.square(errs)))))


@pytest.mark.timeout(120)
@pytest.mark.parametrize('delay', [False, True], ids=['direct', 'one_sample_delay'])
def test_goergen_wires_start_pulling_from_the_onset_current(delay):
    """A wire that starts to pull (the ramp from straight, every hand-over of the circle) starts
    from the onset current and, below its transformation, heats at the pulse current
    (``onset_boost``): the demo's circle from straight is tracked within 1.25° RMS. Measured
    (seeds 7 and 8): 0.88 / 0.88° direct, 1.08 / 1.12° one sample late; before, the PID
    integrated from the floor across the dead zone on a small strain error (the bending
    direction held ~1 s at each hand-over): 1.54 / 1.54° and 1.41 / 1.60°."""
    rms = [goergen_demo_circle(delay, seed) for seed in (7, 8)]
    print(f'Goergen demo circle (delay {delay}): RMS {rms[0]:.2f} / {rms[1]:.2f} deg')
    assert max(rms) < 1.25, rms


@pytest.mark.timeout(60)
@pytest.mark.parametrize('phi', [math.pi, 4.0], ids=['between_w2_w3', 'near_w3'])
def test_goergen_held_bend_does_not_cycle_with_one_sample_of_command_delay(phi):
    """A 15 deg bend held for 10 s, every command applied one sample late: over the last 4 s
    the true bending vector stays put (no limit cycle of the two pulling wires, which with
    Ti = 0.25 s traded the contraction cap and swung φ by ±10 deg: spread 2.0 deg) and near its
    target. Measured: spread 0.00 / 0.00 deg, error 0.76 / 0.93 deg (φ = π / 4.0, seed 3)."""
    robot = load_robot('goergen_3wire')
    length = robot.sections[0].length
    loop = ControlLoop(robot)
    sim = RobotSim(robot, seed=3)
    alpha = math.radians(15.0)
    loop.set_section_setpoint('s1', alpha / length, phi)
    pending = np.zeros(3)
    tip = []
    for _ in range(int(round(10.0 / DT))):
        m = sim.measure()
        out = loop.update(m.resistance, m.current, DT, sim.time)
        command, pending = pending, out.currents.copy()
        sim.step(command, DT)
        a = sim.truth().arcs[0]
        tip.append((a.kappa * length * math.cos(a.phi), a.kappa * length * math.sin(a.phi)))
    tip = np.degrees(np.array(tip[-int(round(4.0 / DT)):]))
    target = np.degrees([alpha * math.cos(phi), alpha * math.sin(phi)])
    spread = float(np.linalg.norm(tip.std(axis=0)))
    error = float(np.linalg.norm(tip.mean(axis=0) - target))
    print(f'held bend phi {phi:.2f}: spread {spread:.2f} deg, error {error:.2f} deg')
    assert spread < 0.5
    assert error < 1.5


def test_goergen_setpoint_lead_pulls_ahead_along_the_setpoint_rate():
    """Two setpoints 0.1 s apart turning the bend towards w2: with ``setpoint_lead`` the wire
    whose target falls (w2) is driven harder than without, the one whose target rises (w1)
    less; the lead lapses without new setpoints (after twice the interval both loops, fed
    the same readings, act on the same targets again: equal proportional terms)."""
    robot = load_robot('goergen_3wire')
    length = robot.sections[0].length
    loops = {lead: ControlLoop(robot, LoopConfig.from_description(robot, setpoint_lead=lead))
             for lead in (0.0, 0.2)}
    r = np.array([6.84, 6.86, 6.87])
    i = np.full(3, 0.3)
    out = {}
    for lead, loop in loops.items():
        loop.update(r, i, DT, 0.0)
        loop.set_section_setpoint('s1', math.radians(15.0) / length, 0.0)
        for k in range(1, 6):
            loop.update(r, i, DT, k * DT)
        loop.set_section_setpoint('s1', math.radians(15.0) / length, 0.3)
        out[lead] = [loop.update(r, i, DT, (6 + k) * DT) for k in range(20)]
    first = {lead: o[0].state for lead, o in out.items()}
    assert first[0.2].p[1] > first[0.0].p[1] + 1e-3        # w2 (target falling): more
    assert first[0.2].p[0] < first[0.0].p[0] - 1e-3        # w1 (target rising): less
    last = {lead: o[-1].state for lead, o in out.items()}
    np.testing.assert_allclose(last[0.2].p, last[0.0].p, atol=1e-9)


def test_run_time_changes_apply_to_every_wire(fish):
    loop = ControlLoop(fish, LoopConfig.from_description(fish, load_calibration=False))
    loop.set_gains(3.0, 0.7, 0.05)
    assert all(p.config.kp == 3.0 and p.config.ti == 0.7 for p in (d.strain for d in loop._drives))
    loop.set_gains(0.5, 0.3, 0.0, pair=True)
    assert loop.config.pair_pid.kp == 0.5
    loop.set_current_limit(0.3)
    loop.set_section_setpoint('s1', 5.0)
    out = loop.update(np.full(6, 12.5), np.full(6, 0.05), DT, 0.0)      # activation pulse
    assert out.currents.max() <= 0.3
    with pytest.raises(ValueError, match='-1'):
        loop.set_current_limit(-1.0)
    loop.set_preheat(PreheatConfig(enabled=False))
    assert loop.config.preheat.floor == 0.0


def test_resistance_pid_gains_and_contraction_cap(fish):
    loop = ControlLoop(fish, LoopConfig.from_description(fish, load_calibration=False))
    assert loop.config.resistance_pid.kp == 0.4                     # the fish's YAML block
    loop.set_gains(0.3, 1.2, 0.0, resistance=True)
    pids = [d.resistance for d in loop._drives]
    assert all(p.config.kp == 0.3 and p.config.ti == 1.2 for p in pids)
    # a target far below reach never drives the wire beyond contraction_current (0.34 A)
    loop.set_wire_setpoint('s1_left', 11.0)
    for k in range(100):
        out = loop.update(np.full(6, 12.0), np.full(6, 0.3), DT, k * DT)
    assert out.currents[0] == pytest.approx(0.34)
    with pytest.raises(ValueError, match='-0.1'):
        LoopConfig.from_description(fish, load_calibration=False, contraction_current=-0.1)


def test_steady_bending_map_matches_an_independent_staircase(fish_steady_sensing):
    """The staircase map against the steady states of a separate quasi-static sweep of the
    simulator (heating: 0.27 A -> 12.419 Ω, 13.5 deg; 0.28 A -> 12.257 Ω, 26.6 deg; cooling:
    0.21 A -> 12.126 Ω, 34.6 deg): within 1 deg of the central angle; monotone."""
    m = fish_steady_sensing.bending_maps['s1_left']
    got = np.degrees(m.value(np.array([12.419, 12.257, 12.126])))
    np.testing.assert_allclose(got, [13.5, 26.6, 34.6], atol=1.0)
    grid = np.degrees(m.value(np.linspace(11.7, 12.5, 200)))
    assert np.all(np.diff(grid) <= 1e-12)


def test_goergen_thermal_map_is_geometric_when_cold_and_corrects_a_hot_wire():
    """The shipped 'thermal' calibration: R = R_rest·((1 + ε)/(1 + ε_pre))²·(1 + c(h)), so a cold
    wire stretched from its 2.1 % prestrain to 3.0 % (R scaled by (1.030/1.021)²) reads 3.0 %
    at 50 mA (the geometry of ``passive_geometry`` against the calibrated rest resistance); a
    hot wire (heat state h from I²R through the thermal time constant) reads shorter than the
    uncorrected geometry by c(h)."""
    robot = load_robot('goergen_3wire')
    loop = ControlLoop(robot)
    assert loop.config.preheat.floor > loop.config.passive_current   # thermal map under control
    maps = loop.config.sensing.maps
    assert all(maps[w].kind == 'thermal' for w in robot.wire_ids)
    r0 = np.array([maps[w].r_ref for w in robot.wire_ids])
    np.testing.assert_allclose(r0, 6.8546, atol=0.005)      # the simulator's wire, straight
    i = np.full(3, 0.05)
    stretched = r0.copy()
    stretched[2] = r0[2] * (1.030 / 1.021) ** 2
    for k in range(40):
        out = loop.update(stretched, i, DT, k * DT)
    assert out.strains[2] == pytest.approx(0.030, abs=5e-5)
    assert out.strains[0] == pytest.approx(0.021, abs=5e-5)
    # 0.4 A for 8 s (> 7 time constants): h -> I²R, and the correction c(h) (the austenite's
    # resistivity rise, 0.4-0.6 % at 1.1 W) lowers the strain read from the same R
    assert 0.3 < maps['w1'].time_constant < 1.5                # s, the wire's thermal lag
    hot_i = np.array([0.4, 0.05, 0.05])
    for k in range(400):
        hot = loop.update(r0, hot_i, DT, 1.0 + k * DT)
    m = maps['w1']
    assert WireMap.from_dict('w1', m.to_dict()) == m                 # the YAML round trip
    # the record-wise heat state (the calibration's) is the first-order step response
    t = DT * np.arange(1, 401)
    np.testing.assert_allclose(heat_state(np.full(400, r0[0]), np.full(400, 0.4), DT,
                                          m.time_constant),
                               0.16 * r0[0] * -np.expm1(-t / m.time_constant), rtol=1e-9)
    rise = float(np.interp(0.16 * r0[0], m.heat_knots, m.coefficients))
    assert 0.002 < rise < 0.008
    assert hot.strains[0] == pytest.approx(1.021 / math.sqrt(1.0 + rise) - 1.0, abs=1e-4)


@pytest.mark.parametrize('robot, law', [('fish_3segment', 'thermal'),
                                        ('fish_3segment', 'resistance_pid'),
                                        ('goergen_3wire', 'spatial')])
def test_held_zero_target_leaves_every_wire_at_the_floor(robot, law):
    """Mechanism of the straight target, every section law: bent to κℓ 15°, then a held zero
    target; from 0.5 s after it on every command is the pre-heat floor (a zero crossing of a
    moving setpoint is no held zero: ``test_swim_pattern_is_tracked``), and from 2 s after it
    the truth is straight within 1.5°. Before, the fish's resistance PID kept 0.16 A on its
    pulling wire and the Goergen section two wires at ~0.3 A against each other."""
    d = load_robot(robot)
    over = {'thermal_pair': None} if law == 'resistance_pid' else {}
    loop = ControlLoop(d, LoopConfig.from_description(d, **over))
    sim = RobotSim(d, seed=4)
    sec, dt = d.sections[0], 0.005
    floor = loop.config.preheat.floor
    late_currents, late_bend = [], []
    for k in range(int(8.0 / dt)):
        t = k * dt
        loop.set_section_setpoint(sec.id, (math.radians(15.0) if t < 4.0 else 0.0) / sec.length,
                                  0.3)
        m = sim.measure()
        out = loop.update(m.resistance, m.current, dt, sim.time)
        sim.step(out.currents, dt)
        if t >= 4.5:
            idx = [j for j, w in enumerate(d.wires) if w.section == sec.id]
            late_currents.append(out.currents[idx])
        if t >= 6.0:                 # the wires cooled back through their hysteresis
            arc = sim.truth().arcs[0]
            late_bend.append(abs(arc.kappa) * arc.length)
    assert np.max(late_currents) == pytest.approx(floor, abs=1e-12), np.max(late_currents)
    assert math.degrees(max(late_bend)) < 1.5, math.degrees(max(late_bend))
