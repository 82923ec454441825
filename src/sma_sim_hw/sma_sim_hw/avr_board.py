"""The serial board made of the real firmware image: simavr runs the ``.elf``, RobotSim the wires.

Usage::

    python -m sma_sim_hw.avr_board --firmware firmware/build/board-328p.elf \\
        --robot goergen_3wire --link /tmp/sma_board [--seed N] [--watchdog-ms N]
        [--current-limit A] [--fault disconnect:AT_S:FOR_S] [--reset-at S]
        [--supply-volts V] [--as-fast-as-possible]
    python -m sma_sim_hw.avr_board --robot goergen_3wire --write-eeprom goergen.eep

The board is the firmware of ``firmware/`` (protocol: ``src/sma_hardware_interface/PROTOCOL.md``)
running unmodified in simavr, inside the harness ``firmware/build/board_sim`` (C): it puts the
AVR's UART on a pseudo-terminal symlinked at ``--link`` (the path the driver opens, exactly as with
:mod:`sma_sim_hw.virtual_board`), computes each channel's buck-stage current from the PWM duty the
firmware drives, and feeds the AVR's ADC the current-sense and wire-voltage signals. This process
runs the wires' physics (:class:`sma_sim_hw.robot_sim.RobotSim`) one 1 ms step at a time of the
AVR's clock: it receives the step's mean channel currents and returns the wires' resistances. Board
time is the AVR's simulated time; the harness keeps it from running ahead of the wall clock, and
when simavr is slower than real time the board simply runs slower.

The board's configuration (channel count, per-channel limits, relay topology, watchdog period,
sense full scales and regulator gains) is the EEPROM block of ``firmware/src/config.h``, made
for the robot by :func:`wiring_for` / :func:`eeprom_block`; ``--write-eeprom`` writes it as an
Intel HEX file for ``avrdude -U eeprom:w:FILE:i``.
"""

from __future__ import annotations

import argparse
import math
import os
import select
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from sma_hardware_interface import board_protocol as bp

CONFIG_LAYOUT = 1
DEFAULT_WATCHDOG_MS = 200
WATCHDOG_RANGE_MS = (10, 60_000)
PHYSICS_STEP_US = 1000
HW_LIMIT = 2.0                      # A, the reference channel's rating (firmware HW_LIMIT_UNITS)
SUPPLIES = (5.0, 9.0, 12.0, 24.0)   # V, the supply is the smallest that drives the limit
VOLTAGE_SCALES = (5.0, 10.0, 20.0)  # V at the ADC's full scale (difference-amplifier gain)
# V: above it the unity-gain difference amplifier's inputs leave its 5 V rail (common mode
# V_S / 2), so the 5 V scale is not used
UNITY_GAIN_MAX_SUPPLY = 9.0
CURRENT_SCALES = (1.0, 2.5)         # A at the ADC's full scale (shunt x sense-amplifier gain)
REGULATOR_LOOP_GAIN = 0.3           # fraction of the current error corrected per conversion
MCU_CHANNELS = {'atmega2560': 12, 'atmega328p': 3}


@dataclass(frozen=True)
class Wiring:
    """A board built for a robot: what its EEPROM block and the analog front end hold.

    ``limits`` [A] per channel; ``ki`` the regulator gains (duty Q24 per 0.1 mA of error);
    ``supply`` [V]; ``current_fs`` [A] and ``voltage_fs`` [V] at 1024 ADC counts.
    """

    limits: tuple[float, ...]
    max_on: int
    watchdog_ms: int
    supply: float
    current_fs: float
    voltage_fs: float
    ki: tuple[int, ...]


def firmware_dir() -> Path:
    """The workspace's ``firmware/`` (``SMA_FIRMWARE_DIR`` overrides it)."""
    env = os.environ.get('SMA_FIRMWARE_DIR')
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3] / 'firmware'


def image_path(mcu: str) -> Path:
    """The built image for ``mcu`` ('atmega2560' or 'atmega328p') in ``firmware/build/``."""
    return firmware_dir() / 'build' / f"board-{mcu.replace('atmega', '')}.elf"


