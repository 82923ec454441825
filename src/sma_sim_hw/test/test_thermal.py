"""Heat balance of the wires: exact step, energy conservation against an independent integral."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from sma_description import load_robot
from sma_sim_hw.robot_sim import RobotSim
from sma_sim_hw.thermal import thermal_step


def test_step_is_the_exact_solution_of_the_linear_ode():
    t1, convected = thermal_step(300.0, 0.5, 0.02, 0.01, 293.15, 0.3)
    expected = 293.15 + 25.0 + (300.0 - 293.15 - 25.0) * np.exp(-0.3 * 2.0)
    assert t1 == pytest.approx(expected, rel=1e-14)
    # energy: P dt = m c dT + convected
    assert 0.5 * 0.3 == pytest.approx(0.01 * (t1 - 300.0) + convected, rel=1e-12)


@settings(max_examples=10, deadline=None)
@given(robot=st.sampled_from(['goergen_3wire', 'fish_3segment']), level=st.floats(0.05, 1.0),
       dt=st.floats(1e-3, 5e-3), seconds=st.floats(0.2, 2.0))
def test_energy_balance_within_one_percent(robot, level, dt, seconds):
    d = load_robot(robot)
    sim = RobotSim(d)
    wires = sim._wires
    cur = np.zeros(len(d.wires))
    cur[0] = level * d.wires[0].max_current
    t0 = sim.truth().temperature.copy()
    joule = np.zeros_like(t0)
    convected = np.zeros_like(t0)
    temp_prev = t0
    for _ in range(int(seconds / dt)):
        r = sim.truth().resistance            # the resistance the step heats with
        sim.step(cur, dt)
        temp = sim.truth().temperature
        joule += cur ** 2 * r * dt
        # trapezoid rule on the truth trajectory, independent of the exact step
        convected += (np.array(wires.conductance) * 0.5
                      * (temp_prev + temp - 2 * wires.ambient) * dt)
        temp_prev = temp
    stored = np.array(wires.heat_capacity) * (sim.truth().temperature - t0)
    assert stored[0] > 0.0
    assert joule[0] - convected[0] == pytest.approx(stored[0], rel=0.01)
    np.testing.assert_allclose(stored[1:], 0.0, atol=1e-12)
