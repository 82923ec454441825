"""An emulated I2C bus with the method signatures of :class:`smbus2.SMBus`.

Code written for ``smbus2.SMBus('/dev/i2c-1')`` runs unchanged against this bus; it sees the
same byte order (an SMBus word is sent and assembled low byte first), the same limits (32-byte
blocks) and the same errors as Linux ``i2c-dev``: an address nobody acknowledges raises
:class:`OSError` with ``errno`` EREMOTEIO (what the Raspberry Pi's controller reports; pass
``nack_errno=errno.ENXIO`` for controllers that report that).

Fault injection for reliability tests: :meth:`EmulatedBus.set_nack` makes one address stop
acknowledging (a dead or unplugged chip); :meth:`EmulatedBus.set_stuck` makes every transfer
fail with EBUSY or ETIMEDOUT (SDA held low, a hung controller).

:class:`BusClock` is a simulated clock that advances with the bits clocked on the bus (and
with explicit waits), so a rig following it lets tests run a driver loop in simulated time
with every register access at the moment a real bus would make it.
"""

from __future__ import annotations

import ctypes
import errno
import os
import threading
from typing import Callable, Iterable, Sequence

from .device import I2cDevice
from .errors import I2cConfigError

I2C_M_RD = 0x0001
GENERAL_CALL = 0x00
MAX_BLOCK = 32


def _oserror(code: int, detail: str) -> OSError:
    return OSError(code, f'{os.strerror(code)}: {detail}')


