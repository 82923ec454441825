"""Load: a flood on an input topic does not starve the loop; the recorder under faults.

* A separate process publishes ``current_command`` (or ``setpoint/wires``) at 10x the nominal
  loop rate (2 kHz against the 200 Hz driver): the driver's ``wire_states`` keeps at least
  :data:`RATE_TOLERANCE` of the rate measured in the seconds just before the flood (counted
  from the driver's own stamps on a reliable subscription; relative, because the machine the
  suite runs on is shared), and the controller's ``current_command`` keeps pace likewise.
* The recorder on the live graph: SIGKILL, then ``recover`` gives a readable bag holding an
  unbroken prefix of ``wire_states`` up to the last flushed chunk; SIGINT gives a complete bag.
"""

from __future__ import annotations

import signal
import sys
import time
from typing import Any

import numpy as np
import pytest

pytestmark = [pytest.mark.reliability, pytest.mark.graph]

NOMINAL = 200.0          # Hz, driver publish_rate
FLOOD = 10 * NOMINAL     # Hz
RATE_TOLERANCE = 0.75    # fraction of the rate measured just before the flood that must survive
WINDOW = 3.0             # s of flood measured

FLOODER = r'''
import sys, time, rclpy
from std_msgs.msg import Float64MultiArray
from sensor_msgs.msg import JointState
topic, rate, seconds = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
rclpy.init()
node = rclpy.create_node('flooder')
if topic == 'current_command':
    pub = node.create_publisher(Float64MultiArray, topic, 10)
    msg = Float64MultiArray(data=[0.1, 0.0, 0.0])
else:
    pub = node.create_publisher(JointState, topic, 10)
    msg = JointState(name=['w1'], position=[6.95])
time.sleep(1.0)
print('flooding', flush=True)
t0 = time.perf_counter(); k = 0
while time.perf_counter() - t0 < seconds:
    pub.publish(msg); k += 1
    delay = t0 + k / rate - time.perf_counter()
    if delay > 0:
        time.sleep(delay)
print(f'sent {k} in {time.perf_counter() - t0:.2f} s', flush=True)
node.destroy_node(); rclpy.try_shutdown()
'''


def _flood(graph: Any, topic: str, seconds: float) -> Any:
    import subprocess
    from pathlib import Path
    log = Path(graph.workdir) / f'flood_{topic.replace("/", "_")}.log'
    handle = open(log, 'w')
    proc = subprocess.Popen([sys.executable, '-c', FLOODER, topic, str(FLOOD), str(seconds)],
                            env=graph.env, stdout=handle, stderr=subprocess.STDOUT)
    return proc, log


class ReliableStamps:
    """``wire_states`` on a reliable, deep subscription: (receive time, stamp [s]) pairs, so
    that a busy test process does not drop samples and mistake that for a slow driver."""

    def __init__(self, probe: Any):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        self.states: list[tuple[float, float]] = []
        probe.node.create_subscription(
            JointState, 'wire_states', self._on, QoSProfile(
                depth=1000, reliability=ReliabilityPolicy.RELIABLE))

    def _on(self, msg: Any) -> None:
        self.states.append((time.monotonic(),
                            msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec))


def _stamp_rate(states: list, t0: float, t1: float) -> float:
    """Rate [Hz] of the samples the driver stamped within wall-clock [t0, t1] [s].

    Judged on the driver's stamps (ROS time, this machine's clock), after the late ones have
    arrived: a test process starved by the same load would otherwise count its own lateness.
    """
    return len([m for m in states if t0 <= m[1] <= t1]) / (t1 - t0)


@pytest.mark.timeout(90)
def test_current_command_flood_does_not_starve_wire_states(ros_graph, probe):
    drv = ros_graph.start('sma_driver', 'driver', params={'publish_rate': NOMINAL})
    stamps = ReliableStamps(probe)
    probe.wait_states(20, timeout=30.0)
    t_q = time.time()
    ros_graph.spin_for(2.0)
    quiet = _stamp_rate(stamps.states, t_q, time.time() - 0.2)
    flooder, log = _flood(ros_graph, 'current_command', WINDOW + 1.5)
    probe.wait_for(lambda: 'flooding' in log.read_text(), timeout=20.0, message='flood')
    t0 = time.time() + 0.5
    ros_graph.spin_for(WINDOW)
    t1 = time.time()
    applied = probe.effort(0.2)[0]      # while the flood still feeds the watchdog
    flooder.wait(timeout=30.0)
    ros_graph.spin_for(0.5)             # the samples of the window still on their way
    flooded = _stamp_rate(stamps.states, t0, t1)
    sent = log.read_text()
    print(f'current_command flood: {sent.strip()}; wire_states {quiet:.1f} Hz before, '
          f'{flooded:.1f} Hz during')
    assert drv.alive()
    assert applied == pytest.approx(0.1, abs=0.01), 'flood commands not applied'
    assert flooded >= RATE_TOLERANCE * quiet, (
        f'wire_states {flooded:.1f} Hz under a {FLOOD:g} Hz flood ({sent.strip()}); '
        f'{quiet:.1f} Hz before')