def board_command(kind: str, link: Path, *args: str) -> list[str]:
    """The command line of a board process on ``link`` with emulator-style ``args``.

    ``kind`` 'emulator' is :mod:`sma_sim_hw.virtual_board`; 'image' is this module with the
    image that fits the robot (the 328P for up to 3 channels, else the 2560); the emulator's
    ``--firmware`` (a firmware id) is dropped for the image, which has its own.

    Raises
    ------
    FileNotFoundError
        If the image is not built (``make firmware``).
    """
    if kind == 'emulator':
        return [sys.executable, '-m', 'sma_sim_hw.virtual_board', '--link', str(link), *args]
    if kind != 'image':
        raise ValueError(f"board kind must be 'emulator' or 'image', got {kind!r}")
    from sma_description import load_robot

    robot = args[args.index('--robot') + 1] if '--robot' in args else 'goergen_3wire'
    mcu = 'atmega328p' if len(load_robot(robot).wires) <= MCU_CHANNELS['atmega328p'] \
        else 'atmega2560'
    image = image_path(mcu)
    if not image.is_file():
        raise FileNotFoundError(f'firmware image {image} not built (make firmware)')
    rest = list(args)
    if '--firmware' in rest:
        at = rest.index('--firmware')
        del rest[at:at + 2]
    return [sys.executable, '-m', 'sma_sim_hw.avr_board', '--firmware', str(image),
            '--link', str(link), *rest]


def _smallest(options: Sequence[float], at_least: float) -> float:
    for value in options:
        if value >= at_least:
            return value
    raise ValueError(f'{at_least:.3g} exceeds the largest option {options[-1]:g}')


def wiring_for(limits: Sequence[float], rest_resistance: Sequence[float], max_on: int,
               watchdog_ms: int = DEFAULT_WATCHDOG_MS) -> Wiring:
    """The reference wiring (firmware/README.md) for wires of ``rest_resistance`` [Ω].

    The supply drives every limit [A] through 1.3 times the rest resistance plus 0.5 V of
    shunt and switch drop; the voltage full scale covers 1.15 times the rest voltage at the
    limit (the 5 V scale only up to a 9 V supply); the regulator gain makes one conversion
    correct REGULATOR_LOOP_GAIN of the error.

    Raises
    ------
    ValueError
        If a limit exceeds the hardware's rating or no supply / scale option fits.
    """
    limits = tuple(float(a) for a in limits)
    ohms = tuple(float(r) for r in rest_resistance)
    if not limits or len(limits) != len(ohms):
        raise ValueError(f'{len(limits)} limits for {len(ohms)} wires')
    for a in limits:
        if not 0.0 < a <= HW_LIMIT:
            raise ValueError(f'channel limit {a!r} A outside (0, {HW_LIMIT}] A')
    if not all(math.isfinite(r) and r > 0.0 for r in ohms):
        raise ValueError(f'rest resistances must be positive and finite, got {ohms!r}')
    supply = _smallest(SUPPLIES, max(1.3 * a * r + 0.5 for a, r in zip(limits, ohms)))
    scales = VOLTAGE_SCALES if supply <= UNITY_GAIN_MAX_SUPPLY else VOLTAGE_SCALES[1:]
    voltage_fs = _smallest(scales, max(1.15 * a * r for a, r in zip(limits, ohms)))
    current_fs = _smallest(CURRENT_SCALES, max(limits) / 0.9)
    ki = tuple(min(max(int(round(REGULATOR_LOOP_GAIN * 2 ** 24 * r / (supply * 1e4))), 1),
                   0xFFFF) for r in ohms)
    return Wiring(limits, int(max_on), int(watchdog_ms), supply, current_fs, voltage_fs, ki)


