"""Recovery of a bag whose recorder was killed: rewrite every complete chunk into a valid bag.

Pure Python (no rclpy). A recorder killed with SIGKILL (or a power cut) leaves MCAP files with
no summary, no footer and possibly a half-written last record, and no ``metadata.yaml``. The
data section is a sequence of records ``opcode (u8) | length (u64) | body``; :func:`scan_mcap`
walks it, keeps schemas, channels and the messages of every complete chunk whose contents
decompress and pass their CRC (and complete top-level messages of unchunked files), and stops at
the first record that runs past the end of the file. :func:`recover_bag` writes what was saved
into a new, complete bag (summary, footer, metadata.yaml) in place of the damaged one.
"""

from __future__ import annotations

import dataclasses
import io
import shutil
import struct
from pathlib import Path
from typing import Callable

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, Footer, Message, MessageIndex, Metadata,
                          Schema)
from mcap.stream_reader import breakup_chunk

from . import metadata as md
from .errors import BagError, BagFormatError, BagNotFoundError
from .qos import profiles_from_yaml
from .reader import _DAMAGE, MCAP_MAGIC
from .writer import BagWriter

_RECORD_HEAD = struct.Struct('<BQ')
_FOOTER_LENGTH = 8 + 8 + 4   # summary start, summary offset start, summary CRC


@dataclasses.dataclass
class LostChunk:
    """A complete chunk record whose content could not be used.

    Attributes
    ----------
    offset, length : int
        Where the chunk record starts in its file, and its length [bytes].
    reason : str
        Why it was skipped (the CRC or decompression error).
    per_channel : dict of int to int
        Messages it held, by channel id (from the message indexes that follow it; empty when
        they were lost too).
    start_time, end_time : int
        Log times of its first and last message [ns] (from the chunk header).
    """

    offset: int
    length: int
    reason: str
    per_channel: dict[int, int] = dataclasses.field(default_factory=dict)
    start_time: int = 0
    end_time: int = 0


@dataclasses.dataclass
class ScanResult:
    """What :func:`scan_mcap` found in one storage file.

    Attributes
    ----------
    path : Path
        The file.
    schemas, channels : dict
        Records by id, from the data section and from the summary section (which repeats
        every schema and channel of a complete file).
    messages : list of mcap.records.Message
        Messages of the complete chunks, in file order.
    complete : bool
        The data section ended properly (DataEnd record).
    chunks : int
        Complete chunks read.
    lost_chunks : list of LostChunk
        Complete chunk records whose content was damaged (skipped).
    summary : bool
        The file's summary section was found and read.
    rosbag2_metadata : str
        The ``serialized_metadata`` of the file's ``rosbag2`` metadata record ('' if none).
    valid_bytes : int
        Length of the prefix made of complete records [bytes].
    discarded_bytes : int
        Bytes after ``valid_bytes`` that were dropped (the incomplete tail).
    skipped_bytes : int
        Damaged bytes between records that were stepped over with the summary's chunk index.
    """

    path: Path
    schemas: dict[int, Schema] = dataclasses.field(default_factory=dict)
    channels: dict[int, Channel] = dataclasses.field(default_factory=dict)
    messages: list[Message] = dataclasses.field(default_factory=list)
    complete: bool = False
    chunks: int = 0
    lost_chunks: list[LostChunk] = dataclasses.field(default_factory=list)
    summary: bool = False
    rosbag2_metadata: str = ''
    valid_bytes: int = 0
    discarded_bytes: int = 0
    skipped_bytes: int = 0

    @property
    def bad_chunks(self) -> int:
        """Number of damaged chunks."""
        return len(self.lost_chunks)

    @property
    def damaged(self) -> bool:
        """Anything but an incomplete tail was lost (a damaged chunk or damaged bytes)."""
        return bool(self.lost_chunks) or self.skipped_bytes > 0


