"""Benchmark of the controller node: wire_states -> current_command latency through the
controller process, and the cost of one control step in-process.

    python benchmarks/bench_controller.py [--rates 200 1000] [--seconds 5] [--robot R]

A probe publishes synthetic ``wire_states`` (goergen_3wire by default: resistances near 6.9 Ω,
currents at the pre-heat floor, a resistance setpoint on the first wire so the PID runs) at a
fixed rate, each with a unique ``header.stamp``, to a ``ros2 run sma_control controller``
process started with ``control_rate`` = the input rate. The controller answers every sample
with a ``current_command`` and then a ``wire_strain`` carrying the sample's stamp; a command is
attributed to the sample of the ``wire_strain`` that follows it. Latency = arrival of the
command at the probe - publish time of the sample (both DDS hops and the control step).
"Missed" counts samples that produced no command. Runs on ROS_DOMAIN_ID (default 81) with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. Prints figures only; no assertions.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault('ROS_DOMAIN_ID', '81')
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')


def step_cost(robot: str, n: int = 3000) -> np.ndarray:
    """Time [s] of the node's wire_states callback (control step + publishes), in-process."""
    import rclpy
    from sensor_msgs.msg import JointState
    from sma_control.controller_node import ControllerNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']) + 1)
    node = ControllerNode(context=ctx, parameter_overrides=[
        rclpy.parameter.Parameter('robot', value=robot),
        rclpy.parameter.Parameter('calibration', value='none')])
    names = list(node.wire_ids)
    node.loop.set_wire_setpoint(names[0], 6.9) if not node.loop.feed_forward else None
    rng = np.random.default_rng(0)
    msg = JointState(name=names)
    out = np.empty(n)
    t0 = 1000.0
    for k in range(n):
        stamp = t0 + k * 0.005
        msg.header.stamp.sec = int(stamp)
        msg.header.stamp.nanosec = int((stamp % 1.0) * 1e9)
        msg.position = list(6.9 + 0.01 * rng.standard_normal(len(names)))
        msg.effort = [0.05] * len(names)
        t = time.perf_counter()
        node._on_wire_states(msg)
        out[k] = time.perf_counter() - t
    node.destroy_node()
    ctx.try_shutdown()
    return out


def run_graph(robot: str, rate: float, seconds: float) -> dict[str, float]:
    """Latency figures through a controller process at input ``rate`` [Hz]."""
    import rclpy
    from ament_index_python.packages import get_package_prefix
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from sma_description import load_robot
    from std_msgs.msg import Float64MultiArray

    names = list(load_robot(robot).wire_ids)
    exe = Path(get_package_prefix('sma_control')) / 'lib' / 'sma_control' / 'controller'
    proc = subprocess.Popen([str(exe), '--ros-args', '-p', f'robot:={robot}',
                             '-p', f'control_rate:={rate}', '-p', 'calibration:=none',
                             '-p', 'stale_timeout:=1.0'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('bench_controller_probe', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    reliable = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    sent: dict[tuple[int, int], float] = {}
    cmd_times: list[float] = []
    pairs: list[tuple[float, float]] = []     # (sample publish time, command arrival)

    def on_command(msg: Float64MultiArray) -> None:
        cmd_times.append(time.perf_counter())

    def on_strain(msg: JointState) -> None:
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        t_pub = sent.get(key)
        if t_pub is not None and cmd_times:
            pairs.append((t_pub, cmd_times[-1]))

    node.create_subscription(Float64MultiArray, 'current_command', on_command, reliable)
    node.create_subscription(JointState, 'wire_strain', on_strain, reliable)
    pub = node.create_publisher(JointState, 'wire_states', reliable)
    sp = node.create_publisher(JointState, 'setpoint/wires', reliable)
    msg = JointState(name=names)
    rng = np.random.default_rng(1)
    try:
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and (pub.get_subscription_count() == 0
                                               or sp.get_subscription_count() == 0):
            ex.spin_once(timeout_sec=0.05)
        period = 1.0 / rate
        k = 0
        stamp0 = 2000.0
        t_start = time.perf_counter()
        next_t = t_start
        warm = int(rate)                        # first second: warm-up, not counted
        while time.perf_counter() - t_start < seconds + 1.0:
            now = time.perf_counter()
            if now >= next_t:
                stamp = stamp0 + k * period
                msg.header.stamp.sec = int(stamp)
                msg.header.stamp.nanosec = int(round((stamp % 1.0) * 1e9)) % 1000000000
                msg.position = list(6.9 + 0.01 * rng.standard_normal(len(names)))
                msg.effort = [0.05] * len(names)
                key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
                t_pub = time.perf_counter()
                pub.publish(msg)
                if k >= warm:
                    sent[key] = t_pub
                if k == 5:
                    sp.publish(JointState(name=[names[0]], position=[6.85]))
                k += 1
                next_t += period
            ex.spin_once(timeout_sec=max(0.0, min(next_t - time.perf_counter(), 0.001)))
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        node.destroy_node()
        ex.shutdown()
        ctx.try_shutdown()
    lat = np.array([c - p for p, c in pairs if c >= p])
    if lat.size == 0:
        return {'rate': rate, 'samples': len(sent), 'answered': 0}
    return {'rate': rate, 'samples': len(sent), 'answered': len(pairs),
            'missed_pct': 100.0 * (1.0 - len(pairs) / max(len(sent), 1)),
            'p50_ms': 1e3 * float(np.percentile(lat, 50)),
            'p99_ms': 1e3 * float(np.percentile(lat, 99)),
            'max_ms': 1e3 * float(lat.max())}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--robot', default='goergen_3wire')
    p.add_argument('--rates', type=float, nargs='+', default=[200.0, 1000.0])
    p.add_argument('--seconds', type=float, default=5.0)
    args = p.parse_args(argv)
    cost = step_cost(args.robot)
    print(f'{args.robot}: in-process wire_states callback (control step + 3 publishes): '
          f'p50 {1e6 * np.percentile(cost, 50):.0f} us, p99 {1e6 * np.percentile(cost, 99):.0f}'
          f' us')
    for rate in args.rates:
        r = run_graph(args.robot, rate, args.seconds)
        if not r.get('answered'):
            print(f'{rate:6.0f} Hz: no commands received ({r})')
            continue
        print(f"{rate:6.0f} Hz: wire_states -> current_command p50 {r['p50_ms']:.2f} ms, "
              f"p99 {r['p99_ms']:.2f} ms, max {r['max_ms']:.1f} ms; {r['answered']}/"
              f"{r['samples']} answered ({r['missed_pct']:.1f} % missed)")
    return 0


if __name__ == '__main__':
    sys.exit(main())
