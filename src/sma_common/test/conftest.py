"""Fixtures of the sma_common tests: an rclpy Context for nodes made in the test process."""

from __future__ import annotations

from typing import Iterator

import pytest
import rclpy

DOMAIN_ID = 116          # below the graph tests' range (120-199), used by no process


@pytest.fixture
def context(monkeypatch: pytest.MonkeyPatch) -> Iterator[rclpy.Context]:
    """A fresh Context on :data:`DOMAIN_ID`, DDS discovery confined to loopback."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    yield ctx
    ctx.try_shutdown()
