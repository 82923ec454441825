"""Tests of the calibration run, its fits against the simulator truth, and the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from sma_control.calibration import calibration_currents, main
from sma_control.self_sensing import SelfSensing
from sma_control.wire_maps import KINDS
from sma_description import load_robot


def test_sequence_visits_every_wire_and_respects_floor_and_limits():
    d = load_robot('goergen_3wire')
    cur = calibration_currents(d, 60.0, 0.02, 1, 0.05)
    assert cur.shape == (3000, 3)
    assert cur.min() == pytest.approx(0.05)
    assert np.all(cur.max(axis=0) <= [w.max_current for w in d.wires])
    assert np.all(cur.max(axis=0) > 0.3)                      # every wire driven


@pytest.mark.timeout(120)
def test_cli_writes_a_file_the_controller_loads(tmp_path, capsys):
    out = tmp_path / 'fish.yaml'
    assert main(['--robot', 'fish_3segment', '--output', str(out), '--duration', '30',
                 '--eval-duration', '10', '--json']) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(KINDS) | {'paper_linear'} <= set(report['table'])
    for row in report['table'].values():
        assert np.isfinite(row['strain_rms']) and row['strain_rms'] < 0.05
    d = load_robot('fish_3segment')
    sensing = SelfSensing.from_yaml(out, d)
    assert set(sensing.maps) == set(d.wire_ids) and set(sensing.bending_maps) == set(d.wire_ids)
    # quasi-static staircase: steady-current feed-forward tables of both branches; the
    # heating branch needs more current than the cooling branch at the same resistance
    assert 'steady' in report['table']
    assert set(sensing.heating_currents) == set(sensing.cooling_currents) == set(d.wire_ids)
    m_heat, m_cool = sensing.heating_currents['s1_left'], sensing.cooling_currents['s1_left']
    r = np.linspace(11.9, 12.4, 6)
    assert np.all(m_heat.value(r) > m_cool.value(r) + 0.03)


@pytest.mark.parametrize('argv', [['--robot', 'fish_3segment'],
                                  ['--robot', 'nope', '--output', '/tmp/x.yaml'],
                                  ['--robot', 'atbr_tendril', '--output', '/tmp/x.yaml',
                                   '--duration', '10'],
                                  ['--output', '/tmp/x.yaml', '--dt', '0']],
                         ids=['no-output', 'unknown-robot', 'tendril', 'zero-dt'])
def test_bad_arguments_exit_2_with_one_line(argv):
    proc = subprocess.run([sys.executable, '-m', 'sma_control.calibration', *argv],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1
