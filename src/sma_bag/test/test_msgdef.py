"""Message definitions (ros2msg schema text) and RIHS01 type hashes of installed types."""

from __future__ import annotations

import pytest
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_typestore

from sma_bag import msgdef
from sma_bag.errors import MessageDefinitionError

from sma_bag.testing import joint_state

TYPES = ['std_msgs/msg/String', 'sensor_msgs/msg/JointState', 'geometry_msgs/msg/PoseStamped',
         'nav_msgs/msg/Path', 'visualization_msgs/msg/MarkerArray',
         'diagnostic_msgs/msg/DiagnosticArray', 'rosgraph_msgs/msg/Clock',
         'std_msgs/msg/Float64MultiArray']


def test_joint_state_text_has_dependencies_in_rosbag2_layout():
    text = msgdef.full_text('sensor_msgs/msg/JointState')
    own = (msgdef.share_directory('sensor_msgs') / 'msg' / 'JointState.msg').read_text()
    assert text.startswith(own)
    delim = '\n' + '=' * 80 + '\n'
    parts = text.split(delim)
    assert [p.splitlines()[0] for p in parts[1:]] == ['MSG: std_msgs/Header',
                                                      'MSG: builtin_interfaces/Time']
    assert 'builtin_interfaces/Time stamp' in parts[1]


@pytest.mark.parametrize('type_name', TYPES)
def test_definition_parses_with_mcap_ros2(type_name):
    # mcap_ros2 builds decoders from the schema text; every referenced type must be present.
    schema = Schema(id=1, name=type_name, encoding='ros2msg',
                    data=msgdef.full_text(type_name).encode())
    assert DecoderFactory().decoder_for('cdr', schema) is not None


def test_definition_decodes_a_joint_state():
    schema = Schema(id=1, name='sensor_msgs/msg/JointState', encoding='ros2msg',
                    data=msgdef.full_text('sensor_msgs/msg/JointState').encode())
    msg = DecoderFactory().decoder_for('cdr', schema)(joint_state(7))
    assert msg.header.stamp.sec == 7 and msg.header.frame_id == 'base'
    assert list(msg.name) == [f'w{k}' for k in range(6)] and list(msg.position) == [7.0] * 6


@pytest.mark.parametrize('type_name', TYPES)
def test_type_hash_matches_rosbags_rihs01(type_name):
    # rosbags computes RIHS01 from its own type store: an independent derivation.
    expected = get_typestore(Stores.ROS2_JAZZY).hash_rihs01(type_name)
    assert msgdef.type_hash(type_name) == expected


def test_marker_array_lists_each_dependency_once():
    text = msgdef.full_text('visualization_msgs/msg/MarkerArray')
    headers = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert len(headers) == len(set(headers))
    assert 'MSG: geometry_msgs/Pose' in headers and 'MSG: std_msgs/Header' in headers


def test_unknown_type_raises_with_name():
    with pytest.raises(MessageDefinitionError, match='nosuch_pkg'):
        msgdef.full_text('nosuch_pkg/msg/Thing')
    with pytest.raises(MessageDefinitionError, match="'not a type'"):
        msgdef.split_type('not a type')


def test_core_bag_modules_do_not_import_rclpy():
    import subprocess
    import sys
    code = ('import sys\n'
            'import sma_bag, sma_bag.recovery, sma_bag.info, sma_bag.selection\n'
            'assert "rclpy" not in sys.modules, sorted(m for m in sys.modules if "rcl" in m)\n')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
