"""Bag tools benchmark: recording rate without loss, playback timing error, recorder memory.

Prints figures; asserts nothing. Runs on loopback in its own ROS domain
(``ROS_DOMAIN_ID``, default 62; ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``).

1. Recording: this process publishes sensor_msgs/JointState (6 names) at each target rate in
   1 ms bursts; the recorder (``ros2 run sma_bringup record``) runs as its own process. Reported:
   messages published, received and written by the recorder, dropped by its queue, and lost
   before reaching it (publisher sequence gaps).
2. Playback: a bag of JointState at 1 kHz (written offline) is played; the player's own figure
   is the lateness of each publish call against the recorded schedule (p50/p99), and a
   subscriber here measures the inter-arrival intervals against the recorded 1 ms.
3. Memory: the recorder's RSS sampled each second while recording a longer run.

Usage: ``python benchmarks/bench_bags.py [--rates 2000 5000 10000] [--seconds 3]
[--long-seconds 20]``
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault('ROS_DOMAIN_ID', '62')
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    env['PYTHONUNBUFFERED'] = '1'
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
                                           'RMW_IMPLEMENTATION')})
    return env


def _exe(name: str) -> str:
    from ament_index_python.packages import get_package_prefix
    return str(Path(get_package_prefix('sma_bringup')) / 'lib' / 'sma_bringup' / name)


def _rss_kib(pid: int) -> int:
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    return 0


def _wait_for(proc: subprocess.Popen, log: Path, pattern: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if re.search(pattern, log.read_text(errors='replace')):
            return
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    raise RuntimeError(f'recorder never printed {pattern!r}:\n{log.read_text()}')


def record_run(node, pub, msg, rate: float, seconds: float, workdir: Path, env: dict,
               sample_rss: bool = False) -> dict:
    """Publish at ``rate`` for ``seconds`` into a recorder process; return its figures."""
    bag = workdir / f'rec_{int(rate)}_{int(seconds)}'
    log = workdir / f'rec_{int(rate)}_{int(seconds)}.log'
    with open(log, 'wb') as out:
        proc = subprocess.Popen([_exe('record'), '-o', str(bag), '--topics', '/bench_js'],
                                env=env, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
    try:
        _wait_for(proc, log, r'ready: recording', 30.0)
        rss = [_rss_kib(proc.pid)]
        per_ms = rate / 1000.0
        sent = 0
        t0 = time.perf_counter()
        next_rss = time.monotonic() + 1.0
        while True:
            elapsed = time.perf_counter() - t0
            if elapsed >= seconds:
                break
            due = int(elapsed * 1000.0 * per_ms) + 1
            while sent < due:
                msg.header.stamp.nanosec = sent % 1_000_000_000
                pub.publish(msg)
                sent += 1
            if sample_rss and time.monotonic() >= next_rss:
                rss.append(_rss_kib(proc.pid))
                next_rss += 1.0
            time.sleep(0.0005)
        achieved = sent / (time.perf_counter() - t0)
        time.sleep(1.0)
        rss.append(_rss_kib(proc.pid))
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    text = log.read_text()
    m = re.search(r'total: received (\d+), written (\d+), dropped (\d+)'
                  r'(?:, (\d+) lost before)?', text)
    if m is None:
        raise RuntimeError(f'no summary from the recorder:\n{text}')
    return {'rate': rate, 'achieved': achieved, 'sent': sent, 'received': int(m.group(1)),
            'written': int(m.group(2)), 'dropped': int(m.group(3)),
            'gaps': int(m.group(4) or 0), 'rss_kib': rss,
            'bag_bytes': sum(p.stat().st_size for p in bag.glob('*.mcap'))}


def playback_run(node, executor, workdir: Path, env: dict, rate_hz: float = 1000.0,
                 seconds: float = 2.0, busy_wait_ms: float = 0.5) -> dict:
    """Play a bag of JointState at ``rate_hz``; player lateness and receive intervals."""
    from sensor_msgs.msg import JointState

    from sma_bag.qos import QosProfile
    from sma_bag.testing import joint_state
    from sma_bag.writer import BagWriter

    bag = Path(tempfile.mkdtemp(dir=workdir)) / 'play_src'
    n = int(rate_hz * seconds)
    period = int(1e9 / rate_hz)
    with BagWriter(bag) as writer:
        writer.add_topic('/bench_play', 'sensor_msgs/msg/JointState',
                         [QosProfile(history='unknown', depth=0)])
        for i in range(n):
            writer.write('/bench_play', joint_state(i), 10**18 + i * period)
    arrivals: list[float] = []
    node.create_subscription(JointState, '/bench_play',
                             lambda _m: arrivals.append(time.perf_counter()), 1000)
    proc = subprocess.Popen([_exe('play'), str(bag), '--wait-for-subscribers', '10',
                             '--busy-wait', str(busy_wait_ms)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    while proc.poll() is None:
        executor.spin_once(timeout_sec=0.001)
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    out = proc.stdout.read()
    m = re.search(r'lateness p50 (\d+) us, p99 (\d+) us', out)
    intervals = sorted(abs((b - a) - period * 1e-9) for a, b in zip(arrivals, arrivals[1:]))

    def pct(q: float) -> float:
        return intervals[int(q / 100 * (len(intervals) - 1))] * 1e6 if intervals else float('nan')

    return {'n': n, 'received': len(arrivals),
            'late_p50_us': int(m.group(1)) if m else None,
            'late_p99_us': int(m.group(2)) if m else None,
            'interval_err_p50_us': pct(50), 'interval_err_p99_us': pct(99), 'output': out}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rates', nargs='+', type=float, default=[2000.0, 5000.0, 10000.0])
    parser.add_argument('--seconds', type=float, default=3.0)
    parser.add_argument('--long-seconds', type=float, default=20.0)
    parser.add_argument('--long-rate', type=float, default=5000.0)
    parser.add_argument('--playback-only', action='store_true')
    parser.add_argument('--busy-wait', nargs='+', type=float, default=[0.5],
                        help="player --busy-wait values to compare [ms]")
    args = parser.parse_args()
    env = _env()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node('bench_bags')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    pub = node.create_publisher(JointState, '/bench_js', QoSProfile(depth=1000))
    msg = JointState(name=[f'w{k}' for k in range(6)], position=[1.0] * 6,
                     velocity=[0.0] * 6, effort=[0.1] * 6)
    print(f'domain {env["ROS_DOMAIN_ID"]}, {os.cpu_count()} CPUs, load '
          f'{os.getloadavg()[0]:.2f}')
    with tempfile.TemporaryDirectory(prefix='bench_bags_') as tmp:
        work = Path(tmp)
        print('\n== recording sensor_msgs/JointState (6 names), reliable keep_last(1000)')
        print(f'{"target Hz":>10} {"achieved":>9} {"sent":>7} {"received":>9} {"written":>8} '
              f'{"dropped":>8} {"lost":>6} {"MiB/s":>6}')
        for rate in ([] if args.playback_only else args.rates):
            r = record_run(node, pub, msg, rate, args.seconds, work, env)
            lost = r['sent'] - r['written']
            print(f'{rate:>10.0f} {r["achieved"]:>9.0f} {r["sent"]:>7} {r["received"]:>9} '
                  f'{r["written"]:>8} {r["dropped"]:>8} {lost:>6} '
                  f'{r["bag_bytes"] / args.seconds / 2**20:>6.2f}')
        print('\n== playback timing, JointState at 1 kHz for 2 s')
        for busy in args.busy_wait:
            p = playback_run(node, executor, work, env, busy_wait_ms=busy)
            print(f'--busy-wait {busy} ms: received {p["received"]}/{p["n"]}; player publish '
                  f'lateness p50 {p["late_p50_us"]} us, p99 {p["late_p99_us"]} us; subscriber '
                  f'inter-arrival error p50 {p["interval_err_p50_us"]:.0f} us, '
                  f'p99 {p["interval_err_p99_us"]:.0f} us')
        if args.playback_only:
            return 0
        print(f'\n== recorder memory, {args.long_rate:.0f} Hz for {args.long_seconds:.0f} s')
        r = record_run(node, pub, msg, args.long_rate, args.long_seconds, work, env,
                       sample_rss=True)
        rss = r['rss_kib']
        print(f'RSS at ready {rss[0] / 1024:.1f} MiB, peak {max(rss) / 1024:.1f} MiB, end '
              f'{rss[-1] / 1024:.1f} MiB; written {r["written"]}/{r["sent"]}, dropped '
              f'{r["dropped"]}; samples (MiB): '
              f'{" ".join(f"{v / 1024:.0f}" for v in rss)}')
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
