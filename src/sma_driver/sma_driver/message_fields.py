"""Fields of the driver's reusable messages, written in place (no rclpy).

The driver publishes ``wire_states`` at its tick rate (up to 1 kHz) and the simulator's ground
truth beside it from one message object each: these helpers overwrite a message's float arrays
and stamps without allocating per message.
"""

from __future__ import annotations

import array
from typing import Any

import numpy as np


def float_field(msg: Any, field: str, n: int) -> np.ndarray:
    """Give ``msg.<field>`` (a float64[] field) ``n`` zeros; return a writable numpy view of it.

    The view is taken of the ``array('d')`` the message stores (its setter may copy), so
    writing through it updates the field in place, with no allocation per message.
    """
    setattr(msg, field, array.array('d', bytes(8 * n)))
    return np.frombuffer(getattr(msg, field), dtype=np.float64)


def set_stamp(stamp: Any, nanoseconds: int) -> None:
    """Write ``nanoseconds`` [ns] into a builtin_interfaces/Time in place."""
    stamp.sec, stamp.nanosec = divmod(nanoseconds, 1_000_000_000)


def copy_stamp(stamp: Any, source: Any) -> None:
    """Copy the builtin_interfaces/Time ``source`` into ``stamp`` in place."""
    stamp.sec, stamp.nanosec = source.sec, source.nanosec
