"""Hardware faults under the driver: I2C chips, the serial board's link, a broken wire in sim.

What must hold for every fault: the driver process (or node) survives, ``/diagnostics`` says
what happened, no current flows where it should not, and control resumes when the fault ends.

* I2C (NACK, stuck bus, open wire, short): the fault hooks of the emulated bus are in-process
  objects and the driver has no parameter or environment variable that reaches them, so the
  real :class:`~sma_driver.driver_node.DriverNode` runs in this process (``bus:=emulated``) and
  the faults are injected on its backend's rig (``node.backend.rig``).
* Serial: the board emulator process with ``--fault garbage|drop|duplicate|corrupt|delay|
  disconnect`` in front of a driver process.
* Sim wire break: :meth:`SimBackend.break_wire` on an in-process driver (the driver process
  offers no way to break a wire).
"""

from __future__ import annotations

import errno
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pytest

pytestmark = [pytest.mark.reliability, pytest.mark.graph]

SENSING = 0.02      # A, default sensing current
ATOL = 0.01         # A, measured vs applied current
ON = 0.3            # A, the test current on every wire


def _wait_level(probe: Any, name: str, want: int, text: str = '', timeout: float = 10.0
                ) -> Any:
    def ok() -> bool:
        st = probe.status(name)
        return st is not None and probe.level(st) == want and text in st.message
    try:
        probe.wait_for(ok, timeout=timeout, message=f'{name} level {want} {text!r}')
    except AssertionError:
        st = probe.status(name)
        raise AssertionError(f'{name}: wanted level {want} with {text!r}; last status: '
                             f'{(probe.level(st), st.message) if st else None!r}') from None
    return probe.status(name)


def _start_inproc(inproc: Any, **params: Any) -> Any:
    from sma_driver.driver_node import DriverNode
    params.setdefault('publish_rate', 100.0)
    driver = inproc(DriverNode, **params)
    with driver.lock:
        driver.node.trigger_configure()
        driver.node.trigger_activate()
    assert not driver.node.configure_error, driver.node.configure_error
    return driver


# I2C ------------------------------------------------------------------------------------------
@pytest.fixture
def i2c_driver(ros_graph: Any, probe: Any, inproc: Any) -> Any:
    driver = _start_inproc(inproc, backend='i2c', bus='emulated', monitor='ina226',
                           reconnect_delay=0.1, reconnect_max_delay=0.4)
    probe.wait_states(10)
    probe.hold([ON] * 3, 0.5)
    np.testing.assert_allclose(probe.effort(0.1), [ON] * 3, atol=ATOL)
    return driver


@pytest.mark.timeout(60)
def test_i2c_nack_isolates_that_wire_and_the_rest_keep_working(ros_graph, probe, i2c_driver):
    rig = i2c_driver.node.backend.rig
    with i2c_driver.lock:
        rig.bus.set_nack(0x41)                  # w2's current monitor
    probe.hold([ON] * 3, 0.8)
    eff = probe.effort(0.2)
    assert eff[0] == pytest.approx(ON, abs=ATOL) and eff[2] == pytest.approx(ON, abs=ATOL)
    assert math.isnan(eff[1]) or abs(eff[1]) < ATOL
    assert abs(rig.physics.truth().current[1]) < 1e-6, 'w2 still carries current'
    st = _wait_level(probe, '/sma_driver: w2', 2, 'isolated')
    assert '0x41' in st.message
    assert probe.level(probe.driver_status()) == 2
    with i2c_driver.lock:
        rig.bus.set_nack(0x41, False)           # the chip answers again: w2 revives
    probe.hold([ON] * 3, 1.5)
    np.testing.assert_allclose(probe.effort(0.2), [ON] * 3, atol=ATOL)
    _wait_level(probe, '/sma_driver: w2', 0)


