"""The workspace's dependency graph: what each package may import, and that it says so.

The allowed edges between the workspace's packages are written down here, once
(:data:`ALLOWED`); the README's architecture section shows the same graph (a test compares
them). Every import of another package -- a workspace package, a ROS package or a Python
library with a rosdep key -- found anywhere in a package's modules (functions included) must be
declared in its ``package.xml`` (``depend`` / ``exec_depend``; for its tests and its pytest
plugins in ``<package>/testing`` also ``test_depend``), so that ``rosdep install`` on a robot
computer installs what the code needs.

Rules besides the edges: the driver never imports the simulator (only its tests do), the
controller package imports it only in its calibration tool, and the pure packages (robot
description, hardware interface, bag library) import nothing of ROS but what is listed. No
module of the workspace imports a deprecated path (the re-export shims of the layering step).
"""

from __future__ import annotations

import ast
import re
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'

#: The allowed edges, package -> the workspace packages it may import (code and tests alike,
#: except where :data:`TEST_ONLY` and :data:`ONLY_IN` say otherwise). Read as
#: "description <- everyone; hardware_interface <- driver, sim_hw; common <- the packages with
#: nodes and tools; kinematics <- sim_hw, driver, control; bag <- bringup; bringup uses all".
ALLOWED: dict[str, set[str]] = {
    'sma_description': set(),
    'sma_hardware_interface': set(),
    'sma_common': set(),
    'sma_bag': set(),
    'sma_kinematics': {'sma_description', 'sma_common'},
    'sma_sim_hw': {'sma_description', 'sma_hardware_interface', 'sma_kinematics',
                   'sma_common'},
    'sma_driver': {'sma_description', 'sma_hardware_interface', 'sma_kinematics',
                   'sma_common'},
    'sma_control': {'sma_description', 'sma_kinematics', 'sma_common', 'sma_sim_hw'},
    'sma_bringup': {'sma_description', 'sma_hardware_interface', 'sma_kinematics',
                    'sma_common', 'sma_sim_hw', 'sma_driver', 'sma_control', 'sma_bag'},
}
#: Edges allowed in a package's tests only: the driver is tested on the simulated hardware
#: (and closes the shipped control loops through the firmware image).
TEST_ONLY: dict[str, set[str]] = {'sma_driver': {'sma_sim_hw', 'sma_control'}}
#: Dependencies needed at run time without an import: the sim runner starts the driver on
#: the simulated hardware (backend ``sim``, found through an entry point).
RUNTIME_ONLY: dict[str, set[str]] = {'sma_bringup': {'sma_sim_hw'}}
#: (package, imported package) -> the only modules of the package that may import it.
ONLY_IN: dict[tuple[str, str], set[str]] = {
    ('sma_control', 'sma_sim_hw'): {'sma_control.calibration'},
}

#: Python modules of ROS packages and libraries -> their rosdep keys.
ROSDEP = {
    'rclpy': 'rclpy', 'ament_index_python': 'ament_index_python',
    'launch': 'launch', 'launch_ros': 'launch_ros',
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
    'serial': 'python3-serial', 'smbus2': 'python3-smbus2', 'mcap': 'python3-mcap',
    'rosbags': 'python3-rosbags', 'matplotlib': 'python3-matplotlib',
    'pytest': 'python3-pytest', 'hypothesis': 'python3-hypothesis',
}
INTERFACES = ('std_msgs', 'sensor_msgs', 'geometry_msgs', 'nav_msgs', 'visualization_msgs',
              'diagnostic_msgs', 'std_srvs', 'rosgraph_msgs', 'rcl_interfaces', 'lifecycle_msgs',
              'builtin_interfaces')
ROSDEP.update({name: name for name in INTERFACES})

#: The deprecated re-export modules of the layering step (and the names that moved out of
#: modules that stay): nothing of the workspace may import them.
DEPRECATED_MODULES = {'sma_kinematics.robot_description', 'sma_kinematics.runtime',
                      'sma_kinematics.parameters', 'sma_sim_hw.board_protocol',
                      'sma_driver.backends.base', 'sma_driver.backends.sim', 'sma_bringup.bag'}
