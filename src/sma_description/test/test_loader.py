"""The shipped robot descriptions and the loader's validation of bad files."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
import yaml

from sma_description import (SHIPPED_ROBOTS, load_robot, parse_robot_description,
                             robot_description_path)
from sma_description.errors import RobotDescriptionError


def test_goergen_ids_order_and_geometry():
    d = load_robot('goergen_3wire')
    assert d.section_ids == ('s1',)
    assert d.wire_ids == ('w1', 'w2', 'w3')
    assert [round(math.degrees(w.angle)) for w in d.wires] == [0, 120, 240]
    assert d.sections[0].length == 0.1 and d.sections[0].guided_segments == 10
    assert d.wires[0].offset == pytest.approx(4.1e-3)
    assert d.sections[0].backbone.second_moment == pytest.approx(math.pi * 0.8e-3 ** 4 / 64)
    assert d.mode == 'closed_loop' and d.max_channels_on == 3


def test_fish_ids_order_and_planar_pairs():
    d = load_robot('fish_3segment')
    assert d.section_ids == ('s1', 's2', 's3')
    assert d.wire_ids == ('s1_left', 's1_right', 's2_left', 's2_right', 's3_left', 's3_right')
    assert all(s.planar for s in d.sections)
    assert [w.id for w in d.wires_of('s2')] == ['s2_left', 's2_right']
    assert [round(math.degrees(w.angle)) for w in d.wires_of('s1')] == [0, 180]


def test_atbr_ids_order_and_feed_forward():
    d = load_robot('atbr_tendril')
    assert d.section_ids == tuple(f's{i}' for i in range(1, 6))
    assert d.wire_ids == tuple(f's{i}_z{j}' for i in range(1, 6) for j in range(1, 4))
    assert d.mode == 'feed_forward' and d.max_channels_on == 1
    assert d.wires[0].extra['c1'] == 0.465
    assert d.block('tendril')['coil_radius'] == pytest.approx(2.325e-3)


def test_default_and_path_loading_agree(tmp_path):
    d = load_robot()
    assert d.id == 'goergen_3wire'
    copy_path = tmp_path / 'mine.yaml'
    copy_path.write_text(Path(robot_description_path('goergen_3wire')).read_text())
    assert load_robot(str(copy_path)).wire_ids == d.wire_ids


@pytest.fixture
def raw():
    text = Path(robot_description_path('goergen_3wire')).read_text()
    return yaml.safe_load(text)


def _bad(raw, edit):
    r = copy.deepcopy(raw)
    edit(r)
    return r


@pytest.mark.parametrize('edit, match', [
    (lambda r: r.pop('sections'), r'sections: missing'),
    (lambda r: r['sections'][0].pop('length'), r'sections\[0\]\.length: missing'),
    (lambda r: r['wires'][1].pop('angle_deg'), r'wires\[1\]\.angle_deg: missing'),
    (lambda r: r['sections'][0].update(length='long'), r'sections\[0\]\.length: must be a number'),
    (lambda r: r['sections'][0].update(length=-0.1), r'sections\[0\]\.length: must be > 0'),
    (lambda r: r['wires'][0].update(max_current=True), r'wires\[0\]\.max_current: must be a num'),
    (lambda r: r['sections'][0].update(spacers=2.5), r'sections\[0\]\.spacers: must be an int'),
    (lambda r: r['sections'][0].update(kind='bendy'), r'sections\[0\]\.kind: must be one of'),
    (lambda r: r['wires'][2].update(section='s9'), r"wires\[2\]\.section: .*'s9'"),
    (lambda r: r['wires'][2].update(id='w1'), r"wires: ids must be unique, .* \['w1'\]"),
    (lambda r: r['sections'].append(dict(r['sections'][0])),
     r"sections: ids must be unique, got duplicates \['s1'\]"),
    (lambda r: r['wires'][0].update(id='w 1'), r'wires\[0\]\.id: must be a non-empty identifier'),
    (lambda r: r['wires'][0].update(prestrain=1.5), r'wires\[0\]\.prestrain: must be a strain'),
    (lambda r: r['sections'][0]['backbone'].update(shape='tube'),
     r'sections\[0\]\.backbone\.shape'),
    (lambda r: r.update(max_channels_on=9), r'max_channels_on: must not exceed'),
    (lambda r: r.update(mode='fast'), r'mode: must be one of'),
    (lambda r: r.update(wires=r['wires'][:1]), r'needs at least 2 wires'),
], ids=['no-sections', 'no-length', 'no-angle', 'length-type', 'length-sign', 'bool-current',
        'float-spacers', 'kind', 'unknown-section', 'dup-wire', 'dup-section', 'bad-id',
        'prestrain', 'shape', 'max-on', 'mode', 'too-few-wires'])
def test_bad_fields_raise_naming_the_field(raw, edit, match):
    with pytest.raises(RobotDescriptionError, match=match):
        parse_robot_description(_bad(raw, edit), source='test')


def test_planar_wire_off_plane_raises():
    text = Path(robot_description_path('fish_3segment')).read_text()
    r = yaml.safe_load(text)
    r['wires'][1]['angle_deg'] = 90.0
    with pytest.raises(RobotDescriptionError, match=r'wires\[1\]\.angle_deg: .*x-z plane'):
        parse_robot_description(r)


def test_tendril_without_coil_radius_raises():
    text = Path(robot_description_path('atbr_tendril')).read_text()
    r = yaml.safe_load(text)
    del r['tendril']['coil_radius']
    with pytest.raises(RobotDescriptionError, match=r'tendril\.coil_radius'):
        parse_robot_description(r)


def test_not_yaml_raises(tmp_path):
    p = tmp_path / 'broken.yaml'
    p.write_text('id: [unclosed\n  - : :')
    with pytest.raises(RobotDescriptionError, match='not valid YAML'):
        load_robot(str(p))


def test_yaml_that_is_not_a_mapping_raises(tmp_path):
    p = tmp_path / 'list.yaml'
    p.write_text('- 1\n- 2\n')
    with pytest.raises(RobotDescriptionError, match='top level: must be a mapping'):
        load_robot(str(p))


def test_missing_file_raises(tmp_path):
    with pytest.raises(RobotDescriptionError, match=r"nope\.yaml.*cannot read"):
        load_robot(str(tmp_path / 'nope.yaml'))


@pytest.mark.parametrize('robot', ['not_a_robot', 42, ''])
def test_unknown_robot_id_raises(robot):
    with pytest.raises(RobotDescriptionError, match='shipped robot'):
        load_robot(robot)


@pytest.mark.parametrize('robot', SHIPPED_ROBOTS)
def test_shipped_wires_reference_their_sections_in_order(robot):
    d = load_robot(robot)
    order = [d.section_ids.index(w.section) for w in d.wires]
    assert order == sorted(order)