def eeprom_block(w: Wiring) -> bytes:
    """The configuration block of ``firmware/src/config.h`` for ``w``."""
    head = struct.pack('<2sBBBBHHH', b'SM', CONFIG_LAYOUT, len(w.limits), w.max_on, 0,
                       w.watchdog_ms, int(round(w.current_fs * 1e4)),
                       int(round(w.voltage_fs * 1e3)))
    body = b''.join(struct.pack('<HH', bp.amps_to_units(a), k) for a, k in zip(w.limits, w.ki))
    data = head + body
    return data + struct.pack('<H', bp.crc16(data))


def intel_hex(data: bytes, record: int = 16) -> str:
    """``data`` at address 0 as Intel HEX text (avrdude's ``:i`` format)."""
    lines = []
    for at in range(0, len(data), record):
        chunk = data[at:at + record]
        rec = bytes([len(chunk), at >> 8, at & 0xFF, 0]) + chunk
        lines.append(':' + rec.hex().upper() + f'{(-sum(rec)) & 0xFF:02X}')
    lines.append(':00000001FF')
    return '\n'.join(lines) + '\n'


def mcu_of(elf: Path) -> str:
    """The MCU an image is built for, from its name (board-2560.elf, board-328p.elf)."""
    name = elf.name.lower()
    if '2560' in name:
        return 'atmega2560'
    if '328p' in name:
        return 'atmega328p'
    raise ValueError(f'cannot tell the MCU from {elf.name!r}: pass --mcu')


def _read_exact(fd: int, n: int, stop) -> bytes | None:
    """``n`` bytes from ``fd``, or None at end of file or when ``stop()`` became true."""
    buf = bytearray()
    while len(buf) < n:
        if stop():
            return None
        ready, _, _ = select.select([fd], [], [], 0.1)
        if not ready:
            continue
        part = os.read(fd, n - len(buf))
        if not part:
            return None
        buf += part
    return bytes(buf)


def _resistance(sim) -> np.ndarray:
    r = np.asarray(sim.truth().resistance, dtype=float)
    return np.where(np.isfinite(r) & (r > 0.0), r, np.nan)


TRUTH_EVERY = 10                    # physics steps between truth-log rows (10 ms)


def truth_row(sim) -> str:
    """A truth-log row: board time [s], then per section bending angle [rad] (kappa times
    length) and direction phi [rad], then the largest wire strain [1]."""
    truth = sim.truth()
    fields = [f'{sim.time:.4f}']
    for arc in truth.arcs:
        fields += [f'{arc.kappa * arc.length:.6f}', f'{arc.phi:.6f}']
    fields.append(f'{float(np.max(truth.strain)):.6f}')
    return ','.join(fields)


def serve(sim, n: int, fd_in: int, fd_out: int, stop, truth_log=None) -> int:
    """Step ``sim`` for the harness until it ends or ``stop()``; returns the steps served.

    ``truth_log`` (a text file) gets a :func:`truth_row` every TRUTH_EVERY steps.
    """
    os.write(fd_out, struct.pack(f'<{n}d', *_resistance(sim)))
    size = 8 * (n + 1)
    steps = 0
    dt = PHYSICS_STEP_US * 1e-6
    while True:
        data = _read_exact(fd_in, size, stop)
        if data is None:
            return steps
        values = struct.unpack(f'<{n + 1}d', data)
        sim.step(np.maximum(np.asarray(values[1:]), 0.0), dt)
        steps += 1
        if truth_log is not None and steps % TRUTH_EVERY == 0:
            truth_log.write(truth_row(sim) + '\n')
        try:
            os.write(fd_out, struct.pack(f'<{n}d', *_resistance(sim)))
        except BrokenPipeError:
            return steps


