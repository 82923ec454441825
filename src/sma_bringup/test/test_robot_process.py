"""Graph tests of ``ros2 run sma_bringup robot``: driver, controller and kinematics in one
process, seen by other processes exactly as the three processes are.

Judged over DDS from this test's own node: the node names and namespace, the contract topics
and the services; a section setpoint bends the simulated robot (its truth on ``sim/sections``)
and the kinematics node's ``sections`` follow it; a user's parameter file with a
``/**/sma_controller:`` section reaches that node only; an e-stop answers; Ctrl-C exits 0
without a traceback.
"""

from __future__ import annotations

import math
import signal
import time

import numpy as np
import pytest

from sma_description import load_robot

pytestmark = pytest.mark.graph

NS = '/robot7'
BETA = math.radians(10.0)       # rad, the fish paper's β (half the central angle) for s1


@pytest.mark.timeout(120)
def test_one_process_robot_is_the_same_graph_and_closes_the_loop(ros_graph, tmp_path):
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    d = load_robot('fish_3segment')
    mine = tmp_path / 'controller.yaml'
    mine.write_text('/**/sma_controller:\n  ros__parameters:\n'
                    '    kp: 1.25\n    hardware_id: bench-7\n')
    proc = ros_graph.start('sma_bringup', 'robot', '--robot', d.id, '--ros-args',
                           '-r', f'__ns:={NS}', '--params-file', str(mine))
    node = ros_graph.node('robot_probe')
    truth: list[dict[str, float]] = []
    shapes: list[dict[str, float]] = []
    node.create_subscription(JointState, f'{NS}/sim/sections',
                             lambda m: truth.append(dict(zip(m.name, m.position))),
                             qos_profile_sensor_data)
    node.create_subscription(JointState, f'{NS}/sections',
                             lambda m: shapes.append(dict(zip(m.name, m.position))), 50)
    pub = node.create_publisher(JointState, f'{NS}/setpoint/sections', 10)

    def names() -> set[tuple[str, str]]:
        return set(node.get_node_names_and_namespaces())

    expected = {('sma_driver', NS), ('sma_controller', NS), ('sma_kinematics', NS)}
    ros_graph.spin_until(lambda: expected <= names() and shapes and truth, timeout=60.0,
                         message='the three nodes of the robot process and their outputs')
    topics = dict(node.get_topic_names_and_types())
    for topic in ('wire_states', 'current_command', 'wire_strain', 'sections', 'tip_pose',
                  'backbone', 'markers', 'sim/sections'):
        assert f'{NS}/{topic}' in topics, topic
    services = {name for name, _ in node.get_service_names_and_types()}
    for service in ('sma_driver/estop', 'sma_driver/reset', 'sma_controller/clear',
                    'sma_controller/autotune'):
        assert f'{NS}/{service}' in services, service

    # the user's parameter file for one node reaches that node alone
    def param(target: str, name: str):
        client = node.create_client(GetParameters, f'{NS}/{target}/get_parameters')
        ros_graph.spin_until(client.service_is_ready, timeout=10.0, message=target)
        future = client.call_async(GetParameters.Request(names=[name]))
        ros_graph.spin_until(future.done, timeout=10.0, message=f'{target} {name}')
        return parameter_value_to_python(future.result().values[0])

    assert param('sma_controller', 'kp') == 1.25
    assert param('sma_controller', 'hardware_id') == 'bench-7'
    assert param('sma_kinematics', 'hardware_id') == param('sma_driver', 'hardware_id') == ''
    assert param('sma_driver', 'robot') == param('sma_kinematics', 'robot') == d.id

    sections = [f'{s}/kappa' for s in d.section_ids]
    target = [2.0 * BETA / d.section(s).length if s == 's1' else 0.0 for s in d.section_ids]
    t_end = time.monotonic() + 10.0
    while time.monotonic() < t_end:
        pub.publish(JointState(name=sections, position=target))
        ros_graph.spin_for(0.05)
    s1 = d.section('s1')
    beta_true = [row['s1/kappa'] * s1.length / 2.0 for row in truth[-40:]]
    beta_sensed = [row['s1/kappa'] * s1.length / 2.0 for row in shapes[-40:]]
    assert abs(np.mean(beta_true) - BETA) < math.radians(1.5), math.degrees(np.mean(beta_true))
    assert abs(np.mean(beta_sensed) - np.mean(beta_true)) < math.radians(2.0)

    client = node.create_client(Trigger, f'{NS}/sma_driver/estop')
    ros_graph.spin_until(client.service_is_ready, timeout=10.0, message='estop')
    future = client.call_async(Trigger.Request())
    ros_graph.spin_until(future.done, timeout=10.0, message='estop reply')
    assert future.result().success
    assert proc.stop(sig=signal.SIGINT) == 0
    out = proc.output()
    assert 'in one process' in out and 'Traceback' not in out, out[-2000:]
