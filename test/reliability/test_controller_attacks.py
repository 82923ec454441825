"""Attacks on the controller through the real executables (issue 16, controller items 1, 5, 7).

A hostile or buggy node on the same domain, with the sim driver and its ground truth
``sim/sections`` as the judge:

* item 5 -- spoofed ``wire_states`` (1e308 in position and effort, -inf and NaN currents, an
  impossible resistance) while the robot holds a section setpoint: every sample is dropped,
  counted and reported WARN; every later ``current_command`` is finite and the true shape stays
  at the setpoint.
* item 7 -- four concurrent ``~/autotune`` calls during motion while ``kp`` and
  ``autotune_wire`` are changed: one run, three refused at once with the reason, the parameter
  changes refused while it runs, and its fit to a step that does not contract the wire is
  refused instead of applied (gains read back unchanged).
* item 1 -- ``use_sim_time`` set at run time is refused; a controller started with
  ``use_sim_time:=true`` and no ``/clock`` still finds its input stale when the driver dies
  (the watch runs on the steady clock): zero commanded, ERROR reported.
"""

from __future__ import annotations

import math
import re
import time
from typing import Any

import numpy as np
import pytest

pytestmark = [pytest.mark.reliability, pytest.mark.graph]

CTRL = '/sma_controller: controller'
CONTROLLER = '/sma_controller'
SETPOINT = (['s1/kappa', 's1/phi'], [3.0, 0.0])


def _truth(probe: Any, first: int) -> np.ndarray:
    """(kappa [1/m], phi [rad]) of s1 in every sim/sections message from index ``first``."""
    rows = [dict(zip(m.name, m.position)) for m in probe.sections[first:]]
    return np.array([(r['s1/kappa'], r['s1/phi']) for r in rows])


# -- item 5 ------------------------------------------------------------------------------
SPOOFS = [('1e308', [1e308] * 3, [1e308] * 3),
          ('-inf effort', [6.7] * 3, [0.2, -math.inf, 0.2]),
          ('NaN effort', [6.7] * 3, [math.nan, 0.2, 0.2]),
          ('inf position', [math.inf, 6.7, 6.7], [0.2, 0.2, 0.2]),
          ('negative position', [6.7, -6.7, 6.7], [0.2, 0.2, 0.2])]


@pytest.mark.timeout(150)
def test_spoofed_wire_states_are_dropped_and_control_continues(ros_graph, probe):
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    _, ctl = probe.start_controlled()
    spoofer = probe.node.create_publisher(JointState, 'wire_states', qos_profile_sensor_data)
    probe.send_sections(*SETPOINT)
    ros_graph.spin_for(8.0)                        # settles (3.5-4.4 1/m, README)
    n0 = len(probe.sections)
    ros_graph.spin_for(1.5)
    before = _truth(probe, n0)
    assert 2.4 <= before[:, 0].mean() <= 4.8 and np.abs(before[:, 1]).max() < 0.3, before
    probe.wait_for(lambda: spoofer.get_subscription_count() >= 2, timeout=10.0,
                   message='the controller matched the spoofer')
    t_spoof = time.monotonic()
    n_spoof = len(probe.sections)
    warned = []
    for k, (name, position, effort) in enumerate(SPOOFS):
        msg = JointState(name=['w1', 'w2', 'w3'], position=position, effort=effort)
        msg.header.stamp = probe.node.get_clock().now().to_msg()
        deadline = time.monotonic() + 5.0
        while int(probe.controller_values().get('dropped_samples', '0')) <= k:
            assert time.monotonic() < deadline, f'spoofed sample {name!r} not reported'
            spoofer.publish(msg)                     # best effort: again if it was lost
            ros_graph.spin_for(0.4)
        st = probe.status(CTRL)
        warned.append((probe.level(st), st.message))
    ros_graph.spin_for(4.0)
    after = _truth(probe, len(probe.sections) - 300)  # the last 1.5 s (200 Hz)
    # every command after the first spoof finite, within the limit; the robot still held
    sent = np.array([c for t, c in probe.commands if t >= t_spoof])
    assert sent.shape[0] > 500 and np.all(np.isfinite(sent)), sent[~np.isfinite(sent)]
    assert np.all((sent >= 0.0) & (sent <= 0.6 + 1e-9))
    during = _truth(probe, n_spoof)
    print(f'truth kappa before {before[:, 0].mean():.3f} 1/m, during/after spoofing '
          f'{during[:, 0].min():.3f}..{during[:, 0].max():.3f}, last 1.5 s '
          f'{after[:, 0].mean():.3f} 1/m; phi max {np.abs(during[:, 1]).max():.3f} rad; '
          f'{sent.shape[0]} commands, dropped {probe.controller_values()["dropped_samples"]}')
    assert abs(after[:, 0].mean() - before[:, 0].mean()) < 0.6, (before.mean(0), after.mean(0))
    assert np.abs(during[:, 0] - before[:, 0].mean()).max() < 1.0
    assert np.abs(during[:, 1]).max() < 0.3
    # WARN with the count and the value, at each spoof
    for k, (lvl, message) in enumerate(warned):
        assert lvl == 1 and message.startswith(
            f'wire_states samples dropped as implausible: {k + 1} so far, last: '), (k, message)
    assert 'w1 resistance 1e+308 Ohm outside [3.357, 13.43] Ohm' in warned[0][1]
    assert 'w2 current -inf A' in warned[1][1] and 'w1 current nan' in warned[2][1]
    v = probe.controller_values()
    assert int(v['dropped_samples']) >= len(SPOOFS) and v['nonfinite_outputs'] == '0'
    # and OK again 2 s after the last one, the count kept
    assert 'dropped' not in probe.status(CTRL).message and probe.level(probe.status(CTRL)) == 0
    assert ctl.alive() and 'Traceback' not in ctl.output()