def _read_summary(data: bytes, result: ScanResult) -> dict[int, int]:
    """Schemas and channels of the summary section; the chunks it indexes (offset -> length).

    Nothing is taken from a summary whose footer or records do not parse.
    """
    footer_at = len(data) - len(MCAP_MAGIC) - _RECORD_HEAD.size - _FOOTER_LENGTH
    if footer_at < len(MCAP_MAGIC) or data[-len(MCAP_MAGIC):] != MCAP_MAGIC:
        return {}
    opcode, length = _RECORD_HEAD.unpack_from(data, footer_at)
    if opcode != Opcode.FOOTER or length != _FOOTER_LENGTH:
        return {}
    footer = Footer.read(ReadDataStream(io.BytesIO(data[footer_at + _RECORD_HEAD.size:
                                                        footer_at + _RECORD_HEAD.size
                                                        + _FOOTER_LENGTH])))
    pos = footer.summary_start
    if not len(MCAP_MAGIC) <= pos <= footer_at:
        return {}
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    chunks: dict[int, int] = {}
    try:
        while pos + _RECORD_HEAD.size <= footer_at:
            opcode, length = _RECORD_HEAD.unpack_from(data, pos)
            end = pos + _RECORD_HEAD.size + length
            if end > footer_at:
                return {}
            body = ReadDataStream(io.BytesIO(data[pos + _RECORD_HEAD.size:end]))
            if opcode == Opcode.SCHEMA:
                schema = Schema.read(body)
                schemas[schema.id] = schema
            elif opcode == Opcode.CHANNEL:
                channel = Channel.read(body)
                channels[channel.id] = channel
            elif opcode == Opcode.CHUNK_INDEX:
                index = ChunkIndex.read(body)
                chunks[index.chunk_start_offset] = index.chunk_length
            pos = end
    except _DAMAGE:
        return {}
    result.schemas.update(schemas)
    result.channels.update(channels)
    result.summary = True
    return chunks


def scan_mcap(path: Path | str) -> ScanResult:
    """Read the complete records of an MCAP file that may be truncated or damaged.

    Schemas and channels come from the summary section when the file has one (so that a
    damaged chunk does not take the channel records it held with it) and from every record
    found in the data section. A damaged chunk is skipped and counted with the messages its
    message indexes list; damaged bytes between records are stepped over to the next chunk the
    summary indexes.

    Raises
    ------
    BagFormatError
        The file does not start with the MCAP magic.
    """
    path = Path(path)
    data = path.read_bytes()
    result = ScanResult(path=path)
    if data[:8] != MCAP_MAGIC:
        raise BagFormatError(f'{str(path)!r} is not an MCAP file (starts with {data[:8]!r})')
    indexed = _read_summary(data, result)
    chunk_starts = sorted(indexed)
    size = len(data)
    pos = 8
    result.valid_bytes = pos
    lost: LostChunk | None = None     # the damaged chunk whose message indexes may follow
    while pos + _RECORD_HEAD.size <= size:
        opcode, length = _RECORD_HEAD.unpack_from(data, pos)
        end = pos + _RECORD_HEAD.size + length
        if pos in indexed and (opcode != Opcode.CHUNK or end != pos + indexed[pos]):
            # the summary's chunk index knows where this chunk ends: its header is damaged
            lost = LostChunk(pos, indexed[pos], 'chunk record header damaged (opcode or '
                             'length differs from the chunk index)')
            result.lost_chunks.append(lost)
            pos += indexed[pos]
            continue
        if end > size or opcode not in Opcode._value2member_map_:
            # garbage where a record should start, or a record that runs past the end
            later = [c for c in chunk_starts if c > pos]
            if not later:
                break   # the incomplete tail
            result.skipped_bytes += later[0] - pos
            pos = later[0]
            continue
        body = ReadDataStream(io.BytesIO(data[pos + _RECORD_HEAD.size:end]))
        try:
            if opcode == Opcode.SCHEMA:
                schema = Schema.read(body)
                result.schemas[schema.id] = schema
            elif opcode == Opcode.CHANNEL:
                channel = Channel.read(body)
                result.channels[channel.id] = channel
            elif opcode == Opcode.MESSAGE:
                result.messages.append(Message.read(body, length))
            elif opcode == Opcode.CHUNK:
                chunk = Chunk.read(body)
                lost = _read_chunk(chunk, result, pos, end - pos)
            elif opcode == Opcode.MESSAGE_INDEX and lost is not None:
                index = MessageIndex.read(body)
                lost.per_channel[index.channel_id] = len(index.records)
            elif opcode == Opcode.METADATA:
                record = Metadata.read(body)
                if record.name == 'rosbag2':
                    result.rosbag2_metadata = record.metadata.get('serialized_metadata', '')
            elif opcode in (Opcode.DATA_END, Opcode.FOOTER):
                result.complete = True
                result.valid_bytes = end
                break
        except _DAMAGE as exc:
            if opcode != Opcode.CHUNK:
                break
            lost = LostChunk(pos, end - pos, _reason(exc))
            result.lost_chunks.append(lost)
        if opcode not in (Opcode.CHUNK, Opcode.MESSAGE_INDEX):
            lost = None
        pos = end
        result.valid_bytes = pos
    if not result.complete:
        result.discarded_bytes = size - result.valid_bytes
    return result


