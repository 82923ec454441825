"""Parameters of the kinematics node: descriptors, ranges, read-only topology, live changes.

The node runs in-process in its own rclpy Context (its own domain id, loopback only); no other
process is involved.
"""

from __future__ import annotations

import pytest
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter

from rcl_interfaces.msg import ParameterType

from sma_description.errors import RobotDescriptionError
from sma_kinematics.kinematics_node import KinematicsNode


def _node(context, **overrides) -> KinematicsNode:
    params = [Parameter(k, value=v) for k, v in overrides.items()]
    return KinematicsNode(context=context, parameter_overrides=params)


def test_parameters_have_descriptors_with_units_and_ranges(context) -> None:
    node = _node(context)
    try:
        names = ['robot', 'base_frame_id', 'backbone_samples', 'publish_markers',
                 'markers_period', 'backbone_period', 'diagnostics_period', 'executor']
        desc = {n: d for n, d in zip(names, node.describe_parameters(names))}
        assert desc['robot'].read_only and desc['executor'].read_only
        assert desc['robot'].type == ParameterType.PARAMETER_STRING
        assert not desc['backbone_samples'].read_only
        r = desc['backbone_samples'].integer_range[0]
        assert (r.from_value, r.to_value) == (2, 200)
        for n in ('markers_period', 'backbone_period', 'diagnostics_period'):
            assert '[s]' in desc[n].description
            assert desc[n].floating_point_range
        assert node.get_parameter('robot').value == 'goergen_3wire'
        assert node.get_parameter('base_frame_id').value == 'base_link'
        assert node.get_parameter('backbone_samples').value == 10
    finally:
        node.destroy_node()


def test_robot_is_read_only_at_runtime(context) -> None:
    node = _node(context, robot='fish_3segment')
    try:
        result = node.set_parameters([Parameter('robot', value='goergen_3wire')])[0]
        assert not result.successful
        assert node.description.id == 'fish_3segment'
    finally:
        node.destroy_node()


def test_runtime_changes_are_validated_and_applied(context) -> None:
    node = _node(context, robot='atbr_tendril')
    try:
        assert node._path.count == 1 + 5 * 10 + 5
        ok = node.set_parameters([Parameter('backbone_samples', value=4),
                                  Parameter('base_frame_id', value='tendril_base')])
        assert all(r.successful for r in ok)
        assert node.config.backbone_samples == 4
        assert node._path.count == 1 + 5 * 4 + 5
        assert node._tip.msg.header.frame_id == 'tendril_base'
        bad = node.set_parameters([Parameter('backbone_samples', value=500)])[0]
        assert not bad.successful and node.config.backbone_samples == 4
        empty = node.set_parameters([Parameter('base_frame_id', value='')])[0]
        assert not empty.successful and "''" in empty.reason
        assert node.config.base_frame_id == 'tendril_base'
    finally:
        node.destroy_node()


@pytest.mark.parametrize('overrides, error, match', [
    ({'robot': 'no_such_robot'}, RobotDescriptionError, 'no_such_robot'),
    ({'backbone_samples': 1}, ParameterException, 'backbone_samples'),
    ({'executor': 'threads'}, ValueError, "'threads'"),
    ({'base_frame_id': ''}, ValueError, 'base_frame_id'),
], ids=['robot', 'samples', 'executor', 'frame'])
def test_bad_start_parameters_raise_naming_the_value(context, overrides, error, match) -> None:
    with pytest.raises(error, match=match):
        _node(context, **overrides)
