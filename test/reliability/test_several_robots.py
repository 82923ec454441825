"""Several robots on one computer and one DDS domain: an operator tells their statuses apart.

Two fish robots, ``/robot1`` and ``/robot2`` (``-r __ns:=...``), each a simulated driver, a
controller and a kinematics node as processes. Every ``/diagnostics`` status carries its
node's fully qualified name and the task (diagnostic_updater's convention) and a
``hardware_id`` naming the robot; an e-stop of one robot shows in its statuses alone.
"""

from __future__ import annotations

import pytest

from sma_description import load_robot

pytestmark = [pytest.mark.reliability, pytest.mark.graph]

ROBOTS = ('/robot1', '/robot2')


def _expected_names(ns: str, wire_ids: list[str]) -> set[str]:
    names = {f'{ns}/sma_driver: driver', f'{ns}/sma_controller: controller',
             f'{ns}/sma_controller: kinematics', f'{ns}/sma_kinematics: kinematics'}
    for w in wire_ids:
        names |= {f'{ns}/sma_driver: {w}', f'{ns}/sma_controller: {w}'}
    return names


@pytest.mark.timeout(150)
def test_two_namespaced_robots_have_statuses_an_operator_can_tell_apart(ros_graph, probe):
    wire_ids = list(load_robot('fish_3segment').wire_ids)
    hardware = {'/robot1': 'robot1/fish_3segment', '/robot2': 'lab bench 2'}
    for ns in ROBOTS:
        extra = {} if ns == '/robot1' else {'hardware_id': hardware[ns]}
        ros_graph.start('sma_driver', 'driver', namespace=ns,
                        params={'robot': 'fish_3segment', 'publish_rate': 100.0, **extra})
        ros_graph.start('sma_control', 'controller', namespace=ns,
                        params={'robot': 'fish_3segment', 'control_rate': 100.0, **extra})
        ros_graph.start('sma_kinematics', 'kinematics', namespace=ns,
                        params={'robot': 'fish_3segment', **extra})
    expected = set().union(*(_expected_names(ns, wire_ids) for ns in ROBOTS))

    def seen() -> set[str]:
        return {st.name for arr in probe.diags for st in arr.status}

    probe.wait_for(lambda: expected <= seen(), timeout=90.0,
                   message='every status of both robots on /diagnostics')
    # nothing but these: no status without its robot's namespace
    assert seen() == expected, sorted(seen() ^ expected)
    for name in expected:
        ns = '/' + name.split('/')[1]
        assert probe.status(name).hardware_id == hardware[ns], name

    # an e-stop of robot1 shows in robot1's driver status, robot2's stays OK
    assert probe.trigger('/robot1/sma_driver/estop').success
    probe.wait_for(lambda: 'e-stop' in probe.status('/robot1/sma_driver: driver').message,
                   timeout=10.0, message="robot1's driver reporting its e-stop")
    assert probe.level(probe.status('/robot1/sma_driver: driver')) >= 1
    t_estop = len(probe.diags)
    probe.wait_for(lambda: any(st.name == '/robot2/sma_driver: driver'
                               for arr in probe.diags[t_estop:] for st in arr.status),
                   timeout=5.0, message="robot2's driver status after the e-stop")
    robot2 = probe.status('/robot2/sma_driver: driver')
    assert probe.level(robot2) == 0 and 'e-stop' not in robot2.message, robot2.message
    for name in expected - {'/robot1/sma_driver: driver'}:
        if name.startswith('/robot2/'):
            assert 'e-stop' not in probe.status(name).message, name
