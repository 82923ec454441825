"""Figures of the I2C backend on the emulated bus (prints a table; no assertions).

    python benchmarks/i2c_backend.py [--seconds 2]

For each shipped robot and monitor chip: bytes and transfers per ``sample()`` and the time they
would take on a real 400 kHz bus (9 bits per byte plus START/STOP), the wall time of
``sample()`` against the emulators, the CPU share of the real-time physics thread, and the
current and resistance errors against the physics' truth across the current range.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from sma_driver.backends.i2c import I2cBackend
from sma_description import SHIPPED_ROBOTS, load_robot

BUS_HZ = 400e3


def bus_time(n_bytes: int, n_transfers: int) -> float:
    """Seconds on a real bus: 9 bits a byte, ~2 bit times for START/STOP (and Sr) a transfer."""
    return (9 * n_bytes + 4 * n_transfers) / BUS_HZ


def figures(robot: str, monitor: str, seconds: float) -> dict[str, float]:
    description = load_robot(robot)
    n = len(description.wires)
    max_i = np.array([w.max_current for w in description.wires])
    backend = I2cBackend(description, bus='emulated', monitor=monitor, seed=1)
    backend.open()
    try:
        bus = backend.rig.bus
        # real-time mode: sample latency and the physics thread's CPU share
        backend.set_currents(0.1 * max_i)
        b0, t0 = bus.bytes_on_wire, bus.transfers
        backend.sample()
        per_sample_bytes, per_sample_transfers = bus.bytes_on_wire - b0, bus.transfers - t0
        b0, t0 = bus.bytes_on_wire, bus.transfers
        backend.set_currents(0.2 * max_i)
        cmd_bytes, cmd_transfers = bus.bytes_on_wire - b0, bus.transfers - t0
        latencies = []
        cpu0, wall0 = time.process_time(), time.monotonic()
        while time.monotonic() - wall0 < seconds:
            s = time.perf_counter()
            backend.sample()
            latencies.append(time.perf_counter() - s)
            time.sleep(0.01)
        cpu_share = (time.process_time() - cpu0) / (time.monotonic() - wall0)
        # manual mode: accuracy across the current range
        backend.rig.stop()
        i_err, r_err = [], []
        for fraction in np.linspace(0.05, 1.0, 20):
            cmd = fraction * max_i
            backend.set_currents(cmd)
            backend.rig.advance(0.02)
            sample = backend.sample()
            realised = np.rint(cmd / backend.current_step) * backend.current_step
            i_err.append(np.max(np.abs(sample.current - realised)))
            truth = backend.rig.truth().resistance
            r_err.append(np.max(np.abs(sample.resistance / truth - 1.0)))
            backend.set_currents(np.zeros(n))
            backend.rig.advance(0.5)                  # let the wires cool between points
        latencies.sort()
        return {
            'bytes': per_sample_bytes, 'transfers': per_sample_transfers,
            'bus_ms': 1e3 * bus_time(per_sample_bytes, per_sample_transfers),
            'cmd_bus_ms': 1e3 * bus_time(cmd_bytes, cmd_transfers),
            'p50_ms': 1e3 * statistics.median(latencies),
            'p99_ms': 1e3 * latencies[int(0.99 * (len(latencies) - 1))],
            'cpu': cpu_share, 'i_err_ua': 1e6 * max(i_err),
            'i_lsb_ua': 1e6 * backend.setup.current_lsb, 'r_err_pct': 100 * max(r_err),
        }
    finally:
        backend.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=2.0,
                        help='real-time sampling duration per case [s] (default 2)')
    args = parser.parse_args(argv)
    if not args.seconds > 0:
        parser.error(f'--seconds must be > 0, got {args.seconds!r}')
    print(f'{"robot":15} {"chip":7} {"B/smp":>5} {"xfer":>4} {"bus ms":>6} {"cmd ms":>6} '
          f'{"p50 ms":>6} {"p99 ms":>6} {"CPU":>5} {"|dI| uA":>7} {"I_LSB":>5} {"|dR/R| %":>8}')
    for robot in SHIPPED_ROBOTS:
        for monitor in ('ina226', 'ina219'):
            f = figures(robot, monitor, args.seconds)
            print(f'{robot:15} {monitor:7} {f["bytes"]:5d} {f["transfers"]:4d} '
                  f'{f["bus_ms"]:6.2f} {f["cmd_bus_ms"]:6.2f} {f["p50_ms"]:6.2f} '
                  f'{f["p99_ms"]:6.2f} {f["cpu"]:5.0%} {f["i_err_ua"]:7.0f} '
                  f'{f["i_lsb_ua"]:5.0f} {f["r_err_pct"]:8.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
