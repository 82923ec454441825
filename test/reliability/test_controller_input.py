"""The controller against bad input, unsafe demands and a broken wire.

* ``setpoint/sections`` and ``setpoint/wires`` with unknown names, NaN/inf, mismatched lengths,
  nothing, or out-of-range values: rejected (or, out of range, clamped) with a reason on
  ``/diagnostics``; the setpoint in force and the commands stay as they were.
* Parameter sets out of range or of the wrong type: refused with a reason; values unchanged.
* Robot description files with missing or inconsistent fields: exit 2 naming the field.
* Setpoints demanding more than the wires can take: no current above the description limit,
  neither in the command nor in the simulator's truth.
* A wire breaks (in-process driver, sim backend): the controller degrades -- it does not drive
  the healthy wires to their limits trying to make up for the lost one.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

pytestmark = [pytest.mark.reliability, pytest.mark.graph]

CTRL = '/sma_controller: controller'
LIMIT = 0.6          # A, goergen_3wire max_current
ATOL = 0.01          # A
ROBOTS = Path(__file__).resolve().parents[2] / 'src/sma_description/sma_description/robots'


BAD_SECTION_SETPOINTS = [
    ('unknown_section', ['s9/kappa'], [1.0]),
    ('unknown_field', ['s1/alpha'], [1.0]),
    ('no_slash', ['kappa'], [1.0]),
    ('nan', ['s1/kappa', 's1/phi'], [math.nan, 0.0]),
    ('inf_phi', ['s1/kappa', 's1/phi'], [1.0, math.inf]),
    ('length_mismatch', ['s1/kappa', 's1/phi'], [1.0]),
    ('empty', [], []),
    ('phi_only', ['s1/phi'], [1.0]),
]
BAD_WIRE_SETPOINTS = [
    ('unknown_wire', ['w9'], [7.0]),
    ('nan', ['w1'], [math.nan]),
    ('negative', ['w2'], [-7.0]),
    ('zero', ['w3'], [0.0]),
    ('inf', ['w1'], [math.inf]),
    ('length_mismatch', ['w1', 'w2'], [7.0]),
    ('empty', [], []),
]


@pytest.mark.timeout(120)
def test_bad_setpoints_rejected_with_reason_and_no_state_change(ros_graph, probe):
    _, ctl = probe.start_controlled()
    # a good setpoint in force first
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and probe.commands[-1][1][0] <= 0.04:
        probe.send_wires(['w1'], [6.95])
        ros_graph.spin_for(0.2)
    assert probe.commands[-1][1][0] > 0.04, 'the good setpoint is not tracked'
    count = int(probe.controller_values().get('rejected_setpoints', '0'))
    for topic, cases in (('sections', BAD_SECTION_SETPOINTS), ('wires', BAD_WIRE_SETPOINTS)):
        for name, names, position in cases:
            send = probe.send_sections if topic == 'sections' else probe.send_wires
            send(names, position)
            count += 1
            probe.wait_for(lambda: int(probe.controller_values().get(
                'rejected_setpoints', '0')) >= count, timeout=10.0,
                message=f'setpoint/{topic} {name} rejected')
            reason = probe.controller_values()['last_reject_reason']
            assert f'setpoint/{topic}' in reason, (name, reason)
    assert ctl.alive()
    # the w1 setpoint is still in force: w1 is still driven, the others are not
    ros_graph.spin_for(0.5)
    last = probe.commands[-1][1]
    assert last[0] > 0.04 and np.all(last <= LIMIT + 1e-9), last
    assert 'Traceback' not in ctl.output()


@pytest.mark.timeout(90)
def test_out_of_range_setpoints_clamped_with_a_warning(ros_graph, probe):
    _, ctl = probe.start_controlled()
    probe.send_wires(['w1'], [1.0])           # far below any reachable resistance
    probe.wait_for(lambda: probe.status(CTRL) is not None
                   and probe.level(probe.status(CTRL)) == 1
                   and 'clamp' in probe.status(CTRL).message, timeout=10.0,
                   message='setpoint/wires clamped (WARN)')
    t0 = time.monotonic()
    ros_graph.spin_for(1.5)
    sent = np.array([c for t, c in probe.commands if t > t0])
    assert sent.size and np.all(sent <= LIMIT + 1e-9), sent.max()
    assert ctl.alive()


CONTROLLER_BAD_PARAMS = [
    ('kp', -1.0), ('kp', math.nan), ('kp', 'high'),
    ('ti', -0.5), ('td', -0.1),
    ('max_current', 0.7), ('max_current', -0.1), ('max_current', math.inf),
    ('control_rate', 0.0), ('control_rate', 5000.0),
    ('stale_timeout', 0.0), ('stale_timeout', -1.0),
    ('preheat_floor_fraction', 1.5), ('preheat_pulse_current', 10.0),
    ('autotune_wire', 'w9'), ('autotune_rule', 'guess'),
    ('robot', 'fish_3segment'),
]


@pytest.mark.timeout(90)
def test_controller_refuses_bad_parameter_sets_and_keeps_values(ros_graph, probe):
    from rclpy.parameter import Parameter
    ctl = ros_graph.start('sma_control', 'controller')
    ctl.wait_for_output('control_rate', timeout=30.0)
    names = sorted({n for n, _ in CONTROLLER_BAD_PARAMS})
    before = probe.get_params('/sma_controller', names)
    accepted = []
    for name, value in CONTROLLER_BAD_PARAMS:
        result = probe.set_param_msgs('/sma_controller',
                                      [Parameter(name, value=value).to_parameter_msg()])[0]
        if result.successful:
            accepted.append((name, value))
        else:
            assert result.reason, f'{name} := {value!r}: refused without a reason'
    after = probe.get_params('/sma_controller', names)
    changed = [n for n, b, a in zip(names, before, after) if a != b]
    assert not accepted and not changed, f'accepted {accepted!r}; changed {changed!r}'
    assert ctl.alive()


def _mutate(kind: str) -> tuple[dict, str]:
    raw = yaml.safe_load((ROBOTS / 'goergen_3wire.yaml').read_text())
    if kind == 'no_sections':
        del raw['sections']
        return raw, 'sections'
    if kind == 'wire_no_angle':
        del raw['wires'][0]['angle_deg']
        return raw, 'wires[0].angle_deg'
    if kind == 'prestrain_text':
        raw['wires'][2]['prestrain'] = 'some'
        return raw, 'wires[2].prestrain'
    if kind == 'bad_mode':
        raw['mode'] = 'telepathy'
        return raw, 'mode'
    raise AssertionError(kind)


@pytest.mark.timeout(90)
def test_controller_bad_robot_description_exits_2_naming_the_field(ros_graph, tmp_path):
    procs = []
    for kind in ('no_sections', 'wire_no_angle', 'prestrain_text', 'bad_mode'):
        raw, field = _mutate(kind)
        path = tmp_path / f'{kind}.yaml'
        path.write_text(yaml.safe_dump(raw))
        procs.append((kind, field, ros_graph.start('sma_control', 'controller',
                                                   params={'robot': str(path)})))
    for kind, field, proc in procs:
        proc.popen.wait(timeout=60.0)
        lines = proc.output().strip().splitlines()
        assert proc.popen.returncode == 2, (kind, lines)
        assert len(lines) == 1 and field in lines[0], (kind, field, lines)


# demands and degradation (in-process driver: the simulator's truth) ------------------------
def _inproc_driver(inproc: Any) -> Any:
    from sma_driver.driver_node import DriverNode
    driver = inproc(DriverNode, publish_rate=200.0)
    with driver.lock:
        driver.node.trigger_configure()
        driver.node.trigger_activate()
    return driver


@pytest.mark.timeout(120)
def test_setpoints_demanding_more_never_exceed_the_limit(ros_graph, probe, inproc):
    driver = _inproc_driver(inproc)
    ctl = ros_graph.start('sma_control', 'controller', params={'stale_timeout': 0.3})
    probe.wait_states(10, timeout=30.0)
    probe.wait_for(lambda: len(probe.commands) > 10, timeout=30.0, message='controller up')
    true_max = np.zeros(3)
    t0 = time.monotonic()
    for names, position, topic in ((['s1/kappa', 's1/phi'], [1e6, 0.0], 'sections'),
                                   (['s1/kappa', 's1/phi'], [-50.0, 2.0], 'sections'),
                                   (['w1', 'w2', 'w3'], [0.1, 0.1, 0.1], 'wires')):
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            (probe.send_sections if topic == 'sections' else probe.send_wires)(names, position)
            ros_graph.spin_for(0.05)
            true_max = np.maximum(true_max, np.abs(driver.node.backend.truth().current))
    sent = np.array([c for t, c in probe.commands if t > t0])
    assert sent.size and np.all(sent <= LIMIT + 1e-9), sent.max(axis=0)
    assert np.all(true_max <= LIMIT + 1e-9), true_max
    assert np.all(probe.max_effort(t0) <= LIMIT + ATOL)
    assert ctl.alive()


@pytest.mark.timeout(120)
def test_broken_wire_controller_degrades_without_driving_others_to_limit(ros_graph, probe,
                                                                         inproc):
    driver = _inproc_driver(inproc)
    ctl = ros_graph.start('sma_control', 'controller', params={'stale_timeout': 0.3})
    probe.wait_states(10, timeout=30.0)
    probe.wait_for(lambda: len(probe.commands) > 10, timeout=30.0, message='controller up')
    # a moderate bend towards w1 (phi = 0) needs w1 only; break w1 while it is driven
    target = (['s1/kappa', 's1/phi'], [3.0, 0.0])
    end = time.monotonic() + 3.0
    while time.monotonic() < end:
        probe.send_sections(*target)
        ros_graph.spin_for(0.1)
    before = np.array([c for t, c in probe.commands if t > end - 1.0])
    assert before[:, 0].max() > 0.04, 'w1 not driven before the break'
    with driver.lock:
        driver.node.backend.break_wire('w1')
    t_break = time.monotonic()
    end = t_break + 4.0
    while time.monotonic() < end:
        probe.send_sections(*target)
        ros_graph.spin_for(0.1)
    # detected and reported by the driver
    st = probe.wire_status('w1')
    assert st is not None and probe.level(st) == 2, st
    # the controller must not push the healthy wires to their limits
    late = np.array([c for t, c in probe.commands if t > t_break + 2.0])
    assert late.size, 'no commands after the break'
    assert np.all(late[:, 1:] < 0.9 * LIMIT), (
        f'healthy w2, w3 driven up to {late[:, 1:].max(axis=0)} A after w1 broke; before: '
        f'{before[:, 1:].max(axis=0)} A')
    # and the controller says something is wrong with w1 (measurement lost)
    ctl_w1 = probe.status('/sma_controller: w1')
    assert ctl_w1 is not None and probe.level(ctl_w1) >= 1, (
        f'controller reports w1 as {ctl_w1.message if ctl_w1 else None!r} although its '
        f'resistance has been NaN for 4 s')
    assert ctl.alive()