def _reason(exc: BaseException) -> str:
    return ' '.join((str(exc) or type(exc).__name__).split())


def _read_chunk(chunk: Chunk, result: ScanResult, offset: int, length: int
                ) -> LostChunk | None:
    """Take the records of one chunk; a :class:`LostChunk` (also listed) if it is damaged."""
    try:
        records = breakup_chunk(chunk, validate_crc=True)
    except _DAMAGE as exc:
        lost = LostChunk(offset, length, _reason(exc), start_time=chunk.message_start_time,
                         end_time=chunk.message_end_time)
        result.lost_chunks.append(lost)
        return lost
    result.chunks += 1
    for record in records:
        if isinstance(record, Schema):
            result.schemas[record.id] = record
        elif isinstance(record, Channel):
            result.channels[record.id] = record
        elif isinstance(record, Message):
            result.messages.append(record)
    return None


@dataclasses.dataclass
class RecoveryReport:
    """Outcome of :func:`recover_bag`.

    Attributes
    ----------
    directory : Path
        The bag.
    messages_saved : int
        Messages in the bag afterwards.
    discarded_bytes : int
        Bytes of incomplete tails dropped.
    chunks : int
        Complete chunks read.
    input_files, files : list of str
        Storage files read, and written.
    per_topic : dict of str to int
        Messages saved by topic (topics without messages included).
    lost : list of str
        One line per loss other than an incomplete tail: each damaged chunk with the messages
        it held by topic, messages whose channel record was lost, damaged bytes stepped over.
    lost_messages : int
        Messages known to be lost in damaged chunks or for want of their channel.
    kept : list of str
        Input files kept beside the result (``*.orig``).
    already_complete : bool
        Nothing was done: the bag is complete and its metadata.yaml reads.
    metadata_rebuilt : str
        Why metadata.yaml was rebuilt from the storage files (which were left unchanged), or ''.
    """

    directory: Path
    messages_saved: int = 0
    discarded_bytes: int = 0
    chunks: int = 0
    input_files: list[str] = dataclasses.field(default_factory=list)
    files: list[str] = dataclasses.field(default_factory=list)
    per_topic: dict[str, int] = dataclasses.field(default_factory=dict)
    lost: list[str] = dataclasses.field(default_factory=list)
    lost_messages: int = 0
    kept: list[str] = dataclasses.field(default_factory=list)
    already_complete: bool = False
    metadata_rebuilt: str = ''

    @property
    def bad_chunks(self) -> int:
        """Damaged chunks skipped."""
        return sum(line.startswith('damaged chunk') for line in self.lost)

    def summary(self) -> str:
        """One line for the user."""
        if self.already_complete:
            return (f'{str(self.directory)!r} is complete (metadata.yaml and MCAP summary '
                    f'present); nothing to recover')
        if self.metadata_rebuilt:
            return (f'rebuilt metadata.yaml of {str(self.directory)!r} from its '
                    f'{len(self.input_files)} complete storage file(s), which are unchanged '
                    f'({self.metadata_rebuilt}): {self.messages_saved} messages')
        lost = (f'; lost {self.lost_messages} messages to damage (listed below)'
                if self.lost else '')
        return (f'recovered {self.messages_saved} messages from {self.chunks} complete '
                f'chunk(s) of {len(self.input_files)} file(s); discarded '
                f'{self.discarded_bytes} bytes of an incomplete tail{lost}')


