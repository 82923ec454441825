"""An e-stop shows no stale shape, and the controller knows it from a broken wire.

goergen_3wire as three processes (sim driver, controller, kinematics), bent to a central angle
of 15 deg, then the driver's ``~/estop``: no current flows, so no resistance is measured. Within
a second ``sections`` carries NaN for the section and ``tip_pose`` is NaN (before, the last bent
shape was published at full rate while the robot straightened); the controller's status says
the driver drives no current (not "broken wire"), fails no wire and keeps its setpoint; the
kinematics status says the shape is unknown. After ``~/reset`` the shape is measured again and
the held setpoint bends the robot back, on the simulator's truth.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from sma_description import load_robot

pytestmark = [pytest.mark.reliability, pytest.mark.graph]

ALPHA = math.radians(15.0)      # rad, central angle κℓ of the bend


@pytest.mark.timeout(120)
def test_estop_publishes_the_shape_unknown_and_fails_no_wire(ros_graph, probe):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    d = load_robot('goergen_3wire')
    sec = d.sections[0]
    ros_graph.start('sma_driver', 'driver', params={'robot': d.id, 'publish_rate': 200.0})
    ros_graph.start('sma_control', 'controller', params={'robot': d.id})
    ros_graph.start('sma_kinematics', 'kinematics',
                    params={'robot': d.id, 'diagnostics_period': 0.2})
    shapes: list[tuple[float, np.ndarray]] = []
    probe.node.create_subscription(
        JointState, 'sections',
        lambda m: shapes.append((time.monotonic(), np.asarray(m.position))), 50)
    tips: list[tuple[float, object]] = []
    probe.node.create_subscription(
        PoseStamped, 'tip_pose', lambda m: tips.append((time.monotonic(), m.pose.position)), 50)
    target = [ALPHA / sec.length, 0.4]
    names = [f'{sec.id}/kappa', f'{sec.id}/phi']

    def bend() -> float:
        """Central angle [rad] of the truth's last sample."""
        return abs(float(probe.sections[-1].position[0])) * sec.length

    def hold(seconds: float) -> None:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            probe.send_sections(names, target)
            ros_graph.spin_for(0.05)

    probe.wait_for(lambda: probe.pub_sections.get_subscription_count() > 0 and shapes,
                   timeout=40.0, message='the graph up (sections arriving)')
    hold(6.0)
    assert abs(bend() - ALPHA) < math.radians(1.5), math.degrees(bend())
    sensed = shapes[-1][1]
    assert abs(sensed[0] * sec.length - ALPHA) < math.radians(3.0), sensed

    assert probe.trigger('/sma_driver/estop').success
    t_stop = time.monotonic()
    hold(2.5)
    late = [p for t, p in shapes if t - t_stop >= 1.0]
    assert len(late) > 50, len(late)                       # still published, at rate
    assert all(np.isnan(p[:3]).all() for p in late), [p[:3] for p in late[:3]]
    late_tips = [p for t, p in tips if t - t_stop >= 1.0]
    assert late_tips and all(math.isnan(p.x) and math.isnan(p.z) for p in late_tips)
    assert bend() < math.radians(3.0), math.degrees(bend())   # the robot did straighten
    ctl = probe.status('/sma_controller: controller')
    assert probe.level(ctl) == 1 and 'driver drives no current (e-stop latched' in ctl.message, \
        ctl.message
    assert 'broken wire' not in ctl.message
    said = probe.values(ctl)
    assert said['failed_wires'] == '' and said['driver'].startswith(
        'not driving: e-stop latched'), said
    said = probe.values(probe.status('/sma_kinematics: kinematics'))
    assert said['shape'] == 'unknown' and said['unknown_sections'] == 's1', said

    assert probe.trigger('/sma_driver/reset').success
    t_reset = time.monotonic()
    hold(6.0)
    back = [p for t, p in shapes if t - t_reset >= 1.0]
    assert back and not any(np.isnan(p).any() for p in back)
    assert abs(bend() - ALPHA) < math.radians(1.5), math.degrees(bend())
    ctl = probe.status('/sma_controller: controller')
    assert probe.values(ctl)['driver'] == 'driving' and probe.values(ctl)['failed_wires'] == ''
