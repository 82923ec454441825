"""Graph test: ``ros2 run sma_driver driver`` with ``backend:=i2c bus:=emulated``.

The driver process talks register by register to INA219/INA226 and MCP4728 emulators whose
analog side is the robot physics (``sma_sim_hw.i2c.I2cRig``); the test commands currents on
``current_command`` and checks ``wire_states`` against the physics run independently in the
test process.
"""

from __future__ import annotations

import signal

import numpy as np
import pytest

from sma_description import load_robot
from sma_driver.testing import sequences
from sma_sim_hw.robot_sim import RobotSim

SENSING = 0.02          # A, the driver's default sensing current
ATOL = 0.005            # A: DAC step 0.25 mA, current LSB 50 µA, plus command timing


def reference_resistance(on_seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Resistance [Ω] of the three wires at rest and after ``on_seconds`` of 0.3 A on w1."""
    sim = RobotSim(load_robot('goergen_3wire'), seed=0)
    rest = sim.truth().resistance.copy()
    for _ in range(int(round(on_seconds / 0.01))):
        sim.step(np.array([sequences.ON_CURRENT, SENSING, SENSING]), 0.01)
    return rest, sim.truth().resistance.copy()


@pytest.mark.graph
@pytest.mark.timeout(60)
@pytest.mark.parametrize('monitor', ['ina226', 'ina219'])
def test_i2c_driver_standard_sequence(ros_graph, monitor):
    """Currents through the DACs are measured by the monitors; resistance is the physics'."""
    proc = ros_graph.start('sma_driver', 'driver', params={
        'backend': 'i2c', 'bus': 'emulated', 'monitor': monitor, 'publish_rate': 100.0})
    summary = sequences.run_standard_sequence(ros_graph, 3)
    assert summary['names'] == ['w1', 'w2', 'w3']
    np.testing.assert_allclose(summary['idle_effort'], SENSING, atol=ATOL)
    np.testing.assert_allclose(summary['on_effort'], [sequences.ON_CURRENT, SENSING,
                                                      SENSING], atol=ATOL)
    np.testing.assert_allclose(summary['reject_effort'], sequences.ON_CURRENT, atol=ATOL)
    np.testing.assert_allclose(summary['watchdog_effort'], SENSING, atol=ATOL)
    rest, heated = reference_resistance(1.5)
    # start of the on phase ~ rest; end within 2 % of the independent physics run
    assert summary['r_on_start'] == pytest.approx(rest[0], rel=0.02)
    assert summary['r_on_end'] == pytest.approx(heated[0], rel=0.02)
    assert summary['rate'] > 50.0
    assert proc.stop(sig=signal.SIGINT) == 0
    assert 'Traceback' not in proc.log_path.read_text()
