"""The kinematics node's parameters: one declaration of each, with its descriptor.

Every parameter of the ``sma_kinematics`` node is declared here with its description (units),
type, range and read-only flag, and read into a :class:`KinematicsConfig`; the robot
description the ``robot`` parameter names is loaded on the way (it fixes the wire and section
ids and the default ``base_frame_id``). rclpy is not imported: the node is passed in.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from rcl_interfaces.msg import ParameterType
from sma_common import EXECUTORS
from sma_common.parameters import HARDWARE_ID_TEXT, declare, robot_hardware_id
from sma_common.parameters import descriptor as _descriptor
from sma_description import DEFAULT_ROBOT, RobotDescription, load_robot

__all__ = ['KinematicsConfig', 'declare_kinematics_parameters', 'updated_config']


@dataclass(frozen=True)
class KinematicsConfig:
    """The node's parameters, validated.

    Attributes
    ----------
    robot : str
        Shipped robot id or robot description YAML path (read-only).
    base_frame_id : str
        ``frame_id`` of every output header.
    backbone_samples : int
        Poses per section on ``backbone`` (2..200).
    publish_markers : bool
        Whether ``markers`` is published at all.
    markers_period : float
        Period of the ``markers`` timer [s]; 0 publishes one per input.
    diagnostics_period : float
        Period of the ``/diagnostics`` status [s].
    backbone_period : float
        Period of the ``backbone`` timer [s]; 0 publishes one per input.
    executor : str
        ``events`` (rclpy's EventsExecutor, lowest latency) or ``single``
        (SingleThreadedExecutor); read-only.
    """

    robot: str
    base_frame_id: str
    backbone_samples: int
    publish_markers: bool
    markers_period: float
    diagnostics_period: float
    backbone_period: float = 0.02
    executor: str = 'events'


def declare_kinematics_parameters(node: Any) -> tuple[RobotDescription, KinematicsConfig, str]:
    """Declare every parameter of the kinematics node ``node`` and read them.

    Returns
    -------
    (RobotDescription, KinematicsConfig, str)
        The robot the ``robot`` parameter names, the configuration and the ``hardware_id``
        of the diagnostics (by default ``<namespace>/<robot id>``).

    Raises
    ------
    RobotDescriptionError
        If the ``robot`` parameter names no valid robot description.
    ValueError
        If ``base_frame_id`` is empty or ``executor`` is not one of ``EXECUTORS``.
    rclpy.exceptions.ParameterException
        If a parameter override has the wrong type or lies outside its range.
    """
    robot = node.declare_parameter(
        'robot', DEFAULT_ROBOT,
        _descriptor('shipped robot id (goergen_3wire, fish_3segment, atbr_tendril) or path '
                    'of a robot description YAML file; fixes wire and section ids',
                    ParameterType.PARAMETER_STRING, read_only=True)).value
    description = load_robot(robot)
    base_frame = node.declare_parameter(
        'base_frame_id', description.base_frame,
        _descriptor("frame_id of every output (default: the description's base_frame)",
                    ParameterType.PARAMETER_STRING)).value
    if not base_frame:
        raise ValueError(f'parameter base_frame_id must not be empty, got {base_frame!r}')
    samples = node.declare_parameter(
        'backbone_samples', 10,
        _descriptor('poses per section on the backbone path [1]',
                    ParameterType.PARAMETER_INTEGER, int_range=(2, 200))).value
    markers = node.declare_parameter(
        'publish_markers', True,
        _descriptor('publish the markers topic (backbone, wires, disks)',
                    ParameterType.PARAMETER_BOOL)).value
    markers_period = declare(
        node, 'markers_period', 0.1,
        _descriptor('minimum time between two markers messages [s]; 0 = one per input',
                    ParameterType.PARAMETER_DOUBLE, float_range=(0.0, 10.0))).value
    diag_period = declare(
        node, 'diagnostics_period', 1.0,
        _descriptor('period of the /diagnostics status [s]',
                    ParameterType.PARAMETER_DOUBLE, float_range=(0.05, 60.0))).value
    backbone_period = declare(
        node, 'backbone_period', 0.02,
        _descriptor('minimum time between two backbone messages [s]; 0 = one per input',
                    ParameterType.PARAMETER_DOUBLE, float_range=(0.0, 10.0))).value
    executor = node.declare_parameter(
        'executor', 'events',
        _descriptor("executor spinning the node: 'events' (lowest latency) or 'single'",
                    ParameterType.PARAMETER_STRING, read_only=True)).value
    if executor not in EXECUTORS:
        raise ValueError(f'parameter executor must be one of {EXECUTORS}, got {executor!r}')
    hardware_id = robot_hardware_id(
        node.declare_parameter('hardware_id', '', _descriptor(
            HARDWARE_ID_TEXT, ParameterType.PARAMETER_STRING, read_only=True)).value,
        node.get_namespace(), description.id)
    return description, KinematicsConfig(
        robot=robot, base_frame_id=base_frame, backbone_samples=int(samples),
        publish_markers=bool(markers), markers_period=float(markers_period),
        diagnostics_period=float(diag_period), backbone_period=float(backbone_period),
        executor=executor), hardware_id


def updated_config(c: KinematicsConfig, changes: Mapping[str, Any]) -> KinematicsConfig:
    """``c`` with the accepted run-time ``changes`` (parameter name -> value); the read-only
    ``robot`` and ``executor`` stay."""
    return KinematicsConfig(
        robot=c.robot,
        base_frame_id=changes.get('base_frame_id', c.base_frame_id),
        backbone_samples=int(changes.get('backbone_samples', c.backbone_samples)),
        publish_markers=bool(changes.get('publish_markers', c.publish_markers)),
        markers_period=float(changes.get('markers_period', c.markers_period)),
        diagnostics_period=float(changes.get('diagnostics_period',
                                             c.diagnostics_period)),
        backbone_period=float(changes.get('backbone_period', c.backbone_period)),
        executor=c.executor)
