"""Message definitions (``ros2msg`` schema text) and type hashes from installed interfaces.

The text is built as rosbag2's local message-definition source builds it: the type's own ``.msg``
file, then, for every message type it depends on (each once, in sorted order, depth first),
a line of 80 ``=``, a ``MSG: pkg/Type`` line and that type's ``.msg`` text. The ``.msg`` files are
found in ``<prefix>/share/<pkg>/msg/`` -- through the ament index, or next to the Python package
of the interface (the layout of the ROS 2 wheels). The RIHS01 type hash is read from the
``<Type>.json`` type description rosidl installs beside the ``.msg`` file.
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

from .errors import MessageDefinitionError

DELIMITER = '=' * 80 + '\n'
_TYPE_RE = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$')
_FIELD_TYPE_RE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'})


def split_type(type_name: str) -> tuple[str, str]:
    """``'pkg/msg/Type'`` or ``'pkg/Type'`` -> ``('pkg', 'Type')``."""
    match = _TYPE_RE.match(type_name)
    if match is None:
        raise MessageDefinitionError(f'not a message type name: {type_name!r} '
                                     f"(expected 'pkg/msg/Type')")
    return match.group(1), match.group(2)


@functools.lru_cache(maxsize=None)
def share_directory(package: str, kind: str = 'msg') -> Path:
    """The ``share/<package>`` directory of an installed interface package.

    ``kind`` is the subdirectory it must have: ``'msg'`` (messages) or ``'srv'`` (services).
    """
    candidates: list[Path] = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory(package)))
    except Exception:  # PackageNotFoundError or ament_index_python missing
        pass
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / 'share' / package)
    candidates.append(Path(sys.prefix) / 'share' / package)
    try:
        module = __import__(package)
        # <prefix>/lib/pythonX.Y/site-packages/<pkg>/__init__.py -> <prefix>/share/<pkg>
        candidates.append(Path(module.__file__).resolve().parents[4] / 'share' / package)
    except Exception:
        pass
    for path in candidates:
        if (path / kind).is_dir():
            return path
    raise MessageDefinitionError(f'interface package {package!r} not found (looked in '
                                 f'{[str(c) for c in candidates]!r})')


@functools.lru_cache(maxsize=None)
def _msg_text(package: str, name: str) -> str:
    path = share_directory(package) / 'msg' / f'{name}.msg'
    try:
        return path.read_text(encoding='utf-8')
    except OSError:
        raise MessageDefinitionError(f'no .msg definition for {package}/msg/{name} at '
                                     f'{str(path)!r}') from None


def dependencies(text: str, package: str) -> list[str]:
    """Message types a ``.msg`` text uses, as written (``pkg/Type``), sorted, no primitives."""
    deps: set[str] = set()
    for match in _FIELD_TYPE_RE.finditer(text):
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        deps.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(deps)


def _with_dependencies(text: str, package: str, type_name: str) -> str:
    """``text`` followed by the delimited definitions of every type it depends on."""
    seen: set[tuple[str, str]] = set()

    def append(body: str, pkg: str, depth: int) -> str:
        if depth <= 0:
            raise MessageDefinitionError(f'definition of {type_name!r} nests too deeply')
        out = body
        for dep in dependencies(body, pkg):
            dep_pkg, dep_name = split_type(dep)
            if (dep_pkg, dep_name) in seen:
                continue
            seen.add((dep_pkg, dep_name))
            out += ('\n' + DELIMITER + f'MSG: {dep}\n'
                    + append(_msg_text(dep_pkg, dep_name), dep_pkg, depth - 1))
        return out

    return append(text, package, 50)


@functools.lru_cache(maxsize=None)
def full_text(type_name: str) -> str:
    """The ``ros2msg`` schema text of ``type_name`` with all its dependencies.

    Parameters
    ----------
    type_name : str
        ``'pkg/msg/Type'``.

    Returns
    -------
    str
        The definition text as rosbag2 stores it in an MCAP schema record.
    """
    pkg, name = split_type(type_name)
    return _with_dependencies(_msg_text(pkg, name), pkg, type_name)


_SRV_RE = re.compile(r'^([a-zA-Z0-9_]+)/srv/([a-zA-Z0-9_]+)$')
_SRV_SPLIT_RE = re.compile(r'^---[ \t]*$', re.MULTILINE)


@functools.lru_cache(maxsize=None)
def service_texts(type_name: str) -> tuple[str, str]:
    """The ``ros2msg`` schema texts of a service's request and response, with dependencies.

    Parameters
    ----------
    type_name : str
        ``'pkg/srv/Type'``; its ``.srv`` file is split at the ``---`` line and each half is
        completed as :func:`full_text` completes a message.

    Returns
    -------
    tuple of str
        ``(request_text, response_text)``.
    """
    match = _SRV_RE.match(type_name)
    if match is None:
        raise MessageDefinitionError(f'not a service type name: {type_name!r} '
                                     f"(expected 'pkg/srv/Type')")
    pkg, name = match.group(1), match.group(2)
    path = share_directory(pkg, 'srv') / 'srv' / f'{name}.srv'
    try:
        text = path.read_text(encoding='utf-8')
    except OSError:
        raise MessageDefinitionError(f'no .srv definition for {type_name} at '
                                     f'{str(path)!r}') from None
    parts = _SRV_SPLIT_RE.split(text, maxsplit=1)
    if len(parts) != 2:
        raise MessageDefinitionError(f'{str(path)!r} has no --- line between request and '
                                     f'response')
    request, response = parts[0], parts[1].lstrip('\n')
    return (_with_dependencies(request, pkg, type_name),
            _with_dependencies(response, pkg, type_name))


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The RIHS01 type-description hash of ``type_name`` (from its installed ``.json``)."""
    pkg, name = split_type(type_name)
    path = share_directory(pkg) / 'msg' / f'{name}.json'
    try:
        data = json.loads(path.read_text(encoding='utf-8'))
    except (OSError, ValueError):
        raise MessageDefinitionError(f'no type description for {type_name!r} at '
                                     f'{str(path)!r}') from None
    wanted = f'{pkg}/msg/{name}'
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == wanted:
            return str(entry['hash_string'])
    raise MessageDefinitionError(f'{str(path)!r} has no type hash for {wanted!r}')
