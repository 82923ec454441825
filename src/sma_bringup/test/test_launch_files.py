"""The launch files: arguments, nodes and executables (statically; with ``launch`` if present)."""

from __future__ import annotations

import ast
import importlib.util
import re
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1]
LAUNCH = PKG / 'launch'
EXPECTED_ARGS = {
    'sim.launch.py': {'robot', 'scenario', 'record'},
    'hardware.launch.py': {'robot', 'backend', 'port', 'baudrate', 'bus', 'monitor'},
}
NODES = {('sma_driver', 'driver'), ('sma_control', 'controller'),
         ('sma_kinematics', 'kinematics')}


def _arguments(path: Path) -> dict[str, tuple[str, str]]:
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == 'ARGUMENTS' for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f'{path.name}: no ARGUMENTS table')


def _nodes(path: Path) -> set[tuple[str, str]]:
    text = path.read_text()
    return set(re.findall(r"package='(\w+)', executable='(\w+)'", text))


def _console_scripts() -> set[str]:
    text = (PKG / 'setup.py').read_text()
    return set(re.findall(r"'(\w+) = sma_bringup\.", text))


@pytest.mark.parametrize('name', sorted(EXPECTED_ARGS))
def test_arguments_are_declared_with_defaults_and_documented(name):
    path = LAUNCH / name
    args = _arguments(path)
    assert set(args) == EXPECTED_ARGS[name]
    doc = ast.get_docstring(ast.parse(path.read_text()))
    for arg, (default, text) in args.items():
        assert isinstance(default, str) and text, arg
        assert f'``{arg}``' in doc, f'{name}: argument {arg!r} not documented in the docstring'


@pytest.mark.parametrize('name', sorted(EXPECTED_ARGS))
def test_launch_files_start_the_three_nodes(name):
    assert NODES <= _nodes(LAUNCH / name)


def test_sim_launch_executables_of_this_package_exist():
    ours = {exe for pkg, exe in _nodes(LAUNCH / 'sim.launch.py') if pkg == 'sma_bringup'}
    assert ours == {'scenario', 'record'}
    assert ours <= _console_scripts()


def test_parameter_files_exist_for_every_shipped_robot():
    from sma_description import SHIPPED_ROBOTS
    import yaml

    for robot in SHIPPED_ROBOTS:
        data = yaml.safe_load((PKG / 'config' / f'{robot}.yaml').read_text())
        assert set(data) == {'/**/sma_driver', '/**/sma_controller', '/**/sma_kinematics'}
        for block in data.values():
            assert block['ros__parameters']['robot'] == robot


def test_launch_files_with_launch_installed():
    launch = pytest.importorskip(
        'launch', reason='the ROS 2 launch package is not on PyPI; the launch files are for '
                         'full ROS 2 installs (the static tests above still check them)')
    pytest.importorskip('launch_ros', reason='launch_ros is not installed (full ROS 2 only)')
    for name, expected in EXPECTED_ARGS.items():
        spec = importlib.util.spec_from_file_location(name.replace('.', '_'), LAUNCH / name)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        ld = module.generate_launch_description()
        assert isinstance(ld, launch.LaunchDescription)
        declared = {a.name for a in ld.get_launch_arguments()}
        assert declared == expected
