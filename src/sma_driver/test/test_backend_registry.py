"""The driver's backends by name: serial and i2c from this package, sim and the emulated I2C
bus from sma_sim_hw (entry points); the driver never imports the simulator itself."""

from __future__ import annotations

import json
import subprocess
import sys

from sma_description import load_robot
from sma_hardware_interface import Backend, backend_class, backend_names, create_backend
from sma_hardware_interface.registry import i2c_bus_names


def test_the_shipped_backends_and_the_emulated_bus_are_registered():
    assert {'sim', 'serial', 'i2c'} <= set(backend_names())
    assert 'emulated' in i2c_bus_names()
    assert backend_class('serial').__module__ == 'sma_driver.backends.serial'
    assert backend_class('i2c').__module__.startswith('sma_driver.backends.i2c')
    assert backend_class('sim').__module__ == 'sma_sim_hw.sim_backend'


def test_backend_sim_is_made_with_the_nodes_parameters():
    b = create_backend('sim', load_robot('fish_3segment'), physics_rate=500.0, seed=3)
    try:
        assert isinstance(b, Backend) and b.channel_count == 6
    finally:
        b.close()


def test_the_driver_and_its_real_backends_load_without_the_simulator():
    """Importing the node and the serial and i2c backends (and making an i2c backend on a
    real bus path) loads no module of sma_sim_hw."""
    code = ('import json, sys\n'
            'import sma_driver.driver_node, sma_driver.backends.serial\n'
            'import sma_driver.backends.i2c as i2c\n'
            'from sma_description import load_robot\n'
            "i2c.I2cBackend(load_robot('goergen_3wire'), bus='/dev/i2c-99')\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.startswith('sma_sim_hw'))))\n")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []
