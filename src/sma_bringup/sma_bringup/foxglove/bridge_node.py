"""Node ``sma_foxglove``: the graph's topics on a foxglove-sdk WebSocket server.

Forwarding (the hot path): every wanted topic found in the graph is advertised as a ``cdr``
channel with its ``ros2msg`` schema; while at least one client subscribes to it, a raw
(serialised) ROS subscription feeds it. A forwarding thread waits on those subscriptions in
one rcl wait set and hands each message's bytes, untouched, with the middleware's receive
time, to the SDK (which queues them per client: a slow client loses its oldest messages, it
does not hold the graph up). No message is deserialised on this path.

Client requests (subscribe, advertise, publish) arrive on the SDK's threads; they are queued
and handled in the executor's thread, in order. Service calls and parameter requests block
the SDK's thread until the node answers (at most ``service_timeout``).

The forwarding thread is :mod:`.forwarder`, the SDK's listener :mod:`.listener`; the service
schemas and the parameter value conversions are :mod:`.service_schemas` and
:mod:`.parameter_values`.
"""

from __future__ import annotations

import queue
import threading
from dataclasses import fields
from functools import partial
from typing import Any, Callable

import foxglove
from foxglove import Channel, Parameter, Schema
from foxglove.websocket import Capability, Service, StatusLevel
from rcl_interfaces.msg import ParameterEvent
from rcl_interfaces.msg import ParameterType as RosType
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from sma_common.parameters import descriptor

from sma_bag import qos as bq
from sma_bag.errors import BagError
from sma_bag.ros import RawWaitSet, from_rclpy, message_class, to_rclpy

from .channels import ChannelSpec, channel_spec, select_topics
from .config import PARAMETER_TEXT, BridgeConfig, validate_config
from .forwarder import TAKE_DEPTH, Forwarder, log_function
from .gating import (CAP_CLIENT_PUBLISH, CAP_PARAMETERS, CAP_SERVICES, DRIVER_NODE,
                     PARAMETER_NODES, PUBLISHABLE_TOPICS, capabilities, check_client_channel,
                     exposure_warning, parameter_key, services, split_parameter_key)
from .listener import Listener
from .parameter_values import to_foxglove, to_ros
from .service_schemas import service_class, service_schema, service_type_name

NODE_NAME = 'sma_foxglove'
_CAPABILITY = {CAP_CLIENT_PUBLISH: Capability.ClientPublish, CAP_SERVICES: Capability.Services,
               CAP_PARAMETERS: Capability.Parameters}
_KINDS = {bool: RosType.PARAMETER_BOOL, int: RosType.PARAMETER_INTEGER,
          float: RosType.PARAMETER_DOUBLE, str: RosType.PARAMETER_STRING,
          tuple: RosType.PARAMETER_STRING_ARRAY}


class _Topic:
    """A forwarded topic: its channel, and its ROS subscription while a client subscribes."""

    def __init__(self, spec: ChannelSpec, channel: Channel) -> None:
        self.spec = spec
        self.channel = channel
        self.clients: set[int] = set()
        self.subscription: Any = None


