"""Core modules (everything but the nodes and process tools) must not import rclpy."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[2]
# Process tools of sma_bringup start or talk to ROS processes by design (matched by exact
# module name; ``ros`` is the rclpy adapter of the bag tools).
BRINGUP_PROCESS_TOOLS = {'sim', 'robot', 'record', 'play', 'recover', 'demo', 'graph', 'runner',
                         'launch', 'ros'}
#: The one rclpy adapter module of a library package (by exact module name).
ADAPTERS = {'sma_bag': {'ros'}}


def _is_node_module(package: str, parts: tuple[str, ...]) -> bool:
    name = parts[-1]
    # a node's module (``*_node``) and its process entry (``*_main``: init, signals, spin)
    if name.endswith(('_node', '_main')) or 'nodes' in parts[:-1] or name == 'nodes':
        return True
    if package == 'sma_bringup':
        return any(p in BRINGUP_PROCESS_TOOLS for p in parts)
    return parts == (name,) and name in ADAPTERS.get(package, set())


def core_modules() -> list[str]:
    mods = []
    for pkg_dir in sorted(SRC.iterdir()):
        pkg = pkg_dir / pkg_dir.name
        if not (pkg / '__init__.py').exists():
            continue
        for path in sorted(pkg.rglob('*.py')):
            rel = path.relative_to(pkg_dir).with_suffix('')
            parts = rel.parts
            if parts[-1] == '__init__':
                parts = parts[:-1]
            if parts[-1] == '__main__' or _is_node_module(pkg_dir.name, parts[1:] or parts):
                continue
            mods.append('.'.join(parts))
    return mods


def test_core_modules_are_discovered():
    mods = core_modules()
    for expected in ('sma_kinematics.transforms', 'sma_kinematics.mappings',
                     'sma_kinematics.design', 'sma_description.loader',
                     'sma_description.material', 'sma_hardware_interface.registry',
                     'sma_bag.reader', 'sma_common.process'):
        assert expected in mods
    assert 'sma_kinematics.kinematics_node' not in mods and 'sma_bag.ros' not in mods


def test_core_modules_do_not_import_rclpy():
    """One fresh interpreter imports every core module in turn and names the first one after
    whose import rclpy is loaded."""
    code = (
        'import importlib, json, sys\n'
        'bad = []\n'
        'for name in json.loads(sys.argv[1]):\n'
        '    importlib.import_module(name)\n'
        '    if any(m.split(".")[0] == "rclpy" for m in sys.modules):\n'
        '        bad.append(name); break\n'
        'print(json.dumps(bad))\n')
    mods = core_modules()
    proc = subprocess.run([sys.executable, '-c', code, json.dumps(mods)], capture_output=True,
                          text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == []
