"""The driver's ``/diagnostics`` status read by the controller (no ROS graph)."""

from __future__ import annotations

import pytest

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from sma_control.driver_status import STATUS_MAX_AGE, DriverWatch, not_driving_reason

DRIVING = {'state': 'active', 'estop': 'False', 'enabled': 'True', 'watchdog': 'fed',
           'hardware_fault': ''}


@pytest.mark.parametrize('change, reason', [
    ({}, ''),
    ({'watchdog': 'idle'}, ''),
    ({'estop': 'True'}, 'e-stop latched'),
    ({'enabled': 'False'}, 'disabled'),
    ({'state': 'inactive'}, 'lifecycle state inactive'),
    ({'watchdog': 'expired'}, 'command watchdog expired'),
    ({'hardware_fault': 'serial: board silent'}, 'hardware fault: serial: board silent'),
    ({'estop': 'True', 'enabled': 'False'}, 'e-stop latched, disabled'),
])
def test_reason_names_every_cause_of_no_current(change, reason):
    assert not_driving_reason({**DRIVING, **change}) == reason


def _array(name: str, **values: str) -> list[DiagnosticStatus]:
    other = DiagnosticStatus(name='/robot2/sma_driver: driver', message='e-stop latched',
                             values=[KeyValue(key='estop', value='True')])
    mine = DiagnosticStatus(name=name, message='m',
                            values=[KeyValue(key=k, value=v) for k, v in values.items()])
    return [other, mine]


def test_watch_follows_its_own_driver_only_and_forgets_an_old_status():
    watch = DriverWatch('/robot1/sma_driver: driver')
    assert watch.not_driving(0.0) == '' and watch.summary(0.0) == 'no status'
    # another robot's e-stop is not this robot's
    assert not watch.take(_array('/robot1/sma_driver: driver', **DRIVING), 1.0)
    assert watch.summary(1.0) == 'driving'
    assert watch.take(_array('/robot1/sma_driver: driver', **{**DRIVING, 'estop': 'True'}), 2.0)
    assert watch.not_driving(2.5) == 'e-stop latched'
    assert watch.summary(2.5) == 'not driving: e-stop latched'
    assert not watch.take(_array('/robot1/sma_driver: driver',
                                 **{**DRIVING, 'estop': 'True'}), 3.0)    # no change
    # a driver that stopped publishing is not trusted: the wires are judged on their own
    assert watch.not_driving(3.0 + STATUS_MAX_AGE + 0.1) == ''
    assert watch.summary(3.0 + STATUS_MAX_AGE + 0.1) == 'no status'
    assert watch.take(_array('/robot1/sma_driver: driver', **DRIVING), 20.0)
    assert watch.not_driving(20.0) == ''