def build_parser() -> argparse.ArgumentParser:
    """Command-line interface."""
    p = argparse.ArgumentParser(
        prog='avr_board',
        description='The serial SMA current-source board as its firmware image in simavr, '
                    "on a pseudo-terminal, with the robot's physics behind it (protocol: "
                    'sma_hardware_interface/PROTOCOL.md; firmware: firmware/README.md).')
    p.add_argument('--firmware', type=Path, default=None,
                   help='the image, e.g. firmware/build/board-328p.elf (build: make firmware)')
    p.add_argument('--robot', default='goergen_3wire',
                   help='shipped robot id or robot description YAML (default %(default)s)')
    p.add_argument('--link', type=Path, default=None,
                   help='path of the symlink to the pty slave (open it with pyserial)')
    p.add_argument('--seed', type=int, default=0, help='seed of the ADC noise')
    p.add_argument('--watchdog-ms', type=int, default=DEFAULT_WATCHDOG_MS,
                   help='watchdog period [ms] until a HELLO sets one (EEPROM; default '
                        '%(default)s)')
    p.add_argument('--current-limit', type=float, default=None, metavar='A',
                   help="per-channel limit [A] in the EEPROM (default: each wire's max_current)")
    p.add_argument('--fault', action='append', default=[], metavar='disconnect:AT_S:FOR_S',
                   help='the USB link and the board power go away at AT_S for FOR_S (board '
                        'time); repeatable')
    p.add_argument('--reset-at', action='append', type=float, default=[], metavar='S',
                   help='reset the MCU at board time S [s] (the link stays); repeatable')
    p.add_argument('--supply-volts', type=float, default=None, metavar='V',
                   help='channel supply [V] (default: the reference wiring for the robot)')
    p.add_argument('--mcu', choices=sorted(MCU_CHANNELS), default=None,
                   help='MCU of the image (default: from its file name)')
    p.add_argument('--harness', type=Path, default=None,
                   help='the simavr harness (default: board_sim next to the image)')
    p.add_argument('--as-fast-as-possible', action='store_true',
                   help='do not hold board time back to the wall clock (benchmarks)')
    p.add_argument('--truth-log', type=Path, default=None, metavar='FILE',
                   help="write the simulator's truth every 10 ms to FILE (CSV: time [s], per "
                        'section bending [rad] and direction [rad], largest wire strain)')
    p.add_argument('--write-eeprom', type=Path, default=None, metavar='FILE',
                   help="write the robot's EEPROM block as Intel HEX to FILE and exit")
    return p


