"""``ros2 run sma_bringup record``: record topics into a rosbag2 bag (MCAP storage).

Discovers the publishers of the requested topics (or of every topic with ``--all``, polling for
new ones), subscribes with the QoS rosbag2 would request (reliable only if every publisher is
reliable, transient-local only if every publisher is), takes the serialised messages without
deserialising them, and writes them from a separate thread into ``DIR/DIR_0.mcap``. The run
counts as started -- the line ``[record] ready`` is printed -- only once every requested topic
is subscribed and matched to the publishers seen, so that messages published after that line
are recorded. While some requested topics have no publisher yet but every other one is matched,
the line ``[record] matched: ...; still without publishers: TOPICS`` says so (a scenario that
publishes the last topic can start on it). SIGINT or SIGTERM ends the run cleanly: the queue
is drained, the MCAP summary and ``metadata.yaml`` are written, and a line per topic reports
messages received and written.
"""

from __future__ import annotations

import argparse
import dataclasses
import queue
import sys
import threading
import time
from pathlib import Path
from typing import Any, Sequence

from sma_bag import qos as bq
from sma_bag.errors import BagError
from sma_bag.writer import DEFAULT_PRESET, PRESETS, BagWriter
from sma_common import StopSignals

PROG = 'record'
#: Subscription history depth: big enough to ride out a chunk compression on the writer.
SUBSCRIPTION_DEPTH = 1000
#: After the subscriptions see their publishers, the publishers' side of the DDS match may still
#: be under way (a volatile writer does not resend what it published before it matched): wait
#: this long [s] before announcing the run as started.
READY_SETTLE = 0.3


@dataclasses.dataclass
class TopicStats:
    """Counters of one recorded topic."""

    name: str
    type: str
    received: int = 0
    written: int = 0
    dropped: int = 0
    seq_gaps: int = 0
    last_seq: int | None = None
    single_publisher: bool = True


class BagSink:
    """The writer thread: takes (topic, data, log_time, publish_time) from a queue and writes.

    Parameters
    ----------
    writer : BagWriter
        The bag being written (used only from this sink's thread once started).
    max_queue_bytes : int
        Messages beyond this many queued bytes are dropped and counted (never silently).
    flush_interval : float
        End the chunk in progress at least this often [s] of wall time, so that a killed
        recorder loses at most this much.
    """

    def __init__(self, writer: BagWriter, max_queue_bytes: int, flush_interval: float) -> None:
        self.writer = writer
        self.max_queue_bytes = max_queue_bytes
        self.flush_interval = flush_interval
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self.enqueued_bytes = 0     # written by the receiving thread only
        self.dequeued_bytes = 0     # written by the sink thread only
        self.peak_queue_bytes = 0
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name='bag-writer', daemon=True)

    def start(self) -> None:
        self._thread.start()

    def put(self, item: tuple[TopicStats, bytes, int, int]) -> bool:
        """Queue one message; False (and nothing queued) when the queue is over its limit."""
        backlog = self.enqueued_bytes - self.dequeued_bytes
        if backlog > self.peak_queue_bytes:
            self.peak_queue_bytes = backlog
        if backlog + len(item[1]) > self.max_queue_bytes or self.error is not None:
            return False
        self.enqueued_bytes += len(item[1])
        self._queue.put(item)
        return True

    def add_topic(self, *args: Any, **kwargs: Any) -> None:
        """Declare a topic (in the sink thread, in order with the messages)."""
        self._queue.put(('topic', args, kwargs))

    def _run(self) -> None:
        writer = self.writer
        last_flush = time.monotonic()
        dirty = False
        while True:
            try:
                item = self._queue.get(timeout=0.05)
            except queue.Empty:
                item = False
            try:
                if item is None:
                    return
                if item is not False:
                    if item[0] == 'topic':
                        writer.add_topic(*item[1], **item[2])
                    else:
                        stats, data, log_time, publish_time = item
                        self.dequeued_bytes += len(data)
                        writer.write(stats.name, data, log_time, publish_time)
                        stats.written += 1
                        dirty = True
                now = time.monotonic()
                if dirty and now - last_flush >= self.flush_interval:
                    writer.flush()
                    last_flush = now
                    dirty = False
            except BaseException as exc:  # reported by the main thread; keep draining
                if self.error is None:
                    self.error = exc

    def stop(self) -> None:
        """Write everything queued, then return."""
        self._queue.put(None)
        self._thread.join()


