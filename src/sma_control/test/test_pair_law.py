"""The thermal pair law (sma_control.pair_law): observer, inversion, corrections, margins."""

import math

import numpy as np
import pytest

from sma_control.errors import ControlConfigError
from sma_control.link_delay import LinkDelay
from sma_control.pair_law import (GAIN_STEP, SteadyTable, ThermalPairConfig, ThermalPairLaw,
                                  observer_margins, trim_margins, wire_time_constant)
from sma_description import load_robot
from sma_sim_hw.robot_sim import RobotSim

R = 12.0                     # Ω, a wire's resistance in these tests
TAU = 0.75                   # s


def table(p0: float = 0.6, p1: float = 1.2, reach: float = 1.0) -> SteadyTable:
    """Steady power rising linearly from p0 to p1 [W] over 0..reach [rad] at R."""
    theta = np.linspace(0.0, reach, 11)
    power = p0 + (p1 - p0) * theta / reach
    return SteadyTable(theta, np.sqrt(power / R), np.full(theta.size, R))


def law(**cfg) -> ThermalPairLaw:
    heat, cool = table(), table(0.3, 0.9)
    config = ThermalPairConfig(time_constant=TAU, **cfg)
    return ThermalPairLaw(config, (heat, heat), (cool, cool), floor=0.05, limits=(0.6, 0.6),
                          hold_limit=0.4)


def test_wire_time_constant_is_the_simulators_step_response():
    """τ = ρ c d / (4 h (1 + ε_pre)) from the fish's material block, against the 63 % time
    of the simulated wire's temperature after a current step below the transformation."""
    fish = load_robot('fish_3segment')
    m = fish.block('material')
    w = fish.wires[0]
    tau = wire_time_constant(m['density'], m['specific_heat'], w.diameter,
                             m['convection_coefficient'], w.prestrain)
    assert tau == pytest.approx(6450.0 * 837.0 * 150e-6 / (4 * 250.0 * 1.07), rel=1e-12)
    sim = RobotSim(fish, seed=1)
    u = np.full(len(fish.wire_ids), 0.05)
    for _ in range(3000):
        sim.step(u, 0.001)
    t0 = sim.truth().temperature[0]
    u[0] = 0.2
    temps = []
    for _ in range(5000):
        sim.step(u, 0.001)
        temps.append(sim.truth().temperature[0])
    temps = np.array(temps)
    k = int(np.argmax(temps - t0 > (1 - math.exp(-1)) * (temps[-1] - t0)))
    assert (k + 1) * 0.001 == pytest.approx(tau, rel=0.03)
    assert ThermalPairConfig.from_description(fish, {}).time_constant == pytest.approx(tau)


def test_observer_is_the_first_order_energy_balance():
    lw = law()
    lw.start((0.0, 0.0), (R, R))
    for _ in range(300):
        lw.observe((0.3, 0.05), 0.005)
    t = 300 * 0.005
    assert lw.state[0] == pytest.approx(0.09 * R * (1 - math.exp(-t / TAU)), rel=1e-9)
    assert lw.state[1] == pytest.approx(0.0025 * R * (1 - math.exp(-t / TAU)), rel=1e-9)


def _first_order(currents: list[tuple[float, float]], dt: float) -> list[float]:
    """An independent heat balance of the + wire: τ dP/dt = I²R − P, exact per step."""
    p, out = 0.0, []
    for c, _ in currents:
        p += (c * c * R - p) * (1.0 - math.exp(-dt / TAU))
        out.append(p)
    return out


def test_measured_currents_on_an_ideal_link_leave_the_prediction_unchanged():
    """Every sample's measured current is the last command: the lag found is 0 and the
    state is the commanded prediction's, to rounding."""
    lw, ref, link = law(), law(), LinkDelay(1)
    for lw_ in (lw, ref):
        lw_.start((0.0, 0.0), (R, R))
    rng = np.random.default_rng(1)
    last = (0.0, 0.0)
    for _ in range(400):
        lw.measure(last, 0.005, link.measure(last, 0.005)[0])
        assert lw.state == pytest.approx(ref.state, rel=1e-12, abs=1e-15)
        last = (float(rng.uniform(0.05, 0.5)), 0.05)
        link.command(last)
        lw.observe(last, 0.005)
        ref.observe(last, 0.005)
    assert link.lags == [0]


