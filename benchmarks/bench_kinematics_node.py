"""Latency of the kinematics node: wire_strain -> tip_pose, measured across processes.

Starts ``ros2 run sma_kinematics kinematics`` (the installed executable) as a process in its own
ROS domain on loopback, publishes ``wire_strain`` at a fixed rate (default 200 Hz) for a
configuration that moves every tick, and measures for every ``tip_pose`` the time between the
input's header stamp (taken from the wall clock just before publishing) and its reception here.
Prints p50 / p99 / max per robot, next to the node's own timings from its ``/diagnostics``:
input -> ``tip_pose`` published, the whole ``wire_strain`` callback, and the ``backbone`` /
``markers`` timer callbacks (how long display work holds the node's executor). Nothing is
asserted: this is a figure, not a test.

This process freezes its heap (``gc.freeze``) once set up, as the node does, so that a full
collection of its own imports (tens of milliseconds) is not counted as the node's latency.
``--display`` also subscribes to ``backbone`` and ``markers`` here, as a viewer would, so the
node really sends them. ``--relay`` adds a row for a relay node (this script with
``--as-relay``) that only republishes each input's stamp: the floor that rclpy and the
middleware set between two Python processes.

Usage::

    python benchmarks/bench_kinematics_node.py [--robots atbr_tendril goergen_3wire]
        [--rate 200] [--duration 5] [--domain-id 22] [--display] [--relay]
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

DEFAULT_DOMAIN = 22
CLOCK_TICK = 1.0 / os.sysconf('SC_CLK_TCK')   # s, unit of the CPU times in /proc/<pid>/stat
WARMUP = 50          # samples discarded at the start of each run


def _configurations(robot: str, count: int) -> list:
    """A moving configuration per tick: each section bends and turns slowly."""
    from sma_kinematics.arc import Arc
    from sma_description import load_robot

    d = load_robot(robot)
    out = []
    for k in range(count):
        t = 2.0 * math.pi * k / count
        arcs = []
        for i, s in enumerate(d.sections):
            if s.kind == 'tendril':
                arcs.append(Arc(40.0 + 20.0 * math.sin(t + i), t + i, s.length * 0.97))
            elif s.planar:
                arcs.append(Arc(6.0 * math.sin(t + i), 0.0, s.length))
            else:
                arcs.append(Arc(math.radians(15.0) / s.length, t, s.length))
        out.append(arcs)
    return out


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] the process ``pid`` has used so far (Linux /proc)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) * CLOCK_TICK


def run_one(robot: str, rate: float, duration: float, domain_id: int, log_dir: Path,
            display: bool = False, relay: bool = False) -> dict:
    """Run the node for one robot (or, with ``relay``, the relay node fed that robot's
    strains); return latency figures [ms] and counts."""
    import rclpy
    from ament_index_python.packages import get_package_prefix
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path as PathMsg
    from visualization_msgs.msg import MarkerArray
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from sma_kinematics.mappings import wire_strains
    from sma_description import load_robot

    description = load_robot(robot)
    strains = [wire_strains(description, a) for a in _configurations(robot, 400)]
    exe = Path(get_package_prefix('sma_kinematics')) / 'lib' / 'sma_kinematics' / 'kinematics'
    log = open(log_dir / f'kinematics.{robot}.log', 'wb')
    command = [str(exe), '--ros-args', '-p', f'robot:={robot}']
    if relay:
        command = [sys.executable, __file__, '--as-relay']
    proc = subprocess.Popen(command,
                            stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            start_new_session=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node('bench_kinematics', context=context)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    latencies: list[float] = []
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

    def on_tip(msg: PoseStamped) -> None:
        now = time.time_ns()
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        latencies.append((now - stamp) * 1e-6)

    status: dict[str, str] = {}

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == '/sma_kinematics: kinematics':
                status.clear()
                status.update({kv.key: kv.value for kv in st.values})

    pub = node.create_publisher(JointState, 'wire_strain', reliable)
    node.create_subscription(PoseStamped, 'tip_pose', on_tip, reliable)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, reliable)
    shown = {'backbone': 0, 'markers': 0}
    if display:
        def counter(what: str):
            def on_display(_msg) -> None:
                shown[what] += 1
            return on_display
        node.create_subscription(PathMsg, 'backbone', counter('backbone'), reliable)
        node.create_subscription(MarkerArray, 'markers', counter('markers'), reliable)
    sent = 0
    try:
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0 or node.count_publishers('tip_pose') == 0:
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError(f'kinematics node for {robot!r} did not connect '
                                   f'(exit code {proc.poll()}); see {log.name}')
            executor.spin_once(timeout_sec=0.05)
        executor.spin_once(timeout_sec=0.5)
        gc.collect()
        gc.freeze()
        msg = JointState()
        msg.name = list(description.wire_ids)
        period = 1.0 / rate
        start = time.monotonic()
        cpu_start = _cpu_seconds(proc.pid)
        n_ticks = int(duration * rate) + WARMUP
        for k in range(n_ticks):
            msg.position = strains[k % len(strains)].tolist()
            now = time.time_ns()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
            pub.publish(msg)
            sent += 1
            next_tick = start + (k + 1) * period
            while (remaining := next_tick - time.monotonic()) > 0.0:
                executor.spin_once(timeout_sec=remaining)
        cpu = (_cpu_seconds(proc.pid) - cpu_start) / (time.monotonic() - start)
        end = time.monotonic() + 1.5      # late answers, and one more diagnostics status
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
    lat = np.asarray(latencies[WARMUP:])
    if lat.size == 0:
        raise RuntimeError(f'no tip_pose received for {robot!r}')
    name = f'relay ({robot})' if relay else robot
    return {'robot': name, 'sent': sent - WARMUP, 'received': int(lat.size),
            'p50': float(np.percentile(lat, 50)), 'p99': float(np.percentile(lat, 99)),
            'max': float(lat.max()), 'exit': proc.returncode, 'cpu': 100.0 * cpu,
            'node_p50': status.get('to_tip_p50_ms', 'n/a'),
            'node_p99': status.get('to_tip_p99_ms', 'n/a'),
            'callback_p99': status.get('callback_p99_ms', 'n/a'),
            'display_p50': status.get('display_p50_ms', 'n/a'),
            'display_p99': status.get('display_p99_ms', 'n/a'),
            'shown': f'{shown["backbone"]}/{shown["markers"]}' if display else '-'}


def relay_node() -> int:
    """``--as-relay``: subscribe ``wire_strain``, publish its stamp on ``tip_pose``, nothing
    computed, with the kinematics node's QoS, executor and heap freeze: the floor of the
    end-to-end figure (rclpy and the middleware between two Python processes)."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from sma_common import freeze_heap, make_executor

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('sma_kinematics')
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(PoseStamped, 'tip_pose', reliable)
    out = PoseStamped()

    def relay(msg: JointState) -> None:
        out.header.stamp = msg.header.stamp
        pub.publish(out)

    node.create_subscription(JointState, 'wire_strain', relay, reliable)
    executor = make_executor('events')
    executor.add_node(node)
    freeze_heap()
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description='wire_strain -> tip_pose latency of the kinematics node (a process).')
    parser.add_argument('--robots', nargs='+', default=['atbr_tendril', 'goergen_3wire'],
                        help='robot ids (default: atbr_tendril goergen_3wire)')
    parser.add_argument('--rate', type=float, default=200.0,
                        help='wire_strain rate [Hz] (default 200)')
    parser.add_argument('--duration', type=float, default=5.0,
                        help='measured seconds per robot (default 5)')
    parser.add_argument('--display', action='store_true',
                        help='also subscribe to backbone and markers (as a viewer would)')
    parser.add_argument('--relay', action='store_true',
                        help='also measure a relay node (subscribe, publish the stamp): the '
                             'rclpy + middleware floor of the end-to-end figure')
    parser.add_argument('--as-relay', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--domain-id', type=int, default=None,
                        help=f'ROS domain id (default: $ROS_DOMAIN_ID or {DEFAULT_DOMAIN})')
    args = parser.parse_args(argv)
    if args.as_relay:
        return relay_node()
    if args.rate <= 0.0 or args.duration <= 0.0:
        parser.error(f'rate and duration must be > 0, got {args.rate!r}, {args.duration!r}')
    domain = args.domain_id
    if domain is None:
        domain = int(os.environ.get('ROS_DOMAIN_ID', DEFAULT_DOMAIN))
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)
    os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    rows = []
    with tempfile.TemporaryDirectory(prefix='bench_kinematics_') as tmp:
        os.environ['ROS_LOG_DIR'] = tmp
        for robot in args.robots:
            rows.append(run_one(robot, args.rate, args.duration, domain, Path(tmp),
                                args.display))
        if args.relay:
            rows.append(run_one(args.robots[0], args.rate, args.duration, domain, Path(tmp),
                                relay=True))
    print(f'wire_strain -> tip_pose latency, {args.rate:g} Hz, {args.duration:g} s per robot, '
          f'domain {domain}, loopback')
    print('end to end (stamp -> received here), and inside the node (input -> tip_pose '
          'published; whole wire_strain callback; backbone/markers timer callback), from its '
          '/diagnostics; shown = backbone/markers received here (--display); cpu = the '
          "node process's CPU time over the run's wall time")
    print(f'{"robot":<20} {"sent":>6} {"recv":>6} {"p50 ms":>8} {"p99 ms":>8} {"max ms":>8} '
          f'{"node p50":>9} {"node p99":>9} {"cb p99":>8} {"disp p50":>9} {"disp p99":>9} '
          f'{"shown":>9} {"cpu %":>6}')
    for r in rows:
        print(f'{r["robot"]:<20} {r["sent"]:>6d} {r["received"]:>6d} {r["p50"]:>8.3f} '
              f'{r["p99"]:>8.3f} {r["max"]:>8.3f} {r["node_p50"]:>9} {r["node_p99"]:>9} '
              f'{r["callback_p99"]:>8} {r["display_p50"]:>9} {r["display_p99"]:>9} '
              f'{r["shown"]:>9} {r["cpu"]:>6.1f}')
    load = os.getloadavg()[0]
    print(f'load average (1 min) at the end: {load:.2f} on {os.cpu_count()} cores')
    return 0


if __name__ == '__main__':
    sys.exit(main())
