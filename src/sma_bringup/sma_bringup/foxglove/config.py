"""The bridge's parameters as one validated value (pure: no rclpy, no foxglove import)."""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass

#: Loopback only unless the user says otherwise: the protocol has no authentication.
DEFAULT_HOST = '127.0.0.1'
DEFAULT_PORT = 8765
#: Messages the SDK queues per client before it drops the oldest (its default).
DEFAULT_BACKLOG = 1024
BACKLOG_RANGE = (16, 1_000_000)
DISCOVERY_PERIOD_RANGE = (0.1, 60.0)     # s
#: The topic contract: every topic the graph publishes for a user to look at, and the two
#: setpoint topics a user publishes. Relative names resolve in the bridge's namespace.
CONTRACT_TOPICS = ('wire_states', 'current_command', 'wire_strain', 'sections', 'tip_pose',
                   'backbone', 'markers', 'setpoint/sections', 'setpoint/wires',
                   'sim/sections', 'sim/tip_pose', '/diagnostics')
#: What the bridge forwards by default: the contract, and the controller's per-wire state
#: (setpoint, measurement, PID terms, mode) that the shipped layout plots.
DEFAULT_TOPICS = CONTRACT_TOPICS + ('sma_controller/state',)


class BridgeConfigError(ValueError):
    """A bridge parameter has a bad value (the message names it and quotes the value)."""


@dataclass(frozen=True)
class BridgeConfig:
    """What ``sma_foxglove`` serves, and what a client may do.

    Attributes
    ----------
    host, port : str, int
        The WebSocket server's address (port 0: any free port, printed at start).
    topics : tuple of str
        Topics forwarded to clients (relative names resolve in the node's namespace).
    allow_publish : bool
        Clients may publish ``setpoint/sections`` and ``setpoint/wires`` (nothing else).
    allow_estop : bool
        Clients may call the driver's ``~/estop``.
    allow_enable_reset : bool
        Clients may also call the driver's ``~/enable`` and ``~/reset`` (needs ``allow_estop``).
    allow_parameter_read : bool
        Clients may read the parameters of the graph's nodes.
    allow_parameter_write : bool
        Clients may set those parameters the nodes accept at run time (needs the read switch).
    message_backlog : int
        Messages queued per client before the oldest is dropped (a slow client).
    discovery_period : float
        How often the graph is searched for new topics [s].
    service_timeout : float
        How long a client's service call or parameter request waits for the node [s].
    """

    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT
    topics: tuple[str, ...] = DEFAULT_TOPICS
    allow_publish: bool = False
    allow_estop: bool = False
    allow_enable_reset: bool = False
    allow_parameter_read: bool = False
    allow_parameter_write: bool = False
    message_backlog: int = DEFAULT_BACKLOG
    discovery_period: float = 1.0
    service_timeout: float = 5.0


def validate_config(config: BridgeConfig) -> BridgeConfig:
    """Check every field and the rules between them; return ``config`` unchanged.

    Raises
    ------
    BridgeConfigError
        Naming the parameter and quoting its value (and the other value of a rule).
    """
    try:
        ipaddress.ip_address(config.host)
    except ValueError:
        raise BridgeConfigError(f'host must be an IP address to bind to (127.0.0.1 keeps the '
                                f'server on this machine), got {config.host!r}') from None
    if not 0 <= config.port <= 65535:
        raise BridgeConfigError(f'port must be within 0..65535, got {config.port!r}')
    if not config.topics:
        raise BridgeConfigError('topics must name at least one topic, got []')
    for topic in config.topics:
        if not topic or topic.endswith('/') or '//' in topic or topic.startswith('~') \
                or any(c.isspace() for c in topic):
            raise BridgeConfigError(f'topics: not a topic name: {topic!r}')
    if config.allow_enable_reset and not config.allow_estop:
        raise BridgeConfigError('allow_enable_reset true needs allow_estop true too, got '
                                'allow_estop False')
    if config.allow_parameter_write and not config.allow_parameter_read:
        raise BridgeConfigError('allow_parameter_write true needs allow_parameter_read true '
                                'too, got allow_parameter_read False')
    if not BACKLOG_RANGE[0] <= config.message_backlog <= BACKLOG_RANGE[1]:
        raise BridgeConfigError(f'message_backlog must be within {BACKLOG_RANGE!r}, got '
                                f'{config.message_backlog!r}')
    if not DISCOVERY_PERIOD_RANGE[0] <= config.discovery_period <= DISCOVERY_PERIOD_RANGE[1]:
        raise BridgeConfigError(f'discovery_period must be within {DISCOVERY_PERIOD_RANGE!r} '
                                f's, got {config.discovery_period!r}')
    if not 0.1 <= config.service_timeout <= 60.0:
        raise BridgeConfigError(f'service_timeout must be within (0.1, 60.0) s, got '
                                f'{config.service_timeout!r}')
    return config


#: One spec per parameter of the node: (name, description with units, read at start only).
#: It feeds the declarations (every one read-only: the server's address and capabilities are
#: fixed when it starts), the ``--help`` text and the README table.
PARAMETER_TEXT = {
    'host': 'address the WebSocket server binds to; 127.0.0.1 keeps it on this machine (the '
            'protocol has no authentication: tunnel with ssh -L rather than bind 0.0.0.0)',
    'port': 'TCP port of the server, 0..65535 (0: any free port, printed at start)',
    'topics': 'topics forwarded to clients (relative names resolve in the namespace); default: '
              'the topic contract and sma_controller/state',
    'allow_publish': 'clients may publish setpoint/sections and setpoint/wires (nothing else)',
    'allow_estop': 'clients may call the driver\'s ~/estop',
    'allow_enable_reset': 'clients may also call the driver\'s ~/enable and ~/reset (needs '
                          'allow_estop)',
    'allow_parameter_read': 'clients may read the parameters of sma_driver, sma_controller, '
                            'sma_kinematics',
    'allow_parameter_write': 'clients may set the parameters those nodes accept at run time '
                             '(needs allow_parameter_read; each node validates the value)',
    'message_backlog': f'messages queued per client before the oldest is dropped, '
                       f'{BACKLOG_RANGE[0]}..{BACKLOG_RANGE[1]}',
    'discovery_period': 'how often the graph is searched for new or gone topics [s]',
    'service_timeout': 'how long a client\'s service call or parameter request waits for the '
                       'node [s]',
}


def usage() -> str:
    """The ``--help`` text of ``ros2 run sma_bringup foxglove``."""
    defaults = BridgeConfig()
    lines = ['usage: foxglove [--help] [--ros-args -p NAME:=VALUE ... -r __ns:=/NS]', '',
             'Node sma_foxglove: the live graph over the Foxglove WebSocket protocol '
             '(foxglove-sdk). CDR', 'messages are forwarded unchanged with their ros2msg '
             'schemas; everything a client could', 'change is off unless switched on. Open '
             'the printed ws:// address in Foxglove', '(Open connection > Foxglove '
             'WebSocket).', '', 'parameters (all read at start):']
    for name, text in PARAMETER_TEXT.items():
        value = getattr(defaults, name)
        shown = '[' + ', '.join(value) + ']' if isinstance(value, tuple) else repr(value)
        lines.append(f'  {name} (default {shown})')
        lines.append(f'      {text}')
    return '\n'.join(lines) + '\n'