def _parse_disconnect(text: str) -> tuple[float, float]:
    kind, _, rest = text.partition(':')
    try:
        if kind != 'disconnect':
            raise KeyError(kind)
        at, dur = (float(x) for x in rest.split(':'))
        if not (math.isfinite(at) and at >= 0.0 and math.isfinite(dur) and dur > 0.0):
            raise ValueError
    except KeyError:
        raise ValueError(f'fault {kind!r} in {text!r} is not one the image board models: '
                         'only disconnect:AT_S:FOR_S (link faults: sma_sim_hw.virtual_board)'
                         ) from None
    except ValueError:
        raise ValueError(f'bad fault spec {text!r}: expected disconnect:AT_S:FOR_S') from None
    return at, dur


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code (2 on bad arguments)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        disconnects = [_parse_disconnect(f) for f in args.fault]
    except ValueError as exc:
        parser.error(str(exc))
    if not WATCHDOG_RANGE_MS[0] <= args.watchdog_ms <= WATCHDOG_RANGE_MS[1]:
        parser.error(f'--watchdog-ms must be in {WATCHDOG_RANGE_MS}, got {args.watchdog_ms!r}')
    if args.current_limit is not None and not 0.0 < args.current_limit <= HW_LIMIT:
        parser.error(f'--current-limit must be in (0, {HW_LIMIT}] A, got {args.current_limit!r}')
    if any(not (math.isfinite(t) and t >= 0.0) for t in args.reset_at):
        parser.error('--reset-at must be a board time >= 0 s')
    if args.supply_volts is not None and not 0.0 < args.supply_volts <= 60.0:
        parser.error(f'--supply-volts must be in (0, 60] V, got {args.supply_volts!r}')

    from sma_description import load_robot
    from sma_common import StopSignals

    from .robot_sim import RobotSim

    try:
        description = load_robot(args.robot)
    except (ValueError, OSError) as exc:
        parser.error(str(exc))
    n = len(description.wires)
    try:
        physics = RobotSim(description, seed=args.seed)
    except ValueError as exc:
        parser.error(f'robot {args.robot!r}: {exc}')
    limits = [args.current_limit or w.max_current for w in description.wires]
    try:
        wiring = wiring_for(limits, _resistance(physics), description.max_channels_on,
                            args.watchdog_ms)
    except ValueError as exc:
        parser.error(f'robot {args.robot!r}: {exc}')
    block = eeprom_block(wiring)
    if args.write_eeprom is not None:
        args.write_eeprom.write_text(intel_hex(block))
        print(f'avr_board: wrote the {len(block)}-byte EEPROM block for {description.id} '
              f'({n} channels, supply {wiring.supply:g} V) to {args.write_eeprom}')
        return 0
    if args.firmware is None or args.link is None:
        parser.error('--firmware and --link are required (or --write-eeprom)')
    if not args.firmware.is_file():
        parser.error(f'--firmware: no image at {str(args.firmware)!r} (build it: make firmware)')
    try:
        mcu = args.mcu or mcu_of(args.firmware)
    except ValueError as exc:
        parser.error(str(exc))
    if n > MCU_CHANNELS[mcu]:
        parser.error(f'robot {args.robot!r} has {n} channels; the {mcu} board has at most '
                     f'{MCU_CHANNELS[mcu]}')
    harness = args.harness or args.firmware.parent / 'board_sim'
    if not os.access(harness, os.X_OK):
        parser.error(f'--harness: no executable at {str(harness)!r} (build it: make firmware)')
    if not args.link.parent.is_dir():
        parser.error(f'--link directory does not exist: {str(args.link.parent)!r}')
    if args.link.exists() and not args.link.is_symlink():
        parser.error(f'--link exists and is not a symlink: {str(args.link)!r}')

    if args.truth_log is not None and not args.truth_log.parent.is_dir():
        parser.error(f'--truth-log directory does not exist: {str(args.truth_log.parent)!r}')
    label = f'avr_board [{description.id}, {n} channels]'
    harness_read, our_write = os.pipe()         # resistances, to the harness
    our_read, harness_write = os.pipe()         # step times and currents, from it
    cmd = [str(harness), '--elf', str(args.firmware), '--mcu', mcu, '--link', str(args.link),
           '--channels', str(n), '--eeprom', block.hex(), '--name', label,
           '--supply', repr(args.supply_volts or wiring.supply),
           '--current-fs', repr(wiring.current_fs), '--voltage-fs', repr(wiring.voltage_fs),
           '--seed', str(args.seed), '--step-us', str(PHYSICS_STEP_US),
           '--physics-fds', f'{harness_read},{harness_write}']
    for at, dur in disconnects:
        cmd += ['--disconnect', f'{at!r}:{dur!r}']
    for t in args.reset_at:
        cmd += ['--reset-at', repr(t)]
    if args.as_fast_as_possible:
        cmd.append('--as-fast-as-possible')
    stop = StopSignals().install()
    sys.stdout.flush()
    proc = subprocess.Popen(cmd, pass_fds=(harness_read, harness_write), stdout=sys.stdout,
                            stderr=sys.stdout)
    os.close(harness_read)
    os.close(harness_write)
    truth_log = args.truth_log.open('w', buffering=1) if args.truth_log else None
    try:
        steps = serve(physics, n, our_read, our_write, stop.is_set, truth_log)
    except BrokenPipeError:
        steps = 0
    finally:
        os.close(our_write)
        os.close(our_read)
        if truth_log is not None:
            truth_log.close()
    try:
        code = proc.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        code = proc.wait()
    print(f'{label}: stopped after {steps * PHYSICS_STEP_US * 1e-6:.3f} s of physics',
          flush=True)
    if code != 0 and not stop.is_set():
        print(f'{label}: the harness exited with code {code}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
