"""The controller node's parts without ROS: the parameter table, the autotuner's lock, the
failed-wire supervisor."""

from __future__ import annotations

import math
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from sma_control.autotune import Autotuner
from sma_control.controller_parameters import (SETTING_NAMES, SETTING_PARAMETERS,
                                               build_settings, current_ceiling, declarations)
from sma_control.errors import ControlConfigError
from sma_control.loop import LoopConfig
from sma_control.supervision import WireSupervisor
from sma_description import load_robot


def _defaults(robot: str) -> tuple[object, dict]:
    d = load_robot(robot)
    base = LoopConfig.from_description(d, load_calibration=False)
    return d, {name: value for name, value, _ in declarations(SETTING_PARAMETERS, d, base)}


@pytest.mark.parametrize('robot', ['goergen_3wire', 'fish_3segment', 'atbr_tendril'])
def test_declared_defaults_build_and_ranges_are_the_checked_ones(robot):
    d, values = _defaults(robot)
    assert tuple(values) == SETTING_NAMES
    build_settings(values, d)
    ceiling = current_ceiling(d)
    base = LoopConfig.from_description(d, load_calibration=False)
    for spec, (_, _, desc) in zip(SETTING_PARAMETERS,
                                  declarations(SETTING_PARAMETERS, d, base)):
        if spec.low is None:
            assert not desc.floating_point_range
            continue
        low, high = spec.bounds(ceiling)
        (span,) = desc.floating_point_range
        assert (span.from_value, span.to_value) == (low, high)
        with pytest.raises(ControlConfigError, match=f'parameter {spec.name} must be a number'):
            build_settings({**values, spec.name: high * 1.5 + 1.0}, d)


def _autotuner(events: list[str]) -> Autotuner:
    d = load_robot('goergen_3wire')
    loop = SimpleNamespace(feed_forward=False, clear_setpoints=lambda: events.append('clear'),
                           config=SimpleNamespace(sensing=None, nominal_slope=1.0))
    log = SimpleNamespace(info=events.append, error=events.append)
    return Autotuner(loop, d, np.full(3, 6.7), log, lambda kp, ti, td: [],
                     lambda: events.append('start'), lambda: events.append('end'))


def test_autotune_refuses_a_concurrent_run_and_holds_its_parameters():
    d, values = _defaults('goergen_3wire')
    settings = build_settings({**values, 'autotune_duration': 0.5}, d)
    events: list[str] = []
    tuner = _autotuner(events)
    assert tuner.serve(settings, input_fresh=False) == (
        False, 'refused: no fresh wire_states (start the driver first)')
    first: list = []
    th = threading.Thread(target=lambda: first.append(tuner.serve(settings, True)))
    th.start()
    for _ in range(5000):
        if tuner.run is not None:
            break
        time.sleep(0.001)
    ok, message = tuner.serve(settings, True)
    assert not ok and message.startswith("refused: autotune of 'w1' already running (~")
    with pytest.raises(ControlConfigError, match=r"parameters \['kp'\] are held"):
        tuner.check_hold({'kp': 1.0})
    tuner.check_hold({'max_current': 0.5})                     # not held
    t = 0.0
    while tuner.run is not None:
        currents = tuner.step(t, np.full(3, 6.7), settings)
        assert currents[1:].tolist() == [0.0, 0.0]
        t += 0.005
    th.join(timeout=5.0)
    assert first and not first[0][0]                          # a flat record: no fit
    assert first[0][1].startswith("autotune 'w1' failed: ")
    assert 'start' in events and events[-1] == 'end'
    tuner.check_hold({'kp': 1.0})                              # free again


def test_wire_fails_after_the_timeout_while_driven_and_recovers():
    failed, recovered = [], []
    sup = WireSupervisor(['s1', 's1', 's1'], failed.append, recovered.append)
    on = np.array([0.2, 0.0, 0.0])
    r = np.array([math.nan, math.nan, 6.7])
    for k in range(30):
        sup.check(k * 0.01, r, on, 0.25)
    assert failed == [0] and 0 in sup.failed and 1 not in sup.failed   # w2 not driven
    assert sup.failed[0].startswith('failed: resistance not measurable for 0.2')
    for k in range(30, 60):
        sup.check(k * 0.01, np.full(3, 6.7), on, 0.25)
    assert recovered == [0] and not sup.failed and sup.failures == 1
