"""Parameter rules shared by the nodes of every package: descriptors, the robot's
``hardware_id`` and status names, integers accepted for floating-point parameters.

rclpy is imported inside the functions that take a node only, so importing this module loads
no ROS library but rcl_interfaces (the core-module rule of ``test_no_rclpy_in_core``).
"""

from __future__ import annotations

from typing import Any, Callable

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType)


#: Description of every node's read-only ``hardware_id`` parameter.
HARDWARE_ID_TEXT = ('hardware_id of this node\'s /diagnostics statuses: names the robot '
                    '(empty: <namespace>/<robot id>, the robot id alone in the root namespace)')


def robot_hardware_id(configured: str, namespace: str, robot_id: str) -> str:
    """The ``hardware_id`` of a node's diagnostic statuses: ``configured`` when set, else the
    node's ``namespace`` and the ``robot_id`` (``robot1/fish_3segment``; in the root namespace
    the robot id alone), so that two robots of one kind on one domain stay apart."""
    if configured:
        return configured
    ns = namespace.strip('/')
    return f'{ns}/{robot_id}' if ns else robot_id


def status_name(node_name: str, task: str) -> str:
    """A diagnostic status name by diagnostic_updater's convention: the node's fully
    qualified name and the task (``/robot1/sma_driver: w1``)."""
    return f'{node_name}: {task}'


def descriptor(text: str, kind: int, *, read_only: bool = False,
               float_range: tuple[float, float] | None = None,
               int_range: tuple[int, int] | None = None) -> ParameterDescriptor:
    """A ParameterDescriptor with its description (units in ``text``), type and range.

    ``kind`` is a ``rcl_interfaces.msg.ParameterType`` constant; ``float_range`` and
    ``int_range`` are inclusive bounds (``step`` 0 and 1: any value in between).
    """
    d = ParameterDescriptor(description=text, type=kind, read_only=read_only)
    if float_range is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(float_range[0]),
                                                     to_value=float(float_range[1]), step=0.0)]
    if int_range is not None:
        d.integer_range = [IntegerRange(from_value=int(int_range[0]),
                                        to_value=int(int_range[1]), step=1)]
    return d


def _as_double(parameter: Any) -> Any:
    """``parameter`` (rclpy Parameter) with an integer value as the same value in double."""
    from rclpy.parameter import Parameter

    if parameter.type_ == Parameter.Type.INTEGER:
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
    return parameter


def declare(node: Any, name: str, default: Any, descriptor: ParameterDescriptor) -> Any:
    """``node.declare_parameter(name, default, descriptor)``, where a double parameter given
    an integer on the command line (``-p control_rate:=100``, as users type numbers) takes it
    as that double instead of refusing with "expecting type DOUBLE".

    The command line's values are rclpy's parameter overrides (``Node._parameter_overrides``,
    read by ``declare_parameter``; rclpy has no public way to retype them).
    """
    overrides = getattr(node, '_parameter_overrides', None)
    if descriptor.type == ParameterType.PARAMETER_DOUBLE and overrides and name in overrides:
        overrides[name] = _as_double(overrides[name])
    return node.declare_parameter(name, default, descriptor)


def integers_as_doubles(node: Any) -> Callable[[list[Any]], list[Any]]:
    """A pre-set parameters callback (``node.add_pre_set_parameters_callback``) that turns an
    integer set on a declared double parameter into that double (``ros2 param set ... kp 2``);
    every other value is left to the node's validation."""
    def coerce(parameters: list[Any]) -> list[Any]:
        out = []
        for prm in parameters:
            if node.has_parameter(prm.name) and node.describe_parameter(prm.name).type \
                    == ParameterType.PARAMETER_DOUBLE:
                prm = _as_double(prm)
            out.append(prm)
        return out
    return coerce
