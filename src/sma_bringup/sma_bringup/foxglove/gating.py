"""What a Foxglove client may do to the robot, from the bridge's switches (pure).

Everything a client can change is off unless its switch is on: publishing (only the two
setpoint topics, which the controller validates as it validates any publisher), the driver's
e-stop service, its enable and reset services (a second switch), reading parameters and writing
those that a node accepts at run time (the node's own checks decide; the driver refuses any
value that would raise a current limit).
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass

from .config import BridgeConfig

#: The only topics a client may publish (relative: they resolve in the bridge's namespace).
PUBLISHABLE_TOPICS = ('setpoint/sections', 'setpoint/wires')
#: The type both setpoint topics carry.
SETPOINT_TYPE = 'sensor_msgs/msg/JointState'
#: The node whose services a client may call, and the nodes whose parameters it may see.
DRIVER_NODE = 'sma_driver'
PARAMETER_NODES = ('sma_driver', 'sma_controller', 'sma_kinematics')
#: Capability names of the Foxglove WebSocket protocol.
CAP_CLIENT_PUBLISH = 'clientPublish'
CAP_SERVICES = 'services'
CAP_PARAMETERS = 'parameters'


@dataclass(frozen=True)
class ServiceSpec:
    """A driver service offered to clients: its name under the driver node, and its type."""

    name: str
    type_name: str


ESTOP = ServiceSpec('estop', 'std_srvs/srv/Trigger')
ENABLE = ServiceSpec('enable', 'std_srvs/srv/SetBool')
RESET = ServiceSpec('reset', 'std_srvs/srv/Trigger')


def capabilities(config: BridgeConfig) -> list[str]:
    """The protocol capabilities the server advertises (none of them by default)."""
    caps = []
    if config.allow_publish:
        caps.append(CAP_CLIENT_PUBLISH)
    if config.allow_estop:
        caps.append(CAP_SERVICES)
    if config.allow_parameter_read:
        caps.append(CAP_PARAMETERS)
    return caps


def services(config: BridgeConfig) -> list[ServiceSpec]:
    """The driver services a client may call: e-stop, then enable and reset."""
    out = []
    if config.allow_estop:
        out.append(ESTOP)
        if config.allow_enable_reset:
            out += [ENABLE, RESET]
    return out


def check_client_channel(topic: str, encoding: str, schema_name: str,
                         publishable: frozenset[str] | set[str]) -> str:
    """Why a client's advertised channel is refused, or ``''`` when it is accepted.

    Parameters
    ----------
    topic, encoding, schema_name : str
        As the client advertised them.
    publishable : set of str
        Absolute names of the topics clients may publish (:data:`PUBLISHABLE_TOPICS` resolved).
    """
    if topic not in publishable:
        return (f'publishing on {topic!r} is not allowed (only {sorted(publishable)!r})')
    if encoding != 'cdr':
        return f'{topic!r}: encoding {encoding!r} is not accepted (only \'cdr\')'
    if schema_name not in (SETPOINT_TYPE, 'sensor_msgs/JointState'):
        return f'{topic!r}: schema {schema_name!r} is not {SETPOINT_TYPE!r}'
    return ''


def parameter_key(node: str, name: str) -> str:
    """The name a client sees for parameter ``name`` of node ``node`` (fully qualified):
    ``'/robot1/sma_driver.max_current'``, as foxglove_bridge names them."""
    return f'{node}.{name}'


def split_parameter_key(key: str, nodes: set[str] | frozenset[str]) -> tuple[str, str]:
    """``'/ns/node.param.sub'`` -> ``('/ns/node', 'param.sub')`` for one of ``nodes``.

    Raises
    ------
    KeyError
        When the key names none of ``nodes`` (the message quotes it).
    """
    for node in sorted(nodes, key=len, reverse=True):
        if key.startswith(node + '.') and len(key) > len(node) + 1:
            return node, key[len(node) + 1:]
    raise KeyError(f'parameter {key!r} belongs to none of the nodes {sorted(nodes)!r}')


def exposure_warning(config: BridgeConfig) -> str:
    """What binding beyond loopback exposes (``''`` for a loopback address)."""
    if ipaddress.ip_address(config.host).is_loopback:
        return ''
    text = (f'host {config.host!r} is not loopback: anyone who reaches port {config.port} sees '
            f'the robot (the protocol has no authentication; prefer 127.0.0.1 and ssh -L)')
    caps = capabilities(config)
    if caps:
        text += f', and may use {", ".join(caps)}'
    return text
