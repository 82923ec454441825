"""Parameter descriptors shared by the nodes of every package (rcl_interfaces only, no rclpy)."""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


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
