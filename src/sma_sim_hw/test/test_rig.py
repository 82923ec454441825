"""The virtual test rig CLI: CSV columns, determinism, --help and bad arguments."""

from __future__ import annotations

import csv
import io
import subprocess
import sys

import pytest
from sma_description import load_robot
from sma_sim_hw.rig import main, parse_current, run_rig


def rig(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'sma_sim_hw.rig', *args],
                          capture_output=True, text=True, timeout=60)


def test_csv_has_the_documented_columns_and_windows_apply(tmp_path):
    out = tmp_path / 'run.csv'
    assert main(['--robot', 'fish_3segment', '--current', 's1_left=0.3@0.02:0.06',
                 '--duration', '0.1', '--dt', '0.01', '--csv', str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    d = load_robot('fish_3segment')
    expected = ['t'] + [f'{w}.{k}' for w in d.wire_ids for k in (
        'current', 'resistance', 'temperature', 'strain', 'martensite', 'force')] + [
        f'{s}.{k}' for s in d.section_ids for k in ('kappa', 'phi', 'length')]
    assert list(rows[0]) == expected
    assert len(rows) == 11
    currents = [float(r['s1_left.current']) for r in rows]
    assert currents[1:3] == [0.0, 0.0] and currents[3:7] == [0.3] * 4 and currents[7] == 0.0
    assert float(rows[-1]['s1_left.temperature']) > float(rows[0]['s1_left.temperature'])


def test_two_identical_runs_write_identical_files(tmp_path):
    args = ['--robot', 'goergen_3wire', '--current', 'w1=0.4', '--current', 'w2=0.2@0.05:',
            '--duration', '0.2', '--dt', '0.005', '--seed', '3']
    for name in ('a.csv', 'b.csv'):
        assert main([*args, '--csv', str(tmp_path / name)]) == 0
    assert (tmp_path / 'a.csv').read_bytes() == (tmp_path / 'b.csv').read_bytes()


def test_stdout_when_no_csv_file():
    proc = rig('--robot', 'atbr_tendril', '--current', 's1_z1=1', '--duration', '0.02',
               '--dt', '0.01')
    assert proc.returncode == 0
    assert proc.stdout.splitlines()[0].startswith('t,s1_z1.current,')
    assert len(proc.stdout.splitlines()) == 4


def test_help_exits_zero():
    proc = rig('--help')
    assert proc.returncode == 0 and '--current' in proc.stdout


@pytest.mark.parametrize('args, reason', [
    (['--current', 'w9=0.1'], "unknown wire 'w9'"),
    (['--current', 'w1=-0.1'], 'outside'),
    (['--current', 'w1=0.7'], 'outside'),
    (['--current', 'w1=0.1@0.5:0.2'], 'START < STOP'),
    (['--current', 'w1=abc'], 'not a number'),
    (['--current', 'w1'], 'WIRE=AMPS'),
    (['--dt', '0.5'], '--dt'),
    (['--robot', 'no_such_robot'], 'not a shipped robot'),
], ids=['unknown_wire', 'negative', 'over_limit', 'bad_window', 'nan_amps', 'no_equals',
        'dt', 'robot'])
def test_bad_arguments_exit_2_with_one_line(args, reason):
    proc = rig(*args, '--duration', '1') if '--duration' not in args else rig(*args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and reason in lines[0]


def test_parse_current_window_defaults():
    w = parse_current('w1=0.25@:1.5')
    assert (w.wire, w.amps, w.start, w.stop) == ('w1', 0.25, 0.0, 1.5)


def test_run_rig_every_thins_the_rows():
    buf = io.StringIO()
    rows = run_rig(load_robot('goergen_3wire'), [], 0.1, 0.01, buf, every=5)
    assert rows == 3 and len(buf.getvalue().splitlines()) == 4
