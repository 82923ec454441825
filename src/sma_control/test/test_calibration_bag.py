"""Calibration from a recorded bag: written by rosbags (a third-party writer), read back by
``python -m sma_control.calibration --bag``, against the simulator's own calibration path.

The bag holds what a lab records: ``wire_states`` from the robot and a truth topic, here the
simulator's ``sim/sections`` (JointState) or the tip pose (PoseStamped, as a motion-capture
marker gives it), at the rates of the graph (200 Hz states, 50 Hz truth), stamped on the sample
time; the messages are those of a RobotSim run of the calibration sequence.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from sma_control.calibration import (calibration_currents, evaluate, preheat_floor,
                                     run_sequence)
from sma_control.errors import CalibrationError
from sma_control.recorded import record_from_bag
from sma_control.self_sensing import SelfSensing
from sma_description import load_robot

STATE_DT = 0.005       # s, the driver's 200 Hz
TRUTH_EVERY = 4        # truth at 50 Hz


def write_bag(path: Path, robot: str, seconds: float, truth: str, seed: int = 1,
              storage: str = 'mcap', namespace: str = '') -> None:
    """A rosbag2 bag of a RobotSim run of the calibration sequence (rosbags' writer)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    from sma_kinematics.transforms import tip_transform
    from sma_sim_hw.robot_sim import RobotSim

    ts = get_typestore(Stores.ROS2_JAZZY)
    JointState = ts.types['sensor_msgs/msg/JointState']
    PoseStamped = ts.types['geometry_msgs/msg/PoseStamped']
    Header = ts.types['std_msgs/msg/Header']
    Time = ts.types['builtin_interfaces/msg/Time']
    Pose = ts.types['geometry_msgs/msg/Pose']
    Point = ts.types['geometry_msgs/msg/Point']
    Quaternion = ts.types['geometry_msgs/msg/Quaternion']
    d = load_robot(robot)
    currents = calibration_currents(d, seconds, STATE_DT, seed, preheat_floor(d))
    sim = RobotSim(d, seed=seed)
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        states = w.add_connection(f'{namespace}/wire_states', JointState.__msgtype__,
                                  typestore=ts)
        if truth == 'pose':
            tconn = w.add_connection(f'{namespace}/tip_pose', PoseStamped.__msgtype__,
                                     typestore=ts)
        else:
            tconn = w.add_connection(f'{namespace}/sim/sections', JointState.__msgtype__,
                                     typestore=ts)
        t0 = 1_700_000_000.0
        for k in range(currents.shape[0]):
            sim.step(currents[k], STATE_DT)
            m = sim.measure()
            t = t0 + (k + 1) * STATE_DT
            sec = int(t)
            stamp = Time(sec=sec, nanosec=int(round((t - sec) * 1e9)))
            header = Header(stamp=stamp, frame_id='')
            msg = JointState(header=header, name=list(d.wire_ids),
                             position=np.asarray(m.resistance, dtype=np.float64),
                             velocity=np.empty(0), effort=np.asarray(m.current, np.float64))
            ns = int(t * 1e9)
            w.write(states, ns, ts.serialize_cdr(msg, JointState.__msgtype__))
            if k % TRUTH_EVERY:
                continue
            arcs = sim.truth().arcs
            if truth == 'pose':
                tip = tip_transform(d, [tuple(a) for a in arcs])[:3, 3]
                pose = PoseStamped(header=Header(stamp=stamp, frame_id=d.base_frame),
                                   pose=Pose(position=Point(x=tip[0], y=tip[1], z=tip[2]),
                                             orientation=Quaternion(x=0, y=0, z=0, w=1)))
                w.write(tconn, ns, ts.serialize_cdr(pose, PoseStamped.__msgtype__))
            else:
                names = [f'{s}/{f}' for s in d.section_ids for f in ('kappa', 'phi', 'length')]
                values = np.array([(a.kappa, a.phi, a.length) for a in arcs]).reshape(-1)
                sections = JointState(header=header, name=names, position=values,
                                      velocity=np.empty(0), effort=np.empty(0))
                w.write(tconn, ns, ts.serialize_cdr(sections, JointState.__msgtype__))


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'sma_control.calibration', *args],
                          capture_output=True, text=True, timeout=600)


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize('robot, truth, storage', [('goergen_3wire', 'sections', 'mcap'),
                                                   ('goergen_3wire', 'pose', 'sqlite3'),
                                                   ('fish_3segment', 'sections', 'mcap')])
