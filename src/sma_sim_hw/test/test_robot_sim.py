"""RobotSim contract: API, determinism, bad input, open circuits, kinematics consistency."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from sma_kinematics.mappings import wire_path_length, wire_strains
from sma_description import load_robot
from sma_sim_hw.errors import SimulationError, UnknownWireError
from sma_sim_hw.robot_sim import RobotSim

ROBOTS = ('goergen_3wire', 'fish_3segment', 'atbr_tendril')


@pytest.mark.parametrize('robot', ROBOTS)
def test_starts_straight_cold_and_martensitic(robot):
    sim = RobotSim(load_robot(robot))
    tr = sim.truth()
    assert sim.time == 0.0
    assert sim.wire_ids == load_robot(robot).wire_ids
    assert all(abs(a.kappa) < 1e-12 for a in tr.arcs)
    np.testing.assert_allclose(tr.martensite, 1.0)
    np.testing.assert_allclose(tr.current, 0.0)


def test_same_seed_same_truth_and_measurements():
    d = load_robot('goergen_3wire')
    runs = []
    for _ in range(2):
        sim = RobotSim(d, seed=7)
        out = []
        for k in range(300):
            sim.step([0.3, 0.1 * (k % 3), 0.0], 2e-3)
            out.append(np.concatenate([sim.measure().resistance, sim.truth().temperature]))
        runs.append(np.array(out))
    np.testing.assert_array_equal(runs[0], runs[1])
    other = RobotSim(d, seed=8)
    other.step([0.3, 0.0, 0.0], 2e-3)
    assert not np.array_equal(other.measure().current, RobotSim(d, seed=7).measure().current)


@pytest.mark.parametrize('currents, dt', [([0.1, 0.1], 1e-3), ([0.1, np.nan, 0.0], 1e-3),
                                          ([0.1, 0.0, 0.0], 0.0), ([0.1, 0.0, 0.0], -1.0),
                                          ([0.1, 0.0, 0.0], math.inf)],
                         ids=['wrong_length', 'nan', 'zero_dt', 'negative_dt', 'inf_dt'])
def test_step_rejects_bad_input_and_keeps_state(currents, dt):
    sim = RobotSim(load_robot('goergen_3wire'))
    before = sim.truth()
    with pytest.raises(SimulationError, match='must'):
        sim.step(currents, dt)
    assert sim.time == 0.0
    np.testing.assert_array_equal(sim.truth().temperature, before.temperature)


def test_no_resistance_without_current_and_open_circuit_after_break():
    sim = RobotSim(load_robot('goergen_3wire'))
    sim.step([0.2, 0.2, 0.0], 1e-3)
    m = sim.measure()
    assert np.all(np.isfinite(m.resistance[:2])) and np.isnan(m.resistance[2])
    np.testing.assert_allclose(m.resistance[:2], sim.truth().resistance[:2], rtol=5e-3)
    sim.break_wire('w2')
    sim.step([0.2, 0.2, 0.0], 1e-3)
    m, tr = sim.measure(), sim.truth()
    assert np.isnan(m.resistance[1]) and tr.current[1] == 0.0 and math.isinf(tr.resistance[1])
    assert abs(m.current[1]) < 1e-3
    with pytest.raises(UnknownWireError, match="'w9'"):
        sim.break_wire('w9')


@pytest.mark.parametrize('robot', ['goergen_3wire', 'fish_3segment'])
def test_truth_strain_is_the_kinematics_strain_of_the_truth_arcs(robot):
    d = load_robot(robot)
    sim = RobotSim(d)
    cur = np.zeros(len(d.wires))
    cur[0] = 0.45
    for _ in range(1500):
        sim.step(cur, 2e-3)
    tr = sim.truth()
    assert abs(tr.arcs[0].kappa) > 1.0
    np.testing.assert_allclose(tr.strain, wire_strains(d, tr.arcs), atol=1e-12)
    # the backbone's own path lengths are the kinematics library's formula
    bb = sim._backbone
    path, _ = bb.paths()
    arcs = tr.arcs
    ref = [wire_path_length(arcs[s].kappa, arcs[s].phi, arcs[s].length, a, o, n)
           for s, a, o, n in zip(bb.wire_section, bb.psi, bb.offset, bb.n_seg)]
    np.testing.assert_allclose(path, ref, rtol=1e-12)


@settings(max_examples=12, deadline=None)
@given(robot=st.sampled_from(ROBOTS), level=st.floats(0.0, 1.0),
       dt=st.floats(1e-3, 1e-2), duration=st.floats(0.05, 3.0), wire=st.integers(0, 14))
def test_never_nan_or_unbounded_for_any_current_in_range(robot, level, dt, duration, wire):
    d = load_robot(robot)
    sim = RobotSim(d)
    limits = np.array([w.max_current for w in d.wires])
    cur = np.zeros(len(limits))
    cur[wire % len(limits)] = level * limits[wire % len(limits)]
    cur[(wire + 1) % len(limits)] = limits[(wire + 1) % len(limits)]
    for _ in range(int(duration / dt) + 1):
        sim.step(cur, dt)
    tr = sim.truth()
    for arr in (tr.temperature, tr.martensite, tr.strain, tr.force, tr.resistance):
        assert np.all(np.isfinite(arr))
    assert np.all(tr.temperature < 273.15 + 800.0)
    assert all(abs(a.kappa * a.length) <= math.pi + 1e-9 for a in tr.arcs)


def test_core_modules_do_not_import_rclpy():
    pkg = Path(__file__).resolve().parents[1] / 'sma_sim_hw'
    for name in ('types', 'errors', 'thermal', 'phase', 'constitutive', 'resistance',
                 'measurement', 'wire', 'backbone', 'tendril', 'robot_sim', 'parameters', 'rig'):
        tree = ast.parse((pkg / f'{name}.py').read_text())
        for node in ast.walk(tree):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n.split('.')[0] == 'rclpy' for n in names), name


def test_resistivity_mixture_end_points_and_weight():
    """rho_M(T) at xi = 1, rho_A(T) at xi = 0; between, the austenite weight (1 - xi)^n:
    n = 1 is the linear rule, n = 2 at xi = 0.95 adds 0.25 % of the contrast."""
    from sma_sim_hw.resistance import resistivity

    rho_m, rho_a, tc_a, t_ref = 1.0e-6, 1.063e-6, 5e-5, 293.15
    hot = t_ref + 100.0
    assert resistivity(1.0, hot, rho_m, rho_a, 0.0, tc_a, t_ref, 2.0) == pytest.approx(rho_m)
    assert resistivity(0.0, hot, rho_m, rho_a, 0.0, tc_a, t_ref, 2.0) == pytest.approx(
        rho_a * 1.005)
    lin = resistivity(0.25, t_ref, rho_m, rho_a, 0.0, 0.0, t_ref)
    assert lin == pytest.approx(0.25 * rho_m + 0.75 * rho_a)
    near = resistivity(0.95, t_ref, rho_m, rho_a, 0.0, 0.0, t_ref, 2.0)
    assert (near - rho_m) / (rho_a - rho_m) == pytest.approx(0.0025)


@pytest.mark.parametrize('value', [0.5, 5.0, float('nan'), 'two'])
def test_bad_mixing_exponent_is_rejected_with_its_value(value):
    import yaml
    from sma_description import parse_robot_description
    from sma_description.errors import MaterialError

    raw = yaml.safe_load((Path(__file__).parent / 'config' / 'fish_mockup.yaml').read_text())
    raw['material'] = dict(load_robot('fish_3segment').block('material'),
                           resistivity_mixing_exponent=value)
    with pytest.raises(MaterialError, match=repr(value) if value == value else 'nan'):
        RobotSim(parse_robot_description(raw, source='bad'))
