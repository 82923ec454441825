"""The controller node's supervision, in-process (the node object in its own Context, its
callbacks fed directly, the simulator closing the loop): implausible ``wire_states`` samples
dropped without a trace, the last-line guard on the published current, the steady clock of the
stale-input watch under ``use_sim_time``, and ``~/autotune`` one run at a time with its
parameters held and its fit bounded (issue 16, items 1, 5 and 7; the same through the real
executables in ``test/reliability/test_controller_attacks.py``).
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sma_control.types import LoopOutput
from sma_description import load_robot
from sma_sim_hw.robot_sim import RobotSim

DT = 0.005                  # s, 200 Hz samples
WIRES = ('w1', 'w2', 'w3')
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)


def level(status: Any) -> int:
    return status.level[0] if isinstance(status.level, bytes) else int(status.level)


def values(status: Any) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _sample(stamp: float, resistance, current) -> Any:
    from sensor_msgs.msg import JointState
    msg = JointState(name=list(WIRES), position=[float(v) for v in resistance],
                     effort=[float(v) for v in current])
    sec = math.floor(stamp)
    msg.header.stamp.sec = int(sec)
    msg.header.stamp.nanosec = min(int(round((stamp - sec) * 1e9)), 999_999_999)
    return msg


def _sections(kappa: float, phi: float) -> Any:
    from sensor_msgs.msg import JointState
    return JointState(name=['s1/kappa', 's1/phi'], position=[kappa, phi])


def _closed_loop(node: Any, sim: RobotSim, seconds: float, t0: float,
                 spoof: dict[int, list] | None = None) -> float:
    """Feed ``node`` the simulator's samples for ``seconds`` and apply its commands; before
    sample k, also the spoofed messages ``spoof[k]``. Returns the last stamp."""
    t = t0
    for k in range(int(round(seconds / DT))):
        for msg in (spoof or {}).get(k, []):
            node._on_wire_states(msg)
        m = sim.measure()
        t += DT
        node._on_wire_states(_sample(t, m.resistance, m.current))
        sim.step(node._last_currents, DT)
    return t


# -- item 5: implausible samples ----------------------------------------------------------
SPOOFS = [([1e308] * 3, [1e308] * 3),                     # the attack of issue 16
          ([6.7, 6.7, 6.7], [0.2, -math.inf, 0.2]),
          ([6.7, 6.7, 6.7], [math.nan, 0.2, 0.2]),        # NaN current with a finite R
          ([-6.7, 6.7, 6.7], [0.2, 0.2, 0.2]),
          ([math.inf, math.nan, 6.7], [0.2, 0.0, 0.2])]


def test_spoofed_samples_dropped_counted_reported_and_leave_no_trace(node_factory):
    """Two controllers on identical simulators hold (κ, φ) = (3 1/m, 0); one of them also gets
    five spoofed samples (1e308 everywhere, -inf and NaN currents, a negative and an infinite
    resistance) from 1 s on. Every command the spoofed one publishes equals the clean one's,
    bit for bit (the spoofed samples publish nothing and change no state), the shape of both
    simulators is the same, and the node reports WARN with the count and the last fault."""
    from sma_control.controller_node import DROP_WARN_TIME

    clean, spoofed = node_factory(), node_factory()
    sims = [RobotSim(load_robot('goergen_3wire'), seed=5) for _ in range(2)]
    stamp = 100.0
    # stamped 0.9 of a period after the sample before: each would take the next step's slot
    # (the real sample after it then falls to the decimation); unchecked, the first one bends
    # the robot to kappa 5.8 1/m at phi = pi, the opposite side
    spoof = {200 + 10 * m: [_sample(stamp + (200 + 10 * m + 0.9) * DT, r, i)]
             for m, (r, i) in enumerate(SPOOFS)}
    for node, sim, spoof in ((clean, sims[0], None), (spoofed, sims[1], spoof)):
        node._on_section_setpoint(_sections(3.0, 0.0))
        _closed_loop(node, sim, 2.0, stamp, spoof)
    assert len(spoofed.sent) == len(clean.sent) == 400
    np.testing.assert_array_equal(np.array(spoofed.sent), np.array(clean.sent))
    assert np.all(np.isfinite(np.array(spoofed.sent)))
    assert np.array(spoofed.sent)[-100:, 0].min() > 0.15          # w1 still pulls
    kappa = [s.truth().arcs[0].kappa for s in sims]
    assert kappa[1] == kappa[0] and 2.0 < kappa[0] < 5.0, kappa
    assert spoofed.inputs.dropped == 5 and spoofed.inputs.samples == clean.inputs.samples == 400
    st = spoofed._node_status()
    assert level(st) == 1, st.message
    assert st.message.startswith('wire_states samples dropped as implausible: 5 so far, '
                                 'last: w1 resistance inf Ohm outside [3.357, 13.43] Ohm'), \
        st.message
    v = values(st)
    assert v['dropped_samples'] == '5' and v['nonfinite_outputs'] == '0'
    assert v['last_dropped_sample'].startswith('w1 resistance inf Ohm')
    assert level(clean._node_status()) == 0
    # WARN for DROP_WARN_TIME after the last drop, then OK; the count stays
    spoofed.inputs.last_drop_time -= DROP_WARN_TIME
    assert level(spoofed._node_status()) == 0
    assert values(spoofed._node_status())['dropped_samples'] == '5'


def test_only_implausible_samples_end_in_the_stale_safe_state(node_factory):
    """A wire whose every reading is impossible: no sample is valid, so after stale_timeout
    the input watch commands zero once and reports ERROR naming the dropped samples."""
    node = node_factory(stale_timeout=0.1)
    t = 50.0
    for _ in range(10):
        t += DT
        node._on_wire_states(_sample(t, [6.7, 6.7, 6.7], [0.15, 0.15, 0.15]))
    node._on_section_setpoint(_sections(3.0, 0.0))
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        t += DT
        node._on_wire_states(_sample(t, [1e308, 6.7, 6.7], [0.3, 0.15, 0.15]))
        node._watch_input()
        time.sleep(DT)
    assert node.inputs.stale and node.inputs.stale_events == 1
    np.testing.assert_array_equal(node.sent[-1], np.zeros(3))
    st = node._node_status()
    assert level(st) == 2 and 'implausible samples dropped' in st.message, st.message
    assert 'w1 resistance 1e+308 Ohm' in st.message


def test_nonfinite_output_is_replaced_by_zero_counted_and_reported(node_factory):
    """The last line of defence: a control law that returned NaN for w2 publishes 0 A there,
    the other wires as computed; ERROR for a while, counted."""
    node = node_factory()
    update = node.loop.update

    def broken(*args: Any) -> LoopOutput:
        out = update(*args)
        currents = out.currents.copy()
        currents[1] = math.nan
        return LoopOutput(currents, out.strains, out.state)
    node.loop.update = broken
    node._on_section_setpoint(_sections(3.0, 0.0))
    node._on_wire_states(_sample(10.0, [6.7] * 3, [0.15] * 3))
    node._on_wire_states(_sample(10.005, [6.7] * 3, [0.15] * 3))
    last = node.sent[-1]
    assert np.all(np.isfinite(last)) and last[1] == 0.0 and last[0] > 0.0, last
    assert node.output_guard.nonfinite_outputs == 2
    st = node._node_status()
    assert level(st) == 2 and st.message == 'non-finite current for w2 replaced by 0 A (2 so far)'
    assert values(st)['nonfinite_outputs'] == '2'


_SAMPLES = st.lists(st.tuples(st.lists(ANY_FLOAT, min_size=3, max_size=3),
                              st.lists(ANY_FLOAT, min_size=3, max_size=3),
                              st.floats(-0.02, 0.05)),              # stamp step [s]
                    min_size=1, max_size=12)


@pytest.mark.timeout(300)
def test_property_node_never_publishes_a_nonfinite_current(node_factory):
    """Any sequence of samples -- arbitrary floats, stamps stepping back and forth -- between
    valid ones of a held setpoint: every published current is finite and within [0, 0.6] A,
    and no callback raises."""
    node = node_factory()
    sim = RobotSim(load_robot('goergen_3wire'), seed=8)
    node._on_section_setpoint(_sections(3.0, 0.0))
    t = [_closed_loop(node, sim, 0.5, 200.0)]

    @settings(max_examples=40, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(samples=_SAMPLES)
    def check(samples):
        step = node.errors.guard('wire_states', node._on_wire_states, node._step_failed)
        start = len(node.sent)
        for r, i, dt in samples:
            t[0] += dt
            step(_sample(max(t[0], 0.0), r, i))
            m = sim.measure()
            t[0] += DT
            step(_sample(t[0], m.resistance, m.current))
            sim.step(node._last_currents, DT)
        for _ in range(2):          # valid samples a period apart: one of them is due
            m = sim.measure()
            t[0] += DT
            step(_sample(t[0], m.resistance, m.current))
            sim.step(node._last_currents, DT)
        sent = np.array(node.sent[start:])
        assert sent.size and np.all(np.isfinite(sent)), sent
        assert np.all((sent >= 0.0) & (sent <= 0.6 + 1e-12)), sent
        assert node.errors.count == 0, node.errors.last
    check()


# -- item 1: steady clock, use_sim_time ------------------------------------------------------
def test_use_sim_time_change_is_refused_at_run_time(node_factory):
    from rclpy.parameter import Parameter
    node = node_factory()
    res = node.set_parameters([Parameter('use_sim_time', value=True)])[0]
    assert not res.successful
    assert res.reason.startswith('parameter use_sim_time cannot change at run time (it is '
                                 'False)'), res.reason
    assert node.get_parameter('use_sim_time').value is False
    assert node.set_parameters([Parameter('use_sim_time', value=False)])[0].successful
    started = node_factory(use_sim_time=True)
    assert not started.set_parameters([Parameter('use_sim_time', value=False)])[0].successful


def test_stale_watch_runs_on_the_steady_clock_with_sim_time_and_no_clock(node_factory):
    """use_sim_time true and no /clock: ROS time stands at 0, yet the input watch (a timer on
    the steady clock) finds the input stale 0.1 s after the last sample, commands zero once and
    reports ERROR; the diagnostics timer keeps publishing."""
    from rclpy.clock import ClockType
    from rclpy.executors import SingleThreadedExecutor

    node = node_factory(use_sim_time=True, stale_timeout=0.1, calibration='none')
    assert node.get_clock().now().nanoseconds == 0
    assert node._stale_timer.clock.clock_type == ClockType.STEADY_TIME
    diags = []
    publish = node.pub_diag.publish
    node.pub_diag.publish = lambda msg: (diags.append(msg), publish(msg))
    node._on_wire_setpoint(__import__('sensor_msgs.msg', fromlist=['JointState']).JointState(
        name=['w1'], position=[6.6]))
    for k in range(20):
        node._on_wire_states(_sample(30.0 + k * DT, [6.7] * 3, [0.15] * 3))
    assert node.sent[-1][0] > 0.0
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 1.3:
        executor.spin_once(timeout_sec=0.02)
    executor.remove_node(node)
    executor.shutdown()
    assert node.inputs.stale and node.inputs.stale_events == 1
    np.testing.assert_array_equal(node.sent[-1], np.zeros(3))
    st = node._node_status()
    assert level(st) == 2 and st.message.startswith('wire_states stale'), st.message
    assert diags, 'no /diagnostics from the steady-clock timer'


# -- item 7: autotune ----------------------------------------------------------------------
def _feed_until(node: Any, sim: RobotSim, t: list[float], done: Any, limit: float) -> None:
    """Samples of ``sim`` into ``node`` (stamp time, not wall time) until ``done()``."""
    end = t[0] + limit
    while not done() and t[0] < end:
        m = sim.measure()
        t[0] += DT
        node._on_wire_states(_sample(t[0], m.resistance, m.current))
        sim.step(node._last_currents, DT)


def _concurrent_autotune(node: Any, calls: int = 4) -> tuple[list, list[threading.Thread]]:
    from std_srvs.srv import Trigger
    results: list = [None] * calls
    barrier = threading.Barrier(calls)

    def call(k: int) -> None:
        barrier.wait()
        results[k] = node._on_autotune(Trigger.Request(), Trigger.Response())
    threads = [threading.Thread(target=call, args=(k,), daemon=True) for k in range(calls)]
    for th in threads:
        th.start()
    return results, threads


def test_autotune_one_run_at_a_time_parameters_held_fit_bounded(node_factory):
    """Four concurrent ~/autotune calls: one runs, three are refused at once with the reason.
    During the run kp and autotune_wire are refused (held), max_current is applied. The
    default 0.3 A step does not reach the Goergen wire's 0.36 A onset: the fit is outside the
    physical bounds, refused with the reason, gains unchanged. A 0.45 A step then fits
    (L, T within bounds) and its gains are set."""
    from rclpy.parameter import Parameter

    node = node_factory(autotune_wire='w2', autotune_duration=3.0)
    sim = RobotSim(load_robot('goergen_3wire'), seed=9)
    t = [300.0]
    _feed_until(node, sim, t, lambda: False, 0.2)
    gains0 = [node.get_parameter(n).value for n in ('kp', 'ti', 'td')]
    results, threads = _concurrent_autotune(node)
    deadline = time.monotonic() + 10.0
    while sum(r is not None for r in results) < 3 and time.monotonic() < deadline:
        time.sleep(0.01)
    refused = [r for r in results if r is not None]
    assert len(refused) == 3, results
    for r in refused:
        assert not r.success
        assert r.message.startswith("refused: autotune of 'w2' already running (~"), r.message
        assert r.message.endswith('s left); one run at a time')
    _feed_until(node, sim, t, lambda: node.autotuner.run is not None
                and node.autotuner.run.start is not None, 1.0)
    _feed_until(node, sim, t, lambda: False, 0.5)
    held = node.set_parameters([Parameter('kp', value=5.0)])[0]
    assert not held.successful and held.reason.startswith(
        "parameters ['kp'] are held by the running autotune of 'w2' until it ends"), held.reason
    assert not node.set_parameters([Parameter('autotune_wire', value='w3')])[0].successful
    assert node.set_parameters([Parameter('max_current', value=0.55)])[0].successful
    _feed_until(node, sim, t, lambda: node.autotuner.run is None, 10.0)
    for th in threads:
        th.join(timeout=10.0)
    done = [r for r in results if r not in refused]
    assert len(done) == 1 and not done[0].success
    assert done[0].message.startswith("autotune 'w2' failed: FOPDT fit outside physical "
                                      "bounds: "), done[0].message
    assert 'gains unchanged (kp = 80, ti = 0.4 s, td = 0.05 s)' in done[0].message
    assert [node.get_parameter(n).value for n in ('kp', 'ti', 'td')] == gains0
    assert node.get_parameter('autotune_wire').value == 'w2'
    # after the run the parameters are free again; a step that contracts the wire fits
    assert node.set_parameters([Parameter('max_current', value=0.6),
                                Parameter('autotune_step', value=0.45)])[0].successful
    _feed_until(node, sim, t, lambda: False, 1.0)
    results, threads = _concurrent_autotune(node, calls=1)
    _feed_until(node, sim, t, lambda: results[0] is not None, 10.0)
    threads[0].join(timeout=10.0)
    res = results[0]
    print(f'refused: {done[0].message}\napplied: {res.message}')
    assert res.success, res.message
    assert res.message.endswith('; set as parameters kp, ti, td'), res.message
    import re
    m = re.search(r'L = ([0-9.e+-]+) s, T = ([0-9.e+-]+) s .* kp = ([0-9.e+-]+) A/strain',
                  res.message)
    assert m, res.message
    dead, tau, kp = (float(g) for g in m.groups())
    assert 0.005 <= dead <= 5.0 and 0.02 <= tau <= 20.0, res.message
    assert node.get_parameter('kp').value == pytest.approx(kp, rel=1e-4)
