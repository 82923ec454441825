"""Benchmark of sma_control: ControlLoop.update cost per call, and self-sensing accuracy.

Prints figures, asserts nothing. Run from the workspace shell::

    python benchmarks/bench_control.py [--calls 2000] [--steps 2000] [--duration 60]
        [--no-accuracy]

1. ``loop.update`` cost [µs per call] for each shipped robot with its shipped control block
   and calibration, an active setpoint and plausible wire states (closed loop: every section
   bent; tendril: a Table I trial running).
2. The same in closed loop with the simulator in-process (``sma_sim_hw.robot_sim``):
   fish_3segment with s1 at β = 10° and s2, s3 straight (the setpoint of
   ``bench_closed_loop.py --robot fish_3segment``), stepped at 200 Hz, 500 Hz and 1 kHz:
   ``loop.update`` median / p99 [µs] and the share of one core it takes at that rate. The
   driver and controller processes and their middleware are ``bench_closed_loop.py``'s.
3. The self-sensing accuracy table: the calibrated map kinds and the fish paper's linear map
   R = −0.0245·β + 12.5 against the simulator's truth on an independent random sequence
   (``sma_control.calibration.calibrate``): strain and bending RMS / max errors, and the
   strain RMS of the taut wires only (a slack wire reads its own length, not the path's).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from sma_control.calibration import calibrate, preheat_floor
from sma_control.feedforward import preset_times
from sma_control.loop import ControlLoop
from sma_description import load_robot
from sma_sim_hw.robot_sim import RobotSim

FISH_BETA = math.radians(10.0)    # rad, s1's setpoint in the closed-loop figure


def update_cost(robot: str, calls: int) -> float:
    """Median cost [µs] of ControlLoop.update for ``robot`` over ``calls`` calls."""
    d = load_robot(robot)
    loop = ControlLoop(d)
    n = len(d.wires)
    if loop.feed_forward:
        loop.set_activation_times(preset_times('f'))
        r = np.full(n, np.nan)
    else:
        for s in d.sections:
            loop.set_section_setpoint(s.id, math.radians(15.0) / s.length, 0.5)
        r = np.array([12.3 if 'fish' in robot else 6.9] * n)
    i = np.full(n, 0.2)
    rng = np.random.default_rng(0)
    times = np.empty(calls)
    for k in range(calls):
        rr = r + rng.normal(0.0, 0.005, n)
        t0 = time.perf_counter()
        loop.update(rr, i, 0.01, 0.01 * (k + 1))
        times[k] = time.perf_counter() - t0
    return float(np.median(times) * 1e6), float(np.percentile(times, 99) * 1e6)


def closed_loop_cost(rate: float, steps: int) -> tuple[float, float]:
    """Median and p99 cost [µs] of ControlLoop.update for fish_3segment in closed loop with
    the simulator at ``rate`` [Hz] over ``steps`` samples (s1 at β = 10°, s2 and s3 straight)."""
    d = load_robot('fish_3segment')
    loop = ControlLoop(d)
    sim = RobotSim(d, seed=0)
    for s in d.sections:
        beta = FISH_BETA if s.id == 's1' else 0.0
        loop.set_section_setpoint(s.id, 2.0 * beta / s.length)
    dt = 1.0 / rate
    times = np.empty(steps)
    for k in range(steps):
        m = sim.measure()
        r, i = np.array(m.resistance, dtype=float), np.array(m.current, dtype=float)
        t0 = time.perf_counter()
        out = loop.update(r, i, dt, dt * (k + 1))
        times[k] = time.perf_counter() - t0
        sim.step(out.currents, dt)
    return float(np.median(times) * 1e6), float(np.percentile(times, 99) * 1e6)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--calls', type=int, default=2000)
    ap.add_argument('--steps', type=int, default=2000,
                    help='closed-loop samples per rate (0: skip)')
    ap.add_argument('--duration', type=float, default=60.0, help='calibration run [s]')
    ap.add_argument('--no-accuracy', action='store_true')
    args = ap.parse_args()
    print('ControlLoop.update cost per call (median / p99, µs):')
    for robot in ('goergen_3wire', 'fish_3segment', 'atbr_tendril'):
        med, p99 = update_cost(robot, args.calls)
        print(f'  {robot:15s} {med:8.1f} / {p99:8.1f}')
    if args.steps > 0:
        print('closed loop with the simulator in-process, fish_3segment s1 at 10 deg '
              '(median / p99, µs; share of one core):')
        for rate in (200.0, 500.0, 1000.0):
            med, p99 = closed_loop_cost(rate, args.steps)
            print(f'  {rate:6.0f} Hz {med:8.1f} / {p99:8.1f}   {med * rate * 1e-4:5.1f} %')
    if args.no_accuracy:
        return
    for robot in ('fish_3segment', 'goergen_3wire'):
        d = load_robot(robot)
        _, table = calibrate(d, duration=args.duration, eval_duration=40.0,
                             floor=preheat_floor(d))
        print(f'self-sensing accuracy on the simulator, {robot} (calibration {args.duration:g} s,'
              f' evaluation 40 s):')
        print(f'  {"map":16s} {"strain rms":>10s} {"taut rms":>10s} {"strain max":>10s} '
              f'{"bend rms":>9s} {"bend max":>9s}')
        for name, row in table.items():
            label = name + ('+paper-β' if row.get('bending_map') == 'paper' else '')
            print(f'  {label:16s} {row["strain_rms"]:10.4f} {row["taut_strain_rms"]:10.4f} '
                  f'{row["strain_max"]:10.4f} '
                  f'{row["bending_rms_deg"]:8.2f}° {row["bending_max_deg"]:8.2f}°')


if __name__ == '__main__':
    main()