def test_bag_calibration_matches_the_simulator_calibration(tmp_path, robot, truth, storage):
    """The maps fitted from the bag, evaluated on an independent simulator run, are within
    50 % (+ 0.2 deg) of the bending error of the maps the simulator path fits from the same
    length of data; and the recorded strains equal the simulator's truth."""
    d = load_robot(robot)
    bag = tmp_path / 'calib'
    write_bag(bag, robot, 60.0, truth)
    out = tmp_path / 'maps.yaml'
    run = _cli('--robot', robot, '--bag', str(bag), '--output', str(out), '--json',
               '--kind', 'table', '--truth-topic', 'tip_pose' if truth == 'pose'
               else 'sim/sections')
    assert run.returncode == 0, run.stderr
    table = json.loads(run.stdout)['table']
    assert out.is_file() and 'table' in table
    floor = preheat_floor(d)
    check = run_sequence(d, calibration_currents(d, 30.0, 0.02, 77, floor), 0.02, 77)
    from_bag = evaluate(d, check, SelfSensing.from_yaml(out, d))
    sim_cal = tmp_path / 'sim.yaml'
    ref = _cli('--robot', robot, '--output', str(sim_cal), '--kind', 'table', '--duration',
               '42', '--eval-duration', '18', '--no-steady')
    assert ref.returncode == 0, ref.stderr
    from_sim = evaluate(d, check, SelfSensing.from_yaml(sim_cal, d))
    print(f'{robot} ({truth}, {storage}): bending rms from the bag '
          f'{from_bag["bending_rms_deg"]:.2f} deg, from the simulator '
          f'{from_sim["bending_rms_deg"]:.2f} deg; strain rms {from_bag["strain_rms"]:.2e} / '
          f'{from_sim["strain_rms"]:.2e}')
    assert from_bag['bending_rms_deg'] <= 1.5 * from_sim['bending_rms_deg'] + 0.2
    assert from_bag['strain_rms'] <= 1.5 * from_sim['strain_rms'] + 1e-4


def test_record_is_on_the_grid_with_the_truth_and_names_what_is_wrong(tmp_path):
    """4 s of a namespaced bag: 200 Hz states averaged onto the 50 Hz grid, the 50 Hz truth
    interpolated to it; the errors name the topic, the type or the wires."""
    d = load_robot('goergen_3wire')
    bag = tmp_path / 'b'
    write_bag(bag, 'goergen_3wire', 4.0, 'sections', namespace='/robot1')
    rec = record_from_bag(d, bag, dt=0.02)
    assert rec.t.size == pytest.approx(4.0 / 0.02 - 1, abs=2)
    assert np.all(np.isfinite(rec.current)) and np.all(rec.current >= 0.04)   # the floor
    assert rec.bending.shape == (rec.t.size, 1)
    assert np.all(np.isfinite(rec.strain)) and np.all(np.abs(rec.strain) < 0.06)
    with pytest.raises(CalibrationError, match="no topic 'sim/wires'"):
        record_from_bag(d, bag, truth_topic='sim/wires')
    with pytest.raises(CalibrationError, match="no 's1/kappa'"):
        record_from_bag(d, bag, truth_topic='/robot1/wire_states')
    with pytest.raises(CalibrationError, match='wires'):
        record_from_bag(load_robot('fish_3segment'), bag)
    with pytest.raises(CalibrationError, match='cannot read bag'):
        record_from_bag(d, tmp_path / 'nothing')
    assert math.isfinite(float(rec.resistance[np.isfinite(rec.resistance)].mean()))


def test_cli_bad_bag_exits_2_with_one_line(tmp_path):
    run = _cli('--robot', 'goergen_3wire', '--bag', str(tmp_path / 'missing'), '--output',
               str(tmp_path / 'x.yaml'))
    assert run.returncode == 2
    assert run.stderr.count('\n') == 1 and 'cannot read bag' in run.stderr
