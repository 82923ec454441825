"""Replay each reference bag's inputs into fresh controller and kinematics processes.

The bag's ``wire_states`` and ``setpoint/sections`` are played (``ros2 run sma_bringup play``,
recorded timing) into a freshly started controller and kinematics node; what they publish is
compared with what the bag recorded:

- ``wire_strain`` and ``sections`` are stamped with the stamp of the wire_states sample they
  come from, and the controller steps on those stamps (not on arrival time), so they are matched
  by header stamp. The self-sensing map has filter state, so the first ``WARMUP`` s after the
  first matched stamp are skipped; afterwards they must agree within ``STRAIN_ATOL``; a
  section's kappa within the kappa that a strain difference of ``STRAIN_ATOL`` can make at the
  recorded shape (``STRAIN_ATOL / max |d eps / d kappa|`` over its wires, at least
  ``KAPPA_ATOL``): near straight, a chord-guided fish wire barely changes length with kappa.
  The controller subscribes wire_states best effort: a sample dropped on either run changes
  the filter for a few time constants, so a small fraction of samples (``MAX_OUTLIERS``) may
  differ.
- ``current_command`` depends on PID integrator state and carries no stamp, and in a replay the
  commands act on no plant (the loop is open), so integrators drift apart once a setpoint change
  lands one sample earlier or later: it is compared as a distribution, the mean current per wire
  within ``CURRENT_ATOL`` plus ``CURRENT_RTOL`` of the recorded mean, not sample by sample. The
  mean is over time, each command held until the next as the driver holds it (the bag's
  receive times, the probe's arrival times): the controller commands at ``idle_rate`` while no
  setpoint is held, so a mean over messages would weigh the idle spans by the rate then.

A failure names the topic, the field, the time and the expected and received values.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import yaml

BAGS = Path(__file__).resolve().parents[1] / 'bags'
BAG_DIRS = sorted(p for p in BAGS.iterdir() if (p / 'metadata.yaml').is_file())
BAG_PARAMS = [pytest.param(p, id=p.name) for p in BAG_DIRS]
WARMUP = 1.0            # s
STRAIN_ATOL = 2e-3      # 1
KAPPA_ATOL = 0.5        # 1/m
CURRENT_ATOL = 0.05     # A, mean per wire
CURRENT_RTOL = 0.25     # of the recorded mean per wire
MAX_OUTLIERS = 0.2      # fraction of matched samples


def _held_mean(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Mean over time of ``values`` (one row per command), each held from its time [s] to
    the next one's (the last row ends the span)."""
    hold = np.diff(np.asarray(times, float))
    assert hold.size and hold.sum() > 0.0, 'current_command: fewer than two commands'
    return (values[:-1] * hold[:, None]).sum(axis=0) / hold.sum()


def _recorded(bag: Path) -> tuple[str, dict[str, dict[int, np.ndarray]], dict[str, np.ndarray]]:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    robot = meta['custom_data']['robot']
    stamped: dict[str, dict[int, np.ndarray]] = {'/wire_strain': {}, '/sections': {}}
    commands: list[np.ndarray] = []
    command_times: list[float] = []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections
                 if c.topic in ('/wire_strain', '/sections', '/current_command')]
        for conn, received, data in reader.messages(connections=conns):
            msg = reader.deserialize(data, conn.msgtype)
            if conn.topic == '/current_command':
                commands.append(np.asarray(msg.data, float))
                command_times.append(received * 1e-9)
            else:
                ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
                stamped[conn.topic][ns] = np.asarray(msg.position, float)
    return robot, stamped, {'/current_command': np.array(commands),
                            'times': np.array(command_times)}


def _kappa_tolerance(description, sections: np.ndarray) -> np.ndarray:
    """Per section, the kappa [1/m] a strain error of STRAIN_ATOL can cause at this shape."""
    from sma_kinematics.arc import Arc
    from sma_kinematics.mappings import wire_strains

    arcs = [Arc(*sections[3 * i:3 * i + 3]) for i in range(len(description.sections))]
    base = wire_strains(description, arcs)
    out = np.full(len(arcs), KAPPA_ATOL)
    for i, arc in enumerate(arcs):
        h = 1e-3 * max(1.0, abs(arc.kappa))
        bumped = list(arcs)
        bumped[i] = Arc(arc.kappa + h, arc.phi, arc.length)
        slope = np.max(np.abs(wire_strains(description, bumped) - base)) / h
        if slope > 0.0:
            out[i] = max(KAPPA_ATOL, STRAIN_ATOL / slope)
    return out


