"""Benchmark of the closed loop under load: driver (sim) + controller at 200 Hz, 500 Hz, 1 kHz.

``python benchmarks/bench_closed_loop.py [--duration 60] [--rates 200 500 1000]
[--executors single events] [--thread-priority 0] [--robot goergen_3wire] [--domain 105]``

For every rate and executor it starts ``ros2 run sma_driver driver`` (sim backend,
``publish_rate`` = rate, ``executor`` = single|events) and ``ros2 run sma_control controller``
(``control_rate`` = rate x ``--control-rate-factor``, the same ``executor``) as processes,
gives the controller a setpoint so that it is actively controlling (goergen_3wire: a
resistance setpoint on w1; fish_3segment: β = 10° on s1 through ``setpoint/sections``, the
other sections straight: the fish's thermal pair law), and measures for ``--duration`` seconds:

* **loop latency**: driver sample stamp (``wire_states.header.stamp``) -> the controller's
  output for that sample, received by the middleware here (``received_timestamp`` of the
  message info, so a backlog in this observer does not count). The controller publishes
  ``current_command`` and then ``wire_strain`` stamped with the sample's stamp, so the two are
  matched exactly by stamp; the command reaches the driver at the same time as this observer
  (same machine, one DDS hop). ``pub_*`` is the same up to the controller's publish
  (``source_timestamp``): the part spent in driver -> controller delivery and the control step.
* **missed cycles**: driver samples that produced no controller output (stamp not seen on
  ``wire_strain``), and driver ticks missing from ``wire_states`` (expected = rate x span).
* **CPU per node**: utime + stime from ``/proc/<pid>/stat`` over the window, in % of one core;
  ``cpu_obs`` is this observer's (it shares the two cores).

Both nodes spin the executor named by ``--executors`` (their ``executor`` parameter). DDS
stays on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) in domain ``--domain``
(default 105). Prints figures only; CI never runs this.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

DEFAULT_DOMAIN = 105
CLK_TCK = os.sysconf('SC_CLK_TCK')
STAMP = struct.Struct('<iI')      # builtin_interfaces/Time in little-endian CDR
FISH_BETA = math.radians(10.0)    # rad, the fish's s1 setpoint (the fish paper's β)


def setpoint(robot: str) -> tuple[str, list[str], list[float]] | None:
    """(topic, joint names, positions) that keep ``robot``'s controller working: w1 of
    goergen_3wire at 6.95 Ω; fish_3segment's s1 at β = 10° (κ = 2β/ℓ), s2 and s3 straight."""
    if robot == 'goergen_3wire':
        return 'setpoint/wires', ['w1'], [6.95]
    if robot == 'fish_3segment':
        from sma_description import load_robot
        d = load_robot(robot)
        return ('setpoint/sections', [f'{s}/kappa' for s in d.section_ids],
                [2.0 * FISH_BETA / d.section(s).length if s == 's1' else 0.0
                 for s in d.section_ids])
    return None


def _exe(package: str, name: str) -> str:
    from ament_index_python.packages import get_package_prefix
    return str(Path(get_package_prefix(package)) / 'lib' / package / name)


def cpu_seconds(pid: int) -> float:
    """utime + stime [s] of process ``pid`` (from /proc/<pid>/stat)."""
    text = Path(f'/proc/{pid}/stat').read_text()
    fields = text[text.rindex(')') + 2:].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


class Observer:
    """wire_states and wire_strain stamps, current_command arrivals (reliable, deep queues)."""

    def __init__(self, node: Any):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        self.samples: list[tuple[int, int]] = []      # (stamp ns, received ns)
        self.outputs: list[tuple[int, tuple[int, int]]] = []   # (stamp, (sent, received) ns)
        self.commands: list[int] = []
        self.recording = False
        self.sampling = False          # samples of the window (outputs are taken a bit longer)
        # raw: the stamps are read from the CDR bytes, so that this observer's own CPU use
        # (3 topics at the loop rate, on the same 2 cores) stays small
        node.create_subscription(JointState, 'wire_states', self._on_sample, qos, raw=True)
        node.create_subscription(JointState, 'wire_strain', self._on_output, qos, raw=True)
        node.create_subscription(Float64MultiArray, 'current_command', self._on_command, qos,
                                 raw=True)
        self.pubs = {topic: node.create_publisher(JointState, topic, 10)
                     for topic in ('setpoint/wires', 'setpoint/sections')}

    @staticmethod
    def _ns(raw: bytes) -> int:
        """header.stamp [ns] of a serialized message whose first field is a std_msgs/Header
        (CDR: 4 bytes of encapsulation, then int32 sec and uint32 nanosec)."""
        sec, nanosec = STAMP.unpack_from(raw, 4)
        return sec * 1_000_000_000 + nanosec

    # The middleware's timestamps (message info) are used, not the time this callback runs:
    # a backlog in this observer must not count as loop latency.
    def _on_sample(self, msg: Any, info: Any) -> None:
        if self.sampling:
            self.samples.append((self._ns(msg), info['received_timestamp']))

    def _on_output(self, msg: Any, info: Any) -> None:
        if self.recording:
            self.outputs.append((self._ns(msg), (info['source_timestamp'],
                                                 info['received_timestamp'])))

    def _on_command(self, msg: Any, info: Any) -> None:
        if self.recording:
            self.commands.append(info['received_timestamp'])