@pytest.mark.parametrize('delay', [3, 10, 24])
def test_a_link_delay_is_recognised_and_the_state_stays_ahead_of_it(delay):
    """Commands reach the wire ``delay`` samples late: the observer finds that lag, and its
    state is the prediction of the commands (not the late measured heat), so the law sees
    no delay inside its loop."""
    lw, ref, link = law(), law(), LinkDelay(1)
    for lw_ in (lw, ref):
        lw_.start((0.0, 0.0), (R, R))
    rng = np.random.default_rng(2)
    sent: list[tuple[float, float]] = [(0.0, 0.0)] * (delay + 1)
    for k in range(700):
        lw.measure(sent[-1 - delay], 0.005, link.measure(sent[-1 - delay], 0.005)[0])
        if k > 200:
            assert link.lags == [delay]
        if k > 400:      # the correction of the first, unrecognised samples has decayed
            assert lw.state[0] == pytest.approx(ref.state[0], rel=1e-6)
        cmd = (float(rng.uniform(0.05, 0.5)) if k % 20 == 0 else sent[-1][0], 0.05)
        sent.append(cmd)
        link.command(cmd)
        lw.observe(cmd, 0.005)
        ref.observe(cmd, 0.005)


def test_currents_lost_on_a_bursty_link_enter_the_state_from_the_measurement():
    """A link that delivers commands in bursts of four, 6 samples late (the last of a burst
    wins, three never flow), and commands alternating 0.45 / 0.1 A: only the 0.1 A ones flow.
    The commanded prediction alone holds ~20 times the heat of the wire; the observer's state
    is the heat of the currents that flowed (an independent first-order balance) within 1 %."""
    lw, ref, link = law(), law(), LinkDelay(1)
    for lw_ in (lw, ref):
        lw_.start((0.0, 0.0), (R, R))
    dt, delay = 0.005, 6
    sent: list[tuple[float, float]] = []
    flowing = (0.0, 0.0)
    applied: list[tuple[float, float]] = []
    states = []
    for k in range(1200):
        if len(sent) > delay and k % 4 == 0:
            flowing = sent[-1 - delay]            # the burst's last command
        applied.append(flowing)
        lw.measure(flowing, dt, link.measure(flowing, dt)[0])
        states.append(lw.state[0])
        cmd = (0.45 if k % 2 == 0 else 0.1, 0.05)
        sent.append(cmd)
        link.command(cmd)
        lw.observe(cmd, dt)
        ref.observe(cmd, dt)
    heat = _first_order(applied, dt)[-1]
    assert heat == pytest.approx(0.01 * R, rel=1e-3)
    assert ref.state[0] > 10.0 * heat                  # the prediction alone: far off
    # the prediction over the lag adds the alternating commands' ripple (±7 %), no offset
    assert np.mean(states[-200:]) == pytest.approx(heat, rel=0.01)
    assert np.max(np.abs(np.array(states[-200:]) - heat)) < 0.1 * heat


def test_inversion_moves_the_model_state_with_the_response_time():
    """On a plant that is the model (first order, τ), the commanded current moves the state
    to its target with τ_r instead of τ (unsaturated), then holds the steady current."""
    lw = law(trim_bandwidth=0.0, response_time=0.2)
    target = 0.5
    p_t = table().power(target)
    p = 0.9 * p_t                      # a wire near its target: no saturation
    lw.start((math.sqrt(p / R), 0.0), (R, R))
    dt = 0.001
    trace = []
    for _ in range(2000):
        i, _, _ = lw.command(+1, target, math.nan, dt)
        p += (i * i * R - p) * -math.expm1(-dt / TAU)
        lw.observe((i, 0.05), dt)
        trace.append(p)
    k = int(round(0.2 / dt)) - 1
    assert (trace[k] - 0.9 * p_t) / (0.1 * p_t) == pytest.approx(1 - math.exp(-1), abs=0.01)
    assert trace[-1] == pytest.approx(p_t, rel=1e-4)
    assert i == pytest.approx(math.sqrt(p_t / R), rel=1e-4)


