"""``current_command`` read from its serialized bytes (std_msgs/Float64MultiArray, CDR).

The driver takes its commands raw: converting a message to Python costs rclpy one Python float
per value, so one command of 10 million values stalled the tick for 0.4 s before its length
could be checked. :func:`command_values` finds the ``data`` sequence in the bytes and returns a
view of it, so the length is known in O(1) and nothing is copied or converted before it is.

Layout (XCDR1, little endian; alignment counted from the end of the 4-byte encapsulation
header): ``layout.dim`` (uint32 count, then per dimension a string label -- uint32 length with
the NUL, the bytes -- padded to 4, uint32 size, uint32 stride), ``layout.data_offset``
(uint32), ``data`` (uint32 count, padding to 8, count float64).

Pure: no rclpy.
"""

from __future__ import annotations

import struct

import numpy as np
from numpy.typing import NDArray

_LITTLE_ENDIAN = (b'\x00\x01', b'\x00\x03')    # CDR_LE, PL_CDR_LE encapsulation ids
_U32 = struct.Struct('<I')
_HEADER = 4


def _align(pos: int, n: int) -> int:
    return (pos + n - 1) // n * n


def command_values(raw: bytes) -> NDArray[np.float64]:
    """The ``data`` of a serialized Float64MultiArray, a read-only float64 view of ``raw``.

    Raises
    ------
    ValueError
        If the bytes are not little-endian CDR or end before the sequence they announce.
    """
    if raw[:2] not in _LITTLE_ENDIAN:
        raise ValueError(f'not little-endian CDR (encapsulation {bytes(raw[:2]).hex()})')
    body = memoryview(raw)[_HEADER:]
    size = len(body)

    def u32(pos: int) -> int:
        if pos + 4 > size:
            raise ValueError(f'message ends at byte {size} inside a length field')
        return _U32.unpack_from(body, pos)[0]

    ndim, pos = u32(0), 4
    if ndim * 12 > size:
        raise ValueError(f'{ndim} layout dimensions do not fit in {size} bytes')
    for _ in range(ndim):
        pos = _align(pos + 4 + u32(pos), 4) + 8        # label, size, stride
    pos += 4                                           # data_offset
    count = u32(pos)
    if count == 0:                                     # no padding follows an empty sequence
        return np.empty(0)
    pos = _align(pos + 4, 8)
    if pos + 8 * count > size:
        raise ValueError(f'data announces {count} values, the message holds '
                         f'{max(size - pos, 0) // 8}')
    return np.frombuffer(body, dtype='<f8', count=count, offset=pos)
