"""Robot descriptions: the shipped robots and user YAML files, loaded and validated.

:func:`load_robot` takes a shipped robot id (:data:`SHIPPED_ROBOTS`) or the path of a YAML file;
:func:`parse_robot_description` validates an already parsed mapping. Every error is a
:class:`~sma_description.errors.RobotDescriptionError` whose message names the bad field and
quotes its value. Keys ending in ``_deg`` are degrees and are converted to radians here, at the
edge. The ``driver`` block's hard limit ``max_wire_temperature_ceiling`` [K] is validated here,
like the wires' ``max_current``, and the ``material`` block by :mod:`sma_description.material`.

The file format is documented field by field in the shipped files under ``robots/``.
"""

from __future__ import annotations

import math
import re
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import yaml

from .errors import RobotDescriptionError
from .material import parse_material
from .model import (MAX_WIRE_TEMPERATURE_CEILING, MODES, SECTION_KINDS, Backbone,
                    RobotDescription, Section, Wire)
from .topology import section_layouts

__all__ = ['SHIPPED_ROBOTS', 'DEFAULT_ROBOT', 'parse_robot_description', 'robot_description_path',
           'load_robot']

SHIPPED_ROBOTS = ('goergen_3wire', 'fish_3segment', 'atbr_tendril')
DEFAULT_ROBOT = 'goergen_3wire'
#: K, lowest accepted ceiling (0 °C): a value below it is taken for one given in °C.
_LOWEST_TEMPERATURE_CEILING = 273.15


_SECTION_KEYS = {'id', 'kind', 'length', 'straight_before', 'spacers', 'backbone'}
_WIRE_KEYS = {'id', 'section', 'angle_deg', 'offset', 'length', 'diameter', 'strands',
              'prestrain', 'max_current'}
_TOP_KEYS = {'id', 'description', 'base_frame', 'mode', 'max_channels_on', 'sections', 'wires'}


def _fail(source: str, where: str, message: str) -> RobotDescriptionError:
    return RobotDescriptionError(f'robot description {source!r}: {where}: {message}')


