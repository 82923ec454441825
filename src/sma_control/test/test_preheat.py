"""Tests of the fish paper's pre-heating (§3.2, Fig. 9)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sma_control.errors import ControlConfigError
from sma_control.preheat import (PreheatConfig, WirePreheater, cooling_limited_frequency,
                                 floor_temperature_rise)
from sma_control.types import WireMode

DT = 0.01


def run(pre: WirePreheater, active: list[bool], target: float) -> list[tuple[float, WireMode]]:
    return [pre.update(a, target, DT) for a in active]


def test_paper_numbers_floor_pulse_ramp():
    cfg = PreheatConfig()
    assert cfg.floor == pytest.approx(0.05)                    # 10 % of 500 mA
    pre = WirePreheater(cfg, max_current=0.6)
    out = run(pre, [False] * 5 + [True] * 60, target=0.6)
    assert all(c == pytest.approx(0.05) and m is WireMode.FLOOR for c, m in out[:5])
    pulse = [c for c, m in out if m is WireMode.PULSE]
    assert len(pulse) == 15 and all(c == 0.5 for c in pulse)   # 150 ms at 500 mA
    ramp = [c for c, m in out if m is WireMode.RAMP]
    assert len(ramp) == 20                                      # 0.2 s
    assert ramp[0] == pytest.approx(0.1 * 0.6)       # 10 % of target (above floor)
    assert all(b > a for a, b in zip(ramp, ramp[1:]))
    assert out[-1] == (pytest.approx(0.6), WireMode.ACTIVE)


def test_floor_is_kept_while_active_and_pulse_repeats_on_reactivation():
    pre = WirePreheater(PreheatConfig(ramp_time=0.0), max_current=0.6)
    out = run(pre, [True] * 30, target=0.0)
    assert out[-1][0] == pytest.approx(0.05)                   # never below the floor
    out = run(pre, [False, True], target=0.2)
    assert out[1] == (0.5, WireMode.PULSE)


def test_disabled_passes_the_pid_output_through():
    pre = WirePreheater(PreheatConfig(enabled=False), max_current=0.6)
    assert pre.update(False, 0.3, DT) == (0.0, WireMode.IDLE)
    assert pre.update(True, 0.3, DT) == (0.3, WireMode.ACTIVE)
    assert pre.update(True, 0.9, DT)[0] == 0.6                # clipped to the hard limit


def test_idle_section_gets_no_floor():
    pre = WirePreheater(PreheatConfig(), max_current=0.6)
    assert pre.update(False, 0.0, DT, in_use=False) == (0.0, WireMode.IDLE)


def test_bad_numbers_and_unknown_keys_are_rejected():
    with pytest.raises(ControlConfigError, match='floor_fraction'):
        PreheatConfig(floor_fraction=1.5)
    with pytest.raises(ControlConfigError, match='pulse_ms'):
        PreheatConfig.from_mapping({'pulse_ms': 150})


def test_floor_temperature_rise_is_the_simulated_wires():
    """fish_3segment: a wire held at the 50 mA floor in the simulator warms by what the energy
    balance gives from its measured resistance (two strands of 87 mm, 150 µm, h 250)."""
    from sma_description import load_robot
    from sma_sim_hw.robot_sim import RobotSim
    fish = load_robot('fish_3segment')
    sim = RobotSim(fish, seed=1)
    currents = np.zeros(len(fish.wires))
    currents[0] = 0.05
    for _ in range(10000):
        sim.step(currents, 0.001)
    measured = float(sim.truth().temperature[0]) - fish.block('physics')['ambient_temperature']
    wire, material = fish.wires[0], fish.block('material')
    r = float(sim.measure().resistance[0])
    rise = floor_temperature_rise(0.05, r, material['convection_coefficient'], wire.diameter,
                                  wire.length * wire.strands)
    assert rise == pytest.approx(measured, rel=0.05), (rise, measured)
    assert 1.3 < rise < 1.7


def test_cooling_limited_frequency_is_half_a_period_of_passive_cooling():
    """Against an independent integration of τ dT/dt = T_∞ − T from the peak to M_s."""
    from scipy.integrate import solve_ivp
    tau, peak, m_s, ambient, rise = 0.757, 341.15, 310.15, 293.15, 1.5

    def at_ms(t, y):
        return y[0] - m_s
    at_ms.terminal = True
    sol = solve_ivp(lambda t, y: [(ambient + rise - y[0]) / tau], (0.0, 10.0), [peak],
                    events=at_ms, rtol=1e-10, atol=1e-10)
    t_cool = float(sol.t_events[0][0])
    f = cooling_limited_frequency(peak, m_s, ambient, tau, rise)
    assert f == pytest.approx(1.0 / (2.0 * t_cool), rel=1e-6)
    assert f < cooling_limited_frequency(peak, m_s, ambient, tau)      # the floor lowers it
    assert cooling_limited_frequency(m_s - 1.0, m_s, ambient, tau) == math.inf
    assert cooling_limited_frequency(peak, m_s, ambient, tau, m_s - ambient) == 0.0


def test_floor_temperature_rise_refuses_a_wire_without_surface():
    with pytest.raises(ControlConfigError, match='diameter'):
        floor_temperature_rise(0.05, 12.5, 250.0, 0.0, 0.174)