class EmulatedBus:
    """An I2C bus segment carrying emulated devices.

    Parameters
    ----------
    devices : iterable of I2cDevice
        Devices to attach (their ``address`` attributes must be distinct).
    before_transfer : callable, optional
        Called (with the bus lock held) before every transfer; a real-time rig passes its
        ``sync`` here so that chips see the time of the access.
    nack_errno : int
        ``errno`` of a NACK (EREMOTEIO or ENXIO).
    lock : threading.RLock, optional
        Lock shared with whatever else touches the devices (the physics thread).
    """

    def __init__(self, devices: Iterable[I2cDevice] = (), *,
                 before_transfer: Callable[[], None] | None = None,
                 nack_errno: int = errno.EREMOTEIO,
                 lock: threading.RLock | None = None):
        if nack_errno not in (errno.EREMOTEIO, errno.ENXIO):
            raise I2cConfigError(f'nack_errno must be EREMOTEIO or ENXIO, got {nack_errno!r}')
        self.devices: dict[int, I2cDevice] = {}
        for device in devices:
            self.attach(device)
        self.before_transfer = before_transfer
        self.nack_errno = nack_errno
        self.lock = lock if lock is not None else threading.RLock()
        self.transfers = 0            # transfers attempted (for diagnostics and benchmarks)
        self.bytes_on_wire = 0        # bytes clocked incl. address bytes (9 bits each)
        self.closed = False
        self._nacked: set[int] = set()
        self._stuck: int | None = None

    # topology and faults --------------------------------------------------------------------
    def attach(self, device: I2cDevice) -> None:
        """Connect ``device`` at its address."""
        if device.address in self.devices:
            raise I2cConfigError(f'two devices at address 0x{device.address:02x}')
        self.devices[device.address] = device

    def set_nack(self, address: int, nack: bool = True) -> None:
        """Make ``address`` stop (or resume) acknowledging, as a dead chip would."""
        if nack:
            self._nacked.add(address)
        else:
            self._nacked.discard(address)

    def set_stuck(self, code: int | None = errno.ETIMEDOUT) -> None:
        """Make every transfer fail with ``errno`` ``code`` (EBUSY, ETIMEDOUT); None clears."""
        if code is not None and code not in (errno.EBUSY, errno.ETIMEDOUT, errno.EIO):
            raise I2cConfigError(f'stuck-bus errno must be EBUSY, ETIMEDOUT or EIO, got {code!r}')
        self._stuck = code

    # transfers ------------------------------------------------------------------------------
    def _begin(self, address: int) -> I2cDevice | None:
        if self.closed:
            raise _oserror(errno.EBADF, 'bus is closed')
        if not 0 <= address <= 0x7F:
            raise _oserror(errno.EINVAL, f'address {address!r} is not a 7-bit address')
        if self.before_transfer is not None:
            self.before_transfer()
        self.transfers += 1
        self.bytes_on_wire += 1
        if self._stuck is not None:
            raise _oserror(self._stuck, f'bus stuck (transfer to 0x{address:02x})')
        if address == GENERAL_CALL:
            return None
        device = self.devices.get(address)
        if device is None or address in self._nacked:
            raise _oserror(self.nack_errno, f'no acknowledge from 0x{address:02x}')
        return device

    def _write(self, address: int, data: bytes) -> None:
        device = self._begin(address)
        self.bytes_on_wire += len(data)
        if device is None:
            acked = [d.general_call(data) for d in self.devices.values()
                     if d.address not in self._nacked]
            if not any(acked):
                raise _oserror(self.nack_errno, 'general call not acknowledged')
            return
        device.write(data)

    def _read(self, address: int, length: int, command: bytes | None = None) -> bytes:
        device = self._begin(address)
        if device is None:
            raise _oserror(errno.EINVAL, 'cannot read from the general-call address')
        if command is not None:
            device.write(command)
            self.bytes_on_wire += len(command) + 1      # command, then repeated-start address
        self.bytes_on_wire += length
        return device.read(length)

    # smbus2.SMBus API ------------------------------------------------------------------------
    def read_byte(self, i2c_addr: int, force: bool | None = None) -> int:
        """Receive one byte (no command)."""
        with self.lock:
            return self._read(i2c_addr, 1)[0]

    def write_byte(self, i2c_addr: int, value: int, force: bool | None = None) -> None:
        """Send one byte (for address 0x00, a general call)."""
        with self.lock:
            self._write(i2c_addr, bytes((value & 0xFF,)))

    def read_byte_data(self, i2c_addr: int, register: int, force: bool | None = None) -> int:
        """Write ``register``, then read one byte."""
        with self.lock:
            return self._read(i2c_addr, 1, bytes((register & 0xFF,)))[0]

    def write_byte_data(self, i2c_addr: int, register: int, value: int,
                        force: bool | None = None) -> None:
        """Write ``register`` and one byte."""
        with self.lock:
            self._write(i2c_addr, bytes((register & 0xFF, value & 0xFF)))

    def read_word_data(self, i2c_addr: int, register: int, force: bool | None = None) -> int:
        """Write ``register``, read two bytes; the first byte read is the LOW byte (SMBus)."""
        with self.lock:
            data = self._read(i2c_addr, 2, bytes((register & 0xFF,)))
        return data[0] | (data[1] << 8)

    def write_word_data(self, i2c_addr: int, register: int, value: int,
                        force: bool | None = None) -> None:
        """Write ``register``, then ``value``'s LOW byte first (SMBus)."""
        with self.lock:
            self._write(i2c_addr, bytes((register & 0xFF, value & 0xFF, (value >> 8) & 0xFF)))

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int,
                            force: bool | None = None) -> list[int]:
        """Write ``register``, then read ``length`` (<= 32) bytes."""
        if length > MAX_BLOCK:
            raise ValueError(f'Desired block length over {MAX_BLOCK} bytes')
        with self.lock:
            return list(self._read(i2c_addr, length, bytes((register & 0xFF,))))

    def write_i2c_block_data(self, i2c_addr: int, register: int, data: Sequence[int],
                             force: bool | None = None) -> None:
        """Write ``register`` followed by ``data`` (<= 32 bytes)."""
        if len(data) > MAX_BLOCK:
            raise ValueError(f'Data length cannot exceed {MAX_BLOCK} bytes')
        with self.lock:
            self._write(i2c_addr, bytes([register & 0xFF, *[b & 0xFF for b in data]]))

    def i2c_rdwr(self, *i2c_msgs) -> None:
        """Combined transfer of :class:`smbus2.i2c_msg` messages; reads fill their buffers."""
        with self.lock:
            for msg in i2c_msgs:
                if msg.flags & I2C_M_RD:
                    data = self._read(msg.addr, msg.len)
                    ctypes.memmove(msg.buf, data, msg.len)
                else:
                    self._write(msg.addr, bytes(msg.buf[:msg.len]))

    def open(self, bus: int | str | None = None) -> None:
        """(Re)open the bus after :meth:`close` (``bus`` is ignored; smbus2 signature)."""
        self.closed = False

    def close(self) -> None:
        """Release the bus (further transfers raise EBADF)."""
        self.closed = True

    def __enter__(self) -> 'EmulatedBus':
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class BusClock:
    """Simulated time [s]: the bits clocked on ``bus`` at ``bitrate`` plus the time waited.

    A byte takes 9 bit times (8 data bits and the acknowledge); START, STOP and clock
    stretching are not counted. Pass it to :meth:`I2cRig.start` to run in simulated time.

    Parameters
    ----------
    bus : EmulatedBus
        The bus whose ``bytes_on_wire`` is counted.
    bitrate : float
        SCL frequency [Hz] (400 kHz fast mode by default).
    """

    def __init__(self, bus: EmulatedBus, bitrate: float = 400e3):
        if not (bitrate > 0.0 and bitrate < float('inf')):
            raise I2cConfigError(f'bitrate must be a finite number > 0 Hz, got {bitrate!r}')
        self.bus = bus
        self.bitrate = float(bitrate)
        self._origin_bytes = bus.bytes_on_wire
        self.waited = 0.0            # s, total of :meth:`wait`

    def __call__(self) -> float:
        """The present simulated time [s]."""
        return self.waited + 9.0 * (self.bus.bytes_on_wire - self._origin_bytes) / self.bitrate

    def wait(self, seconds: float) -> None:
        """Let ``seconds`` [s] pass with the bus idle."""
        if not (seconds >= 0.0 and seconds < float('inf')):
            raise ValueError(f'seconds must be finite and >= 0, got {seconds!r}')
        self.waited += seconds
