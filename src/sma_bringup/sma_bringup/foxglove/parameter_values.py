"""Parameter values between rcl and the foxglove-sdk: what clients read and what they set (pure).

A node's parameter value (``rcl_interfaces/msg/ParameterValue``) becomes the SDK's
:class:`foxglove.Parameter` (doubles and double arrays with the SDK's ``Float64`` type hints);
a client's value becomes an rcl parameter of the type the node's parameter has now.
"""

from __future__ import annotations

from typing import Any

from foxglove import Parameter, ParameterType
from rcl_interfaces.msg import Parameter as RosParameter
from rcl_interfaces.msg import ParameterType as RosType
from rcl_interfaces.msg import ParameterValue as RosValue

#: rcl parameter type -> (field of ParameterValue, element conversion, is an array, type hint)
_FROM_ROS = {
    RosType.PARAMETER_BOOL: ('bool_value', bool, False, None),
    RosType.PARAMETER_INTEGER: ('integer_value', int, False, None),
    RosType.PARAMETER_DOUBLE: ('double_value', float, False, ParameterType.Float64),
    RosType.PARAMETER_STRING: ('string_value', str, False, None),
    RosType.PARAMETER_BYTE_ARRAY: ('byte_array_value', bytes, False, None),
    RosType.PARAMETER_BOOL_ARRAY: ('bool_array_value', bool, True, None),
    RosType.PARAMETER_INTEGER_ARRAY: ('integer_array_value', int, True, None),
    RosType.PARAMETER_DOUBLE_ARRAY: ('double_array_value', float, True,
                                     ParameterType.Float64Array),
    RosType.PARAMETER_STRING_ARRAY: ('string_array_value', str, True, None),
}


def to_foxglove(key: str, value: RosValue) -> Parameter:
    """An rcl parameter value as the SDK's parameter ``key`` (no value when unset)."""
    if value.type not in _FROM_ROS:
        return Parameter(key)
    field, convert, is_array, hint = _FROM_ROS[value.type]
    raw = getattr(value, field)
    native = [convert(v) for v in raw] if is_array else convert(raw)
    return Parameter(key, value=native, type=hint)


def to_ros(name: str, value: Any, current: Parameter | None) -> RosParameter:
    """A client's value as an rcl parameter of the type the node's parameter has now.

    Raises
    ------
    ValueError
        When the value has no ROS parameter type (e.g. a list of strings and numbers).
    """
    v = RosValue()
    now = current.get_value() if current is not None else None
    if isinstance(value, bool):
        v.type, v.bool_value = RosType.PARAMETER_BOOL, value
    elif isinstance(value, (int, float)) and (isinstance(now, float) or isinstance(value, float)):
        v.type, v.double_value = RosType.PARAMETER_DOUBLE, float(value)
    elif isinstance(value, int):
        v.type, v.integer_value = RosType.PARAMETER_INTEGER, value
    elif isinstance(value, str):
        v.type, v.string_value = RosType.PARAMETER_STRING, value
    elif isinstance(value, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                         for x in value):
        if isinstance(now, list) and now and isinstance(now[0], float) \
                or any(isinstance(x, float) for x in value):
            v.type = RosType.PARAMETER_DOUBLE_ARRAY
            v.double_array_value = [float(x) for x in value]
        else:
            v.type, v.integer_array_value = RosType.PARAMETER_INTEGER_ARRAY, list(value)
    else:
        raise ValueError(f'parameter {name!r}: value {value!r} has no ROS parameter type here')
    return RosParameter(name=name, value=v)
