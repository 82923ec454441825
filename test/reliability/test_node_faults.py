"""Node processes killed (SIGKILL, as a crash) and restarted while the graph runs.

* Controller killed mid-motion: the driver's command watchdog brings every commanded current to
  zero within ``command_timeout`` (plus slack for DDS and the loaded machine); a new controller
  process takes over without restarting the driver.
* Kinematics killed and restarted: driver and controller keep running; the loss is reported;
  ``tip_pose`` comes back with the new process.
* Driver killed and restarted: the controller reports stale input (ERROR) and resumes.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest

pytestmark = [pytest.mark.reliability, pytest.mark.graph]

SENSING = 0.02          # A
ATOL = 0.01             # A
TIMEOUT = 0.3           # s, driver command_timeout in these tests
SLACK = 0.5             # s, DDS delivery and scheduling on a loaded 2-core machine
TARGET_R = 6.95         # Ω, w1 resistance setpoint (rest about 7.0 Ω): heats w1
CTRL = '/sma_controller: controller'


def start_loop(graph: Any, probe: Any) -> tuple[Any, Any]:
    drv = graph.start('sma_driver', 'driver', params={
        'publish_rate': 200.0, 'command_timeout': TIMEOUT})
    ctl = graph.start('sma_control', 'controller', params={'stale_timeout': 0.3})
    probe.wait_states(10, timeout=30.0)
    probe.wait_for(lambda: len(probe.commands) > 5, timeout=30.0, message='controller up')
    return drv, ctl


def drive_w1(graph: Any, probe: Any) -> None:
    """Set a w1 resistance target and wait until w1 carries well above the sensing current."""
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        probe.send_wires(['w1'], [TARGET_R])
        graph.spin_for(0.2)
        if len(probe.states) > 10 and probe.effort(0.1)[0] > 0.1:
            return
    raise AssertionError(f'w1 never driven: effort {probe.effort(0.1)}')


@pytest.mark.timeout(90)
def test_controller_killed_watchdog_zeroes_then_new_controller_resumes(ros_graph, probe):
    drv, ctl = start_loop(ros_graph, probe)
    drive_w1(ros_graph, probe)
    ctl.kill()
    t_kill = time.monotonic()
    ros_graph.spin_for(TIMEOUT + SLACK)
    # the driver keeps publishing: samples arrive after the watchdog's time (waited for, so
    # that a scheduling stall of this test process at that moment is not taken for silence)
    after = t_kill + TIMEOUT + SLACK - 0.15
    probe.wait_for(lambda: len(probe.since(after)) >= 10, timeout=5.0,
                   message='wire_states after the controller died')
    late = probe.since(after)
    np.testing.assert_allclose(np.mean([m[3] for m in late], axis=0), [SENSING] * 3,
                               atol=ATOL)
    zeroed = [m[0] for m in probe.since(t_kill) if m[3][0] <= SENSING + ATOL]
    print(f'watchdog: w1 back at the sensing current {zeroed[0] - t_kill:.3f} s after the '
          f'controller was killed (command_timeout {TIMEOUT} s)')
    probe.wait_for(lambda: probe.driver_status() is not None
                   and 'watchdog' in probe.driver_status().message, timeout=5.0,
                   message='driver diagnostics name the watchdog')
    assert drv.alive()
    # a new controller, same driver process: control resumes once a setpoint is given
    ros_graph.start('sma_control', 'controller', params={'stale_timeout': 0.3})
    n = len(probe.commands)
    probe.wait_for(lambda: len(probe.commands) > n + 10, timeout=30.0,
                   message='new controller commands')
    drive_w1(ros_graph, probe)
    probe.wait_for(lambda: probe.driver_status() is not None
                   and probe.level(probe.driver_status()) == 0, timeout=10.0,
                   message='driver OK again')
    assert drv.alive() and len(ros_graph.processes) == 3


@pytest.mark.timeout(90)
def test_kinematics_killed_others_keep_running_loss_reported_recovers(ros_graph, probe):
    drv, ctl = start_loop(ros_graph, probe)
    kin = ros_graph.start('sma_kinematics', 'kinematics')
    probe.wait_for(lambda: len(probe.tips) > 10, timeout=30.0, message='tip_pose')
    kin.kill()
    t_kill = time.monotonic()
    ros_graph.spin_for(2.5)
    assert drv.alive() and ctl.alive()
    assert len(probe.since(t_kill + 0.5)) > 100, 'driver stopped publishing'
    n_cmd = len([t for t, _ in probe.commands if t > t_kill + 0.5])
    # no setpoint is held: the controller commands at its idle_rate, 20 Hz (40 in 2 s)
    assert n_cmd >= 30, f'controller stopped commanding ({n_cmd} commands in 2 s)'
    n_tips = len(probe.tips)
    ros_graph.start('sma_kinematics', 'kinematics')
    probe.wait_for(lambda: len(probe.tips) > n_tips + 10, timeout=30.0,
                   message='tip_pose from the new kinematics process')
    # The loss itself: some node must say that the strains have no consumer, or that the
    # shape output stopped. Neither the controller nor the driver watches for it.
    reported = [st for arr in probe.diags if arr.header.stamp.sec >= 0 for st in arr.status
                if ('kinematics' in st.message or 'wire_strain' in st.message
                    or 'subscriber' in st.message) and probe.level(st) >= 1]
    assert reported, ('no /diagnostics status reported the lost kinematics node; statuses '
                      f'seen: {sorted({st.name for arr in probe.diags for st in arr.status})}')


@pytest.mark.timeout(90)
def test_driver_killed_controller_reports_stale_and_resumes(ros_graph, probe):
    drv, ctl = start_loop(ros_graph, probe)
    drive_w1(ros_graph, probe)
    drv.kill()
    probe.wait_for(lambda: probe.status(CTRL) is not None
                   and probe.level(probe.status(CTRL)) == 2
                   and 'stale' in probe.status(CTRL).message, timeout=10.0,
                   message='controller ERROR: stale wire_states')
    t_stale = time.monotonic()
    ros_graph.spin_for(1.0)
    after = [c for t, c in probe.commands if t > t_stale + 0.2]
    assert not after or np.all(after[-1] == 0.0), f'commands while stale: {after[-3:]}'
    assert ctl.alive()
    drv2 = ros_graph.start('sma_driver', 'driver', params={
        'publish_rate': 200.0, 'command_timeout': TIMEOUT})
    probe.wait_states(20, timeout=30.0)
    probe.wait_for(lambda: probe.status(CTRL) is not None
                   and probe.level(probe.status(CTRL)) < 2, timeout=15.0,
                   message='controller ERROR cleared')
    # the w1 setpoint survived: w1 is driven again through the new driver
    probe.wait_for(lambda: probe.effort(0.1)[0] > 0.1, timeout=20.0,
                   message='w1 driven through the new driver')
    assert drv2.alive() and ctl.alive()
