"""QoS profiles as rosbag2 stores them, and its rules to adapt them when recording and playing.

Pure Python (no rclpy): the recorder and the player convert to and from ``rclpy.qos.QoSProfile``
at their edges. The YAML form is the one rosbag2 (Jazzy, metadata version 9) writes: policies as
lower-case names (``keep_last``, ``reliable``, ``transient_local``, ``automatic``), durations as
``{sec, nsec}`` mappings, infinity as ``sec: 9223372036, nsec: 854775807``. Version 8 and older
bags store the policies as the rmw enum integers; both are read.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Iterable, Mapping, Sequence

import yaml

from .errors import QosError

#: rmw's RMW_DURATION_INFINITE, int64 max nanoseconds.
INFINITE_NS = 2**63 - 1
#: Infinity as bags recorded with Foxy-era rmw implementations wrote it; read as INFINITE_NS.
_FOXY_INFINITE = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF),
                  (0x7FFFFFFFFFFFFFFF // 10**9, 0x7FFFFFFFFFFFFFFF % 10**9)}

# rmw enum values (rmw/types.h) and their rosbag2 v9 names.
HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
               4: 'best_available'}
DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
              4: 'best_available'}
LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
              5: 'best_available'}
_POLICIES = {'history': HISTORY, 'reliability': RELIABILITY, 'durability': DURABILITY,
             'liveliness': LIVELINESS}
_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
#: rmw_qos_profile_default depth, used for the history of played-back publishers.
DEFAULT_DEPTH = 10


@dataclasses.dataclass(frozen=True)
class QosProfile:
    """One QoS profile: policies by rosbag2 v9 name, durations in nanoseconds.

    Attributes
    ----------
    history, reliability, durability, liveliness : str
        Policy names as in :data:`HISTORY`, :data:`RELIABILITY`, ... (``'keep_last'``, ...).
    depth : int
        History depth [messages] (0 when the history is unknown, as publishers report it).
    deadline, lifespan, liveliness_lease_duration : int
        Durations [ns]; :data:`INFINITE_NS` is infinite.
    avoid_ros_namespace_conventions : bool
        The rmw flag of the same name.
    """

    history: str = 'keep_last'
    depth: int = DEFAULT_DEPTH
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline: int = INFINITE_NS
    lifespan: int = INFINITE_NS
    liveliness: str = 'system_default'
    liveliness_lease_duration: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for name, table in _POLICIES.items():
            value = getattr(self, name)
            if value not in table.values():
                raise QosError(f'QoS {name} must be one of {sorted(table.values())}, '
                               f'got {value!r}')
        if not isinstance(self.depth, int) or self.depth < 0:
            raise QosError(f'QoS depth must be an integer >= 0, got {self.depth!r}')
        for name in _DURATIONS:
            value = getattr(self, name)
            if not isinstance(value, int) or value < 0:
                raise QosError(f'QoS {name} must be an integer >= 0 [ns], got {value!r}')

    def to_dict(self) -> dict[str, Any]:
        """The profile as rosbag2 (metadata version 9) writes it into YAML."""
        out: dict[str, Any] = {
            'history': self.history,
            'depth': self.depth,
            'reliability': self.reliability,
            'durability': self.durability,
            'deadline': _duration_to_dict(self.deadline),
            'lifespan': _duration_to_dict(self.lifespan),
            'liveliness': self.liveliness,
            'liveliness_lease_duration': _duration_to_dict(self.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': self.avoid_ros_namespace_conventions,
        }
        return out

    @classmethod
    def from_dict(cls, item: Mapping[str, Any]) -> 'QosProfile':
        """Parse one profile of either YAML form (v9 names or v8 rmw enum integers)."""
        if not isinstance(item, Mapping):
            raise QosError(f'a QoS profile must be a mapping, got {item!r}')
        kwargs: dict[str, Any] = {}
        try:
            for name, table in _POLICIES.items():
                kwargs[name] = _policy_name(name, item[name], table)
            kwargs['depth'] = int(item['depth'])
            for name in _DURATIONS:
                kwargs[name] = _duration_from_dict(name, item[name])
            kwargs['avoid_ros_namespace_conventions'] = bool(
                item.get('avoid_ros_namespace_conventions', False))
        except KeyError as exc:
            raise QosError(f'QoS profile {dict(item)!r} lacks the field {exc.args[0]!r}') from None
        return cls(**kwargs)

    def with_default_history(self) -> 'QosProfile':
        """This profile with ``keep_last`` history of rmw's default depth (10)."""
        return dataclasses.replace(self, history='keep_last', depth=DEFAULT_DEPTH)


