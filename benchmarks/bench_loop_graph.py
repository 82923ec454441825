"""Closed-loop accuracy as users run it: driver (sim) and controller as processes over DDS.

``python benchmarks/bench_loop_graph.py [--robot fish_3segment] [--sections s1 s2]
[--angles 10 20] [--delays 0 0.01 0.03 0.05] [--jitter 0] [--load 0] [--seconds 6]``
``python benchmarks/bench_loop_graph.py --robot goergen_3wire --circle [--delays 0 0.03]``
``python benchmarks/bench_loop_graph.py --swim [--delays 0 0.03]``
``python benchmarks/bench_loop_graph.py --mismatch all [--delays 0 0.05]``

For every case it starts ``ros2 run sma_driver driver`` (sim backend, 200 Hz, the link's
``command_latency`` = delay and ``jitter``) and ``ros2 run sma_control controller`` (its
defaults and the shipped calibration), optionally ``--load`` busy processes competing for the
two cores, and judges the loop on the simulator's truth (``sim/sections``):

* fish (``--robot fish_3segment``): a held step of the fish paper's angle beta = kappa l / 2
  on one section (re-sent at 20 Hz, the others held straight). Reported: *settle*, the time
  after which beta stays within +-0.5 deg of the target for the following 3 s (or the rest of
  the run); over those 3 s the *mean error* and the *peak-to-peak*; the largest beta of the
  sections held straight; and over the 3 s from the goal's settling time (1.5 s after the
  step, 2.5 s at 50 ms of added delay) the largest |error|, the mean error and the p-p.
* fish swim (``--swim``): the fish paper's swim pattern beta_j = a_j sin(w t + phi_j) with
  a_tail = 0.49 rad, a_body = a_tail / 2, phi_tail = -pi/4 on the tail (s3), 0.5 Hz, the body
  (s2) and the tail setpoints re-sent at 50 Hz, the head held straight; from 4 s to 12 s per
  segment the amplitude ratio and the phase of the fitted fundamental against the command,
  and the RMS of beta against it.
* fish with model mismatch (``--mismatch``): the same steps on a simulator whose physics
  differ (``bench_pair_law.MISMATCH``: convection +-30 %, resistivities +-10 %, transformation
  temperatures +-5 K, backbone modulus +-20 %), given to the driver as its robot file, while
  the controller keeps the shipped description and calibration.
* goergen circle (``--circle``): the tip circle of the demo, central angle alpha = kappa l =
  15 deg turning at 0.05 Hz; after 5 s of run-in, the RMS over one revolution of the
  bending-vector error |alpha (cos phi, sin phi) - alpha_true (cos phi_true, sin phi_true)|.

DDS stays on loopback in its own domain (``--domain``, default 107). Prints figures only.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time
from typing import Any

import numpy as np

DEFAULT_DOMAIN = 107
SETPOINT_RATE = 20.0        # Hz
BAND = math.radians(0.5)    # rad, settling band of beta
HOLD = 3.0                  # s judged after settling
GOAL_SETTLE = (1.5, 2.5)     # s, the settling goal: within 1.5 s, 2.5 s at 50 ms of added delay
CIRCLE_ALPHA = math.radians(15.0)
CIRCLE_FREQUENCY = 0.05     # Hz
RUN_IN = 5.0                # s before the circle is judged
SWIM_TAIL = 0.49            # rad, a_tail (beta)
SWIM_FREQUENCY = 0.5        # Hz
SWIM_RATE = 50.0            # Hz, swim setpoints
SWIM_SECONDS = 12.0
SWIM_JUDGED = 4.0           # s of run-in


def _exe(package: str, name: str) -> str:
    from pathlib import Path
    from ament_index_python.packages import get_package_prefix
    return str(Path(get_package_prefix(package)) / 'lib' / package / name)


def _start(package: str, name: str, params: dict[str, Any]) -> subprocess.Popen:
    args = [_exe(package, name), '--ros-args']
    for key, value in params.items():
        args += ['-p', f'{key}:={value}']
    return subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(2)
    for p in procs:
        try:
            p.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            p.kill()


class Observer:
    """Truth of every section [rad] and the setpoint publisher, in this process."""

    def __init__(self, node: Any, sections: list[str]):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        self.node = node
        self.sections = sections
        self.rows: list[tuple[float, np.ndarray]] = []     # (t, [(kappa, phi, length)...])
        node.create_subscription(JointState, 'sim/sections', self._on, QoSProfile(
            depth=200, reliability=ReliabilityPolicy.RELIABLE))
        self.pub = node.create_publisher(JointState, 'setpoint/sections', 10)
        from std_msgs.msg import Float64MultiArray
        self.commands = 0       # current_command messages seen: the controller is running
        node.create_subscription(Float64MultiArray, 'current_command', self._on_command, 10)

    def _on_command(self, msg: Any) -> None:
        self.commands += 1

    def _on(self, msg: Any) -> None:
        self.rows.append((time.monotonic(), np.asarray(msg.position).reshape(-1, 3)))

    def send(self, targets: dict[str, float]) -> None:
        from sensor_msgs.msg import JointState
        msg = JointState(name=list(targets), position=[float(v) for v in targets.values()])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(msg)


def step_figures(t: np.ndarray, beta: np.ndarray, target: float, t_step: float
                 ) -> tuple[float, float, float]:
    """(settle [s] after ``t_step``, mean |error| [rad] and peak-to-peak [rad] over the
    :data:`HOLD` s after settling); settle is inf when beta never stays in the band."""
    inside = np.abs(beta - target) <= BAND
    for k in np.flatnonzero(inside & (t >= t_step)):
        window = (t >= t[k]) & (t <= t[k] + HOLD)
        if t[-1] - t[k] < min(HOLD, 1.0) or not inside[window].all():
            continue
        w = beta[window]
        return float(t[k] - t_step), float(np.mean(np.abs(w - target))), float(np.ptp(w))
    after = t >= t_step + 1.0
    w = beta[after] if after.any() else beta
    return math.inf, float(np.mean(np.abs(w - target))), float(np.ptp(w))


def swim_targets(t: float) -> dict[str, float]:
    """beta [rad] of the body (s2) and the tail (s3) at ``t`` [s] of the swim pattern."""
    w = 2.0 * math.pi * SWIM_FREQUENCY
    return {'s2': SWIM_TAIL / 2.0 * math.sin(w * t),
            's3': SWIM_TAIL * math.sin(w * t - math.pi / 4.0)}


def swim_figures(t: np.ndarray, beta: np.ndarray, sections: list[str], delay: float,
                 args: argparse.Namespace) -> str:
    """Amplitude ratio, phase [deg] and RMS error [deg] of body and tail, from SWIM_JUDGED."""
    keep = t >= SWIM_JUDGED
    w = 2.0 * math.pi * SWIM_FREQUENCY
    cells = []
    for sid, name, amp, phase in (('s2', 'body', SWIM_TAIL / 2.0, 0.0),
                                  ('s3', 'tail', SWIM_TAIL, -math.pi / 4.0)):
        y = beta[keep, sections.index(sid)]
        tk = t[keep]
        basis = np.stack([np.sin(w * tk), np.cos(w * tk), np.ones(tk.size)], 1)
        c, *_ = np.linalg.lstsq(basis, y, rcond=None)
        lag = math.atan2(c[1], c[0]) - phase
        ref = np.array([swim_targets(x)[sid] for x in tk])
        cells.append(f'{name} amplitude {math.hypot(c[0], c[1]) / amp:.2f}, phase '
                     f'{math.degrees(math.remainder(lag, 2.0 * math.pi)):+.0f} deg, RMS '
                     f'{math.degrees(float(np.sqrt(np.mean((y - ref) ** 2)))):.1f} deg')
    return (f'swim delay {delay * 1e3:4.0f} ms jitter {args.jitter * 1e3:3.0f} ms load '
            f'{args.load}: ' + '; '.join(cells))


def mismatched_robot_file(robot: str, changes: dict[str, tuple[str, float]], path: str
                          ) -> str:
    """Write ``robot``'s description with its physics changed (``bench_pair_law.MISMATCH``
    form: ``material`` keys and ``backbone.modulus``, scaled or shifted) to ``path``; the
    simulated robot of the driver, while the controller keeps the shipped description and
    calibration."""
    import yaml
    from sma_description import robot_description_path

    raw = yaml.safe_load(robot_description_path(robot).read_text(encoding='utf-8'))

    def changed(value: float, how: tuple[str, float]) -> float:
        kind, amount = how
        return float(value) * amount if kind == 'scale' else float(value) + amount

    for key, how in changes.items():
        if key.startswith('backbone.'):
            field = key.split('.', 1)[1]
            for sec in raw['sections']:         # new dicts: anchored sections share theirs
                sec['backbone'] = dict(sec['backbone'],
                                       **{field: changed(sec['backbone'][field], how)})
        else:
            raw['material'] = dict(raw['material'], **{key: changed(raw['material'][key], how)})
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump(raw, f, sort_keys=False)
    return path


def run_case(args: argparse.Namespace, delay: float, section: str | None,
             angle_deg: float | None, sim_robot: str | None = None) -> str:
    import rclpy
    from sma_description import load_robot
    d = load_robot(args.robot)
    driver = _start('sma_driver', 'driver', {
        'robot': sim_robot or args.robot, 'publish_rate': 200.0, 'command_latency': delay,
        'jitter': args.jitter, 'seed': args.seed})
    controller = _start('sma_control', 'controller', {'robot': args.robot})
    load = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
            for _ in range(args.load)]
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('bench_loop_graph', context=ctx)
    from rclpy.executors import SingleThreadedExecutor
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    obs = Observer(node, list(d.section_ids))
    try:
        t_wait = time.monotonic()
        # the controller runs (its commands arrive; it takes seconds to start) and the truth
        # flows; judged from the first setpoint the controller can receive
        while (len(obs.rows) < 20 or obs.commands < 20) and time.monotonic() - t_wait < 60.0:
            ex.spin_once(timeout_sec=0.05)
        if obs.commands < 20:
            raise RuntimeError('the controller published no current_command within 60 s')
        if args.circle:
            seconds = RUN_IN + 1.0 / CIRCLE_FREQUENCY
        elif args.swim:
            seconds = SWIM_SECONDS
        else:
            seconds = args.seconds
        s_len = {s: d.section(s).length for s in d.section_ids}
        t0 = time.monotonic()
        next_send = t0
        targets: dict[str, float] = {}
        while time.monotonic() - t0 < seconds:
            now = time.monotonic()
            if now >= next_send:
                next_send += 1.0 / (SWIM_RATE if args.swim else SETPOINT_RATE)
                if args.swim:
                    targets = {f'{s}/kappa': 2.0 * beta / s_len[s]
                               for s, beta in swim_targets(now - t0).items()}
                    targets[f'{d.section_ids[0]}/kappa'] = 0.0
                elif args.circle:
                    phi = 2.0 * math.pi * CIRCLE_FREQUENCY * (now - t0)
                    sid = d.section_ids[0]
                    targets = {f'{sid}/kappa': CIRCLE_ALPHA / s_len[sid],
                               f'{sid}/phi': math.remainder(phi, 2.0 * math.pi)}
                else:
                    targets = {f'{s}/kappa': (2.0 * math.radians(angle_deg) / s_len[s]
                                              if s == section else 0.0)
                               for s in d.section_ids}
                obs.send(targets)
            ex.spin_once(timeout_sec=max(0.0, min(next_send - time.monotonic(), 0.02)))
    finally:
        _stop([driver, controller])
        for p in load:
            p.kill()
        node.destroy_node()
        ctx.try_shutdown()
    rows = [(t - t0, a) for t, a in obs.rows if t >= t0]
    if not rows:
        return f'delay {delay * 1e3:4.0f} ms: no sim/sections received'
    t = np.array([r[0] for r in rows])
    arcs = np.array([r[1] for r in rows])               # (m, sections, 3)
    if args.circle:
        judged = t >= RUN_IN
        ts = t[judged]
        phi_set = 2.0 * math.pi * CIRCLE_FREQUENCY * ts
        alpha_true = arcs[judged, 0, 0] * arcs[judged, 0, 2]
        phi_true = arcs[judged, 0, 1]
        err = np.hypot(CIRCLE_ALPHA * np.cos(phi_set) - alpha_true * np.cos(phi_true),
                       CIRCLE_ALPHA * np.sin(phi_set) - alpha_true * np.sin(phi_true))
        rms = math.degrees(float(np.sqrt(np.mean(err ** 2))))
        if args.trace:
            np.savetxt(f'{args.trace}-{delay * 1e3:.0f}ms.csv', np.column_stack(
                [ts, np.degrees(alpha_true), np.degrees(phi_set), np.degrees(phi_true),
                 np.degrees(err)]), delimiter=',', fmt='%.5f',
                header='t [s], alpha_true [deg], phi_set [deg], phi_true [deg], error [deg]')
        return (f'circle delay {delay * 1e3:4.0f} ms jitter {args.jitter * 1e3:3.0f} ms load '
                f'{args.load}: bending-vector RMS {rms:.2f} deg (central angle), max '
                f'{math.degrees(float(err.max())):.2f} deg, {ts.size} samples')
    beta = arcs[:, :, 0] * arcs[:, :, 2] / 2.0             # the fish paper's beta
    if args.swim:
        return swim_figures(t, beta, list(d.section_ids), delay, args)
    k = list(d.section_ids).index(section)
    if args.trace:
        np.savetxt(f'{args.trace}-{section}-{angle_deg:g}deg-{delay * 1e3:.0f}ms.csv',
                   np.column_stack([t, np.degrees(beta[:, k])]), delimiter=',', fmt='%.5f',
                   header=f't [s], beta of {section} [deg] (target {angle_deg:g})')
    settle, mean_err, ptp = step_figures(t, beta[:, k], math.radians(angle_deg), 0.0)
    goal = GOAL_SETTLE[1] if delay >= 0.05 else GOAL_SETTLE[0]
    window = (t >= goal) & (t <= goal + HOLD)
    err_goal = beta[window, k] - math.radians(angle_deg)
    others = [j for j in range(beta.shape[1]) if j != k]
    straight = math.degrees(float(np.abs(beta[t >= 1.0][:, others]).max())) if others else 0.0
    return (f'{section} beta {angle_deg:4.1f} deg, delay {delay * 1e3:4.0f} ms, jitter '
            f'{args.jitter * 1e3:3.0f} ms, load {args.load}: settle {settle:5.2f} s, mean error '
            f'{math.degrees(mean_err):.2f} deg, peak-to-peak {math.degrees(ptp):.2f} deg; from '
            f'{goal:.1f} s: |error| <= {math.degrees(float(np.abs(err_goal).max())):.2f} deg, '
            f'mean {math.degrees(float(err_goal.mean())):+.2f} deg, peak-to-peak '
            f'{math.degrees(float(np.ptp(err_goal))):.2f} deg; others <= {straight:.2f} deg')


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--robot', default='fish_3segment')
    p.add_argument('--sections', nargs='+', default=['s1'])
    p.add_argument('--angles', nargs='+', type=float, default=[10.0, 20.0],
                   help='fish: beta steps [deg]')
    p.add_argument('--delays', nargs='+', type=float, default=[0.0, 0.01, 0.03, 0.05],
                   help='added command latency [s]')
    p.add_argument('--jitter', type=float, default=0.0, help='link jitter [s]')
    p.add_argument('--load', type=int, default=0, help='busy processes alongside')
    p.add_argument('--seconds', type=float, default=6.0, help='fish: run per case [s]')
    p.add_argument('--circle', action='store_true', help='the Goergen tip circle')
    p.add_argument('--swim', action='store_true', help='the fish swim pattern')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--mismatch', nargs='+', metavar='CASE',
                   help="fish steps on a simulator whose physics differ (the driver's robot "
                        "file; the controller keeps the shipped one): cases of "
                        "bench_pair_law.MISMATCH, e.g. 'convection +30 %%', or 'all'")
    p.add_argument('--trace', metavar='PREFIX',
                   help='write the judged samples to PREFIX-<delay>ms.csv (circle) or '
                        'PREFIX-<section>-<angle>deg-<delay>ms.csv (steps)')
    p.add_argument('--domain', type=int, default=DEFAULT_DOMAIN)
    args = p.parse_args(argv)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ['ROS_DOMAIN_ID'] = str(args.domain)
    os.environ.pop('ROS_STATIC_PEERS', None)
    if args.mismatch:
        import tempfile
        from bench_pair_law import MISMATCH
        names = list(MISMATCH) if args.mismatch == ['all'] else args.mismatch
        unknown = [n for n in names if n not in MISMATCH]
        if unknown:
            p.error(f'unknown mismatch cases {unknown!r}; cases: {list(MISMATCH)!r}')
        with tempfile.TemporaryDirectory() as tmp:
            for k, name in enumerate(names):
                sim_robot = mismatched_robot_file(args.robot, MISMATCH[name],
                                                  f'{tmp}/sim_{k}.yaml')
                for delay in args.delays:
                    for section in args.sections:
                        for angle in args.angles:
                            print(f'{name:20s} ' + run_case(args, delay, section, angle,
                                                            sim_robot), flush=True)
        return 0
    for delay in args.delays:
        if args.circle or args.swim:
            print(run_case(args, delay, None, None), flush=True)
            continue
        for section in args.sections:
            for angle in args.angles:
                print(run_case(args, delay, section, angle), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
