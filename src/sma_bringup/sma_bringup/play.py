"""``ros2 run sma_bringup play``: play a rosbag2 bag (MCAP storage) back onto its topics.

Publishes every message at its recorded receive time (scaled by ``--rate``) with the QoS the
recorded publishers offered (rosbag2's rule: their common profile with keep-last-10 history,
or the default profile if they differed), optionally publishing ``/clock``
(rosgraph_msgs/Clock) with the bag time for ``use_sim_time`` nodes. Timing uses
``time.perf_counter`` with a final busy-wait slice. A missing, truncated or corrupt bag gives a
one-line error and exit status 2.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any, Sequence

import yaml

from sma_bag import qos as bq
from sma_bag import selection
from sma_bag.errors import BagError, MessageDefinitionError
from sma_bag.reader import BagReader
from sma_bag.schedule import PlaybackSchedule
from sma_bringup.record import split_ros_args
from sma_common import StopSignals

PROG = 'play'
#: After a publisher sees its subscribers, the subscribers' side of the DDS match may still be
#: under way; messages published before it completes are not delivered to volatile readers.
MATCH_SETTLE = 0.25
MAX_TIMING_SAMPLES = 2_000_000
ACK_WAIT = 2.0              # s, longest wait at the end for reliable subscribers' acks


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``play``."""
    parser = argparse.ArgumentParser(
        prog=PROG, description='Play back a rosbag2 bag (MCAP storage) with recorded timing.')
    parser.add_argument('bag', type=Path, help='bag directory (holding metadata.yaml), or a '
                        'single .mcap storage file')
    parser.add_argument('-r', '--rate', type=float, default=1.0,
                        help='playback speed factor, > 0 (default: %(default)s)')
    parser.add_argument('-l', '--loop', action='store_true', help='play the bag repeatedly')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='play only these topics')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                        help='start S seconds after the first message')
    parser.add_argument('--clock', nargs='?', type=float, const=100.0, default=None,
                        metavar='HZ', help='publish /clock with the bag time at HZ '
                        '(default when given: 100)')
    parser.add_argument('-m', '--remap', nargs='+', default=[], metavar='FROM:=TO',
                        help='play topic FROM on topic TO')
    parser.add_argument('--qos-override', action='append', default=[],
                        metavar='TOPIC:KEY=VALUE[,...]',
                        help='override the publisher QoS of a topic, e.g. '
                        '/wire_states:reliability=best_effort,depth=50')
    parser.add_argument('--qos-profile-overrides-path', type=Path, metavar='FILE',
                        help='YAML file of per-topic QoS overrides (rosbag2 format)')
    parser.add_argument('-d', '--delay', type=float, default=0.0, metavar='S',
                        help='sleep S seconds after creating the publishers')
    parser.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                        help='wait up to S seconds until every publisher has a subscriber '
                        f'(then {MATCH_SETTLE} s more for the match to complete)')
    parser.add_argument('--busy-wait', type=float, default=0.5, metavar='MS',
                        help='busy-wait the last MS milliseconds before each message '
                        '(default: %(default)s)')
    parser.add_argument('--node-name', default='sma_bag_player', help='player node name')
    return parser


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse and check the arguments (argparse exits 2 with a one-line reason)."""
    parser = build_parser()
    args = parser.parse_args(split_ros_args(list(sys.argv[1:] if argv is None else argv))[0])
    if not args.rate > 0.0 or args.rate == float('inf'):
        parser.error(f'--rate must be a finite number > 0, got {args.rate!r}')
    if args.clock is not None and not args.clock > 0.0:
        parser.error(f'--clock rate must be > 0 [Hz], got {args.clock!r}')
    for name in ('start_offset', 'delay', 'wait_for_subscribers', 'busy_wait'):
        if getattr(args, name) < 0.0:
            parser.error(f'--{name.replace("_", "-")} must be >= 0, got {getattr(args, name)!r}')
    remaps: dict[str, str] = {}
    for item in args.remap:
        src, sep, dst = item.partition(':=')
        if not sep or not src or not dst:
            parser.error(f'--remap items must be FROM:=TO, got {item!r}')
        remaps[src] = dst
    args.remaps = remaps
    overrides: dict[str, dict[str, Any]] = {}
    try:
        if args.qos_profile_overrides_path is not None:
            try:
                doc = yaml.safe_load(args.qos_profile_overrides_path.read_text())
            except (OSError, yaml.YAMLError) as exc:
                parser.error(f'cannot read {str(args.qos_profile_overrides_path)!r}: {exc}')
            if not isinstance(doc, dict):
                parser.error(f'{str(args.qos_profile_overrides_path)!r} must map topics to '
                             f'QoS policies')
            for topic, item in doc.items():
                overrides.setdefault(selection.absolute(str(topic)), {}).update(
                    bq.override_from_mapping(str(topic), item))
        for text in args.qos_override:
            topic, fields = bq.parse_override(text)
            overrides.setdefault(selection.absolute(topic), {}).update(fields)
        for fields in overrides.values():
            bq.apply_override(bq.QosProfile(), fields)
    except BagError as exc:
        parser.error(str(exc))
    args.qos_overrides = overrides
    return args


class Progress:
    """A one-line progress indicator, redrawn at most 10 times a second on a terminal."""

    def __init__(self, total_s: float, enabled: bool) -> None:
        self.total_s = total_s
        self.enabled = enabled
        self._last = 0.0

    def update(self, elapsed_s: float, count: int, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last < 0.1:
            return
        self._last = now
        pct = 100.0 * elapsed_s / self.total_s if self.total_s > 0 else 100.0
        sys.stdout.write(f'\r[{PROG}] {elapsed_s:8.2f} / {self.total_s:.2f} s  '
                         f'({min(pct, 100.0):5.1f} %)  {count} messages ')
        sys.stdout.flush()

    def done(self) -> None:
        if self.enabled:
            sys.stdout.write('\n')
            sys.stdout.flush()


def _say(line: str) -> None:
    """Print a line on stdout; once stdout is a closed pipe (``play ... | head -1``), go on
    playing and print nothing more."""
    try:
        print(line, flush=True)
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def _percentile(values: list[float], q: float) -> float:
    """The ``q`` th percentile of a non-empty list."""
    ordered = sorted(values)
    k = min(len(ordered) - 1, max(0, int(round(q / 100.0 * (len(ordered) - 1)))))
    return ordered[k]


def _one_line(exc: BaseException) -> str:
    """The error's text on one line (parser messages carry newlines and indentation)."""
    return ' '.join(str(exc).split())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run sma_bringup play``."""
    args = parse_args(argv)
    try:
        reader = BagReader(args.bag)
        chosen, warnings = selection.select(reader.metadata.topics, args.topics, args.remaps,
                                            args.qos_overrides)
        start = reader.start_time + int(round(args.start_offset * 1e9))
        if args.start_offset and start > reader.end_time:
            raise BagError(f'--start-offset {args.start_offset!r} s is beyond the bag\'s '
                           f'duration of {reader.metadata.duration * 1e-9:.3f} s')
    except BagError as exc:
        print(f'{PROG}: error: {_one_line(exc)}', file=sys.stderr)
        return 2
    for text in warnings:
        print(f'[{PROG}] warning: {text}', file=sys.stderr)
    skipped: dict[str, int] = {}
    if reader.first_log_time < start:
        try:
            skipped = reader.count_before(start)
        except BagError as exc:
            print(f'{PROG}: error: {_one_line(exc)}', file=sys.stderr)
            return 2
        if not args.start_offset:
            # rosbag2 plays from starting_time too, without saying so
            print(f'[{PROG}] warning: metadata.yaml\'s starting_time is '
                  f'{(start - reader.first_log_time) * 1e-9:.9f} s after the first message of '
                  f'the storage files; the {sum(skipped.values())} of '
                  f'{reader.metadata.message_count} messages before it are not played',
                  file=sys.stderr, flush=True)

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    from sma_bag.ros import message_class, to_rclpy

    stop = StopSignals().install()
    ros_args = split_ros_args(list(sys.argv[1:] if argv is None else argv))[1]
    rclpy.init(args=[PROG, *ros_args],
               signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = rclpy.create_node(args.node_name, enable_rosout=False,
                                 start_parameter_services=False)
        publishers: dict[str, Any] = {}
        for topic in chosen:
            try:
                msg_type = message_class(topic.info.type)
            except MessageDefinitionError as exc:
                # rosbag2's player skips such a topic with this warning and plays the rest
                print(f"[{PROG}] warning: Ignoring a topic '{topic.name}', reason: {exc}",
                      file=sys.stderr, flush=True)
                continue
            publishers[topic.name] = node.create_publisher(msg_type, topic.out,
                                                           to_rclpy(topic.profile))
            profile = topic.profile
            before = skipped.get(topic.name, 0)
            count = (f'{topic.info.message_count - before} of {topic.info.message_count} '
                     f'messages' if before else f'{topic.info.message_count} messages')
            _say(f'[{PROG}] {topic.name} -> {topic.out} [{topic.info.type}] '
                 f'({profile.reliability}, {profile.durability}, depth {profile.depth}), '
                 f'{count}')
        if not publishers:
            raise BagError(f'none of the {len(chosen)} topic(s) to play has an installed '
                           f'message type')
        wanted = list(publishers)
        clock_pub = None
        if args.clock is not None:
            clock_pub = node.create_publisher(
                Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        if args.wait_for_subscribers:
            deadline = time.monotonic() + args.wait_for_subscribers
            waited = list(publishers.values()) + ([clock_pub] if clock_pub is not None else [])
            while time.monotonic() < deadline and not stop.is_set() and not all(
                    p.get_subscription_count() > 0 for p in waited):
                time.sleep(0.01)
            stop.wait(MATCH_SETTLE)
        if args.delay:
            stop.wait(args.delay)
        code = _play(args, reader, wanted, start, publishers, clock_pub, Clock, stop)
        # a reliable subscriber gets the last messages too: wait (bounded) for its
        # acknowledgements before the publishers go (exiting at once lost the last one)
        from rclpy.duration import Duration
        deadline = time.monotonic() + ACK_WAIT
        for pub in publishers.values():
            left = max(deadline - time.monotonic(), 0.0)
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
    except BagError as exc:
        print(f'\n{PROG}: error: {_one_line(exc)}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def _play(args: argparse.Namespace, reader: BagReader, wanted: list[str], start: int,
          publishers: dict[str, Any], clock_pub: Any, clock_type: type,
          stop: threading.Event) -> int:
    """The playback loop; returns the exit code."""
    schedule = PlaybackSchedule(args.rate, busy_slice=args.busy_wait * 1e-3)
    total_s = max(reader.end_time - start, 0) * 1e-9
    progress = Progress(total_s, sys.stdout.isatty())
    clock_period = None if args.clock is None else 1.0 / args.clock
    lateness: list[float] = []
    count = 0
    loops = 0
    started = time.perf_counter()

    def publish_clock() -> None:
        msg = clock_type()
        ns = schedule.bag_time()
        msg.clock.sec, msg.clock.nanosec = divmod(ns, 10**9)
        clock_pub.publish(msg)

    while not stop.is_set():
        # Open the bag and decode the first chunk before the clock starts, and keep the
        # garbage collector from pausing the loop mid-schedule.
        messages = reader.messages(topics=wanted, start_time=start)
        first = next(messages, None)
        gc.collect()
        gc.disable()
        try:
            schedule.start(start)
            next_clock = schedule.clock() if clock_period else float('inf')
            for message in itertools.chain([first] if first is not None else [], messages):
                due = schedule.wall_time(message.log_time)
                while next_clock <= due and not stop.is_set():
                    schedule.wait_until(next_clock, stop.is_set)
                    publish_clock()
                    next_clock += clock_period
                if stop.is_set():
                    break
                late = schedule.wait_until(due, stop.is_set)
                if stop.is_set():
                    break
                publishers[message.topic].publish(message.data)
                count += 1
                if len(lateness) < MAX_TIMING_SAMPLES:
                    lateness.append(late)
                progress.update((message.log_time - start) * 1e-9, count)
        finally:
            gc.enable()
        loops += 1
        if not args.loop:
            break
    if clock_pub is not None and not stop.is_set():
        publish_clock()
    progress.update(total_s if not stop.is_set() else 0.0, count, force=True)
    progress.done()
    elapsed = time.perf_counter() - started
    timing = (f'publish lateness p50 {_percentile(lateness, 50) * 1e6:.0f} us, '
              f'p99 {_percentile(lateness, 99) * 1e6:.0f} us' if lateness
              else 'no publish lateness to report')
    _say(f'[{PROG}] published {count} messages in {elapsed:.2f} s ({loops} pass(es)); '
         f'{timing}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
