"""Several simulated robots on one computer: CPU per robot, loop rate, loop latency, accuracy.

``python benchmarks/bench_robots.py [--robots fish_3segment fish_3segment goergen_3wire]
[--layouts processes one-process] [--duration 20] [--settle 8] [--idle] [--domain 106]``

Every robot runs in its own namespace (``/robot1``, ``/robot2``, ...) of one DDS domain, at
the shipped 200 Hz, either as three processes (``ros2 run sma_driver driver``, ``sma_control
controller``, ``sma_kinematics kinematics``) or as one (``ros2 run sma_bringup robot``: the
three nodes on one executor). Each robot holds a setpoint re-sent at 20 Hz: the fish β = 10° on
s1 (the fish paper's angle, half the central angle), s2 and s3 straight; goergen a central
angle α = 15° towards φ = 0.4 rad; ``--idle`` sends none (the idle cost). After ``--settle``
seconds, over ``--duration`` seconds:

* **CPU** of each robot: utime + stime of its processes (``/proc/<pid>/stat``), in % of one
  core (in the three-process layout also per process: driver/controller/kinematics); ``obs``
  is this observer's own.
* **rate**: the controller's outputs per second (``wire_strain``, one per control step) and
  **missed**: driver samples without an output (matched by stamp).
* **latency**: driver sample stamp -> the controller's output for it, as received here
  (``received_timestamp``: a backlog in this observer does not count).
* **accuracy** on the simulator's truth (``sim/sections``): mean error and peak-to-peak of the
  held angle (fish β of s1, goergen α).

DDS stays on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) in domain ``--domain``
(default ``$ROS_DOMAIN_ID`` or 106). Prints figures only; CI never runs this.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench_closed_loop import Observer, cpu_seconds

DEFAULT_DOMAIN = 106
SETPOINT_PERIOD = 0.05          # s, setpoints re-sent at 20 Hz
FISH_BETA = math.radians(10.0)  # rad, β of s1 (central angle 2β)
GOERGEN_ALPHA = math.radians(15.0)


def _exe(package: str, name: str) -> str:
    from ament_index_python.packages import get_package_prefix
    return str(Path(get_package_prefix(package)) / 'lib' / package / name)


def held_setpoint(robot: str) -> tuple[list[str], list[float], str, float, float]:
    """(names, positions) of the held section setpoint, the truth entry judged, the factor from
    its κ to the judged angle [rad per 1/m] and the target angle [rad]."""
    from sma_description import load_robot
    d = load_robot(robot)
    if robot == 'fish_3segment':
        names = [f'{s}/kappa' for s in d.section_ids]
        positions = [2.0 * FISH_BETA / d.section(s).length if s == 's1' else 0.0
                     for s in d.section_ids]
        return names, positions, 's1/kappa', d.section('s1').length / 2.0, FISH_BETA
    if robot == 'goergen_3wire':
        sec = d.sections[0]
        return ([f'{sec.id}/kappa', f'{sec.id}/phi'], [GOERGEN_ALPHA / sec.length, 0.4],
                f'{sec.id}/kappa', sec.length, GOERGEN_ALPHA)
    raise SystemExit(f'bench_robots: no held setpoint for {robot!r} (fish_3segment, '
                     f'goergen_3wire)')


def start_robot(robot: str, ns: str, layout: str, env: dict, log_dir: Path) -> list[Any]:
    """The processes of one robot in namespace ``ns``."""
    from sma_bringup.sim import node_args, params_file_for
    params = params_file_for(robot)
    remap = ('-r', f'__ns:={ns}')
    if layout == 'one-process':
        argv = [[_exe('sma_bringup', 'robot'), '--robot', robot, '--ros-args', *remap]]
    else:
        args = (*node_args(robot, params), *remap)
        argv = [[_exe('sma_driver', 'driver'), *args],
                [_exe('sma_control', 'controller'), *args],
                [_exe('sma_kinematics', 'kinematics'), *args]]
    tag = ns.strip('/')
    return [subprocess.Popen(a, env=env, stdout=open(log_dir / f'{tag}_{Path(a[0]).name}.log',
                                                     'w'),
                             stderr=subprocess.STDOUT, start_new_session=True) for a in argv]


def stop_all(procs: list[Any]) -> None:
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGINT)
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def run_layout(layout: str, args: argparse.Namespace, env: dict) -> list[dict]:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    log_dir = Path(args.log_dir) / layout
    log_dir.mkdir(parents=True, exist_ok=True)
    spaces = [f'/robot{k + 1}' for k in range(len(args.robots))]
    procs = {ns: start_robot(r, ns, layout, env, log_dir) for ns, r in zip(spaces, args.robots)}
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']))
    spinner = SingleThreadedExecutor(context=context)
    observers, truth, targets = {}, {}, {}
    for ns, robot in zip(spaces, args.robots):
        node = rclpy.create_node('bench_robots', namespace=ns, context=context)
        spinner.add_node(node)
        observers[ns] = Observer(node)
        truth[ns] = []
        targets[ns] = held_setpoint(robot)
        entry = targets[ns][2]
        node.create_subscription(
            JointState, 'sim/sections',
            lambda m, ns=ns, entry=entry: truth[ns].append(m.position[list(m.name).index(entry)]),
            qos_profile_sensor_data)
    rows = []
    try:
        last_send = 0.0

        def spin(seconds: float) -> None:
            nonlocal last_send
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                if not args.idle and time.monotonic() - last_send >= SETPOINT_PERIOD:
                    last_send = time.monotonic()
                    for ns, obs in observers.items():
                        names, positions = targets[ns][:2]
                        obs.pubs['setpoint/sections'].publish(
                            JointState(name=names, position=positions))
                spinner.spin_once(timeout_sec=0.005)

        for obs in observers.values():
            obs.recording = obs.sampling = True
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and any(len(o.outputs) < 50
                                                  for o in observers.values()):
            spin(0.2)
        if any(len(o.outputs) < 50 for o in observers.values()):
            raise RuntimeError(f'{layout}: a loop did not start (logs in {log_dir})')
        spin(args.settle)
        for ns, obs in observers.items():
            obs.samples.clear()
            obs.outputs.clear()
            truth[ns].clear()
        pids = {ns: [p.pid for p in ps] for ns, ps in procs.items()}
        cpu0 = {ns: [cpu_seconds(p) for p in ps] for ns, ps in pids.items()}
        obs0 = cpu_seconds(os.getpid())
        t0 = time.monotonic()
        spin(args.duration)
        wall = time.monotonic() - t0
        per_process = {ns: [100.0 * (cpu_seconds(p) - c0) / wall for p, c0 in zip(ps, cpu0[ns])]
                       for ns, ps in pids.items()}
        cpu = {ns: sum(v) for ns, v in per_process.items()}
        cpu_obs = 100.0 * (cpu_seconds(os.getpid()) - obs0) / wall
        for obs in observers.values():
            obs.sampling = False
        spin(0.2)
        for obs in observers.values():
            obs.recording = False
    finally:
        stop_all([p for ps in procs.values() for p in ps])
        spinner.shutdown()
        context.try_shutdown()

    for ns, robot in zip(spaces, args.robots):
        obs = observers[ns]
        stamps = [s for s, _ in obs.samples]
        outputs = dict(obs.outputs)
        latency = np.array([outputs[s][1] - s for s in stamps if s in outputs]) * 1e-6
        _, _, _, factor, target = targets[ns]
        angle = np.array(truth[ns]) * factor
        rows.append({
            'layout': layout, 'ns': ns, 'robot': robot, 'cpu': cpu[ns], 'obs': cpu_obs,
            'split': '/'.join(f'{v:.0f}' for v in per_process[ns]),
            'rate': len(obs.outputs) / wall, 'missed': len(stamps) - latency.size,
            'p50': float(np.percentile(latency, 50)) if latency.size else math.nan,
            'p99': float(np.percentile(latency, 99)) if latency.size else math.nan,
            'error': math.degrees(float(np.mean(angle) - target)) if angle.size else math.nan,
            'ptp': math.degrees(float(np.ptp(angle))) if angle.size else math.nan,
        })
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--robots', nargs='+',
                   default=['fish_3segment', 'fish_3segment', 'goergen_3wire'])
    p.add_argument('--layouts', nargs='+', default=['processes', 'one-process'],
                   choices=['processes', 'one-process'])
    p.add_argument('--duration', type=float, default=20.0, help='measured seconds (20)')
    p.add_argument('--settle', type=float, default=8.0,
                   help='seconds of the held setpoint before the window (8)')
    p.add_argument('--idle', action='store_true', help='no setpoint: the idle cost')
    p.add_argument('--domain', type=int, default=None,
                   help=f'ROS domain id (default $ROS_DOMAIN_ID or {DEFAULT_DOMAIN})')
    p.add_argument('--log-dir', default='/tmp/bench_robots')
    args = p.parse_args(argv)
    if args.duration <= 0 or args.settle < 0:
        p.error('--duration must be > 0 and --settle >= 0')
    domain = args.domain if args.domain is not None else int(
        os.environ.get('ROS_DOMAIN_ID', DEFAULT_DOMAIN))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.pop('ROS_LOCALHOST_ONLY', None)
    os.environ.update({k: env[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
    print(f'domain {domain}, {os.cpu_count()} CPUs, robots {" ".join(args.robots)}, '
          f'{"idle" if args.idle else "setpoints held"}, load average '
          f'{" ".join(f"{x:.2f}" for x in os.getloadavg())}', flush=True)
    head = ('layout', 'ns', 'robot', 'cpu_%', 'rate_Hz', 'missed', 'p50_ms', 'p99_ms',
            'err_deg', 'ptp_deg', 'obs_%', 'drv/ctl/kin_%')
    print(' '.join(f'{h:>13}' for h in head), flush=True)
    for layout in args.layouts:
        rows = run_layout(layout, args, env)
        for r in rows:
            print(' '.join(f'{v:>13}' for v in (
                r['layout'], r['ns'], r['robot'], f'{r["cpu"]:.0f}', f'{r["rate"]:.0f}',
                r['missed'], f'{r["p50"]:.2f}', f'{r["p99"]:.1f}', f'{r["error"]:+.2f}',
                f'{r["ptp"]:.2f}', f'{r["obs"]:.0f}',
                r['split'] if r['layout'] == 'processes' else '-')), flush=True)
        print(f'{layout:>13} total CPU {sum(r["cpu"] for r in rows):.0f} % of one core',
              flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
