"""The import paths of before the layering step still work for one release, and warn.

Each old path is imported in a fresh interpreter (a module warns once, when first imported):
it must raise ``DeprecationWarning`` under ``-W error``, and give the very objects of the new
path otherwise.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

#: (old statement, new statement, names that must be the same objects)
PATHS = [
    ('from sma_kinematics.robot_description import load_robot, RobotDescription, SHIPPED_ROBOTS',
     'from sma_description import load_robot, RobotDescription, SHIPPED_ROBOTS',
     ('load_robot', 'RobotDescription', 'SHIPPED_ROBOTS')),
    ('from sma_kinematics.errors import RobotDescriptionError',
     'from sma_description import RobotDescriptionError', ('RobotDescriptionError',)),
    ('from sma_kinematics.runtime import StopSignals, run_node, make_executor, freeze_heap',
     'from sma_common import StopSignals, run_node, make_executor, freeze_heap',
     ('StopSignals', 'run_node', 'make_executor', 'freeze_heap')),
    ('from sma_kinematics.parameters import descriptor, declare',
     'from sma_common.parameters import descriptor, declare', ('descriptor', 'declare')),
    ('from sma_sim_hw.parameters import Material', 'from sma_description import Material',
     ('Material',)),
    ('from sma_sim_hw import board_protocol as bp; FrameParser = bp.FrameParser',
     'from sma_hardware_interface.board_protocol import FrameParser', ('FrameParser',)),
    ('from sma_driver.backends.base import Backend, Health, Sample',
     'from sma_hardware_interface import Backend, Health, Sample',
     ('Backend', 'Health', 'Sample')),
    ('from sma_driver.backends import HealthLevel',
     'from sma_hardware_interface import HealthLevel', ('HealthLevel',)),
    ('from sma_driver.errors import BackendError, CommandRejected, BackendUnavailable',
     'from sma_hardware_interface import BackendError, CommandRejected, BackendUnavailable',
     ('BackendError', 'CommandRejected', 'BackendUnavailable')),
    ('from sma_driver.backends.sim import SimBackend',
     'from sma_sim_hw.sim_backend import SimBackend', ('SimBackend',)),
    ('from sma_bringup.bag import BagReader; from sma_bringup.bag.writer import BagWriter',
     'from sma_bag import BagReader; from sma_bag.writer import BagWriter',
     ('BagReader', 'BagWriter')),
]


def _run(code: str, *flags: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *flags, '-c', textwrap.dedent(code)],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize('old, new, names', PATHS, ids=[p[0].split()[1] for p in PATHS])
def test_old_path_warns_and_gives_the_new_objects(old, new, names) -> None:
    strict = _run(old, '-W', 'error::DeprecationWarning')
    assert strict.returncode != 0 and 'DeprecationWarning' in strict.stderr, strict.stderr
    same = _run(f'''
        import warnings
        warnings.simplefilter('ignore', DeprecationWarning)
        {old}
        old = dict(globals())
        {new}
        new = dict(globals())
        bad = [n for n in {names!r} if old[n] is not new[n]]
        assert not bad, bad
    ''')
    assert same.returncode == 0, same.stderr


def test_the_old_driver_registry_still_lists_the_backends() -> None:
    out = _run('''
        import warnings
        warnings.simplefilter('ignore', DeprecationWarning)
        from sma_driver.backends import BACKENDS
        print(sorted(BACKENDS))
    ''')
    assert out.returncode == 0, out.stderr
    assert {'sim', 'serial', 'i2c'} <= set(eval(out.stdout))
