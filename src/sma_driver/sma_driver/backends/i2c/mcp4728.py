"""The MCP4728 quad DAC of the I2C backend: reference, codes, the multi-write bytes of one
channel, the 24-byte read-back and the chip's bring-up (:func:`configure_dac`: outputs and
EEPROM at zero, so a power cycle starts every source at 0 A)."""

from __future__ import annotations

import time
from typing import Any, Callable

MCP4728_VREF = 2.048                                   # V, internal reference
DAC_FULL_CODE = 4095


def dac_bytes(channel: int, code: int, gain: int, pd: int = 0) -> list[int]:
    """Multi-write bytes (UDAC = 0) giving DAC ``channel`` (0-3) ``code`` at ``gain`` (1|2);
    ``pd`` 1 powers the output down (1 kΩ to ground)."""
    return [0x40 | channel << 1,
            0x80 | pd << 5 | (gain - 1) << 4 | (code >> 8) & 0xF,
            code & 0xFF]


def read_dac(bus: Any, address: int) -> bytes:
    """The 24 bytes the MCP4728 at ``address`` answers a read with (4 x register + EEPROM)."""
    from smbus2 import i2c_msg

    msg = i2c_msg.read(address, 24)
    bus.i2c_rdwr(msg)
    return bytes(msg.buf[:24])


def configure_dac(bus: Any, address: int, gain: int, write_outputs: Callable[[], None]) -> None:
    """Zero the outputs of the DAC at ``address`` (``write_outputs()``, the backend's write of
    its channels) and make its EEPROM power up at zero.

    Raises
    ------
    OSError
        From the bus (a NACK: the chip does not answer).
    LookupError
        When the chip reports other address bits, or its EEPROM write does not finish.
    """
    write_outputs()
    readback = read_dac(bus, address)
    if readback[0] & 0x07 != address & 0x07:
        raise LookupError(f'MCP4728 at 0x{address:02x} reports address bits '
                          f'{readback[0] & 0x07!r}')
    safe = [0x80 | 0x1 << 5 | (gain - 1) << 4, 0x00]                  # code 0, 1 k to ground
    eeprom = [tuple(readback[6 * c + 4:6 * c + 6]) for c in range(4)]
    if any(e != tuple(safe) for e in eeprom):
        bus.write_i2c_block_data(address, 0x50, safe * 4)            # sequential from A
        deadline = time.monotonic() + 0.2
        while not read_dac(bus, address)[0] & 0x80:                   # RDY/BSY
            if time.monotonic() > deadline:
                raise LookupError(f'MCP4728 at 0x{address:02x} EEPROM write did not finish')
            time.sleep(0.005)