def _compare(topic: str, expected: dict[int, np.ndarray], got: dict[int, np.ndarray],
             atol, names: list[str]) -> None:
    """``atol``: a tolerance, or a function of the stamp giving one per field."""
    common = sorted(set(expected) & set(got))
    assert common, f'{topic}: no sample of the replay matched a recorded stamp'
    t0 = common[0]
    rows = [k for k in common if (k - t0) * 1e-9 >= WARMUP]
    if not rows:
        return
    bad = []
    for k in rows:
        e, g = expected[k], got[k]
        both = np.isfinite(e) & np.isfinite(g)
        diff = np.where(both, np.abs(e - g), np.where(np.isfinite(e) == np.isfinite(g), 0,
                                                      np.inf))
        tol = atol(k) if callable(atol) else atol
        if np.any(diff > tol):
            j = int(np.argmax(diff))
            bad.append(f'{topic} field {names[j] if j < len(names) else j} at '
                       f't = {(k - t0) * 1e-9:.3f} s: expected {e[j]!r}, got {g[j]!r}')
    assert len(bad) <= MAX_OUTLIERS * len(rows), (
        f'{len(bad)} of {len(rows)} samples differ beyond tolerance:\n' + '\n'.join(bad[:10]))


@pytest.mark.graph
@pytest.mark.timeout(120)
@pytest.mark.parametrize('bag', BAG_PARAMS)
def test_replay_reproduces_strains_sections_and_commands(ros_graph, bag):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from sma_bringup.sim import node_args, params_file_for
    from sma_description import load_robot

    robot, recorded, commands = _recorded(bag)
    description = load_robot(robot)
    args = node_args(robot, params_file_for(robot))
    ros_graph.start('sma_control', 'controller', *args)
    ros_graph.start('sma_kinematics', 'kinematics', *args)
    node = ros_graph.node('replay_probe')
    got: dict[str, dict[int, np.ndarray]] = {'/wire_strain': {}, '/sections': {}}
    got_cmd: list[np.ndarray] = []
    got_times: list[float] = []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)

    def keep(topic):
        def cb(msg):
            ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            got[topic][ns] = np.asarray(msg.position, float)
        return cb

    for topic in got:
        node.create_subscription(JointState, topic, keep(topic), qos)

    def keep_command(msg):
        got_cmd.append(np.asarray(msg.data, float))
        got_times.append(time.monotonic())

    node.create_subscription(Float64MultiArray, 'current_command', keep_command, qos)
    ros_graph.spin_until(lambda: node.count_publishers('sections') > 0
                         and node.count_publishers('wire_strain') > 0, timeout=60,
                         message='controller and kinematics up')
    player = ros_graph.start('sma_bringup', 'play', str(bag), '--topics', '/wire_states',
                             '/setpoint/sections', '--wait-for-subscribers', '30')
    ros_graph.spin_until(lambda: not player.alive(), timeout=90, message='the player to end')
    ros_graph.spin_for(1.0)
    assert player.popen.returncode == 0, player.output()[-2000:]
    _compare('wire_strain', recorded['/wire_strain'], got['/wire_strain'], STRAIN_ATOL,
             list(description.wire_ids))
    if recorded['/sections']:
        kappa_cols = [f'{s}/kappa' for s in description.section_ids]
        names = [f'{s}/{f}' for s in description.section_ids for f in ('kappa', 'phi', 'length')]
        idx = [names.index(c) for c in kappa_cols]
        sections = recorded['/sections']
        _compare('sections', {k: v[idx] for k, v in sections.items()},
                 {k: v[idx] for k, v in got['/sections'].items()},
                 lambda k: _kappa_tolerance(description, sections[k]), kappa_cols)
    expected_cmd = commands['/current_command']
    assert got_cmd, 'current_command: nothing received from the replayed controller'
    mean_e = _held_mean(commands['times'], expected_cmd)
    mean_g = _held_mean(np.array(got_times), np.array(got_cmd))
    for j, w in enumerate(description.wire_ids):
        assert abs(mean_e[j] - mean_g[j]) <= CURRENT_ATOL + CURRENT_RTOL * abs(mean_e[j]), (
            f'current_command field {w}: mean over the run expected {mean_e[j]:.4f} A, got '
            f'{mean_g[j]:.4f} A')
