"""Virtual test rig: run a robot's physics open loop under given currents and write CSV.

Usage::

    python -m sma_sim_hw.rig --robot fish_3segment --current s1_left=0.3@0:5 \\
        --duration 8 --dt 0.002 --csv out.csv

``--current WIRE=AMPS[@START:STOP]`` applies AMPS to WIRE from START to STOP seconds (the whole
run without a window; an empty START or STOP means the run's start or end); repeat it for more
wires or windows (windows of one wire add up). Columns: ``t``, then per wire ``.current``,
``.resistance`` (true), ``.temperature`` [K], ``.strain``, ``.martensite``, ``.force`` [N],
then per section ``.kappa`` [1/m], ``.phi`` [rad], ``.length`` [m]. The output is a pure
function of the arguments (two identical runs give identical files). Bad arguments exit with
status 2 and a one-line reason.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from dataclasses import dataclass
from typing import Sequence, TextIO

import numpy as np

__all__ = ['CurrentWindow', 'parse_current', 'run_rig', 'main']


@dataclass(frozen=True)
class CurrentWindow:
    """AMPS [A] on WIRE from START to STOP [s]."""

    wire: str
    amps: float
    start: float = 0.0
    stop: float = math.inf


def parse_current(text: str) -> CurrentWindow:
    """Parse ``WIRE=AMPS[@START:STOP]``; raises ValueError with the bad text quoted."""
    wire, sep, rest = text.partition('=')
    if not sep or not wire:
        raise ValueError(f'--current {text!r}: expected WIRE=AMPS[@START:STOP]')
    amps_text, at, window = rest.partition('@')
    try:
        amps = float(amps_text)
    except ValueError:
        raise ValueError(f'--current {text!r}: AMPS {amps_text!r} is not a number') from None
    start, stop = 0.0, math.inf
    if at:
        a, colon, b = window.partition(':')
        if not colon:
            raise ValueError(f'--current {text!r}: window {window!r} must be START:STOP')
        try:
            start = float(a) if a else 0.0
            stop = float(b) if b else math.inf
        except ValueError:
            raise ValueError(f'--current {text!r}: window {window!r} is not numeric') from None
    if not math.isfinite(amps):
        raise ValueError(f'--current {text!r}: AMPS must be finite')
    if math.isnan(start) or math.isnan(stop) or start < 0.0 or not stop > start:
        raise ValueError(f'--current {text!r}: window needs 0 <= START < STOP, got '
                         f'{start!r}:{stop!r}')
    return CurrentWindow(wire, amps, start, stop)


def _columns(wire_ids: Sequence[str], section_ids: Sequence[str]) -> list[str]:
    cols = ['t']
    for w in wire_ids:
        cols += [f'{w}.{k}' for k in ('current', 'resistance', 'temperature', 'strain',
                                      'martensite', 'force')]
    for s in section_ids:
        cols += [f'{s}.{k}' for k in ('kappa', 'phi', 'length')]
    return cols


def run_rig(description, windows: Sequence[CurrentWindow], duration: float, dt: float,
            out: TextIO, seed: int = 0, every: int = 1) -> int:
    """Run the physics and write CSV rows to ``out``; returns the number of rows."""
    from .robot_sim import RobotSim

    sim = RobotSim(description, seed=seed)
    ids = list(sim.wire_ids)
    index = {w: i for i, w in enumerate(ids)}
    writer = csv.writer(out, lineterminator='\n')
    writer.writerow(_columns(ids, description.section_ids))
    steps = int(round(duration / dt))
    rows = 0

    def row() -> None:
        tr = sim.truth()
        values = [sim.time]
        for j in range(len(ids)):
            values += [tr.current[j], tr.resistance[j], tr.temperature[j], tr.strain[j],
                       tr.martensite[j], tr.force[j]]
        for arc in tr.arcs:
            values += [arc.kappa, arc.phi, arc.length]
        writer.writerow([f'{v:.9g}' for v in values])

    row()
    rows += 1
    for k in range(steps):
        t = k * dt
        cur = np.zeros(len(ids))
        for w in windows:
            if w.start <= t + 1e-12 < w.stop:
                cur[index[w.wire]] += w.amps
        sim.step(cur, dt)
        if (k + 1) % every == 0 or k + 1 == steps:
            row()
            rows += 1
    return rows


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr and exit status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f'{self.prog}: error: {message}\n')


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog='python -m sma_sim_hw.rig',
        description='Virtual test rig: run a robot\'s SMA physics open loop under given '
                    'currents and write the true state as CSV.')
    p.add_argument('--robot', default='goergen_3wire',
                   help='shipped robot id or robot description YAML path (default %(default)s)')
    p.add_argument('--current', action='append', default=[], metavar='WIRE=AMPS[@START:STOP]',
                   help='current [A] on a wire, optionally only from START to STOP [s]; repeat')
    p.add_argument('--duration', type=float, required=True, help='simulated time [s]')
    p.add_argument('--dt', type=float, default=1e-3, help='time step [s] (default %(default)s)')
    p.add_argument('--every', type=int, default=1,
                   help='write every N-th step (default %(default)s)')
    p.add_argument('--csv', metavar='FILE', help='output file (default: stdout)')
    p.add_argument('--seed', type=int, default=0, help='noise seed (default %(default)s)')
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m sma_sim_hw.rig`` / ``ros2 run sma_sim_hw rig``."""
    parser = _parser()
    args = parser.parse_args(argv)
    from sma_description import load_robot

    try:
        description = load_robot(args.robot)
    except ValueError as exc:
        parser.error(str(exc).splitlines()[0])
    if not (math.isfinite(args.duration) and 0.0 < args.duration <= 3600.0):
        parser.error(f'--duration must be in (0, 3600] s, got {args.duration!r}')
    if not (math.isfinite(args.dt) and 0.0 < args.dt <= 0.01 and args.dt <= args.duration):
        parser.error(f'--dt must be in (0, 0.01] s and <= --duration, got {args.dt!r}')
    if args.every < 1:
        parser.error(f'--every must be >= 1, got {args.every!r}')
    limits = {w.id: w.max_current for w in description.wires}
    windows = []
    for text in args.current:
        try:
            win = parse_current(text)
        except ValueError as exc:
            parser.error(str(exc))
        if win.wire not in limits:
            parser.error(f'--current {text!r}: unknown wire {win.wire!r}; wires: '
                         f'{", ".join(limits)}')
        if not 0.0 <= win.amps <= limits[win.wire]:
            parser.error(f'--current {text!r}: {win.amps!r} A outside [0, '
                         f'{limits[win.wire]!r}] A (max_current of {win.wire!r})')
        windows.append(win)
    try:
        if args.csv:
            with open(args.csv, 'w', encoding='utf-8', newline='') as fh:
                run_rig(description, windows, args.duration, args.dt, fh, args.seed,
                        args.every)
        else:
            run_rig(description, windows, args.duration, args.dt, sys.stdout, args.seed,
                    args.every)
    except OSError as exc:
        print(f'rig: cannot write {args.csv!r}: {exc.strerror}', file=sys.stderr)
        return 1
    except BrokenPipeError:
        return 0
    return 0


if __name__ == '__main__':
    sys.exit(main())