@pytest.mark.timeout(60)
def test_i2c_stuck_bus_zeroes_reports_and_reconnects(ros_graph, probe, i2c_driver):
    rig = i2c_driver.node.backend.rig
    with i2c_driver.lock:
        rig.bus.set_stuck(errno.EBUSY)
    st = _wait_level(probe, '/sma_driver: driver', 2, 'hardware fault')
    assert 'stuck' in st.message or 'EBUSY' in st.message or 'busy' in st.message.lower(), st
    probe.hold([ON] * 3, 0.5)
    n = len(probe.states)
    probe.hold([ON] * 3, 0.5)
    assert len(probe.states) - n < 3, 'wire_states go on while the bus is stuck'
    # The DACs cannot be written while the bus is stuck: the sources hold the last set point
    # (hardware reality), so the test asks only that the driver stopped trying to command more.
    assert np.all(i2c_driver.node.applied == 0.0)
    with i2c_driver.lock:
        rig.bus.set_stuck(None)
    probe.wait_for(lambda: probe.level(probe.driver_status()) == 0
                   if probe.driver_status() else False, timeout=10.0,
                   message='diagnostics OK after the bus recovers')
    probe.hold([ON] * 3, 0.6)
    np.testing.assert_allclose(probe.effort(0.2), [ON] * 3, atol=ATOL)


@pytest.mark.timeout(60)
@pytest.mark.parametrize('fault, wire, text', [('open_wire', 'w3', 'open circuit'),
                                               ('short_wire', 'w1', 'short circuit')],
                         ids=['open_wire', 'short'])
def test_i2c_open_or_shorted_wire_is_isolated_at_zero(ros_graph, probe, i2c_driver, fault,
                                                      wire, text):
    rig = i2c_driver.node.backend.rig
    k = ['w1', 'w2', 'w3'].index(wire)
    with i2c_driver.lock:
        getattr(rig, fault)(wire)
    probe.hold([ON] * 3, 0.8)
    _wait_level(probe, f'/sma_driver: {wire}', 2, text)
    others = [j for j in range(3) if j != k]
    np.testing.assert_allclose(probe.effort(0.2)[others], ON, atol=ATOL)
    # isolated: the wire's source is commanded to zero, not left at 0.3 A into a fault
    probe.hold([ON] * 3, 0.5)
    assert rig.dac_voltages()[k] == pytest.approx(0.0, abs=1e-3), (
        f'{wire} ({fault}): DAC still at {rig.dac_voltages()[k]:.3f} V, '
        f'driver applies {i2c_driver.node.applied[k]:.3f} A')


# sim: a wire breaks ----------------------------------------------------------------------------
@pytest.mark.timeout(60)
def test_sim_broken_wire_detected_reported_and_cut(ros_graph, probe, inproc):
    driver = _start_inproc(inproc)
    probe.wait_states(10)
    probe.hold([ON] * 3, 0.4)
    np.testing.assert_allclose(probe.effort(0.1), [ON] * 3, atol=ATOL)
    with driver.lock:
        driver.node.backend.break_wire('w2')
    probe.hold([ON] * 3, 0.8)
    eff = probe.effort(0.2)
    assert abs(eff[1]) < ATOL and eff[0] == pytest.approx(ON, abs=ATOL)
    assert np.isnan(probe.states[-1][2][1]), 'resistance of an open wire must be NaN'
    st = _wait_level(probe, '/sma_driver: w2', 2, 'open circuit')
    assert probe.level(probe.driver_status()) == 2
    assert 'w2' in probe.driver_status().message
    # cut: the driver no longer drives current into the open circuit
    assert driver.node.backend.applied_currents()[1] == 0.0, (
        f'driver still applies {driver.node.backend.applied_currents()[1]} A to the broken w2; '
        f'diagnostics: {st.message}')


# serial board faults ----------------------------------------------------------------------------
@pytest.fixture
def board(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[tuple[Path, Any]]:
    """The board emulator process with the faults given by the test's parameter."""
    link = tmp_path / 'board'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'sma_sim_hw.virtual_board', '--robot', 'goergen_3wire',
         '--link', str(link), '--seed', '11', *request.param],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        line = proc.stdout.readline()
        assert 'listening on' in line, line
        yield link, proc
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


