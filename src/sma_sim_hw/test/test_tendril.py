"""ATBR tendril: eq. 4 pitch rate after the lag, one-way hold, collapse limit, Table I shapes."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from sma_description import load_robot
from sma_kinematics.transforms import tip_transform
from sma_sim_hw.robot_sim import RobotSim

DT = 5e-3
# Table I, approximate activation times [s] of trials a-f (zones s1_z1 ... s5_z3)
TABLE_I = {
    'a': {'s2_z3': 5, 's3_z2': 5, 's4_z1': 5, 's5_z1': 5},
    'b': {'s1_z2': 15, 's2_z2': 5, 's4_z3': 5},
    'c': {'s1_z1': 25, 's2_z1': 10, 's3_z1': 5, 's4_z1': 10},
    'd': {'s2_z1': 5, 's3_z1': 5, 's4_z1': 10, 's5_z1': 5},
    'e': {'s1_z2': 10, 's2_z1': 5, 's3_z1': 10, 's3_z2': 10},
    'f': {'s1_z1': 20, 's2_z1': 5, 's3_z2': 10, 's3_z3': 10, 's4_z3': 10, 's5_z2': 5},
}


def activate(sim: RobotSim, zone: str, seconds: float, rest: float = 0.0,
             dt: float = DT) -> list[float]:
    """Heat one zone at the supply current (relay: one at a time); section angle history."""
    k = sim.wire_ids.index(zone)
    sec = int(zone[1]) - 1
    cur = np.zeros(len(sim.wire_ids))
    angles = []
    for i in range(int(round((seconds + rest) / dt))):
        cur[k] = 1.0 if i * dt < seconds else 0.0
        sim.step(cur, dt)
        arc = sim.truth().arcs[sec]
        angles.append(math.degrees(arc.kappa * arc.length))
    return angles


@pytest.mark.parametrize('zone', ['s1_z1', 's4_z2', 's5_z3'])
def test_ten_second_activation_bends_within_the_papers_range_and_holds(zone):
    sim = RobotSim(load_robot('atbr_tendril'))
    angles = np.array(activate(sim, zone, 10.0, rest=10.0))
    heated, after = angles[:int(10.0 / DT)], angles[int(10.0 / DT):]
    assert 5.0 < heated[-1] <= 54.5                          # §IV-B: up to 54.5 deg
    rate = np.max(np.diff(heated)) / DT
    assert rate <= 6.8                                       # §IV-B: up to 6.8 deg/s
    np.testing.assert_allclose(after, heated[-1], atol=1e-9)  # one-way: the shape holds
    # it bends away from the heated zone: phi = psi + pi
    phi = sim.truth().arcs[int(zone[1]) - 1].phi
    psi = math.radians(load_robot('atbr_tendril').wires[sim.wire_ids.index(zone)].angle
                       * 180 / math.pi)
    assert math.cos(phi - psi - math.pi) == pytest.approx(1.0, abs=1e-6)


def test_pitch_falls_at_the_eq4_rate_after_the_shifted_lag():
    d = load_robot('atbr_tendril')
    sim = RobotSim(d)
    k = sim.wire_ids.index('s2_z1')                          # C1 = 1.697, C3 = -16.1
    cur = np.zeros(len(d.wires))
    cur[k] = 1.0
    history = []
    for _ in range(int(3.0 / DT)):
        sim.step(cur, DT)
        history.append(sim._tendril.dp[k])
    history = np.array(history)
    lag = DT * (np.argmax(history < 0.0))
    assert lag == pytest.approx(17.1 - 16.1, abs=2 * DT)     # t0 + C3 = 1.0 s
    rate = (history[-1] - history[-101]) / (100 * DT)
    assert rate == pytest.approx(-0.3573e-3 * 1.697, rel=1e-6)   # eq. 4 [m/(turn s)]


def test_a_line_never_gets_shorter_than_a_collapsed_turn():
    sim = RobotSim(load_robot('atbr_tendril'))
    activate(sim, 's5_z3', 60.0, dt=0.05)
    line = sim._tendril.pitch * (1.0 + sim.truth().strain)
    assert np.min(line) == pytest.approx(0.080 / 21, rel=1e-9)


def test_the_six_table_i_trials_give_distinct_shapes():
    d = load_robot('atbr_tendril')
    tips = {}
    for trial, plan in TABLE_I.items():
        sim = RobotSim(d)
        for zone, seconds in plan.items():           # sequential: the relay allows one zone
            activate(sim, zone, float(seconds), dt=0.05)
        tips[trial] = tip_transform(d, sim.truth().arcs)[:3, 3]
    for a, b in itertools.combinations(tips, 2):
        assert np.linalg.norm(tips[a] - tips[b]) > 5e-3, (a, b)   # > 5 mm apart pairwise