def test_a_step_uses_the_hold_response_time_and_a_moving_target_the_response_time():
    """A target changed after being held (a step) moves the model state with
    ``hold_response_time``; one changed again within 0.1 s of its last change (a moving target,
    setpoints at 50 Hz) with ``response_time``; held again, the step's."""
    lw = law(trim_bandwidth=0.0, response_time=0.1, hold_response_time=0.4)
    hot = table()
    lw.start((math.sqrt(0.8 / R), 0.0), (R, R))

    def expected(target: float, tau_r: float) -> float:
        p_hat = lw.state[0]
        return math.sqrt((p_hat + (hot.power(target) - p_hat) * TAU / tau_r) / R)

    want = expected(0.5, 0.4)
    assert lw.command(+1, 0.5, math.nan, 0.005)[0] == pytest.approx(want, rel=1e-12)
    lw.observe((want, 0.05), 0.005)
    for _ in range(3):                                 # held 20 ms, then moved: tracking
        lw.command(+1, 0.5, math.nan, 0.005)
    want = expected(0.52, 0.1)
    assert lw.command(+1, 0.52, math.nan, 0.005)[0] == pytest.approx(want, rel=1e-12)
    for _ in range(25):                                # held 0.125 s: the step's again
        i = lw.command(+1, 0.52, math.nan, 0.005)[0]
    assert i == pytest.approx(expected(0.52, 0.4), rel=1e-12)


def test_command_is_bounded_by_floor_and_limit():
    lw = law(trim_bandwidth=0.0)
    lw.start((0.0, 0.0), (R, R))
    i, _, _ = lw.command(+1, 0.8, math.nan, 0.005)
    assert i == pytest.approx(0.6)                 # the boost of a cold wire: its limit
    lw.state = [5.0, 5.0]                          # a wire far hotter than its target
    i, _, _ = lw.command(+1, 0.8, math.nan, 0.005)
    assert i == pytest.approx(0.05)                # the floor
    i, p_t, _ = lw.command(+1, 0.0, math.nan, 0.005)
    assert i == pytest.approx(0.05) and math.isnan(p_t)      # straight: floor only


def test_branch_follows_the_direction_of_the_target():
    lw = law(trim_bandwidth=0.0)
    lw.start((0.0, 0.0), (R, R))
    lw.command(+1, 0.5, math.nan, 0.005)
    assert lw.heating_branch
    _, p_t, _ = lw.command(+1, 0.4, math.nan, 0.005)
    assert not lw.heating_branch and p_t == pytest.approx(table(0.3, 0.9).power(0.4))
    lw.command(+1, 0.6, math.nan, 0.005)
    assert lw.heating_branch
    lw.command(+1, 0.3, math.nan, 0.005)
    lw.command(-1, 0.3, math.nan, 0.005)           # a new side starts by heating
    assert lw.heating_branch


def test_catch_holds_the_thermal_state_at_the_crossing():
    """A wire about to cross its target while moving fast: the branch's gain becomes the one
    whose target power is the observer's state (the present temperature is held)."""
    lw = law(catch_lead=0.1)
    target = 0.5
    p_t = table().power(target)
    lw.start((math.sqrt(0.97 * p_t / R), 0.0), (R, R))
    dt = 0.005
    theta = 0.3
    for _ in range(200):
        i, _, gain = lw.command(+1, target, theta, dt)
        lw.observe((i, 0.05), dt)
        theta += 1.0 * dt                          # 1 rad/s towards the target
        if gain != 1.0:
            break
    assert theta < target                          # caught ahead of the crossing
    assert gain * p_t == pytest.approx(lw.state[0], rel=1e-9)


def test_settled_short_of_the_target_learns_the_gain_in_one_step():
    """Settled 0.2 rad short (the model state at its target, the wire not moving): the gain
    jumps towards state / table(sensed bending), by at most GAIN_STEP."""
    lw = law(trim_delay=0.1)
    target = 0.5
    p_t = table().power(target)
    lw.start((math.sqrt(p_t / R), 0.0), (R, R))
    dt = 0.005
    gains = []
    for _ in range(100):
        i, _, gain = lw.command(+1, target, 0.3, dt)
        lw.observe((i, 0.05), dt)
        gains.append(gain)
    first = next(g for g in gains if g != 1.0)
    want = p_t / table().power(0.3)
    assert first == pytest.approx(min(want, 1.0 + GAIN_STEP), rel=1e-6)


