"""Goergen et al. §2.3-2.4 and §3.2-3.4: force equilibria of wires and the NiTi core."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sma_kinematics.mappings import wire_path_length
from sma_description import load_robot, parse_robot_description
from sma_sim_hw.robot_sim import RobotSim

HEAT = 0.45          # A: well above the SAES wire's A_f under the working stress
DT = 2e-3            # s


def _settle(sim: RobotSim, currents, seconds: float = 4.0) -> None:
    for _ in range(int(seconds / DT)):
        sim.step(currents, DT)


def test_one_wire_heated_bends_towards_it_by_25_deg_and_stretches_the_others():
    d = load_robot('goergen_3wire')
    sim = RobotSim(d)
    _settle(sim, [HEAT, 0.0, 0.0])
    tr = sim.truth()
    alpha = math.degrees(tr.arcs[0].kappa * tr.arcs[0].length)
    assert alpha == pytest.approx(25.36, rel=0.10)        # §3.4: 25.36 deg expected
    assert abs(tr.arcs[0].phi) < 1e-6                      # towards w1 at psi = 0
    assert tr.martensite[0] < 1e-3
    # eq. 17: the mean strain stays the prestrain, so each passive wire carries half the change
    pre = d.wires[0].prestrain
    expected = (3.0 * pre - tr.strain[0]) / 2.0
    np.testing.assert_allclose(tr.strain[1:], expected, rtol=0.10)
    # the paper's 3.06 % is eq. 17 with its own eps_pre = 2.125 %, eps_min = 0.25 %
    assert tr.strain[1] == pytest.approx(0.0306, rel=0.10)
    # eq. 16 with the corrected eq. 19 (eps_T / (2k + 1) -> eps_pre / (k + 1)) for eps_min
    k = d.wires[0].offset ** 2 * 45e9 * math.pi * 75e-6 ** 2 / (
        d.sections[0].backbone.bending_stiffness)
    assert tr.strain[0] == pytest.approx(pre / (k + 1.0), rel=0.10)


def test_two_wires_heated_stretch_the_third_past_eps_t():
    d = load_robot('goergen_3wire')
    sim = RobotSim(d)
    _settle(sim, [0.0, HEAT, HEAT])
    tr = sim.truth()
    assert tr.strain[0] > 0.04                             # above eps_T (§3.4, Fig. 19 bottom)
    assert tr.force[0] > 0.2                               # and now it resists (E_M branch)
    assert math.cos(tr.arcs[0].phi) == pytest.approx(-1.0, abs=1e-6)   # away from w1
    alpha = math.degrees(tr.arcs[0].kappa * tr.arcs[0].length)
    assert alpha > 23.0                  # paper: the passive wire passes eps_T at 23 deg
    # static balance (eqs. 10, 20 by virtual work): sum F_i (-dL_i/dalpha) = E I kappa, with
    # the lever arms dL_i/dalpha differentiated numerically from the kinematics library
    arc = tr.arcs[0]
    h = 1e-6
    arms = []
    for w in d.wires:
        def path(kappa):
            return wire_path_length(kappa, arc.phi, arc.length, w.angle, w.offset,
                                    d.sections[0].guided_segments)
        arms.append(-(path(arc.kappa + h) - path(arc.kappa - h)) / (2 * h) / arc.length)
    moment = float(np.dot(tr.force, arms))
    ei = d.sections[0].backbone.bending_stiffness
    assert moment == pytest.approx(ei * arc.kappa, rel=0.01)


def test_single_wire_planar_equilibrium_gives_eps_min_0_48_percent():
    raw = {
        'id': 'goergen_single', 'sections': [{
            'id': 's1', 'kind': 'planar', 'length': 0.1, 'spacers': 11,
            'backbone': {'shape': 'rod', 'diameter': 0.8e-3, 'modulus': 90e9}}],
        'wires': [{'id': 'w1', 'section': 's1', 'angle_deg': 0.0, 'offset': 4.1e-3,
                   'length': 0.1, 'diameter': 150e-6, 'prestrain': 0.04, 'max_current': 0.6}],
        'material': dict(load_robot('goergen_3wire').block('material')),
        'physics': dict(load_robot('goergen_3wire').block('physics')),
    }
    d = parse_robot_description(raw)
    sim = RobotSim(d)
    _settle(sim, [HEAT])
    tr = sim.truth()
    assert tr.strain[0] == pytest.approx(0.0048, rel=0.10)  # §3.2 eq. 16: 0.48 %
    # and the wire force balances the core's moment, eq. 11: F = I E kappa / d
    bb = d.sections[0].backbone
    assert tr.force[0] == pytest.approx(bb.bending_stiffness * tr.arcs[0].kappa
                                        / d.wires[0].offset, rel=0.03)
    alpha = math.degrees(tr.arcs[0].kappa * tr.arcs[0].length)
    assert alpha == pytest.approx(47.3, rel=0.10)           # §3.3: 47.3 deg
