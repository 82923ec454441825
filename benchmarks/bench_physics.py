"""Real-time factor of the physics alone (RobotSim.step at 1 kHz) for each shipped robot.

Run: ``OMP_NUM_THREADS=1 taskset -c 0 python benchmarks/bench_physics.py [--seconds S]``.
Prints simulated seconds per second of wall time and of this process's CPU time (the CPU
figure is what one core delivers; on a shared, loaded machine the wall figure is lower), the
time per step in us, the same with a ``measure()`` per step (what the driver's sim backend
does), and the share of the step spent in each physics stage (cProfile).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import numpy as np
from sma_description import SHIPPED_ROBOTS, load_robot
from sma_sim_hw.robot_sim import RobotSim

DT = 1e-3


def drive(robot: str, seconds: float) -> tuple[RobotSim, np.ndarray, int]:
    sim = RobotSim(load_robot(robot))
    cur = np.zeros(len(sim.wire_ids))
    cur[0] = 0.8 * sim.max_current[0]
    return sim, cur, int(seconds / DT)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=3.0, help='simulated seconds per robot')
    args = parser.parse_args()
    for robot in SHIPPED_ROBOTS:
        sim, cur, steps = drive(robot, args.seconds)
        start, cpu = time.perf_counter(), time.process_time()
        for _ in range(steps):
            sim.step(cur, DT)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        sim, cur, _ = drive(robot, args.seconds)
        m_start = time.process_time()
        for _ in range(steps):
            sim.step(cur, DT)
            sim.measure()
        m_cpu = time.process_time() - m_start
        print(f'{robot:15s} {len(sim.wire_ids):2d} channels: {steps * DT / cpu:6.1f} x real '
              f'time at 1 kHz per CPU ({cpu / steps * 1e6:5.1f} us/step), '
              f'{steps * DT / wall:6.1f} x per wall clock ({wall / steps * 1e6:5.1f} us); '
              f'with measure(): {m_cpu / steps * 1e6:5.1f} us/step')
        sim, cur, steps = drive(robot, min(args.seconds, 1.0))
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(steps):
            sim.step(cur, DT)
        prof.disable()
        stats = pstats.Stats(prof).stats
        total = sum(v[2] for v in stats.values())
        stages = {}
        for (path, _, func), v in stats.items():
            if 'sma_sim_hw' in path or 'sma_kinematics' in path:
                stages[f'{path.rsplit("/", 1)[-1]}:{func}'] = v[2]
        top = sorted(stages.items(), key=lambda kv: -kv[1])[:4]
        shares = ', '.join(f'{k} {100 * t / total:.0f} %' for k, t in top)
        print(f'    own time by function: {shares}')
    print('hot path: plain-float loops over 3-6 wires; numpy only at the API edges '
          '(truth, measure, the tendril zone arrays)')


if __name__ == '__main__':
    main()
