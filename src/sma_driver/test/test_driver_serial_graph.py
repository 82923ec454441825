"""Graph test: ``ros2 run sma_driver driver`` with ``backend:=serial`` against a board process.

The board is the emulator (``python -m sma_sim_hw.virtual_board``) or the firmware image in
simavr (``python -m sma_sim_hw.avr_board``, the 328P image), each its own process on a pty
with the robot physics behind it; the driver process opens the pty with pyserial. The test
commands currents on ``current_command`` and checks ``wire_states`` against the physics run
independently in the test process.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest
from sma_description import load_robot
from sma_driver.testing import sequences
from sma_sim_hw.avr_board import board_command
from sma_sim_hw.robot_sim import RobotSim

SENSING = 0.02          # A, the driver's default sensing current
# A: sim ADC step 0.25 mA, noise 0.1 mA, protocol LSB 0.1 mA, timing; the image's 10-bit ADC
# measures ~1 mA a step
ATOL = 0.003
KINDS = pytest.mark.parametrize('board_kind', ['emulator', 'image'], indirect=True)


@pytest.fixture
def board_kind(request: pytest.FixtureRequest) -> str:
    """'emulator' or 'image' (see the module docstring)."""
    return getattr(request, 'param', 'emulator')


@pytest.fixture
def board(tmp_path: Path, request: pytest.FixtureRequest, board_kind: str) -> Iterator[Path]:
    """A board process for goergen_3wire; yields the link path."""
    link = tmp_path / 'board'
    extra = getattr(request, 'param', ())
    try:
        cmd = board_command(board_kind, link, '--robot', 'goergen_3wire', '--seed', '3',
                            *extra)
    except FileNotFoundError as exc:
        pytest.skip(str(exc))
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        line = proc.stdout.readline()
        assert 'listening on' in line, line
        yield link
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def reference_resistance(on_seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Resistance [Ω] of the three wires at rest and after ``on_seconds`` of 0.3 A on w1."""
    sim = RobotSim(load_robot('goergen_3wire'), seed=0)
    rest = sim.truth().resistance.copy()
    for _ in range(int(round(on_seconds / 0.01))):
        sim.step(np.array([sequences.ON_CURRENT, SENSING, SENSING]), 0.01)
    return rest, sim.truth().resistance.copy()


@pytest.mark.graph
@pytest.mark.timeout(90)
@KINDS
def test_serial_driver_standard_sequence(ros_graph, board: Path) -> None:
    """Effort follows the command through the board; resistance is the physics'."""
    proc = ros_graph.start('sma_driver', 'driver', params={
        'backend': 'serial', 'port': str(board), 'baudrate': 1000000, 'publish_rate': 100.0})
    summary = sequences.run_standard_sequence(ros_graph, 3)
    assert summary['names'] == ['w1', 'w2', 'w3']
    np.testing.assert_allclose(summary['idle_effort'], SENSING, atol=ATOL)
    np.testing.assert_allclose(summary['on_effort'], [sequences.ON_CURRENT, SENSING,
                                                      SENSING], atol=ATOL)
    np.testing.assert_allclose(summary['reject_effort'], sequences.ON_CURRENT, atol=ATOL)
    np.testing.assert_allclose(summary['watchdog_effort'], SENSING, atol=ATOL)
    rest, heated = reference_resistance(1.5)
    # Start of the on phase ~ rest; end within 2 % of the independent physics run (the
    # board's physics started up to a few seconds before the command, at zero current).
    assert summary['r_on_start'] == pytest.approx(rest[0], rel=0.02)
    assert summary['r_on_end'] == pytest.approx(heated[0], rel=0.02)
    assert summary['rate'] > 50.0
    assert proc.stop(sig=signal.SIGINT) == 0
    assert 'Traceback' not in proc.log_path.read_text()


@pytest.mark.graph
@pytest.mark.timeout(90)
@pytest.mark.parametrize('board', [('--fault', 'disconnect:5.0:1.0')], indirect=True,
                         ids=['disconnect'])
@KINDS
def test_serial_driver_survives_a_board_disconnect(ros_graph, board: Path) -> None:
    """The device disappears for 1 s: wire_states stop, then resume after the reconnect."""
    proc = ros_graph.start('sma_driver', 'driver', params={
        'backend': 'serial', 'port': str(board), 'publish_rate': 100.0,
        'reconnect_delay': 0.1, 'reconnect_max_delay': 0.4})
    probe = sequences.WireStatesProbe(ros_graph)
    ros_graph.spin_until(lambda: len(probe.messages) > 5, timeout=20.0, message='wire_states')
    ros_graph.spin_until(lambda: not board.exists(), timeout=10.0, message='disconnect')
    t_gone = time.monotonic()
    ros_graph.spin_until(lambda: board.exists(), timeout=10.0, message='device back')
    t_back = time.monotonic()
    ros_graph.spin_until(lambda: len(probe.since(t_back + 0.5)) > 20, timeout=10.0,
                         message='wire_states after the reconnect')
    during = [m for m in probe.since(t_gone + 0.1) if m[0] < t_back]
    assert len(during) < 5                          # no readings while the board is away
    after = probe.since(t_back + 0.5)
    np.testing.assert_allclose(after[-1][3], SENSING, atol=ATOL)
    assert proc.alive()
    log = proc.output()
    assert 'hardware fault' in log and 'hardware back' in log
    assert proc.stop(sig=signal.SIGINT) == 0
    assert 'Traceback' not in proc.log_path.read_text()