def _bag_files(directory: Path) -> list[Path]:
    def index(p: Path) -> tuple[int, str]:
        stem = p.stem.rpartition('_')[2]
        return (int(stem) if stem.isdigit() else 1 << 30, p.name)
    return sorted(directory.glob('*.mcap'), key=index)


def _old_metadata(directory: Path) -> tuple[md.BagMetadata | None, str]:
    """The bag's metadata.yaml if it reads, else None and why not."""
    try:
        return md.read(directory), ''
    except BagNotFoundError:
        return None, 'metadata.yaml is missing'
    except BagFormatError as exc:
        return None, str(exc)


def _losses(scan: ScanResult, report: RecoveryReport) -> None:
    """Add what ``scan`` lost to damage (besides its incomplete tail) to ``report``."""
    name = scan.path.name

    def topic(channel_id: int) -> str:
        channel = scan.channels.get(channel_id)
        return channel.topic if channel is not None else f'channel {channel_id}'

    for chunk in scan.lost_chunks:
        count = sum(chunk.per_channel.values())
        report.lost_messages += count
        held = (f'{count} messages lost: ' + ', '.join(
            f'{topic(c)} {n}' for c, n in sorted(chunk.per_channel.items()))
            if chunk.per_channel else 'its message count is unknown (no message index)')
        span = (f', log time {chunk.start_time} to {chunk.end_time} ns'
                if chunk.end_time else '')
        report.lost.append(f'damaged chunk in {name} at byte {chunk.offset} ({chunk.length} '
                           f'bytes{span}): {chunk.reason}; {held}')
    if scan.skipped_bytes:
        report.lost.append(f'{name}: stepped over {scan.skipped_bytes} damaged bytes to the '
                           f'next chunk of the summary\'s chunk index')
    orphans: dict[int, int] = {}
    for message in scan.messages:
        if message.channel_id not in scan.channels or \
                scan.channels[message.channel_id].schema_id not in scan.schemas:
            orphans[message.channel_id] = orphans.get(message.channel_id, 0) + 1
    for channel_id, count in sorted(orphans.items()):
        report.lost_messages += count
        what = ('channel record' if channel_id not in scan.channels else 'schema record')
        report.lost.append(f'{name}: {count} messages of channel {channel_id} dropped: its '
                           f'{what} is in no readable chunk and not in a summary section')