def _number(source: str, where: str, value: Any, *, positive: bool = False,
            non_negative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(source, where, f'must be a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise _fail(source, where, f'must be finite, got {value!r}')
    if positive and value <= 0.0:
        raise _fail(source, where, f'must be > 0, got {value!r}')
    if non_negative and value < 0.0:
        raise _fail(source, where, f'must be >= 0, got {value!r}')
    return value


def _fraction(source: str, where: str, value: Any) -> float:
    value = _number(source, where, value, non_negative=True)
    if value >= 1.0:
        raise _fail(source, where, f'must be a strain in [0, 1), got {value!r}')
    return value


def _integer(source: str, where: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _fail(source, where, f'must be an integer, got {value!r}')
    if value < minimum:
        raise _fail(source, where, f'must be >= {minimum}, got {value!r}')
    return value


_ID_RE = re.compile(r'[A-Za-z0-9_]+')


def _identifier(source: str, where: str, value: Any) -> str:
    if not isinstance(value, str) or not _ID_RE.fullmatch(value):
        raise _fail(source, where, f'must be a non-empty identifier [A-Za-z0-9_], got {value!r}')
    return value


def _backbone(source: str, where: str, raw: Any) -> Backbone:
    if not isinstance(raw, Mapping):
        raise _fail(source, where, f'must be a mapping, got {raw!r}')
    shape = raw.get('shape')
    modulus = _number(source, f'{where}.modulus', raw.get('modulus'), positive=True)
    if shape == 'rod':
        return Backbone('rod', modulus,
                        diameter=_number(source, f'{where}.diameter', raw.get('diameter'),
                                         positive=True))
    if shape == 'strip':
        return Backbone('strip', modulus,
                        width=_number(source, f'{where}.width', raw.get('width'), positive=True),
                        thickness=_number(source, f'{where}.thickness', raw.get('thickness'),
                                          positive=True))
    raise _fail(source, f'{where}.shape', f"must be 'rod' or 'strip', got {shape!r}")


def parse_robot_description(raw: Any, source: str = '<memory>') -> RobotDescription:
    """Validate a robot description given as a mapping (the parsed YAML).

    Raises
    ------
    RobotDescriptionError
        With a message naming the bad field and quoting its value.
    """
    if not isinstance(raw, Mapping):
        raise _fail(source, 'top level', f'must be a mapping, got {type(raw).__name__}')
    for key in ('id', 'sections', 'wires'):
        if key not in raw:
            raise _fail(source, key, 'missing')
    robot_id = _identifier(source, 'id', raw['id'])
    mode = raw.get('mode', 'closed_loop')
    if mode not in MODES:
        raise _fail(source, 'mode', f'must be one of {MODES}, got {mode!r}')
    base_frame = raw.get('base_frame', 'base_link')
    if not isinstance(base_frame, str) or not base_frame:
        raise _fail(source, 'base_frame', f'must be a non-empty string, got {base_frame!r}')

    raw_sections = raw['sections']
    if not isinstance(raw_sections, list) or not raw_sections:
        raise _fail(source, 'sections', f'must be a non-empty list, got {raw_sections!r}')
    sections = []
    for i, rs in enumerate(raw_sections):
        where = f'sections[{i}]'
        if not isinstance(rs, Mapping):
            raise _fail(source, where, f'must be a mapping, got {rs!r}')
        if 'id' not in rs:
            raise _fail(source, f'{where}.id', 'missing')
        sid = _identifier(source, f'{where}.id', rs['id'])
        kind = rs.get('kind')
        if kind not in SECTION_KINDS:
            raise _fail(source, f'{where}.kind', f'must be one of {SECTION_KINDS}, got {kind!r}')
        if 'length' not in rs:
            raise _fail(source, f'{where}.length', 'missing')
        backbone = None
        if kind != 'tendril':
            if 'backbone' not in rs:
                raise _fail(source, f'{where}.backbone', 'missing')
            backbone = _backbone(source, f'{where}.backbone', rs['backbone'])
        sections.append(Section(
            id=sid, kind=kind,
            length=_number(source, f'{where}.length', rs['length'], positive=True),
            straight_before=_number(source, f'{where}.straight_before',
                                    rs.get('straight_before', 0.0), non_negative=True),
            spacers=_integer(source, f'{where}.spacers', rs.get('spacers', 2), 2),
            backbone=backbone,
            extra={k: v for k, v in rs.items() if k not in _SECTION_KEYS}))
    section_ids = [s.id for s in sections]
    if len(set(section_ids)) != len(section_ids):
        dup = sorted({i for i in section_ids if section_ids.count(i) > 1})
        raise _fail(source, 'sections',
                    f'ids must be unique, got duplicates {dup!r} in {section_ids!r}')

    raw_wires = raw['wires']
    if not isinstance(raw_wires, list) or not raw_wires:
        raise _fail(source, 'wires', f'must be a non-empty list, got {raw_wires!r}')
    wires = []
    for i, rw in enumerate(raw_wires):
        where = f'wires[{i}]'
        if not isinstance(rw, Mapping):
            raise _fail(source, where, f'must be a mapping, got {rw!r}')
        for key in ('id', 'section', 'angle_deg', 'max_current'):
            if key not in rw:
                raise _fail(source, f'{where}.{key}', 'missing')
        wid = _identifier(source, f'{where}.id', rw['id'])
        if rw['section'] not in section_ids:
            raise _fail(source, f'{where}.section',
                        f'must name one of the sections {section_ids!r}, got {rw["section"]!r}')
        kind = sections[section_ids.index(rw['section'])].kind
        geometric = kind != 'tendril'
        if kind == 'planar':
            angle = _number(source, f'{where}.angle_deg', rw['angle_deg'])
            if abs(math.sin(math.radians(angle))) > 1e-9:
                raise _fail(source, f'{where}.angle_deg',
                            f'a wire of planar section {rw["section"]!r} must lie in the x-z '
                            f'plane (0 or 180), got {angle!r}')
        wire = Wire(
            id=wid, section=rw['section'],
            angle=math.radians(_number(source, f'{where}.angle_deg', rw['angle_deg'])),
            max_current=_number(source, f'{where}.max_current', rw['max_current'],
                                positive=True),
            offset=_number(source, f'{where}.offset', rw.get('offset', 0.0),
                           positive=geometric, non_negative=True),
            length=_number(source, f'{where}.length', rw.get('length', 0.0),
                           positive=geometric, non_negative=True),
            diameter=_number(source, f'{where}.diameter', rw.get('diameter', 0.0),
                             positive=geometric, non_negative=True),
            strands=_integer(source, f'{where}.strands', rw.get('strands', 1), 1),
            prestrain=_fraction(source, f'{where}.prestrain', rw.get('prestrain', 0.0)),
            extra={k: v for k, v in rw.items() if k not in _WIRE_KEYS})
        wires.append(wire)
    wire_ids = [w.id for w in wires]
    if len(set(wire_ids)) != len(wire_ids):
        dup = sorted({w for w in wire_ids if wire_ids.count(w) > 1})
        raise _fail(source, 'wires', f'ids must be unique, got duplicates {dup!r} in {wire_ids!r}')
    for s in sections:
        count = sum(1 for w in wires if w.section == s.id)
        need = {'spatial': 2, 'planar': 1, 'tendril': 3}[s.kind]
        if count < need:
            raise _fail(source, f'sections[{section_ids.index(s.id)}]',
                        f'{s.kind} section {s.id!r} needs at least {need} wires, has {count}')

    tendril = raw.get('tendril')
    for w in wires:
        if sections[section_ids.index(w.section)].kind == 'tendril' and w.offset <= 0.0:
            if not isinstance(tendril, Mapping):
                raise _fail(source, 'tendril', f'missing: tendril zone {w.id!r} needs '
                            'tendril.coil_radius (or its own offset)')
            _number(source, 'tendril.coil_radius', tendril.get('coil_radius'), positive=True)

    driver = raw.get('driver')
    if driver is not None and not isinstance(driver, Mapping):
        raise _fail(source, 'driver', f'must be a mapping, got {driver!r}')
    ceiling = _number(source, 'driver.max_wire_temperature_ceiling',
                      (driver or {}).get('max_wire_temperature_ceiling',
                                         MAX_WIRE_TEMPERATURE_CEILING))
    if ceiling <= _LOWEST_TEMPERATURE_CEILING:
        raise _fail(source, 'driver.max_wire_temperature_ceiling',
                    f'must be a temperature in K above {_LOWEST_TEMPERATURE_CEILING} '
                    f'(0 degC), got {ceiling!r}')

    max_on = _integer(source, 'max_channels_on', raw.get('max_channels_on', len(wires)), 1)
    if max_on > len(wires):
        raise _fail(source, 'max_channels_on',
                    f'must not exceed the number of wires ({len(wires)}), got {max_on!r}')
    return RobotDescription(
        id=robot_id, base_frame=base_frame, mode=mode, max_channels_on=max_on,
        sections=tuple(sections), wires=tuple(wires), source=source,
        description=str(raw.get('description', '')).strip(),
        blocks={k: v for k, v in raw.items() if k not in _TOP_KEYS},
        max_wire_temperature_ceiling=ceiling,
        material=parse_material(raw['material'], source) if 'material' in raw else None,
        topology=section_layouts(sections, wires))


def robot_description_path(robot: str) -> Path:
    """Path of the YAML file for ``robot``: a shipped robot id or a file path."""
    if not isinstance(robot, (str, Path)) or not str(robot):
        raise RobotDescriptionError(
            f'robot must be a shipped robot id {SHIPPED_ROBOTS} or a .yaml path, got {robot!r}')
    if robot in SHIPPED_ROBOTS:
        return Path(str(resources.files('sma_description') / 'robots' / f'{robot}.yaml'))
    path = Path(robot).expanduser()
    if path.suffix not in ('.yaml', '.yml'):
        raise RobotDescriptionError(
            f'robot {robot!r}: not a shipped robot {SHIPPED_ROBOTS} nor a .yaml file path')
    return path


def load_robot(robot: str = DEFAULT_ROBOT) -> RobotDescription:
    """Load and validate a robot description by shipped id or YAML file path.

    Raises
    ------
    RobotDescriptionError
        When the file is missing, is not YAML, or a field is bad (the message names it).
    """
    path = robot_description_path(robot)
    try:
        text = path.read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, 'strerror', None) or str(exc)
        raise RobotDescriptionError(
            f'robot description {str(path)!r}: cannot read: {reason}') from exc
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise RobotDescriptionError(
            f'robot description {str(path)!r}: not valid YAML: {exc}') from exc
    return parse_robot_description(raw, source=str(path))