SERIAL_FAULTS = [
    (('--fault', 'garbage:0.2'), 'bad frames'),
    (('--fault', 'drop:0.05'), 'retransmits'),
    (('--fault', 'duplicate:0.2'), 'stale'),
    (('--fault', 'corrupt:0.1'), 'bad frames'),
    (('--fault', 'delay:0.03'), 'requests'),
]


def _counter(message: str, key: str) -> int:
    """The number before ``key`` in the serial backend's health message (0 if absent)."""
    import re
    m = re.search(rf'(\d+) {key}', message)
    return int(m.group(1)) if m else 0


@pytest.mark.timeout(90)
@pytest.mark.parametrize('board, counter', SERIAL_FAULTS, indirect=['board'],
                         ids=['garbage', 'drop', 'duplicate', 'corrupt', 'delay'])
def test_serial_link_faults_no_crash_counted_currents_held(ros_graph, probe, board, counter):
    link, board_proc = board
    proc = ros_graph.start('sma_driver', 'driver', params={
        'backend': 'serial', 'port': str(link), 'publish_rate': 100.0,
        'reconnect_delay': 0.1, 'reconnect_max_delay': 0.4})
    probe.wait_states(10, timeout=30.0)
    t0 = probe.hold([ON, 0.0, 0.0], 3.0)
    on = [m for m in probe.since(t0 + 0.5) if np.all(np.isfinite(m[3]))]
    assert len(on) > 20, f'only {len(on)} wire_states in 2.5 s under the fault'
    eff = np.median([m[3] for m in on], axis=0)
    np.testing.assert_allclose(eff, [ON, SENSING, SENSING], atol=ATOL,
                               err_msg=str(probe.driver_status()))
    assert probe.max_effort(t0).max() <= 0.6 + ATOL
    st = probe.driver_status()
    assert st is not None
    health = probe.values(st)['backend_health']
    if counter != 'requests':
        assert _counter(health, counter) > 0, f'{counter} not counted: {health!r}'
    # silence: the host's watchdog ends the current even through the faulty link
    probe.hold(None, 1.2)
    np.testing.assert_allclose(probe.effort(0.2), [SENSING] * 3, atol=ATOL)
    assert proc.alive() and board_proc.poll() is None
    assert 'Traceback' not in proc.output()


@pytest.mark.timeout(90)
@pytest.mark.parametrize('board', [('--fault', 'disconnect:4.0:1.5')], indirect=True,
                         ids=['disconnect'])
def test_serial_disconnect_reported_zeroed_and_control_resumes(ros_graph, probe, board):
    link, _ = board
    proc = ros_graph.start('sma_driver', 'driver', params={
        'backend': 'serial', 'port': str(link), 'publish_rate': 100.0,
        'reconnect_delay': 0.1, 'reconnect_max_delay': 0.4})
    probe.wait_states(10, timeout=30.0)
    deadline = time.monotonic() + 20.0
    while link.exists() and time.monotonic() < deadline:
        probe.hold([ON, 0.0, 0.0], 0.1)
    assert not link.exists(), 'the board never disconnected'
    st = _wait_level(probe, '/sma_driver: driver', 2, 'hardware fault', timeout=10.0)
    while not link.exists() and time.monotonic() < deadline:
        probe.hold([ON, 0.0, 0.0], 0.1)
    t_back = time.monotonic()
    probe.hold([ON, 0.0, 0.0], 2.0)
    after = probe.since(t_back + 1.0)
    assert after, 'no wire_states after the board came back'
    np.testing.assert_allclose(np.median([m[3] for m in after], axis=0),
                               [ON, SENSING, SENSING], atol=ATOL)
    _wait_level(probe, '/sma_driver: driver', 0, timeout=10.0)
    assert 'hardware back' in proc.output() and st is not None
    assert proc.alive() and 'Traceback' not in proc.output()