def _policy_name(name: str, value: Any, table: Mapping[int, str]) -> str:
    if isinstance(value, bool):
        raise QosError(f'QoS {name} {value!r} is not a policy')
    if isinstance(value, int):
        if value not in table:
            raise QosError(f'QoS {name} {value!r} is not an rmw enum value of {dict(table)!r}')
        return table[value]
    text = str(value).lower()
    if text not in table.values():
        raise QosError(f'QoS {name} must be one of {sorted(table.values())}, got {value!r}')
    return text


def _duration_to_dict(ns: int) -> dict[str, int]:
    return {'sec': ns // 10**9, 'nsec': ns % 10**9}


def _duration_from_dict(name: str, value: Any) -> int:
    try:
        sec, nsec = int(value['sec']), int(value['nsec'])
    except (TypeError, KeyError, ValueError):
        raise QosError(f'QoS {name} must be a mapping with sec and nsec, got {value!r}') from None
    if (sec, nsec) in _FOXY_INFINITE or sec * 10**9 + nsec >= INFINITE_NS:
        return INFINITE_NS
    return sec * 10**9 + nsec


def profiles_to_list(profiles: Iterable[QosProfile]) -> list[dict[str, Any]]:
    """Profiles as the YAML sequence of metadata.yaml (rosbag2 metadata version 9)."""
    return [p.to_dict() for p in profiles]


def profiles_to_yaml(profiles: Iterable[QosProfile]) -> str:
    """Profiles as the YAML string rosbag2 stores in an MCAP channel's ``offered_qos_profiles``.

    An empty sequence gives ``''``, as rosbag2 writes for a topic without known publishers.
    """
    items = profiles_to_list(profiles)
    if not items:
        return ''
    return yaml.safe_dump(items, default_flow_style=False, sort_keys=False).rstrip('\n')


def profiles_from_yaml(data: str | Sequence[Mapping[str, Any]] | None) -> list[QosProfile]:
    """Parse ``offered_qos_profiles`` in any form rosbag2 has written (string or sequence)."""
    if data is None or data == '':
        return []
    if isinstance(data, str):
        try:
            data = yaml.safe_load(data)
        except yaml.YAMLError as exc:
            raise QosError(f'offered_qos_profiles is not YAML: {exc}') from None
        if data is None:
            return []
    if not isinstance(data, Sequence) or isinstance(data, (str, bytes)):
        raise QosError(f'offered_qos_profiles must be a sequence of profiles, got {data!r}')
    return [QosProfile.from_dict(item) for item in data]


def adapt_request_to_offers(offers: Sequence[QosProfile]) -> tuple[QosProfile, list[str]]:
    """The subscription profile that connects to every publisher (rosbag2's recorder rule).

    Reliable only if every publisher offers reliable, transient-local only if every publisher
    offers it; otherwise best effort / volatile so that all publishers are matched. History is
    ``keep_last`` of rmw's default depth (the recorder may raise the depth; it does not affect
    compatibility).

    Parameters
    ----------
    offers : sequence of QosProfile
        The profiles the topic's publishers offer.

    Returns
    -------
    profile : QosProfile
        The profile to request.
    warnings : list of str
        What a mixed set of offers costs (empty when the offers agree).
    """
    warnings: list[str] = []
    if not offers:
        return QosProfile(), warnings
    reliable = sum(p.reliability == 'reliable' for p in offers)
    transient = sum(p.durability == 'transient_local' for p in offers)
    n = len(offers)
    if 0 < reliable < n:
        warnings.append('some, but not all, publishers offer reliable; requesting best_effort '
                        '(messages from reliable publishers may be dropped)')
    if 0 < transient < n:
        warnings.append('some, but not all, publishers offer transient_local; requesting '
                        'volatile (latched messages will not be received)')
    profile = QosProfile(reliability='reliable' if reliable == n else 'best_effort',
                         durability='transient_local' if transient == n else 'volatile')
    return profile, warnings


def adapt_offer_to_recorded_offers(recorded: Sequence[QosProfile]
                                   ) -> tuple[QosProfile, list[str]]:
    """The publisher profile for playback (rosbag2's player rule).

    If all recorded publishers offered the same compatibility-relevant policies (reliability,
    durability, deadline, liveliness and its lease duration), that profile with the default
    history; otherwise rosbag2's default publisher profile (reliable, volatile, keep_last 10).
    """
    if not recorded:
        return QosProfile(), []
    ref = recorded[0]

    def key(p: QosProfile) -> tuple[Any, ...]:
        return (p.reliability, p.durability, p.deadline, p.liveliness,
                p.liveliness_lease_duration)

    if all(key(p) == key(ref) for p in recorded[1:]):
        return ref.with_default_history(), []
    return QosProfile(), ['the recorded publishers offered different QoS profiles; '
                          'playing back with the default profile (reliable, volatile)']


def parse_override(text: str) -> tuple[str, dict[str, Any]]:
    """Parse ``TOPIC:KEY=VALUE[,KEY=VALUE...]`` (a command-line QoS override).

    Keys are the fields of :class:`QosProfile`; durations are given in seconds (float).

    Returns
    -------
    topic : str
        The topic the override applies to.
    fields : dict
        Field name -> value, ready for :func:`dataclasses.replace`.
    """
    topic, sep, rest = text.rpartition(':')
    if not sep or not topic or not rest:
        raise QosError(f'a QoS override must look like TOPIC:KEY=VALUE[,KEY=VALUE], '
                       f'got {text!r}')
    fields: dict[str, Any] = {}
    for part in rest.split(','):
        key, eq, value = part.partition('=')
        key = key.strip()
        value = value.strip()
        if not eq or not value:
            raise QosError(f'QoS override item must be KEY=VALUE, got {part!r} in {text!r}')
        fields.update(_override_field(key, value, text))
    return topic, fields


def override_from_mapping(topic: str, item: Mapping[str, Any]) -> dict[str, Any]:
    """Parse one topic entry of a rosbag2 ``--qos-profile-overrides-path`` YAML file."""
    if not isinstance(item, Mapping):
        raise QosError(f'QoS override of {topic!r} must be a mapping, got {item!r}')
    fields: dict[str, Any] = {}
    for key, value in item.items():
        if key in _DURATIONS and isinstance(value, Mapping):
            fields[key] = _duration_from_dict(key, value)
        else:
            fields.update(_override_field(str(key), str(value), f'{topic}: {dict(item)!r}'))
    return fields


def _override_field(key: str, value: str, context: str) -> dict[str, Any]:
    if key in _POLICIES:
        return {key: _policy_name(key, value, _POLICIES[key])}
    if key == 'depth':
        try:
            return {'depth': int(value)}
        except ValueError:
            raise QosError(f'QoS depth must be an integer, got {value!r} in {context!r}') from None
    if key in _DURATIONS:
        try:
            seconds = float(value)
        except ValueError:
            raise QosError(f'QoS {key} must be seconds, got {value!r} in {context!r}') from None
        return {key: INFINITE_NS if seconds == float('inf') else int(round(seconds * 1e9))}
    if key == 'avoid_ros_namespace_conventions':
        return {key: value.lower() in ('1', 'true', 'yes')}
    raise QosError(f'unknown QoS field {key!r} in {context!r}; known: '
                   f'{[f.name for f in dataclasses.fields(QosProfile)]!r}')


def apply_override(profile: QosProfile, fields: Mapping[str, Any]) -> QosProfile:
    """``profile`` with the override ``fields`` applied (validated)."""
    return dataclasses.replace(profile, **fields)
