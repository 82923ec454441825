"""Writing rosbag2 bags with MCAP storage: ``DIR/metadata.yaml`` and ``DIR/DIR_<n>.mcap``.

Pure Python (no rclpy). Each storage file is an MCAP file with profile ``ros2``: one ``ros2msg``
schema per message type (full definition text), one ``cdr`` channel per topic carrying the
``offered_qos_profiles`` YAML string and the ``topic_type_hash``, messages in chunks with message
indexes, a ``rosbag2`` metadata record (``serialized_metadata``), and the summary section
(repeated schemas and channels, statistics, chunk and metadata indexes, summary offsets).

Storage presets (``--storage-preset``) follow rosbag2's MCAP plugin:

=============  ===============================================================================
``zstd_fast``  zstd chunks of 768 KiB (the default here)
``none``       rosbag2's own default: uncompressed chunks of 768 KiB
``zstd_small`` zstd chunks of 4 MiB (zstd at the library's default level, see README)
``fastwrite``  no chunks: every record written straight to the file (nothing to recover from)
=============  ===============================================================================
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import IO, Mapping, Sequence

from mcap.writer import CompressionType, Writer

from . import msgdef
from .errors import BagWriteError, MessageDefinitionError
from .metadata import BagMetadata, FileInfo, TopicInfo, write as write_metadata
from .qos import QosProfile, profiles_to_yaml

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
LIBRARY = 'sma_bringup bag writer (mcap-python)'


@dataclasses.dataclass(frozen=True)
class StoragePreset:
    """How MCAP files are written: chunking, chunk size [bytes] and chunk compression."""

    name: str
    chunked: bool
    chunk_size: int
    compression: CompressionType


PRESETS: dict[str, StoragePreset] = {
    'zstd_fast': StoragePreset('zstd_fast', True, 768 * 1024, CompressionType.ZSTD),
    'none': StoragePreset('none', True, 768 * 1024, CompressionType.NONE),
    'zstd_small': StoragePreset('zstd_small', True, 4 * 1024 * 1024, CompressionType.ZSTD),
    'fastwrite': StoragePreset('fastwrite', False, 0, CompressionType.NONE),
}
DEFAULT_PRESET = 'zstd_fast'


@dataclasses.dataclass
class _Topic:
    info: TopicInfo
    definition: str
    channel_id: int = 0
    file_count: int = 0


class BagWriter:
    """Write one rosbag2 bag directory.

    Parameters
    ----------
    directory : path
        The bag directory; it must not exist yet, or be empty.
    preset : str
        A key of :data:`PRESETS`.
    max_file_size : int
        Split to a new storage file once the current one holds this many bytes (0: never).
        Checked after every chunk, so a file may exceed it by up to one chunk.
    max_file_duration : int
        Split once a file spans this many nanoseconds of log time (0: never).
    chunk_size : int, optional
        Override the preset's chunk size [bytes].
    custom_data : mapping of str to str, optional
        Stored in ``custom_data`` of metadata.yaml.
    file_stem : str, optional
        Storage files are ``<file_stem>_<n>.mcap``; the directory's name by default.

    Notes
    -----
    Not thread-safe: one thread writes. :meth:`flush` ends the chunk in progress and hands the
    bytes to the operating system, so that a killed process loses at most what came after it.
    """

    def __init__(self, directory: Path | str, *, preset: str = DEFAULT_PRESET,
                 max_file_size: int = 0, max_file_duration: int = 0,
                 chunk_size: int | None = None,
                 custom_data: Mapping[str, str] | None = None,
                 file_stem: str | None = None) -> None:
        if preset not in PRESETS:
            raise BagWriteError(f'unknown storage preset {preset!r}; valid: {sorted(PRESETS)!r}')
        if max_file_size < 0 or max_file_duration < 0:
            raise BagWriteError(f'split limits must be >= 0, got max_file_size='
                                f'{max_file_size!r}, max_file_duration={max_file_duration!r}')
        self.directory = Path(directory)
        if self.directory.exists() and (not self.directory.is_dir()
                                        or any(self.directory.iterdir())):
            raise BagWriteError(f'output {str(self.directory)!r} already exists and is not an '
                                f'empty directory')
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagWriteError(f'cannot create {str(self.directory)!r}: {exc.strerror}') from None
        self.preset = dataclasses.replace(PRESETS[preset])
        if chunk_size is not None:
            if chunk_size <= 0:
                raise BagWriteError(f'chunk_size must be > 0 [bytes], got {chunk_size!r}')
            self.preset = dataclasses.replace(self.preset, chunk_size=chunk_size)
        self.file_stem = file_stem or self.directory.name
        self.max_file_size = int(max_file_size)
        self.max_file_duration = int(max_file_duration)
        self.metadata = BagMetadata(custom_data=dict(custom_data or {}))
        self._topics: dict[str, _Topic] = {}
        self._stream: IO[bytes] | None = None
        self._mcap: Writer | None = None
        self._schemas: dict[str, int] = {}
        self._file: FileInfo | None = None
        self._closed = False
        self._open_file()

    # files ---------------------------------------------------------------------------------
    @property
    def current_path(self) -> Path:
        """The storage file being written."""
        assert self._file is not None
        return self.directory / self._file.path

    def _open_file(self) -> None:
        index = len(self.metadata.files)
        name = f'{self.file_stem}_{index}.mcap'
        try:
            self._stream = open(self.directory / name, 'wb')
        except OSError as exc:
            raise BagWriteError(f'cannot create {str(self.directory / name)!r}: '
                                f'{exc.strerror}') from None
        self._mcap = Writer(self._stream, chunk_size=self.preset.chunk_size or 1024,
                            compression=self.preset.compression,
                            use_chunking=self.preset.chunked)
        self._mcap.start(profile=PROFILE, library=LIBRARY)
        self._file = FileInfo(path=name)
        self.metadata.files.append(self._file)
        self._schemas = {}
        for topic in self._topics.values():
            self._register(topic)
        self._stream.flush()

    def _register(self, topic: _Topic) -> None:
        assert self._mcap is not None
        info = topic.info
        schema_id = self._schemas.get(info.type)
        if schema_id is None:
            schema_id = self._mcap.register_schema(name=info.type, encoding=SCHEMA_ENCODING,
                                                   data=topic.definition.encode('utf-8'))
            self._schemas[info.type] = schema_id
        topic.channel_id = self._mcap.register_channel(
            topic=info.name, message_encoding=info.serialization_format, schema_id=schema_id,
            metadata={'offered_qos_profiles': profiles_to_yaml(info.offered_qos_profiles),
                      'topic_type_hash': info.type_description_hash})
        topic.file_count = 0

    def _close_file(self) -> None:
        assert self._mcap is not None and self._stream is not None
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': self.metadata.dump_info()})
        self._mcap.finish()
        self._stream.close()
        self._mcap = None
        self._stream = None

    def _split(self) -> None:
        self._close_file()
        self._open_file()

    # topics and messages -------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str,
                  offered_qos_profiles: Sequence[QosProfile] = (),
                  type_description_hash: str | None = None,
                  definition: str | None = None,
                  serialization_format: str = MESSAGE_ENCODING) -> TopicInfo:
        """Declare a topic (creates its schema and channel).

        Parameters
        ----------
        name : str
            Fully qualified topic name.
        type_name : str
            ``pkg/msg/Type``.
        offered_qos_profiles : sequence of QosProfile
            The QoS of the topic's publishers, as stored for playback.
        type_description_hash : str, optional
            RIHS01 hash; looked up from the installed type description when not given.
        definition : str, optional
            The ``ros2msg`` text; built from the installed ``.msg`` files when not given.
        serialization_format : str
            The messages' encoding (``'cdr'``; recovery keeps whatever a bag had).
        """
        self._check_open()
        if name in self._topics:
            raise BagWriteError(f'topic {name!r} is already in the bag')
        if definition is None:
            definition = msgdef.full_text(type_name)
        if type_description_hash is None:
            try:
                type_description_hash = msgdef.type_hash(type_name)
            except MessageDefinitionError:
                type_description_hash = ''
        info = TopicInfo(name=name, type=type_name,
                         offered_qos_profiles=list(offered_qos_profiles),
                         type_description_hash=type_description_hash,
                         serialization_format=serialization_format)
        topic = _Topic(info=info, definition=definition)
        self._topics[name] = topic
        self.metadata.topics.append(info)
        self._register(topic)
        return info

    def has_topic(self, name: str) -> bool:
        """Whether ``name`` has been declared."""
        return name in self._topics

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None,
              sequence: int = 0) -> None:
        """Append one serialised (CDR) message.

        Parameters
        ----------
        topic : str
            A declared topic.
        data : bytes
            The CDR bytes as the middleware delivered them.
        log_time : int
            Receive time [ns since the epoch].
        publish_time : int, optional
            The sender's timestamp [ns]; ``log_time`` when not known.
        sequence : int
            Publisher sequence number (0 when unknown).
        """
        self._check_open()
        entry = self._topics.get(topic)
        if entry is None:
            raise BagWriteError(f'topic {topic!r} was not declared with add_topic()')
        file = self._file
        assert file is not None and self._mcap is not None and self._stream is not None
        if file.message_count and self.max_file_duration and \
                log_time - file.starting_time >= self.max_file_duration:
            self._split()
            file = self._file
            assert file is not None
        self._mcap.add_message(channel_id=entry.channel_id, log_time=log_time, data=data,
                               publish_time=log_time if publish_time is None else publish_time,
                               sequence=sequence & 0xFFFFFFFF)
        meta = self.metadata
        if meta.message_count == 0:
            meta.starting_time = log_time
        elif log_time < meta.starting_time:
            meta.duration += meta.starting_time - log_time
            meta.starting_time = log_time
        meta.duration = max(meta.duration, log_time - meta.starting_time)
        meta.message_count += 1
        if file.message_count == 0:
            file.starting_time = log_time
        elif log_time < file.starting_time:
            file.duration += file.starting_time - log_time
            file.starting_time = log_time
        file.duration = max(file.duration, log_time - file.starting_time)
        file.message_count += 1
        entry.info.message_count += 1
        if self.max_file_size and self._stream.tell() >= self.max_file_size:
            self._split()

    def flush(self) -> None:
        """End the chunk in progress and pass everything written to the operating system."""
        self._check_open()
        assert self._mcap is not None
        self._mcap.flush()

    @property
    def bytes_written(self) -> int:
        """Bytes in the storage files so far (the chunk in progress not counted)."""
        done = sum((self.directory / f.path).stat().st_size for f in self.metadata.files[:-1])
        return done + (self._stream.tell() if self._stream is not None else 0)

    def close(self) -> BagMetadata:
        """Finish the storage file (summary, footer) and write metadata.yaml; idempotent."""
        if not self._closed:
            self._closed = True
            self._close_file()
            write_metadata(self.directory, self.metadata)
        return self.metadata

    def _check_open(self) -> None:
        if self._closed:
            raise BagWriteError(f'bag {str(self.directory)!r} is already closed')

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
