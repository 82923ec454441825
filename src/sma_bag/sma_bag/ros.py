"""The rclpy side of the bag tools: QoS conversion, message classes, raw take in a wait set.

This is the only module of the bag subpackage that imports rclpy.
"""

from __future__ import annotations

import importlib
from typing import Any, Sequence

from rclpy.duration import Duration
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from . import qos as bq
from .errors import MessageDefinitionError

_HISTORY = {v: k for k, v in bq.HISTORY.items()}
_RELIABILITY = {v: k for k, v in bq.RELIABILITY.items()}
_DURABILITY = {v: k for k, v in bq.DURABILITY.items()}
_LIVELINESS = {v: k for k, v in bq.LIVELINESS.items()}


def from_rclpy(profile: QoSProfile) -> bq.QosProfile:
    """An rclpy QoS profile (e.g. a publisher's, from endpoint info) as a bag QoS profile."""
    return bq.QosProfile(
        history=bq.HISTORY.get(int(profile.history), 'unknown'),
        depth=int(profile.depth),
        reliability=bq.RELIABILITY.get(int(profile.reliability), 'unknown'),
        durability=bq.DURABILITY.get(int(profile.durability), 'unknown'),
        deadline=min(int(profile.deadline.nanoseconds), bq.INFINITE_NS),
        lifespan=min(int(profile.lifespan.nanoseconds), bq.INFINITE_NS),
        liveliness=bq.LIVELINESS.get(int(profile.liveliness), 'unknown'),
        liveliness_lease_duration=min(int(profile.liveliness_lease_duration.nanoseconds),
                                      bq.INFINITE_NS),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def to_rclpy(profile: bq.QosProfile, *, depth: int | None = None) -> QoSProfile:
    """A bag QoS profile as an rclpy profile usable for a publisher or subscription.

    ``unknown`` policies (as publishers report history) become rmw's defaults, and the history
    becomes ``keep_last`` with ``depth`` (or the profile's depth, at least 1).
    """
    history = profile.history
    if history in ('unknown', 'system_default'):
        history = 'keep_last'
    kwargs: dict[str, Any] = {
        'history': HistoryPolicy(_HISTORY[history]),
        'depth': max(1, depth if depth is not None else profile.depth or bq.DEFAULT_DEPTH),
        'reliability': ReliabilityPolicy(_RELIABILITY[_known(profile.reliability)]),
        'durability': DurabilityPolicy(_DURABILITY[_known(profile.durability)]),
        'liveliness': LivelinessPolicy(_LIVELINESS[_known(profile.liveliness)]),
        'avoid_ros_namespace_conventions': profile.avoid_ros_namespace_conventions,
    }
    for name in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        ns = getattr(profile, name)
        if ns < bq.INFINITE_NS:
            kwargs[name] = Duration(nanoseconds=ns)
    return QoSProfile(**kwargs)


def _known(policy: str) -> str:
    return 'system_default' if policy == 'unknown' else policy


#: Interface kinds whose types are recorded as topics: messages, service events
#: (``pkg/srv/Type_Event`` on ``<service>/_service_event``) and action topics.
INTERFACE_KINDS = ('msg', 'srv', 'action')


def message_class(type_name: str) -> type:
    """The Python class of ``pkg/msg/Type``, ``pkg/srv/Type_Event`` or ``pkg/action/Type_...``."""
    parts = type_name.split('/')
    if len(parts) != 3 or parts[1] not in INTERFACE_KINDS or not all(parts):
        raise MessageDefinitionError(f"not a message type name: {type_name!r} "
                                     f"(expected 'pkg/msg/Type' or 'pkg/srv/Type_Event')")
    try:
        module = importlib.import_module(f'{parts[0]}.{parts[1]}')
        return getattr(module, parts[2])
    except (ImportError, AttributeError):
        raise MessageDefinitionError(f'message type {type_name!r} is not installed') from None


class RawWaitSet:
    """Wait on many raw subscriptions at once and take their messages without an executor.

    rclpy's executors wrap every message in a task; at several kHz that costs more than the
    recording itself. This waits in rcl's wait set directly (as ``rclpy.wait_for_message``
    does) and takes serialised messages with their message info.
    """

    def __init__(self, context: Any, subscriptions: Sequence[Any]) -> None:
        self._subs = list(subscriptions)
        self._wait_set = _rclpy.WaitSet(len(self._subs), 0, 0, 0, 0, 0, context.handle)
        self._by_pointer = {sub.handle.pointer: sub for sub in self._subs}

    def wait(self, timeout_s: float) -> list[Any]:
        """Subscriptions with messages ready, after waiting at most ``timeout_s`` seconds."""
        ws = self._wait_set
        ws.clear_entities()
        for sub in self._subs:
            ws.add_subscription(sub.handle)
        ws.wait(int(max(timeout_s, 0.0) * 1e9))
        ready = ws.get_ready_entities('subscription')
        return [self._by_pointer[p] for p in ready if p in self._by_pointer]

    @staticmethod
    def take(sub: Any) -> tuple[bytes, dict[str, Any]] | None:
        """One serialised message and its info dict, or None when none is waiting."""
        return sub.handle.take_message(sub.msg_type, True)
