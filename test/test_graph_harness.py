"""The graph test harness itself: private domains, loopback-only discovery, real DDS, cleanup."""

from __future__ import annotations

import signal
import sys
import textwrap

import pytest

from sma_common.testing.graph import NodeProcess, RosGraph

TALKER = textwrap.dedent('''
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from std_msgs.msg import Float64MultiArray
    rclpy.init()
    node = rclpy.create_node('talker')
    pub = node.create_publisher(Float64MultiArray, 'current_command', 10)
    def tick():
        pub.publish(Float64MultiArray(data=[0.1, 0.2, 0.3]))
    node.create_timer(0.05, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        # rclpy's SIGINT handler shuts the context down; the signal surfaces as either
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
''')


def test_graphs_get_distinct_domains_confined_to_loopback(tmp_path):
    first, second = RosGraph(tmp_path), RosGraph(tmp_path)
    try:
        assert first.domain_id != second.domain_id
        for graph in (first, second):
            assert graph.env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
            assert graph.env['ROS_DOMAIN_ID'] == str(graph.domain_id)
    finally:
        first.shutdown()
        second.shutdown()


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_message_crosses_processes_and_process_stops_on_sigint(ros_graph, tmp_path):
    from std_msgs.msg import Float64MultiArray

    talker = NodeProcess([sys.executable, '-c', TALKER], ros_graph.env, tmp_path / 'talker.log')
    ros_graph.processes.append(talker)
    received = []
    node = ros_graph.node()
    node.create_subscription(Float64MultiArray, 'current_command',
                             lambda m: received.append(list(m.data)), 10)
    ros_graph.spin_until(lambda: len(received) >= 3, timeout=20.0, message='three messages')
    assert received[-1] == pytest.approx([0.1, 0.2, 0.3])
    assert talker.stop(timeout=10.0, sig=signal.SIGINT) == 0
    assert not talker.alive()