class FoxgloveBridge(Node):
    """The bridge node (module docstring). Raises BridgeConfigError for a bad parameter."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.config = validate_config(self._declare_parameters())
        cfg = self.config
        self._wanted = {self.resolve_topic_name(t) for t in cfg.topics}
        self._publishable = frozenset(self.resolve_topic_name(t) for t in PUBLISHABLE_TOPICS)
        ns = self.get_namespace().rstrip('/')
        self._param_nodes = {f'{ns}/{n}': n for n in PARAMETER_NODES}
        self._topics: dict[str, _Topic] = {}
        self._by_channel: dict[int, _Topic] = {}
        self._client_channels: dict[tuple[int, int], Any] = {}    # -> publisher or None
        self._setpoint_publishers: dict[str, Any] = {}
        self._requests: queue.SimpleQueue[tuple[Any, ...]] = queue.SimpleQueue()
        self.refused_publish = 0
        self.forwarded_publish = 0
        self._sdk_context = foxglove.Context()
        self._forwarder = Forwarder(partial(RawWaitSet, self.context))
        self._wake = self.create_guard_condition(self._handle_requests)
        self._service_clients = self._make_service_clients(ns)
        self._param_clients = self._make_parameter_clients() if cfg.allow_parameter_read \
            else {}
        self._read_only: dict[str, bool] = {}
        if cfg.allow_parameter_read:
            # parameter changes reach subscribed clients as they happen (the SDK sends each
            # value only to the clients that subscribed to its name)
            self.create_subscription(ParameterEvent, '/parameter_events',
                                     self._on_parameter_event,
                                     QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.server = foxglove.start_server(
            name=f'{NODE_NAME} {self.get_fully_qualified_name()}', host=cfg.host,
            port=cfg.port, capabilities=[_CAPABILITY[c] for c in capabilities(cfg)],
            server_listener=Listener(self), supported_encodings=['cdr'],
            services=self._sdk_services(), context=self._sdk_context,
            message_backlog_size=cfg.message_backlog)
        self.url = f'ws://{cfg.host}:{self.server.port}'
        self.create_timer(cfg.discovery_period, self.discover)
        self.discover()
        caps = capabilities(cfg) or ['none (view only)']
        if exposure_warning(cfg):
            self.get_logger().warning(exposure_warning(cfg))
        self.get_logger().info(f'serving on {self.url} (capabilities: {", ".join(caps)}); '
                               f'open it in Foxglove: Open connection > Foxglove WebSocket, or '
                               f'in the web app: {self.server.app_url()}')

    # parameters ----------------------------------------------------------------------------
    def _declare_parameters(self) -> BridgeConfig:
        values: dict[str, Any] = {}
        for f in fields(BridgeConfig):
            default = f.default
            kind = _KINDS[type(default)]
            value = self.declare_parameter(
                f.name, list(default) if isinstance(default, tuple) else default,
                descriptor(PARAMETER_TEXT[f.name], kind, read_only=True)).value
            values[f.name] = tuple(value) if isinstance(default, tuple) else value
        return BridgeConfig(**values)

    # discovery and subscriptions (executor thread) -------------------------------------------
    def discover(self) -> None:
        """Advertise wanted topics that appeared; remove the channels of topics that left."""
        found, warnings = select_topics(self.get_topic_names_and_types(), self._wanted)
        for text in warnings:
            self.get_logger().warning(text, throttle_duration_sec=60.0)
        present = dict(found)
        for name, type_name in found:
            if name in self._topics and self._topics[name].spec.type_name == type_name:
                continue
            if name in self._topics:
                self._remove_topic(name)
            try:
                spec = channel_spec(name, type_name)
                message_class(type_name)
            except BagError as exc:
                self.get_logger().warning(f'not forwarding {name!r}: {exc}',
                                          throttle_duration_sec=60.0)
                continue
            schema = Schema(name=type_name, encoding=spec.schema_encoding, data=spec.schema)
            channel = Channel(name, message_encoding=spec.message_encoding,
                              context=self._sdk_context, schema=schema)
            topic = _Topic(spec, channel)
            self._topics[name] = topic
            self._by_channel[channel.id()] = topic
            self.get_logger().info(f'advertised {name} [{type_name}]')
        for name in [n for n in self._topics if n not in present]:
            self._remove_topic(name)
            self.get_logger().info(f'{name} left the graph: channel removed')

    def _remove_topic(self, name: str) -> None:
        topic = self._topics.pop(name)
        self._by_channel.pop(topic.channel.id(), None)
        retired = [topic.subscription] if topic.subscription is not None else []
        topic.subscription = None
        topic.channel.close()
        self._update_forwarder(retired)

    def _subscribe(self, topic: _Topic) -> None:
        name, type_name = topic.spec.topic, topic.spec.type_name
        infos = [i for i in self.get_publishers_info_by_topic(name)
                 if i.topic_type == type_name and i.node_name != NODE_NAME]
        offers = [from_rclpy(i.qos_profile) for i in infos]
        request, _warnings = bq.adapt_request_to_offers(offers)
        sub = self.create_subscription(message_class(type_name), name, _no_callback,
                                       to_rclpy(request, depth=TAKE_DEPTH), raw=True)
        # taken from and destroyed by the forwarding thread: the executor must not see it (nor
        # its QoS event handlers, which its destruction destroys too)
        self._subscriptions.remove(sub)
        for handler in sub.event_handlers:
            self.remove_waitable(handler)
        topic.subscription = sub
        self._update_forwarder([])
        self.get_logger().info(f'forwarding {name} ({request.reliability}, '
                               f'{len(infos)} publisher(s))')

    def _update_forwarder(self, retired: list[Any]) -> None:
        routes = {t.subscription: log_function(t.channel) for t in self._topics.values()
                  if t.subscription is not None}
        self._forwarder.replace(routes, retired)

    # requests from the server's threads ---------------------------------------------------
    def post(self, *request: Any) -> None:
        """Queue a client request for the executor's thread (called on the SDK's threads)."""
        self._requests.put(request)
        self._wake.trigger()

    def _handle_requests(self) -> None:
        while True:
            try:
                request = self._requests.get_nowait()
            except queue.Empty:
                return
            try:
                getattr(self, '_on_' + request[0])(*request[1:])
            except Exception as exc:     # a bad request never stops the bridge
                self.get_logger().error(f'client request {request[0]!r} failed: {exc!r}',
                                        throttle_duration_sec=5.0)

    def _on_subscribe(self, client_id: int, channel_id: int) -> None:
        topic = self._by_channel.get(channel_id)
        if topic is None:
            return
        topic.clients.add(client_id)
        if topic.subscription is None:
            self._subscribe(topic)

    def _on_unsubscribe(self, client_id: int, channel_id: int) -> None:
        topic = self._by_channel.get(channel_id)
        if topic is None:
            return
        topic.clients.discard(client_id)
        if not topic.clients and topic.subscription is not None:
            retired = [topic.subscription]
            topic.subscription = None
            self._update_forwarder(retired)
            self.get_logger().info(f'no client subscribes to {topic.spec.topic}: stopped')

    def _on_advertise(self, client_id: int, channel_id: int, topic: str, encoding: str,
                      schema_name: str) -> None:
        reason = check_client_channel(topic, encoding, schema_name, self._publishable)
        if reason:
            self._client_channels[(client_id, channel_id)] = None
            self.status(f'refused: {reason}', StatusLevel.Error)
            self.get_logger().warning(f'client {client_id}: {reason}')
            return
        if topic not in self._setpoint_publishers:
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
            self._setpoint_publishers[topic] = self.create_publisher(JointState, topic, qos)
        self._client_channels[(client_id, channel_id)] = self._setpoint_publishers[topic]
        self.get_logger().info(f'client {client_id} publishes on {topic}')

    def _on_unadvertise(self, client_id: int, channel_id: int) -> None:
        self._client_channels.pop((client_id, channel_id), None)

    def _on_message(self, client_id: int, channel_id: int, data: bytes) -> None:
        publisher = self._client_channels.get((client_id, channel_id))
        if publisher is None:
            self.refused_publish += 1
            return
        try:
            # client input, not the hot path: a message that does not decode as a
            # JointState never reaches the controller
            deserialize_message(data, JointState)
        except Exception as exc:
            self.refused_publish += 1
            self.status(f'refused a message on {publisher.topic_name}: not a '
                        f'sensor_msgs/msg/JointState in CDR ({exc})', StatusLevel.Error)
            return
        publisher.publish(data)
        self.forwarded_publish += 1

    def status(self, text: str, level: Any) -> None:
        """Send ``text`` to every client as a status message of ``level``."""
        self.server.publish_status(text, level)

    # services ------------------------------------------------------------------------------
    def _make_service_clients(self, ns: str) -> dict[str, tuple[Any, type]]:
        out = {}
        for spec in services(self.config):
            srv_type = service_class(spec.type_name)
            name = f'{ns}/{DRIVER_NODE}/{spec.name}'
            out[name] = (self.create_client(srv_type, name), srv_type)
        return out

    def _sdk_services(self) -> list[Service] | None:
        if not self._service_clients:
            return None
        out = []
        for name, (_client, srv_type) in self._service_clients.items():
            schema = service_schema(service_type_name(srv_type))
            out.append(Service(name, schema=schema, handler=self._service_handler(name)))
        return out

    def _service_handler(self, name: str) -> Callable[[Any], bytes]:
        client, srv_type = self._service_clients[name]

        def handle(request: Any) -> bytes:
            try:
                ros_request = deserialize_message(request.payload, srv_type.Request)
            except Exception:
                if srv_type.Request.get_fields_and_field_types():
                    raise ValueError(f'{name}: the request is not a CDR '
                                     f'{service_type_name(srv_type)} request') from None
                ros_request = srv_type.Request()      # an empty request: any payload
            self.get_logger().info(f'client {request.client_id} calls {name}')
            response = self._call(client, ros_request, name)
            return serialize_message(response)
        return handle

    def _call(self, client: Any, request: Any, name: str) -> Any:
        """Call a ROS service from an SDK thread; the executor's thread delivers the answer."""
        if not client.service_is_ready():
            raise RuntimeError(f'{name} is not available (is the node running?)')
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(self.config.service_timeout):
            client.remove_pending_request(future)
            raise TimeoutError(f'{name} did not answer within {self.config.service_timeout:g} s')
        result = future.result()
        if result is None:
            raise RuntimeError(f'{name} failed: {future.exception()!r}')
        return result

    # parameters of the graph's nodes ----------------------------------------------------------
    def _make_parameter_clients(self) -> dict[str, dict[str, Any]]:
        out = {}
        for node in self._param_nodes:
            kinds = {'list': ListParameters, 'get': GetParameters,
                     'describe': DescribeParameters}
            if self.config.allow_parameter_write:
                kinds['set'] = SetParameters
            out[node] = {k: self.create_client(t, f'{node}/{k}_parameters')
                         for k, t in kinds.items()}
        return out

    def get_parameters_for_client(self, names: list[str]) -> list[Parameter]:
        """The requested parameters (all of every node's when ``names`` is empty)."""
        wanted: dict[str, list[str] | None] = {}
        if not names:
            wanted = {node: None for node in self._param_clients}
        for key in names:
            try:
                node, name = split_parameter_key(key, set(self._param_clients))
            except KeyError:
                continue
            if wanted.get(node, []) is not None:
                wanted.setdefault(node, []).append(name)
        out: list[Parameter] = []
        for node, node_names in wanted.items():
            clients = self._param_clients[node]
            if not clients['get'].service_is_ready():
                continue
            if node_names is None:
                listed = self._call(clients['list'], ListParameters.Request(), node)
                node_names = sorted(listed.result.names)
                described = self._call(clients['describe'],
                                       DescribeParameters.Request(names=node_names), node)
                for d in described.descriptors:
                    self._read_only[parameter_key(node, d.name)] = bool(d.read_only)
            values = self._call(clients['get'], GetParameters.Request(names=node_names), node)
            for name, value in zip(node_names, values.values):
                out.append(to_foxglove(parameter_key(node, name), value))
        return out

    def set_parameters_for_client(self, parameters: list[Parameter]) -> list[Parameter]:
        """Set what the nodes accept; the values afterwards (refusals as status messages)."""
        keys = [p.name for p in parameters]
        if not self.config.allow_parameter_write:
            self.status('refused: parameter writes are off on this bridge '
                        '(allow_parameter_write false)', StatusLevel.Error)
            return self.get_parameters_for_client(keys)
        for param in parameters:
            try:
                node, name = split_parameter_key(param.name, set(self._param_clients))
            except KeyError as exc:
                self.status(f'refused: {exc.args[0]}', StatusLevel.Error)
                continue
            if param.name not in self._read_only:
                self._describe(node, name)
            if self._read_only.get(param.name, True):
                self.status(f'refused: {param.name} is read-only (fixed when {node} starts)',
                            StatusLevel.Error)
                continue
            current = self.get_parameters_for_client([param.name])
            ros_param = to_ros(name, param.get_value(), current[0] if current else None)
            result = self._call(self._param_clients[node]['set'],
                                SetParameters.Request(parameters=[ros_param]), node)
            outcome = result.results[0]
            if not outcome.successful:
                self.status(f'refused by {node}: {param.name}: {outcome.reason}',
                            StatusLevel.Error)
            self.get_logger().info(f'client sets {param.name} = {param.get_value()!r}: '
                                   f'{"done" if outcome.successful else outcome.reason}')
        return self.get_parameters_for_client(keys)

    def _on_parameter_event(self, event: ParameterEvent) -> None:
        if event.node not in self._param_clients:
            return
        changed = [to_foxglove(parameter_key(event.node, p.name), p.value)
                   for p in list(event.new_parameters) + list(event.changed_parameters)]
        if changed:
            self.server.publish_parameter_values(changed)

    def _describe(self, node: str, name: str) -> None:
        described = self._call(self._param_clients[node]['describe'],
                               DescribeParameters.Request(names=[name]), node)
        for d in described.descriptors:
            self._read_only[parameter_key(node, d.name)] = bool(d.read_only)

    # shutdown ------------------------------------------------------------------------------
    def destroy_node(self) -> None:
        """Stop the server (clients see it close) and the forwarding thread, then the node."""
        self.server.stop()
        self._forwarder.close()
        self.get_logger().info(f'stopped: {self._forwarder.forwarded} messages forwarded, '
                               f'{self.forwarded_publish} client messages published, '
                               f'{self.refused_publish} refused')
        super().destroy_node()


def _no_callback(_msg: Any) -> None:
    """Forwarded subscriptions are taken from by the forwarding thread; never called."""
