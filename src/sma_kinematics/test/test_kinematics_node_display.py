"""Display outputs of the kinematics node: ``backbone`` and ``markers`` from their timers.

The node and a probe run in-process in their own rclpy Context (own domain id, loopback only).
Checked: each display message shows the last input answered before it (stamp and shape), no
input is shown twice, a held shape (no new input) is not re-sent, a period of 0 shows every
input, and the display callbacks' time is in the diagnostics.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from sma_kinematics.arc import Arc
from sma_kinematics.kinematics_node import KinematicsNode
from sma_kinematics.mappings import wire_strains
from sma_description import load_robot
from sma_kinematics.transforms import tip_transform

DOMAIN_ID = 117          # below the graph tests' range, not used by any process
TIP_ATOL = 1e-6          # m, published shapes against tip_transform of the chosen arcs
ROBOT = 'atbr_tendril'


def _arcs(k: int) -> list[Arc]:
    """Input number ``k``: every tendril section bent, a different shape per ``k``."""
    return [Arc(30.0 + 10.0 * k + 5.0 * i, 0.4 * k + i, 0.97 * s.length)
            for i, s in enumerate(load_robot(ROBOT).sections)]


class Graph:
    def __init__(self, context, **params):
        overrides = [Parameter('robot', value=ROBOT)]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        self.node = KinematicsNode(context=context, parameter_overrides=overrides)
        self.probe = rclpy.create_node('display_probe', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.probe.create_publisher(JointState, 'wire_strain', reliable)
        self.tips: list[PoseStamped] = []
        self.paths: list[Path] = []
        self.markers: list[MarkerArray] = []
        for kind, topic, out in ((PoseStamped, 'tip_pose', self.tips),
                                 (Path, 'backbone', self.paths),
                                 (MarkerArray, 'markers', self.markers)):
            self.probe.create_subscription(kind, topic, out.append, reliable)
        self.spin_until(lambda: self.pub.get_subscription_count() > 0
                        and self.probe.count_publishers('markers') > 0
                        and self.node.count_subscribers('markers') > 0, 'discovery')
        self.description = load_robot(ROBOT)

    def spin_until(self, done, what: str, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            assert time.monotonic() < deadline, f'no {what} within {timeout} s'
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def send(self, k: int) -> None:
        """Publish input ``k`` (stamp sec = 100 + k) and wait for its tip_pose."""
        msg = JointState()
        msg.header.stamp.sec = 100 + k
        msg.name = list(self.description.wire_ids)
        msg.position = wire_strains(self.description, _arcs(k)).tolist()
        self.pub.publish(msg)
        self.spin_until(lambda: any(t.header.stamp.sec == 100 + k for t in self.tips),
                        f'tip_pose of input {k}')

    def close(self) -> None:
        self.executor.shutdown()
        self.probe.destroy_node()
        self.node.destroy_node()


def _check_shape(g: Graph, path: Path, markers: MarkerArray, k: int) -> None:
    """Both display messages show input ``k``: its stamp, its tip at their end."""
    tip = tip_transform(g.description, _arcs(k))[:3, 3]
    assert path.header.stamp.sec == 100 + k
    assert all(p.header.stamp.sec == 100 + k for p in path.poses)
    last = path.poses[-1].pose.position
    np.testing.assert_allclose([last.x, last.y, last.z], tip, rtol=0.0, atol=TIP_ATOL)
    assert len(path.poses) == 1 + 10 * 5 + 5           # base, 5 straight ends, 10 per arc
    assert all(m.header.stamp.sec == 100 + k for m in markers.markers)
    strip = next(m for m in markers.markers if m.ns == 'backbone').points[-1]
    np.testing.assert_allclose([strip.x, strip.y, strip.z], tip, rtol=0.0, atol=TIP_ATOL)


@pytest.mark.timeout(60)
def test_timers_show_the_last_input_once_and_not_a_held_shape(context) -> None:
    g = Graph(context, backbone_period=0.05, markers_period=0.1)
    try:
        for k in range(3):
            g.send(k)
        g.spin_until(lambda: g.paths and g.paths[-1].header.stamp.sec == 102
                     and g.markers and g.markers[-1].markers[0].header.stamp.sec == 102,
                     'backbone and markers of the last input')
        _check_shape(g, g.paths[-1], g.markers[-1], 2)
        shown = [p.header.stamp.sec for p in g.paths]
        assert len(set(shown)) == len(shown) and set(shown) <= {100, 101, 102}
        assert shown == sorted(shown)
        # Held shape: ten backbone and five markers periods without input send nothing.
        counts = (len(g.paths), len(g.markers))
        g.spin_for(0.5)
        assert (len(g.paths), len(g.markers)) == counts
        # A new input is shown again.
        g.send(3)
        g.spin_until(lambda: g.paths[-1].header.stamp.sec == 103
                     and g.markers[-1].markers[0].header.stamp.sec == 103, 'input 3 shown')
        _check_shape(g, g.paths[-1], g.markers[-1], 3)
        values = {kv.key: kv.value for kv in g.node.diagnostic_status().values}
        assert int(values['markers_published']) == len(g.markers)
        for q in ('p50', 'p99'):
            assert math.isfinite(float(values[f'display_{q}_ms']))
            assert float(values[f'display_{q}_ms']) > 0.0
    finally:
        g.close()


@pytest.mark.timeout(60)
def test_period_zero_shows_every_input_and_can_be_set_live(context) -> None:
    g = Graph(context, backbone_period=0.0, markers_period=0.0)
    try:
        for k in range(3):
            g.send(k)
        g.spin_until(lambda: len(g.paths) == 3 and len(g.markers) == 3, 'one display each')
        assert [p.header.stamp.sec for p in g.paths] == [100, 101, 102]
        for k in range(3):
            _check_shape(g, g.paths[k], g.markers[k], k)
        # Back to timers, markers off: inputs are no longer shown one by one.
        assert all(r.successful for r in g.node.set_parameters(
            [Parameter('backbone_period', value=0.2), Parameter('publish_markers', value=False)]))
        for k in range(3, 8):
            g.send(k)
        g.spin_until(lambda: g.paths[-1].header.stamp.sec == 107, 'backbone of input 7')
        g.spin_for(0.5)
        assert len(g.markers) == 3
        shown = [p.header.stamp.sec for p in g.paths[3:]]
        assert len(set(shown)) == len(shown) and shown == sorted(shown)
    finally:
        g.close()
