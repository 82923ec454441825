"""Serialized display messages (sma_kinematics.serialized): equal to the Python messages.

Messages are compared after deserializing: the serializer leaves its alignment padding as it
finds it, so two serializations of one message may differ in those bytes only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Path
from visualization_msgs.msg import Marker, MarkerArray

from sma_kinematics.arc import Arc
from sma_kinematics.mappings import wire_strains
from sma_kinematics.markers import MarkerBuilder
from sma_kinematics.messages import PathBuffer
from sma_description import load_robot
from sma_kinematics.serialized import SerializedMessage
from sma_kinematics.transforms import robot_transforms, sample_backbone

ROBOTS = ['goergen_3wire', 'fish_3segment', 'atbr_tendril']
STAMPS = [Time(sec=3, nanosec=7), Time(sec=1_797_000_000, nanosec=999_999_999)]


def _bent(robot: str, scale: float) -> list[Arc]:
    """A configuration within the robot's range; ``scale`` in [-1, 1] picks the shape."""
    arcs = []
    for i, s in enumerate(load_robot(robot).sections):
        if s.kind == 'tendril':          # tendril sections shorten as they bend
            arcs.append(Arc(40.0 + 20.0 * scale, 0.7 * i + scale, 0.97 * s.length))
        elif s.planar:                   # signed curvature, phi = 0
            arcs.append(Arc(6.0 * scale * (-1) ** i, 0.0, s.length))
        else:                            # a 30 deg central angle at most
            arcs.append(Arc(math.radians(30.0) * scale / s.length, 1.7 + scale, s.length))
    return arcs


def _round_trip(msg):
    return deserialize_message(serialize_message(msg), type(msg))


@pytest.mark.parametrize('robot', ROBOTS, ids=ROBOTS)
def test_path_bytes_equal_the_serialized_path(robot: str) -> None:
    d = load_robot(robot)
    count = len(sample_backbone(d, _bent(robot, 0.5), 6))
    buf = PathBuffer('base_link', count)
    raw = SerializedMessage(buf.msg, serialize_message, buf.fields(), buf.headers())
    reference = PathBuffer('base_link', count)
    for stamp, scale in zip(STAMPS, (1.0, -0.5)):
        frames = sample_backbone(d, _bent(robot, scale), 6)
        msg = deserialize_message(raw.update(stamp, buf.values(frames)), Path)
        assert msg == _round_trip(reference.fill(stamp, frames))
        assert msg.header.stamp == stamp and msg.poses[-1].header.stamp == stamp
        last = msg.poses[-1].pose.position
        np.testing.assert_array_equal([last.x, last.y, last.z], frames[-1][:3, 3])


@pytest.mark.parametrize('robot', ROBOTS, ids=ROBOTS)
def test_marker_bytes_equal_the_serialized_markers(robot: str) -> None:
    d = load_robot(robot)
    builder = MarkerBuilder(d, 'base_link', 10)
    raw = SerializedMessage(builder.msg, serialize_message, builder.fields(), builder.headers())
    reference = MarkerBuilder(d, 'base_link', 10)
    for stamp, scale in zip(STAMPS, (1.0, 0.3)):
        arcs = _bent(robot, scale)
        tips = robot_transforms(d, arcs)
        strains = wire_strains(d, arcs)
        msg = deserialize_message(raw.update(stamp, builder.values(arcs, tips, strains)),
                                  MarkerArray)
        # Colours are float32 in the message: both sides rounded by the serializer.
        assert msg == _round_trip(reference.fill(stamp, arcs, tips, strains))
        assert [(m.ns, m.id) for m in msg.markers] == [(m.ns, m.id) for m in builder.msg.markers]
        assert all(m.header.stamp == stamp for m in msg.markers)


def test_build_leaves_the_message_as_it_was() -> None:
    buf = PathBuffer('base_link', 3)
    frames = np.stack([np.eye(4)] * 3)
    frames[:, 2, 3] = [0.0, 0.01, 0.02]
    buf.fill(Time(sec=5, nanosec=6), frames)
    before = _round_trip(buf.msg)
    SerializedMessage(buf.msg, serialize_message, buf.fields(), buf.headers())
    assert buf.msg == before


def test_non_float_or_missing_field_and_wrong_value_count_are_rejected() -> None:
    marker = Marker()
    with pytest.raises(ValueError, match=r"Marker\.id is 'int32'"):
        SerializedMessage(marker, serialize_message, [(marker, 'id')], [marker.header])
    with pytest.raises(ValueError, match="no message field 'q'"):
        SerializedMessage(marker, serialize_message, [(marker.pose.position, 'q')], [])
    raw = SerializedMessage(marker, serialize_message, [(marker.scale, 'x')], [marker.header])
    with pytest.raises(ValueError, match='expected 1 values, got 2'):
        raw.update(Time(), [1.0, 2.0])


def test_field_outside_the_message_or_listed_twice_is_rejected() -> None:
    msg = PoseStamped()
    stranger = Point()
    with pytest.raises(ValueError, match=r'fields \[1\] not found'):
        SerializedMessage(msg, serialize_message,
                          [(msg.pose.position, 'x'), (stranger, 'x')], [msg.header])
    twice = [(msg.pose.position, 'x'), (msg.pose.position, 'x')]
    # The second sentinel overwrites the first: the first is then missing from the bytes.
    with pytest.raises(ValueError, match=r'fields \[0\] not found'):
        SerializedMessage(msg, serialize_message, twice, [msg.header])
    with pytest.raises(ValueError, match='found 0 stamps'):
        SerializedMessage(msg, serialize_message, [(msg.pose.position, 'x')], [Marker().header])


def test_nan_and_negative_stamp_seconds_pass_through() -> None:
    msg = PoseStamped()
    raw = SerializedMessage(msg, serialize_message,
                            [(msg.pose.position, a) for a in 'xyz'], [msg.header])
    out = deserialize_message(raw.update(Time(sec=-2, nanosec=5), [math.nan, -0.0, 1e-300]),
                              PoseStamped)
    assert (out.header.stamp.sec, out.header.stamp.nanosec) == (-2, 5)
    assert math.isnan(out.pose.position.x)
    assert math.copysign(1.0, out.pose.position.y) == -1.0 and out.pose.position.z == 1e-300
