"""Benchmark of the serial link: sample rate over the pty and command-to-applied latency.

Starts the board emulator (``python -m sma_sim_hw.virtual_board``) as a process on a pty and
drives it with :class:`sma_driver.backends.serial.SerialBackend`, as the driver node does.
Prints figures; asserts nothing.

Usage: ``python benchmarks/bench_serial.py [--robot R] [--seconds S] [--json]``

Figures
-------
* back-to-back SAMPLE round trips: achievable rate [Hz] and p50/p99 round trip [ms];
* a 1 kHz paced loop (one SAMPLE per 1 ms slot): achieved rate, and the share of slots whose
  sample finished after the slot ended (and more than one slot late);
* command-to-applied latency: ``set_currents`` call until the board's SET_ACK, i.e. the
  new currents are applied to the physics (p50/p99 [ms]);
* command-to-measured latency: ``set_currents`` call until a SAMPLE reports the new current.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from sma_driver.backends.serial import SerialBackend
from sma_description import load_robot


def _percentiles(values: list[float]) -> tuple[float, float]:
    a = np.asarray(values) * 1e3
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def run(robot: str, seconds: float) -> dict[str, float]:
    """Run the measurements against a fresh emulator; return the figures."""
    description = load_robot(robot)
    n = len(description.wires)
    with tempfile.TemporaryDirectory(prefix='bench_serial_') as tmp:
        link = Path(tmp) / 'board'
        proc = subprocess.Popen([sys.executable, '-m', 'sma_sim_hw.virtual_board', '--robot',
                                 robot, '--link', str(link)], stdout=subprocess.PIPE,
                                text=True, start_new_session=True)
        try:
            proc.stdout.readline()
            backend = SerialBackend(description, str(link))
            backend.open()
            out: dict[str, float] = {'channels': n}

            rtt = []
            t_end = time.perf_counter() + seconds
            while time.perf_counter() < t_end:
                t = time.perf_counter()
                backend.sample()
                rtt.append(time.perf_counter() - t)
            out['sample_rate_hz'] = len(rtt) / seconds
            out['sample_rtt_p50_ms'], out['sample_rtt_p99_ms'] = _percentiles(rtt)

            period = 1e-3
            ticks = int(seconds / period)
            lateness = []
            t0 = time.perf_counter()
            for k in range(ticks):
                start = t0 + k * period
                now = time.perf_counter()
                if now < start:
                    time.sleep(max(start - now - 3e-4, 0.0))
                    while time.perf_counter() < start:
                        pass
                backend.sample()
                lateness.append(time.perf_counter() - (start + period))
            late = np.asarray(lateness)
            out['paced_1khz_rate_hz'] = ticks / (time.perf_counter() - t0)
            out['paced_1khz_late_pct'] = 100.0 * float(np.mean(late > 0.0))
            out['paced_1khz_late_2tick_pct'] = 100.0 * float(np.mean(late > period))

            applied = []
            measured = []
            levels = [0.1, 0.3]
            for k in range(int(200 * seconds)):
                command = np.zeros(n)
                command[0] = levels[k % 2]
                t = time.perf_counter()
                backend.set_currents(command)
                applied.append(time.perf_counter() - t)
                while abs(backend.sample().current[0] - command[0]) > 2e-3:
                    pass
                measured.append(time.perf_counter() - t)
            out['command_to_applied_p50_ms'], out['command_to_applied_p99_ms'] = \
                _percentiles(applied)
            out['command_to_measured_p50_ms'], out['command_to_measured_p99_ms'] = \
                _percentiles(measured)
            c = backend.counters
            out['retransmits'] = c['retransmits']
            out['stale'] = c['stale']
            backend.close()
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--robot', default='goergen_3wire')
    parser.add_argument('--seconds', type=float, default=3.0,
                        help='duration of each measurement [s] (default %(default)s)')
    parser.add_argument('--json', action='store_true', help='print the figures as JSON')
    args = parser.parse_args(argv)
    if not 0.2 <= args.seconds <= 60.0:
        parser.error(f'--seconds must be in [0.2, 60], got {args.seconds!r}')
    figures = run(args.robot, args.seconds)
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    print(f'serial link over a pty, {args.robot} ({figures["channels"]} channels)')
    print(f'  back-to-back SAMPLE: {figures["sample_rate_hz"]:.0f} Hz, round trip p50 '
          f'{figures["sample_rtt_p50_ms"]:.3f} ms, p99 {figures["sample_rtt_p99_ms"]:.3f} ms')
    print(f'  paced 1 kHz loop: {figures["paced_1khz_rate_hz"]:.0f} Hz achieved; sample done '
          f'after its 1 ms slot in {figures["paced_1khz_late_pct"]:.1f} % of ticks, more than '
          f'one slot late in {figures["paced_1khz_late_2tick_pct"]:.1f} %')
    print(f'  command-to-applied (SET_ACK): p50 {figures["command_to_applied_p50_ms"]:.3f} ms, '
          f'p99 {figures["command_to_applied_p99_ms"]:.3f} ms')
    print(f'  command-to-measured: p50 {figures["command_to_measured_p50_ms"]:.3f} ms, '
          f'p99 {figures["command_to_measured_p99_ms"]:.3f} ms')
    print(f'  link: {figures["retransmits"]} retransmits, {figures["stale"]} stale replies')
    return 0


if __name__ == '__main__':
    sys.exit(main())