@pytest.mark.timeout(120)
def test_setpoint_flood_does_not_starve_the_control_loop(ros_graph, probe):
    drv = ros_graph.start('sma_driver', 'driver', params={'publish_rate': NOMINAL})
    ctl = ros_graph.start('sma_control', 'controller')
    stamps = ReliableStamps(probe)
    probe.wait_states(20, timeout=30.0)
    probe.wait_for(lambda: len(probe.commands) > 20, timeout=30.0, message='controller up')
    t_q, w_q = time.monotonic(), time.time()
    ros_graph.spin_for(2.0)
    quiet = _stamp_rate(stamps.states, w_q, time.time() - 0.2)
    quiet_cmd = len([t for t, _ in probe.commands if t >= t_q]) / (time.monotonic() - t_q)
    flooder, log = _flood(ros_graph, 'setpoint/wires', WINDOW + 1.5)
    probe.wait_for(lambda: 'flooding' in log.read_text(), timeout=20.0, message='flood')
    t0, w0 = time.monotonic() + 0.5, time.time() + 0.5
    ros_graph.spin_for(WINDOW)
    t1, w1 = time.monotonic(), time.time()
    flooder.wait(timeout=30.0)
    ros_graph.spin_for(0.5)             # the samples of the window still on their way
    assert drv.alive() and ctl.alive()
    rate = _stamp_rate(stamps.states, w0, w1)
    commands = [t for t, _ in probe.commands if t0 <= t <= t1]
    cmd_rate = len(commands) / (t1 - t0)
    print(f'setpoint flood: {log.read_text().strip()}; wire_states {quiet:.1f} -> {rate:.1f} '
          f'Hz, current_command {quiet_cmd:.1f} -> {cmd_rate:.1f} Hz')
    assert rate >= RATE_TOLERANCE * quiet, f'wire_states {rate:.1f} Hz, {quiet:.1f} Hz before'
    assert cmd_rate >= RATE_TOLERANCE * quiet_cmd, (
        f'controller commanded at {cmd_rate:.1f} Hz under a {FLOOD:g} Hz setpoint flood '
        f'({log.read_text().strip()}), {quiet_cmd:.1f} Hz before')
    assert probe.commands[-1][1][0] > 0.04, 'the flooded setpoint is not being tracked'


# recorder --------------------------------------------------------------------------------
def _exe(name: str) -> str:
    from ament_index_python.packages import get_package_prefix
    from pathlib import Path
    return str(Path(get_package_prefix('sma_bringup')) / 'lib' / 'sma_bringup' / name)


def _read_stamps(bag: Any) -> list[float]:
    from rosbags.highlevel import AnyReader
    out = []
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/wire_states']
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            out.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
    return out


@pytest.mark.timeout(120)
@pytest.mark.parametrize('sig', [signal.SIGKILL, signal.SIGINT], ids=['sigkill', 'sigint'])
def test_recorder_killed_or_interrupted_leaves_a_readable_bag(ros_graph, probe, tmp_path, sig):
    ros_graph.start('sma_driver', 'driver', params={'publish_rate': NOMINAL})
    probe.wait_states(10, timeout=30.0)
    bag = tmp_path / 'run'
    rec = ros_graph.start('sma_bringup', 'record', '-o', str(bag), '--topics', 'wire_states',
                          '/diagnostics', '--flush-interval', '0.3')
    rec.wait_for_output(r'ready: recording 2 topic', timeout=40.0)
    t_ready = time.monotonic()
    probe.hold([0.2, 0.0, 0.0], 2.5)
    t_sig = time.monotonic()
    if sig == signal.SIGKILL:
        rec.kill()
        assert not (bag / 'metadata.yaml').exists()
        result = ros_graph.run([_exe('recover'), str(bag)], timeout=60.0)
        assert result.returncode == 0, result.stdout + result.stderr
    else:
        assert rec.stop(sig=signal.SIGINT, timeout=20.0) == 0, rec.output()[-2000:]
    assert (bag / 'metadata.yaml').exists()
    stamps = np.array(_read_stamps(bag))
    seen = np.array([m[1] for m in probe.states if t_ready + 0.2 <= m[0] <= t_sig - 0.8])
    assert stamps.size > 100, stamps.size
    assert np.all(np.diff(stamps) > 0), 'bag stamps out of order'
    # an unbroken prefix: a gap between consecutive samples beyond a few periods is one the
    # driver made (a stall of the driver on a loaded machine), not samples the recorder lost
    published = np.array([m[1] for m in probe.states])
    for a, b in zip(stamps[:-1], stamps[1:]):
        if b - a >= 20.0 / NOMINAL:
            inside = published[(published > a + 1e-6) & (published < b - 1e-6)]
            assert inside.size == 0, (f'bag gap of {b - a:.3f} s misses {inside.size} samples '
                                      f'the driver published')
    # everything the probe saw after the ready line and well before the signal is in the bag
    missing = np.setdiff1d(np.round(seen, 6), np.round(stamps, 6))
    assert missing.size == 0, f'{missing.size} of {seen.size} samples missing'
    if sig == signal.SIGINT:
        assert stamps[-1] >= probe.since(t_sig - 0.3)[0][1], 'the tail before SIGINT is lost'
    play = ros_graph.run([_exe('play'), str(bag), '--rate', '20'], timeout=60.0)
    assert play.returncode == 0, play.stdout + play.stderr
