"""The driver services a client may call, as the foxglove-sdk advertises them (pure).

Requests and responses travel as CDR, described by the ``ros2msg`` texts of the service's
request and response (:func:`sma_bag.msgdef.service_texts`, from the installed ``.srv`` file).
"""

from __future__ import annotations

import importlib

from foxglove import Schema
from foxglove.websocket import MessageSchema, ServiceSchema

from sma_bag.msgdef import service_texts


def service_class(type_name: str) -> type:
    """The Python class of the service type ``'pkg/srv/Type'``."""
    pkg, _srv, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.srv'), name)


def service_type_name(srv_type: type) -> str:
    """The ``'pkg/srv/Type'`` name of a service class."""
    module = srv_type.__module__.split('.')[0]
    return f'{module}/srv/{srv_type.__name__}'


def service_schema(type_name: str) -> ServiceSchema:
    """The SDK's schema of the service type ``'pkg/srv/Type'``: CDR with ``ros2msg`` texts."""
    request_text, response_text = service_texts(type_name)
    return ServiceSchema(
        name=type_name,
        request=MessageSchema(encoding='cdr', schema=Schema(
            name=type_name + '_Request', encoding='ros2msg', data=request_text.encode())),
        response=MessageSchema(encoding='cdr', schema=Schema(
            name=type_name + '_Response', encoding='ros2msg', data=response_text.encode())))