def _topic_infos(scans: list[ScanResult], old: md.BagMetadata | None
                 ) -> dict[str, md.TopicInfo]:
    """Every topic of the storage files, with QoS and type hash from their best source.

    The channel metadata first; where it has no QoS profiles or type hash, the old
    metadata.yaml (if it reads) or the files' ``rosbag2`` metadata records.
    """
    known: dict[str, md.TopicInfo] = {}
    for source in [old] + [_embedded(s) for s in scans]:
        for info in (source.topics if source is not None else []):
            known.setdefault(info.name, info)
    topics: dict[str, md.TopicInfo] = {}
    for scan in scans:
        for channel in sorted(scan.channels.values(), key=lambda c: c.id):
            schema = scan.schemas.get(channel.schema_id)
            if schema is None or channel.topic in topics:
                continue
            before = known.get(channel.topic)
            try:
                profiles = profiles_from_yaml(channel.metadata.get('offered_qos_profiles', ''))
            except BagError:
                profiles = []
            topics[channel.topic] = md.TopicInfo(
                name=channel.topic, type=schema.name,
                offered_qos_profiles=profiles or (before.offered_qos_profiles if before else []),
                type_description_hash=(channel.metadata.get('topic_type_hash', '')
                                       or (before.type_description_hash if before else '')),
                serialization_format=channel.message_encoding or 'cdr')
    return topics


def _embedded(scan: ScanResult) -> md.BagMetadata | None:
    """The metadata a file's ``rosbag2`` metadata record holds, if it parses."""
    if not scan.rosbag2_metadata:
        return None
    try:
        return md.parse(f'rosbag2_bagfile_information:\n'
                        f'{_indent(scan.rosbag2_metadata)}', f'{scan.path.name} (rosbag2 record)')
    except BagError:
        return None


def _indent(text: str) -> str:
    return ''.join(f'  {line}\n' for line in text.splitlines())


def _rebuilt_metadata(scans: list[ScanResult], topics: dict[str, md.TopicInfo]
                      ) -> md.BagMetadata:
    """metadata.yaml for complete, undamaged storage files, from their records."""
    meta = md.BagMetadata()
    counts = dict.fromkeys(topics, 0)
    for scan in scans:
        times = [m.log_time for m in scan.messages]
        file = md.FileInfo(path=scan.path.name, message_count=len(times))
        if times:
            file.starting_time, file.duration = min(times), max(times) - min(times)
        meta.files.append(file)
        for message in scan.messages:
            counts[scan.channels[message.channel_id].topic] += 1
    meta.topics = [dataclasses.replace(info, message_count=counts[name])
                   for name, info in topics.items()]
    spans = [(f.starting_time, f.starting_time + f.duration) for f in meta.files
             if f.message_count]
    if spans:
        meta.starting_time = min(a for a, _b in spans)
        meta.duration = max(b for _a, b in spans) - meta.starting_time
    meta.message_count = sum(counts.values())
    return meta


