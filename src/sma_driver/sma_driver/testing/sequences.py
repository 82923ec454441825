"""A fixed command sequence run against a started driver, for comparing backends.

Usage, with the ``ros_graph`` fixture of :mod:`sma_common.testing.graph`::

    from sma_driver.testing import sequences
    ...
    summary = sequences.run_standard_sequence(ros_graph, n_wires=3)
    sequences.check_standard_summary(summary, sensing_current=0.02)

The sequence (goergen_3wire-sized, but any robot with >= 1 wire and max_channels_on >= 1 works):
idle 0.4 s; 0.45 A on the first wire for 1.5 s (re-sent at 20 Hz); a NaN command (must be
rejected, the 0.45 A stays); silence for ``command_timeout`` + 0.4 s (the watchdog must end the
current). The summary holds the observed ``wire_states`` figures of each phase.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

ON_CURRENT = 0.45       # A on the first wire: enough to transform it within 1.5 s


class WireStatesProbe:
    """Subscribes to ``wire_states`` (sensor-data QoS, as a consumer would) and keeps them."""

    def __init__(self, graph: Any, topic: str = 'wire_states', name: str = 'seq_probe'):
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        self.graph = graph
        self.node = graph.node(name)
        self.messages: list[tuple[float, list[str], np.ndarray, np.ndarray]] = []
        self.node.create_subscription(JointState, topic, self._on_msg, qos_profile_sensor_data)
        self.pub = self.node.create_publisher(Float64MultiArray, 'current_command', 10)
        self._cmd_type = Float64MultiArray

    def _on_msg(self, msg: Any) -> None:
        self.messages.append((time.monotonic(), list(msg.name), np.array(msg.position),
                              np.array(msg.effort)))

    def send(self, currents: Any) -> None:
        """Publish one ``current_command`` [A]."""
        self.pub.publish(self._cmd_type(data=[float(c) for c in currents]))

    def since(self, t0: float) -> list[tuple[float, list[str], np.ndarray, np.ndarray]]:
        """Messages received after monotonic time ``t0``."""
        return [m for m in self.messages if m[0] >= t0]

    def hold(self, currents: Any | None, seconds: float, rate: float = 20.0) -> float:
        """Spin for ``seconds``, re-sending ``currents`` at ``rate`` (None: send nothing)."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            if currents is not None:
                self.send(currents)
            self.graph.spin_for(1.0 / rate)
        return t0


def _mean(rows: list, field: int, column: int, last: float | None = None) -> float:
    if last is not None and rows:
        rows = [r for r in rows if r[0] >= rows[-1][0] - last]
    vals = [r[field][column] for r in rows if math.isfinite(r[field][column])]
    return float(np.mean(vals)) if vals else math.nan


def run_standard_sequence(graph: Any, n_wires: int, command_timeout: float = 0.5,
                          probe: WireStatesProbe | None = None) -> dict[str, Any]:
    """Run the sequence against an active driver; return the observed figures.

    Returns
    -------
    dict
        ``names``; ``rate`` [Hz] of wire_states; ``idle_effort`` (n,) [A]; ``on_effort`` (n,) [A]
        (mean of the last 0.3 s with 0.45 A on wire 0); ``r_on_start``/``r_on_end`` [Ω] of wire 0
        (first/last 0.2 s of the on phase); ``reject_effort`` [A] of wire 0 after the NaN
        command; ``watchdog_effort`` (n,) [A] after the silence.
    """
    probe = probe or WireStatesProbe(graph)
    graph.spin_until(lambda: len(probe.messages) > 5, timeout=20.0, message='wire_states')
    t_idle = probe.hold(None, 0.4)
    idle = probe.since(t_idle)
    on_cmd = [ON_CURRENT] + [0.0] * (n_wires - 1)
    t_on = probe.hold(on_cmd, 1.5)
    on = probe.since(t_on)
    probe.send([math.nan] * n_wires)
    t_rej = time.monotonic()
    graph.spin_for(0.15)
    rejected = probe.since(t_rej)
    graph.spin_for(command_timeout + 0.4)
    t_wd = time.monotonic() - 0.2
    wd = probe.since(t_wd)
    span = idle[-1][0] - idle[0][0] if len(idle) > 1 else math.nan
    return {
        'names': idle[-1][1] if idle else [],
        'rate': (len(idle) - 1) / span if span and span > 0 else math.nan,
        'idle_effort': np.array([_mean(idle, 3, k) for k in range(n_wires)]),
        'on_effort': np.array([_mean(on, 3, k, last=0.3) for k in range(n_wires)]),
        'r_on_start': _mean([r for r in on if r[0] < on[0][0] + 0.2], 2, 0) if on else math.nan,
        'r_on_end': _mean(on, 2, 0, last=0.2),
        'reject_effort': _mean(rejected, 3, 0),
        'watchdog_effort': np.array([_mean(wd, 3, k) for k in range(n_wires)]),
    }


def check_standard_summary(summary: dict[str, Any], sensing_current: float,
                           atol: float = 0.01) -> None:
    """Assert the behaviour every backend must show for the standard sequence.

    Effort within ``atol`` [A] of what the driver applies; the heated wire's resistance moves
    by at least 0.3 % (it heats into its transformation; on a loaded machine the real-time
    physics may lag, so only the change, not its sign, is asserted here).
    """
    n = len(summary['idle_effort'])
    np.testing.assert_allclose(summary['idle_effort'], sensing_current, atol=atol)
    expected_on = np.array([ON_CURRENT] + [sensing_current] * (n - 1))
    np.testing.assert_allclose(summary['on_effort'], expected_on, atol=atol)
    change = abs(summary['r_on_end'] / summary['r_on_start'] - 1.0)
    assert change > 0.003, summary
    np.testing.assert_allclose(summary['reject_effort'], ON_CURRENT, atol=atol)
    np.testing.assert_allclose(summary['watchdog_effort'], sensing_current, atol=atol)
