"""Reading rosbag2 bags with MCAP storage (what the player needs), with clear errors.

Pure Python (no rclpy). A bag is its directory: ``metadata.yaml`` lists the storage files and
the topics with their recorded QoS; the MCAP files hold the messages. Everything that can be wrong
with a bag -- missing directory, no metadata.yaml (a recorder that was killed: see
``recover``), a storage file that is missing, truncated (no footer) or corrupt (bad magic, bad
chunk CRC, undecodable chunk) -- raises a :class:`~.errors.BagError` with a one-line message.
"""

from __future__ import annotations

import dataclasses
import struct
import zlib
from pathlib import Path
from typing import BinaryIO, Iterable, Iterator

from mcap.exceptions import McapError
from mcap.reader import SeekingReader

from . import metadata as md
from .errors import BagError, BagFormatError, BagNotFoundError
from .metadata import BagMetadata, FileInfo, TopicInfo
from .qos import profiles_from_yaml

MCAP_MAGIC = b'\x89MCAP0\r\n'


@dataclasses.dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, CDR bytes, receive time and sender time [ns]."""

    topic: str
    data: bytes
    log_time: int
    publish_time: int


def _mcap_error(path: Path, exc: BaseException) -> BagFormatError:
    text = str(exc) or type(exc).__name__
    return BagFormatError(f'{str(path)!r} is corrupt: {text}')


# Everything the mcap and compression libraries raise on damaged input.
_DAMAGE = (McapError, ValueError, struct.error, zlib.error, EOFError, KeyError, IndexError,
           RuntimeError, MemoryError)


class BagReader:
    """Read a bag directory.

    Parameters
    ----------
    directory : path
        The bag directory (the one holding ``metadata.yaml``).

    Raises
    ------
    BagNotFoundError
        The directory or a storage file does not exist.
    BagFormatError
        The bag is incomplete or damaged; the message names the file and the problem.
    """

    def __init__(self, directory: Path | str) -> None:
        self.directory = Path(directory)
        if self.directory.is_file():
            # a single storage file (as rosbag2 opens one): its summary is the metadata
            path = self.directory
            self.directory = path.parent
            self._check_file(path)
            self.metadata: BagMetadata = metadata_from_mcap(path)
            self.paths = [path]
            self.first_log_time = self.metadata.starting_time
            return
        if not self.directory.is_dir():
            raise BagNotFoundError(f'bag {str(self.directory)!r} does not exist (neither a bag '
                                   f'directory nor a storage file)')
        if not (self.directory / md.METADATA_FILE).exists():
            if any(self.directory.glob('*.mcap')):
                raise BagFormatError(f'bag {str(self.directory)!r} has no metadata.yaml (its '
                                     f'recorder did not finish); run: recover '
                                     f'{str(self.directory)}')
            raise BagNotFoundError(f'{str(self.directory)!r} is not a bag: no metadata.yaml')
        self.metadata = md.read(self.directory)
        if self.metadata.storage_identifier != 'mcap':
            raise BagFormatError(f'bag {str(self.directory)!r} uses storage '
                                 f'{self.metadata.storage_identifier!r}; only mcap is supported')
        mode = self.metadata.compression_mode.lower()
        if mode not in ('', 'none'):
            what = {'message': 'message compression (each message compressed on its own)',
                    'file': 'file compression (each storage file compressed whole)'}.get(
                        mode, f'compression mode {mode!r}')
            raise BagFormatError(f'bag {str(self.directory)!r} uses rosbag2 {what} with '
                                 f'{self.metadata.compression_format!r}, which is not '
                                 f'supported; only MCAP chunk compression is')
        self.paths = [self.directory / p for p in self.metadata.relative_file_paths]
        if not self.paths:
            raise BagFormatError(f'{str(self.directory / md.METADATA_FILE)!r} lists no '
                                 f'storage files')
        starts = [self._check_file(path) for path in self.paths]
        known = [t for t in starts if t is not None]
        self.first_log_time = min(known) if known else self.metadata.starting_time

    @property
    def topics(self) -> dict[str, TopicInfo]:
        """Topics by name (from metadata.yaml)."""
        return {t.name: t for t in self.metadata.topics}

    @property
    def start_time(self) -> int:
        """Log time of the first message [ns]."""
        return self.metadata.starting_time

    @property
    def end_time(self) -> int:
        """Log time of the last message [ns]."""
        return self.metadata.starting_time + self.metadata.duration

    def _check_file(self, path: Path) -> int | None:
        """Check that ``path`` is a complete MCAP file; its first log time [ns] if it says."""
        if not path.is_file():
            raise BagNotFoundError(f'storage file {str(path)!r} listed in metadata.yaml does '
                                   f'not exist')
        with open(path, 'rb') as stream:
            head = stream.read(8)
            if head != MCAP_MAGIC:
                raise BagFormatError(f'{str(path)!r} is not an MCAP file (starts with '
                                     f'{head!r})')
            stream.seek(0, 2)
            size = stream.tell()
            stream.seek(max(size - 8, 0))
            if size < 16 + 29 or stream.read(8) != MCAP_MAGIC:
                raise BagFormatError(f'{str(path)!r} is truncated (no MCAP footer); run: '
                                     f'recover {str(self.directory)}')
            stream.seek(0)
            try:
                reader = SeekingReader(stream, validate_crcs=True)
                reader.get_header()
                summary = reader.get_summary()
            except _DAMAGE as exc:
                raise _mcap_error(path, exc) from None
        stats = summary.statistics if summary is not None else None
        return stats.message_start_time if stats is not None and stats.message_count else None

    def count_before(self, log_time: int) -> dict[str, int]:
        """Messages by topic with a log time before ``log_time`` [ns]."""
        counts: dict[str, int] = {}
        for path in self.paths:
            with open(path, 'rb') as stream:
                try:
                    for _schema, channel, _message in SeekingReader(stream).iter_messages(
                            ending_before=log_time):
                        counts[channel.topic] = counts.get(channel.topic, 0) + 1
                except _DAMAGE as exc:
                    raise _mcap_error(path, exc) from None
        return counts

    def messages(self, topics: Iterable[str] | None = None,
                 start_time: int | None = None) -> Iterator[BagMessage]:
        """Messages in log-time order.

        Parameters
        ----------
        topics : iterable of str, optional
            Only these topics (all when None).
        start_time : int, optional
            Only messages with ``log_time >= start_time`` [ns].
        """
        wanted = None if topics is None else list(topics)
        for path in self.paths:
            with open(path, 'rb') as stream:
                yield from self._file_messages(path, stream, wanted, start_time)

    @staticmethod
    def _file_messages(path: Path, stream: BinaryIO, topics: list[str] | None,
                       start_time: int | None) -> Iterator[BagMessage]:
        reader = SeekingReader(stream, validate_crcs=True)
        iterator = reader.iter_messages(topics=topics, starting_at=start_time,
                                        log_time_order=True)
        while True:
            try:
                item = next(iterator)
            except StopIteration:
                return
            except _DAMAGE as exc:
                raise _mcap_error(path, exc) from None
            _schema, channel, message = item
            yield BagMessage(topic=channel.topic, data=bytes(message.data),
                             log_time=message.log_time, publish_time=message.publish_time)


def metadata_from_mcap(path: Path) -> BagMetadata:
    """The metadata of one complete MCAP storage file, from its summary section.

    Topics, types, QoS profiles (channel metadata ``offered_qos_profiles``), type hashes and
    counts as rosbag2 builds them when it opens a single storage file.

    Raises
    ------
    BagFormatError
        The file has no summary section (run ``recover`` on its directory).
    """
    with open(path, 'rb') as stream:
        try:
            summary = SeekingReader(stream).get_summary()
        except _DAMAGE as exc:
            raise _mcap_error(path, exc) from None
    if summary is None or summary.statistics is None:
        raise BagFormatError(f'{str(path)!r} has no summary section with statistics; run: '
                             f'recover {str(path.parent)}')
    stats = summary.statistics
    topics = []
    for channel in sorted(summary.channels.values(), key=lambda c: c.topic):
        schema = summary.schemas.get(channel.schema_id)
        try:
            profiles = profiles_from_yaml(channel.metadata.get('offered_qos_profiles', ''))
        except BagError as exc:
            raise BagFormatError(f'{str(path)!r}: channel {channel.topic!r}: {exc}') from None
        topics.append(TopicInfo(
            name=channel.topic, type=schema.name if schema is not None else '',
            offered_qos_profiles=profiles,
            type_description_hash=channel.metadata.get('topic_type_hash', ''),
            serialization_format=channel.message_encoding,
            message_count=stats.channel_message_counts.get(channel.id, 0)))
    start = stats.message_start_time if stats.message_count else 0
    duration = stats.message_end_time - start if stats.message_count else 0
    return BagMetadata(topics=topics, starting_time=start, duration=duration,
                       message_count=stats.message_count,
                       files=[FileInfo(path=path.name, starting_time=start, duration=duration,
                                       message_count=stats.message_count)])