def recover_bag(directory: Path | str, *, force: bool = False, keep_original: bool = False,
                log: Callable[[str], None] | None = None) -> RecoveryReport:
    """Make a bag readable again, in place, and never lose what the user had.

    - Complete storage files and a metadata.yaml that reads: nothing to do (``force``
      rewrites anyway).
    - Complete, undamaged storage files but metadata.yaml missing or unreadable: metadata.yaml
      is rebuilt from the files, which stay as they are; an unreadable one is kept as
      ``metadata.yaml.orig``.
    - Otherwise every complete chunk is rewritten into a new bag. Schemas and channels come
      from the data and summary sections; topics without messages and QoS profiles known only
      to the old metadata.yaml are kept. The old files are deleted unless ``keep_original``;
      when anything but an incomplete tail was lost they are always kept as ``*.orig``.

    Parameters
    ----------
    directory : path
        The bag directory.
    force : bool
        Rewrite even when the bag looks complete.
    keep_original : bool
        Keep each rewritten file as ``<name>.mcap.orig`` instead of deleting it.
    log : callable, optional
        Receives one line per storage file scanned.

    Raises
    ------
    BagNotFoundError
        No such directory, or no ``*.mcap`` file in it.
    BagFormatError
        A file is not MCAP at all, or not one message can be saved; nothing was changed.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise BagNotFoundError(f'bag {str(directory)!r} does not exist (or is not a directory)')
    paths = _bag_files(directory)
    if not paths:
        raise BagNotFoundError(f'{str(directory)!r} holds no .mcap file to recover')
    report = RecoveryReport(directory=directory, input_files=[p.name for p in paths])
    scans = [scan_mcap(p) for p in paths]
    old, unreadable = _old_metadata(directory)
    for scan in scans:
        _losses(scan, report)
        if log is not None:
            state = 'complete' if scan.complete else 'truncated'
            damage = f', {scan.bad_chunks} damaged chunk(s)' if scan.bad_chunks else ''
            log(f'{scan.path.name}: {state}, {scan.chunks} complete chunk(s){damage}, '
                f'{len(scan.messages)} messages, {scan.discarded_bytes} bytes of tail '
                f'discarded')
    intact = all(s.complete and not s.damaged for s in scans) and not report.lost
    if not force and intact and old is not None:
        report.already_complete = True
        return report
    topics = _topic_infos(scans, old)
    if not force and intact:
        meta = _rebuilt_metadata(scans, topics)
        if not meta.message_count:
            raise BagFormatError(f'nothing to recover in {str(directory)!r}: its storage '
                                 f'files hold no message; nothing was changed')
        _keep_bad_metadata(directory, unreadable)
        md.write(directory, meta)
        report.metadata_rebuilt = unreadable
        _fill(report, meta)
        return report
    return _rewrite(directory, paths, scans, topics, report, unreadable,
                    keep_original or bool(report.lost))


def _keep_bad_metadata(directory: Path, unreadable: str) -> None:
    path = directory / md.METADATA_FILE
    if unreadable and path.exists():
        path.replace(path.with_name(md.METADATA_FILE + '.orig'))


def _fill(report: RecoveryReport, meta: md.BagMetadata) -> None:
    report.messages_saved = meta.message_count
    report.files = meta.relative_file_paths
    report.per_topic = {t.name: t.message_count for t in meta.topics}


def _rewrite(directory: Path, paths: list[Path], scans: list[ScanResult],
             topics: dict[str, md.TopicInfo], report: RecoveryReport, unreadable: str,
             keep: bool) -> RecoveryReport:
    """Write the saved messages into a new bag and put it in place of the old files."""
    tmp = directory / '.recovering'
    if tmp.exists():
        shutil.rmtree(tmp)
    writer = BagWriter(tmp, file_stem=directory.name)
    try:
        for info in topics.values():
            writer.add_topic(info.name, info.type, info.offered_qos_profiles,
                             info.type_description_hash,
                             definition=_definition(scans, info.name),
                             serialization_format=info.serialization_format)
        for scan in scans:
            report.chunks += scan.chunks
            report.discarded_bytes += scan.discarded_bytes
            for message in scan.messages:
                channel = scan.channels.get(message.channel_id)
                if channel is None or not writer.has_topic(channel.topic):
                    continue  # counted by _losses
                writer.write(channel.topic, bytes(message.data), message.log_time,
                             message.publish_time, message.sequence)
        meta = writer.close()
        if not meta.message_count:
            raise BagFormatError(
                f'nothing to recover in {str(directory)!r}: no complete message in '
                f'{len(paths)} storage file(s) ({report.discarded_bytes} bytes of incomplete '
                f'tail); nothing was changed')
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    for path in paths:
        if keep:
            kept = path.with_name(path.name + '.orig')
            path.replace(kept)
            report.kept.append(kept.name)
        else:
            path.unlink()
    for name in meta.relative_file_paths:
        (tmp / name).replace(directory / name)
    _keep_bad_metadata(directory, unreadable)
    (tmp / md.METADATA_FILE).replace(directory / md.METADATA_FILE)
    shutil.rmtree(tmp, ignore_errors=True)
    _fill(report, meta)
    return report


def _definition(scans: list[ScanResult], topic: str) -> str:
    for scan in scans:
        for channel in scan.channels.values():
            schema = scan.schemas.get(channel.schema_id)
            if channel.topic == topic and schema is not None:
                return schema.data.decode('utf-8', errors='replace')
    return ''
