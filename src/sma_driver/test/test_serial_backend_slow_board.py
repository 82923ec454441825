"""SerialBackend against a slow, lossy board emulator (``--command-latency``, ``--sample-loss``)
on a real pty, with RobotSim physics behind it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator

import numpy as np
import pytest
from sma_kinematics.robot_description import load_robot

from sma_driver.backends.base import Sample
from sma_driver.backends.serial import SerialBackend
from sma_driver.errors import BackendError

GOERGEN = load_robot('goergen_3wire')
STEP = 1e-3                  # s, the board's physics step
pytestmark = pytest.mark.timeout(60)


class Board:
    """``python -m sma_sim_hw.virtual_board`` as a process, ended when the test ends."""

    def __init__(self, link: Path, *args: str):
        self.link = link
        self.proc = subprocess.Popen(
            [sys.executable, '-m', 'sma_sim_hw.virtual_board', '--link', str(link), *args],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            start_new_session=True)
        line = self.proc.stdout.readline()
        assert 'listening on' in line, line + self.proc.stdout.read()

    def stop(self) -> str:
        """End the process; its remaining output."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        return self.proc.stdout.read()


@pytest.fixture
def board_factory(tmp_path: Path) -> Iterator:
    boards: list[Board] = []

    def start(*args: str) -> Board:
        board = Board(tmp_path / f'board{len(boards)}', *args)
        boards.append(board)
        return board

    yield start
    for board in boards:
        board.stop()


def _step_response(backend: SerialBackend, command: np.ndarray, channel: int,
                   level: float) -> tuple[float, float, float, float, list[Sample]]:
    """Command, then sample until channel ``channel`` crosses ``level`` [A].

    Returns the board times [s] of the last sample before the command, of the first sample
    after its SET_ACK, of the last sample on the old side and of the first on the new side,
    and the samples after the command.
    """
    rising = command[channel] > level
    t_before = backend.sample().hardware_time
    backend.set_currents(command)
    samples = [backend.sample()]
    deadline = time.monotonic() + 1.0
    while (samples[-1].current[channel] > level) != rising and time.monotonic() < deadline:
        time.sleep(2e-4)
        samples.append(backend.sample())
    assert (samples[-1].current[channel] > level) == rising, 'the command never showed'
    return (t_before, samples[0].hardware_time, samples[-2].hardware_time if len(samples) > 1
            else t_before, samples[-1].hardware_time, samples)


def test_measured_current_follows_a_command_command_latency_later(board_factory) -> None:
    board = board_factory('--command-latency', '0.03', '--seed', '2')
    backend = SerialBackend(GOERGEN, str(board.link))
    backend.open()
    delays, acked_before = [], []
    try:
        for _ in range(3):
            for command in (np.array([0.3, 0.0, 0.0]), np.zeros(3)):
                t_before, t_ack, t_old, t_new, samples = _step_response(backend, command, 0,
                                                                        0.15)
                # The command was received between the sample before it and the one after its
                # SET_ACK (to a physics step), and is in force from the step it arrives in:
                # so it arrived in (t_old - STEP, t_new]. Exact, whatever the machine's load.
                assert t_new > t_before + 0.03 - 1e-6, (t_before, t_new)
                assert t_old - STEP < t_ack + STEP + 0.03 + 1e-6, (t_ack, t_old)
                delays.append(t_new - t_before)
                # Acknowledged at once: the first sample after the SET_ACK still shows the old
                # current (unless the host stalled for the whole latency in between).
                acked_before.append((samples[0].current[0] > 0.15) != (command[0] > 0.15))
                assert np.all(np.array([s.current[0] for s in samples]) <= 0.3 + 1e-3)
    finally:
        backend.close()
    # about 30 ms: + the ~1 ms physics step and the host's round trips
    assert 0.03 < float(np.median(delays)) < 0.045, delays
    assert sum(acked_before) >= 4, acked_before
    assert backend.counters['retransmits'] == 0, backend.counters    # replies were not late


def test_backend_keeps_sampling_through_lost_samples(board_factory) -> None:
    board = board_factory('--sample-loss', '0.2', '--seed', '7')
    backend = SerialBackend(GOERGEN, str(board.link))
    backend.open()
    commands = [np.array([0.2, 0.0, 0.1]), np.array([0.0, 0.3, 0.0])]
    ok = failed = 0
    seen = []
    try:
        for k in range(150):
            command = commands[(k // 20) % 2]
            try:                     # only BackendError may escape the backend
                backend.set_currents(command)
                s = backend.sample()
            except BackendError:     # four losses in a row (p = 0.2**4 per sample)
                failed += 1
                continue
            ok += 1
            seen.append((command, s))
        assert board.proc.poll() is None
    finally:
        backend.close()
    output = board.stop()
    assert ok >= 10 * failed, (ok, failed, backend.counters)
    # Each lost SAMPLE timed out and went out again (the same seq); about 0.2 / 0.8 per sample.
    retransmits = backend.counters['retransmits']
    assert 0.1 * 150 <= retransmits <= 0.45 * 150, backend.counters
    lost = int(output.split('stopped (')[1].split()[0])
    assert abs(retransmits - (lost - failed)) <= 5, (retransmits, lost, failed, output)
    # The samples that got through are fresh and follow the commands.
    follows = [np.allclose(s.current, c, atol=2e-3) for c, s in seen]
    assert np.mean(follows) > 0.8
    times = [s.hardware_time for _, s in seen]
    assert np.all(np.diff(times) >= 0.0)
