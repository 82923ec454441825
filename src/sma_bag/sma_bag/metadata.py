"""``metadata.yaml`` of a rosbag2 bag: the version-9 schema that ``ros2 bag`` (Jazzy) writes.

Pure Python. :func:`dump` produces the same keys, nesting and order as rosbag2's YAML encoder
(``rosbag2_bagfile_information`` → version, storage_identifier, duration, starting_time,
message_count, topics_with_message_count, compression_format, compression_mode,
relative_file_paths, files, custom_data, ros_distro); :func:`load` reads versions 4 to 9.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Mapping

import yaml

from .errors import BagFormatError, BagNotFoundError
from .qos import QosProfile, profiles_from_yaml, profiles_to_list, profiles_to_yaml

VERSION = 9
METADATA_FILE = 'metadata.yaml'
ROS_DISTRO = 'jazzy'


@dataclasses.dataclass
class TopicInfo:
    """One topic of a bag.

    Attributes
    ----------
    name : str
        Fully qualified topic name (``/wire_states``).
    type : str
        ``pkg/msg/Type``.
    offered_qos_profiles : list of QosProfile
        The QoS of the publishers the recorder saw.
    type_description_hash : str
        ``RIHS01_<64 hex>``, or ``''`` when unknown.
    serialization_format : str
        ``'cdr'``.
    message_count : int
        Messages of this topic in the bag.
    """

    name: str
    type: str
    offered_qos_profiles: list[QosProfile] = dataclasses.field(default_factory=list)
    type_description_hash: str = ''
    serialization_format: str = 'cdr'
    message_count: int = 0


@dataclasses.dataclass
class FileInfo:
    """One storage file: relative path, first message time [ns], duration [ns], message count."""

    path: str
    starting_time: int = 0
    duration: int = 0
    message_count: int = 0


@dataclasses.dataclass
class BagMetadata:
    """The content of ``metadata.yaml``; times in nanoseconds since the Unix epoch."""

    topics: list[TopicInfo] = dataclasses.field(default_factory=list)
    files: list[FileInfo] = dataclasses.field(default_factory=list)
    starting_time: int = 0
    duration: int = 0
    message_count: int = 0
    storage_identifier: str = 'mcap'
    compression_format: str = ''
    compression_mode: str = ''
    custom_data: dict[str, str] = dataclasses.field(default_factory=dict)
    ros_distro: str = ROS_DISTRO
    version: int = VERSION

    @property
    def relative_file_paths(self) -> list[str]:
        """Storage files relative to the bag directory, in recording order."""
        return [f.path for f in self.files]

    def topic(self, name: str) -> TopicInfo:
        """The topic called ``name``."""
        for topic in self.topics:
            if topic.name == name:
                return topic
        raise KeyError(f'bag has no topic {name!r}; it has {[t.name for t in self.topics]!r}')

    def to_dict(self) -> dict[str, Any]:
        """The YAML document as a mapping, keys in rosbag2's order."""
        return {'rosbag2_bagfile_information': {
            'version': self.version,
            'storage_identifier': self.storage_identifier,
            'duration': {'nanoseconds': self.duration},
            'starting_time': {'nanoseconds_since_epoch': self.starting_time},
            'message_count': self.message_count,
            'topics_with_message_count': [{
                'topic_metadata': {
                    'name': t.name,
                    'type': t.type,
                    'serialization_format': t.serialization_format,
                    'offered_qos_profiles': (profiles_to_list(t.offered_qos_profiles)
                                             if self.version >= 9
                                             else profiles_to_yaml(t.offered_qos_profiles)),
                    'type_description_hash': t.type_description_hash,
                },
                'message_count': t.message_count,
            } for t in self.topics],
            'compression_format': self.compression_format,
            'compression_mode': self.compression_mode,
            'relative_file_paths': self.relative_file_paths,
            'files': [{
                'path': f.path,
                'starting_time': {'nanoseconds_since_epoch': f.starting_time},
                'duration': {'nanoseconds': f.duration},
                'message_count': f.message_count,
            } for f in self.files],
            'custom_data': dict(self.custom_data) if self.custom_data else None,
            'ros_distro': self.ros_distro,
        }}

    def dump(self) -> str:
        """The YAML text of ``metadata.yaml``."""
        return yaml.safe_dump(self.to_dict(), default_flow_style=False, sort_keys=False,
                              allow_unicode=True)

    def dump_info(self) -> str:
        """The inner mapping as YAML: what rosbag2 stores in the MCAP ``rosbag2`` record."""
        return yaml.safe_dump(self.to_dict()['rosbag2_bagfile_information'],
                              default_flow_style=False, sort_keys=False, allow_unicode=True)


