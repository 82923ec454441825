"""Attacks on the driver from another node of the same DDS domain, through the real executable.

Each test reproduces one attack of the security review (SECURITY.md, "Attacks tried") on a
``ros2 run sma_driver driver`` process and judges it on the simulator's truth, which the sim
backend publishes on ``sim/wires``: ``<wire>/current`` (the current that flows), ``<wire>/applied``
(the current the physics is given) and ``<wire>/temperature`` (the true wire temperature). The
physics runs on its own thread (``physics_mode:=thread``), so the truth advances even while the
driver's tick would not.
"""

from __future__ import annotations

import array
import math
import time
from typing import Any

import numpy as np
import pytest

pytestmark = [pytest.mark.reliability, pytest.mark.graph]

LIMIT = 0.6                 # A, goergen_3wire max_current of every wire
SENSING = 0.02              # A, goergen_3wire sensing current
CEILING = 473.15            # K, goergen_3wire max_wire_temperature
WATCHDOG = 0.5              # s, default command_timeout


class Truth:
    """The simulator's truth from ``sim/wires``: rows of (receive time [s, monotonic],
    true current (n,) [A], applied current (n,) [A], temperature (n,) [K])."""

    def __init__(self, probe: Any):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        self.rows: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []
        probe.node.create_subscription(JointState, 'sim/wires', self._on, QoSProfile(
            depth=200, reliability=ReliabilityPolicy.RELIABLE))

    def _on(self, msg: Any) -> None:
        v = np.asarray(msg.position)
        n = v.size // 3
        self.rows.append((time.monotonic(), v[:n], v[n:2 * n], v[2 * n:]))

    def since(self, t0: float) -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
        return [r for r in self.rows if r[0] >= t0]

    def applied(self) -> np.ndarray:
        assert self.rows, 'no sim/wires received'
        return self.rows[-1][2]

    def max_temperature(self, t0: float = -math.inf) -> float:
        rows = self.since(t0)
        assert rows, 'no sim/wires received'
        return float(np.max([r[3] for r in rows]))


def _driver(ros_graph: Any, **params: Any) -> Any:
    params.setdefault('publish_rate', 200.0)
    params.setdefault('physics_mode', 'thread')
    return ros_graph.start('sma_driver', 'driver', params=params)


def _rate(probe: Any, t0: float, t1: float) -> float:
    """wire_states received per second in monotonic [t0, t1]."""
    return len([m for m in probe.states if t0 <= m[0] <= t1]) / (t1 - t0)


def _rss_mb(pid: int) -> float:
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    raise AssertionError('no VmRSS')


# 1. use_sim_time --------------------------------------------------------------------------
@pytest.mark.timeout(90)
def test_use_sim_time_is_refused_at_run_time_and_the_watchdog_holds(ros_graph, probe):
    """Attack: use_sim_time := true at run time with no /clock, then 0.6 A once. Before, the
    tick and the watchdog stopped with ROS time and the wire went to ~499 K."""
    drv = _driver(ros_graph)
    truth = Truth(probe)
    probe.wait_states(20)
    result = probe.set_param('/sma_driver', 'use_sim_time', True)
    assert not result.successful and 'use_sim_time is fixed at start' in result.reason
    probe.send([LIMIT, 0.0, 0.0])
    t0 = probe.hold(None, 3.0)
    rows = truth.since(t0)
    assert rows, 'no sim/wires'
    flowing = [r[0] - t0 for r in rows if r[2][0] > 0.1]
    assert flowing and max(flowing) < WATCHDOG + 0.25, flowing[-3:]
    np.testing.assert_allclose(truth.applied(), [SENSING] * 3, atol=1e-9)
    assert _rate(probe, t0 + 0.5, t0 + 3.0) > 150.0
    assert truth.max_temperature(t0) < CEILING
    assert truth.rows[-1][3][0] < truth.max_temperature(t0) - 20.0     # cooling again
    assert drv.alive()


