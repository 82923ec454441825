"""Graph tests of the sma_kinematics node: the installed executable as a real process.

A probe node publishes ``wire_strain`` for a chosen configuration (strains from
``mappings.wire_strains``) and checks ``sections``, ``tip_pose``, ``backbone`` and ``markers``
against the configuration and ``transforms.tip_transform``; bad inputs are dropped and counted
while the node keeps answering; the namespace remap works; a bad robot exits with code 2.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sma_kinematics.arc import Arc
from sma_kinematics.mappings import wire_strains
from sma_description import load_robot
from sma_kinematics.transforms import tip_transform

TIP_ATOL = 1e-6        # m, tip position against tip_transform of the chosen arcs
ARC_ATOL = 1e-6        # 1/m, rad, m: published sections against the chosen arcs
ROT_ATOL = 1e-9        # rotation-matrix entries of the tip orientation

# Chosen configurations: every section bent (phi is defined), within each robot's range.
# Chosen configurations, as (kappa [1/m], phi [rad], length / section length) per section:
# every section bent (phi is defined), within each robot's range. Planar sections: phi = 0 and
# fixed length; tendril sections shorten with bending (free length).
SHAPES = {
    # 30° central angle towards 100° (kappa = 30° / 100 mm).
    'goergen_3wire': [(math.radians(30.0) / 0.100, math.radians(100.0), 1.0)],
    # Head, body, tail with signed curvature.
    'fish_3segment': [(4.0, 0.0, 1.0), (-6.0, 0.0, 1.0), (9.0, 0.0, 1.0)],
    'atbr_tendril': [(60.0, 0.3, 0.965), (40.0, 2.0, 0.98), (25.0, -2.5, 0.995),
                     (80.0, -1.0, 0.935), (30.0, 1.0, 0.98)],
}


def configuration(robot: str) -> list[Arc]:
    """The chosen arcs of ``robot``, with lengths from its description."""
    sections = load_robot(robot).sections
    return [Arc(k, p, f * s.length) for (k, p, f), s in zip(SHAPES[robot], sections)]


CONFIGS = {robot: configuration(robot) for robot in SHAPES}


def _executable() -> Path:
    from ament_index_python.packages import get_package_prefix
    return Path(get_package_prefix('sma_kinematics')) / 'lib' / 'sma_kinematics' / 'kinematics'


class Probe:
    """The test's end of the graph: publishes wire_strain, collects every output."""

    def __init__(self, ros_graph, namespace: str = ''):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path as PathMsg
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from visualization_msgs.msg import MarkerArray

        self.graph = ros_graph
        self.node = ros_graph.node('probe')
        prefix = namespace.rstrip('/') + '/' if namespace else ''
        reliable = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.node.create_publisher(JointState, prefix + 'wire_strain', reliable)
        self.tips: list = []
        self.sections: list = []
        self.paths: list = []
        self.markers: list = []
        self.status: list = []
        self.subs = [
            self.node.create_subscription(PoseStamped, prefix + 'tip_pose',
                                          self.tips.append, reliable),
            self.node.create_subscription(JointState, prefix + 'sections',
                                          self.sections.append, reliable),
            self.node.create_subscription(PathMsg, prefix + 'backbone',
                                          self.paths.append, reliable),
            self.node.create_subscription(MarkerArray, prefix + 'markers',
                                          self.markers.append, reliable),
            self.node.create_subscription(
                DiagnosticArray, '/diagnostics',
                lambda m: self.status.extend(m.status), reliable),
        ]
        self._stamp = 0

    def wait_connected(self) -> None:
        self.graph.spin_until(
            lambda: self.pub.get_subscription_count() > 0
            and all(s.get_publisher_count() > 0 for s in self.subs[:2]),
            timeout=20.0, message='the kinematics node to connect')

    def message(self, names, positions):
        from sensor_msgs.msg import JointState
        self._stamp += 1
        msg = JointState()
        msg.header.stamp.sec = 1000 + self._stamp
        msg.header.stamp.nanosec = 123
        msg.name = list(names)
        msg.position = [float(v) for v in positions]
        return msg

    def answer(self, names, positions, timeout: float = 10.0):
        """Publish until the tip_pose and sections stamped like the input arrive."""
        msg = self.message(names, positions)
        sec = msg.header.stamp.sec

        def stamped(items):
            return [m for m in items if m.header.stamp.sec == sec]

        deadline_step = 1.0
        waited = 0.0
        while True:
            self.pub.publish(msg)
            try:
                self.graph.spin_until(lambda: stamped(self.tips) and stamped(self.sections)
                                      and stamped(self.paths), timeout=deadline_step,
                                      message='an answer')
                return stamped(self.tips)[-1], stamped(self.sections)[-1], \
                    stamped(self.paths)[-1]
            except AssertionError:
                waited += deadline_step
                if waited >= timeout:
                    raise

    def latest_status(self, name: str):
        mine = [s for s in self.status if s.name == name]
        return mine[-1] if mine else None


