"""Benchmark of the driver's 1 kHz path with the sim backend (goergen_3wire).

    python benchmarks/bench_driver.py [--rates 200 500 1000] [--seconds 3] [--quick]

Prints, each line with the 1-minute load average (``os.getloadavg``) at its end, since other
jobs share the cores:

1. **timer**: an empty 1 kHz rclpy timer under each executor (fired rate, gap p50/p99).
2. **tick**: the driver's ``_tick`` in-process, called every 1 ms: wall time and thread CPU
   time p50/p99 [µs] (sample -> guard -> apply -> publish; lazy sim physics included), and the
   whole process's CPU share, for ``physics_mode`` lazy and thread.
3. **command**: the ``current_command`` callback in-process, from its entry (the message
   handed to the node) to the return of ``backend.set_currents`` [µs].
4. **graph**: ``ros2 run sma_driver driver`` as a process (executor single | events; publish
   rate 200/500/1000 Hz) and a probe process-side node (EventsExecutor, spun in its thread).
   The probe toggles w1 between 0.10 and 0.20 A every 20 ms and reports
   * ``wire_states`` rate received and gap p99,
   * **applied**: probe ``publish()`` -> ``SimBackend.set_currents`` returned in the driver
     process (the driver process is this script in ``--child`` mode: the real node, with a
     recorder of ``time.monotonic_ns`` around ``set_currents``; CLOCK_MONOTONIC is shared by
     all processes of the machine),
   * **e2e**: probe ``publish()`` -> the first ``wire_states`` received whose w1 effort shows
     the new current (DDS both ways, the wait for the physics step that applies it, the wait
     for the next tick).

Runs on ROS_DOMAIN_ID 110-115 (default 110) with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault('ROS_DOMAIN_ID', '110')
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)
os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')

LEVELS = (0.10, 0.20)       # A on w1, toggled
COMMAND_PERIOD = 0.02       # s between commands


def _load() -> str:
    return f'[load {os.getloadavg()[0]:.2f}]'


def _pct(values: Any, q: float, scale: float = 1.0) -> float:
    arr = np.asarray(values, dtype=float)
    return float(np.percentile(arr, q)) * scale if arr.size else float('nan')


def _executor(kind: str, context: Any) -> Any:
    from rclpy.executors import SingleThreadedExecutor
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


# 1. timers ---------------------------------------------------------------------------------
def timer_rate(kind: str, rate: float = 1000.0, seconds: float = 2.0) -> str:
    import rclpy
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']) + 1)
    node = rclpy.create_node('bench_timer', context=ctx)
    stamps: list[int] = []
    node.create_timer(1.0 / rate, lambda: stamps.append(time.monotonic_ns()))
    ex = _executor(kind, ctx)
    ex.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.1)
    node.destroy_node()
    ex.shutdown()
    ctx.try_shutdown()
    gaps = np.diff(stamps) * 1e-6
    return (f'timer    {kind:6s} {rate:g} Hz: fired {len(stamps) / seconds:.0f} Hz, gap p50 '
            f'{_pct(gaps, 50):.3f} ms, p99 {_pct(gaps, 99):.3f} ms {_load()}')


# 2./3. in-process --------------------------------------------------------------------------
def _inprocess_node(physics_mode: str) -> tuple[Any, Any]:
    import rclpy
    from rclpy.parameter import Parameter
    from sma_driver.config import COMMAND_TIMEOUT_CEILING
    from sma_driver.driver_node import DriverNode
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']) + 2)
    node = DriverNode(context=ctx, parameter_overrides=[
        Parameter('physics_mode', value=physics_mode),
        Parameter('command_timeout', value=COMMAND_TIMEOUT_CEILING)])
    node.trigger_configure()
    node.trigger_activate()
    node.destroy_timer(node._timer)
    return ctx, node


def tick_cost(physics_mode: str, n: int) -> str:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray
    ctx, node = _inprocess_node(physics_mode)
    command = serialize_message(Float64MultiArray(data=[0.2, 0.0, 0.0]))
    node._on_command(command)
    wall, cpu = np.empty(n), np.empty(n)
    for _ in range(100):
        node._tick()
    p0, t0 = time.process_time(), time.monotonic()
    deadline = time.monotonic()
    for k in range(n):
        deadline += 1e-3
        if k % 500 == 0:          # feed the watchdog (<= 2 s), outside the timed tick
            node._on_command(command)
        w, c = time.perf_counter_ns(), time.thread_time_ns()
        node._tick()
        cpu[k], wall[k] = time.thread_time_ns() - c, time.perf_counter_ns() - w
        pause = deadline - time.monotonic()
        if pause > 0:
            time.sleep(pause)
    share = (time.process_time() - p0) / (time.monotonic() - t0)
    node.release_hardware()
    node.destroy_node()
    ctx.try_shutdown()
    return (f'tick     physics={physics_mode:6s}: wall p50 {_pct(wall, 50, 1e-3):.0f} us, '
            f'p99 {_pct(wall, 99, 1e-3):.0f} us; cpu p50 {_pct(cpu, 50, 1e-3):.0f} us, '
            f'p99 {_pct(cpu, 99, 1e-3):.0f} us; process CPU {100 * share:.0f} % of one core '
            f'at 1 kHz {_load()}')


def command_cost(n: int) -> str:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray
    ctx, node = _inprocess_node('lazy')
    backend = node.backend
    inner = backend.set_currents
    returned: list[int] = []

    def recorded(currents: Any) -> None:
        inner(currents)
        returned.append(time.perf_counter_ns())

    backend.set_currents = recorded
    msgs = [serialize_message(Float64MultiArray(data=[level, 0.0, 0.0])) for level in LEVELS]
    out = np.empty(n)
    for k in range(n):
        returned.clear()
        t = time.perf_counter_ns()
        node._on_command(msgs[k % 2])    # validates and stores; this tick applies it
        node._tick()
        out[k] = returned[-1] - t
        time.sleep(2e-4)
    node.release_hardware()
    node.destroy_node()
    ctx.try_shutdown()
    return (f'command  callback entry + next tick -> set_currents returned: '
            f'p50 {_pct(out, 50, 1e-3):.0f} '
            f'us, p99 {_pct(out, 99, 1e-3):.0f} us {_load()}')


# 4. graph ----------------------------------------------------------------------------------
def child(log_path: str, ros_args: list[str]) -> int:
    """The driver process of a graph run: the real node, recording set_currents returns."""
    import sma_sim_hw.sim_backend as sim
    from sma_driver import driver_node
    inner = sim.SimBackend.set_currents
    log: list[tuple[int, float]] = []

    def recorded(self: Any, currents: Any) -> None:
        inner(self, currents)
        log.append((time.monotonic_ns(), float(currents[0])))

    sim.SimBackend.set_currents = recorded
    try:
        return driver_node.main(['driver', *ros_args])
    finally:
        Path(log_path).write_text(json.dumps(log))


def run_graph(executor: str, rate: float, seconds: float, physics_mode: str = 'lazy'
              ) -> str:
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    log = Path(tempfile.mkstemp(prefix='bench_driver_', suffix='.json')[1])
    proc = subprocess.Popen(
        [sys.executable, __file__, '--child', str(log), '--ros-args',
         '-p', f'publish_rate:={rate}', '-p', f'executor:={executor}',
         '-p', f'physics_mode:={physics_mode}', '-p', 'command_timeout:=2.0'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('bench_probe', context=ctx)
    ex = _executor('events', ctx)
    received: list[tuple[int, float]] = []
    node.create_subscription(
        JointState, 'wire_states',
        lambda m: received.append((time.monotonic_ns(), m.effort[0])), qos_profile_sensor_data)
    pub = node.create_publisher(Float64MultiArray, 'current_command', 10)
    ex.add_node(node)
    deadline = time.monotonic() + 30.0
    while len(received) < 50 and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.01)
    received.clear()
    sent: list[tuple[int, float]] = []
    msgs = [Float64MultiArray(data=[level, 0.0, 0.0]) for level in LEVELS]
    t_end = time.monotonic() + seconds
    next_cmd = time.monotonic()
    k = 0
    while time.monotonic() < t_end:
        if time.monotonic() >= next_cmd:
            msg = msgs[k % 2]
            sent.append((time.monotonic_ns(), msg.data[0]))
            pub.publish(msg)
            k += 1
            next_cmd += COMMAND_PERIOD
        ex.spin_once(timeout_sec=max(0.0, min(1e-3, next_cmd - time.monotonic())))
    t_stop = time.monotonic_ns()
    proc.send_signal(2)
    code = proc.wait(timeout=20)
    node.destroy_node()
    ex.shutdown()
    ctx.try_shutdown()
    applied_log = json.loads(log.read_text()) if log.stat().st_size else []
    log.unlink()
    rx = [r for r in received if r[0] <= t_stop]
    stamps = np.array([r[0] for r in rx], dtype=float)
    gaps = np.diff(stamps) * 1e-6
    span = (stamps[-1] - stamps[0]) * 1e-9 if stamps.size > 1 else float('nan')
    applied, e2e, missed = [], [], 0
    for (t_sent, level), nxt in zip(sent, sent[1:] + [(t_stop, None)]):
        hit = next((t for t, c in applied_log if t_sent <= t < nxt[0]
                    and abs(c - level) < 1e-9), None)
        seen = next((t for t, e in rx if t_sent <= t < nxt[0] and abs(e - level) < 0.01), None)
        if hit is None or seen is None:
            missed += 1
        if hit is not None:
            applied.append((hit - t_sent) * 1e-6)
        if seen is not None:
            e2e.append((seen - t_sent) * 1e-6)
    return (f'graph    executor={executor:6s} physics={physics_mode:6s} publish_rate={rate:5g}'
            f' Hz: wire_states {(stamps.size - 1) / span:.0f} Hz (gap p99 {_pct(gaps, 99):.2f}'
            f' ms); applied p50 {_pct(applied, 50):.2f} ms, p99 {_pct(applied, 99):.2f} ms; '
            f'e2e p50 {_pct(e2e, 50):.2f} ms, p99 {_pct(e2e, 99):.2f} ms; {len(sent)} '
            f'commands, {missed} incomplete; exit {code} {_load()}')


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == '--child':
        return child(argv[1], argv[2:])
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rates', type=float, nargs='+', default=[200.0, 500.0, 1000.0],
                        help='publish rates of the graph runs [Hz]')
    parser.add_argument('--seconds', type=float, default=3.0, help='per graph run [s]')
    parser.add_argument('--ticks', type=int, default=3000, help='in-process ticks')
    parser.add_argument('--skip-graph', action='store_true', help='in-process figures only')
    args = parser.parse_args(argv)
    if not 110 <= int(os.environ['ROS_DOMAIN_ID']) <= 113:
        parser.error(f'ROS_DOMAIN_ID {os.environ["ROS_DOMAIN_ID"]!r}: use 110..113')
    for kind in ('single', 'events'):
        print(timer_rate(kind), flush=True)
    for mode in ('lazy', 'thread'):
        print(tick_cost(mode, args.ticks), flush=True)
    print(command_cost(args.ticks), flush=True)
    if args.skip_graph:
        return 0
    for executor in ('single', 'events'):
        for rate in args.rates:
            print(run_graph(executor, rate, args.seconds), flush=True)
    print(run_graph('events', max(args.rates), args.seconds, physics_mode='thread'),
          flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