class Recorder:
    """Discovery, subscriptions and the take loop (the thin rclpy adapter of the recorder)."""

    def __init__(self, node: Any, sink: BagSink, topics: Sequence[str] | None,
                 include_hidden: bool, polling_interval: float,
                 qos_overrides: dict[str, dict[str, Any]]) -> None:
        self.node = node
        self.sink = sink
        self.requested = None if topics is None else [node.resolve_topic_name(t)
                                                      for t in topics]
        self.include_hidden = include_hidden
        self.polling_interval = polling_interval
        self.qos_overrides = qos_overrides
        self.stats: dict[str, TopicStats] = {}
        self._subs: dict[str, Any] = {}
        self._expected_publishers: dict[str, int] = {}
        self._skipped: set[str] = set()
        self._wait_set: Any = None
        self.ready = False
        self.stop_requested = False

    # discovery -----------------------------------------------------------------------------
    def discover(self) -> None:
        """Subscribe to every wanted topic that has publishers and is not subscribed yet."""
        from sma_bag.ros import message_class, RawWaitSet, from_rclpy, to_rclpy

        changed = False
        for name, types in self.node.get_topic_names_and_types():
            if name in self._subs or name in self._skipped:
                continue
            if self.requested is not None and name not in self.requested:
                continue
            if self.requested is None and not self.include_hidden and _hidden(name):
                continue
            infos = [i for i in self.node.get_publishers_info_by_topic(name)
                     if not (i.node_name == self.node.get_name()
                             and i.node_namespace == self.node.get_namespace())]
            if not infos:
                continue
            type_name = types[0]
            if len(types) > 1:
                _warn(f'topic {name!r} has several types {types!r}; recording {type_name!r}')
            try:
                msg_type = message_class(type_name)
            except BagError as exc:
                _warn(f'not recording {name!r}: {exc}')
                self._skipped.add(name)
                continue
            offers = [from_rclpy(i.qos_profile) for i in infos if i.topic_type == type_name]
            request, warnings = bq.adapt_request_to_offers(offers)
            for text in warnings:
                _warn(f'{name}: {text}')
            if name in self.qos_overrides:
                request = bq.apply_override(request, self.qos_overrides[name])
            hashes = {str(i.topic_type_hash) for i in infos if i.topic_type == type_name}
            type_hash = sorted(hashes)[0] if len(hashes) == 1 else None
            stats = TopicStats(name=name, type=type_name, single_publisher=len(infos) == 1)
            self.stats[name] = stats
            self.sink.add_topic(name, type_name, offers, type_hash)
            sub = self.node.create_subscription(
                msg_type, name, _no_callback, to_rclpy(request, depth=SUBSCRIPTION_DEPTH),
                raw=True)
            self._subs[name] = sub
            self._expected_publishers[name] = len(infos)
            changed = True
            print(f'[{PROG}] subscribed to {name} [{type_name}] ({len(infos)} publisher(s), '
                  f'{request.reliability}, {request.durability})', flush=True)
        if changed:
            self._wait_set = RawWaitSet(self.node.context, list(self._subs.values()))

    def check_ready(self) -> bool:
        """Whether every requested topic is subscribed and matched to its publishers."""
        if self.requested is not None and any(t not in self._subs for t in self.requested):
            return False
        if self.requested is None and not self._subs:
            return False
        return self.check_matched()

    def check_matched(self) -> bool:
        """Whether every topic subscribed so far is matched to the publishers it was seen with
        (requested topics without publishers yet aside: see :meth:`missing`)."""
        return bool(self._subs) and all(
            sub.get_publisher_count() >= self._expected_publishers[name]
            for name, sub in self._subs.items())

    def missing(self) -> list[str]:
        """Requested topics without a subscription yet."""
        return [t for t in (self.requested or []) if t not in self._subs]

    # recording -----------------------------------------------------------------------------
    def spin_once(self, timeout_s: float) -> None:
        """Wait for messages at most ``timeout_s`` and take all that are ready."""
        if self._wait_set is None:
            time.sleep(timeout_s)
            return
        take = self._wait_set.take
        put = self.sink.put
        for sub in self._wait_set.wait(timeout_s):
            stats = self.stats[sub.topic_name]
            for _ in range(SUBSCRIPTION_DEPTH):
                item = take(sub)
                if item is None:
                    break
                data, info = item
                stats.received += 1
                log_time = info.get('received_timestamp') or time.time_ns()
                publish_time = info.get('source_timestamp') or log_time
                seq = info.get('publication_sequence_number')
                if stats.single_publisher and seq:
                    if stats.last_seq is not None and seq > stats.last_seq + 1:
                        stats.seq_gaps += seq - stats.last_seq - 1
                    stats.last_seq = seq
                if not put((stats, data, log_time, publish_time)):
                    stats.dropped += 1


def _no_callback(_msg: Any) -> None:
    """Subscriptions are taken from directly; this callback is never called."""


def _hidden(name: str) -> bool:
    return any(part.startswith('_') for part in name.split('/'))


