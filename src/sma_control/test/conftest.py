"""Fixtures of the sma_control tests."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest


@pytest.fixture
def node_factory(ros_graph):
    """ControllerNode instances in a Context of their own on the graph's domain (loopback);
    every published current_command is recorded in ``node.sent``."""
    import rclpy
    from rclpy.parameter import Parameter
    from sma_control.controller_node import ControllerNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_graph.domain_id)
    made = []

    def make(**params: Any) -> Any:
        node = ControllerNode(context=ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        node.sent = []
        publish = node.pub_command.publish

        def record(msg: Any) -> None:
            node.sent.append(np.array(msg.data))
            publish(msg)
        node.pub_command.publish = record
        made.append(node)
        return node
    yield make
    for node in made:
        node.destroy_node()
    ctx.try_shutdown()