def test_trim_margins_against_a_frequency_sweep():
    """Phase and gain margin of ω_t e^(-sT) / (s (τ_r s + 1)) against the loop's frequency
    response evaluated on a dense grid (an independent derivation); and the fish's shipped
    trim keeps >= 45 deg with 50 ms of delay plus its 30 ms sensing filter."""
    for wt, tr, delay in ((2.0, 0.15, 0.08), (5.0, 0.15, 0.0), (1.0, 0.3, 0.2)):
        pm, gm, wc = trim_margins(wt, tr, delay)
        w = np.logspace(-3, 3, 400001)
        loop = wt * np.exp(-1j * w * delay) / (1j * w * (1j * tr * w + 1))
        k = int(np.argmin(np.abs(np.abs(loop) - 1.0)))
        assert wc == pytest.approx(w[k], rel=1e-3)
        assert pm == pytest.approx(180.0 + math.degrees(np.angle(loop[k])), abs=0.05)
        if delay == 0.0:
            assert gm == math.inf        # the phase only tends to -180 deg
            continue
        phase = np.unwrap(np.angle(loop))
        k180 = int(np.argmin(np.abs(phase + math.pi)))
        assert gm == pytest.approx(1.0 / abs(loop[k180]), rel=1e-3)
    fish = load_robot('fish_3segment')
    cfg = ThermalPairConfig.from_description(fish, fish.block('control')['thermal_pair'])
    pm, gm, _ = trim_margins(cfg.trim_bandwidth, cfg.held_response_time, 0.05 + 0.03)
    assert pm >= 45.0 and gm >= 3.0, (pm, gm)


def test_observer_margins_against_the_closed_form():
    """The observer's loop against closed forms: with the lag matched, (k − 1)/(τ s + 1)
    crosses at ω_c = sqrt((k − 1)² − 1)/τ with PM = 180° − atan(ω_c τ) and no −180° crossing;
    with no prediction (lag 0), (k − 1) e^(−sT)/(τ s + 1) has PM = 180° − atan(ω_c τ) − ω_c T
    and its gain margin where atan(ω τ) + ω T = 180°. The fish's shipped law: the lag matched,
    PM >= 45° at 50 ms and no gain limit; half the lag off, still PM >= 45° and GM >= 3."""
    from scipy.optimize import brentq

    tau, tr = 0.757, 0.12
    k = tau / tr
    wc = math.sqrt((k - 1.0) ** 2 - 1.0) / tau
    for delay in (0.005, 0.055, 0.105):
        pm, gm = observer_margins(tau, tr, delay, delay)
        assert pm == pytest.approx(180.0 - math.degrees(math.atan(wc * tau)), abs=0.05)
        assert gm == math.inf
        pm, gm = observer_margins(tau, tr, delay, 0.0)
        assert pm == pytest.approx(180.0 - math.degrees(math.atan(wc * tau) + wc * delay),
                                   abs=0.05)
        w180 = brentq(lambda w: math.atan(w * tau) + w * delay - math.pi, 1e-3, 1e4)
        assert gm == pytest.approx(math.hypot(1.0, w180 * tau) / (k - 1.0), rel=1e-3)
    fish = load_robot('fish_3segment')
    cfg = ThermalPairConfig.from_description(fish, fish.block('control')['thermal_pair'])
    for lag in (0.055, 0.0275, 0.11):
        pm, gm = observer_margins(cfg.time_constant, cfg.held_response_time, 0.055, lag)
        assert pm >= 45.0 and gm >= 3.0, (lag, pm, gm)


@pytest.mark.parametrize('raw, match', [
    ({'response_time': 0.0}, 'response_time'),
    ({'hold_response_time': -0.1}, 'hold_response_time'),
    ({'trim_bandwidth': -1.0}, 'trim_bandwidth'),
    ({'trim_range': [1.2, 2.0]}, 'trim_range'),
    ({'gain': 2.0}, 'unknown keys'),
    ({'time_constant': 'warm'}, 'must be a number'),
])
def test_bad_configuration_is_refused_with_its_name(raw, match):
    fish = load_robot('fish_3segment')
    with pytest.raises(ControlConfigError, match=match):
        ThermalPairConfig.from_description(fish, raw)
