"""The sim graph runner: argument errors, environment, and graph tests of the whole graph."""

from __future__ import annotations

import os
import re
import signal
import subprocess

import pytest

from sma_bringup.runner import (RunnerError, describe_exit, executable_path,
                                ros_environment)
from sma_bringup.sim import CONTRACT_TOPICS, node_args, params_file_for, parse_args


def test_environment_is_loopback_unless_network():
    env = ros_environment(93, base={'ROS_LOCALHOST_ONLY': '1'})
    assert env['ROS_DOMAIN_ID'] == '93'
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 'ROS_LOCALHOST_ONLY' not in env
    kept = ros_environment(93, base={'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'})
    assert kept['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'     # the user's choice stands
    net = ros_environment(93, network=True, base={})
    assert 'ROS_AUTOMATIC_DISCOVERY_RANGE' not in net


def test_describe_exit():
    assert describe_exit(0) == 'exit code 0'
    assert describe_exit(-9) == 'killed by SIGKILL'
    assert describe_exit(None) == 'still running'


def test_executables_found_like_ros2_run():
    path = executable_path('sma_driver', 'driver')
    assert path.parts[-3:] == ('lib', 'sma_driver', 'driver')
    with pytest.raises(RunnerError, match="'nope'"):
        executable_path('sma_driver', 'nope')
    with pytest.raises(RunnerError, match="'no_such_package'"):
        executable_path('no_such_package', 'x')


def test_node_args_put_the_robot_after_the_parameter_file():
    params = params_file_for('fish_3segment')
    assert params is not None and params.name == 'fish_3segment.yaml'
    args = node_args('fish_3segment', params)
    assert args == ('--ros-args', '--params-file', str(params), '-p', 'robot:=fish_3segment')


@pytest.mark.parametrize('argv, message', [
    (['--robot', 'no_such_robot'], 'no_such_robot'),
    (['--scenario', 'spiral'], "'spiral'"),
    (['--duration', '-1'], '--duration'),
    (['--set', 'frequency=0.1'], '--set needs --scenario'),
    (['--scenario', 'circle', '--set', 'nokey'], 'KEY=VALUE'),
], ids=['robot', 'scenario', 'duration', 'set-without-scenario', 'set-format'])
def test_bad_arguments_exit_2_with_one_line(argv, message, capsys):
    with pytest.raises(SystemExit) as info:
        parse_args(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert message in err


def test_cli_help_and_bad_argument_exit_codes():
    exe = str(executable_path('sma_bringup', 'sim'))
    ok = subprocess.run([exe, '--help'], capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and '--record' in ok.stdout
    bad = subprocess.run([exe, '--duration', 'x'], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2


def _pid_of(proc, name: str) -> int:
    match = proc.wait_for_output(rf'started {name} \(pid (\d+)\)', timeout=30)
    return int(match.group(1))


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.graph
@pytest.mark.timeout(240)
def test_sim_runs_the_graph_to_a_steady_state_and_stops_on_sigint(ros_graph):
    from sensor_msgs.msg import JointState
    from rclpy.qos import qos_profile_sensor_data

    proc = ros_graph.start('sma_bringup', 'sim', '--robot', 'goergen_3wire')
    proc.wait_for_output(r'\[sim\] ready', timeout=150)
    pids = {n: _pid_of(proc, n) for n in ('driver', 'controller', 'kinematics')}
    node = ros_graph.node('probe')
    got: dict[str, list] = {'sections': [], 'sim/sections': [], 'wire_states': []}
    for topic, box in got.items():
        node.create_subscription(JointState, topic, lambda m, box=box: box.append(m),
                                 qos_profile_sensor_data)
    ros_graph.spin_until(lambda: all(len(b) >= 20 for b in got.values()), timeout=60,
                         message='20 messages on sections, sim/sections and wire_states')
    # steady state with no setpoint: straight robot, sensed and true, no current above sensing
    assert abs(got['sim/sections'][-1].position[0]) < 0.5          # kappa [1/m]
    # self-sensed at rest: within 1.5 1/m (8.6° central angle) -- the calibrated map's rest
    # offset, not a tracking figure
    assert abs(got['sections'][-1].position[0]) < 1.5
    assert max(got['wire_states'][-1].effort) < 0.05                # A
    proc.send_signal(signal.SIGINT)
    code = proc.popen.wait(timeout=90)
    out = proc.output()
    assert code == 0, out[-3000:]
    order = [m.group(1) for m in re.finditer(r'\[sim\] stopped (\w+): exit code 0', out)]
    assert order == ['controller', 'kinematics', 'driver'], out[-3000:]
    assert 'stopped: interrupted' in out
    assert not any(_alive(p) for p in pids.values())


@pytest.mark.graph
@pytest.mark.timeout(240)
def test_a_killed_child_stops_the_rest_and_fails_naming_it(ros_graph):
    proc = ros_graph.start('sma_bringup', 'sim', '--robot', 'fish_3segment')
    proc.wait_for_output(r'\[sim\] ready', timeout=150)
    pids = {n: _pid_of(proc, n) for n in ('driver', 'controller', 'kinematics')}
    os.kill(pids['controller'], signal.SIGKILL)
    code = proc.popen.wait(timeout=90)
    out = proc.output()
    assert code == 1, out[-3000:]
    assert 'controller died (killed by SIGKILL)' in out
    assert re.search(r'stopped driver: exit code 0', out)
    assert not any(_alive(p) for p in pids.values())


@pytest.mark.graph
@pytest.mark.timeout(300)
def test_record_writes_a_readable_bag_of_the_contract_topics(ros_graph, tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag = tmp_path / 'run'
    proc = ros_graph.start('sma_bringup', 'sim', '--robot', 'goergen_3wire', '--scenario',
                           'circle', '--set', 'frequency=0.5', '--set', 'ramp=0.5',
                           '--record', str(bag))
    code = proc.popen.wait(timeout=240)
    out = proc.output()
    assert code == 0, out[-4000:]
    assert "stopped: scenario 'circle' finished" in out
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
        for name in CONTRACT_TOPICS + ('setpoint/sections',):
            topic = name if name.startswith('/') else '/' + name
            assert topics.get(topic, 0) > 0, (topic, topics, out[-3000:])
        conn = [c for c in reader.connections if c.topic == '/setpoint/sections']
        msgs = [reader.deserialize(d, c.msgtype) for c, _, d in reader.messages(conn)]
    assert list(msgs[0].name) == ['s1/kappa', 's1/phi']
    assert len(msgs) >= 100                                     # 2.5 s at 50 Hz, from t = 0
    assert msgs[0].position[0] == pytest.approx(0.0, abs=0.1)   # ramp starts straight


@pytest.mark.graph
@pytest.mark.timeout(300)
def test_calibration_scenario_records_a_bag_the_calibration_fits(ros_graph, tmp_path):
    """``sim --scenario calibration --record``: the driver alone under the open-loop
    calibration currents; the bag holds wire_states, the commands and the truth, and
    ``python -m sma_control.calibration --bag`` fits maps to it whose evaluation, on the last
    30 % of the bag, is finite and about as good as the simulator path's."""
    import json
    import sys

    import numpy as np
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    from sma_description import load_robot

    from sma_bringup.scenarios import make_scenario
    from sma_bringup.sim import OPEN_LOOP_TOPICS

    bag = tmp_path / 'calib'
    proc = ros_graph.start('sma_bringup', 'sim', '--robot', 'goergen_3wire', '--scenario',
                           'calibration', '--set', 'duration=24', '--record', str(bag))
    code = proc.popen.wait(timeout=200)
    out = proc.output()
    assert code == 0, out[-4000:]
    assert "stopped: scenario 'calibration' finished" in out
    assert '[controller]' not in out and '[kinematics]' not in out
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
        conn = [c for c in reader.connections if c.topic == '/current_command']
        commands = np.array([reader.deserialize(d, c.msgtype).data
                             for c, _, d in reader.messages(conn)])
    for name in OPEN_LOOP_TOPICS:
        topic = name if name.startswith('/') else '/' + name
        assert topics.get(topic, 0) > 0, (topic, topics)
    # the commands are the calibration sequence at 50 Hz (and a zero at the end)
    sc = make_scenario(load_robot('goergen_3wire'), 'calibration', duration=24.0)
    profile = np.array([sc.currents(0.02 * k + 1e-6) for k in range(1200)])
    assert commands.shape[0] >= 0.9 * profile.shape[0]
    assert np.all(commands[-1] == 0.0)
    sent = commands[:-1]
    assert np.all(np.min(np.abs(sent[:, None, :] - profile[None, ::5, :]).max(axis=2), axis=1)
                  < 0.05)
    fit = subprocess.run([sys.executable, '-m', 'sma_control.calibration', '--robot',
                          'goergen_3wire', '--bag', str(bag), '--output',
                          str(tmp_path / 'maps.yaml'), '--kind', 'table', '--json'],
                         capture_output=True, text=True, timeout=300)
    assert fit.returncode == 0, fit.stderr
    row = json.loads(fit.stdout)['table']['table']
    print(f"calibration scenario bag: strain rms {row['strain_rms']:.2e}, bending rms "
          f"{row['bending_rms_deg']:.2f} deg")
    assert np.isfinite(row['strain_rms']) and row['strain_rms'] < 0.01
    assert np.isfinite(row['bending_rms_deg']) and row['bending_rms_deg'] < 10.0
    assert 'tripped' not in out                 # the sequence stays below the guard's trip
