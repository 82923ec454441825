"""sma_sim_hw.avr_board without the image: the board's EEPROM block, its Intel HEX, the CLI."""

from __future__ import annotations

import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from sma_hardware_interface import board_protocol as bp
from sma_sim_hw.avr_board import eeprom_block, intel_hex, main, wiring_for

pytestmark = pytest.mark.timeout(60)


def test_reference_wiring_for_goergen_and_the_fish() -> None:
    goergen = wiring_for([0.6] * 3, [6.85] * 3, 3)
    # 1.3 * 0.6 A * 6.85 Ω + 0.5 V = 5.8 V: the 9 V supply; 1.15 * 4.1 V: the 5 V scale
    assert (goergen.supply, goergen.voltage_fs, goergen.current_fs) == (9.0, 5.0, 1.0)
    # one conversion corrects 0.3 of the error: ki = 0.3 * 2^24 * R / (V * 1e4)
    assert goergen.ki == (round(0.3 * 2 ** 24 * 6.85 / 9e4),) * 3
    fish = wiring_for([0.6] * 6, [12.5] * 6, 6)                    # 10.25 V: 12 V, 10 V scale
    assert (fish.supply, fish.voltage_fs) == (12.0, 10.0)
    assert wiring_for([1.0], [4.0], 1).current_fs == 2.5          # 1 A is above 0.9 A
    with pytest.raises(ValueError, match='outside'):
        wiring_for([2.5], [4.0], 1)                              # above the 2 A rating


def test_eeprom_block_layout_and_crc() -> None:
    w = wiring_for([0.6, 0.3], [6.0, 6.0], 1, watchdog_ms=150)
    block = eeprom_block(w)
    assert len(block) == 14 + 4 * 2
    magic, layout, n, max_on, _, wd, cfs, vfs = struct.unpack_from('<2sBBBBHHH', block)
    assert (magic, layout, n, max_on, wd, cfs, vfs) == (b'SM', 1, 2, 1, 150, 10000, 5000)
    assert struct.unpack_from('<HHHH', block, 12) == (6000, w.ki[0], 3000, w.ki[1])
    assert struct.unpack_from('<H', block, len(block) - 2)[0] == bp.crc16(block[:-2])


@pytest.mark.skipif(shutil.which('avr-objcopy') is None, reason='binutils-avr not installed')
def test_intel_hex_reads_back_with_avr_objcopy(tmp_path: Path) -> None:
    data = bytes(range(40))
    (tmp_path / 'x.eep').write_text(intel_hex(data))
    subprocess.run(['avr-objcopy', '-I', 'ihex', '-O', 'binary', str(tmp_path / 'x.eep'),
                    str(tmp_path / 'x.bin')], check=True, timeout=30)
    assert (tmp_path / 'x.bin').read_bytes() == data


@pytest.mark.parametrize('argv, message', [
    (['--fault', 'garbage:0.1'], 'not one the image board models'),
    (['--fault', 'disconnect:1'], 'expected disconnect:AT_S:FOR_S'),
    (['--watchdog-ms', '5'], '--watchdog-ms must be in'),
    (['--current-limit', '3'], '--current-limit must be in'),
    (['--link', '/tmp/x'], '--firmware and --link are required'),
    (['--firmware', '/nonexistent/board-328p.elf', '--link', '/tmp/x'], 'no image at'),
], ids=['link-fault', 'bad-disconnect', 'watchdog', 'limit', 'no-firmware', 'missing-image'])
def test_bad_arguments_exit_2_naming_the_option(argv, message, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and message in capsys.readouterr().err


def test_help_and_write_eeprom(tmp_path: Path) -> None:
    out = subprocess.run([sys.executable, '-m', 'sma_sim_hw.avr_board', '--help'],
                         capture_output=True, text=True, timeout=30)
    assert out.returncode == 0 and '--firmware' in out.stdout and 'simavr' in out.stdout
    assert main(['--robot', 'goergen_3wire', '--write-eeprom', str(tmp_path / 'g.eep')]) == 0
    lines = (tmp_path / 'g.eep').read_text().splitlines()
    assert lines[0].startswith(':10000000534D0103') and lines[-1] == ':00000001FF'