DEPRECATED_NAMES = {
    'sma_kinematics.errors': {'RobotDescriptionError'},
    'sma_sim_hw.parameters': {'Material', 'load_material'},
    'sma_driver.errors': {'BackendError', 'BackendUnavailable', 'CommandRejected'},
    'sma_driver.backends': {'BACKENDS', 'Backend', 'Health', 'HealthLevel', 'Sample'},
}
SHIMS = {'src/sma_kinematics/sma_kinematics/robot_description.py',
         'src/sma_kinematics/sma_kinematics/runtime.py',
         'src/sma_kinematics/sma_kinematics/parameters.py',
         'src/sma_sim_hw/sma_sim_hw/board_protocol.py',
         'src/sma_driver/sma_driver/backends/base.py',
         'src/sma_driver/sma_driver/backends/sim.py',
         'src/sma_bringup/sma_bringup/bag/__init__.py'}

PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / 'package.xml').is_file())


def _imports(path: Path) -> list[tuple[str, tuple[str, ...], int]]:
    """(module, names, line) of every absolute import in ``path``."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.Import):
            out += [(a.name, (), node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.module, tuple(a.name for a in node.names), node.lineno))
    return out


def _module_name(package: str, path: Path) -> str:
    rel = path.relative_to(SRC / package).with_suffix('')
    parts = rel.parts[:-1] if rel.parts[-1] == '__init__' else rel.parts
    return '.'.join(parts)


def _sources(package: str) -> dict[str, list[Path]]:
    """The package's modules ('code') and its tests with its pytest plugins ('test': the
    ``<package>/testing`` modules, which pytest loads and no node imports)."""
    root = SRC / package
    testing = root / package / 'testing'
    code = [p for p in sorted((root / package).rglob('*.py')) if testing not in p.parents]
    tests = sorted((root / 'test').rglob('*.py')) if (root / 'test').is_dir() else []
    return {'code': code, 'test': sorted(testing.rglob('*.py')) + tests}


def _declared(package: str) -> dict[str, set[str]]:
    tree = ElementTree.parse(SRC / package / 'package.xml')
    kinds = {'exec': {'depend', 'exec_depend', 'build_export_depend'},
             'test': {'depend', 'exec_depend', 'test_depend'}}
    return {kind: {e.text.strip() for e in tree.getroot() if e.tag in tags and e.text}
            for kind, tags in kinds.items()}


def _edges(package: str, kind: str) -> dict[str, list[str]]:
    """Imported workspace packages -> where (``file:line``)."""
    out: dict[str, list[str]] = {}
    for path in _sources(package)[kind]:
        for module, _, line in _imports(path):
            top = module.split('.')[0]
            if top in PACKAGES and top != package:
                out.setdefault(top, []).append(f'{path.relative_to(ROOT)}:{line}')
    return out


def test_every_package_is_in_the_rules():
    assert set(PACKAGES) == set(ALLOWED), (sorted(set(PACKAGES) ^ set(ALLOWED)))


def test_the_rules_have_no_cycle():
    seen: dict[str, int] = {}

    def visit(pkg: str, path: tuple[str, ...]) -> None:
        assert pkg not in path, f'cycle: {" -> ".join(path + (pkg,))}'
        for dep in sorted(ALLOWED[pkg]):
            visit(dep, path + (pkg,))
        seen[pkg] = 1
    for pkg in ALLOWED:
        visit(pkg, ())


@pytest.mark.parametrize('package', PACKAGES)
def test_imports_of_workspace_packages_follow_the_allowed_edges(package):
    bad = []
    for kind in ('code', 'test'):
        allowed = ALLOWED[package] | (TEST_ONLY.get(package, set()) if kind == 'test' else set())
        for dep, where in sorted(_edges(package, kind).items()):
            if dep not in allowed:
                bad.append(f'{package} ({kind}) imports {dep}: {where[:3]}')
    assert not bad, '\n'.join(bad)


@pytest.mark.parametrize('package', PACKAGES)
def test_module_restricted_edges(package):
    bad = []
    for (pkg, dep), modules in ONLY_IN.items():
        if pkg != package:
            continue
        for path in _sources(package)['code']:
            if any(m.split('.')[0] == dep for m, _, _ in _imports(path)) and \
                    _module_name(package, path) not in modules:
                bad.append(f'{_module_name(package, path)} imports {dep} (only {modules})')
    assert not bad, '\n'.join(bad)


def test_the_driver_code_never_imports_the_simulator():
    where = _edges('sma_driver', 'code').get('sma_sim_hw', [])
    assert not where, where


@pytest.mark.parametrize('package', PACKAGES)
def test_every_import_is_declared_in_package_xml(package):
    declared = _declared(package)
    missing = []
    for kind in ('code', 'test'):
        for path in _sources(package)[kind]:
            for module, _, line in _imports(path):
                top = module.split('.')[0]
                key = top if top in PACKAGES else ROSDEP.get(top)
                if key is None or top == package:
                    continue
                if key not in declared['exec' if kind == 'code' else 'test']:
                    missing.append(f'{key} ({path.relative_to(ROOT)}:{line})')
    assert not missing, (f'{package}/package.xml does not declare: '
                         + ', '.join(sorted(set(missing))))


@pytest.mark.parametrize('package', PACKAGES)
def test_declared_workspace_dependencies_are_used(package):
    """A declared workspace dependency that nothing imports is a wrong edge in the graph."""
    declared = _declared(package)
    used = set(_edges(package, 'code')) | set(_edges(package, 'test'))
    unused = {d for d in declared['test'] if d in PACKAGES} - used - \
        RUNTIME_ONLY.get(package, set())
    assert not unused, f'{package} declares {sorted(unused)} but imports none of them'


def test_no_module_of_the_workspace_uses_a_deprecated_path():
    bad = []
    files = [p for pkg in PACKAGES for kind in _sources(pkg).values() for p in kind]
    files += sorted((ROOT / 'test').rglob('*.py')) + sorted((ROOT / 'benchmarks').glob('*.py'))
    files += [ROOT / 'conftest.py', ROOT / 'firmware' / 'test' / 'make_vectors.py']
    for path in files:
        rel = str(path.relative_to(ROOT))
        if rel in SHIMS or rel == 'test/test_deprecated_paths.py':
            continue
        for module, names, line in _imports(path):
            if any(module == d or module.startswith(d + '.') for d in DEPRECATED_MODULES):
                bad.append(f'{rel}:{line}: {module}')
            moved = DEPRECATED_NAMES.get(module, set()) & set(names)
            if moved:
                bad.append(f'{rel}:{line}: {module} {sorted(moved)}')
            if module in {d.rpartition('.')[0] for d in DEPRECATED_MODULES} and \
                    set(names) & {d.rpartition('.')[2] for d in DEPRECATED_MODULES
                                  if d.rpartition('.')[0] == module}:
                bad.append(f'{rel}:{line}: from {module} import {names}')
    assert not bad, '\n'.join(bad)


def test_readme_shows_the_dependency_graph_of_the_package_xml_files():
    """The README's architecture table lists, per package, the workspace packages its
    package.xml declares (exec); they must be the real ones."""
    text = (ROOT / 'README.md').read_text(encoding='utf-8')
    rows = dict(re.findall(r'^\| `(sma_\w+)` \| ([^|]*) \|', text, flags=re.M))
    assert set(rows) == set(PACKAGES), sorted(set(rows) ^ set(PACKAGES))
    for package in PACKAGES:
        shown = set(re.findall(r'sma_\w+', rows[package]))
        declared = {d for d in _declared(package)['exec'] if d in PACKAGES}
        assert shown == declared, (package, sorted(shown), sorted(declared))