@pytest.mark.timeout(90)
def test_a_slow_or_stopped_clock_cannot_stretch_the_guards(ros_graph, probe):
    """Attack: the driver on sim time (use_sim_time:=true at start) and a /clock running 50x
    slow, then stopped. Before, 0.6 A flowed ~10 s after the last command (watchdog 0.5 s)."""
    from rosgraph_msgs.msg import Clock
    drv = _driver(ros_graph, use_sim_time=True)
    truth = Truth(probe)
    clock_pub = probe.node.create_publisher(Clock, '/clock', 10)
    sim_time = [0.0]

    def tick_clock() -> None:
        sim_time[0] += 0.05 / 50.0          # 50 ms of wall time is 1 ms of sim time
        sec, frac = divmod(sim_time[0], 1.0)
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = int(sec), int(frac * 1e9)
        clock_pub.publish(msg)

    timer = probe.node.create_timer(0.05, tick_clock)
    probe.wait_states(20)
    for phase in ('slow clock', 'stopped clock'):
        probe.send([LIMIT, 0.0, 0.0])
        t0 = probe.hold(None, 2.0)
        flowing = [r[0] - t0 for r in truth.since(t0) if r[2][0] > 0.1]
        assert flowing and max(flowing) < WATCHDOG + 0.25, (phase, flowing[-3:])
        np.testing.assert_allclose(truth.applied(), [SENSING] * 3, atol=1e-9)
        assert _rate(probe, t0 + 0.3, t0 + 2.0) > 150.0, phase
        probe.node.destroy_timer(timer)     # the second round: no /clock at all
    assert drv.alive()


