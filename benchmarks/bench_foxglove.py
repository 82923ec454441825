"""What the Foxglove bridge costs: CPU, added latency, loss, and a slow client's effect.

``python benchmarks/bench_foxglove.py [--rate 1000] [--seconds 30] [--stall 15]``

Starts the sim graph as processes -- ``sma_driver driver`` publishing ``wire_states`` at
``--rate`` Hz, ``sma_control controller``, ``sma_kinematics kinematics`` -- and ``sma_bringup
foxglove``, with an rclpy subscriber in this process as the reference. Then:

1. *idle*: the bridge's CPU with no client for 5 s (it advertises, forwards nothing);
2. *forwarding*: the npm Foxglove client (``test/foxglove_client``) subscribed to
   ``wire_states`` and the display topics for ``--seconds``: the bridge's CPU, the
   ``wire_states`` messages the client lost among those the reference received in the same
   span, and the latency from the sample's ``header.stamp`` to arrival, at the client through
   the bridge and at the reference directly (the difference is the bridge's cost);
3. *slow client*: a client that stops reading for ``--stall`` seconds, then resumes: the
   bridge's resident memory during the stall (the SDK queues ``message_backlog`` messages per
   client and drops the oldest), the rate the reference receives meanwhile (the graph is not
   held up), and what the client lost.

DDS stays on loopback in its own domain (``ROS_DOMAIN_ID`` or a free one). Prints figures.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CLIENT = ROOT / 'test' / 'foxglove_client'
DISPLAY = ('sections', 'tip_pose', 'backbone', 'markers', 'sim/sections')
TICK = os.sysconf('SC_CLK_TCK')
PAGE = os.sysconf('SC_PAGE_SIZE')


def cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of a process so far."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def rss_mib(pid: int) -> float:
    """Resident memory [MiB] of a process."""
    return int(Path(f'/proc/{pid}/statm').read_text().split()[1]) * PAGE / 2**20


class Reference:
    """The direct rclpy subscriber: raw messages with their arrival time [ns]."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sma_bag.ros import message_class

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node('bench_foxglove_reference', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.got: dict[str, list[tuple[bytes, int]]] = {}
        types = {'wire_states': 'sensor_msgs/msg/JointState'}
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        for topic, type_name in types.items():
            box = self.got.setdefault('/' + topic, [])
            self.node.create_subscription(
                message_class(type_name), topic,
                lambda data, box=box: box.append((data, time.time_ns())), qos, raw=True)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def stamps_ns(messages: list[bytes]) -> np.ndarray:
    """``header.stamp`` [ns] of serialised JointStates."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    out = np.empty(len(messages), dtype=np.int64)
    for i, data in enumerate(messages):
        stamp = deserialize_message(data, JointState).header.stamp
        out[i] = stamp.sec * 1_000_000_000 + stamp.nanosec
    return out


def percentiles(latency_ms: np.ndarray) -> str:
    p50, p99, worst = np.percentile(latency_ms, [50, 99, 100])
    return f'p50 {p50:.2f} ms, p99 {p99:.2f} ms, max {worst:.1f} ms'


def run_client(ref: Reference, plan: dict[str, Any], workdir: Path, name: str,
               seconds: float, sample: Any = None) -> dict[str, Any]:
    from sma_bringup.foxglove.testing import ClientRun

    client = ClientRun(CLIENT, plan, workdir, name)
    deadline = time.monotonic() + seconds + 60
    while client.proc.poll() is None and time.monotonic() < deadline:
        ref.spin(0.5)
        if sample is not None:
            sample()
    return client.result(timeout=10)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rate', type=float, default=1000.0, help='wire_states rate [Hz]')
    parser.add_argument('--seconds', type=float, default=30.0, help='forwarding phase [s]')
    parser.add_argument('--stall', type=float, default=15.0, help='slow-client stall [s]')
    args = parser.parse_args(argv)

    from sma_bringup.foxglove.testing import client_missing, missing_in_span
    from sma_bringup.runner import (ChildSpec, Supervisor, claim_domain_id,
                                    ros_environment)
    from sma_bringup.sim import params_file_for

    reason = client_missing(CLIENT)
    if reason:
        print(f'bench_foxglove: skipped: {reason}')
        return 0
    claim = None
    if os.environ.get('ROS_DOMAIN_ID', '').strip():
        domain = int(os.environ['ROS_DOMAIN_ID'])
    else:
        domain, claim = claim_domain_id()
    env = ros_environment(domain)
    if env.get('ROS_AUTOMATIC_DISCOVERY_RANGE') != 'LOCALHOST':
        raise SystemExit('bench_foxglove: DDS must stay on loopback (LOCALHOST discovery)')
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    params = str(params_file_for('goergen_3wire'))
    workdir = Path(tempfile.mkdtemp(prefix='bench_foxglove_'))
    log = open(workdir / 'graph.log', 'w')
    sup = Supervisor(env, log, workdir, prefix='bench')
    ref = None
    try:
        ros = ('--ros-args', '--params-file', params)
        sup.start(ChildSpec('driver', 'sma_driver', 'driver',
                            ros + ('-p', f'publish_rate:={args.rate}')))
        sup.start(ChildSpec('controller', 'sma_control', 'controller', ros))
        sup.start(ChildSpec('kinematics', 'sma_kinematics', 'kinematics', ros))
        bridge = sup.start(ChildSpec('foxglove', 'sma_bringup', 'foxglove',
                                     ('--ros-args', '-p', 'port:=0')))
        ref = Reference(domain)
        sup.wait_until(lambda: bridge.matches(r'advertised /markers'), 90, 'the bridge',
                       ref.spin)
        port = int(re.search(r'serving on ws://127\.0\.0\.1:(\d+)', bridge.output()).group(1))
        url = f'ws://127.0.0.1:{port}'
        ref.spin(3.0)
        print(f'graph: driver at {args.rate:g} Hz wire_states, controller, kinematics, bridge '
              f'(pid {bridge.pid}); domain {domain}; {os.cpu_count()} cores')

        c0, t0 = cpu_seconds(bridge.pid), time.monotonic()
        ref.spin(5.0)
        idle = (cpu_seconds(bridge.pid) - c0) / (time.monotonic() - t0)
        print(f'idle (no client): bridge CPU {100 * idle:.1f} % of one core, '
              f'RSS {rss_mib(bridge.pid):.0f} MiB')

        topics = ['/wire_states'] + ['/' + t for t in DISPLAY]
        plan = {'url': url, 'subscribe': topics, 'seconds': args.seconds, 'keep': 2,
                'record_all': ['/wire_states']}
        start_ref = len(ref.got['/wire_states'])
        c0, t0 = cpu_seconds(bridge.pid), time.monotonic()
        res = run_client(ref, plan, workdir, 'forward', args.seconds)
        busy = (cpu_seconds(bridge.pid) - c0) / (time.monotonic() - t0)
        reference = ref.got['/wire_states'][start_ref:]
        got = res['all'].get('/wire_states', {'hex': [], 'arrivalMs': []})
        missing, span, foreign = missing_in_span(got['hex'], [d for d, _ in reference])
        rates = {t: res['counts'].get(t, 0) / args.seconds for t in topics}
        print(f'forwarding {args.seconds:g} s to one client: bridge CPU {100 * busy:.1f} % of '
              f'one core, RSS {rss_mib(bridge.pid):.0f} MiB; client rates '
              + ', '.join(f'{t} {r:.0f} Hz' for t, r in rates.items()))
        print(f'  wire_states: client lost {missing} of the {span} the reference received in '
              f'the same span; {foreign} it got that the reference did not')
        arrival = np.array(got['arrivalMs'])
        lat_client = arrival - stamps_ns([bytes.fromhex(h) for h in got['hex']]) / 1e6
        ref_data = [d for d, _ in reference]
        lat_ref = (np.array([t for _, t in reference]) - stamps_ns(ref_data)) / 1e6
        print(f'  latency header.stamp -> arrival: through the bridge {percentiles(lat_client)}; '
              f'direct rclpy {percentiles(lat_ref)}')
        print(f'  bridge cost: p50 +{np.median(lat_client) - np.median(lat_ref):.2f} ms')

        rss: list[float] = []
        mark = len(ref.got['/wire_states'])
        t_stall = time.monotonic()
        plan = {'url': url, 'subscribe': topics, 'seconds': args.stall + 6, 'keep': 1,
                'stall_after_s': 2, 'stall_seconds': args.stall, 'record_all': ['/wire_states']}
        res = run_client(ref, plan, workdir, 'stall', args.stall + 6,
                         sample=lambda: rss.append(rss_mib(bridge.pid)))
        elapsed = time.monotonic() - t_stall
        ref_rate = (len(ref.got['/wire_states']) - mark) / elapsed
        got = res['all'].get('/wire_states', {'hex': []})
        missing, span, _ = missing_in_span(got['hex'], [d for d, _ in ref.got['/wire_states']
                                                        [mark:]])
        print(f'slow client (stops reading {args.stall:g} s): bridge RSS {min(rss):.0f} -> '
              f'max {max(rss):.0f} MiB (last {rss[-1]:.0f}); reference kept receiving '
              f'{ref_rate:.0f} Hz; the client lost {missing} of {span} wire_states '
              f'(the oldest, past the per-client backlog); client errors: '
              f'{res["errors"] or "none"}')
        return 0
    finally:
        if ref is not None:
            ref.close()
        sup.stop_all(('foxglove', 'controller', 'kinematics', 'driver'))
        log.close()
        if claim is not None:
            claim.close()


if __name__ == '__main__':
    sys.exit(main())
