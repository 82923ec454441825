"""The firmware's portable modules (protocol, regulator, configuration) as host unit tests.

``firmware/test/test_firmware.c`` is built with the host gcc and run on the protocol vectors in
``vectors/`` (the files the codec tests read); the AVR images are built warning-free and must
fit their parts.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
from sma_sim_hw.avr_board import firmware_dir

VECTORS = Path(__file__).with_name('vectors')
FIRMWARE = firmware_dir()
pytestmark = pytest.mark.timeout(180)

# flash and RAM of the parts [bytes]; RAM keeps 512 bytes for the stack (deepest call chain:
# a STATUS reply built on the stack inside the main loop, under the ADC interrupt)
PARTS = {'board-2560.elf': ('atmega2560', 262144, 8192),
         'board-328p.elf': ('atmega328p', 32768, 2048)}
STACK = 512


def _make(*targets: str) -> subprocess.CompletedProcess:
    return subprocess.run(['make', '-C', str(FIRMWARE), '--no-print-directory', *targets],
                          capture_output=True, text=True, timeout=150)


def test_host_unit_tests_pass_on_the_shared_vectors() -> None:
    built = _make('build/test_firmware')
    assert built.returncode == 0, built.stdout + built.stderr
    run = subprocess.run([str(FIRMWARE / 'build' / 'test_firmware'), str(VECTORS)],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    out = run.stdout
    for group in ('crc against the bitwise reference', 'codec vectors', 'board session',
                  'relay topology, limits, watchdog', 'regulator', 'config'):
        assert f'ok {group}' in out, out
    checks = re.search(r'(\d+) checks, (\d+) failures', out)
    assert checks and int(checks.group(2)) == 0 and int(checks.group(1)) >= 180, out
    session = re.search(r'ok board session: (\d+) exchanges', out)
    lines = [x for x in (VECTORS / 'board_session.txt').read_text().splitlines()
             if x.startswith('at ')]
    assert session and int(session.group(1)) == len(lines), out


@pytest.mark.skipif(shutil.which('avr-gcc') is None,
                    reason='avr-gcc is not installed (make setup installs gcc-avr as root)')
def test_images_build_warning_free_and_fit_their_parts() -> None:
    built = _make('images')
    assert built.returncode == 0, built.stdout + built.stderr
    assert 'warning' not in built.stdout + built.stderr
    for name, (mcu, flash, ram) in PARTS.items():
        size = subprocess.run(['avr-size', '-A', str(FIRMWARE / 'build' / name)],
                              capture_output=True, text=True, timeout=30, check=True).stdout
        sections = {m.group(1): int(m.group(2))
                    for m in re.finditer(r'^\.(\w+)\s+(\d+)', size, re.M)}
        program = sections['text'] + sections.get('data', 0)
        data = sections.get('data', 0) + sections.get('bss', 0)
        assert program < flash, (name, program)
        assert data + STACK < ram, (name, data)