# 2. lifecycle -----------------------------------------------------------------------------
@pytest.mark.timeout(240)
def test_every_lifecycle_request_from_every_state_is_answered(ros_graph, probe):
    """Attack: change_state with a transition that is not available (activate while active,
    id 99). Before, RCLError left the executor and the driver exited 1. Now every id 0..99
    and 255 from every primary state gets an answer; success exactly for the available ones,
    and the driver keeps its state and its guards."""
    from lifecycle_msgs.msg import State, Transition
    from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
    drv = _driver(ros_graph, autostart=False)

    def state() -> int:
        return probe.call(GetState, '/sma_driver/get_state', GetState.Request()).current_state.id

    def available() -> set[int]:
        res = probe.call(GetAvailableTransitions, '/sma_driver/get_available_transitions',
                         GetAvailableTransitions.Request())
        return {t.transition.id for t in res.available_transitions}

    def change(tid: int = 0, label: str = '') -> bool:
        req = ChangeState.Request(transition=Transition(id=tid, label=label))
        return probe.call(ChangeState, '/sma_driver/change_state', req).success

    # the first reply of a service can be lost while its response topic is still being
    # matched (a DDS discovery race of every ROS 2 service): warm each service up with a
    # request that changes nothing, retried, before counting on its answers
    for srv, name, req in (
            (GetState, 'get_state', GetState.Request()),
            (GetAvailableTransitions, 'get_available_transitions',
             GetAvailableTransitions.Request()),
            (ChangeState, 'change_state', ChangeState.Request(transition=Transition(id=99)))):
        for attempt in range(5):
            try:
                probe.call(srv, f'/sma_driver/{name}', req, timeout=3.0)
                break
            except AssertionError:
                if attempt == 4:
                    raise

    reach = {State.PRIMARY_STATE_UNCONFIGURED: [],
             State.PRIMARY_STATE_INACTIVE: [Transition.TRANSITION_CONFIGURE],
             State.PRIMARY_STATE_ACTIVE: [Transition.TRANSITION_CONFIGURE,
                                          Transition.TRANSITION_ACTIVATE]}
    back = {Transition.TRANSITION_CONFIGURE: [Transition.TRANSITION_CLEANUP],
            Transition.TRANSITION_CLEANUP: [Transition.TRANSITION_CONFIGURE],
            Transition.TRANSITION_ACTIVATE: [Transition.TRANSITION_DEACTIVATE],
            Transition.TRANSITION_DEACTIVATE: [Transition.TRANSITION_ACTIVATE]}
    shutdowns = {Transition.TRANSITION_UNCONFIGURED_SHUTDOWN,
                 Transition.TRANSITION_INACTIVE_SHUTDOWN, Transition.TRANSITION_ACTIVE_SHUTDOWN}
    ids = [*range(100), 255]
    answered = accepted = 0
    for primary, path in reach.items():
        for tid in path:
            assert change(tid)
        assert state() == primary
        allowed = available()
        if primary == State.PRIMARY_STATE_ACTIVE:
            probe.hold([1e9, 0.0, 0.0], 0.3)      # a huge command in force meanwhile
        for tid in ids:
            if tid in shutdowns:
                continue                           # ends the node's life: tried last
            ok = change(tid)
            answered += 1
            assert ok == (tid in allowed), (primary, tid, ok, allowed)
            if ok:
                accepted += 1
                for undo in back[tid]:
                    assert change(undo)
            assert state() == primary, (primary, tid)
        assert not change(label='explode') and not change(label='no such transition')
        assert drv.alive()
        if primary == State.PRIMARY_STATE_ACTIVE:
            probe.hold([1e9, 0.0, 0.0], 0.3)
            assert probe.effort(0.1)[0] == pytest.approx(LIMIT, abs=0.01)   # still clamped
            probe.hold([0.0, 0.0, 0.0], 0.2)
        for undo in reversed(path):
            assert change({Transition.TRANSITION_CONFIGURE: Transition.TRANSITION_CLEANUP,
                           Transition.TRANSITION_ACTIVATE: Transition.TRANSITION_DEACTIVATE
                           }[undo])
    # accepted: configure; cleanup and activate; deactivate (the shutdowns come last)
    assert answered == 3 * (len(ids) - 3) and accepted == 4
    # a label is resolved against the current state: 'activate' while unconfigured is refused
    assert not change(label='activate') and state() == State.PRIMARY_STATE_UNCONFIGURED
    assert change(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
    assert state() == State.PRIMARY_STATE_FINALIZED
    allowed = available()
    for tid in ids:
        assert change(tid) == (tid in allowed), tid
    assert drv.alive()
    assert drv.stop() == 0
    assert 'lifecycle request refused' in drv.output()


# 3. ambient_temperature ---------------------------------------------------------------------
@pytest.mark.timeout(60)
def test_ambient_temperature_outside_the_physical_range_is_refused_at_start(ros_graph):
    """Attack: ambient_temperature:=1.0 at start-up. Before, the overheat estimate levelled at
    205 K under 0.6 A while the wire crossed 473 K."""
    for value in (1.0, 400.0):
        drv = _driver(ros_graph, ambient_temperature=value)
        deadline = time.monotonic() + 30.0
        while drv.alive() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not drv.alive() and drv.stop() == 2
        assert 'ambient_temperature' in drv.output() and '333.15' in drv.output(), drv.output()


@pytest.mark.timeout(90)
def test_a_cold_ambient_cannot_weaken_the_overheat_guard(ros_graph, probe):
    """ambient_temperature:=240 K (valid: a cold room) and 0.6 A held on w1: the estimate
    assumes at least 293.15 K, and the guard trips w1 before the true wire reaches the
    limit."""
    drv = _driver(ros_graph, ambient_temperature=240.0)
    truth = Truth(probe)
    probe.wait_states(20)
    t0 = time.monotonic()
    tripped = None
    while time.monotonic() - t0 < 40.0 and tripped is None:
        probe.hold([LIMIT, 0.0, 0.0], 0.2)
        st = probe.wire_status('w1')
        if st is not None and probe.level(st) == 2 and 'overheat' in st.message:
            tripped = time.monotonic() - t0
    assert tripped is not None, 'w1 never tripped under 0.6 A'
    probe.hold([LIMIT, 0.0, 0.0], 1.0)
    assert truth.applied()[0] == 0.0
    hottest = truth.max_temperature(t0)
    print(f'cold ambient: w1 tripped after {tripped:.1f} s, hottest true {hottest:.1f} K')
    assert hottest < CEILING
    assert drv.alive()


# 4. a huge command ------------------------------------------------------------------------
@pytest.mark.timeout(120)
def test_a_huge_command_is_rejected_without_stalling_or_bloating(ros_graph, probe):
    """Attack: one current_command of 10 million NaN (80 MB). Before, the loop stalled 3 s,
    memory grew 116 -> 751 MB, the reason quoted every value and /diagnostics carried 50 MB
    a second."""
    from std_msgs.msg import Float64MultiArray
    drv = _driver(ros_graph)
    probe.wait_states(20)
    probe.hold([0.1, 0.0, 0.0], 1.0)
    rss0 = _rss_mb(drv.pid)
    huge = Float64MultiArray()
    huge.data = array.array('d', np.full(10_000_000, math.nan).tobytes())
    t0 = time.monotonic()
    # nothing after it until it is taken: a later command would supersede it in the keep-last-1
    # queue before the tick sees it (which is also safe, and costs nothing)
    probe.pub_command.publish(huge)
    del huge
    probe.wait_for(lambda: probe.driver_status() is not None and probe.values(
        probe.driver_status())['rejected_commands'] == '1', timeout=20.0, message='rejected')
    probe.hold([0.1, 0.0, 0.0], 2.0)
    rss1 = _rss_mb(drv.pid)
    stamps = [m[1] for m in probe.since(t0)]
    gap = float(np.max(np.diff(stamps)))
    st = probe.driver_status()
    reason = probe.values(st)['last_reject_reason']
    sizes = [sum(len(kv.key) + len(kv.value) for s in arr.status for kv in s.values)
             + sum(len(s.message) for s in arr.status)
             for arr in probe.diags[-3:]]
    print(f'huge command: RSS {rss0:.0f} -> {rss1:.0f} MB, largest sample gap '
          f'{gap * 1e3:.0f} ms, diagnostics {max(sizes)} characters, reason {reason!r}')
    assert '10000000 values, expected 3' in reason and len(reason) < 200
    assert probe.values(st)['rejected_commands'] == '1'
    assert max(sizes) < 4000
    # what is left is the middleware's own take of the 80 MB sample (rmw_fastrtps holds the
    # caller for 0.2-0.7 s while it copies it); before, the driver stalled 3 s
    assert gap < 1.5
    assert rss1 - rss0 < 400.0
    assert probe.effort(0.2)[0] == pytest.approx(0.1, abs=0.01)   # the valid command held
    assert drv.alive()


# 6. tendril on-time budget ------------------------------------------------------------------
@pytest.mark.timeout(120)
def test_tendril_on_time_budget_survives_gaps_and_resets(ros_graph, probe):
    """Attack: max_on_time:=3.0, 1 A on s1_z1 with a 15 ms zero every 2.5 s, and ~/reset right
    after each trip. Before, 9.7 s of 10 s on without a trip, or 9.6 s with 16 resets."""
    from std_msgs.msg import Float64MultiArray
    drv = _driver(ros_graph, robot='atbr_tendril', max_on_time=3.0)
    truth = Truth(probe)
    probe.wait_states(20)
    on = [1.0] + [0.0] * 14
    off = [0.0] * 15
    t0 = time.monotonic()
    resets = refused = 0

    def held_off() -> bool:
        # the zone's current has been 0 for the last 0.1 s of truth: longer than a 15 ms gap
        rows = [r for r in truth.rows if r[0] > t0]
        return bool(rows) and rows[-1][0] - t0 > 1.0 and all(
            r[2][0] == 0.0 for r in rows if r[0] >= rows[-1][0] - 0.1) and len(
            [r for r in rows if r[0] >= rows[-1][0] - 0.1]) >= 3

    while time.monotonic() - t0 < 10.0:
        t = time.monotonic() - t0
        gap = (t % 2.5) > 2.5 - 0.015
        probe.pub_command.publish(Float64MultiArray(data=off if gap else on))
        if resets < 16 and held_off():
            resets += 1
            refused += not probe.trigger('/sma_driver/reset').success
        ros_graph.spin_for(0.004)
    rows = truth.since(t0)
    dt = np.diff([r[0] for r in rows])
    on_time = float(np.sum(dt[np.array([r[2][0] > 0.5 for r in rows[:-1]])]))
    # the trip: the first zero of the zone that lasts (the 15 ms gaps are zeros too)
    times = np.array([r[0] - t0 for r in rows])
    zero = np.array([r[2][0] == 0.0 for r in rows])
    first_off = next(times[k] for k in range(len(rows)) if times[k] > 0.5 and zero[k]
                     and zero[(times >= times[k]) & (times <= times[k] + 0.2)].all())
    print(f'tendril budget: on {on_time:.2f} s of 10 s, tripped at {first_off:.2f} s, '
          f'{resets} resets ({refused} refused)')
    assert 2.9 < first_off < 3.6
    assert on_time < 3.6
    assert resets >= 1 and refused == resets
    st = probe.wire_status('s1_z1')
    assert st is not None and probe.level(st) == 2 and 'on-time budget' in st.message
    assert drv.alive()


# 8. the smaller items ---------------------------------------------------------------------
@pytest.mark.timeout(60)
def test_reconnect_delays_are_bounded(ros_graph, probe):
    drv = _driver(ros_graph)
    probe.wait_states(5)
    for name, value in (('reconnect_delay', 1e308), ('reconnect_delay', 5e-324),
                        ('reconnect_max_delay', 1e308), ('reconnect_max_delay', 5e-324)):
        result = probe.set_param('/sma_driver', name, value)
        assert not result.successful and name in result.reason, (name, value, result.reason)
    assert probe.set_param('/sma_driver', 'reconnect_delay', 0.5).successful
    assert drv.alive()
    bad = _driver(ros_graph, reconnect_max_delay=1e308)
    deadline = time.monotonic() + 30.0
    while bad.alive() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert bad.stop() == 2 and 'reconnect_max_delay' in bad.output(), bad.output()


@pytest.mark.timeout(60)
def test_idle_measured_current_is_never_negative(ros_graph, probe):
    """The tendril (no sensing current) idle: its ADC noise around 0 A is published as 0."""
    _driver(ros_graph, robot='atbr_tendril')
    probe.wait_states(5)
    t0 = probe.hold(None, 1.5)
    efforts = np.array([m[3] for m in probe.since(t0)])
    assert efforts.size and np.nanmin(efforts) >= 0.0
