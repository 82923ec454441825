"""The pseudo-terminal the board emulator serves, reachable through a symlink.

The driver opens the symlink's path with pyserial, as it opens a real board's device; closing
the link removes the symlink, so that the device disappears as an unplugged board's does.
"""

from __future__ import annotations

import errno
import os
import tty
from pathlib import Path


class PtyLink:
    """A pseudo-terminal whose slave is reachable through a symlink at ``path``."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.master: int | None = None
        self.slave: int | None = None
        self.slave_name = ''
        self.dropped_bytes = 0

    @property
    def up(self) -> bool:
        """True while the device exists."""
        return self.master is not None

    def open(self) -> None:
        """Create the pty and (re)place the symlink; raises OSError if ``path`` is not ours."""
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self.master, self.slave = master, slave
        self.slave_name = os.ttyname(slave)
        if self.path.is_symlink():
            self.path.unlink()
        elif self.path.exists():
            self.close()
            raise FileExistsError(errno.EEXIST, 'exists and is not a symlink', str(self.path))
        os.symlink(self.slave_name, self.path)

    def close(self) -> None:
        """Remove the symlink (if it is ours) and close the pty: the device disappears."""
        if self.path.is_symlink() and os.readlink(self.path) == self.slave_name:
            self.path.unlink()
        for fd in (self.master, self.slave):
            if fd is not None:
                os.close(fd)
        self.master = self.slave = None

    def read(self) -> bytes:
        """Whatever the host sent (non-blocking)."""
        if self.master is None:
            return b''
        try:
            return os.read(self.master, 65536)
        except (BlockingIOError, InterruptedError):
            return b''

    def write(self, data: bytes) -> None:
        """Send to the host; bytes that do not fit the pty buffer are dropped and counted."""
        if self.master is None or not data:
            if data:
                self.dropped_bytes += len(data)
            return
        try:
            n = os.write(self.master, data)
        except (BlockingIOError, InterruptedError):
            n = 0
        self.dropped_bytes += len(data) - n
