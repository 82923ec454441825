"""Section topology, derived once by the loader."""

from __future__ import annotations

import pytest
import yaml

from sma_description import (SectionTopology, load_robot, parse_robot_description,
                             robot_description_path)


def test_goergen_is_one_spatial_section_of_three_wires():
    (s1,) = load_robot('goergen_3wire').topology
    assert (s1.index, s1.id, s1.topology, s1.wires, s1.pair) == \
        (0, 's1', SectionTopology.SPATIAL, (0, 1, 2), None)


def test_fish_sections_are_antagonistic_pairs_plus_wire_first():
    d = load_robot('fish_3segment')
    assert [s.topology for s in d.topology] == [SectionTopology.PAIR] * 3
    assert d.pairs == {0: (0, 1), 1: (2, 3), 2: (4, 5)}
    for s in d.topology:
        plus, minus = s.pair
        assert d.wires[plus].id.endswith('_left') and d.wires[minus].id.endswith('_right')


def test_pair_order_follows_the_angle_not_the_file_order():
    raw = yaml.safe_load(robot_description_path('fish_3segment').read_text())
    raw['wires'][0], raw['wires'][1] = raw['wires'][1], raw['wires'][0]
    d = parse_robot_description(raw)
    assert d.pairs[0] == (1, 0)


def test_tendril_sections_are_tendril():
    d = load_robot('atbr_tendril')
    assert {s.topology for s in d.topology} == {SectionTopology.TENDRIL}
    assert [len(s.wires) for s in d.topology] == [3] * 5
    assert d.pairs == {}


def test_a_single_wire_planar_section_is_planar_not_a_pair():
    raw = yaml.safe_load(robot_description_path('fish_3segment').read_text())
    raw['wires'] = [w for w in raw['wires'] if w['id'] != 's1_right']
    raw['max_channels_on'] = 5
    d = parse_robot_description(raw)
    assert d.topology[0].topology is SectionTopology.PLANAR and d.topology[0].pair is None
    assert sorted(d.pairs) == [1, 2]


@pytest.mark.parametrize('robot', ['goergen_3wire', 'fish_3segment', 'atbr_tendril'])
def test_every_wire_belongs_to_exactly_one_layout(robot):
    d = load_robot(robot)
    seen = sorted(j for s in d.topology for j in s.wires)
    assert seen == list(range(len(d.wires)))