# -- item 7 ------------------------------------------------------------------------------
@pytest.mark.timeout(150)
def test_concurrent_autotune_one_run_parameters_held_no_impossible_fit(ros_graph, probe):
    from std_srvs.srv import Trigger

    _, ctl = probe.start_controlled(autotune_duration=3.0)
    probe.send_sections(*SETPOINT)
    ros_graph.spin_for(2.0)                            # in motion towards the setpoint
    names = ['kp', 'ti', 'td', 'autotune_wire']
    before = probe.get_params(CONTROLLER, names)
    client = probe.client(Trigger, f'{CONTROLLER}/autotune')
    ros_graph.spin_until(client.service_is_ready, timeout=15.0, message='~/autotune')
    t0 = time.monotonic()
    replies: list[tuple[float, Any]] = []
    futures = [client.call_async(Trigger.Request()) for _ in range(4)]
    for f in futures:
        f.add_done_callback(lambda fut: replies.append((time.monotonic() - t0, fut.result())))
    ros_graph.spin_until(lambda: len(replies) >= 3, timeout=10.0, message='3 replies')
    # parameters changed meanwhile: refused while the run holds them
    changes = [probe.set_param(CONTROLLER, 'kp', 5.0),
               probe.set_param(CONTROLLER, 'autotune_wire', 'w3')]
    ros_graph.spin_until(lambda: len(replies) == 4, timeout=30.0, message='the run ends')
    after = probe.get_params(CONTROLLER, names)
    for t, r in replies:
        print(f'{t:.2f} s: success={r.success}: {r.message}')
    refused = [(t, r) for t, r in replies if 'already running' in r.message]
    run = [(t, r) for t, r in replies if 'already running' not in r.message]
    assert len(refused) == 3 and len(run) == 1, replies
    for t, r in refused:
        assert not r.success and r.message.startswith("refused: autotune of 'w1' already "
                                                      "running"), r.message
        assert t < 2.0, t                              # answered at once, not queued
    assert run[0][0] >= 1.0 + 3.0                       # settle + duration
    for res, name in zip(changes, ('kp', 'autotune_wire')):
        assert not res.successful and res.reason.startswith(
            'parameters ') and 'held by the running autotune' in res.reason, (name, res.reason)
    # the default 0.3 A step stays below the Goergen wire's 0.36 A onset: the fit is
    # refused, nothing applied
    ok = [r for _, r in replies if r.success]
    assert len(ok) <= 1 and not ok, ok
    message = run[0][1].message
    assert message.startswith("autotune 'w1' failed: FOPDT fit outside physical bounds: "), \
        message
    assert re.search(r'dead time L = \S+ s outside \[0\.005, 5\] s', message) or \
        'not negative' in message, message
    assert after == before, (before, after)
    # free again after the run
    assert probe.set_param(CONTROLLER, 'kp', 70.0).successful
    assert ctl.alive() and 'Traceback' not in ctl.output()


# -- item 1 ------------------------------------------------------------------------------
@pytest.mark.timeout(90)
def test_use_sim_time_change_at_run_time_is_refused(ros_graph, probe):
    from rclpy.parameter import parameter_value_to_python

    ctl = ros_graph.start('sma_control', 'controller')
    ctl.wait_for_output('control_rate', timeout=30.0)
    res = probe.set_param(CONTROLLER, 'use_sim_time', True)
    assert not res.successful
    assert res.reason.startswith('parameter use_sim_time cannot change at run time'), res.reason
    value = probe.get_params(CONTROLLER, ['use_sim_time'])[0]
    assert parameter_value_to_python(value) is False
    assert ctl.alive()


@pytest.mark.timeout(120)
def test_stale_watch_fires_with_sim_time_and_no_clock(ros_graph, probe):
    """use_sim_time:=true and nobody publishes /clock: the node's ROS time stands still, but
    the stale watch (steady clock) commands zero and reports ERROR when the driver is killed."""
    drv, ctl = probe.start_controlled(use_sim_time=True, stale_timeout=0.3)
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and probe.commands[-1][1][0] <= 0.04:
        probe.send_wires(['w1'], [6.6])
        ros_graph.spin_for(0.2)
    assert probe.commands[-1][1][0] > 0.04, 'w1 not driven'
    stale0 = int(probe.controller_values()['stale_events'])
    drv.kill()
    t_kill = time.monotonic()
    probe.wait_for(lambda: any(t > t_kill and np.all(c == 0.0) for t, c in probe.commands),
                   timeout=5.0, message='a zero command after the driver died')
    t_zero = next(t for t, c in probe.commands if t > t_kill and np.all(c == 0.0))
    probe.wait_for(lambda: probe.level(probe.status(CTRL)) == 2
                   and probe.controller_values()['stale'] == 'true', timeout=5.0,
                   message='stale ERROR on /diagnostics')
    st = probe.status(CTRL)
    print(f'zero command {t_zero - t_kill:.3f} s after SIGKILL of the driver; {st.message!r}')
    assert t_zero - t_kill < 0.3 + 0.5, t_zero - t_kill    # stale_timeout + watch + delivery
    assert st.message.startswith('wire_states stale (no valid sample for > 0.3 s)'), st.message
    assert int(probe.values(st)['stale_events']) == stale0 + 1
    assert ctl.alive() and 'Traceback' not in ctl.output()