def _warn(text: str) -> None:
    print(f'[{PROG}] warning: {text}', file=sys.stderr, flush=True)


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """Split a command line into the tool's own arguments and ``--ros-args ... [--]``.

    rclpy's ``remove_ros_args`` would also take ``FROM:=TO`` items (rcl's deprecated remap
    syntax), which ``--remap`` uses, so the split is done here.
    """
    own: list[str] = []
    ros: list[str] = []
    inside = False
    for arg in argv:
        if arg == '--ros-args':
            inside = True
            ros.append(arg)
        elif inside and arg == '--':
            inside = False
        elif inside:
            ros.append(arg)
        else:
            own.append(arg)
    return own, ros


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``record``."""
    parser = argparse.ArgumentParser(
        prog=PROG, description='Record ROS 2 topics into a rosbag2 bag (MCAP storage).')
    parser.add_argument('-o', '--output', required=True, type=Path,
                        help='bag directory to create (must not exist, or be empty)')
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument('--topics', nargs='+', metavar='TOPIC', help='topics to record')
    group.add_argument('-a', '--all', action='store_true',
                       help='record every topic that has publishers, discovering new ones')
    parser.add_argument('--include-hidden-topics', action='store_true',
                        help='with --all, also record hidden topics (a part starting with _)')
    parser.add_argument('-d', '--max-duration', '--max-bag-duration', type=float, default=0.0,
                        metavar='S', help='split to a new storage file after S seconds '
                        '(rosbag2 --max-bag-duration; 0: never)')
    parser.add_argument('-b', '--max-size', '--max-bag-size', type=int, default=0,
                        metavar='BYTES', help='split to a new storage file after BYTES bytes '
                        '(rosbag2 --max-bag-size; 0: never)')
    parser.add_argument('--stop-after', type=float, default=0.0, metavar='S',
                        help='end the recording S seconds after it is ready (0: run until '
                        'SIGINT/SIGTERM)')
    parser.add_argument('--storage-preset', '--storage-preset-profile', default=DEFAULT_PRESET,
                        choices=sorted(PRESETS), help='MCAP writer preset (default: '
                        '%(default)s)')
    parser.add_argument('--flush-interval', type=float, default=1.0, metavar='S',
                        help='end the MCAP chunk in progress at least every S seconds, bounding '
                        'what a killed recorder loses (default: %(default)s)')
    parser.add_argument('--max-cache-size', type=int, default=256 * 1024 * 1024,
                        metavar='BYTES', help='bytes of messages the writer queue may hold '
                        'before messages are dropped and counted (default: %(default)s)')
    parser.add_argument('-p', '--polling-interval', type=float, default=100.0, metavar='MS',
                        help='topic discovery period [ms] (default: %(default)s)')
    parser.add_argument('--qos-override', action='append', default=[],
                        metavar='TOPIC:KEY=VALUE[,...]',
                        help='override the requested QoS of a topic, e.g. '
                        '/scan:reliability=best_effort,depth=100')
    parser.add_argument('--custom-data', nargs='*', default=[], metavar='KEY=VALUE',
                        help='key=value pairs stored in metadata.yaml custom_data')
    parser.add_argument('--node-name', default='sma_bag_recorder', help='recorder node name')
    return parser


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse and check the arguments (argparse exits 2 with a one-line reason)."""
    parser = build_parser()
    args_in = split_ros_args(list(sys.argv[1:] if argv is None else argv))[0]
    args = parser.parse_args(args_in)
    for name in ('max_duration', 'stop_after', 'flush_interval'):
        if getattr(args, name) < 0:
            parser.error(f'--{name.replace("_", "-")} must be >= 0, got {getattr(args, name)!r}')
    if args.max_size < 0 or args.max_cache_size <= 0 or args.polling_interval <= 0:
        parser.error('--max-size must be >= 0, --max-cache-size and --polling-interval > 0')
    overrides: dict[str, dict[str, Any]] = {}
    try:
        for text in args.qos_override:
            topic, fields = bq.parse_override(text)
            topic = topic if topic.startswith('/') else '/' + topic
            overrides.setdefault(topic, {}).update(fields)
            bq.apply_override(bq.QosProfile(), overrides[topic])
    except BagError as exc:
        parser.error(str(exc))
    args.qos_overrides = overrides
    custom: dict[str, str] = {}
    for item in args.custom_data:
        key, eq, value = item.partition('=')
        if not eq or not key:
            parser.error(f'--custom-data items must be KEY=VALUE, got {item!r}')
        custom[key] = value
    args.custom = custom
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run sma_bringup record``."""
    args = parse_args(argv)
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    try:
        writer = BagWriter(args.output, preset=args.storage_preset,
                           max_file_size=args.max_size,
                           max_file_duration=int(args.max_duration * 1e9),
                           custom_data=args.custom)
    except BagError as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    sink = BagSink(writer, args.max_cache_size, args.flush_interval)
    stop = StopSignals().install()
    ros_args = split_ros_args(list(sys.argv[1:] if argv is None else argv))[1]
    rclpy.init(args=[PROG, *ros_args],
               signal_handler_options=SignalHandlerOptions.NO)
    node = None
    recorder = None
    started = time.monotonic()
    try:
        node = rclpy.create_node(args.node_name, enable_rosout=False,
                                 start_parameter_services=False)
        sink.start()
        recorder = Recorder(node, sink, args.topics, args.include_hidden_topics,
                            args.polling_interval / 1000.0, args.qos_overrides)
        wanted = ', '.join(recorder.requested) if recorder.requested else 'all topics'
        print(f'[{PROG}] writing {args.output} (preset {args.storage_preset}); waiting for '
              f'publishers of {wanted}', flush=True)
        next_discovery = 0.0
        ready_at = None
        matched_at = None
        partial: tuple[tuple[str, ...], float] | None = None   # (missing topics, matched since)
        partial_said: tuple[str, ...] = ()
        last_wait_note = time.monotonic()
        while not stop.is_set():
            now = time.monotonic()
            if now >= next_discovery and (args.all or not recorder.ready):
                recorder.discover()
                next_discovery = now + recorder.polling_interval
            if not recorder.ready:
                if matched_at is None and recorder.check_ready():
                    matched_at = now
                if matched_at is not None and now - matched_at >= READY_SETTLE:
                    recorder.ready = True
                    ready_at = time.monotonic()
                    print(f'[{PROG}] ready: recording {len(recorder.stats)} topic(s)',
                          flush=True)
                else:
                    missing = tuple(recorder.missing())
                    if not missing or not recorder.check_matched():
                        partial = None
                    elif partial is None or partial[0] != missing:
                        partial = (missing, now)
                    elif missing != partial_said and now - partial[1] >= READY_SETTLE:
                        # a graph whose last publisher starts only once the others are
                        # recorded (the sim runner's scenario node) waits for this line
                        partial_said = missing
                        print(f'[{PROG}] matched: recording {len(recorder.stats)} topic(s); '
                              f'still without publishers: {", ".join(missing)}', flush=True)
                    if now - last_wait_note > 5.0:
                        last_wait_note = now
                        print(f'[{PROG}] still waiting for: '
                              f'{", ".join(missing) or "publisher matching"}', flush=True)
            if sink.error is not None:
                print(f'{PROG}: error: writing failed: {sink.error}', file=sys.stderr)
                break
            if ready_at is not None and args.stop_after and \
                    time.monotonic() - ready_at >= args.stop_after:
                break
            recorder.spin_once(0.05 if recorder.ready else 0.005)
    finally:
        sink.stop()
        code = _finish(writer, sink, recorder, time.monotonic() - started)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def _finish(writer: BagWriter, sink: BagSink, recorder: Recorder | None,
            elapsed: float) -> int:
    """Close the bag and print the per-topic summary; the exit code."""
    code = 0
    try:
        meta = writer.close()
    except (BagError, OSError) as exc:
        print(f'{PROG}: error: cannot finish the bag: {exc}', file=sys.stderr)
        return 1
    if sink.error is not None:
        print(f'{PROG}: error: {sink.error}', file=sys.stderr)
        code = 1
    stats = list(recorder.stats.values()) if recorder is not None else []
    received = sum(s.received for s in stats)
    written = sum(s.written for s in stats)
    dropped = sum(s.dropped for s in stats)
    gaps = sum(s.seq_gaps for s in stats)
    width = max([len(s.name) for s in stats] + [5])
    print(f'[{PROG}] bag {writer.directory} closed after {elapsed:.1f} s: '
          f'{meta.message_count} messages in {len(meta.files)} file(s)', flush=True)
    for s in stats:
        print(f'[{PROG}]   {s.name:<{width}}  {s.type:<34} received {s.received:>8}  '
              f'written {s.written:>8}  dropped {s.dropped}', flush=True)
    print(f'[{PROG}] total: received {received}, written {written}, dropped {dropped}'
          f'{f", {gaps} lost before reaching the recorder (sequence gaps)" if gaps else ""}',
          flush=True)
    if dropped:
        print(f'[{PROG}] warning: the writer could not keep up: {dropped} messages dropped '
              f'(queue limit {sink.max_queue_bytes} bytes, peak {sink.peak_queue_bytes})',
              file=sys.stderr, flush=True)
    if received != written + dropped:
        print(f'[{PROG}] error: {received - written - dropped} messages unaccounted for',
              file=sys.stderr, flush=True)
        code = 1
    return code


if __name__ == '__main__':
    sys.exit(main())