def run_case(rate: float, executor: str, args: argparse.Namespace, env: dict) -> dict:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sma_common import set_thread_priority
    from sensor_msgs.msg import JointState

    log_dir = Path(args.log_dir)
    log_dir.mkdir(parents=True, exist_ok=True)
    stale = max(0.25, 4.0 / rate)
    procs = {
        'driver': subprocess.Popen(
            [_exe('sma_driver', 'driver'), '--ros-args', '-p', f'robot:={args.robot}',
             '-p', f'publish_rate:={rate}', '-p', f'executor:={executor}',
             '-p', f'thread_priority:={args.thread_priority}'],
            env=env, stdout=open(log_dir / f'driver_{rate:g}_{executor}.log', 'w'),
            stderr=subprocess.STDOUT, start_new_session=True),
        'controller': subprocess.Popen(
            [_exe('sma_control', 'controller'), '--ros-args', '-p', f'robot:={args.robot}',
             '-p', f'control_rate:={min(rate * args.control_rate_factor, 2000.0)}',
             '-p', f'stale_timeout:={stale}',
             '-p', f'executor:={executor}', '-p', f'thread_priority:={args.thread_priority}'],
            env=env, stdout=open(log_dir / f'controller_{rate:g}_{executor}.log', 'w'),
            stderr=subprocess.STDOUT, start_new_session=True),
    }
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']))
    if args.thread_priority:
        # the observer's receive timestamps are the measurement: under SCHED_FIFO nodes a
        # normal-priority observer would be served late and count it as loop latency
        why = set_thread_priority(max(args.thread_priority - 10, 1))
        if why:
            print(f'observer: {why}', file=sys.stderr)
    node = rclpy.create_node('bench_closed_loop', context=context)
    spinner = SingleThreadedExecutor(context=context)
    spinner.add_node(node)
    obs = Observer(node)
    target = setpoint(args.robot)
    try:
        def spin(seconds: float) -> None:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                spinner.spin_once(timeout_sec=0.01)

        obs.recording = obs.sampling = True
        deadline = time.monotonic() + 30.0
        while len(obs.outputs) < 50 and time.monotonic() < deadline:
            if target is not None:
                topic, names, positions = target
                obs.pubs[topic].publish(JointState(name=names, position=positions))
            spin(0.1)
        if len(obs.outputs) < 50:
            raise RuntimeError(f'{rate:g} Hz/{executor}: the loop did not start (see {log_dir})')
        spin(1.0)                                   # settle
        obs.samples.clear()
        obs.outputs.clear()
        obs.commands.clear()
        cpu0 = {k: cpu_seconds(p.pid) for k, p in procs.items()}
        cpu0['observer'] = cpu_seconds(os.getpid())
        t0 = time.monotonic()
        spin(args.duration)
        wall = time.monotonic() - t0
        cpu = {k: 100.0 * (cpu_seconds(p.pid) - cpu0[k]) / wall for k, p in procs.items()}
        cpu['observer'] = 100.0 * (cpu_seconds(os.getpid()) - cpu0['observer']) / wall
        obs.sampling = False
        spin(0.2)           # the answers to the window's last samples are still on their way
        obs.recording = False
    finally:
        for p in procs.values():
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        node.destroy_node()
        spinner.shutdown()
        context.try_shutdown()

    sample_stamps = np.array([s for s, _ in obs.samples], dtype=np.int64)
    outputs = dict(obs.outputs)
    matched = [(s, outputs[s]) for s in sample_stamps if s in outputs]
    latency = np.array([recv - s for s, (_, recv) in matched]) * 1e-6          # ms
    publish = np.array([sent - s for s, (sent, _) in matched]) * 1e-6         # ms
    span = (sample_stamps[-1] - sample_stamps[0]) * 1e-9 if sample_stamps.size > 1 else 0.0
    expected = int(round(span * rate)) + 1 if span else 0
    gaps = np.diff(sample_stamps) * 1e-9 if sample_stamps.size > 1 else np.array([])
    return {
        'rate': rate, 'executor': executor, 'seconds': wall,
        'samples': int(sample_stamps.size), 'expected': expected,
        'sample_rate': (sample_stamps.size - 1) / span if span else 0.0,
        'driver_missed': max(expected - int(sample_stamps.size), 0),
        'late_ticks': int(np.count_nonzero(gaps > 1.5 / rate)),
        'outputs': len(matched), 'controller_missed': int(sample_stamps.size - len(matched)),
        'commands': len(obs.commands),
        'p50': float(np.percentile(latency, 50)) if latency.size else float('nan'),
        'p99': float(np.percentile(latency, 99)) if latency.size else float('nan'),
        'max': float(latency.max()) if latency.size else float('nan'),
        'pub_p50': float(np.percentile(publish, 50)) if publish.size else float('nan'),
        'pub_p99': float(np.percentile(publish, 99)) if publish.size else float('nan'),
        'cpu_driver': cpu['driver'], 'cpu_controller': cpu['controller'],
        'cpu_observer': cpu['observer'],
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--duration', type=float, default=60.0, help='seconds per case (60)')
    p.add_argument('--rates', type=float, nargs='+', default=[200.0, 500.0, 1000.0])
    p.add_argument('--executors', nargs='+', default=['single', 'events'],
                   choices=['single', 'events'], help="executors (of both nodes) to compare")
    p.add_argument('--control-rate-factor', type=float, default=1.0,
                   help='control_rate = factor x rate (at most 2000 Hz; default 1: the '
                        'controller decimates samples that come early by timer jitter)')
    p.add_argument('--thread-priority', type=int, default=0,
                   help='SCHED_FIFO priority of both nodes (their thread_priority parameter; '
                        'this observer runs 10 below it; default 0: the normal scheduler)')
    p.add_argument('--robot', default='goergen_3wire')
    p.add_argument('--domain', type=int, default=None,
                   help=f'ROS domain id (default $ROS_DOMAIN_ID or {DEFAULT_DOMAIN})')
    p.add_argument('--log-dir', default='/tmp/bench_closed_loop')
    args = p.parse_args(argv)
    if args.duration <= 0 or any(r <= 0 or r > 2000 for r in args.rates):
        p.error(f'duration must be > 0 and rates in (0, 2000] Hz, got {args.duration!r}, '
                f'{args.rates!r}')
    domain = args.domain if args.domain is not None else int(
        os.environ.get('ROS_DOMAIN_ID', DEFAULT_DOMAIN))
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)
    os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    print(f'closed loop {args.robot}, {args.duration:g} s per case, domain {domain}, '
          f'{os.cpu_count()} CPUs, thread_priority {args.thread_priority}, load average '
          f'{os.getloadavg()[0]:.1f} at start')
    header = ('rate_Hz', 'driver_exec', 'samples', 'rate_got', 'drv_missed', 'late_ticks',
              'ctl_missed', 'p50_ms', 'p99_ms', 'max_ms', 'pub_p50_ms', 'pub_p99_ms',
              'cpu_drv_%', 'cpu_ctl_%', 'cpu_obs_%')
    print(' '.join(f'{h:>11}' for h in header))
    for rate in args.rates:
        for executor in args.executors:
            r = run_case(rate, executor, args, env)
            print(' '.join(f'{v:>11}' for v in (
                f'{r["rate"]:g}', r['executor'], r['samples'], f'{r["sample_rate"]:.1f}',
                r['driver_missed'], r['late_ticks'], r['controller_missed'],
                f'{r["p50"]:.2f}', f'{r["p99"]:.2f}', f'{r["max"]:.1f}',
                f'{r["pub_p50"]:.2f}', f'{r["pub_p99"]:.2f}',
                f'{r["cpu_driver"]:.0f}', f'{r["cpu_controller"]:.0f}',
                f'{r["cpu_observer"]:.0f}')), flush=True)
    print(f'load average {os.getloadavg()[0]:.1f} at the end')
    return 0


if __name__ == '__main__':
    sys.exit(main())
