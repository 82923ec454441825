"""The live graph over the Foxglove WebSocket protocol (the ``foxglove`` executable).

Pure modules (no rclpy): :mod:`.config` (the bridge's parameters and their validation),
:mod:`.channels` (which topics are forwarded, and the ``cdr``/``ros2msg`` channel each gets),
:mod:`.gating` (what a client may do: the server's capabilities, the topics it may publish, the
services it may call, the parameters it may read and write), :mod:`.forwarder` (the thread
taking raw subscriptions to the server), :mod:`.listener` (the server's client events),
:mod:`.service_schemas` and :mod:`.parameter_values` (rcl <-> SDK parameter values).
:mod:`.bridge_node` is the rclpy node ``sma_foxglove`` on the foxglove-sdk server,
:mod:`.bridge_main` its process entry.
"""

from __future__ import annotations

from .channels import ChannelSpec, channel_spec, select_topics
from .config import DEFAULT_HOST, DEFAULT_PORT, BridgeConfig, BridgeConfigError, validate_config
from .gating import (PUBLISHABLE_TOPICS, ServiceSpec, capabilities, check_client_channel,
                     parameter_key, services, split_parameter_key)

__all__ = [
    'BridgeConfig', 'BridgeConfigError', 'ChannelSpec', 'DEFAULT_HOST', 'DEFAULT_PORT',
    'PUBLISHABLE_TOPICS', 'ServiceSpec', 'capabilities', 'channel_spec', 'check_client_channel',
    'parameter_key', 'select_topics', 'services', 'split_parameter_key', 'validate_config',
]
