"""The foxglove-sdk server listener of the bridge: client requests in, to the node.

The SDK calls it on its own threads. Subscriptions, advertisements and client messages are
queued for the node's executor thread (:meth:`FoxgloveBridge.post`); parameter reads and
writes are answered here, the thread blocking until the graph's nodes answer.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

from foxglove import Parameter
from foxglove.websocket import StatusLevel

if TYPE_CHECKING:
    from .bridge_node import FoxgloveBridge


class Listener:
    """The SDK's server listener: requests go to the node's queue; reads answer directly."""

    def __init__(self, bridge: FoxgloveBridge) -> None:
        self._bridge = bridge

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self._bridge.post('subscribe', client.id, channel.id)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        self._bridge.post('unsubscribe', client.id, channel.id)

    def on_client_advertise(self, client: Any, channel: Any) -> None:
        self._bridge.post('advertise', client.id, channel.id, channel.topic, channel.encoding,
                          channel.schema_name)

    def on_client_unadvertise(self, client: Any, client_channel_id: int) -> None:
        self._bridge.post('unadvertise', client.id, client_channel_id)

    def on_message_data(self, client: Any, client_channel_id: int, data: bytes) -> None:
        self._bridge.post('message', client.id, client_channel_id, data)

    def on_get_parameters(self, client: Any, param_names: list[str],
                          request_id: str | None = None) -> list[Parameter]:
        return self._answer(self._bridge.get_parameters_for_client, list(param_names))

    def on_set_parameters(self, client: Any, parameters: list[Parameter],
                          request_id: str | None = None) -> list[Parameter]:
        return self._answer(self._bridge.set_parameters_for_client, list(parameters))

    def _answer(self, handler: Callable[[list[Any]], list[Parameter]],
                items: list[Any]) -> list[Parameter]:
        """A parameter request's answer; a node that fails it becomes a status message."""
        try:
            return handler(items)
        except Exception as exc:
            self._bridge.status(f'parameters: {exc}', StatusLevel.Error)
            return []
