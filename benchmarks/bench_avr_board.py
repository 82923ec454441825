"""Benchmark of the firmware image in simavr: SAMPLE round trip at 1 Mbit/s and sample rate.

Runs the harness ``firmware/build/board_sim`` with the 328P image (3 channels) and the 2560
image (6 and 12 channels) behind fixed 6 Ω wires (this script answers the harness's physics
steps itself, so any channel count works), greets the board and sends SAMPLE requests back to
back over the pty for ``--seconds``. Prints figures; asserts nothing.

Usage: ``python benchmarks/bench_avr_board.py [--seconds S] [--as-fast-as-possible]``

Figures per build and channel count
-----------------------------------
* board time per back-to-back SAMPLE exchange (from the replies' ``time_us``; it includes
  this host's own reaction time) [ms, Hz], and the bytes' share at 10 bits a byte;
* the firmware's turnaround: the request's last byte in to the reply's last byte out, in
  board time (the harness measures it; simavr sends 11 bits a byte), p50/p99 [µs];
* wall-clock round trip p50/p99 [ms] and rate [Hz] here, with simavr's speed (board seconds
  per wall second): simavr runs at a fraction of real time on a loaded machine, and the
  harness never lets board time run ahead of the wall clock.
"""

from __future__ import annotations

import argparse
import os
import select
import struct
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import serial
from sma_hardware_interface import board_protocol as bp
from sma_sim_hw.avr_board import eeprom_block, image_path, wiring_for

OHMS = 6.0


def _physics(fd_in: int, fd_out: int, n: int) -> None:
    """Answer every physics step with fixed resistances until the harness ends."""
    reply = struct.pack(f'<{n}d', *([OHMS] * n))
    os.write(fd_out, reply)
    size = 8 * (n + 1)
    while True:
        data = b''
        while len(data) < size:
            part = os.read(fd_in, size - len(data))
            if not part:
                return
            data += part
        try:
            os.write(fd_out, reply)
        except BrokenPipeError:
            return


def _exchange(port: serial.Serial, parser: bp.FrameParser, frame: bytes,
              timeout: float = 0.5) -> bp.Message | None:
    port.write(frame)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        select.select([port.fileno()], [], [], 0.01)
        for item in parser.feed(port.read(port.in_waiting or 1)):
            if isinstance(item, bp.Frame):
                return bp.decode_message(item)
    return None


def run(mcu: str, n: int, seconds: float, fast: bool) -> dict:
    image = image_path(mcu)
    harness = image.parent / 'board_sim'
    wiring = wiring_for([0.6] * n, [OHMS] * n, n)
    tmp = Path(tempfile.mkdtemp(prefix='bench_avr_'))
    link = tmp / 'board'
    h_read, our_write = os.pipe()
    our_read, h_write = os.pipe()
    cmd = [str(harness), '--elf', str(image), '--mcu', mcu, '--link', str(link),
           '--channels', str(n), '--eeprom', eeprom_block(wiring).hex(),
           '--supply', repr(wiring.supply), '--current-fs', repr(wiring.current_fs),
           '--voltage-fs', repr(wiring.voltage_fs), '--physics-fds', f'{h_read},{h_write}',
           '--name', f'bench {mcu} {n}ch'] + (['--as-fast-as-possible'] if fast else [])
    proc = subprocess.Popen(cmd, pass_fds=(h_read, h_write), stderr=subprocess.PIPE, text=True)
    os.close(h_read)
    os.close(h_write)
    feeder = threading.Thread(target=_physics, args=(our_read, our_write, n), daemon=True)
    feeder.start()
    try:
        deadline = time.monotonic() + 10.0
        while not link.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        port = serial.Serial(str(link), timeout=0)
        parser = bp.FrameParser()
        seq = 0
        while _exchange(port, parser, bp.frame_message(bp.Hello(1, 1000), seq)) is None:
            seq = bp.next_seq(seq)
        _exchange(port, parser, bp.frame_message(bp.SetCurrents((0.1,) * n), 1))
        rtts, board_t = [], []
        wall0 = time.monotonic()
        board0 = None
        seq = 2
        while time.monotonic() - wall0 < seconds:
            t0 = time.perf_counter()
            reply = _exchange(port, parser, bp.frame_message(bp.SampleRequest(), seq))
            seq = bp.next_seq(seq)
            if not isinstance(reply, bp.SampleReply):
                continue
            rtts.append(time.perf_counter() - t0)
            board_t.append(reply.time)
            board0 = reply.time if board0 is None else board0
        wall = time.monotonic() - wall0
        port.close()
    finally:
        proc.terminate()
        log = proc.communicate(timeout=10)[1]
        os.close(our_write)
        os.close(our_read)
    per = np.diff(board_t)
    wire_bytes = len(bp.frame_message(bp.SampleRequest(), 2)) + len(
        bp.frame_message(bp.SampleReply(0.0, bp.BoardFlags.NONE,
                                        (bp.ChannelReading(0.1, 0.6, 6.0),) * n), 2))
    r = np.asarray(rtts) * 1e3
    turn = [line.split(': ', 1)[1] for line in log.splitlines() if 'request end' in line]
    return {'turnaround': turn[0] if turn else 'not measured',
            'mcu': mcu, 'channels': n, 'samples': len(rtts),
            'board_ms': float(np.median(per)) * 1e3, 'board_hz': 1.0 / float(np.median(per)),
            'wire_ms': wire_bytes * 10 / 1e6 * 1e3,
            'wall_p50': float(np.percentile(r, 50)), 'wall_p99': float(np.percentile(r, 99)),
            'wall_hz': len(rtts) / wall, 'speed': (board_t[-1] - board_t[0]) / wall}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--seconds', type=float, default=3.0, help='per configuration [s]')
    p.add_argument('--as-fast-as-possible', action='store_true',
                   help='let board time run ahead of the wall clock')
    args = p.parse_args()
    print(f'load average {os.getloadavg()[0]:.1f}')
    for mcu, n in (('atmega328p', 3), ('atmega2560', 6), ('atmega2560', 12)):
        r = run(mcu, n, args.seconds, args.as_fast_as_possible)
        print(f"{r['mcu']} {r['channels']:2d} ch: board time {r['board_ms']:.3f} ms per SAMPLE "
              f"exchange ({r['board_hz']:.0f} Hz; bytes on the wire {r['wire_ms']:.3f} ms) | "
              f"wall p50 {r['wall_p50']:.2f} ms, p99 {r['wall_p99']:.2f} ms, "
              f"{r['wall_hz']:.0f} Hz, simavr at {r['speed']:.2f} x real time, "
              f"{r['samples']} samples\n    firmware {r['turnaround']}")


if __name__ == '__main__':
    main()