def write(directory: Path | str, metadata: BagMetadata) -> Path:
    """Write ``metadata.yaml`` into ``directory`` atomically; return its path."""
    path = Path(directory) / METADATA_FILE
    tmp = path.with_name(METADATA_FILE + '.tmp')
    tmp.write_text(metadata.dump(), encoding='utf-8')
    tmp.replace(path)
    return path


def parse(text: str, source: str = METADATA_FILE) -> BagMetadata:
    """Parse the text of a ``metadata.yaml``; :class:`BagFormatError` quotes what is wrong."""
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise BagFormatError(f'{source} is not valid YAML: {exc}') from None
    if not isinstance(doc, Mapping) or not isinstance(
            doc.get('rosbag2_bagfile_information'), Mapping):
        raise BagFormatError(f'{source} has no rosbag2_bagfile_information mapping (it holds '
                             f'{type(doc).__name__} {_excerpt(text)!r})')
    info = doc['rosbag2_bagfile_information']
    try:
        version = int(info['version'])
        topics = [_topic(item) for item in info.get('topics_with_message_count') or []]
        relative = [str(p) for p in info.get('relative_file_paths') or []]
        files = [FileInfo(path=str(f['path']),
                          starting_time=int(f['starting_time']['nanoseconds_since_epoch']),
                          duration=int(f['duration']['nanoseconds']),
                          message_count=int(f['message_count']))
                 for f in info.get('files') or []]
        if not files:
            files = [FileInfo(path=p) for p in relative]
        custom = info.get('custom_data') or {}
        meta = BagMetadata(
            topics=topics, files=files,
            starting_time=int(info['starting_time']['nanoseconds_since_epoch']),
            duration=int(info['duration']['nanoseconds']),
            message_count=int(info['message_count']),
            storage_identifier=str(info['storage_identifier']),
            compression_format=str(info.get('compression_format') or ''),
            compression_mode=str(info.get('compression_mode') or ''),
            custom_data={str(k): str(v) for k, v in dict(custom).items()},
            ros_distro=str(info.get('ros_distro') or ''),
            version=version)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise BagFormatError(f'{source} is not rosbag2 metadata: bad or missing field '
                             f'{exc}') from None
    return meta


def _excerpt(text: str, limit: int = 40) -> str:
    """The start of ``text`` for an error message."""
    return text if len(text) <= limit else text[:limit] + '...'


def _topic(item: Mapping[str, Any]) -> TopicInfo:
    tm = item['topic_metadata']
    return TopicInfo(name=str(tm['name']), type=str(tm['type']),
                     offered_qos_profiles=profiles_from_yaml(tm.get('offered_qos_profiles')),
                     type_description_hash=str(tm.get('type_description_hash') or ''),
                     serialization_format=str(tm.get('serialization_format') or 'cdr'),
                     message_count=int(item.get('message_count', 0)))


def read(directory: Path | str) -> BagMetadata:
    """Read ``directory/metadata.yaml``."""
    path = Path(directory) / METADATA_FILE
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise BagNotFoundError(f'{str(path)!r} does not exist') from None
    except OSError as exc:
        raise BagNotFoundError(f'cannot read {str(path)!r}: {exc.strerror}') from None
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise BagFormatError(f'{str(path)!r} is not UTF-8 text (byte {raw[exc.start]:#04x} at '
                             f'offset {exc.start}); run: recover {str(directory)}') from None
    return parse(text, str(path))