def _values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _check_answer(description, arcs, tip, sections, path) -> None:
    expected = tip_transform(description, arcs)
    assert tip.header.frame_id == description.base_frame
    p = tip.pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], expected[:3, 3], rtol=0.0, atol=TIP_ATOL)
    o = tip.pose.orientation
    np.testing.assert_allclose(Rotation.from_quat([o.x, o.y, o.z, o.w]).as_matrix(),
                               expected[:3, :3], rtol=0.0, atol=ROT_ATOL)
    names = [f'{s}/{f}' for s in description.section_ids for f in ('kappa', 'phi', 'length')]
    assert list(sections.name) == names
    np.testing.assert_allclose(np.asarray(sections.position).reshape(-1, 3),
                               np.asarray(arcs, dtype=float), rtol=0.0, atol=ARC_ATOL)
    # The backbone runs from the base (identity) to the tip.
    first, last = path.poses[0].pose.position, path.poses[-1].pose.position
    np.testing.assert_allclose([first.x, first.y, first.z], 0.0, atol=1e-12)
    np.testing.assert_allclose([last.x, last.y, last.z], expected[:3, 3], atol=TIP_ATOL)
    assert path.header.frame_id == description.base_frame


@pytest.mark.graph
@pytest.mark.timeout(60)
@pytest.mark.parametrize('robot', list(CONFIGS), ids=list(CONFIGS))
def test_node_publishes_shape_of_known_configuration(ros_graph, robot: str) -> None:
    description = load_robot(robot)
    arcs = CONFIGS[robot]
    strains = wire_strains(description, arcs)
    proc = ros_graph.start('sma_kinematics', 'kinematics', params={'robot': robot})
    probe = Probe(ros_graph)
    probe.wait_connected()

    tip, sections, path = probe.answer(description.wire_ids, strains)
    _check_answer(description, arcs, tip, sections, path)
    assert len(path.poses) == 1 + 10 * len(description.sections) + sum(
        1 for s in description.sections if s.straight_before > 0.0)

    # Names in another order mean the same strains.
    order = np.arange(len(strains))[::-1]
    tip, sections, path = probe.answer([description.wire_ids[i] for i in order], strains[order])
    _check_answer(description, arcs, tip, sections, path)

    # Markers: one backbone strip, one strip per wire, in stable namespaces and ids.
    ros_graph.spin_until(lambda: probe.markers, timeout=5.0, message='markers')
    ids = {(m.ns, m.id) for m in probe.markers[-1].markers}
    assert ('backbone', 0) in ids
    assert {('wires', i) for i in range(len(description.wires))} <= ids
    # Clean Ctrl-C: exit code 0, no traceback.
    assert proc.stop() == 0
    assert 'Traceback' not in proc.log_path.read_text()


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_bad_messages_are_dropped_counted_and_node_keeps_answering(ros_graph) -> None:
    description = load_robot('goergen_3wire')
    arcs = CONFIGS['goergen_3wire']
    strains = wire_strains(description, arcs)
    names = list(description.wire_ids)
    proc = ros_graph.start('sma_kinematics', 'kinematics',
                           params={'diagnostics_period': 0.1})
    probe = Probe(ros_graph)
    probe.wait_connected()
    status_name = '/sma_kinematics: kinematics'
    bad = {
        'unknown_names': (['w1', 'w2', 'w9'], strains),
        'non_finite': (names, [strains[0], math.inf, strains[2]]),
        'wrong_length': (names, strains[:2]),
        'missing_names': (names[:2], strains[:2]),
    }
    for reason, (n, pos) in bad.items():
        key = f'dropped_{reason}'

        def counted() -> bool:
            status = probe.latest_status(status_name)
            return status is not None and int(_values(status)[key]) >= 1

        for _ in range(5):   # best-effort input: resend until the drop is counted
            probe.pub.publish(probe.message(n, pos))
            try:
                ros_graph.spin_until(counted, timeout=1.0, message=f'{key} in diagnostics')
                break
            except AssertionError:
                continue
        assert counted(), f'{key} never counted'
    assert proc.alive()
    assert not probe.tips, 'a dropped message produced a tip_pose'
    status = probe.latest_status(status_name)
    assert int(_values(status)['published']) == 0
    assert int(_values(status)['dropped']) >= len(bad)

    tip, sections, path = probe.answer(names, strains)
    _check_answer(description, arcs, tip, sections, path)
    assert 'dropped a wire_strain message' in proc.output()
    assert proc.stop() == 0


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_unmeasured_wires_make_their_section_unknown_and_clear_the_display(ros_graph) -> None:
    """NaN strains on s2's wires (no sensing current): sections carries NaN for s2 and the
    solved arcs for s1 and s3, tip_pose is NaN, backbone comes once empty and markers once as
    DELETEALL, the status says which sections are unknown; measured strains bring it all back."""
    from visualization_msgs.msg import Marker

    robot = 'fish_3segment'
    description = load_robot(robot)
    arcs = CONFIGS[robot]
    strains = wire_strains(description, arcs)
    names = list(description.wire_ids)
    proc = ros_graph.start('sma_kinematics', 'kinematics',
                           params={'robot': robot, 'diagnostics_period': 0.1})
    probe = Probe(ros_graph)
    probe.wait_connected()
    probe.answer(names, strains)
    ros_graph.spin_until(lambda: probe.markers, timeout=5.0, message='markers')

    unmeasured = np.array(strains, dtype=float)
    unmeasured[[names.index('s2_left'), names.index('s2_right')]] = math.nan
    n_paths, n_markers = len(probe.paths), len(probe.markers)
    msg = probe.message(names, unmeasured)
    sec = msg.header.stamp.sec
    for _ in range(10):               # a stream of the same unknown shape
        probe.pub.publish(msg)
        ros_graph.spin_for(0.05)
    ros_graph.spin_until(lambda: any(m.header.stamp.sec == sec for m in probe.sections),
                         timeout=5.0, message='sections of the unknown shape')
    sections = [m for m in probe.sections if m.header.stamp.sec == sec][-1]
    values = np.asarray(sections.position).reshape(-1, 3)
    assert np.isnan(values[1]).all(), values
    np.testing.assert_allclose(values[[0, 2]], np.asarray(arcs, dtype=float)[[0, 2]],
                               rtol=0.0, atol=ARC_ATOL)
    tip = [m for m in probe.tips if m.header.stamp.sec == sec][-1]
    p, o = tip.pose.position, tip.pose.orientation
    assert all(math.isnan(v) for v in (p.x, p.y, p.z, o.x, o.y, o.z, o.w)), tip.pose
    ros_graph.spin_until(lambda: len(probe.markers) > n_markers, timeout=5.0,
                         message='the markers clearing')
    ros_graph.spin_for(0.3)                              # display timers ran several times
    cleared = probe.markers[n_markers:]
    assert len(cleared) == 1 and [m.action for m in cleared[0].markers] == [Marker.DELETEALL]
    paths = probe.paths[n_paths:]
    assert len(paths) == 1 and not paths[0].poses, [len(m.poses) for m in paths]

    def shape_value():
        status = probe.latest_status('/sma_kinematics: kinematics')
        return None if status is None else _values(status)['shape']

    ros_graph.spin_until(lambda: shape_value() == 'unknown', timeout=5.0,
                         message='the status saying the shape is unknown')
    status = probe.latest_status('/sma_kinematics: kinematics')
    assert status.level == status.WARN and "['s2']" in status.message, status.message
    assert _values(status)['unknown_sections'] == 's2'
    assert int(_values(status)['dropped']) == 0

    tip, sections, path = probe.answer(names, strains)
    _check_answer(description, arcs, tip, sections, path)
    ros_graph.spin_until(lambda: shape_value() == 'measured', timeout=5.0,
                         message='the status saying the shape is measured again')
    assert 'shape unknown' in proc.output() and 'shape measured again' in proc.output()
    assert proc.stop() == 0


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_stop_while_strains_stream_in_is_not_an_input_error(ros_graph) -> None:
    """SIGTERM in the middle of a 500 Hz input stream: exit 0, and a message in flight when the
    context shuts down (publishers already gone) is not logged or counted as a dropped input."""
    import signal

    description = load_robot('goergen_3wire')
    strains = wire_strains(description, CONFIGS['goergen_3wire'])
    proc = ros_graph.start('sma_kinematics', 'kinematics')
    probe = Probe(ros_graph)
    probe.wait_connected()
    probe.answer(description.wire_ids, strains)
    msg = probe.message(description.wire_ids, strains)
    for k in range(400):
        if k == 200:
            proc.send_signal(signal.SIGTERM)
        probe.pub.publish(msg)
        ros_graph.spin_for(0.002)
    assert proc.stop(sig=signal.SIGTERM) == 0
    out = proc.log_path.read_text()
    assert 'dropped a wire_strain message' not in out, out
    assert 'Traceback' not in out


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_namespace_remap_moves_every_topic(ros_graph) -> None:
    description = load_robot('fish_3segment')
    arcs = CONFIGS['fish_3segment']
    proc = ros_graph.start('sma_kinematics', 'kinematics', params={'robot': 'fish_3segment'},
                           namespace='/robot1')
    probe = Probe(ros_graph, namespace='/robot1')
    probe.wait_connected()
    tip, sections, path = probe.answer(description.wire_ids, wire_strains(description, arcs))
    _check_answer(description, arcs, tip, sections, path)
    name = '/robot1/sma_kinematics: kinematics'
    ros_graph.spin_until(lambda: probe.latest_status(name) is not None,
                         timeout=5.0, message='the namespaced diagnostics status')
    status = probe.latest_status(name)
    assert _values(status)['robot'] == 'fish_3segment'
    assert status.hardware_id == 'robot1/fish_3segment'
    topics = {name for name, _ in probe.node.get_topic_names_and_types()}
    assert {'/robot1/tip_pose', '/robot1/sections', '/robot1/backbone',
            '/robot1/markers'} <= topics
    assert '/tip_pose' not in topics
    assert proc.stop() == 0


@pytest.mark.graph
@pytest.mark.timeout(60)
@pytest.mark.parametrize('args, quoted', [
    (['-p', 'robot:=no_such_robot'], 'no_such_robot'),
    (['-p', 'robot:=/nonexistent/robot.yaml'], '/nonexistent/robot.yaml'),
    (['-p', 'backbone_samples:=500'], 'backbone_samples'),
    (['-p', 'no rule'], "parameter override rule: '-p no rule'"),
], ids=['unknown-id', 'missing-file', 'out-of-range', 'bad-ros-args'])
def test_bad_robot_or_parameter_exits_2_with_one_line(ros_graph, args, quoted) -> None:
    result = ros_graph.run([str(_executable()), '--ros-args', *args], timeout=30.0)
    assert result.returncode == 2, result.stdout + result.stderr
    # rcl logs its own '[rcl]: Failed to parse global arguments' before the node's line
    lines = [ln for ln in result.stderr.splitlines() if ln.strip() and '[rcl]' not in ln]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith('sma_kinematics: error:')
    assert quoted in lines[0]
    assert 'Traceback' not in result.stdout + result.stderr
