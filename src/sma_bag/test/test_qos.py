"""QoS profiles: rosbag2's YAML forms and its adaptation rules for recording and playback."""

from __future__ import annotations

import pytest
import yaml

from sma_bag import qos as bq
from sma_bag.errors import QosError

INF = {'sec': 9223372036, 'nsec': 854775807}


def test_profile_dict_is_rosbag2_v9_form():
    d = bq.QosProfile(history='keep_last', depth=7, durability='transient_local').to_dict()
    assert list(d) == ['history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
                       'liveliness', 'liveliness_lease_duration',
                       'avoid_ros_namespace_conventions']
    assert d['history'] == 'keep_last' and d['depth'] == 7
    assert d['durability'] == 'transient_local'
    # RMW_DURATION_INFINITE = 2**63 - 1 ns = 9223372036 s + 854775807 ns
    assert d['deadline'] == INF and d['lifespan'] == INF


def test_yaml_string_round_trip():
    profiles = [bq.QosProfile(reliability='best_effort', deadline=1_500_000_000),
                bq.QosProfile(history='unknown', depth=0)]
    text = bq.profiles_to_yaml(profiles)
    assert isinstance(text, str) and text.startswith('- history: keep_last')
    assert bq.profiles_from_yaml(text) == profiles
    assert yaml.safe_load(text)[0]['deadline'] == {'sec': 1, 'nsec': 500_000_000}


def test_v8_integer_form_and_foxy_infinity_are_read():
    v8 = ('- history: 3\n  depth: 0\n  reliability: 2\n  durability: 1\n'
          '  deadline: {sec: 2147483647, nsec: 4294967295}\n'
          '  lifespan: {sec: 2147483647, nsec: 4294967295}\n  liveliness: 1\n'
          '  liveliness_lease_duration: {sec: 0, nsec: 0}\n'
          '  avoid_ros_namespace_conventions: false\n')
    (p,) = bq.profiles_from_yaml(v8)
    assert (p.history, p.reliability, p.durability, p.liveliness) == (
        'unknown', 'best_effort', 'transient_local', 'automatic')
    assert p.deadline == bq.INFINITE_NS and p.liveliness_lease_duration == 0


def test_empty_offers_give_empty_string_and_list():
    assert bq.profiles_to_yaml([]) == ''
    assert bq.profiles_from_yaml('') == [] and bq.profiles_from_yaml(None) == []


@pytest.mark.parametrize('offers, expected', [
    ([('reliable', 'volatile')], ('reliable', 'volatile')),
    ([('reliable', 'transient_local'), ('reliable', 'transient_local')],
     ('reliable', 'transient_local')),
    ([('reliable', 'volatile'), ('best_effort', 'volatile')], ('best_effort', 'volatile')),
    ([('reliable', 'transient_local'), ('reliable', 'volatile')], ('reliable', 'volatile')),
], ids=['reliable', 'all-latched', 'mixed-reliability', 'mixed-durability'])
def test_request_adapts_to_publishers_like_rosbag2(offers, expected):
    profiles = [bq.QosProfile(reliability=r, durability=d) for r, d in offers]
    request, warnings = bq.adapt_request_to_offers(profiles)
    assert (request.reliability, request.durability) == expected
    mixed = len({o[0] for o in offers}) > 1 or len({o[1] for o in offers}) > 1
    assert bool(warnings) == mixed


def test_playback_offer_keeps_common_profile_with_default_history():
    recorded = [bq.QosProfile(history='unknown', depth=0, reliability='best_effort',
                              durability='transient_local')] * 2
    offer, warnings = bq.adapt_offer_to_recorded_offers(recorded)
    assert (offer.reliability, offer.durability) == ('best_effort', 'transient_local')
    assert (offer.history, offer.depth) == ('keep_last', 10) and not warnings


def test_playback_offer_falls_back_to_default_when_publishers_differed():
    recorded = [bq.QosProfile(reliability='best_effort'), bq.QosProfile()]
    offer, warnings = bq.adapt_offer_to_recorded_offers(recorded)
    assert offer == bq.QosProfile() and warnings


def test_override_parsing():
    topic, fields = bq.parse_override('/a/b:reliability=best_effort,depth=5,deadline=0.25')
    assert topic == '/a/b'
    assert fields == {'reliability': 'best_effort', 'depth': 5, 'deadline': 250_000_000}
    assert bq.apply_override(bq.QosProfile(), fields).depth == 5


@pytest.mark.parametrize('text, match', [
    ('nocolon', 'TOPIC:KEY=VALUE'),
    ('/a:reliability=sometimes', 'sometimes'),
    ('/a:colour=red', 'colour'),
    ('/a:depth=many', 'many'),
], ids=['no-colon', 'bad-policy', 'unknown-field', 'bad-depth'])
def test_bad_override_is_rejected_with_the_value(text, match):
    with pytest.raises(QosError, match=match):
        bq.parse_override(text)


def test_bad_profile_field_names_value():
    with pytest.raises(ValueError, match="'fast'"):
        bq.QosProfile(reliability='fast')
    with pytest.raises(QosError, match="lacks the field 'reliability'"):
        bq.QosProfile.from_dict({'history': 'keep_last'})
