"""Test and benchmark data: CDR messages serialised by rosbags, independently of rclpy.

rclpy's ``serialize_message`` is not used for test data: with rmw_fastrtps it returns a buffer
8 bytes longer than the message on the wire (for sensor_msgs/JointState), which rosbags rejects
as a size mismatch. Messages the recorder stores are the bytes DDS delivered.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T = TYPESTORE.types


def joint_state(i: int) -> bytes:
    """sensor_msgs/JointState number ``i``: stamp.sec = i, six joints at position i."""
    msg = T['sensor_msgs/msg/JointState'](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=i, nanosec=0),
                                        frame_id='base'),
        name=[f'w{k}' for k in range(6)], position=np.full(6, float(i)),
        velocity=np.array([], dtype=np.float64), effort=np.full(6, 0.5))
    return bytes(TYPESTORE.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))


def string(i: int) -> bytes:
    """std_msgs/String with data ``str(i)``."""
    return bytes(TYPESTORE.serialize_cdr(T['std_msgs/msg/String'](data=str(i)),
                                         'std_msgs/msg/String'))


def deserialize(data: bytes, type_name: str):
    """rosbags deserialisation (raises on a size mismatch)."""
    return TYPESTORE.deserialize_cdr(data, type_name)


T0 = 10**18


def write_bag(path: Path, n: int = 50, period_ns: int = 20_000_000, t0: int = T0,
              **writer_kwargs) -> Path:
    """A bag with ``n`` JointStates on /js and ``n`` Strings on /chat, ``period_ns`` apart."""
    from sma_bag.qos import QosProfile
    from sma_bag.writer import BagWriter

    with BagWriter(path, **writer_kwargs) as writer:
        writer.add_topic('/js', 'sensor_msgs/msg/JointState', [QosProfile(history='unknown',
                                                                          depth=0)])
        writer.add_topic('/chat', 'std_msgs/msg/String',
                         [QosProfile(history='unknown', depth=0, durability='transient_local')])
        for i in range(n):
            writer.write('/js', joint_state(i), t0 + i * period_ns, t0 + i * period_ns - 1000)
            writer.write('/chat', string(i), t0 + i * period_ns + period_ns // 2)
    return path
